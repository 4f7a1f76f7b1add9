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

import numba
import numpy as np

from ..currents import CurrentField
from ..fish import nearest_gear
from .bundles import Commands, FishModel, FloatArray, GuardRules, IntArray, School
from .guard import GuardStage, holding_water, made_good_command
from .state import Setup, Step
from .world import ObstacleArrays

__all__ = ["CompensationStage", "DriftStage", "FallbackStage", "made_good"]


def made_good(
    v: FloatArray, w: FloatArray, heading: FloatArray, current: FloatArray, offset: float
) -> tuple[FloatArray, FloatArray]:
    """The command (v', w') that gives the controlled point, ``offset`` d ahead, the ground
    velocity ``v e + d w n`` that (v, w) gives it in still water: ``v' = v - c . e``,
    ``w' = w - (c . n) / d`` (e the heading, n its left normal, c the current (n, 2)).
    Unsaturated: the fish model clips it."""
    cos, sin = np.cos(heading), np.sin(heading)
    along = current[:, 0] * cos + current[:, 1] * sin
    across = current[:, 1] * cos - current[:, 0] * sin
    return v - along, w - across / offset


class CompensationStage:
    """Stage: the followers' commands made good for the current (see the module)."""

    name = "current"

    def __init__(self, setup: Setup) -> None:
        self.offset = setup.fish.control_offset

    def __call__(self, step: Step) -> None:
        pose = step.now.pose[1:]
        if not len(pose) or step.water is None:
            return
        commands = step.commands
        c = step.water[1:]
        v, w = made_good(commands.v[1:], commands.w[1:], pose[:, 2], c, self.offset)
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
        now = step.water if step.water is not None else self.field(start, t)
        middle = start + 0.5 * (swum - start) + 0.5 * dt * now
        swum += dt * self.field(middle, t + 0.5 * dt)


class FallbackStage:
    """Stage (after ``guard``): the safety layer's fallbacks made good for the current.

    The reactive layer and the guard stop, slow or turn a fish in still-water terms; in
    moving water a stopped fish would be handed to the current (a river at 0.1 m/s carries a
    fish the guard keeps creeping at 0.02 m/s into the bank downstream). So each fish whose
    command a safety stage replaced (the guard's ``changed``; the reactive layer's ``held``;
    the guard's ``least_bad``: kept only as the least bad when no option was clear) gets the
    command that gives its controlled point the ground velocity of that fallback
    (:func:`made_good`), saturated and in its gears
    (:func:`~shoal.sim.guard.made_good_command`, which the guard's plans in moving water
    assume). A stop becomes holding its place: the offset point's lateral drift is turned
    away, which brings the fish round to face upstream (the only stable heading for
    ``w' = -(c . n) / d``), where ``v' = |c|`` holds it still (a gear-driven fish between the
    two gears either side of it); near an obstacle or a wall it holds its place in the water
    made good for backing away (:func:`~shoal.sim.guard.leave_velocity`). The guard's
    ``changed`` is every fish for which it chose another option than the command, a stop for
    a fish that asked to stop included: its plan was made good, so the step's is too.
    """

    name = "fallback"

    def __init__(self, setup: Setup, guard: GuardStage) -> None:
        self.guard = guard
        self.model = setup.model
        self.world = setup.world

    def __call__(self, step: Step) -> None:
        commands = step.commands
        if step.water is None:
            return
        # called with no fish too: the first step compiles it (shoal.sim.ahead relies on that)
        fish = np.flatnonzero(self.guard.changed | commands.held | self.guard.least_bad)
        make_good(fish, commands, step.now, step.water, self.model, self.guard.rules, self.world)


@numba.njit(cache=True)
def make_good(
    fish: IntArray,
    commands: Commands,
    school: School,
    water: FloatArray,
    model: FishModel,
    rules: GuardRules,
    world: ObstacleArrays,
) -> None:  # pragma: no cover - compiled
    """Each of ``fish``'s commands made good for the current, in place
    (:func:`~shoal.sim.guard.made_good_command`: what the guard's plans in moving water
    assume; a fish told to stop holds its place, backing away from anything it is near,
    :func:`~shoal.sim.guard.leave_velocity`), with its gears."""
    for i in fish:
        v, w = commands.v[i], commands.w[i]
        cx, cy = water[i, 0], water[i, 1]
        if v == 0.0 and w == 0.0:  # holding its place
            cx, cy = holding_water(
                school.pose[i, 0], school.pose[i, 1], cx, cy, model, rules, world
            )
        v, w = made_good_command(
            v,
            w,
            school.pose[i, 2],
            school.speed[i],
            school.turn_rate[i],
            cx,
            cy,
            model,
            rules.offset,
        )
        commands.v[i], commands.w[i] = v, w
        if model.gear_drive:
            commands.speed_gear[i] = nearest_gear(v, model.speed_table)
            commands.direction_gear[i] = nearest_gear(w, model.turn_table) - 7
