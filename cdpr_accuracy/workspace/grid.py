"""The grid of nominal poses of a workspace run, and its text form.

A :class:`WorkspaceGrid` is one :class:`GridAxis` per gridded pose component
(``count`` equally spaced values in ``[lower, upper]``, m for x/y/z, rad for the
orientation components, world frame, z up; docs/method.md section 1); the other
components stay at the scenario's nominal pose. The text form (CLI ``--grid``) is
``name=lower:upper:count`` per component, comma-separated; the ROS action goal gives
the same items as arrays (:func:`cdpr_accuracy.messages.workspace_grid`). A bad
specification raises :class:`GridError` naming the problem.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from itertools import product

import numpy as np
from numpy.typing import ArrayLike

__all__ = ["GridAxis", "GridError", "WorkspaceGrid"]


class GridError(ValueError):
    """A workspace grid specification that cannot be used (the message says why)."""


@dataclass(frozen=True)
class GridAxis:
    """``count`` equally spaced values of pose component ``name`` in [lower, upper]
    (m or rad).
    """

    name: str
    lower: float
    upper: float
    count: int

    def values(self) -> np.ndarray:
        """The ``count`` values, ``lower`` first (only ``lower`` when ``count`` is 1)."""
        if self.count == 1:
            return np.array([self.lower])
        return np.linspace(self.lower, self.upper, self.count)


@dataclass(frozen=True)
class WorkspaceGrid:
    """A grid over some pose components; the other components stay nominal."""

    axes: tuple[GridAxis, ...]

    @classmethod
    def parse(cls, text: str, dof_names: tuple[str, ...]) -> WorkspaceGrid:
        """``"x=-0.2:0.2:5,z=-0.4:0:3"``: per component ``name=lower:upper:count``."""
        if not isinstance(text, str) or not text.strip():
            raise GridError("empty grid: give name=lower:upper:count per pose component, "
                            f"comma-separated (components: {', '.join(dof_names)})")
        axes = []
        for part in text.split(","):
            name, sep, rng = part.strip().partition("=")
            name = name.strip()
            if not sep:
                raise GridError(f"grid item {part.strip()!r}: expected name=lower:upper:count")
            bits = rng.split(":")
            if len(bits) != 3:
                raise GridError(f"grid item {part.strip()!r}: expected name=lower:upper:count")
            try:
                lo, hi = float(bits[0]), float(bits[1])
                count = int(bits[2])
            except ValueError:
                raise GridError(f"grid item {part.strip()!r}: lower and upper must be numbers "
                                "and count an integer") from None
            axes.append((name, lo, hi, count))
        return cls.from_items(axes, dof_names)

    @classmethod
    def from_items(cls, items: Iterable[tuple[str, float, float, int]],
                   dof_names: tuple[str, ...]) -> WorkspaceGrid:
        """From ``(name, lower, upper, count)`` items (validated)."""
        axes = []
        seen = set()
        for name, lo, hi, count in items:
            if name not in dof_names:
                raise GridError(f"grid component {name!r} is not a pose component of this "
                                f"robot ({', '.join(dof_names)})")
            if name in seen:
                raise GridError(f"grid component {name!r} given twice")
            seen.add(name)
            if not (math.isfinite(lo) and math.isfinite(hi)) or lo > hi:
                raise GridError(f"grid component {name!r}: need finite lower <= upper, got "
                                f"{lo:g}:{hi:g}")
            if isinstance(count, bool) or int(count) != count or count < 1:
                raise GridError(f"grid component {name!r}: count must be a positive integer, "
                                f"got {count!r}")
            if count > 1 and lo == hi:
                raise GridError(f"grid component {name!r}: {count} values of an empty range")
            axes.append(GridAxis(name, float(lo), float(hi), int(count)))
        if not axes:
            raise GridError("the grid has no component")
        return cls(tuple(axes))

    @property
    def size(self) -> int:
        """Number of cells (the product of the counts)."""
        return int(np.prod([a.count for a in self.axes]))

    def poses(self, nominal_pose: ArrayLike, dof_names: Sequence[str]) -> np.ndarray:
        """Cell poses (K, dof), the last axis varying fastest."""
        nominal = np.asarray(nominal_pose, dtype=float)
        cols = [dof_names.index(a.name) for a in self.axes]
        out = []
        for values in product(*[a.values() for a in self.axes]):
            p = nominal.copy()
            p[cols] = values
            out.append(p)
        return np.array(out)
