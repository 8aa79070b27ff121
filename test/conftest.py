"""Suite-wide guard: every test runs in the floating-point environment of a plain process.

``import codac`` switches the process to round-upward (FE_UPWARD) and the x87 unit to
53-bit precision. The interval module is correct in every rounding mode, but the
float solvers, ``repr(float)`` (hence JSON output) and the reference numbers assume
round-to-nearest, and the numbers of the node (a process that never imports codac)
are compared bit for bit with the library's in the test process: x87 code in the
linear algebra rounds differently at 53 bits. So the whole environment saved before
``import codac`` (``fegetenv``: rounding mode, x87 control word, MXCSR) is restored
after collection and before every test.
"""

import ctypes
import ctypes.util
import os

import pytest
from hypothesis import settings

# CI runs property-based tests with a fixed seed sequence (reproducible failures);
# local runs explore new examples each time.
settings.register_profile("ci", derandomize=True, print_blob=True)
if os.environ.get("CI"):
    settings.load_profile("ci")

_LIBM = ctypes.CDLL(ctypes.util.find_library("m"))
FE_TONEAREST = 0
# fenv_t (32 bytes on x86-64 glibc, 8 on aarch64), saved before codac is imported
_PLAIN_ENV = ctypes.create_string_buffer(256)
if _LIBM.fegetenv(_PLAIN_ENV) != 0 or _LIBM.fegetround() != FE_TONEAREST:
    raise RuntimeError("the test process does not start in round-to-nearest")


def restore_round_to_nearest() -> None:
    """The floating-point environment of a plain process (round-to-nearest)."""
    _LIBM.fesetenv(_PLAIN_ENV)


# Import codac once, first, and undo its rounding-mode switch before any test module
# is imported: literals such as 0.2219 in a module parsed under FE_UPWARD would
# become the next double up.
import codac  # noqa: E402,F401

restore_round_to_nearest()


def pytest_collection_finish(session):
    restore_round_to_nearest()


@pytest.fixture(autouse=True)
def _round_to_nearest():
    restore_round_to_nearest()
    yield
