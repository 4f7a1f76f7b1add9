"""The guard: no command is sent that would leave a fish unable to stop before touching anything.

A fish cannot stop at once: its speed follows the command with a lag ``tau_v``, so from speed
``v`` it still swims ``v tau_v`` after being told to stop. The reactive layer
(:func:`shoal.sim.avoid.avoid`) steers and slows the fish early, but it only looks a fixed
horizon ahead along straight probes. The guard is the last check before the fish move, and it
can prove what it allows, in the manner of safety filters with a backup manoeuvre (inevitable
collision states, Fraichard & Asama 2004):

* every fish's *braking plan* for a command is one step of that command, then speed and
  direction gears 0 (its speed and yaw rate decay freely) for ever after;
* taking the fish in order of priority (the leader first, then the followers by their place in
  single file), each fish's command is allowed only if its braking plan keeps ``buffer``
  beyond its radius from every obstacle and wall, and twice that from the plans already
  allowed this step and from the braking plans, started now, of the fish still to come;
* else it tries the same turn at half speed, then creeping (speed gear 1) with a hard turn
  towards the way out (away from the fish it would come too close to, or up the obstacle's
  distance field), then speed 0 turning hard that way, then both gears 0; if none is clear it
  takes the one that keeps furthest from trouble. A fish that the layer above has stopped
  although it wants to go (*held*) goes straight to creeping or turning in place, and keeps
  that turn for a while: it works its way out into open water instead of waiting for ever;
  a fish whose command failed keeps to the way out it took for a while too, rather than
  turning back and forth between two neighbours. A fish left creeping or stopped by a fish of
  lower priority has that fish make way: it creeps or turns away from it in the same step,
  whatever its own controller wants; a fish making way that has been blocked for a while
  passes the request on to the follower in its way (from the next step if that one has
  already moved).

By induction this never fails: both gears 0 now continue the plan allowed the step before,
which was clear of everything then known; so, from a start where no fish touches anything and
every fish is at rest, no fish ever touches an obstacle, a wall or another fish. A test drives
whole schools with random commands to check it.

Plans are sampled at the same times for every fish: now, after the step, then at ``K`` times
during the braking that split its distance into equal parts (the last at ``4 tau_v``; what is
left, ``e^-4`` of it, is added at the end as a disc). Between samples the clearance is bounded
from the samples: two fish ``D_a`` and ``D_b`` apart at the ends of an interval in which they
swim ``s_i`` and ``s_j`` are never closer than ``(D_a + D_b - s_i - s_j) / 2`` in it (and a fish
``g_a``, ``g_b`` from an obstacle never closer than ``(g_a + g_b - s) / 2``). Most pairs need
no samples: two plans can part by no more than their speeds and headings allow (the step's
speed difference, the braking distance of the difference of their speeds, and the shorter
distance times the angle between their headings, bounded by how far each may still turn), so
a pair further apart than that plus the contact distance is clear.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from ..fish import wrap
from .arrays import copy_into, copy_rows_into
from .bundles import (
    Commands,
    FishModel,
    FloatArray,
    GuardMemory,
    GuardRules,
    GuardWork,
    IntArray,
    School,
    SweepIndex,
)
from .state import Setup, Step
from .world import ObstacleArrays, gap_gradient, point_gap

__all__ = ["BRAKING_SAMPLES", "GuardStage", "braking_profile", "guard"]

BRAKING_SAMPLES = 8  # samples of the braking part of a plan
_BRAKING_SPAN = 4.0  # the last sample, in speed time constants
# the options tried for a command, in order
_COMMAND, _HALF_SPEED, _CREEP, _STOP_TURNING, _STOP = range(5)
_OPTIONS = 5
_LEAST_BUFFER = 0.02  # of the radius: the samples' own error is far below it


def braking_profile(speed_time_constant: float, turn_time_constant: float) -> FloatArray:
    """Per braking interval k = 1..K: the fraction of ``v tau_v`` swum in it, and the fraction
    of ``w tau_w`` turned from the end of the step to the middle of its distance (rows 0, 1);
    row 2, column 0: the fraction of ``v tau_v`` left after the last sample."""
    left = math.exp(-_BRAKING_SPAN)
    fraction = (1.0 - left) / BRAKING_SAMPLES
    speed_left = 1.0 - fraction * np.arange(BRAKING_SAMPLES + 1)  # e^(-t_k / tau_v)
    middle = 0.5 * (speed_left[:-1] + speed_left[1:])
    profile = np.zeros((3, BRAKING_SAMPLES))
    profile[0] = fraction
    # w decays as (e^(-t / tau_v)) ** (tau_v / tau_w); at once if tau_w = 0
    ratio = speed_time_constant / turn_time_constant if turn_time_constant > 0 else np.inf
    profile[1] = 1.0 - middle**ratio
    profile[2, 0] = left
    return profile


@numba.njit(cache=True)
def _braking(dt: float, speed_decay: float) -> float:  # pragma: no cover - compiled
    """The whole distance braking swims per unit of speed, as the fish model's steps add it
    up: the sum of dt (v_k + v_k+1) / 2 with v_k = a^k, i.e. (dt / 2) (1 + a) / (1 - a)."""
    return 0.5 * dt * (1.0 + speed_decay) / (1.0 - speed_decay)


@numba.njit(cache=True)
def _turn_towards(dx: float, dy: float, heading: float) -> int:  # pragma: no cover - compiled
    """The hard direction gear (-7 left, 7 right) that turns a fish heading ``heading``
    towards the direction (dx, dy) the shorter way."""
    return -7 if math.sin(math.atan2(dy, dx) - heading) > 0.0 else 7


@numba.njit(cache=True)
def _plan(
    x: float,
    y: float,
    heading: float,
    speed: float,
    turn_rate: float,
    v: float,
    w: float,
    fish: FishModel,
    profile: FloatArray,
    points: FloatArray,
    travel: FloatArray,
) -> float:  # pragma: no cover - compiled
    """The braking plan of one fish for the command (v, w): its samples into ``points``
    (K + 2, 2), what it swims between them into ``travel`` (K + 2; entry q for the interval
    ending at sample q). Returns what it swims after the last sample. The step is the fish
    model's own (:func:`shoal.fish.advance`)."""
    dt, speed_decay = fish.dt, fish.speed_decay
    points[0, 0], points[0, 1] = x, y
    v1 = v + (speed - v) * speed_decay
    w1 = w + (turn_rate - w) * fish.turn_decay
    mean_turn = 0.5 * (turn_rate + w1)
    step = dt * 0.5 * (speed + v1)
    middle = heading + 0.5 * dt * mean_turn
    x += step * math.cos(middle)
    y += step * math.sin(middle)
    heading += dt * mean_turn
    points[1, 0], points[1, 1] = x, y
    travel[1] = step
    swing = w1 * fish.turn_time_constant
    reach = v1 * _braking(dt, speed_decay)
    for k in range(profile.shape[1]):
        along = heading + swing * profile[1, k]
        d = reach * profile[0, k]
        x += d * math.cos(along)
        y += d * math.sin(along)
        points[k + 2, 0], points[k + 2, 1] = x, y
        travel[k + 2] = d
    return float(reach * profile[2, 0])


@numba.njit(cache=True)
def _summary(
    speed: float,
    turn_rate: float,
    v: float,
    w: float,
    fish: FishModel,
) -> tuple[float, float, float]:  # pragma: no cover - compiled
    """What bounds a braking plan without sampling it: the speed after the step ``v1``, how
    far the heading may turn from where it is now (the step's turn plus the yaw decay's), and
    the whole distance swum."""
    dt = fish.dt
    v1 = v + (speed - v) * fish.speed_decay
    w1 = w + (turn_rate - w) * fish.turn_decay
    turn = abs(0.5 * dt * (turn_rate + w1)) + abs(w1) * fish.turn_time_constant
    distance = 0.5 * dt * (speed + v1) + v1 * _braking(dt, fish.speed_decay)
    return v1, turn, distance


@numba.njit(cache=True)
def _margin(
    gaps: FloatArray, swum: FloatArray, left: float, keep: float, touching: float
) -> float:  # pragma: no cover - compiled
    """The least of a plan's gaps beyond ``keep`` (positive: clear), bounded between samples:
    ``gaps`` at the samples (to an obstacle, or to another fish), ``swum`` between them (entry q
    for the interval ending at sample q; for two fish, both), ``left`` after the last. Already
    closer than ``keep`` (but not ``touching``), a plan is judged against where it is: it may
    only get further away."""
    limit = keep if gaps[0] >= keep else max(gaps[0], touching)
    worst = np.inf
    for q in range(1, gaps.shape[0]):
        if q == 1 and limit < keep:
            worst = gaps[1] - limit
        else:
            worst = min(worst, 0.5 * (gaps[q - 1] + gaps[q] - swum[q]) - limit)
    return float(min(worst, gaps[-1] - left - limit))


@numba.njit(cache=True)
def _obstacle_margin(
    points: FloatArray,
    travel: FloatArray,
    left: float,
    clear_of: float,
    radius: float,
    world: ObstacleArrays,
    gaps: FloatArray,
) -> float:  # pragma: no cover - compiled
    """:func:`_margin` of a plan from obstacles and walls (``gaps``: work space)."""
    for q in range(points.shape[0]):
        gaps[q] = point_gap(points[q, 0], points[q, 1], world)[0]
    return _margin(gaps, travel, left, clear_of, radius)


@numba.njit(cache=True)
def _pair_margin(
    points_i: FloatArray,
    travel_i: FloatArray,
    left_i: float,
    points_j: FloatArray,
    travel_j: FloatArray,
    left_j: float,
    contact: float,
    touching: float,
    gaps: FloatArray,
    swum: FloatArray,
) -> float:  # pragma: no cover - compiled
    """:func:`_margin` of two plans at the same times (``gaps``, ``swum``: work space)."""
    for q in range(points_i.shape[0]):
        gaps[q] = math.hypot(points_i[q, 0] - points_j[q, 0], points_i[q, 1] - points_j[q, 1])
        swum[q] = travel_i[q] + travel_j[q]
    return _margin(gaps, swum, left_i + left_j, contact, touching)


@numba.njit(cache=True)
def _way_out(
    i: int,
    pose: FloatArray,
    order: IntArray,
    place: IntArray,
    axis: int,
    window: float,
    contact: float,
    clear_of: float,
    world: ObstacleArrays,
    radius: float,
) -> int:  # pragma: no cover - compiled
    """The direction gear (-7 left, 7 right) that turns fish ``i`` towards the way out from
    whatever is nearest to it: the fish within ``window`` whose distance beyond ``contact`` is
    least, or the obstacle or wall if its gap beyond ``clear_of`` is less."""
    x, y = pose[i, 0], pose[i, 1]
    here = point_gap(x, y, world)[0]
    away_x, away_y = gap_gradient(x, y, here, 0.5 * radius, world)
    nearest = here - clear_of
    for direction in (-1, 1):
        a = place[i] + direction
        while 0 <= a < pose.shape[0]:
            j = order[a]
            if abs(pose[j, axis] - pose[i, axis]) > window:
                break
            a += direction
            dx, dy = x - pose[j, 0], y - pose[j, 1]
            apart = math.hypot(dx, dy)
            if apart - contact < nearest:
                nearest, away_x, away_y = apart - contact, dx, dy
    return _turn_towards(away_x, away_y, pose[i, 2])


@numba.njit(cache=True)
def guard(
    school: School,
    commands: Commands,
    world: ObstacleArrays,
    fish: FishModel,
    rules: GuardRules,
    memory: GuardMemory,
    work: GuardWork,
    sweep: SweepIndex,
) -> int:  # pragma: no cover - compiled
    """Replace, in place, every command (``commands.v``, ``.w`` and, for a gear-driven fish, its
    gears) whose braking plan is not clear (see the module). Commands are already saturated.

    ``rules.buffer``: what each fish keeps beyond its radius (the simulation passes half the
    safety margin; never less than 2% of the radius). ``commands.held``: the fish that the
    reactive layer stopped although their own controllers asked them to go
    (:func:`shoal.sim.avoid.avoid`); a held fish creeps or turns in place towards the way out
    from whatever is nearest (fish, obstacle or wall), so that a fish pinned between a wall and
    another fish turns free instead of waiting there. It keeps to that turn for
    ``rules.escape_steps`` steps; ``memory`` (:class:`~shoal.sim.bundles.GuardMemory`) keeps,
    from step to step, each fish's way out and its counters, so that the layers above do not
    turn it back and forth. ``rules.by_rank``: the fish in order of priority; ``sweep``: the
    fish sorted along an axis (:func:`shoal.sim.contacts.sweep_order`); ``work``: space for
    the plans' samples (computed only for pairs that the cheap bound cannot clear). Returns
    how many commands were replaced.
    """
    # one loop over the fish in order of priority, on local names: helpers per fish that took
    # the bundles would pay numba's reference counting on every array of them at each call
    pose, speed, turn_rate = school.pose, school.speed, school.turn_rate
    v, w, gear_v, gear_p = commands.v, commands.w, commands.speed_gear, commands.direction_gear
    held = commands.held
    radius, dt, speed_time_constant = fish.radius, fish.dt, fish.speed_time_constant
    speed_table, turn_table, gear_drive = fish.speed_table, fish.turn_table, fish.gear_drive
    buffer, by_rank, escape_steps, profile = (
        rules.buffer,
        rules.by_rank,
        rules.escape_steps,
        rules.profile,
    )
    escape_turn, turning_free, way_out = memory.escape_turn, memory.turning_free, memory.way_out
    making_way_left, blocked = memory.making_way, memory.blocked
    plans, travel, left, planned = work.plans, work.travel, work.left, work.planned
    order, axis = sweep.order, sweep.axis[0]
    n = pose.shape[0]
    clear_of = radius + max(buffer, _LEAST_BUFFER * radius)
    contact = 2.0 * clear_of
    place = np.empty(n, np.int64)  # where each fish is in ``order``
    for a in range(n):
        place[order[a]] = a
    # how far any fish may go under any plan: one step at the largest of its speed, its
    # command and creeping, then its braking
    reach = np.empty(n)
    for i in range(n):
        reach[i] = max(speed[i], v[i], speed_table[1]) * (dt + speed_time_constant)
    farthest = reach.max()
    planned[:] = False
    # each fish's plan in brief (see _summary): braking from now, until it is decided
    plan_v1, plan_turn, plan_distance = np.empty(n), np.empty(n), np.empty(n)
    plan_v, plan_w = np.zeros(n), np.zeros(n)  # its command: both gears 0 until decided
    for i in range(n):
        plan_v1[i], plan_turn[i], plan_distance[i] = _summary(
            speed[i], turn_rate[i], 0.0, 0.0, fish
        )
    braking = _braking(dt, fish.speed_decay)
    close = np.empty(n, np.int64)  # the fish whose plans a candidate is compared with
    candidate = np.empty((plans.shape[1], 2))
    candidate_travel = np.empty(plans.shape[1])
    gaps, swum = np.empty(plans.shape[1]), np.empty(plans.shape[1])  # for the margins
    replaced = 0
    priority = np.empty(n, np.int64)  # each fish's place in ``by_rank``
    for q in range(n):
        priority[by_rank[q]] = q
    for i in by_rank:
        x, y = pose[i, 0], pose[i, 1]
        near_obstacle = point_gap(x, y, world)[0] - reach[i] <= clear_of
        best_margin = -np.inf
        best = _COMMAND
        first_threat = -2  # the fish that kept it from its first choice (-1: none)
        wants_to_stop = v[i] <= 0.0 and not held[i]
        held_here = held[i]
        turn_away = 7  # the direction gear that turns towards the way out (set by option 0)
        if way_out[i] > 0:
            way_out[i] -= 1
        making_way = making_way_left[i] > 0
        if making_way:  # a fish of higher priority is stuck against it: move off
            making_way_left[i] -= 1
            wants_to_stop, held_here = False, True
            turn_away = escape_turn[i]
        elif turning_free[i] > 0 and not wants_to_stop:  # still turning free: keep at it
            turning_free[i] -= 1
            held_here = True
            turn_away = escape_turn[i]
        elif held_here:
            turning_free[i] = escape_steps
            escape_turn[i] = turn_away = _way_out(
                i,
                pose,
                order,
                place,
                axis,
                2.0 * farthest + contact,
                contact,
                clear_of,
                world,
                radius,
            )
        for option in range(_OPTIONS):
            if (wants_to_stop and _COMMAND < option < _STOP_TURNING) or (
                held_here and option < _CREEP
            ):
                continue
            speed_gear, direction_gear, cv, cw = gear_v[i], gear_p[i], v[i], w[i]
            if option == _HALF_SPEED:
                speed_gear = gear_v[i] // 2
                if gear_drive and speed_gear == 0:
                    continue  # that is a stop: the creep and the stops below try it
                cv = speed_table[speed_gear] if gear_drive else 0.5 * v[i]
            elif option == _CREEP:  # turning towards the way out
                speed_gear, cv = 1, speed_table[1]
                direction_gear, cw = turn_away, turn_table[turn_away + 7]
            elif option == _STOP_TURNING and not wants_to_stop:
                speed_gear, cv = 0, 0.0
                direction_gear, cw = turn_away, turn_table[turn_away + 7]
            elif option == _STOP or option == _STOP_TURNING:
                speed_gear, direction_gear, cv, cw = 0, 0, 0.0, 0.0  # gear 0 is 0 (validated)
            c_v1, c_turn, c_distance = _summary(speed[i], turn_rate[i], cv, cw, fish)
            # the fish near enough to matter: cleared by the cheap bound, or to be sampled
            margin = np.inf
            threat = -1  # the fish it comes closest to trouble with, if any
            n_close = 0
            window = reach[i] + farthest + contact
            for direction in (-1, 1):
                a = place[i] + direction
                while 0 <= a < n:
                    j = order[a]
                    if abs(pose[j, axis] - pose[i, axis]) > window:
                        break
                    a += direction
                    apart = math.hypot(pose[j, 0] - x, pose[j, 1] - y)
                    if apart - reach[i] - reach[j] > contact:
                        continue
                    # the plans can part no more than their speeds and headings allow:
                    # D(t) >= apart - what one can move relative to the other
                    spread = min(
                        2.0,
                        abs(wrap(pose[i, 2] - pose[j, 2])) + c_turn + plan_turn[j],
                    )
                    unlike = abs(c_v1 - plan_v1[j])
                    relative = (
                        dt * max(abs(speed[i] - speed[j]), unlike)
                        + unlike * braking
                        + min(c_distance, plan_distance[j]) * spread
                    )
                    pair = apart - relative - contact
                    if pair <= 0.0:  # too close to tell: compare the samples below
                        close[n_close] = j
                        n_close += 1
                    elif pair < margin:
                        margin, threat = pair, j
            sampled = near_obstacle or n_close > 0
            left_here = 0.0
            if sampled:  # the candidate's samples, only when something needs them
                left_here = _plan(
                    x,
                    y,
                    pose[i, 2],
                    speed[i],
                    turn_rate[i],
                    cv,
                    cw,
                    fish,
                    profile,
                    candidate,
                    candidate_travel,
                )
            if near_obstacle:
                gap = _obstacle_margin(
                    candidate, candidate_travel, left_here, clear_of, radius, world, gaps
                )
                if gap < margin:
                    margin, threat = gap, -1
            for q in range(n_close):
                if margin <= best_margin:  # no better than an option already tried
                    break
                j = close[q]
                if not planned[j]:  # not sampled yet: its plan's samples
                    left[j] = _plan(
                        pose[j, 0],
                        pose[j, 1],
                        pose[j, 2],
                        speed[j],
                        turn_rate[j],
                        plan_v[j],
                        plan_w[j],
                        fish,
                        profile,
                        plans[j],
                        travel[j],
                    )
                    planned[j] = True
                pair = _pair_margin(
                    candidate,
                    candidate_travel,
                    left_here,
                    plans[j],
                    travel[j],
                    left[j],
                    contact,
                    2.0 * radius,
                    gaps,
                    swum,
                )
                if pair < margin:
                    margin, threat = pair, j
            if first_threat == -2:
                first_threat = threat
            if option == _COMMAND and margin <= 0.0 and not held_here and way_out[i] > 0:
                turn_away = escape_turn[i]  # the way out it took lately: no turning back
            elif option == _COMMAND and margin <= 0.0 and not held_here:
                # the way out: away from that fish, or up the obstacle's distance field
                if threat >= 0:
                    away_x, away_y = x - pose[threat, 0], y - pose[threat, 1]
                else:
                    here = point_gap(x, y, world)[0]
                    away_x, away_y = gap_gradient(x, y, here, 0.5 * radius, world)
                turn_away = _turn_towards(away_x, away_y, pose[i, 2])
            if margin > best_margin:
                best_margin, best = margin, option
                plan_v1[i], plan_turn[i], plan_distance[i] = c_v1, c_turn, c_distance
                best_sampled = sampled
                if sampled:
                    copy_rows_into(plans[i], candidate)
                    copy_into(travel[i], candidate_travel)
                    left[i] = left_here
                best_v, best_w, best_speed_gear, best_direction_gear = (
                    cv,
                    cw,
                    speed_gear,
                    direction_gear,
                )
            if best_margin > 0.0:
                break
        # decided: later fish compare against this plan (its samples now, or when needed)
        plan_v[i], plan_w[i] = best_v, best_w
        planned[i] = best_sampled
        # left creeping or stopped by a fish of lower priority (or, while making way itself,
        # by any follower): that fish makes way, turning away from this one (at once if it is
        # still to come this step, else from the next)
        j = first_threat
        if best >= _CREEP:  # remember the way out it takes, for a while
            escape_turn[i], way_out[i] = turn_away, escape_steps
            blocked[i] += 1
        else:
            blocked[i] = 0
        stuck = blocked[i] >= escape_steps  # making way, and blocked, for a while
        pushes = j >= 0 and (
            priority[j] > priority[i] or (making_way and stuck and priority[j] > 0)
        )
        if best >= _CREEP and pushes and making_way_left[j] == 0:
            escape_turn[j] = _turn_towards(pose[j, 0] - x, pose[j, 1] - y, pose[j, 2])
            making_way_left[j] = 1  # renewed each step while it is in the way
        if best != _COMMAND:
            replaced += 1
            v[i], w[i] = best_v, best_w
            gear_v[i], gear_p[i] = best_speed_gear, best_direction_gear
            reach[i] = max(speed[i], best_v, speed_table[1]) * (dt + speed_time_constant)
    return replaced


class GuardStage:
    """Stage: the guard (:func:`guard`): no command is sent after which a fish could not brake
    to a stop clear of everything. ``replaced`` counts the commands it replaced."""

    name = "guard"

    def __init__(self, setup: Setup) -> None:
        fish = setup.fish
        self.setup = setup
        self.rules = GuardRules(
            buffer=max(0.5 * (setup.keep - fish.radius), 0.0),
            by_rank=np.argsort(setup.rank, kind="stable").astype(np.int64),
            escape_steps=max(1, round(4.0 * fish.turn_time_constant / setup.dt)),  # 4 tau_w
            profile=braking_profile(fish.speed_time_constant, fish.turn_time_constant),
        )
        self.reset(setup)

    def reset(self, setup: Setup) -> None:
        n = setup.n_fish
        self.memory = GuardMemory(*(np.zeros(n, dtype=np.int64) for _ in range(5)))
        self.work = GuardWork(
            plans=np.zeros((n, BRAKING_SAMPLES + 2, 2)),
            travel=np.zeros((n, BRAKING_SAMPLES + 2)),
            left=np.zeros(n),
            planned=np.zeros(n, dtype=bool),
        )
        self.replaced = 0

    def __call__(self, step: Step) -> None:
        self.replaced += guard(
            step.now,
            step.commands,
            self.setup.world,
            self.setup.model,
            self.rules,
            self.memory,
            self.work,
            step.sweep,
        )
