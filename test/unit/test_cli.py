"""The command line tool: exit codes, JSON structure, table output, error reporting.

Structure and behaviour only; the published numbers are checked in test_reference.py.
The published example is analysed once per module with --json (kept for the structure
checks); the option tests use a scenario with one narrow modulus range (fast).
"""

from __future__ import annotations

import contextlib
import copy
import dataclasses
import io
import json
import math
import os
import re
import subprocess
import sys

import numpy as np
import pytest
from certified_checks import check_certified_against_step1

import cdpr_accuracy.analysis as analysis_module
from cdpr_accuracy.cli import main
from cdpr_accuracy.report import format_code

REQUIRED_KEYS = {"dof_names", "nominal_pose", "lengths", "parameter_names", "lower", "upper",
                 "lower_codes", "upper_codes", "certified", "alpha", "status", "message",
                 "tensions", "timings"}
CODE_RE = re.compile(r"\((?:[+-]1, )*[+-]1\)")


def _run(argv, cwd=None):
    """main(argv) with stdout/stderr captured: (exit code, stdout, stderr)."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.ExitStack() as stack:
        if cwd is not None:
            stack.enter_context(contextlib.chdir(cwd))
        stack.enter_context(contextlib.redirect_stdout(out))
        stack.enter_context(contextlib.redirect_stderr(err))
        code = main(argv)
    return code, out.getvalue(), err.getvalue()


def _strict_json(text):
    def bad(c):
        raise ValueError(f"non-standard JSON constant {c}")
    return json.loads(text, parse_constant=bad)


@pytest.fixture(scope="module")
def planar_run(repo_root):
    """One real run of the published example with --json; the report object is kept."""
    calls = []
    real = analysis_module.analyze_scenario

    def spy(scenario, **kw):
        rep = real(scenario, **kw)
        calls.append((scenario, kw, copy.deepcopy(rep)))
        return rep

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(analysis_module, "analyze_scenario", spy)
        code, out, err = _run(["analyze", "config/merlet2019_planar.yaml", "--json"],
                              cwd=repo_root)
    assert len(calls) == 1
    return {"code": code, "out": out, "err": err, "json": _strict_json(out),
            "scenario": calls[0][0], "kwargs": calls[0][1], "report": calls[0][2]}


@pytest.fixture
def quick_scenario(planar_scenario_dict, write_scenario):
    """The published robot with a single, narrow uncertain modulus (fast to analyse)."""
    def make(**changes):
        d = planar_scenario_dict()
        d["uncertainty"]["young_modulus"] = [[4.99e6, 5.0e6]] + [[5.0e6, 5.0e6]] * 3
        for path, value in changes.items():
            node = d
            *head, last = path.split(".")
            for k in head:
                node = node[k]
            node[last] = value
        return write_scenario(d)
    return make


# -- the published example, --json ------------------------------------------------------------
def test_json_exit_code_and_streams(planar_run):
    assert planar_run["code"] == 0, planar_run["err"]
    assert planar_run["err"] == ""
    assert planar_run["out"].lstrip().startswith("{")


def test_json_defaults_come_from_the_scenario(planar_run):
    assert planar_run["kwargs"] == {"alpha": None, "certify": None, "max_time": None,
                                   "walk": None, "max_memory": None}
    assert planar_run["scenario"].source == "config/merlet2019_planar.yaml"


def test_json_keys_and_shapes(planar_run):
    j = planar_run["json"]
    assert REQUIRED_KEYS <= set(j), REQUIRED_KEYS - set(j)
    assert j["dof_names"] == ["x", "z", "theta"]
    assert len(j["nominal_pose"]) == 3
    assert j["nominal_pose"] == pytest.approx([0.0, -0.2, 0.0], abs=1e-12)
    assert len(j["lengths"]) == 4 and all(v > 0 for v in j["lengths"])
    assert j["parameter_names"] == ["E_cable_1", "E_cable_2", "E_cable_3", "E_cable_4"]
    assert len(j["lower"]) == 3 and len(j["upper"]) == 3
    for lo, hi in zip(j["lower"], j["upper"], strict=True):
        assert isinstance(lo, float) and isinstance(hi, float)
        # the nominal state (upper moduli) is one corner of the box: 0 is inside
        assert lo <= 0.0 <= hi
        assert lo < hi
    for key in ("lower_codes", "upper_codes"):
        codes = j[key]
        assert len(codes) == 3
        for code in codes:
            assert len(code) == 4 and set(code) <= {-1, 1}
            assert all(isinstance(c, int) for c in code)
    # step 2 proves every side (pose and tensions) of the published example
    assert j["certified"] is True
    assert j["alpha"] == 1e-5
    assert j["status"] == "ok"
    sides = [c for obj in j["certificates"].values() for c in obj.values()]
    assert len(sides) == 2 * (3 + 8) and all(c["certified"] for c in sides)
    assert all(c["boxes"] > 0 and c["reason"] == "" for c in sides)
    # every certified interval contains the step-1 extrema and exceeds them by <= alpha
    # (the report of this run; test_json_matches_report ties it to the JSON)
    check_certified_against_step1(planar_run["report"])
    assert isinstance(j["message"], str)
    assert j["success"] is True


def test_json_tensions(planar_run):
    t = planar_run["json"]["tensions"]
    assert t["cable_names"] == ["cable_1", "cable_2", "cable_3", "cable_4"]
    for end in ("winch", "platform"):
        assert set(t[end]) >= {"nominal", "min", "max"}
        nom, lo, hi = t[end]["nominal"], t[end]["min"], t[end]["max"]
        assert len(nom) == len(lo) == len(hi) == 4
        for n, a, b in zip(nom, lo, hi, strict=True):
            assert 0.0 < a <= b
            assert a - 1e-9 * abs(n) <= n <= b + 1e-9 * abs(n)
    # the winch end also carries the cable weight of the upper (rising) cables
    assert all(w > p for w, p in zip(t["winch"]["nominal"][:2], t["platform"]["nominal"][:2],
                                     strict=True))


def test_json_timings(planar_run):
    timings = planar_run["json"]["timings"]
    assert isinstance(timings, dict) and "total" in timings
    assert all(isinstance(v, float) and v >= 0.0 for v in timings.values())
    assert timings["total"] >= max(v for k, v in timings.items() if k != "total")


def test_json_matches_report(planar_run):
    rep = planar_run["report"]
    j = planar_run["json"]
    assert j["lower"] == rep.lower and j["upper"] == rep.upper
    assert j["lower_codes"] == rep.lower_codes
    t_json, t_rep = j["tensions"], rep.tensions.to_dict()
    assert t_json["cable_names"] == t_rep["cable_names"]
    for end in ("winch", "platform"):
        for key in ("nominal", "min", "max"):
            np.testing.assert_allclose(t_json[end][key], t_rep[end][key], rtol=1e-13)


# -- the published example, table -----------------------------------------------------------
def _replay_table(planar_run, repo_root, monkeypatch):
    """Run the table CLI on the published example with the report of the JSON run
    (the same certified analysis, without a second run)."""
    rep = planar_run["report"]
    monkeypatch.setattr(analysis_module, "analyze_scenario",
                        lambda scenario, **kw: copy.deepcopy(rep))
    return _run(["analyze", "config/merlet2019_planar.yaml"], cwd=repo_root)


def test_table_output(planar_run, repo_root, monkeypatch):
    code, out, err = _replay_table(planar_run, repo_root, monkeypatch)
    assert code == 0 and err == ""
    with pytest.raises(json.JSONDecodeError):
        json.loads(out)
    lines = out.splitlines()
    assert lines[0].startswith("robot merlet2019_planar: OK")
    assert "nominal pose (x, z, theta)" in out
    assert "E_cable_1, E_cable_2, E_cable_3, E_cable_4" in out
    j = planar_run["json"]                    # the table agrees with the JSON run
    for i, name in enumerate(["x", "z", "theta"]):
        row = [ln for ln in lines if ln.split() and ln.split()[0] == name]
        assert len(row) == 1, name
        codes = CODE_RE.findall(row[0])
        assert codes == [format_code(j["lower_codes"][i]), format_code(j["upper_codes"][i])]
        numbers = [float(v) for v in CODE_RE.sub(" ", row[0]).split()[1:]]
        assert numbers == pytest.approx([j["lower"][i], j["upper"][i]], abs=1e-7)
    assert "(+1, -1, -1, +1)" in out
    for cable in j["tensions"]["cable_names"]:
        assert any(ln.startswith(cable) for ln in lines)
    assert "bounds certified to alpha = 1e-05: yes (22/22 sides proven)" in out


def test_table_replays_the_report(planar_run, repo_root, monkeypatch):
    """main prints exactly the report's table (no re-analysis needed)."""
    code, out, err = _replay_table(planar_run, repo_root, monkeypatch)
    assert code == 0 and err == ""
    assert out == planar_run["report"].format_table() + "\n"


def test_lengths_example_json(repo_root):
    code, out, err = _run(["analyze", "config/merlet2019_planar_lengths.yaml", "--json"],
                          cwd=repo_root)
    assert code == 0, err
    j = _strict_json(out)
    assert j["parameter_names"] == ["L0_cable_1", "L0_cable_2", "L0_cable_3", "L0_cable_4"]
    assert j["status"] == "ok" and j["certified"] is True
    assert all(len(c) == 4 and set(c) <= {-1, 1} for c in j["lower_codes"] + j["upper_codes"])
    assert all(lo <= hi for lo, hi in zip(j["lower"], j["upper"], strict=True))


def test_format_code():
    assert format_code([1, -1, -1, 1]) == "(+1, -1, -1, +1)"
    assert CODE_RE.fullmatch(format_code([-1]))


# -- options --------------------------------------------------------------------------------
def test_alpha_override(quick_scenario):
    code, out, err = _run(["analyze", str(quick_scenario()), "--json", "--alpha", "1e-3"])
    assert code == 0, err
    j = _strict_json(out)
    assert j["alpha"] == 1e-3
    assert j["parameter_names"] == ["E_cable_1"]
    assert len(j["lower_codes"]) == 3 and all(len(c) == 1 for c in j["lower_codes"])


def test_alpha_from_scenario(quick_scenario):
    code, out, err = _run(["analyze", str(quick_scenario(**{"analysis.alpha": 2e-4})),
                           "--json"])
    assert code == 0, err
    assert _strict_json(out)["alpha"] == 2e-4


def test_no_certify(quick_scenario):
    code, out, err = _run(["analyze", str(quick_scenario()), "--json", "--no-certify"])
    assert code == 0, err
    j = _strict_json(out)
    assert j["certified"] is False
    assert j["status"] == "estimate"
    assert "step 2" not in j["message"]           # nothing about a skipped verification


@pytest.mark.parametrize("alpha", ["-1", "0", "nan", "-0.5"])
def test_bad_alpha(quick_scenario, alpha):
    code, out, err = _run(["analyze", str(quick_scenario()), "--alpha", alpha])
    assert code == 2
    assert out == ""
    assert "--alpha must be a finite positive number" in err


def test_infinite_alpha_is_a_bad_argument(quick_scenario):
    code, out, err = _run(["analyze", str(quick_scenario()), "--alpha", "inf"])
    assert code == 2
    assert "--alpha" in err


@pytest.mark.parametrize("argv", [[], ["frobnicate"], ["analyze"],
                                  ["analyze", "x.yaml", "--alpha", "abc"],
                                  ["analyze", "x.yaml", "--bogus"]])
def test_bad_arguments_exit_2(argv, capsys):
    with pytest.raises(SystemExit) as info:
        main(argv)
    assert info.value.code == 2
    assert "usage:" in capsys.readouterr().err


# -- bad scenarios and failed analyses ------------------------------------------------------
def test_bad_scenario_file(planar_scenario_dict, write_scenario):
    d = planar_scenario_dict()
    d["robot"]["cables"][2]["diameter"] = -0.006
    code, out, err = _run(["analyze", str(write_scenario(d)), "--json"])
    assert code == 2
    assert out == ""
    assert "robot.cables[2].diameter: must be a positive number, got -0.006" in err
    assert err.startswith("cdpr-accuracy: error:")


def test_unknown_key_in_scenario_file(planar_scenario_dict, write_scenario):
    d = planar_scenario_dict()
    d["nominal"]["inverse_kinematics"]["cables"] = ["cable_1", "winch_2"]
    code, out, err = _run(["analyze", str(write_scenario(d))])
    assert code == 2 and out == ""
    assert "nominal.inverse_kinematics.cables[1]: unknown cable name 'winch_2'" in err


def test_missing_file(tmp_path):
    path = tmp_path / "missing.yaml"
    code, out, err = _run(["analyze", str(path)])
    assert code == 2 and out == ""
    assert "cannot read scenario file" in err and str(path) in err


def test_bad_yaml_file(write_scenario):
    path = write_scenario("robot: {planar: true\n")
    code, out, err = _run(["analyze", str(path)])
    assert code == 2 and out == ""
    assert "invalid YAML" in err and str(path) in err


def test_analysis_failed_exit_1(quick_scenario):
    path = quick_scenario(**{"nominal.pose": [5.0, 0.0, 0.0]})      # right of every winch
    code, out, err = _run(["analyze", str(path)])
    assert code == 1
    assert out.startswith("robot merlet2019_planar: FAILED - nominal state:")
    assert "cdpr-accuracy: analysis failed: nominal state:" in err
    assert "no solution" in err


def test_analysis_failed_json(quick_scenario):
    path = quick_scenario(**{"nominal.pose": [5.0, 0.0, 0.0]})
    code, out, err = _run(["analyze", str(path), "--json"])
    assert code == 1
    j = _strict_json(out)
    assert REQUIRED_KEYS <= set(j)
    assert j["success"] is False and j["status"] == "failed"
    assert j["message"].startswith("nominal state:")
    assert j["lower"] == [] and j["tensions"] is None and j["certified"] is False
    assert j["dof_names"] == ["x", "z", "theta"]
    assert "analysis failed" in err


def test_not_certified_exits_3_and_marks_the_candidates(repo_root):
    """A box budget too small for the modulus case: exit status 3, the sides not proven
    marked as candidates in the JSON and with a ``*`` in the table."""
    argv = ["analyze", "config/merlet2019_planar.yaml"]
    with pytest.MonkeyPatch.context() as mp:
        real = analysis_module.analyze_scenario

        def small_budget(scenario, **kw):
            an = dataclasses.replace(scenario.analysis, max_boxes=40)
            return real(dataclasses.replace(scenario, analysis=an), **kw)

        mp.setattr(analysis_module, "analyze_scenario", small_budget)
        code, out, err = _run(argv + ["--json"], cwd=repo_root)
        code_t, table, _ = _run(argv, cwd=repo_root)
    assert code == 3 and code_t == 3, err
    j = _strict_json(out)
    assert j["status"] == "not_certified" and j["certified"] is False
    flags = (j["lower_certified"] + j["upper_certified"]
             + [f for kind in ("winch", "platform") for side in ("min", "max")
                for f in j["tensions"][kind][f"{side}_certified"]])
    proven = [c["certified"] for name in j["dof_names"] for c in
              (j["certificates"][name]["min"], j["certificates"][name]["max"])]
    assert False in flags and True in flags
    assert j["lower_certified"] == proven[0::2] and j["upper_certified"] == proven[1::2]
    marked = sum(line.count("*") for line in table.splitlines()
                 if line.startswith(("x ", "z ", "theta", "cable_")))
    assert marked == flags.count(False) > 0
    assert "* a candidate" in table


def test_estimates_are_marked_as_candidates(quick_scenario):
    code, out, _ = _run(["analyze", str(quick_scenario()), "--no-certify"])
    assert code == 0
    rows = [line for line in out.splitlines() if line.startswith(("x ", "z ", "theta"))]
    assert len(rows) == 3 and all(line.count("*") == 2 for line in rows)
    code, out, _ = _run(["analyze", str(quick_scenario()), "--no-certify", "--json"])
    j = _strict_json(out)
    assert j["lower_certified"] == [False] * 3 and j["upper_certified"] == [False] * 3


def test_certified_tables_have_no_candidate_marks(planar_run):
    assert planar_run["json"]["lower_certified"] == [True] * 3
    table = planar_run["report"].format_table()
    assert "*" not in table and planar_run["code"] == 0


# -- the module entry point in a subprocess -------------------------------------------------
def test_module_entry_point_subprocess(quick_scenario, repo_root):
    env = dict(os.environ)
    env["PYTHONPATH"] = str(repo_root) + (os.pathsep + env["PYTHONPATH"]
                                          if env.get("PYTHONPATH") else "")
    proc = subprocess.run(
        [sys.executable, "-m", "cdpr_accuracy.cli", "analyze", str(quick_scenario()),
         "--json"], cwd=repo_root, env=env, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    j = _strict_json(proc.stdout)
    assert REQUIRED_KEYS <= set(j)
    assert j["status"] == "ok" and j["certified"] is True
    assert j["parameter_names"] == ["E_cable_1"]
    assert all(math.isfinite(v) for v in j["lower"] + j["upper"])
    assert j["lower_codes"][0][0] in (-1, 1)


def test_version_is_the_package_version(repo_root, capsys):
    import xml.etree.ElementTree as ET

    from cdpr_accuracy import __version__
    from cdpr_accuracy.model.version import __version__ as model_version

    with pytest.raises(SystemExit) as exc:
        main(["--version"])
    assert exc.value.code == 0
    assert capsys.readouterr().out.strip() == f"cdpr-accuracy {__version__}"
    manifest = ET.parse(repo_root / "package.xml").getroot().findtext("version")
    setup = re.search(r"version='([^']+)'", (repo_root / "setup.py").read_text()).group(1)
    assert __version__ == model_version == manifest == setup


def test_a_closed_pipe_ends_quietly(quick_scenario, repo_root):
    """`cdpr-accuracy analyze ... | head -1`: no BrokenPipeError traceback; the status a
    program ended by SIGPIPE has (128 + 13)."""
    env = dict(os.environ)
    env["PYTHONPATH"] = str(repo_root) + (os.pathsep + env["PYTHONPATH"]
                                          if env.get("PYTHONPATH") else "")
    read, write = os.pipe()
    os.close(read)                                   # the reader is gone before any output
    try:
        proc = subprocess.run(
            [sys.executable, "-m", "cdpr_accuracy.cli", "analyze", str(quick_scenario())],
            cwd=repo_root, env=env, stdout=write, stderr=subprocess.PIPE, timeout=120)
    finally:
        os.close(write)
    err = proc.stderr
    assert proc.returncode == 141, (proc.returncode, err.decode())
    assert b"Traceback" not in err and b"BrokenPipeError" not in err, err.decode()
