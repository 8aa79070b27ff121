"""The uncertain parameters of a robot and the status codes (docs/method.md §5).

:class:`ParameterSpace` is the box of uncertain moduli ``E_<cable>`` (Pa) and rest
lengths ``L0_<cable>`` (m) around the nominal state. A *status code* is a sign vector
``S in {-1, +1}^m`` (+1: the parameter at its upper bound), stored as an integer whose
bit j is set when ``S_j = +1``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..model.robot import RobotModel, UncertaintyModel

__all__ = ["UncertainParameter", "ParameterSpace"]


@dataclass(frozen=True)
class UncertainParameter:
    """One uncertain parameter: ``kind`` is ``"E"`` (Pa) or ``"L0"`` (m) of ``cable``."""

    name: str
    kind: str
    cable: int
    lower: float
    upper: float


class ParameterSpace:
    """The box of uncertain parameters around nominal rest lengths and moduli.

    ``l0_nominal`` (n,) rest lengths (m); ``e_nominal`` (n,) moduli (Pa) used for the
    cables whose modulus is certain.
    """

    def __init__(self, robot: RobotModel, uncertainty: UncertaintyModel,
                 l0_nominal: np.ndarray, e_nominal: np.ndarray | None = None):
        self.robot = robot
        self.uncertainty = uncertainty
        self.l0_nominal = np.asarray(l0_nominal, dtype=float)
        self.e_nominal = (np.asarray(e_nominal, dtype=float) if e_nominal is not None
                          else uncertainty.young_modulus_bounds[:, 1].copy())
        names = robot.cable_names
        params = []
        bounds = uncertainty.young_modulus_bounds
        for i in uncertainty.uncertain_moduli:
            params.append(UncertainParameter(f"E_{names[i]}", "E", int(i),
                                             float(bounds[i, 0]), float(bounds[i, 1])))
        tol = uncertainty.length_tolerance
        for i in uncertainty.uncertain_lengths:
            params.append(UncertainParameter(f"L0_{names[i]}", "L0", int(i),
                                             float(self.l0_nominal[i] - tol[i]),
                                             float(self.l0_nominal[i] + tol[i])))
        self.parameters = tuple(params)

    @property
    def m(self) -> int:
        """Number of uncertain parameters."""
        return len(self.parameters)

    @property
    def names(self) -> list[str]:
        """Parameter names, in code order (``E_<cable>`` first, then ``L0_<cable>``)."""
        return [p.name for p in self.parameters]

    @property
    def lower(self) -> np.ndarray:
        """Lower bounds (m,) (Pa, m)."""
        return np.array([p.lower for p in self.parameters])

    @property
    def upper(self) -> np.ndarray:
        """Upper bounds (m,) (Pa, m)."""
        return np.array([p.upper for p in self.parameters])

    def signs(self, codes) -> np.ndarray:
        """Sign vectors (B, m) in {-1, +1} of integer codes (B,)."""
        codes = np.asarray(codes, dtype=np.int64).reshape(-1)
        bits = (codes[:, None] >> np.arange(self.m)) & 1
        return (2 * bits - 1).astype(np.int8)

    def values_at_codes(self, codes) -> np.ndarray:
        """Parameter vectors (B, m) at the vertices given by integer codes."""
        s = self.signs(codes)
        return np.where(s > 0, self.upper, self.lower)

    def cable_parameters(self, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Rest lengths (B, n) and moduli (B, n) for parameter vectors p (B, m)."""
        p = np.atleast_2d(np.asarray(p, dtype=float))
        batch = p.shape[0]
        l0 = np.tile(self.l0_nominal, (batch, 1))
        e = np.tile(self.e_nominal, (batch, 1))
        for j, par in enumerate(self.parameters):
            if par.kind == "E":
                e[:, par.cable] = p[:, j]
            else:
                l0[:, par.cable] = p[:, j]
        return l0, e

    def nominal_vector(self) -> np.ndarray:
        """Parameter vector (m,) of the nominal state."""
        return np.array([self.e_nominal[p.cable] if p.kind == "E" else self.l0_nominal[p.cable]
                         for p in self.parameters])
