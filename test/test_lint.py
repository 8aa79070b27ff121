"""The code is lint-clean under the project's ruff configuration (ruff.toml)."""

import pathlib
import subprocess
import sys

REPO = pathlib.Path(__file__).resolve().parents[1]
PATHS = ['cdpr_accuracy', 'test', 'launch', 'bench']


def test_ruff_clean():
    result = subprocess.run(
        [sys.executable, '-m', 'ruff', 'check', '--no-cache', *PATHS],
        cwd=REPO, capture_output=True, text=True)
    assert result.returncode == 0, result.stdout + result.stderr
