"""The code is lint-clean and the typed core type-checks.

Both checks run exactly what ``make lint`` runs: a bare ``ruff check`` (the paths and
rules are in ruff.toml) and a bare ``mypy`` (the files and options are in mypy.ini),
from the repository root.
"""

import pathlib
import subprocess
import sys

REPO = pathlib.Path(__file__).resolve().parents[1]


def _run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, '-m', *args], cwd=REPO, capture_output=True,
                          text=True)


def test_ruff_clean():
    result = _run('ruff', 'check', '--no-cache')
    assert result.returncode == 0, result.stdout + result.stderr


def test_ruff_checks_the_whole_package():
    """ruff.toml's include covers every package, test, bench and tool file (an include
    that matched nothing would make the check above pass on nothing)."""
    listed = _run('ruff', 'check', '--no-cache', '--show-files').stdout
    files = {pathlib.Path(line).resolve() for line in listed.split()}
    for folder in ('cdpr_accuracy', 'test', 'bench', 'tools'):
        expected = {p.resolve() for p in (REPO / folder).rglob('*.py')}
        assert expected and expected <= files, folder


def test_mypy_clean():
    result = _run('mypy', '--no-incremental')
    assert result.returncode == 0, result.stdout + result.stderr
    assert 'Success' in result.stdout
