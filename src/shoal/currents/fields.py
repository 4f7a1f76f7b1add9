"""Current fields: the velocity of the water at any point and time, vectorised over points.

Every field is a callable object ``field(xy, t) -> (n, 2)`` taking points ``xy`` of shape
``(n, 2)`` in world units and a time in seconds, giving the water's velocity in world units per
second. They are built from a scenario's ``[current]`` table by
:func:`shoal.currents.current_field`.

References
----------
.. [1] C. W. Oseen, "Über Wirbelbewegung in einer reibenden Flüssigkeit", Ark. Mat. Astron.
   Fys. 7, 1912; H. Lamb, *Hydrodynamics*, 6th ed., 1932, art. 334a (the Lamb-Oseen vortex).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Protocol

import numpy as np
from numpy.typing import NDArray

if TYPE_CHECKING:  # imported where a grid is built: scipy.interpolate is 0.6 s of an import
    from scipy.interpolate import RegularGridInterpolator

__all__ = ["CurrentField", "GriddedCurrent", "ShearCurrent", "Tide", "UniformCurrent", "Vortex"]

FloatArray = NDArray[np.float64]


class CurrentField(Protocol):
    """What every current field offers."""

    def __call__(self, xy: FloatArray, t: float = 0.0) -> FloatArray:
        """The water's velocity (n, 2) at the points ``xy`` (n, 2) at time ``t``."""
        ...


@dataclass(frozen=True)
class UniformCurrent:
    """The same velocity ``velocity`` = (vx, vy) everywhere."""

    velocity: tuple[float, float]

    def __call__(self, xy: FloatArray, t: float = 0.0) -> FloatArray:
        out = np.empty((len(xy), 2))
        out[:] = self.velocity
        return out


@dataclass(frozen=True)
class Vortex:
    """A Lamb-Oseen vortex [1]_: azimuthal speed ``Gamma / (2 pi r) (1 - exp(-r^2 / r_c^2))``
    about ``center``, counter-clockwise for a positive ``circulation`` Gamma (units^2/s);
    ``core_radius`` r_c is where the speed peaks (at 0.638 Gamma / (2 pi r_c) for r = 1.12 r_c)."""

    center: tuple[float, float]
    circulation: float
    core_radius: float

    def __call__(self, xy: FloatArray, t: float = 0.0) -> FloatArray:
        dx = xy[:, 0] - self.center[0]
        dy = xy[:, 1] - self.center[1]
        r2 = dx * dx + dy * dy
        # Gamma (1 - exp(-r^2/rc^2)) / (2 pi r^2) times (-dy, dx); the limit at r = 0 is 0
        with np.errstate(invalid="ignore", divide="ignore"):
            factor = self.circulation * -np.expm1(-r2 / self.core_radius**2) / (2.0 * math.pi * r2)
        factor = np.where(r2 > 0.0, factor, 0.0)
        return np.stack([-factor * dy, factor * dx], axis=1)


@dataclass(frozen=True)
class ShearCurrent:
    """A river: flow along ``axis`` ("x" or "y") with a parabolic profile across it,
    ``speed * (1 - (s - centre_line)^2 / half_width^2)`` at the cross coordinate s within
    ``half_width`` of ``centre_line``, still water beyond (the laminar channel profile)."""

    axis: str
    speed: float
    centre_line: float
    half_width: float

    def __call__(self, xy: FloatArray, t: float = 0.0) -> FloatArray:
        along, across = (0, 1) if self.axis == "x" else (1, 0)
        s = (xy[:, across] - self.centre_line) / self.half_width
        profile = self.speed * np.maximum(0.0, 1.0 - s * s)
        out = np.zeros((len(xy), 2))
        out[:, along] = profile
        return out


@dataclass(frozen=True)
class GriddedCurrent:
    """A field given at the nodes of a rectangular grid, bilinear between them.

    ``x`` (nx,) and ``y`` (ny,) are increasing node coordinates; ``u``, ``v`` (ny, nx) the
    velocity components at node (y[j], x[i]) in row j, column i. Points outside the grid take
    the nearest edge's value (validation makes sure the grid covers the water).
    """

    x: FloatArray
    y: FloatArray
    u: FloatArray
    v: FloatArray
    source: str
    interpolate: RegularGridInterpolator = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        from scipy.interpolate import RegularGridInterpolator

        stacked = np.stack([self.u.T, self.v.T], axis=-1)  # (nx, ny, 2)
        interpolate = RegularGridInterpolator((self.x, self.y), stacked, method="linear")
        object.__setattr__(self, "interpolate", interpolate)

    def __call__(self, xy: FloatArray, t: float = 0.0) -> FloatArray:
        inside = np.column_stack(
            [np.clip(xy[:, 0], self.x[0], self.x[-1]), np.clip(xy[:, 1], self.y[0], self.y[-1])]
        )
        return np.asarray(self.interpolate(inside), dtype=np.float64)


@dataclass(frozen=True)
class Tide:
    """A field scaled in time by ``1 + amplitude sin(2 pi t / period)`` (a tidal cycle)."""

    field: CurrentField
    amplitude: float
    period: float

    def scale(self, t: float) -> float:
        """The tide's factor at time ``t``."""
        return 1.0 + self.amplitude * math.sin(2.0 * math.pi * t / self.period)

    def __call__(self, xy: FloatArray, t: float = 0.0) -> FloatArray:
        return self.scale(t) * self.field(xy, t)
