"""Whether numpy's transcendental functions are the platform's libm here, and a child
process in which they are (for the tests of bit identity between the compiled kernels
and the numpy core).

The compiled kernels call libm (``math.asinh``, ``math.log1p``); numpy calls libm too,
except on CPUs with AVX-512, where it dispatches its own SIMD versions of ``arcsinh``
and ``log1p`` (within a few ulps of libm; the interval core's ``TRANSCENDENTAL_ULPS``
budget covers both, and the arb checks prove each enclosure on its own). Where they
differ, the claim "bit-identical in round-to-nearest" can only hold with numpy's SIMD
dispatch of those targets turned off (``NPY_DISABLE_CPU_FEATURES``): :func:`rerun`
runs the test there.
"""

from __future__ import annotations

import math
import os
import subprocess
import sys
from functools import cache
from pathlib import Path

import numpy as np

__all__ = ["in_child", "matches_libm", "rerun"]

REPO_ROOT = Path(__file__).resolve().parents[2]
# numpy's dispatch targets whose arcsinh/log1p are not libm's
SIMD_TARGETS = ("X86_V4", "AVX512_SKX", "AVX512_CLX", "AVX512_CNL", "AVX512_ICL",
                "AVX512_SPR")


@cache
def matches_libm() -> bool:
    """True when numpy's arcsinh and log1p equal libm's bit for bit on 20 000 samples
    spread over the ranges the interval cable uses."""
    rng = np.random.default_rng(0)
    x = np.concatenate([rng.uniform(-5.0, 5.0, 10_000), 10.0 ** rng.uniform(-12, 3, 10_000)])
    asinh = np.arcsinh(x)
    log1p = np.log1p(np.abs(x))
    return (all(a == math.asinh(v) for a, v in zip(asinh, x, strict=True))
            and all(a == math.log1p(abs(v)) for a, v in zip(log1p, x, strict=True)))


def _dispatched() -> list[str]:
    """The SIMD targets of :data:`SIMD_TARGETS` that numpy dispatches on this CPU."""
    from numpy._core import _multiarray_umath as umath

    found = getattr(umath, "__cpu_features__", {})
    return [t for t in getattr(umath, "__cpu_dispatch__", []) if t in SIMD_TARGETS
            and found.get(t, False)]


def rerun(nodeid: str) -> None:
    """Run the test ``nodeid`` (``path::name[params]``, from the repository root) in a
    child process whose numpy dispatches none of the AVX-512 targets, and fail with its
    output unless it passes there (where :func:`matches_libm` must hold)."""
    env = dict(os.environ, NPY_DISABLE_CPU_FEATURES=" ".join(_dispatched()),
               CDPR_LIBM_CHILD="1")
    out = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider",
                          nodeid], cwd=REPO_ROOT, env=env, capture_output=True, text=True,
                         timeout=600)
    assert out.returncode == 0 and " passed" in out.stdout, out.stdout[-3000:] + out.stderr
    assert "skipped" not in out.stdout, out.stdout[-3000:]


def in_child() -> bool:
    """True in the child process of :func:`rerun`."""
    return os.environ.get("CDPR_LIBM_CHILD") == "1"
