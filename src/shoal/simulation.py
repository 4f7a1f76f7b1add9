"""Simulating the school: the leader swims the plan, the followers keep formation.

Fixed step ``dt``; all fish are advanced together as arrays by :func:`shoal.fish.step`, and the
whole run is recorded in preallocated arrays. Each step:

1. the leader's command from pure pursuit along the plan's waypoints (it must pass within
   ``target_radius`` of each target in order before it may look past it);
2. each follower's slot, from its reference fish; with ``safety`` on, a slot that falls within
   the fish radius plus the safety margin of an obstacle or wall is squeezed towards the
   leader's trail (the planned path behind the leader, which keeps the path clearance) until it
   is clear: the formation narrows to single file where the water is narrow, and widens again;
3. the controller's commands for all followers at once, quantised to gears on a gear-driven fish;
   with ``safety`` on, the reactive layer (:func:`~shoal.safety.avoid`) turns and slows fish
   about to come too close to anything, and the guard (:func:`~shoal.guard.guard`) replaces
   any command after which a fish could not brake to a stop clear of everything;
4. the fish model's step, then exact collision checks: fish are discs of radius ``radius``;
   touching an obstacle, a wall or another fish is a collision.

The status is ``completed`` (the leader is back at the end of the plan), ``timeout`` or
``collision`` (the run goes on after a collision, so that all of it can be seen; every new
contact is counted).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numba
import numpy as np
import shapely
from numpy.typing import NDArray

from .controllers import CONTROLLERS, Controller, Observation
from .fish import FishParams, advance, decay, nearest_gear, wrap
from .formation import Formation
from .guard import BRAKING_SAMPLES, braking_profile, guard
from .obstacles import ObstacleArrays
from .planning import Plan
from .safety import avoid, contacts, school_slots
from .scenario import Scenario
from .trail import Trail, followers_trail, trail_frame, trail_point, trail_project

__all__ = ["SimulationResult", "obstacle_distances", "simulate"]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


@dataclass(frozen=True)
class SimulationResult:
    """A whole run, recorded at every step.

    Attributes
    ----------
    times : (T,)
    poses : (T, n, 3)
        x, y, heading of every fish (0 = the leader).
    speeds, turn_rates : (T, n)
        Actual forward speed and yaw rate.
    speed_gears, direction_gears : (T, n) int
        The gears each fish was driven with (for a continuously driven fish: the nearest).
    reference_poses : (T, m, 3)
        The virtual leader each follower kept its slot from, at each step.
    desired_distance, desired_bearing : (T, m)
        The slot (l_d, psi_d) each follower was asked to hold from it (after the safety layer).
    status : {"completed", "timeout", "collision"}
    collisions : list of (time, fish, what)
        Every new contact: ``what`` is ``"obstacle k"``, ``"wall"`` or ``"fish j"``.
    target_times : (n_targets,)
        When the leader passed each point of the plan's order after the start (NaN if never).
    formation : Formation
    fish : FishParams
    guarded : int
        How many commands the guard replaced (:mod:`shoal.guard`), over all fish and steps.
    """

    times: FloatArray
    poses: FloatArray
    speeds: FloatArray
    turn_rates: FloatArray
    speed_gears: IntArray
    direction_gears: IntArray
    reference_poses: FloatArray
    desired_distance: FloatArray
    desired_bearing: FloatArray
    status: str
    collisions: list[tuple[float, int, str]]
    target_times: FloatArray
    formation: Formation
    fish: FishParams
    guarded: int = 0


def obstacle_distances(scenario: Scenario, points: FloatArray) -> FloatArray:
    """Exact distance from each point to the nearest obstacle or wall of ``scenario``
    (negative inside a circle, about zero inside a polygon)."""
    world = ObstacleArrays.build(scenario.world.bounds, scenario.world.obstacles)
    return world.gaps(points)[0]


@numba.njit(cache=True)
def _lead(
    pose: FloatArray,
    points: FloatArray,
    arc: FloatArray,
    back: FloatArray,
    targets: FloatArray,
    next_target: int,
    target_radius: float,
    target_arc: FloatArray,
    progress_arc: float,
    lookahead: float,
    cruise: float,
    max_turn: float,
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
    while next_target < targets.shape[0] and (
        math.hypot(x - targets[next_target, 0], y - targets[next_target, 1]) <= target_radius
    ):
        next_target += 1
    if next_target == targets.shape[0]:
        return next_target, progress_arc, 0.0, 0.0
    limit = target_arc[next_target]
    progress_arc = min(trail_project(points, arc, x, y, progress_arc, 2 * lookahead + 1e-9), limit)
    aim_x, aim_y = trail_point(points, arc, back, min(progress_arc + lookahead, limit))
    dx, dy = aim_x - x, aim_y - y
    distance = math.hypot(dx, dy)
    if distance < 1e-12:
        return next_target, progress_arc, 0.0, 0.0
    alpha = math.atan2(dy, dx) - heading
    alpha = wrap(alpha)
    if abs(alpha) >= 0.5 * math.pi:
        return next_target, progress_arc, 0.2 * cruise, max_turn if alpha > 0 else -max_turn
    speed = cruise * max(0.2, math.cos(alpha))
    return next_target, progress_arc, speed, 2.0 * speed * math.sin(alpha) / distance


@numba.njit(cache=True)
def _formation_step(
    points: FloatArray,
    arc: FloatArray,
    back: FloatArray,
    delta: float,
    circles: FloatArray,
    edges: FloatArray,
    edge_owner: IntArray,
    bounds: FloatArray,
    leader_arc: float,
    leader_breaks: FloatArray,
    follower_breaks: FloatArray,
    progress: FloatArray,
    max_speed: float,
    frame: FloatArray,
    frame_turn: float,
    rigid: bool,
    behind: FloatArray,
    beside: FloatArray,
    single_file: FloatArray,
    parking: FloatArray,
    keep: float,
    safety: bool,
    spacing: float,
    dt: float,
    first: bool,
    previous_headings: FloatArray,
    slot: FloatArray,
    slot_heading: FloatArray,
    reference: FloatArray,
    reference_speed: FloatArray,
    reference_turn: FloatArray,
    desired_distance: FloatArray,
    desired_bearing: FloatArray,
) -> None:  # pragma: no cover - compiled
    """This step's slots (:func:`~shoal.safety.school_slots`) and what the controllers see of
    them: each slot as (l_d, psi_d) from its virtual leader, and that leader's speed and turn
    rate (from the step before: the followers' progress in ``progress[0]``, the virtual
    leaders' headings in ``previous_headings``; both updated in place).

    ``points``, ``arc``, ``back``, ``delta`` are the followers' trail (see
    :func:`~shoal.trail.followers_trail`); the leader's progress ``leader_arc`` maps to theirs
    through the breakpoints ``leader_breaks`` -> ``follower_breaks``. A rigid frame
    (``frame[0]``, its heading) first turns towards the trail's heading there, by at most
    ``frame_turn``: no faster than the outermost follower can swing round."""
    followers_arc = np.interp(leader_arc, leader_breaks, follower_breaks)
    leader_speed = min(max((followers_arc - progress[0]) / dt, 0.0), max_speed)
    progress[0] = followers_arc
    if rigid:
        wanted = trail_frame(points, arc, back, delta, followers_arc)[2]
        turn_by = wrap(wanted - frame[0])
        frame[0] += min(max(turn_by, -frame_turn), frame_turn)
    school_slots(
        points,
        arc,
        back,
        delta,
        circles,
        edges,
        edge_owner,
        bounds,
        followers_arc,
        frame[0],
        rigid,
        behind,
        beside,
        single_file,
        parking,
        safety,
        keep,
        safety,
        spacing,
        slot,
        slot_heading,
        reference,
    )
    for k in range(slot.shape[0]):
        dx, dy = slot[k, 0] - reference[k, 0], slot[k, 1] - reference[k, 1]
        desired_distance[k] = max(math.hypot(dx, dy), 1e-9)
        desired_bearing[k] = math.atan2(dy, dx) - reference[k, 2]
        turned = reference[k, 2] - previous_headings[k]
        reference_turn[k] = 0.0 if first else wrap(turned) / dt
        previous_headings[k] = reference[k, 2]
        reference_speed[k] = leader_speed


def _line_up(
    trail: Trail, formation: Formation, fish: FishParams, world: ObstacleArrays, keep: float
) -> FloatArray:
    """The direction in which the school lines up behind the start: straight back from the
    path's first segment if that water is clear, else the nearest clear direction (turning
    away from straight back in steps of 15 degrees), so that no follower starts on the path
    ahead of the leader."""
    reach = float(np.max(formation.trail_distances())) + fish.length
    steps = np.linspace(0.0, reach, 32)[1:]
    base = math.atan2(trail.back[1], trail.back[0])
    for turn in np.radians([0, 15, -15, 30, -30, 45, -45, 60, -60, 75, -75, 90, -90]):
        direction = np.array([math.cos(base + turn), math.sin(base + turn)])
        line = trail.points[0] + steps[:, None] * direction
        if np.min(world.gaps(line)[0]) >= keep:
            return direction
    return trail.back


def _parking(
    trail: Trail,
    slots: FloatArray,
    rank: IntArray,
    fish: FishParams,
    world: ObstacleArrays,
    keep: float,
    spacing: float,
) -> FloatArray:
    """Where each follower waits at the start: its first slot if that water is clear, else the
    nearest clear point of a lattice around the start that keeps off the path and off the
    fish already placed (followers placed in their order in the school)."""
    separation = max(2 * fish.radius + 2 * (keep - fish.radius), spacing)
    reach = separation * (4 + 2 * math.sqrt(len(slots)))
    enough = separation * (1.0 - 1e-9)  # a slot exactly ``spacing`` from another is fine
    ticks = np.arange(-reach, reach + 1e-9, separation)
    gx, gy = np.meshgrid(ticks, ticks)
    lattice = trail.points[0] + np.stack([gx.ravel(), gy.ravel()], axis=1)
    line = (
        shapely.LineString(trail.points)
        if len(trail.points) > 1
        else shapely.Point(trail.points[0])
    )
    off_path = shapely.distance(shapely.points(lattice), line) >= separation
    candidates = lattice[off_path & (world.gaps(lattice)[0] >= keep)]
    slot_clear = world.gaps(slots)[0] >= keep
    # distance from each candidate, and from each slot, to the nearest fish placed so far
    to_candidates = np.hypot(*(candidates - trail.points[0]).T)
    to_slots = np.hypot(*(slots - trail.points[0]).T)
    out = slots.copy()
    for k in np.argsort(rank[1:], kind="stable"):
        if not (slot_clear[k] and to_slots[k] >= enough):
            free = to_candidates >= enough
            if free.any():
                pool = np.flatnonzero(free)
                out[k] = candidates[pool[np.argmin(np.hypot(*(candidates[pool] - slots[k]).T))]]
        to_candidates = np.minimum(to_candidates, np.hypot(*(candidates - out[k]).T))
        to_slots = np.minimum(to_slots, np.hypot(*(slots - out[k]).T))
    return out


def _initial_poses(trail: Trail, points: FloatArray) -> FloatArray:
    """The leader at the start heading along the path; the followers at ``points``, each
    heading for the start."""
    heading = trail.start_heading
    poses = np.zeros((len(points) + 1, 3))
    poses[0] = (trail.points[0, 0], trail.points[0, 1], heading)
    poses[1:, :2] = points
    to_start = trail.points[0] - points
    poses[1:, 2] = np.where(
        np.hypot(*to_start.T) > 1e-9, np.arctan2(to_start[:, 1], to_start[:, 0]), heading
    )
    return poses


@numba.njit(cache=True)
def _drive(
    pose: FloatArray,
    speed: FloatArray,
    turn_rate: FloatArray,
    v: FloatArray,
    w: FloatArray,
    gear_v: IntArray,
    gear_p: IntArray,
    gears_chosen: bool,
    gear_drive: bool,
    speed_table: FloatArray,
    turn_table: FloatArray,
    safety: bool,
    circles: FloatArray,
    edges: FloatArray,
    edge_owner: IntArray,
    bounds: FloatArray,
    radius: float,
    keep: float,
    horizon: float,
    brake_time: float,
    rank: IntArray,
    order: IntArray,
    axis: IntArray,
    max_speed: float,
    max_turn: float,
    speed_decay: float,
    turn_decay: float,
    dt: float,
    by_rank: IntArray,
    speed_time_constant: float,
    turn_time_constant: float,
    profile: FloatArray,
    plans: FloatArray,
    travel: FloatArray,
    left: FloatArray,
    planned: NDArray[np.bool_],
    escape_turn: IntArray,
    escape_left: IntArray,
    escape_steps: int,
    new_pose: FloatArray,
    new_speed: FloatArray,
    new_turn: FloatArray,
) -> int:  # pragma: no cover - compiled
    """From the commands ``v``, ``w`` of every fish (row 0 the leader) to the next state.

    The safety layer (:func:`~shoal.safety.avoid`) first, if on; then the gears (the nearest to
    each command, unless the controller chose them and no safety action changed its command);
    a gear-driven fish is then commanded exactly its gears' (v, w); finally the commands are
    saturated, the guard (:func:`~shoal.guard.guard`, if the safety layer is on) replaces
    any whose braking plan is not clear, and the fish model is advanced
    (:func:`~shoal.fish.advance`). Returns how many commands the guard replaced.
    """
    original_v, original_w = v.copy(), w.copy()
    if safety:
        avoid(
            pose,
            speed,
            turn_rate,
            v,
            w,
            circles,
            edges,
            edge_owner,
            bounds,
            radius,
            keep,
            horizon,
            brake_time,
            max_speed,
            max_turn,
            rank,
            order,
            axis[0],
        )
    n = pose.shape[0]
    held = (v <= 0.0) & (original_v > 0.0)  # stopped by the safety layer, not by choice
    for i in range(n):
        changed = safety and (v[i] != original_v[i] or w[i] != original_w[i])
        if i == 0 or not gears_chosen or changed:
            gear_v[i] = nearest_gear(v[i], speed_table)
            gear_p[i] = nearest_gear(w[i], turn_table) - 7
            if changed and v[i] > 0.0 and gear_v[i] == 0:
                gear_v[i] = 1  # a crawl the safety layer asked for is not rounded to a stop
        if gear_drive:
            v[i], w[i] = speed_table[gear_v[i]], turn_table[gear_p[i] + 7]
        v[i] = min(max(v[i], 0.0), max_speed)
        w[i] = min(max(w[i], -max_turn), max_turn)
    replaced = 0
    if safety:
        replaced = guard(
            pose,
            speed,
            turn_rate,
            held,
            v,
            w,
            gear_v,
            gear_p,
            gear_drive,
            speed_table,
            turn_table,
            circles,
            edges,
            edge_owner,
            bounds,
            radius,
            max(0.5 * (keep - radius), 0.0),
            by_rank,
            order,
            axis[0],
            speed_decay,
            turn_decay,
            dt,
            speed_time_constant,
            turn_time_constant,
            profile,
            plans,
            travel,
            left,
            planned,
            escape_turn,
            escape_left,
            escape_steps,
        )
    advance(
        pose, speed, turn_rate, v, w, speed_decay, turn_decay, dt, new_pose, new_speed, new_turn
    )
    return replaced


def simulate(
    scenario: Scenario,
    plan: Plan,
    rng: np.random.Generator | int | None = None,
    progress: Callable[[float], None] | None = None,
    initial_poses: FloatArray | None = None,
    controller: Controller | None = None,
) -> SimulationResult:
    """Simulate the school swimming ``plan``.

    Parameters
    ----------
    scenario : Scenario
        Fish, formation, controller and simulation settings.
    plan : Plan
        The leader's path.
    rng : Generator, int or None
        Reserved for disturbances; the simulation itself is deterministic.
    progress : callable, optional
        Called now and then with the fraction of the run done (by the leader's progress).
    initial_poses : (n, 3) array, optional
        Where the fish start (x, y, heading); by default the leader at the start heading along
        the path and the followers in their slots.
    controller : Controller, optional
        A formation controller to use instead of the scenario's ``[controller]`` (your own,
        built on the :class:`~shoal.controllers.Controller` protocol).
    """
    settings = scenario.simulation
    fish = scenario.fish_params
    formation = scenario.school
    m = formation.followers
    n = m + 1
    dt = settings.dt
    world = ObstacleArrays.build(scenario.world.bounds, scenario.world.obstacles)
    keep = fish.radius + scenario.safety_margin
    trail = Trail.from_plan(plan)
    if m:
        trail = Trail.from_plan(plan, _line_up(trail, formation, fish, world, keep))
    points, arc, back = trail.points, trail.arc, trail.back
    circles, edges, edge_owner, bounds = world.circles, world.edges, world.edge_owner, world.bounds
    if controller is None:
        controller = CONTROLLERS[scenario.controller.kind](
            scenario.controller, fish, scenario.world.metres_per_unit
        )
    cruise = fish.speed_gears[settings.leader_gear]
    lookahead = settings.lookahead or fish.length
    target_radius = settings.target_radius or 0.5 * fish.length
    max_time = settings.max_time or 3.0 * trail.length / cruise + 60.0
    n_steps = math.ceil(max_time / dt) + 1

    # the state of every step, and one more row for the step after the last
    times = np.arange(n_steps + 1, dtype=float) * dt
    poses = np.zeros((n_steps + 1, n, 3))
    speeds = np.zeros((n_steps + 1, n))
    turns = np.zeros((n_steps + 1, n))
    speed_gears = np.zeros((n_steps + 1, n), dtype=np.int64)
    direction_gears = np.zeros((n_steps + 1, n), dtype=np.int64)
    references = np.zeros((n_steps, m, 3))
    wanted_distance = np.zeros((n_steps, m))
    wanted_bearing = np.zeros((n_steps, m))

    nominal = formation.nominal_positions() if m else np.zeros((1, 2))
    behind = np.ascontiguousarray(-nominal[1:, 0])
    beside = np.ascontiguousarray(nominal[1:, 1])
    single_file = np.ascontiguousarray(formation.trail_distances(), dtype=float)
    rank = np.concatenate([[0], 1 + np.argsort(np.argsort(single_file, kind="stable"))])
    rank = rank.astype(np.int64)
    spacing = float(np.min(formation.distance)) if m else 0.0
    rigid = scenario.formation.shape != "column"
    frame = np.array([math.atan2(-trail.back[1], -trail.back[0])])  # a rigid frame's heading
    reach = float(np.max(np.hypot(behind, beside))) if m else 1.0
    turn_limit = max(0.05, (fish.max_speed - fish.speed_gears[settings.leader_gear]) / reach)
    horizon = fish.speed_time_constant + fish.turn_time_constant
    speed_decay, turn_decay = (
        decay(dt, fish.speed_time_constant),
        decay(dt, fish.turn_time_constant),
    )

    # the followers' trail: the leader's with its hairpins cut where the way in and the way
    # out would pass within two separations of each other
    separation = fish.radius + keep
    follow, leader_breaks, follower_breaks = followers_trail(
        trail,
        2.0 * separation,
        2.0 * float(np.max(single_file, initial=0.0)) + 4.0 * separation,
        lambda line: world.gaps(line)[0] >= keep,
    )
    slot = np.zeros((m, 2))
    slot_heading = np.zeros(m)
    parking = np.zeros((m, 2))

    if m:  # where the followers wait at the start: see _parking
        school_slots(
            points,
            arc,
            back,
            trail.delta,
            circles,
            edges,
            edge_owner,
            bounds,
            0.0,
            frame[0],
            rigid,
            behind,
            beside,
            single_file,
            parking,
            False,
            keep,
            settings.safety,
            spacing,
            slot,
            slot_heading,
            np.zeros((m, 3)),
        )
        parking[:] = _parking(trail, slot.copy(), rank, fish, world, keep, spacing)
    poses[0] = (
        _initial_poses(trail, parking)
        if initial_poses is None
        else np.array(initial_poses, dtype=float).reshape(n, 3)
    )
    order = np.arange(n)  # the fish sorted for sweep-and-prune pair tests, along ``axis``
    axis = np.zeros(1, dtype=np.int64)
    command_v, command_w = np.empty(n), np.empty(n)
    # the guard's order of priority and work space (see shoal.guard)
    by_rank = np.argsort(rank, kind="stable").astype(np.int64)
    profile = braking_profile(fish.speed_time_constant, fish.turn_time_constant)
    plans = np.zeros((n, BRAKING_SAMPLES + 2, 2))
    plan_travel = np.zeros((n, BRAKING_SAMPLES + 2))
    plan_left = np.zeros(n)
    planned = np.zeros(n, dtype=bool)
    escape_turn = np.zeros(n, dtype=np.int64)
    escape_left = np.zeros((n, 4), dtype=np.int64)
    escape_steps = max(1, round(4.0 * fish.turn_time_constant / dt))  # turn free for 4 tau_w
    guarded = 0
    lead_speed = np.zeros(m)
    lead_turn = np.zeros(m)
    previous_headings = np.zeros(m)
    memory = controller.initial_memory(m)
    target_times = np.full(len(trail.visit_arc), np.nan)
    targets = trail.points[trail.visit_index]
    next_target = 0
    progress_arc = 0.0
    followers_progress = np.zeros(1)
    touching_obstacle = np.zeros(n, dtype=bool)
    touching_fish = np.zeros((n, n), dtype=np.int8)
    touching_pairs = np.full((n * n, 2), -1, dtype=np.int64)
    hit_obstacle = np.zeros((n, 2), dtype=np.int64)
    hit_pair = np.zeros((n * n, 2), dtype=np.int64)
    collisions: list[tuple[float, int, str]] = []
    status = "timeout"
    reported = -1.0

    last = 0
    for k in range(n_steps):
        t = times[k]
        pose, speed, turn = poses[k], speeds[k], turns[k]
        gear_v, gear_p = speed_gears[k + 1], direction_gears[k + 1]
        last = k

        # collisions, exact: every new contact counts once
        n_hits, n_pairs = contacts(
            pose,
            fish.radius,
            circles,
            edges,
            edge_owner,
            bounds,
            touching_obstacle,
            touching_fish,
            touching_pairs,
            hit_obstacle,
            hit_pair,
            order,
            axis,
        )
        if n_hits or n_pairs:
            for i, which in hit_obstacle[:n_hits]:
                collisions.append((t, int(i), world.describe(int(which))))
            for i, j in hit_pair[:n_pairs]:
                collisions.append((t, int(i), f"fish {int(j)}"))

        # the leader: targets in order, then pure pursuit along the path
        reached, progress_arc, command_v[0], command_w[0] = _lead(
            pose[0],
            points,
            arc,
            back,
            targets,
            next_target,
            target_radius,
            trail.visit_arc,
            progress_arc,
            lookahead,
            cruise,
            fish.max_turn_rate,
        )
        target_times[next_target:reached] = t
        next_target = reached
        if next_target == len(targets):
            status = "completed"
            if k and m:  # the last record keeps the slots of the step before
                references[k] = references[k - 1]
                wanted_distance[k] = wanted_distance[k - 1]
                wanted_bearing[k] = wanted_bearing[k - 1]
            break
        if progress is not None and progress_arc / max(trail.length, 1e-12) - reported >= 0.01:
            reported = progress_arc / max(trail.length, 1e-12)
            progress(reported)

        gears_chosen = False
        if m:
            # Each follower keeps its slot from a virtual leader (see school_slots): no
            # follower chases another's wobbles down the school.
            _formation_step(
                follow.points,
                follow.arc,
                follow.back,
                follow.delta,
                circles,
                edges,
                edge_owner,
                bounds,
                progress_arc,
                leader_breaks,
                follower_breaks,
                followers_progress,
                fish.max_speed,
                frame,
                turn_limit * dt,
                rigid,
                behind,
                beside,
                single_file,
                parking,
                keep,
                settings.safety,
                spacing,
                dt,
                k == 0,
                previous_headings,
                slot,
                slot_heading,
                references[k],
                lead_speed,
                lead_turn,
                wanted_distance[k],
                wanted_bearing[k],
            )
            observation = Observation(
                pose=pose[1:],
                reference_pose=references[k],
                reference_speed=lead_speed,
                reference_turn_rate=lead_turn,
                desired_distance=wanted_distance[k],
                desired_bearing=wanted_bearing[k],
                desired_heading=slot_heading,
            )
            command, memory = controller(observation, memory, dt)
            command_v[1:], command_w[1:] = command.speed, command.turn_rate
            if command.speed_gear is not None and command.direction_gear is not None:
                gear_v[1:], gear_p[1:] = command.speed_gear, command.direction_gear
                gears_chosen = True
        guarded += _drive(
            pose,
            speed,
            turn,
            command_v,
            command_w,
            gear_v,
            gear_p,
            gears_chosen,
            fish.drive == "gears",
            fish.speed_table,
            fish.turn_table,
            settings.safety,
            circles,
            edges,
            edge_owner,
            bounds,
            fish.radius,
            keep,
            horizon,
            max(fish.speed_time_constant, dt),
            rank,
            order,
            axis,
            fish.max_speed,
            fish.max_turn_rate,
            speed_decay,
            turn_decay,
            dt,
            by_rank,
            fish.speed_time_constant,
            fish.turn_time_constant,
            profile,
            plans,
            plan_travel,
            plan_left,
            planned,
            escape_turn,
            escape_left,
            escape_steps,
            poses[k + 1],
            speeds[k + 1],
            turns[k + 1],
        )

    if progress is not None:
        progress(1.0)
    if collisions:
        status = "collision"
    end = last + 1
    return SimulationResult(
        times=times[:end].copy(),
        poses=poses[:end].copy(),
        speeds=speeds[:end].copy(),
        turn_rates=turns[:end].copy(),
        speed_gears=speed_gears[:end].copy(),
        direction_gears=direction_gears[:end].copy(),
        reference_poses=references[:end].copy(),
        desired_distance=wanted_distance[:end].copy(),
        desired_bearing=wanted_bearing[:end].copy(),
        status=status,
        collisions=collisions,
        target_times=target_times,
        formation=formation,
        fish=fish,
        guarded=guarded,
    )
