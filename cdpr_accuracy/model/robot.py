"""Frozen robot description and uncertainty model (the "Model" of a Model/Data split).

Frames (REP-103, docs/method.md §1): world frame with z up; gravity along -z. The platform frame has
its origin at the platform's centre of mass C. A planar robot lives in the
vertical x-z plane of the world frame; internally it is embedded in 3-D with
y = 0 so that one residual serves both kinds of robot.

Pose conventions:
- spatial: ``X = (x, y, z, rx, ry, rz)``, position of C in the world frame (m)
  and the rotation vector (rad) of the platform orientation, ``R = exp([r]x)``;
- planar: ``X = (x, z, theta)``, with ``theta`` the counter-clockwise angle (rad)
  in the x-z plane drawn with x to the right and z up, i.e. a rotation by
  ``-theta`` about the world y axis.

Everything here is immutable: arrays are read-only, so a computation can hold a
snapshot of the description while a new one is loaded.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

__all__ = ["CableSpec", "RobotModel", "UncertaintyModel", "PLANAR_DOF_NAMES",
           "SPATIAL_DOF_NAMES"]

PLANAR_DOF_NAMES = ("x", "z", "theta")
SPATIAL_DOF_NAMES = ("x", "y", "z", "rx", "ry", "rz")


def _frozen(a) -> np.ndarray:
    arr = np.array(a, dtype=float)
    arr.flags.writeable = False
    return arr


@dataclass(frozen=True)
class CableSpec:
    """One cable: winch exit point ``anchor`` (world frame, m), attachment point
    ``attachment`` (platform frame relative to C, m), ``diameter`` (m),
    ``linear_density`` mu (kg/m) and nominal ``young_modulus`` E (Pa).
    """

    name: str
    anchor: np.ndarray
    attachment: np.ndarray
    diameter: float
    linear_density: float
    young_modulus: float

    @property
    def area(self) -> float:
        """Cross-section area ``A0 = pi d^2 / 4`` (m^2)."""
        return float(np.pi * self.diameter ** 2 / 4.0)


@dataclass(frozen=True)
class RobotModel:
    """Immutable description of a cable-driven parallel robot.

    ``anchors``/``attachments`` are (n, 3) arrays in 3-D (y = 0 for planar robots).
    """

    name: str
    planar: bool
    gravity: float
    mass: float
    cables: tuple[CableSpec, ...]
    anchors: np.ndarray = field(repr=False)
    attachments: np.ndarray = field(repr=False)
    areas: np.ndarray = field(repr=False)
    weights: np.ndarray = field(repr=False)
    young_moduli: np.ndarray = field(repr=False)
    #: (n, 3) half-widths (m, >= 0) of boxes around ``attachments`` that hold the true
    #: attachment points (None: exact). Used by the interval model only; the float
    #: model uses ``attachments`` (see :meth:`rotated_attachments`).
    attachment_radius: np.ndarray | None = field(default=None, repr=False)

    @classmethod
    def build(cls, name: str, planar: bool, gravity: float, mass: float,
              cables: list[CableSpec]) -> RobotModel:
        """Assemble the derived arrays. ``cables`` hold 3-D anchor/attachment vectors."""
        return cls(
            name=name, planar=planar, gravity=float(gravity), mass=float(mass),
            cables=tuple(cables),
            anchors=_frozen([c.anchor for c in cables]),
            attachments=_frozen([c.attachment for c in cables]),
            areas=_frozen([c.area for c in cables]),
            weights=_frozen([c.linear_density * gravity for c in cables]),
            young_moduli=_frozen([c.young_modulus for c in cables]),
        )

    @property
    def n_cables(self) -> int:
        """Number of cables n."""
        return len(self.cables)

    @property
    def dof(self) -> int:
        """Degrees of freedom: 3 planar, 6 spatial."""
        return 3 if self.planar else 6

    @property
    def dof_names(self) -> tuple[str, ...]:
        """Pose components: ``x, z, theta`` or ``x, y, z, rx, ry, rz``."""
        return PLANAR_DOF_NAMES if self.planar else SPATIAL_DOF_NAMES

    @property
    def cable_names(self) -> tuple[str, ...]:
        """Cable names, in cable order."""
        return tuple(c.name for c in self.cables)

    def cable_index(self, name: str) -> int:
        """Index of the cable called ``name``; ``KeyError`` naming the known cables."""
        try:
            return self.cable_names.index(name)
        except ValueError:
            raise KeyError(f"unknown cable name {name!r}; known cables: "
                           f"{', '.join(self.cable_names)}") from None

    def replace_moduli(self, young_moduli) -> RobotModel:
        """Copy with other nominal moduli (Pa), one per cable."""
        e = np.asarray(young_moduli, dtype=float)
        cables = [CableSpec(c.name, c.anchor, c.attachment, c.diameter, c.linear_density,
                            float(ei)) for c, ei in zip(self.cables, e, strict=False)]
        out = RobotModel.build(self.name, self.planar, self.gravity, self.mass, cables)
        return replace(out, attachment_radius=self.attachment_radius)

    def rotated_attachments(self, attachments: np.ndarray, radius: np.ndarray
                            ) -> RobotModel:
        """Copy whose attachment points (platform frame, m) are the float ``attachments``
        (n, 3), with the boxes ``attachments +- radius`` holding the exact points (for
        a platform frame turned by a rotation known only to rounding).
        """
        cables = [CableSpec(c.name, c.anchor, np.array(b, dtype=float), c.diameter,
                            c.linear_density, c.young_modulus)
                  for c, b in zip(self.cables, np.asarray(attachments, dtype=float), strict=False)]
        out = RobotModel.build(self.name, self.planar, self.gravity, self.mass, cables)
        return replace(out, attachment_radius=_frozen(radius))


@dataclass(frozen=True)
class UncertaintyModel:
    """Uncertain parameters: per-cable modulus ranges (Pa) and rest-length tolerances (m).

    ``young_modulus_bounds`` is an (n, 2) array ``[lo, hi]``; a cable with ``lo == hi``
    has a certain modulus. ``length_tolerance`` is (n,): the rest length of cable i
    lies in ``[L0_i - tol_i, L0_i + tol_i]``.
    """

    young_modulus_bounds: np.ndarray
    length_tolerance: np.ndarray

    @property
    def uncertain_moduli(self) -> np.ndarray:
        """Indices of the cables whose modulus range is not a point."""
        b = self.young_modulus_bounds
        return np.flatnonzero(b[:, 1] > b[:, 0])

    @property
    def uncertain_lengths(self) -> np.ndarray:
        """Indices of the cables with a positive rest-length tolerance."""
        return np.flatnonzero(self.length_tolerance > 0.0)

    def parameter_names(self, robot: RobotModel) -> list[str]:
        """Names of the uncertain parameters in walk order: ``E_<cable>`` then ``L0_<cable>``."""
        names = robot.cable_names
        return ([f"E_{names[i]}" for i in self.uncertain_moduli]
                + [f"L0_{names[i]}" for i in self.uncertain_lengths])

    @property
    def n_parameters(self) -> int:
        """Number of uncertain parameters (moduli, then rest lengths)."""
        return len(self.uncertain_moduli) + len(self.uncertain_lengths)
