"""Helpers of the benches that run each case in its own child process (so that its
peak resident memory is its own): run a child and read its JSON line, and the columns
and reasons every such table prints (docs/benchmarks.md).
"""

from __future__ import annotations

import json
import subprocess
import sys


def run_child(code: str, *args: str, timeout: float) -> dict:
    """Run ``python -c code args...`` and return the JSON object of its last output
    line; exit with its stderr when it fails.
    """
    out = subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True,
                         timeout=timeout)
    if out.returncode != 0:
        raise SystemExit(f"{args[0] if args else 'child'} failed:\n{out.stderr}")
    return json.loads(out.stdout.strip().splitlines()[-1])


def result_columns(r: dict) -> str:
    """The closing columns of a row: peak MiB, status, sides proven, roots."""
    return (f"{r['peak_mib']:.0f} | {r['status']} | {r['proven']}/{r['sides']} | "
            f"{r['roots']} |")


def print_reasons(reasons: list[str]) -> None:
    """The reasons of the cases not certified, one indented line each (400 characters)."""
    for line in reasons:
        print("  " + line[:400])
