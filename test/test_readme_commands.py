"""The README's commands and examples run as written (the short ones) or name what
exists (the rest).

- the Python example runs and prints what its comments say;
- the table of the quick start is what ``cdpr-accuracy analyze
  config/merlet2019_planar.yaml`` (``make demo``'s first command) prints;
- every option of every ``cdpr-accuracy`` synopsis is an option of that command;
- the native path's ``ros2 run``/``ros2 launch`` lines name executables, launch
  arguments and files that the package installs (no ros2 command here to run them).
"""

from __future__ import annotations

import ast
import os
import pathlib
import re
import subprocess
import sys

REPO = pathlib.Path(__file__).resolve().parents[1]
README = (REPO / "README.md").read_text()
CLI = [sys.executable, "-m", "cdpr_accuracy.cli"]


def indented_blocks(text: str) -> list[list[str]]:
    """The README's indented code blocks, their lines joined over trailing backslashes."""
    blocks, cur = [], []
    for line in text.splitlines() + [""]:
        if line.startswith("    ") and (cur or not line.strip().startswith("|")):
            cur.append(line[4:])
        elif cur and not line.strip():
            blocks.append(cur)
            cur = []
        else:
            cur = []
    out = []
    for b in blocks:
        joined, buf = [], ""
        for line in b:
            if line.rstrip().endswith("\\"):
                buf += line.rstrip()[:-1] + " "
            else:
                joined.append(buf + line)
                buf = ""
        out.append(joined)
    return out


def commands(prefix: str) -> list[str]:
    return [line.split("#")[0].strip() for b in indented_blocks(README) for line in b
            if line.strip().startswith(prefix)]


def run(args, **kw):
    env = dict(os.environ, PYTHONPATH=str(REPO))
    return subprocess.run(args, cwd=REPO, env=env, capture_output=True, text=True,
                          timeout=600, **kw)


def test_the_python_example_runs_as_written():
    (code,) = re.findall(r"^## From Python.*?```python\n(.*?)```", README, re.S | re.M)
    ast.parse(code)
    proc = run([sys.executable, "-c", code + "\nprint('END', rep.status.value)\n"])
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert proc.stdout.strip().splitlines()[-1].startswith("END ")


def test_the_quick_start_table_is_what_the_demo_prints():
    rows = [line for b in indented_blocks(README) for line in b
            if re.match(r"^(x|z|theta)\s+-?\d", line)]
    assert len(rows) == 3, rows
    proc = run(CLI + ["analyze", "config/merlet2019_planar.yaml"])
    assert proc.returncode == 0, proc.stderr
    printed = [re.sub(r"\s+", " ", r.strip()) for r in proc.stdout.splitlines()]
    for row in rows:
        assert re.sub(r"\s+", " ", row.strip()) in printed, (row, proc.stdout)


def test_every_option_of_the_synopses_exists():
    synopses = commands("cdpr-accuracy ")
    subs = {s.split()[1] for s in synopses}
    assert {"analyze", "replay", "workspace"} <= subs, synopses
    for sub in sorted(subs):
        helptext = run(CLI + [sub, "--help"]).stdout
        for s in (x for x in synopses if x.split()[1] == sub):
            for opt in re.findall(r"(--[a-z][a-z-]*)", s):
                assert opt in helptext, (sub, opt)
    assert run(CLI + ["--version"]).returncode == 0


def test_the_native_path_names_what_the_package_installs():
    setup = (REPO / "setup.py").read_text()
    launch = (REPO / "launch" / "cdpr_accuracy.launch.py").read_text()
    lines = commands("ros2 ")
    assert lines, "no ros2 command in the README"
    for line in lines:
        words = line.split()
        if words[1] == "run":
            assert words[2] == "cdpr_accuracy" and f"'{words[3]} = " in setup, line
        elif words[1] == "launch":
            assert (REPO / "launch" / words[3]).is_file(), line
            for arg in re.findall(r"\[?([a-z_]+):=", line):
                assert f"DeclareLaunchArgument(\n            '{arg}'" in launch, (line, arg)
        for path in re.findall(r"(?:--share cdpr_accuracy\)|src/cdpr_accuracy)/(\S+)",
                               line):
            assert (REPO / path).exists(), (line, path)
