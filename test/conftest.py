"""Suite-wide guard: every test runs in IEEE round-to-nearest.

``import codac`` switches the process to round-upward (FE_UPWARD). The interval
module is correct in every rounding mode, but the float solvers, ``repr(float)``
(hence JSON output) and the reference numbers assume round-to-nearest, so the mode
is restored after collection and before every test.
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


def restore_round_to_nearest() -> None:
    _LIBM.fesetround(FE_TONEAREST)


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
