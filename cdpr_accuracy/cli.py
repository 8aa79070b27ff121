"""Command line tool ``cdpr-accuracy`` (README, "Command line").

``cdpr-accuracy analyze SCENARIO.yaml [--json] [--no-certify] [--alpha A] [--max-time S]
[--max-memory MIB] [--walk auto|all|predicted]``
``cdpr-accuracy replay INPUT_BAG --output OUTPUT_BAG [--scenario SCENARIO.yaml] [--csv FILE]
[--topic /cable_lengths] [--storage mcap|sqlite3] [--no-certify] [--alpha A] [--max-time S]``
``cdpr-accuracy workspace SCENARIO.yaml --grid x=LO:HI:N,z=LO:HI:N --output DIR
[--workers N | --scheduler ADDRESS] [--no-certify] [--alpha A] [--max-time S] [--quiet]``
``cdpr-accuracy warmup`` (compile or load the compiled kernels; docs/method.md §12)

Exit status: 0 analysis done (analyze: every side certified, or step 1 only when asked;
replay: every input has its output, FAILED ones included; workspace: every cell
analysed), 1 analysis failed or out of memory (the report says why; workspace: some
cells failed, the outputs hold them with the reason), 2 bad scenario file, bad bag, bad
grid or bad arguments, 3 (analyze) some side not certified (the report says which and
why; its values there are candidates, not bounds), 130 workspace interrupted by Ctrl-C
(SIGINT: the running cells finish, the outputs hold every cell, those not run as
canceled).
"""

from __future__ import annotations

import argparse
import math
import os
import signal
import sys

__all__ = ["EXIT_NOT_CERTIFIED", "main"]

#: exit status of ``analyze`` when step 2 ran and some side is not certified
EXIT_NOT_CERTIFIED = 3


def _cmd_analyze(args: argparse.Namespace) -> int:
    from .analysis import analyze_scenario
    from .model.scenario import ScenarioError, load_scenario

    try:
        scenario = load_scenario(args.scenario)
    except ScenarioError as exc:
        print(f"cdpr-accuracy: error: {exc}", file=sys.stderr)
        return 2
    if _bad_budget_args(args):
        return 2
    report = analyze_scenario(scenario, alpha=args.alpha,
                              certify=False if args.no_certify else None,
                              max_time=args.max_time, walk=args.walk,
                              max_memory=args.max_memory)
    if args.json:
        print(report.to_json())
    else:
        print(report.format_table())
    if not report.success:
        print(f"cdpr-accuracy: analysis failed: {report.message}", file=sys.stderr)
        return 1
    if report.status == "not_certified":
        return EXIT_NOT_CERTIFIED
    return 0


def _check_positive(name: str, value: float | None) -> str:
    if value is not None and not (math.isfinite(value) and value > 0):
        return f"{name} must be a finite positive number, got {value}"
    return ""


def _bad_budget_args(args: argparse.Namespace) -> bool:
    """Print the error and return True when --alpha, --max-time or --max-memory is not
    positive.
    """
    for name, value in (("--alpha", args.alpha), ("--max-time", args.max_time),
                        ("--max-memory", getattr(args, "max_memory", None))):
        err = _check_positive(name, value)
        if err:
            print(f"cdpr-accuracy: error: {err}", file=sys.stderr)
            return True
    return False


def _cmd_replay(args: argparse.Namespace) -> int:
    from .model.scenario import ScenarioError, load_scenario
    from .replay import ReplayError, replay

    if _bad_budget_args(args):
        return 2
    scenario = None
    if args.scenario:
        try:
            scenario = load_scenario(args.scenario)
        except ScenarioError as exc:
            print(f"cdpr-accuracy: error: {exc}", file=sys.stderr)
            return 2
    try:
        summary = replay(args.input_bag, args.output, scenario=scenario, topic=args.topic,
                         csv_path=args.csv, alpha=args.alpha,
                         certify=False if args.no_certify else None, max_time=args.max_time,
                         storage=args.storage, progress=not args.quiet)
    except ReplayError as exc:
        print(f"cdpr-accuracy: error: {exc}", file=sys.stderr)
        return 2
    counts = ", ".join(f"{k} {v}" for k, v in sorted(summary.by_status.items()))
    print(f"replay: {summary.inputs} samples in, {summary.outputs} results out ({counts}); "
          f"{summary.description_updates} description update(s); {summary.elapsed:.1f} s; "
          f"wrote {args.output}" + (f" and {args.csv}" if args.csv else ""))
    return 0


def _cmd_workspace(args: argparse.Namespace) -> int:
    from pathlib import Path

    from .model.scenario import ScenarioError, load_scenario
    from .workspace import GridError, WorkspaceGrid, analyze_workspace

    if _bad_budget_args(args):
        return 2
    if args.max_depth < 0:
        print(f"cdpr-accuracy: error: --max-depth must be at least 0, got {args.max_depth}",
              file=sys.stderr)
        return 2
    if args.workers is not None and args.workers < 1:
        print(f"cdpr-accuracy: error: --workers must be at least 1, got {args.workers}",
              file=sys.stderr)
        return 2
    try:
        scenario = load_scenario(args.scenario)
        grid = WorkspaceGrid.parse(args.grid, scenario.robot.dof_names)
    except (ScenarioError, GridError) as exc:
        print(f"cdpr-accuracy: error: {exc}", file=sys.stderr)
        return 2
    if scenario.nominal.redundancy is None:
        print("cdpr-accuracy: error: the workspace needs an IK redundancy resolution "
              "(nominal.inverse_kinematics) in the scenario", file=sys.stderr)
        return 2
    out = Path(args.output)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        print(f"cdpr-accuracy: error: cannot create {out}: {exc.strerror}", file=sys.stderr)
        return 2
    bar = None
    if not args.quiet:
        from tqdm import tqdm

        bar = tqdm(total=grid.size, unit="cell", desc="workspace", file=sys.stderr)

    def progress(done: int, total: int) -> None:
        if bar is not None:
            bar.update(done - bar.n)

    # the first Ctrl-C (SIGINT) stops after the running cells and writes what is done;
    # a second one aborts at once
    interrupted: list[int] = []

    def on_sigint(signum, frame) -> None:
        if interrupted:
            raise KeyboardInterrupt
        interrupted.append(signum)
        print("\ncdpr-accuracy: interrupted: finishing the running cells, then writing "
              "the results so far (Ctrl-C again to abort)", file=sys.stderr)

    old_handler = signal.signal(signal.SIGINT, on_sigint)
    try:
        result = analyze_workspace(scenario, grid, alpha=args.alpha,
                                   certify=False if args.no_certify else None,
                                   max_time=args.max_time, workers=args.workers,
                                   scheduler=args.scheduler, progress=progress,
                                   cancel=lambda: bool(interrupted), cells=args.cells,
                                   max_depth=args.max_depth)
    except ValueError as exc:
        print(f"cdpr-accuracy: error: {exc}", file=sys.stderr)
        return 2
    finally:
        signal.signal(signal.SIGINT, old_handler)
        if bar is not None:
            bar.close()
    paths = [out / "workspace.csv", out / "workspace.json", out / "workspace.png"]
    result.write_csv(paths[0])
    result.write_json(paths[1])
    result.plot(paths[2])
    print(result.summary())
    print("wrote " + ", ".join(str(p) for p in paths))
    if result.canceled:
        print("cdpr-accuracy: interrupted: the cells not run are marked canceled",
              file=sys.stderr)
        return 130
    if not result.success:
        print(f"cdpr-accuracy: {result.n_failed} of {len(result.cells)} cells failed "
              "(see the outputs for the reasons)", file=sys.stderr)
        return 1
    return 0


def _cmd_warmup(args: argparse.Namespace) -> int:
    """Compile (first run after an install) or load every compiled kernel."""
    import time

    from .certify.compiled_cable import cache_directories
    from .certify.warmup import warm_kernels

    t0 = time.perf_counter()
    times = warm_kernels()
    for name, sec in times.items():
        print(f"{name:16s} {sec:8.3f} s")
    print(f"{'total':16s} {time.perf_counter() - t0:8.3f} s; cache: "
          + ", ".join(sorted(cache_directories())))
    return 0


def _batch_options(p: argparse.ArgumentParser, unit: str) -> None:
    """--no-certify, --alpha, --max-time and --quiet of the commands that analyse many
    inputs (replay: per sample, workspace: per cell).
    """
    p.add_argument("--no-certify", action="store_true", help="step-1 estimates only")
    p.add_argument("--alpha", type=float, default=None, help="accuracy of the bounds")
    p.add_argument("--max-time", type=float, default=None,
                   help=f"time budget of step 1 and of step 2 per {unit} (s)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="cdpr-accuracy",
        description="Guaranteed pose-error and tension bounds of cable-driven parallel "
                    "robots with uncertain cable modulus and rest lengths.")
    from .model import defaults
    from .model.version import __version__

    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("analyze", help="analyse the scenario of a YAML file")
    p.add_argument("scenario", help="scenario YAML file (see README: Scenario file)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--no-certify", action="store_true",
                   help="skip step 2 (interval verification); report step-1 estimates")
    p.add_argument("--alpha", type=float, default=None,
                   help="accuracy of the certified bounds (m, rad, N); default: the "
                        "scenario's analysis.alpha")
    p.add_argument("--max-time", type=float, default=None,
                   help="time budget of step 2 in seconds (sides not proven within it are "
                        "reported as not certified); default: the scenario's "
                        "analysis.max_time")
    p.add_argument("--max-memory", type=float, default=None,
                   help="memory (MiB) the analysis may add to the process; beyond it the "
                        "run stops and the open sides are not certified; default: the "
                        "scenario's analysis.max_memory (2048)")
    p.add_argument("--walk", choices=("auto", "all", "predicted"), default=None,
                   help="step-1 strategy: every status code, or only the predicted "
                        "extremal ones (first-order signs + 1-flip local search); "
                        "default: the scenario's analysis.walk (auto: all up to 2^12 codes)")
    p.set_defaults(func=_cmd_analyze)
    r = sub.add_parser("replay", help="analyse every JointState sample of a rosbag2 bag "
                                      "and write the results as a new bag (and a CSV)")
    r.add_argument("input_bag", help="rosbag2 bag directory (MCAP or sqlite3)")
    r.add_argument("--output", required=True, help="output bag directory (must not exist)")
    r.add_argument("--scenario", default=None,
                   help="robot description (scenario YAML); default: the bag's "
                        "/robot_parameters messages")
    r.add_argument("--csv", default=None, help="also write one CSV row per input sample")
    r.add_argument("--topic", default="/cable_lengths",
                   help="JointState topic of the cable lengths (default /cable_lengths)")
    r.add_argument("--storage", choices=("mcap", "sqlite3"), default="mcap",
                   help="storage of the output bag (default mcap)")
    _batch_options(r, "sample")
    r.set_defaults(func=_cmd_replay)
    w = sub.add_parser("workspace", help="certify the error bounds over a grid of nominal "
                                         "poses (CSV, JSON and PNG in an output directory)")
    w.add_argument("scenario", help="scenario YAML file (robot, uncertainty, IK redundancy "
                                    "resolution; its nominal pose fills the components "
                                    "not gridded)")
    w.add_argument("--grid", required=True,
                   help="pose components to grid, name=lower:upper:count, comma-separated, "
                        "e.g. x=-0.2:0.2:5,z=-0.4:0:3 (m, rad)")
    w.add_argument("--output", required=True,
                   help="output directory (workspace.csv, workspace.json, workspace.png)")
    w.add_argument("--workers", type=int, default=None,
                   help="local process pool size (default: the CPU count; 1: no pool)")
    w.add_argument("--scheduler", default=None,
                   help="run the cells on a Dask distributed cluster at this scheduler "
                        "address (e.g. tcp://10.0.0.5:8786) instead of a local pool")
    w.add_argument("--cells", action="store_true",
                   help="certify every pose of each grid cell (the box half a spacing "
                        "around each grid point), not only the grid points; needs an IK "
                        "resolution that fixes values")
    w.add_argument("--max-depth", type=int, default=defaults.CELL_MAX_DEPTH,
                   help="with --cells: split a cell not certified in 2 along each gridded "
                        f"axis up to this many times (default {defaults.CELL_MAX_DEPTH})")
    _batch_options(w, "cell")
    w.set_defaults(func=_cmd_workspace)
    k = sub.add_parser("warmup", help="compile (first run after an install, about 40 s) or "
                                      "load the compiled kernels, and say where they are "
                                      "cached")
    k.set_defaults(func=_cmd_warmup)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run ``cdpr-accuracy`` with ``argv`` (default: the process arguments); the exit status."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        code = args.func(args)
        sys.stdout.flush()              # a closed pipe shows here, not at exit
        return code
    except MemoryError:
        print("cdpr-accuracy: error: out of memory (the system refused an allocation); "
              "lower analysis.max_memory or the uncertainty, or free memory",
              file=sys.stderr)
        return 1
    except BrokenPipeError:
        # the reader went away (`cdpr-accuracy analyze ... | head`): stop quietly, as
        # a program ended by SIGPIPE does; stdout goes to /dev/null so that the
        # interpreter's final flush does not raise again
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 128 + 13


if __name__ == "__main__":
    sys.exit(main())
