"""Formations: each follower's slot (l_d, psi_d) relative to the leader or another follower.

A slot puts a follower's controlled point at distance ``l_d`` and bearing ``psi_d`` from its
reference fish: ``psi`` is measured from the reference's heading, counter-clockwise, so a
follower straight behind has psi_d = pi (the convention of Desai et al.'s l-psi control).
Presets: ``column`` (the paper's; a chain, each follower behind the one before), ``line``
(abreast of the leader, right and left in turn), ``wedge`` (a V: each side a chain behind the
leader at +-angle from straight behind) and ``diamond`` (a diamond lattice behind the leader).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from .errors import ScenarioError

if TYPE_CHECKING:  # the scenario module builds formations while it validates a file
    from .config import FormationSettings

__all__ = ["Formation", "build_formation", "check_formation"]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


@dataclass(frozen=True)
class Formation:
    """Slots of the followers 1..m: ``reference[k]`` (0 = leader), ``distance[k]`` = l_d,
    ``bearing[k]`` = psi_d in radians, for follower k + 1."""

    reference: IntArray
    distance: FloatArray
    bearing: FloatArray

    @property
    def followers(self) -> int:
        return len(self.reference)

    def nominal_positions(
        self, leader_pose: tuple[float, float, float] = (0.0, 0.0, 0.0), control_offset: float = 0.0
    ) -> FloatArray:
        """Body centres of all fish (leader first) when every fish holds its slot and swims
        with the leader's heading: shape (m + 1, 2)."""
        x, y, heading = leader_pose
        points = np.zeros((self.followers + 1, 2))
        points[0] = (x, y)
        back_x, back_y = control_offset * math.cos(heading), control_offset * math.sin(heading)
        for k in range(self.followers):
            reference, distance = self.reference[k], self.distance[k]
            angle = heading + self.bearing[k]
            points[k + 1, 0] = points[reference, 0] + distance * math.cos(angle) - back_x
            points[k + 1, 1] = points[reference, 1] + distance * math.sin(angle) - back_y
        return points

    @property
    def at_origin(self) -> FloatArray:
        """:meth:`nominal_positions` of a leader at the origin heading along x (a copy of
        those worked out once: arrays a kernel takes must stay writable, or numba compiles
        it again for read-only ones)."""
        return self._at_origin.copy()

    @functools.cached_property
    def _at_origin(self) -> FloatArray:
        return self.nominal_positions()

    def trail_distances(self) -> FloatArray:
        """How far behind the leader, along its trail, each follower sits when squeezed into
        single file: followers in order of their distance behind, one spacing apart."""
        behind = -self.at_origin[1:, 0]
        order = np.argsort(behind, kind="stable")
        spacing = float(np.min(self.distance)) if self.followers else 0.0
        out = np.empty(self.followers)
        out[order] = spacing * (1 + np.arange(self.followers))
        return out


def _diamond_lattice(m: int) -> list[tuple[int, int]]:
    """The first ``m`` lattice points (i, j) behind the leader (i steps back-left, j back-right)
    in the order of the rows i + j = 1, 2, ..., each row by i: ``m`` of
    ``sorted(((i, j) ... if 0 < i + j), key=lambda ij: (ij[0] + ij[1], ij[0]))``, without
    sorting the (m + 1)^2 candidates."""
    lattice: list[tuple[int, int]] = []
    row = 0
    while len(lattice) < m:
        row += 1
        lattice.extend((i, row - i) for i in range(row + 1))
    return lattice[:m]


def build_formation(settings: FormationSettings, fish_length: float) -> Formation:
    """The slots of ``settings``; the default spacing is 1.5 body lengths."""
    spacing = settings.spacing if settings.spacing is not None else 1.5 * fish_length
    m = settings.followers
    reference = np.zeros(m, dtype=np.int64)
    distance = np.full(m, spacing)
    bearing = np.full(m, math.pi)
    if settings.shape == "column":
        reference[:] = np.arange(m)  # follower k + 1 behind fish k
    elif settings.shape == "line":
        for k in range(m):
            rank = k // 2 + 1
            side = -1.0 if k % 2 == 0 else 1.0  # right first, then left
            distance[k] = spacing * rank
            bearing[k] = side * math.pi / 2
    elif settings.shape == "wedge":
        half = math.radians(settings.angle)
        for k in range(m):
            side = 1.0 if k % 2 == 0 else -1.0  # left, right, left, ...
            reference[k] = 0 if k < 2 else k - 1  # each side a chain (k - 1 is 1-based k - 2)
            bearing[k] = math.pi - side * half
    elif settings.shape == "diamond":
        lattice = _diamond_lattice(m)
        step = spacing / math.sqrt(2.0)
        for k, (i, j) in enumerate(lattice):
            # i steps back-left, j steps back-right
            dx, dy = -(i + j) * step, (i - j) * step
            distance[k] = math.hypot(dx, dy)
            bearing[k] = math.atan2(dy, dx)
    else:
        for k, slot in enumerate(settings.slots):
            reference[k] = slot.reference
            distance[k] = slot.distance
            bearing[k] = math.radians(slot.bearing)
    return Formation(reference=reference, distance=distance, bearing=bearing)


def check_formation(formation: Formation, radius: float, margin: float, source: str) -> None:
    """Reject a formation whose fish would touch each other while holding their slots."""
    points = formation.at_origin
    gaps = np.hypot(*(points[:, None, :] - points[None, :, :]).transpose(2, 0, 1))
    np.fill_diagonal(gaps, np.inf)
    i, j = np.unravel_index(int(np.argmin(gaps)), gaps.shape)
    least = 2 * radius + margin
    if gaps[i, j] < least:
        names = ["the leader" if n == 0 else f"follower {n}" for n in sorted((int(i), int(j)))]
        raise ScenarioError(
            f"{source}: formation: {names[0]} and {names[1]} would be {gaps[i, j]:.3g} apart, "
            f"less than two fish radii plus the safety margin ({least:.3g}): raise "
            "formation.spacing"
        )
