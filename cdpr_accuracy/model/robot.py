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
           "SPATIAL_DOF_NAMES", "WRENCH_NAMES"]

PLANAR_DOF_NAMES = ("x", "z", "theta")
SPATIAL_DOF_NAMES = ("x", "y", "z", "rx", "ry", "rz")
#: parameter names of the components of the external wrench (world frame)
WRENCH_NAMES = ("Fx_ext", "Fy_ext", "Fz_ext", "Mx_ext", "My_ext", "Mz_ext")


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
    #: (6,) the external wrench on the platform besides its weight: force (N, world
    #: frame) applied at the platform frame's origin C, then moment (N m, world frame)
    #: about C; for a planar robot only the x and z forces and the moment about y count
    external_wrench: np.ndarray = field(default_factory=lambda: _frozen(np.zeros(6)),
                                        repr=False)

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
        return replace(out, attachment_radius=self.attachment_radius,
                       external_wrench=self.external_wrench)

    def with_load(self, mass: float, external_wrench) -> RobotModel:
        """Copy with another platform mass (kg) and external wrench (6,) (see
        :attr:`external_wrench`).
        """
        w = np.asarray(external_wrench, dtype=float).reshape(6)
        return replace(self, mass=float(mass), external_wrench=_frozen(w))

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
        return replace(out, attachment_radius=_frozen(radius),
                       external_wrench=self.external_wrench)


@dataclass(frozen=True)
class UncertaintyModel:
    """Uncertain parameters: per-cable modulus ranges (Pa) and rest-length tolerances (m),
    and the range of the platform's mass (kg) and of the external force (N) and moment
    (N m) (docs/method.md §5).

    ``young_modulus_bounds`` is an (n, 2) array ``[lo, hi]``; a cable with ``lo == hi``
    has a certain modulus. ``length_tolerance`` is (n,): the rest length of cable i
    lies in ``[L0_i - tol_i, L0_i + tol_i]``. ``mass_bounds`` (2,) ``[lo, hi]`` or None
    (the robot's mass, certain). ``external_force`` and ``external_moment`` (3, 2)
    ``[lo, hi]`` per world axis (x, y, z; a planar robot uses x, z of the force and y
    of the moment) or None (no external wrench); a component with ``lo == hi`` is
    certain. ``anchor_tolerance`` and ``attachment_tolerance`` (n, 3): +- (m) on each
    coordinate of every anchor (world frame) and attachment (platform frame);
    ``center_of_mass_tolerance`` (3,): +- (m) on the offset of the centre of mass
    from the platform frame's origin; None or 0: certain (a planar robot's y
    components are 0).
    """

    young_modulus_bounds: np.ndarray
    length_tolerance: np.ndarray
    mass_bounds: np.ndarray | None = None
    external_force: np.ndarray | None = None
    external_moment: np.ndarray | None = None
    anchor_tolerance: np.ndarray | None = None
    attachment_tolerance: np.ndarray | None = None
    center_of_mass_tolerance: np.ndarray | None = None

    @property
    def uncertain_moduli(self) -> np.ndarray:
        """Indices of the cables whose modulus range is not a point."""
        b = self.young_modulus_bounds
        return np.flatnonzero(b[:, 1] > b[:, 0])

    @property
    def uncertain_lengths(self) -> np.ndarray:
        """Indices of the cables with a positive rest-length tolerance."""
        return np.flatnonzero(self.length_tolerance > 0.0)

    @property
    def uncertain_mass(self) -> bool:
        """True when the mass range is not a point."""
        return self.mass_bounds is not None and bool(self.mass_bounds[1] > self.mass_bounds[0])

    @property
    def uncertain_wrench(self) -> list[int]:
        """Components (0-5: force x, y, z, moment x, y, z, world frame) whose range is not
        a point (a planar robot's are in its plane: force x, z and moment y).
        """
        out = []
        for k, b in enumerate((self.external_force, self.external_moment)):
            if b is not None:
                out += [3 * k + c for c in range(3) if b[c, 1] > b[c, 0]]
        return out

    def nominal_wrench(self) -> np.ndarray:
        """(6,) the midpoints of the external force and moment ranges (zeros if none)."""
        w = np.zeros(6)
        for k, b in enumerate((self.external_force, self.external_moment)):
            if b is not None:
                w[3 * k:3 * k + 3] = 0.5 * (b[:, 0] + b[:, 1])
        return w

    def geometry_names(self, robot: RobotModel) -> tuple[list[str], list[str]]:
        """Names of the uncertain anchor and attachment coordinates (``A<c>_<cable>``,
        ``B<c>_<cable>``, per cable then coordinate) and of the centre of mass (``G<c>``).
        """
        axes = (0, 2) if robot.planar else (0, 1, 2)
        names = robot.cable_names
        points = [f"{kind}{'xyz'[c]}_{names[i]}"
                  for kind, tol in (("A", self.anchor_tolerance), ("B", self.attachment_tolerance))
                  if tol is not None for i in range(robot.n_cables) for c in axes if tol[i, c] > 0]
        com = ([] if self.center_of_mass_tolerance is None else
               [f"G{'xyz'[c]}" for c in axes if self.center_of_mass_tolerance[c] > 0])
        return points, com

    def parameter_names(self, robot: RobotModel) -> list[str]:
        """Names of the uncertain parameters in code order: ``E_<cable>``, ``L0_<cable>``,
        ``A<c>_<cable>``, ``B<c>_<cable>``, ``mass``, ``G<c>``, ``F<c>_ext``, ``M<c>_ext``
        (c in x, y, z).
        """
        names = robot.cable_names
        points, com = self.geometry_names(robot)
        return ([f"E_{names[i]}" for i in self.uncertain_moduli]
                + [f"L0_{names[i]}" for i in self.uncertain_lengths] + points
                + (["mass"] if self.uncertain_mass else []) + com
                + [WRENCH_NAMES[k] for k in self.uncertain_wrench])

    @property
    def n_parameters(self) -> int:
        """Number of uncertain parameters (a planar robot's y tolerances are 0)."""
        count = (len(self.uncertain_moduli) + len(self.uncertain_lengths)
                 + int(self.uncertain_mass) + len(self.uncertain_wrench))
        for tol in (self.anchor_tolerance, self.attachment_tolerance,
                    self.center_of_mass_tolerance):
            if tol is not None:
                count += int(np.count_nonzero(np.asarray(tol) > 0))
        return count
