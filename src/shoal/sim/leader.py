"""The leader's steering: targets in order, pure pursuit along the plan's path."""

from __future__ import annotations

import math
from typing import NamedTuple

import numba
import numpy as np

from ..compiling import FastKernel
from ..fish import wrap
from .bundles import FloatArray
from .state import Setup, Step
from .trail import Trail, trail_point, trail_project

__all__ = ["LeaderStage", "Pursuit", "lead"]


class Pursuit(NamedTuple):
    """How the leader swims the path.

    Attributes
    ----------
    targets : (V, 2)
        The points of the plan's order after the start, in order.
    target_radius : float
        A target counts once the leader is this close to it.
    lookahead : float
        How far along the path ahead of its progress the leader aims.
    cruise : float
        Its speed on a straight course.
    max_turn : float
        Its yaw rate at full rudder.
    """

    targets: FloatArray
    target_radius: float
    lookahead: float
    cruise: float
    max_turn: float


@numba.njit(cache=True)
def lead(
    pose: FloatArray, trail: Trail, pursuit: Pursuit, next_target: int, progress_arc: float
) -> tuple[int, float, float, float]:  # pragma: no cover - compiled
    """The leader's next target, its progress along the path and its command (v, w).

    Targets count in order once the leader is within ``target_radius`` of them. Its progress is
    the arc length of the nearest point of the path within ``2 lookahead`` of the last, never
    past the next target; it aims ``lookahead`` further on (no further than that target) by
    pure pursuit: along the arc through the aim tangent to its heading, at ``cruise`` speed,
    slowing to turn when the aim is far off the bow (``w = 2 v sin(alpha) / distance``; beyond
    90 degrees it turns at ``max_turn`` at a fifth of cruise). Once every target is reached
    the command is (0, 0).
    """
    x, y, heading = pose[0], pose[1], pose[2]
    targets, lookahead, cruise = pursuit.targets, pursuit.lookahead, pursuit.cruise
    while next_target < targets.shape[0] and (
        math.hypot(x - targets[next_target, 0], y - targets[next_target, 1])
        <= pursuit.target_radius
    ):
        next_target += 1
    if next_target == targets.shape[0]:
        return next_target, progress_arc, 0.0, 0.0
    limit = trail.visit_arc[next_target]
    progress_arc = min(trail_project(trail, x, y, progress_arc, 2 * lookahead + 1e-9), limit)
    aim_x, aim_y = trail_point(trail, min(progress_arc + lookahead, limit))
    dx, dy = aim_x - x, aim_y - y
    distance = math.hypot(dx, dy)
    if distance < 1e-12:
        return next_target, progress_arc, 0.0, 0.0
    alpha = math.atan2(dy, dx) - heading
    alpha = wrap(alpha)
    if abs(alpha) >= 0.5 * math.pi:
        max_turn = pursuit.max_turn
        return next_target, progress_arc, 0.2 * cruise, max_turn if alpha > 0 else -max_turn
    speed = cruise * max(0.2, math.cos(alpha))
    return next_target, progress_arc, speed, 2.0 * speed * math.sin(alpha) / distance


class LeaderStage:
    """Stage: the leader's command (row 0), by :func:`lead`; it ends the run once every target
    is reached.

    Kept from step to step: ``next_target``, the leader's ``progress`` along the path (arc
    length), and ``target_times``, when it passed each point of the order after the start.
    """

    name = "leader"

    def __init__(self, setup: Setup) -> None:
        settings, fish, trail = setup.scenario.simulation, setup.fish, setup.trail
        self.setup = setup
        self._lead = FastKernel(lead)
        self.pursuit = Pursuit(
            targets=trail.points[trail.visit_index],
            target_radius=settings.target_radius or 0.5 * fish.length,
            lookahead=settings.lookahead or fish.length,
            cruise=fish.speed_gears[settings.leader_gear],
            max_turn=fish.max_turn_rate,
        )
        self.reset(setup)

    def reset(self, setup: Setup) -> None:
        self.next_target = 0
        self.progress = 0.0
        self.target_times = np.full(len(setup.trail.visit_arc), np.nan)

    def __call__(self, step: Step) -> None:
        reached, self.progress, v, w = self._lead(
            step.now.pose[0], self.setup.trail, self.pursuit, self.next_target, self.progress
        )
        self.target_times[self.next_target : reached] = step.time
        self.next_target = reached
        step.leader_progress = self.progress
        if reached == len(self.target_times):
            step.ended = "completed"
            return
        commands = step.commands
        commands.v[0] = commands.requested_v[0] = v
        commands.w[0] = commands.requested_w[0] = w
        commands.gears_chosen[0] = False
