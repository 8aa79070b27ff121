"""The compiled kernels against the numpy path, in the same run, on the targets of the
compiled engine (docs/benchmarks.md, "Compiled engine").

Every case runs in its own child process, once with the compiled kernels and once with
``CDPR_ACCURACY_KERNELS=numpy`` (the numpy reference everywhere: the baseline), the two
children alternating ``--rounds`` times so that a change of the VM's speed hits both.
A child loads its kernels with one untimed run, then times ``--repeat`` runs (median)
and reports its peak resident memory. Printed per case: both medians, the ratio, the
peak memory of each engine, the target, and whether every side was certified.

Usage: python bench/bench_engine.py [--repeat N] [--rounds N] [--quick] [--case NAME ...]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / "config"

# name: (what, target in s or None)
CASES = {
    "planar_walk_float": ("planar step 1, float walk (16 codes)", 1e-3),
    "planar_walk_certified": ("planar step 1, certified walk", 5e-3),
    "planar_estimate": ("planar estimate from rest lengths (DK + float walk, cold start)",
                        5e-3),
    "planar_estimate_warm": ("planar estimate, DK started from the previous pose "
                             "(analyze(lengths=..., pose=...))", 5e-3),
    "planar_certified": ("planar full certified analysis (22 sides)", 30e-3),
    "cogiro_estimate": ("CoGiRo estimate from rest lengths (256 codes)", 50e-3),
    "cogiro_certified": ("CoGiRo 256 codes certified", 0.5),
    "ipanema3_certified": ("IPAnema 3 certified (8 moduli)", 2.0),
    "cogiro16_certified": ("CoGiRo 16 parameters +- 0.5 mm certified", 5.0),
}
SLOW = ("cogiro16_certified",)

CHILD = r"""
import json, resource, statistics, sys, time
from pathlib import Path
from cdpr_accuracy.analysis import analyze, analyze_scenario, nominal_state
from cdpr_accuracy.certify.branch_certifier import BranchCertifier
from cdpr_accuracy.model.parameters import ParameterSpace
from cdpr_accuracy.model.scenario import load_scenario, parse_yaml, scenario_from_dict
from cdpr_accuracy.uncertainty.walk import ExtremalWalk

name, repeat, config = sys.argv[1], int(sys.argv[2]), Path(sys.argv[3])

def scenario(stem, **unc):
    d = parse_yaml((config / f"{stem}.yaml").read_text())
    d["uncertainty"].update(unc)
    return scenario_from_dict(d, stem)

def walk(certified):
    sc = load_scenario(config / "merlet2019_planar.yaml")
    nom = nominal_state(sc.robot, sc.nominal.pose, None, sc.nominal.redundancy)
    space = ParameterSpace(sc.robot, sc.uncertainty, nom.lengths, sc.robot.young_moduli)
    def run():
        cert = BranchCertifier(space) if certified else None
        w = ExtremalWalk(space, nom, cert).run()
        return w.success and (w.certified_path or not certified), w
    return run

def from_lengths(stem, warm=False):
    sc = load_scenario(config / f"{stem}.yaml")
    nom = nominal_state(sc.robot, sc.nominal.pose, None, sc.nominal.redundancy)
    lengths = nom.lengths * (1 + 1e-4) if warm else nom.lengths
    def run():
        rep = analyze(sc.robot, sc.uncertainty, lengths=lengths, certify=False,
                      pose=nom.pose if warm else None)
        return rep.success, rep
    return run

def analysis(sc, certify, **kw):
    def run():
        rep = analyze_scenario(sc, certify=certify, **kw)
        return rep.success and (not certify or rep.certified), rep
    return run

runs = {
    "planar_walk_float": lambda: walk(False),
    "planar_walk_certified": lambda: walk(True),
    "planar_estimate": lambda: from_lengths("merlet2019_planar"),
    "planar_estimate_warm": lambda: from_lengths("merlet2019_planar", warm=True),
    "planar_certified": lambda: analysis(load_scenario(config / "merlet2019_planar.yaml"), True),
    "cogiro_estimate": lambda: from_lengths("cogiro"),
    "cogiro_certified": lambda: analysis(load_scenario(config / "cogiro.yaml"), True),
    "ipanema3_certified": lambda: analysis(load_scenario(config / "ipanema3.yaml"), True),
    "cogiro16_certified": lambda: analysis(scenario("cogiro", length_tolerance=0.0005), True,
                                           max_time=600),
}
run = runs[name]()
ok, _ = run()                      # loads (or compiles) the kernels: not timed
times = []
for _ in range(repeat):
    t = time.perf_counter()
    ok_k, _ = run()
    times.append(time.perf_counter() - t)
    ok = ok and ok_k
print(json.dumps({"median": statistics.median(times), "ok": bool(ok),
                  "peak_mib": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}))
"""


def child(name: str, engine: str, repeat: int) -> dict:
    env = dict(os.environ)
    env.pop("CDPR_ACCURACY_KERNELS", None)
    if engine == "numpy":
        env["CDPR_ACCURACY_KERNELS"] = "numpy"
    out = subprocess.run([sys.executable, "-c", CHILD, name, str(repeat), str(CONFIG)],
                         env=env, capture_output=True, text=True, timeout=3600)
    if out.returncode != 0:
        raise SystemExit(f"{name} ({engine}) failed:\n{out.stderr}")
    return json.loads(out.stdout.strip().splitlines()[-1])


def fmt(sec: float) -> str:
    return f"{sec * 1e3:.2f} ms" if sec < 1 else f"{sec:.2f} s"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeat", type=int, default=5, help="timed runs per child")
    ap.add_argument("--rounds", type=int, default=3, help="alternating child pairs per case")
    ap.add_argument("--quick", action="store_true", help=f"leave out {', '.join(SLOW)}")
    ap.add_argument("--case", action="append", choices=sorted(CASES), default=None)
    args = ap.parse_args()
    names = args.case or [n for n in CASES if not (args.quick and n in SLOW)]
    print("| Case | numpy path (baseline) | compiled | compiled / numpy | target | "
          "peak MiB numpy / compiled | certified |")
    print("|---|---|---|---|---|---|---|")
    for name in names:
        what, target = CASES[name]
        repeat = 1 if name in SLOW else args.repeat
        res: dict[str, list[dict]] = {"numpy": [], "compiled": []}
        for _ in range(args.rounds):
            for engine in ("numpy", "compiled"):
                res[engine].append(child(name, engine, repeat))
        med = {e: statistics.median(r["median"] for r in res[e]) for e in res}
        peak = {e: max(r["peak_mib"] for r in res[e]) for e in res}
        ok = all(r["ok"] for e in res for r in res[e])
        met = "met" if med["compiled"] <= target else f"not met ({med['compiled'] / target:.1f}x)"
        print(f"| {what} | {fmt(med['numpy'])} | **{fmt(med['compiled'])}** | "
              f"{med['compiled'] / med['numpy']:.3f} | {fmt(target)}: {met} | "
              f"{peak['numpy']:.0f} / {peak['compiled']:.0f} | {'yes' if ok else 'NO'} |",
              flush=True)


if __name__ == "__main__":
    main()
