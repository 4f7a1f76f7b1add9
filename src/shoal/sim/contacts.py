"""Exact collision checks: fish are discs; touching an obstacle, a wall or another fish counts.

Every new contact is reported once (a long contact is one contact); pairs of fish are found by
sweep and prune along the school's longer axis (:func:`sweep_order`), which the safety stages
reuse.
"""

from __future__ import annotations

from typing import Any

import numba
import numpy as np

from ..compiling import BoundKernel, inner_kernel
from .arrays import spread
from .bundles import ContactMemory, FloatArray, IntArray, SweepIndex
from .state import Setup, Step
from .world import ObstacleArrays, point_gap

__all__ = ["ContactStage", "contacts", "sweep_order"]


@inner_kernel
def sweep_order(pose: FloatArray, order: IntArray, axis: IntArray) -> None:  # pragma: no cover
    """Sort the fish along the school's longer axis, for sweep-and-prune pair tests, in place.

    ``order`` (n,) is the order of the step before and ``axis`` (1,) its axis (0 = x, 1 = y);
    the axis changes only once the other spread is 1.5 times wider. Insertion sort: between
    steps the order hardly changes, so this costs about n comparisons.
    """
    spread_x, spread_y = spread(pose[:, 0]), spread(pose[:, 1])
    if axis[0] == 0 and spread_y > 1.5 * spread_x:
        axis[0] = 1
    elif axis[0] == 1 and spread_x > 1.5 * spread_y:
        axis[0] = 0
    key = pose[:, axis[0]]
    for a in range(1, order.shape[0]):
        fish = order[a]
        b = a - 1
        while b >= 0 and key[order[b]] > key[fish]:
            order[b + 1] = order[b]
            b -= 1
        order[b + 1] = fish


@inner_kernel
def _obstacle_contacts(
    pose: FloatArray, radius: float, world: ObstacleArrays, memory: ContactMemory
) -> int:  # pragma: no cover - compiled
    """Fish newly touching an obstacle or wall, into ``memory.hit_obstacle``; how many."""
    n_obstacle = 0
    for i in range(pose.shape[0]):
        gap, which = point_gap(pose[i, 0], pose[i, 1], world)
        now = gap <= radius
        if now and not memory.touching_obstacle[i]:
            memory.hit_obstacle[n_obstacle, 0] = i
            memory.hit_obstacle[n_obstacle, 1] = which
            n_obstacle += 1
        memory.touching_obstacle[i] = now
    return n_obstacle


@inner_kernel
def _pair_contacts(
    pose: FloatArray, radius: float, memory: ContactMemory, order: IntArray, axis: int
) -> int:  # pragma: no cover - compiled
    """Pairs of fish newly touching, into ``memory.hit_pair`` (rows i < j); how many.

    Pairs touching now are marked 2 (new ones reported), then those of the step before no
    longer touching go 1 -> 0, then the list is made anew (2 -> 1)."""
    n = pose.shape[0]
    touching_fish, touching_pairs, hit_pair = (
        memory.touching_fish,
        memory.touching_pairs,
        memory.hit_pair,
    )
    limit = 2.0 * radius
    n_new = 0
    for a in range(n):
        for b in range(a + 1, n):
            p, r = order[a], order[b]
            if pose[r, axis] - pose[p, axis] > limit:
                break
            dx, dy = pose[r, 0] - pose[p, 0], pose[r, 1] - pose[p, 1]
            if dx * dx + dy * dy <= limit * limit:
                i, j = min(p, r), max(p, r)
                if touching_fish[i, j] == 0 and n_new < hit_pair.shape[0]:
                    hit_pair[n_new, 0], hit_pair[n_new, 1] = i, j
                    n_new += 1
                touching_fish[i, j] = 2
    q = 0
    while q < touching_pairs.shape[0] and touching_pairs[q, 0] >= 0:
        i, j = touching_pairs[q, 0], touching_pairs[q, 1]
        if touching_fish[i, j] == 1:
            touching_fish[i, j] = 0
        q += 1
    q = 0
    for a in range(n):
        for b in range(a + 1, n):
            p, r = order[a], order[b]
            if pose[r, axis] - pose[p, axis] > limit:
                break
            i, j = min(p, r), max(p, r)
            if touching_fish[i, j] == 2:
                touching_fish[i, j] = 1
                touching_pairs[q, 0], touching_pairs[q, 1] = i, j
                q += 1
    if q < touching_pairs.shape[0]:
        touching_pairs[q] = -1
    return n_new


@numba.njit(cache=True)
def contacts(
    pose: FloatArray,
    radius: float,
    world: ObstacleArrays,
    memory: ContactMemory,
    sweep: SweepIndex,
) -> tuple[int, int]:  # pragma: no cover - compiled
    """New contacts this step (fish are discs of ``radius``; touching counts).

    ``memory`` holds who touched what the step before and is updated in place (see
    :class:`~shoal.sim.bundles.ContactMemory`). Returns how many fish newly touch an obstacle
    or wall, and how many pairs of fish newly touch. ``sweep`` is first brought up to date for
    this pose (see :func:`sweep_order`).
    """
    sweep_order(pose, sweep.order, sweep.axis)
    n_obstacle = _obstacle_contacts(pose, radius, world, memory)
    return n_obstacle, _pair_contacts(pose, radius, memory, sweep.order, sweep.axis[0])


class ContactStage:
    """Stage: the exact collision checks of the school where it is now (see :func:`contacts`).

    ``collisions`` lists every new contact as (time, fish, what): ``"obstacle k"``, ``"wall"``
    or ``"fish j"``.
    """

    name = "contacts"

    def __init__(self, setup: Setup) -> None:
        self.setup = setup
        self._contacts = BoundKernel(contacts, self.kernel_arguments)
        self.reset(setup)

    def reset(self, setup: Setup) -> None:
        n = setup.n_fish
        self.memory = ContactMemory(
            touching_obstacle=np.zeros(n, dtype=bool),
            touching_fish=np.zeros((n, n), dtype=np.int8),
            touching_pairs=np.full((n * n, 2), -1, dtype=np.int64),
            hit_obstacle=np.zeros((n, 2), dtype=np.int64),
            hit_pair=np.zeros((n * n, 2), dtype=np.int64),
        )
        self.collisions: list[tuple[float, int, str]] = []

    def kernel_arguments(self, step: Step) -> tuple[Any, ...]:
        """What :func:`contacts` takes from ``step`` and this stage (the numbers that
        change from step to step are given at each call)."""
        return (step.now.pose, self.setup.fish.radius, self.setup.world, self.memory, step.sweep)

    def __call__(self, step: Step) -> None:
        self.take(step, *self._contacts(step))

    def take(self, step: Step, n_hits: int, n_pairs: int) -> None:
        """What :func:`contacts` found this step (how many new contacts with obstacles and
        walls, and between fish, listed in the memory): listed in ``collisions``."""
        setup = self.setup
        if n_hits or n_pairs:
            for i, which in self.memory.hit_obstacle[:n_hits]:
                self.collisions.append((step.time, int(i), setup.world.describe(int(which))))
            for i, j in self.memory.hit_pair[:n_pairs]:
                self.collisions.append((step.time, int(i), f"fish {int(j)}"))
