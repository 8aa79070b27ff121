"""Every uncertainty source at once: certified time and peak memory against the
uncertified float walk of the same scenario, measured in the same child process.

Each case runs in its own child process (its peak resident memory is its own), whose
compiled kernels are loaded (``warm_kernels``) before either run is timed:
- baseline: the step-1 estimate (``certify: false``: the float walk over the status
  codes, predicted where 2^m is too many), which proves nothing;
- the certified analysis (``analyze_scenario``) with the budget ``--max-time`` (s).
Printed per case: the parameters, both times, their ratio, the peak resident memory,
the target, the status, the sides proven and the roots of the cover; the reason when
not certified.

Cases: the published planar robot with its moduli (E in [4e6, 5e6] Pa), anchors and
attachments +- 1 mm, the mass +- 10 % and its rest lengths as in the published moduli
case (the IK at E = 5e6 Pa, certain; target 1 s), +- 0.01 m with E = 5e6 Pa certain (the
published length case; target 1 s), +- 0.01 m with the moduli too (target 1 s) or
+- 1 mm; the shipped load scenarios
(``config/merlet2019_planar_load.yaml``, ``config/cogiro_load.yaml``); CoGiRo with its
moduli, anchors +- 2 mm and rest lengths +- 0.5 mm (target 60 s), and with its
anchors +- 0.5 mm alone.
Usage: python bench/bench_sources.py [--max-time S] [--case NAME ...]
"""

from __future__ import annotations

from pathlib import Path

from child_runs import (
    case_parser,
    print_header,
    print_reasons,
    result_columns,
    run_child,
    target_text,
)

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / "config"

# name: (what, target in s)
CASES = {
    "planar_all_e": ("planar: E, A and B +- 1 mm, mass +- 10 % (rest lengths certain)", 1.0),
    "planar_all_l0": ("planar: L0 +- 10 mm, A and B +- 1 mm, mass +- 10 % (E certain)", 1.0),
    "planar_all_published": ("planar: E, L0 +- 10 mm, A and B +- 1 mm, mass +- 10 %", 1.0),
    "planar_all_1mm": ("planar: E, L0 +- 1 mm, A and B +- 1 mm, mass +- 10 %", 1.0),
    "planar_load": ("planar: E, mass, force, moment (merlet2019_planar_load.yaml)", None),
    "cogiro_load": ("CoGiRo: E, mass, force (cogiro_load.yaml)", None),
    "cogiro_anchors": ("CoGiRo: E, anchors +- 2 mm, L0 +- 0.5 mm", 60.0),
    "cogiro_anchors_05": ("CoGiRo: anchors +- 0.5 mm (E certain)", None),
}

CHILD = r"""
import json, sys, time
from pathlib import Path
from cdpr_accuracy.analysis import analyze_scenario
from cdpr_accuracy.certify.warmup import warm_kernels
from cdpr_accuracy.model.resources import peak_mib
from cdpr_accuracy.model.scenario import parse_yaml, scenario_from_dict

name, max_time, config = sys.argv[1], float(sys.argv[2]), Path(sys.argv[3])
if name.startswith("planar_all"):
    d = parse_yaml((config / "merlet2019_planar.yaml").read_text())
    lt = {"planar_all_e": 0.0, "planar_all_l0": 0.01, "planar_all_published": 0.01}.get(
        name, 0.001)
    d["uncertainty"].update({"length_tolerance": lt,
                             "anchor_tolerance": 0.001, "attachment_tolerance": 0.001,
                             "mass": [0.9, 1.1]})
    if name == "planar_all_l0":
        d["uncertainty"]["young_modulus"] = [5.0e6, 5.0e6]
elif name == "planar_load":
    d = parse_yaml((config / "merlet2019_planar_load.yaml").read_text())
elif name == "cogiro_load":
    d = parse_yaml((config / "cogiro_load.yaml").read_text())
elif name == "cogiro_anchors":
    d = parse_yaml((config / "cogiro.yaml").read_text())
    d["uncertainty"].update({"length_tolerance": 0.0005, "anchor_tolerance": 0.002})
else:
    d = parse_yaml((config / "cogiro.yaml").read_text())
    d["uncertainty"].update({"young_modulus": [6.6e10, 6.6e10], "anchor_tolerance": 0.0005})
sc = scenario_from_dict(d, name)
warm_kernels()           # loaded before either run is timed, as the node does at start
t = time.perf_counter()
est = analyze_scenario(sc, certify=False, max_time=max_time)
base = time.perf_counter() - t
t = time.perf_counter()
rep = analyze_scenario(sc, certify=True, max_time=max_time)
el = time.perf_counter() - t
vs = rep.verification_stats
print(json.dumps({"base": base, "base_status": str(est.status), "time": el,
                  "status": str(rep.status), "m": len(rep.parameter_names),
                  "proven": sum(c.certified for c in rep.certificate_list),
                  "sides": len(rep.certificate_list), "roots": vs.roots if vs else 0,
                  "message": rep.message, "peak_mib": peak_mib()}))
"""


def main() -> None:
    args = case_parser(__doc__, CASES, "budget of each analysis (s)").parse_args()
    print(f"certified analyses with max_time {args.max_time:g} s; baseline: the float walk "
          "(step-1 estimate) of the same scenario")
    print_header(["Case", "parameters", "float walk (baseline)", "certified", "/ baseline",
                  "target", "peak MiB", "status", "sides proven", "roots"])
    reasons = []
    for name in args.case or list(CASES):
        what, target = CASES[name]
        r = run_child(CHILD, name, str(args.max_time), str(CONFIG),
                      timeout=10 * args.max_time + 600)
        print(f"| {what} | {r['m']} | {r['base']:.2f} s ({r['base_status']}) | "
              f"{r['time']:.2f} s | {r['time'] / r['base']:.1f}x | {target_text(r, target)} | "
              f"{result_columns(r)}", flush=True)
        if r["status"] != "ok":
            reasons.append(f"{what}: {r['message']}")
    print_reasons(reasons)


if __name__ == "__main__":
    main()
