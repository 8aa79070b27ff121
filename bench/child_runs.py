"""Helpers of the benches that run each case in its own child process (so that its
peak resident memory is its own): run a child and read its JSON line, and the columns
and reasons every such table prints, their command line and header (docs/benchmarks.md).
"""

from __future__ import annotations

import argparse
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


def case_parser(doc: str, cases: dict, max_time_help: str) -> argparse.ArgumentParser:
    """The command line of a bench of named ``cases`` (description: the first paragraph
    of ``doc``): ``--max-time S`` (default 60) and ``--case NAME`` (repeatable); the
    caller may add more before parsing.
    """
    ap = argparse.ArgumentParser(description=doc.split("\n\n")[0])
    ap.add_argument("--max-time", type=float, default=60.0, help=max_time_help)
    ap.add_argument("--case", action="append", choices=sorted(cases), default=None)
    return ap


def print_header(columns: list[str]) -> None:
    """The header row and separator of a markdown table."""
    print("| " + " | ".join(columns) + " |")
    print("|" + "---|" * len(columns))


def target_text(r: dict, target: float | None) -> str:
    """The target column: ``-`` without one, else whether the run ``r`` was certified
    (status ``ok``) within ``target`` seconds.
    """
    if target is None:
        return "-"
    met = r["status"] == "ok" and r["time"] <= target
    return f"{target:g} s: {'met' if met else 'not met'}"
