"""The current's stages: followers' commands made good for it, and the water carrying every fish.

* ``current`` (after ``controller``): each follower's command is turned into the one that
  gives its controlled point the velocity over the ground the command would give in still
  water. The point a distance d ahead moves at ``v e + d w n + c`` (e the heading, n its left
  normal, c the current), so the command (v, w) becomes::

      v' = v - c . e,      w' = w - (c . n) / d

  which is exact for the point; the heading then settles where ``v' e`` points along the
  wanted velocity minus c: the fish crabs into the current. Given commands (after it) are
  not changed.
* ``drift`` (after ``fish``): the water moves every fish by ``dt c`` on top of its own
  swimming, with c taken at the middle of the step (second order; exact for a uniform
  current): ``p_mid = p + (p_swum - p) / 2 + dt c(p, t) / 2``, ``c = c(p_mid, t + dt / 2)``.

The leader's pursuit crabs by itself (:func:`shoal.sim.leader.crab`).
"""

from __future__ import annotations

import numpy as np

from ..currents import CurrentField
from .state import Setup, Step

__all__ = ["CompensationStage", "DriftStage"]


class CompensationStage:
    """Stage: the followers' commands made good for the current (see the module)."""

    name = "current"

    def __init__(self, setup: Setup, field: CurrentField) -> None:
        self.field = field
        self.offset = setup.fish.control_offset

    def __call__(self, step: Step) -> None:
        pose = step.now.pose[1:]
        if not len(pose):
            return
        c = self.field(pose[:, :2], step.time)
        cos, sin = np.cos(pose[:, 2]), np.sin(pose[:, 2])
        commands = step.commands
        v = commands.v[1:] - (c[:, 0] * cos + c[:, 1] * sin)
        w = commands.w[1:] - (c[:, 1] * cos - c[:, 0] * sin) / self.offset
        commands.v[1:] = commands.requested_v[1:] = v
        commands.w[1:] = commands.requested_w[1:] = w
        commands.gears_chosen[1:] = False  # the gears are rounded from the new command


class DriftStage:
    """Stage: the water carries every fish (see the module)."""

    name = "drift"

    def __init__(self, setup: Setup, field: CurrentField) -> None:
        self.field = field
        self.dt = setup.dt

    def __call__(self, step: Step) -> None:
        start = step.now.pose[:, :2]
        swum = step.next.pose[:, :2]
        dt, t = self.dt, step.time
        middle = start + 0.5 * (swum - start) + 0.5 * dt * self.field(start, t)
        swum += dt * self.field(middle, t + 0.5 * dt)
