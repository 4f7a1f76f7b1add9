"""The leader's steering: targets in order, pure pursuit along the plan's path."""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import numba
import numpy as np

from ..compiling import BoundKernel, hypot, inner_kernel
from ..fish import wrap
from .bundles import FloatArray
from .state import Overpowered, Setup, Step
from .trail import Trail, trail_point, trail_project
from .world import ObstacleArrays, segment_clear

__all__ = ["LeaderStage", "Pursuit", "lead", "pursuit_command"]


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
        Its speed through the water on a straight course.
    max_turn : float
        Its yaw rate at full rudder.
    top_speed : float
        Its speed at gear 15, which it swims at where cruise speed makes no headway against
        the current.
    sight : float
        A point of the path counts as in view when the line to it keeps this far from every
        obstacle and wall (half the fish's radius).
    """

    targets: FloatArray
    target_radius: float
    lookahead: float
    cruise: float
    max_turn: float
    top_speed: float
    sight: float


@inner_kernel
def _ground_speed(
    cx: float, cy: float, dx: float, dy: float, speed: float
) -> float:  # pragma: no cover - compiled
    """c . d + sqrt(V^2 - |c x d|^2) for a unit course d; 0 if it cannot be held
    (:func:`shoal.currents.ground_speed`)."""
    across = cx * dy - cy * dx
    room = speed * speed - across * across
    if room < 0.0:
        return 0.0
    return max(cx * dx + cy * dy + math.sqrt(room), 0.0)


@inner_kernel
def crab(
    current: FloatArray, dx: float, dy: float, cruise: float, top_speed: float
) -> tuple[float, float]:  # pragma: no cover - compiled
    """The heading through the water and the water speed that take the leader along the unit
    course (dx, dy) over the ground in the current: at cruise speed if that makes headway,
    else at top speed; speed 0 where neither does (the current overpowers it)."""
    cx, cy = current[0], current[1]
    for speed in (cruise, top_speed):
        ground = _ground_speed(cx, cy, dx, dy, speed)
        if ground > 0.0:
            return math.atan2(ground * dy - cy, ground * dx - cx), speed
    return math.atan2(dy, dx), 0.0


@inner_kernel
def pursuit_command(
    alpha: float, distance: float, speed: float, slowing: bool, turn_speed: float, max_turn: float
) -> tuple[float, float]:  # pragma: no cover - compiled
    """Pure pursuit of an aim ``distance`` away, ``alpha`` off the bow (wrapped): along the arc
    through it tangent to the heading, ``w = 2 v sin(alpha) / distance``, at ``speed`` (times
    ``max(0.2, cos(alpha))`` when ``slowing``, so that an aim abeam does not hold the fish
    still); an aim 90 degrees or more off the bow is turned to at ``max_turn``, at
    ``turn_speed``."""
    if abs(alpha) >= 0.5 * math.pi:
        return turn_speed, max_turn if alpha > 0 else -max_turn
    v = speed * max(0.2, math.cos(alpha)) if slowing else speed
    return v, 2.0 * v * math.sin(alpha) / distance


@inner_kernel
def _aim_in_view(
    x: float,
    y: float,
    trail: Trail,
    progress_arc: float,
    lookahead: float,
    limit: float,
    pursuit: Pursuit,
    world: ObstacleArrays,
) -> tuple[float, float]:  # pragma: no cover - compiled
    """The point of the path ``lookahead`` on from ``progress_arc`` (no further than
    ``limit``), or, where a corner hides it from (x, y), the furthest of 3/4, 1/2 and 1/4 of
    the way there in view (the line to it clear of ``world`` by ``pursuit.sight``); the point
    at ``progress_arc`` itself when none is (a leader pushed behind a wall swims back to the
    path instead of after a point it cannot reach)."""
    for quarters in (4, 3, 2, 1):
        arc = min(progress_arc + 0.25 * quarters * lookahead, limit)
        aim_x, aim_y = trail_point(trail, arc)
        if segment_clear(x, y, aim_x, aim_y, pursuit.sight, world):
            return aim_x, aim_y
    return trail_point(trail, progress_arc)


@numba.njit(cache=True)
def lead(
    pose: FloatArray,
    trail: Trail,
    pursuit: Pursuit,
    current: FloatArray,
    world: ObstacleArrays,
    next_target: int,
    progress_arc: float,
) -> tuple[int, float, float, float]:  # pragma: no cover - compiled
    """The leader's next target, its progress along the path and its command (v, w); a
    command speed below 0 means that the current overpowers it.

    Targets count in order once the leader is within ``target_radius`` of them. Its progress is
    the arc length of the nearest point of the path within ``2 lookahead`` of the last, never
    past the next target, and only a point in view (the line to it clear of ``world`` by
    ``pursuit.sight``: a stretch of the path on the far side of a wall is not progress, else a
    leader pushed off its path beside a wall follows the path's far side along it); it aims
    ``lookahead`` further on (no further than that target; nearer where a corner hides that:
    :func:`_aim_in_view`) by pure pursuit: along the arc through the aim tangent to its heading, at
    ``cruise`` speed, slowing to turn when the aim is far off the bow (``w = 2 v sin(alpha) /
    distance``; beyond 90 degrees it turns at ``max_turn`` at a fifth of cruise). Once every
    target is reached the command is (0, 0). In a ``current`` (the water's velocity at the
    leader, (2,)) it steers for the crab heading that holds its course to the aim over the
    ground (:func:`crab`) and keeps its water speed through turns: slowing down in moving water
    does not slow the fish over the ground, it hands it to the current (measured: on the vortex
    example the slowed turns took the run 19% over its planned time, at full speed 4%). If even
    its top speed makes no headway there, the speed is -1.
    """
    x, y, heading = pose[0], pose[1], pose[2]
    targets, lookahead, cruise = pursuit.targets, pursuit.lookahead, pursuit.cruise
    while next_target < targets.shape[0] and (
        hypot(x - targets[next_target, 0], y - targets[next_target, 1]) <= pursuit.target_radius
    ):
        next_target += 1
    if next_target == targets.shape[0]:
        return next_target, progress_arc, 0.0, 0.0
    limit = trail.visit_arc[next_target]
    nearest = min(trail_project(trail, x, y, progress_arc, 2 * lookahead + 1e-9), limit)
    if nearest != progress_arc:  # a stretch of the path behind a wall is not progress
        near_x, near_y = trail_point(trail, nearest)
        if segment_clear(x, y, near_x, near_y, pursuit.sight, world):
            progress_arc = nearest
    aim_x, aim_y = _aim_in_view(x, y, trail, progress_arc, lookahead, limit, pursuit, world)
    dx, dy = aim_x - x, aim_y - y
    distance = hypot(dx, dy)
    if distance < 1e-12:
        return next_target, progress_arc, 0.0, 0.0
    if current[0] != 0.0 or current[1] != 0.0:
        course, cruise = crab(current, dx / distance, dy / distance, cruise, pursuit.top_speed)
        if cruise <= 0.0:
            return next_target, progress_arc, -1.0, 0.0
        alpha = course - heading
    else:  # still water: the course is the heading (kept apart to keep its arithmetic)
        alpha = math.atan2(dy, dx) - heading
    moving_water = current[0] != 0.0 or current[1] != 0.0  # (see the docstring)
    turn_speed = cruise if moving_water else 0.2 * cruise
    v, w = pursuit_command(
        wrap(alpha), distance, cruise, not moving_water, turn_speed, pursuit.max_turn
    )
    return next_target, progress_arc, v, w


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
        self._lead = BoundKernel(lead, self.kernel_arguments)
        self.pursuit = Pursuit(
            targets=trail.points[trail.visit_index],
            target_radius=settings.target_radius or 0.5 * fish.length,
            lookahead=settings.lookahead or fish.length,
            cruise=fish.speed_gears[settings.leader_gear],
            max_turn=fish.max_turn_rate,
            top_speed=fish.max_speed,
            sight=0.5 * fish.radius,
        )
        self._still = np.zeros(2)
        self.ease_off = settings.ease_off
        self.reset(setup)

    def reset(self, setup: Setup) -> None:
        self.next_target = 0
        self.progress = 0.0
        self.target_times = np.full(len(setup.trail.visit_arc), np.nan)
        self.overpowered: Overpowered | None = None

    def _current(self, step: Step) -> FloatArray:
        """The water's velocity at the leader (a view of the step's: it changes with it)."""
        return self._still if step.water is None else step.water[0]

    def kernel_arguments(self, step: Step) -> tuple[Any, ...]:
        """What :func:`lead` takes from ``step`` and this stage (the numbers that
        change from step to step are given at each call)."""
        return (
            step.now.pose[0],
            self.setup.trail,
            self.pursuit,
            self._current(step),
            self.setup.world,
        )

    def __call__(self, step: Step) -> None:
        self.take(step, *self._lead(step, self.next_target, self.progress))

    def take(self, step: Step, reached: int, progress: float, v: float, w: float) -> None:
        """What :func:`lead` worked out this step (targets reached, progress, the command):
        kept, the run ended once every target is reached, the command written."""
        self.progress = progress
        if reached > self.next_target:
            self.target_times[self.next_target : reached] = step.time
        self.next_target = reached
        step.leader_progress = self.progress
        if reached == len(self.target_times):
            step.ended = "completed"
            return
        if v < 0.0:
            self._overpowered(step, self._current(step))
            return
        if self.ease_off > 0.0:
            factor = self._easing(step)
            v, w = v * factor, w * factor  # the same arc, slower
        commands = step.commands
        commands.v[0] = commands.requested_v[0] = v
        commands.w[0] = commands.requested_w[0] = w
        commands.gears_chosen[0] = False

    def _easing(self, step: Step) -> float:
        """The share of its speed the leader keeps while followers lag (``[simulation]
        ease_off``): each follower's lag is how far its controlled point is behind its slot
        along the slot's heading (the slots of the step before); from half a body length to
        two the leader eases off linearly to ``1 - ease_off``."""
        slots = step.slots
        pose = step.now.pose[1:]
        if step.index == 0 or not len(pose):
            return 1.0
        fish = self.setup.fish
        point = pose[:, :2] + fish.control_offset * np.column_stack(
            [np.cos(pose[:, 2]), np.sin(pose[:, 2])]
        )
        along = np.column_stack([np.cos(slots.slot_heading), np.sin(slots.slot_heading)])
        lag = float(((slots.slot - point) * along).sum(axis=1).max()) / fish.length
        return 1.0 - self.ease_off * min(max((lag - 0.5) / 1.5, 0.0), 1.0)

    def _overpowered(self, step: Step, current: FloatArray) -> None:
        """End the run: the current is too strong for the leader where it must go."""
        pursuit, trail = self.pursuit, self.setup.trail
        limit = trail.visit_arc[self.next_target]
        aim = trail_point(trail, min(self.progress + pursuit.lookahead, limit))
        x, y = step.now.pose[0, :2]
        self.overpowered = Overpowered(
            time=step.time,
            leader=(float(x), float(y)),
            aim=(float(aim[0]), float(aim[1])),
            current=float(np.hypot(*current)),
            top_speed=float(pursuit.top_speed),
        )
        step.ended = "overpowered"
