"""Check that a refactor does not change any number ``cdpr-accuracy analyze --json`` prints.

Usage::

    python tools/compare_reports.py --base REV [--out DIR] [--case NAME ...]
                                    [--extra-certified] [--current TREE] [--rerun-base]
                                    [--allow-added]

For every shipped scenario ``config/*.yaml`` of the current tree except ``*_node.yaml``
(``--case`` selects some of them by file stem), ``cdpr-accuracy analyze FILE --json`` is run
twice with the same interpreter (``<repo>/.venv/bin/python`` unless ``--python``) and the
same scenario file (the current tree's copy, by absolute path): once with the code of a
detached ``git worktree`` of REV, once with the code of the current working tree (or
``--current TREE``). Each run is ``python -c RUNNER`` with ``cwd=<tree>`` and
``PYTHONPATH=<tree>``; the runner removes setuptools' editable finders (``__editable__*``)
from ``sys.meta_path``/``sys.path_hooks``/``sys.path`` so the venv's editable install of
the checkout cannot supply a module, calls the tree's own console entry point (read from that
tree's ``setup.py``/``setup.cfg``, ``cdpr-accuracy = MODULE:FUNC``; default
``cdpr_accuracy.cli:main``) and afterwards checks that every imported ``cdpr_accuracy*``
module file lies inside that tree. A probe subprocess checks ``cdpr_accuracy.__file__``
of each tree before its first run. Any import from the wrong tree aborts with exit 2.

``--extra-certified`` adds the cases ``cogiro_certified`` and ``ipanema3_certified``:
copies of ``config/cogiro.yaml`` / ``config/ipanema3.yaml`` with ``analysis.certify: true``
(written to ``DIR/inputs/``, the same file for both trees).

Layout of DIR (default ``/tmp/cdpr_compare``): ``DIR/base-<sha12>/`` the worktree of REV
(reused when present), ``DIR/results-<sha12>/<case>.json`` the cached base runs (reused
when the scenario file's SHA-256, the CLI arguments and the interpreter match;
``--rerun-base`` recomputes them), ``DIR/current/<case>.json`` the last current-tree runs
(for inspection), ``DIR/inputs/`` the certified scenario copies.

Comparison of the two JSON objects, recursively: the same keys, the same types (bool, int,
float, str, None, list, dict are distinct), equal bools/ints/strings/None, lists of the same
length, floats equal when ``abs(a - b) <= 1e-12 * max(1, abs(a), abs(b))`` (NaN equals NaN,
inf equals inf of the same sign). The CLI exit codes must match as well.

Excluded values (wall-clock durations; the keys must still be present on both sides):

- ``timings`` (the whole dict: ``nominal``, ``step1``, ``step2``, ``total``);
- ``certificates.<objective>.<min|max>.time``;
- ``verification_stats.elapsed`` and the memory figures ``memory_mib``,
  ``peak_memory_mib``;
- ``continuation_stats.certify_time`` and ``continuation_stats.redo_time`` (the rule:
  any key ``elapsed`` or ending in ``time`` directly inside ``verification_stats`` or
  ``continuation_stats``).

Masked strings: ``message`` and ``certificates.<objective>.<side>.reason`` can embed a
duration (``budget exhausted: 12.34 s (limit 120 s)``); they are compared with every number
directly followed by `` s`` replaced by ``#``. Everything else is compared as is, including
values that depend on a time budget (``certified``, ``budget_exhausted``, box counts).

Exit status: 0 every case OK, 1 some case DIFF (or failed to run / produced no JSON),
2 usage error or an environment that cannot give a valid comparison (bad REV, missing
interpreter, a tree importing another tree's package).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import math
import os
import re
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

REL_TOL = 1e-12
MAX_SHOWN = 20
CERTIFIED_EXTRAS = ("cogiro", "ipanema3")
DEFAULT_ENTRY = "cdpr_accuracy.cli:main"
CACHE_FORMAT = 1

PathT = tuple[str | int, ...]

# Run inside the child: argv = [tree, manifest, entry, *cli_args] (no cli_args: probe only).
RUNNER = r"""
import importlib, json, os, sys
tree, manifest, entry = sys.argv[1:4]
cli_args = sys.argv[4:]
def _editable(obj):
    mod = getattr(obj, "__module__", None) or getattr(type(obj), "__module__", "")
    return str(mod).startswith("__editable__")
sys.meta_path[:] = [f for f in sys.meta_path if not _editable(f)]
sys.path_hooks[:] = [h for h in sys.path_hooks if not _editable(h)]
sys.path[:] = [p for p in sys.path if not str(p).startswith("__editable__")]
sys.path_importer_cache.clear()
root = os.path.realpath(tree)
def _inside(f):
    return bool(f) and os.path.realpath(f).startswith(root + os.sep)
def _file(m):
    f = getattr(m, "__file__", None)
    if f is None:
        locs = getattr(getattr(m, "__spec__", None), "submodule_search_locations", None)
        f = next(iter(locs), None) if locs else None
    return f
info = {"tree": root, "entry": entry, "rc": None}
try:
    import cdpr_accuracy
    info["package_file"] = _file(cdpr_accuracy)
    if cli_args and _inside(info["package_file"]):
        mod_name, func_name = entry.split(":")
        main = getattr(importlib.import_module(mod_name), func_name)
        sys.argv = ["cdpr-accuracy"] + cli_args
        try:
            rc = main()
        except SystemExit as exc:
            rc = exc.code
        if rc is None:
            rc = 0
        elif not isinstance(rc, int):
            print(rc, file=sys.stderr)
            rc = 1
        info["rc"] = rc
finally:
    sys.stdout.flush()
    info["stray_modules"] = {
        name: _file(m) for name, m in list(sys.modules.items())
        if (name == "cdpr_accuracy" or name.startswith("cdpr_accuracy."))
        and _file(m) is not None and not _inside(_file(m))}
    info["n_modules"] = sum(1 for n in sys.modules
                            if n == "cdpr_accuracy" or n.startswith("cdpr_accuracy."))
    with open(manifest, "w") as fh:
        json.dump(info, fh)
sys.exit(info["rc"] if isinstance(info["rc"], int) else 0)
"""

DURATION_RE = re.compile(r"[-+]?\d+(?:\.\d*)?(?:[eE][-+]?\d+)?(?= s\b)")
CERTIFY_FALSE_RE = re.compile(r"(\bcertify\s*:\s*)false\b")


class SetupError(Exception):
    """The comparison cannot be made (exit 2)."""


class UsageError(Exception):
    """Bad command line (exit 2)."""


@dataclass
class Case:
    name: str
    scenario: Path  # the YAML both trees analyse
    shipped: str  # config/<file> it derives from


@dataclass
class RunResult:
    rc: int | None
    stdout: str
    stderr: str
    seconds: float
    cached: bool = False
    error: str = ""  # not run to completion (timeout, ...)


@dataclass
class Comparison:
    floats: int = 0
    max_rel: float = 0.0
    excluded: int = 0
    diffs: list[tuple[str, str, str]] = field(default_factory=list)
    n_diffs: int = 0
    allow_added: bool = False
    added: list[str] = field(default_factory=list)


# -- git / trees -----------------------------------------------------------------------------
def git(repo: Path, *args: str) -> str:
    proc = subprocess.run(["git", "-C", str(repo), *args], capture_output=True, text=True)
    if proc.returncode != 0:
        raise SetupError(f"git {' '.join(args)}: {proc.stderr.strip()}")
    return proc.stdout.strip()


def ensure_worktree(repo: Path, sha: str, path: Path) -> Path:
    """The detached worktree of sha at path (created, or reused when it already is one)."""
    if path.exists():
        try:
            head = git(path, "rev-parse", "HEAD")
            top = Path(git(path, "rev-parse", "--show-toplevel")).resolve()
        except SetupError as exc:
            raise SetupError(f"{path} exists but is not a git worktree ({exc}); "
                             "remove it or choose another --out") from None
        if head != sha or top != path.resolve():
            raise SetupError(f"{path} exists but is a checkout of {head[:12]} (want "
                             f"{sha[:12]}) or not a worktree root; remove it")
    else:
        path.parent.mkdir(parents=True, exist_ok=True)
        proc = subprocess.run(["git", "-C", str(repo), "worktree", "add", "--detach",
                               str(path), sha], capture_output=True, text=True)
        if proc.returncode != 0:  # e.g. registered but deleted by a /tmp cleaner
            git(repo, "worktree", "add", "--force", "--detach", str(path), sha)
    dirty = git(path, "status", "--porcelain", "--untracked-files=no")
    if dirty:
        raise SetupError(f"the base worktree {path} has local changes:\n{dirty}")
    return path.resolve()


def entry_point(tree: Path) -> str:
    """MODULE:FUNC of the console script cdpr-accuracy declared by the tree."""
    pattern = re.compile(r"cdpr-accuracy\s*=\s*([\w.]+\s*:\s*\w+)")
    for name in ("setup.py", "setup.cfg", "pyproject.toml"):
        f = tree / name
        if f.is_file():
            m = pattern.search(f.read_text())
            if m:
                return re.sub(r"\s+", "", m.group(1))
    return DEFAULT_ENTRY


# -- running -----------------------------------------------------------------------------------
def child_env(tree: Path) -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(
        [str(tree)] + [p for p in env.get("PYTHONPATH", "").split(os.pathsep) if p])
    env["PYTHONDONTWRITEBYTECODE"] = "1"  # leave both trees as they are
    env.pop("PYTHONSTARTUP", None)
    return env


def run_tree(python: str, tree: Path, entry: str, cli_args: list[str], manifest: Path,
             timeout: float) -> tuple[RunResult, dict[str, Any]]:
    """Run the tree's CLI (or only the import probe when cli_args is empty)."""
    manifest.unlink(missing_ok=True)
    cmd = [python, "-c", RUNNER, str(tree), str(manifest), entry, *cli_args]
    t0 = time.perf_counter()
    try:
        proc = subprocess.run(cmd, cwd=tree, env=child_env(tree), capture_output=True,
                              text=True, timeout=timeout)
    except subprocess.TimeoutExpired as exc:
        out = exc.stdout.decode() if isinstance(exc.stdout, bytes) else (exc.stdout or "")
        err = exc.stderr.decode() if isinstance(exc.stderr, bytes) else (exc.stderr or "")
        return RunResult(None, out, err, time.perf_counter() - t0,
                         error=f"timeout after {timeout:g} s"), {}
    seconds = time.perf_counter() - t0
    info: dict[str, Any] = {}
    if manifest.is_file():
        info = json.loads(manifest.read_text())
    check_imports(tree, info, proc.stderr)
    return RunResult(proc.returncode, proc.stdout, proc.stderr, seconds), info


def check_imports(tree: Path, info: dict[str, Any], stderr: str) -> None:
    """Fail loudly when the child imported cdpr_accuracy (or a submodule) from elsewhere."""
    if "package_file" not in info:
        raise SetupError(f"could not import cdpr_accuracy from {tree}:\n{tail(stderr)}")
    pkg = info["package_file"]
    if not pkg or not os.path.realpath(pkg).startswith(str(tree) + os.sep):
        raise SetupError(f"the run for {tree} imported cdpr_accuracy from {pkg}")
    if info.get("stray_modules"):
        lines = "\n".join(f"  {k}: {v}" for k, v in sorted(info["stray_modules"].items()))
        raise SetupError(f"the run for {tree} imported modules from another tree:\n{lines}")


def tail(text: str, n: int = 15) -> str:
    return "\n".join(text.rstrip().splitlines()[-n:])


def sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


# -- cases --------------------------------------------------------------------------------------
def certified_copy(src: Path, dst: Path) -> Path:
    """src with analysis.certify: true (exactly one ``certify: false`` replaced)."""
    text = src.read_text()
    new, n = CERTIFY_FALSE_RE.subn(r"\1true", text)
    if n != 1:
        raise SetupError(f"{src}: expected exactly one 'certify: false', found {n}")
    try:
        import yaml
    except ImportError:
        yaml = None
    if yaml is not None:
        want = yaml.safe_load(text)
        want["analysis"]["certify"] = True
        if yaml.safe_load(new) != want:
            raise SetupError(f"{src}: the certify substitution changed more than "
                             "analysis.certify")
    dst.parent.mkdir(parents=True, exist_ok=True)
    if not dst.is_file() or dst.read_text() != new:
        dst.write_text(new)
    return dst.resolve()


def collect_cases(tree: Path, out: Path, extra: bool, wanted: list[str]) -> list[Case]:
    cases = [Case(p.stem, p.resolve(), f"config/{p.name}")
             for p in sorted((tree / "config").glob("*.yaml"))
             if not p.name.endswith("_node.yaml")]
    if extra:
        for stem in CERTIFIED_EXTRAS:
            src = tree / "config" / f"{stem}.yaml"
            if not src.is_file():
                raise SetupError(f"{src} is missing")
            dst = certified_copy(src, out / "inputs" / f"{stem}_certified.yaml")
            cases.append(Case(f"{stem}_certified", dst, f"config/{stem}.yaml"))
    if not wanted:
        return cases
    by_name = {c.name: c for c in cases}
    names = [w.removesuffix(".yaml").removeprefix("config/") for w in wanted]
    unknown = [n for n in names if n not in by_name]
    if unknown:
        raise UsageError(f"unknown case(s) {', '.join(unknown)}; available: "
                         f"{', '.join(by_name)}"
                         + ("" if extra else " (the *_certified ones need --extra-certified)"))
    return [by_name[n] for n in dict.fromkeys(names)]


# -- comparison ---------------------------------------------------------------------------------
def is_excluded(path: PathT) -> bool:
    """Wall-clock durations (see the module docstring)."""
    if path and path[0] == "timings":
        return True
    if len(path) == 4 and path[0] == "certificates" and path[3] == "time":
        return True
    if len(path) == 2 and path[0] in ("verification_stats", "continuation_stats"):
        key = str(path[1])
        return key == "elapsed" or key.endswith("time") or key.endswith("memory_mib")
    return False


def is_masked(path: PathT) -> bool:
    """Strings that may embed a duration."""
    if path == ("message",):
        return True
    return len(path) == 4 and path[0] == "certificates" and path[3] == "reason"


def fmt_path(path: PathT) -> str:
    s = ""
    for p in path:
        s += f"[{p}]" if isinstance(p, int) else (f".{p}" if s else str(p))
    return s or "<root>"


def short(value: Any) -> str:
    text = json.dumps(value) if not isinstance(value, float) else repr(value)
    return text if len(text) <= 120 else text[:117] + "..."


def same_float(a: float, b: float) -> tuple[bool, float]:
    if a == b or (math.isnan(a) and math.isnan(b)):
        return True, 0.0
    if not (math.isfinite(a) and math.isfinite(b)):
        return False, math.inf
    rel = abs(a - b) / max(1.0, abs(a), abs(b))
    return rel <= REL_TOL, rel


def compare(a: Any, b: Any, path: PathT, res: Comparison) -> None:
    def diff(x: str, y: str) -> None:
        res.n_diffs += 1
        if len(res.diffs) < MAX_SHOWN:
            res.diffs.append((fmt_path(path), x, y))

    if is_excluded(path):
        res.excluded += 1
        return
    if type(a) is not type(b):
        diff(f"{type(a).__name__} {short(a)}", f"{type(b).__name__} {short(b)}")
        return
    if isinstance(a, dict):
        for k in a.keys() - b.keys():
            res.n_diffs += 1
            if len(res.diffs) < MAX_SHOWN:
                res.diffs.append((fmt_path((*path, k)), short(a[k]), "<missing>"))
        for k in b.keys() - a.keys():
            if res.allow_added:
                res.added.append(fmt_path((*path, k)))
                continue
            res.n_diffs += 1
            if len(res.diffs) < MAX_SHOWN:
                res.diffs.append((fmt_path((*path, k)), "<missing>", short(b[k])))
        for k in a:
            if k in b:
                compare(a[k], b[k], (*path, k), res)
    elif isinstance(a, list):
        if len(a) != len(b):
            diff(f"list of {len(a)}", f"list of {len(b)}")
            return
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            compare(x, y, (*path, i), res)
    elif isinstance(a, float):
        res.floats += 1
        ok, rel = same_float(a, b)
        res.max_rel = max(res.max_rel, rel)
        if not ok:
            diff(repr(a), f"{b!r}  (rel {rel:.3g})")
    elif isinstance(a, str) and is_masked(path):
        if DURATION_RE.sub("#", a) != DURATION_RE.sub("#", b):
            diff(short(a), short(b))
    elif a != b:
        diff(short(a), short(b))


# -- driver -------------------------------------------------------------------------------------
class Runner:
    """Runs cases in one tree; probes the tree's imports before the first run (after
    ``prepare``, which returns the tree, e.g. makes the worktree)."""

    def __init__(self, label: str, python: str, tree: Path, scratch: Path, timeout: float,
                 prepare: Callable[[], Path] | None = None):
        self.label, self.python, self.tree, self.timeout = label, python, tree, timeout
        self.prepare = prepare
        self.entry = DEFAULT_ENTRY
        self.manifest = scratch / f"manifest-{label}-{os.getpid()}.json"
        self.probed = False

    def probe(self) -> None:
        if self.probed:
            return
        if self.prepare is not None:
            self.tree = self.prepare()
        self.entry = entry_point(self.tree)
        res, info = run_tree(self.python, self.tree, self.entry, [], self.manifest,
                             self.timeout)
        if res.rc != 0:
            raise SetupError(f"import probe of {self.tree} failed:\n{tail(res.stderr)}")
        print(f"{self.label}: {self.tree} (cdpr_accuracy from {info['package_file']}; "
              f"entry {self.entry})", flush=True)
        self.probed = True

    def run(self, cli_args: list[str]) -> RunResult:
        self.probe()
        res, _ = run_tree(self.python, self.tree, self.entry, cli_args, self.manifest,
                          self.timeout)
        self.manifest.unlink(missing_ok=True)
        return res


def cli_args_for(case: Case) -> list[str]:
    return ["analyze", str(case.scenario), "--json"]


def base_result(case: Case, base: Runner, cache_dir: Path, key: dict[str, Any],
                rerun: bool) -> RunResult:
    cache = cache_dir / f"{case.name}.json"
    if not rerun and cache.is_file():
        try:
            data = json.loads(cache.read_text())
        except json.JSONDecodeError:
            data = {}
        if data.get("key") == key:
            return RunResult(data["rc"], data["stdout"], data["stderr"], data["seconds"],
                             cached=True)
    res = base.run(cli_args_for(case))
    if not res.error:  # a timeout is not cached
        cache_dir.mkdir(parents=True, exist_ok=True)
        tmp = cache.with_suffix(".tmp")
        tmp.write_text(json.dumps({"key": key, "rc": res.rc, "stdout": res.stdout,
                                   "stderr": res.stderr, "seconds": res.seconds}))
        tmp.replace(cache)
    return res


def parse_report(res: RunResult, label: str) -> tuple[Any, str]:
    if res.error:
        return None, f"{label}: {res.error}"
    try:
        return json.loads(res.stdout), ""
    except json.JSONDecodeError:
        return None, (f"{label}: no JSON on stdout (exit code {res.rc}); stderr:\n"
                      + tail(res.stderr))


def compare_case(case: Case, base_res: RunResult, cur_res: RunResult, width: int,
                 allow_added: bool = False) -> bool:
    rc_match = base_res.rc == cur_res.rc and not base_res.error and not cur_res.error
    rc_text = (f"exit code {base_res.rc} == {cur_res.rc} (match)" if rc_match
               else f"exit code base {base_res.rc} != current {cur_res.rc} (MISMATCH)")
    times = (f"[base {base_res.seconds:.1f} s{' cached' if base_res.cached else ''}, "
             f"current {cur_res.seconds:.1f} s]")
    a, err_a = parse_report(base_res, "base")
    b, err_b = parse_report(cur_res, "current")
    if err_a or err_b:
        print(f"{case.name:<{width}}  DIFF  (no comparison)  {rc_text}  {times}")
        for err in (err_a, err_b):
            if err:
                print("    " + err.replace("\n", "\n    "))
        return False
    res = Comparison(allow_added=allow_added)
    compare(a, b, (), res)
    ok = res.n_diffs == 0 and rc_match
    if ok:
        print(f"{case.name:<{width}}  OK  ({res.floats} floats compared, max rel diff "
              f"{res.max_rel:.3g})  {rc_text}  {times}")
        if res.added:
            print(f"    added keys (current only): {', '.join(sorted(set(res.added))[:12])}"
                  + (" ..." if len(set(res.added)) > 12 else ""))
    else:
        print(f"{case.name:<{width}}  DIFF  ({res.n_diffs} differing path(s); {res.floats} "
              f"floats compared, max rel diff {res.max_rel:.3g})  {rc_text}  {times}")
        for p, x, y in res.diffs:
            print(f"    {p}: base {x} | current {y}")
        if res.n_diffs > len(res.diffs):
            print(f"    ... {res.n_diffs - len(res.diffs)} more")
    sys.stdout.flush()
    return ok


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    p = argparse.ArgumentParser(
        description="Run cdpr-accuracy analyze --json on the shipped scenarios with the "
                    "code of REV and of the current tree and compare the reports.")
    p.add_argument("--base", required=True, metavar="REV", help="git revision to compare to")
    p.add_argument("--out", default="/tmp/cdpr_compare", metavar="DIR",
                   help="worktree, cache and output directory (default /tmp/cdpr_compare)")
    p.add_argument("--case", action="append", default=[], metavar="NAME",
                   help="only this case (file stem, e.g. cogiro); repeatable")
    p.add_argument("--extra-certified", action="store_true",
                   help="add cogiro_certified and ipanema3_certified (certify: true)")
    p.add_argument("--current", default=None, metavar="TREE",
                   help="tree to test (default: the working tree of this repository)")
    p.add_argument("--python", default=None,
                   help="interpreter for both trees (default: <repo>/.venv/bin/python)")
    p.add_argument("--rerun-base", action="store_true",
                   help="recompute the base runs even when cached")
    p.add_argument("--allow-added", action="store_true",
                   help="keys present in the current reports only are listed, not DIFFs "
                        "(a report that gained fields)")
    p.add_argument("--timeout", type=float, default=1800.0,
                   help="time limit of one CLI run in seconds (default 1800)")
    return p.parse_args(argv)


def iter_runs(cases: list[Case], base: Runner, cur: Runner, cache_dir: Path,
              cur_dir: Path, python: str, sha: str, rerun: bool
              ) -> Iterator[tuple[Case, RunResult, RunResult]]:
    for case in cases:
        key = {"format": CACHE_FORMAT, "sha": sha, "python": python,
               "args": ["analyze", "<scenario>", "--json"], "scenario": case.shipped,
               "scenario_sha256": sha256(case.scenario)}
        b = base_result(case, base, cache_dir, key, rerun)
        c = cur.run(cli_args_for(case))
        cur_dir.mkdir(parents=True, exist_ok=True)
        (cur_dir / f"{case.name}.json").write_text(c.stdout)
        yield case, b, c


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    script_repo = Path(__file__).resolve().parent
    try:
        repo = Path(git(script_repo, "rev-parse", "--show-toplevel")).resolve()
        current = Path(args.current).resolve() if args.current else repo
        if not (current / "cdpr_accuracy").is_dir():
            raise UsageError(f"{current} has no cdpr_accuracy package")
        python = args.python or str(repo / ".venv" / "bin" / "python")
        if not Path(python).is_file():
            raise SetupError(f"interpreter {python} not found (make bootstrap?)")
        try:
            sha = git(repo, "rev-parse", "--verify", "--quiet", f"{args.base}^{{commit}}")
        except SetupError:
            raise UsageError(f"--base {args.base}: not a commit") from None
        out = Path(args.out).resolve()
        out.mkdir(parents=True, exist_ok=True)
        cases = collect_cases(current, out, args.extra_certified, args.case)
        if not cases:
            raise UsageError(f"no scenario in {current / 'config'}")
        base_tree = out / f"base-{sha[:12]}"
        # the worktree is made (or checked) only when a base run is not cached
        base = Runner("base", python, base_tree, out, args.timeout,
                      prepare=lambda: ensure_worktree(repo, sha, base_tree))
        cur = Runner("current", python, current, out, args.timeout)
        print(f"base {args.base} = {sha[:12]} ({base_tree}); current {current}; "
              f"python {python}", flush=True)
        width = max(len(c.name) for c in cases)
        n_ok = 0
        for case, b, c in iter_runs(cases, base, cur, out / f"results-{sha[:12]}",
                                    out / "current", python, sha, args.rerun_base):
            n_ok += compare_case(case, b, c, width, args.allow_added)
    except UsageError as exc:
        print(f"compare_reports: error: {exc}", file=sys.stderr)
        return 2
    except SetupError as exc:
        print(f"compare_reports: FATAL: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("compare_reports: interrupted", file=sys.stderr)
        return 130
    if n_ok == len(cases):
        print(f"all {len(cases)} case(s) OK")
        return 0
    print(f"{len(cases) - n_ok} of {len(cases)} case(s) DIFF")
    return 1


if __name__ == "__main__":
    sys.exit(main())
