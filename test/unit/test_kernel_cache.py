"""The compiled kernels' disk cache: in the package when its directory is writable, in
the user cache directory when it is not (an installed package), and read back by the
next process. Slow: each cold process compiles a kernel (about 15 s)."""

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[2] / "cdpr_accuracy"
PROBE = """
import json
import numpy as np
from cdpr_accuracy.certify.warmup import _robot
from cdpr_accuracy.kinematics import compiled
from cdpr_accuracy.model.parameters import ParameterSpace
from cdpr_accuracy.model.robot import UncertaintyModel
robot = _robot()
space = ParameterSpace(robot, UncertaintyModel(np.tile([4e6, 5e6], (4, 1)), np.zeros(4)),
                       np.full(4, 1.3), robot.young_moduli)
y = np.array([[0.0, -0.2, 0.0, 10.0, 10.0, 10.0, 10.0, -20.0, -20.0, 10.0, 10.0]])
compiled.newton(compiled.geometry(robot, space), y, space.nominal_vector()[None], 1e-13, 2)
st = compiled._newton_batch.stats
print(json.dumps({"hits": sum(st.cache_hits.values()), "misses": sum(st.cache_misses.values()),
                  "path": str(compiled._newton_batch._cache._cache_path)}))
"""


def _read_only(path: Path) -> None:
    """Make ``path`` unwritable, for root too (an immutable directory)."""
    if os.geteuid() != 0:
        path.chmod(0o555)
        return
    done = subprocess.run(["chattr", "+i", str(path)], capture_output=True, text=True)
    if done.returncode != 0:
        pytest.fail(f"cannot make {path} read-only as root: {done.stderr}")


def _run(tree: Path, home: Path) -> dict:
    import json

    env = {k: v for k, v in os.environ.items() if not k.startswith("NUMBA_")}
    env.update(HOME=str(home), PYTHONPATH=str(tree), PYTHONDONTWRITEBYTECODE="1",
               XDG_CACHE_HOME=str(home / ".cache"))
    out = subprocess.run([sys.executable, "-c", PROBE], cwd=home, env=env, capture_output=True,
                         text=True, timeout=600)
    assert out.returncode == 0, out.stderr
    return json.loads(out.stdout.strip().splitlines()[-1])


def _site(tmp_path: Path) -> tuple[Path, Path]:
    """A copy of the package without caches (``site``) and an empty home."""
    tree, home = tmp_path / "site", tmp_path / "home"
    home.mkdir()
    shutil.copytree(PACKAGE, tree / "cdpr_accuracy",
                    ignore=shutil.ignore_patterns("__pycache__"))
    return tree, home


@pytest.mark.slow
def test_read_only_package_caches_in_the_user_cache_directory(tmp_path):
    tree, home = _site(tmp_path)
    cache_dirs = []
    for sub in ("kinematics", "certify", "certify/interval"):
        d = tree / "cdpr_accuracy" / sub / "__pycache__"
        d.mkdir()
        _read_only(d)
        cache_dirs.append(d)
    try:
        first = _run(tree, home)
        second = _run(tree, home)
    finally:
        for d in cache_dirs:
            if os.geteuid() == 0:
                subprocess.run(["chattr", "-i", str(d)], check=False)
            else:
                d.chmod(0o755)
    user_cache = home / ".cache" / "numba"
    assert first["misses"] >= 1 and first["hits"] == 0
    assert second["hits"] >= 1 and second["misses"] == 0
    assert Path(first["path"]).is_relative_to(user_cache)
    assert any(user_cache.rglob("*.nbi"))
    written = [p.name for d in cache_dirs for p in d.iterdir()]
    assert not written, written                               # nothing in the package


def _compiled_then_loaded(tmp_path):
    """A fresh copy of the package (``_site``) run twice: the first run compiles the
    probed kernel, the second loads it from the cache. Returns (tree, home, first)."""
    tree, home = _site(tmp_path)
    first = _run(tree, home)
    second = _run(tree, home)
    assert first["misses"] >= 1 and second["hits"] >= 1 and second["misses"] == 0
    return tree, home, first


@pytest.mark.slow
def test_writable_package_caches_next_to_its_modules(tmp_path):
    tree, home, first = _compiled_then_loaded(tmp_path)
    assert Path(first["path"]) == tree / "cdpr_accuracy" / "kinematics" / "__pycache__"
    assert not (home / ".cache" / "numba").exists()


# -- stale callee caches (numba keys a kernel on its own source file only) ----------------
def test_kernel_modules_list_every_module_with_kernels():
    from cdpr_accuracy.model.kernel_cache import KERNEL_MODULES

    found = sorted(str(p.relative_to(PACKAGE)) for p in PACKAGE.rglob("*.py")
                   if ("from numba import" in p.read_text()
                       or "import numba\n" in p.read_text())
                   and p.name != "kernel_cache.py")
    assert sorted(KERNEL_MODULES) == found


def test_refresh_directory_removes_the_stale_kernels_of_its_modules(tmp_path):
    from cdpr_accuracy.model.kernel_cache import STAMP, refresh_directory

    def files(*names):
        for n in names:
            (tmp_path / n).write_text("x")

    files("pairs.add-34.py312.nbi", "pairs.add-34.py312.1.nbc", "other.f-1.py312.nbi",
          "pairs.py")
    assert refresh_directory(tmp_path, "aaa", ("pairs", "scalar"))          # no stamp yet
    left = sorted(p.name for p in tmp_path.iterdir())
    assert left == sorted(["other.f-1.py312.nbi", "pairs.py", STAMP])
    files("pairs.add-34.py312.nbi")
    assert not refresh_directory(tmp_path, "aaa", ("pairs",))               # fresh: kept
    assert (tmp_path / "pairs.add-34.py312.nbi").exists()
    assert refresh_directory(tmp_path, "bbb", ("pairs",))                   # changed: gone
    assert not (tmp_path / "pairs.add-34.py312.nbi").exists()
    assert (tmp_path / STAMP).read_text().strip() == "bbb"
    # a directory that does not exist yet is created with its stamp (the caches that
    # numba writes next are then fresh, not wiped by the next process)
    new = tmp_path / "sub" / "__pycache__"
    assert refresh_directory(new, "ccc", ("pairs",))
    assert (new / STAMP).read_text().strip() == "ccc"


@pytest.mark.slow
def test_a_change_of_another_kernel_module_recompiles_the_callers(tmp_path):
    tree, home, _ = _compiled_then_loaded(tmp_path)
    # change a module the probed kernel does not live in: its cache must not be reused
    pairs = tree / "cdpr_accuracy" / "certify" / "interval" / "pairs.py"
    pairs.write_text(pairs.read_text() + "\n# changed\n")
    third = _run(tree, home)
    assert third["misses"] >= 1 and third["hits"] == 0
    fourth = _run(tree, home)
    assert fourth["hits"] >= 1 and fourth["misses"] == 0
