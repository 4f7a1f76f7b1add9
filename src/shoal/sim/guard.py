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
  towards the way out (the direction that opens at once every gap within a radius of the
  fish's buffer and the one that kept it from its command: between a wall and a neighbour,
  their bisector), then speed 0 turning hard that way, then both gears 0; if none is clear it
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
``g_a``, ``g_b`` from an obstacle never closer than ``(g_a + g_b - s) / 2``); the samples keep
the whole buffer, that bound between them half of it (it is far below the true gap of a fish
swimming past a wall, and held to the whole buffer it would let a fish at its edge leave only
straight away from everything: measured, fish held at walls for minutes). Most pairs need
no samples: two plans can part by no more than their speeds and headings allow (the step's
speed difference, the braking distance of the difference of their speeds, and the shorter
distance times the angle between their headings, bounded by how far each may still turn), so
a pair further apart than that plus the contact distance is clear.

In moving water a fish cannot stop: the water carries it. There a plan is one step of the
command, then *holding its place* (:func:`_plan_holding`): the command made good for (0, 0),
which turns the fish to face upstream and has it swim against the current (and, nearer than two
buffers to an obstacle or a wall, back away from it: :func:`leave_velocity`), as the current's
fallback stage carries it out (:class:`shoal.sim.drift.FallbackStage`, the same function,
:func:`made_good_command`); it is stepped by the fish model with the current to first order
about the fish (its value and derivatives there now) and sampled after every step, to a horizon
in which a fish can turn round. The plan allowed a step before is then, one step on, exactly the
plan that holds from there (a test), as in still water; what keeps this from being a proof is
that a gear-driven fish holds its place only to within its gears (it creeps by a fraction of a
gear, so a plan's last step can take what margin the plan before had), that the current along
the plan is a first-order one, and that a fish left with no clear option takes the least bad.
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import numba
import numpy as np

from ..compiling import BoundKernel, hypot, inner_kernel
from ..fish import nearest_gear, wrap
from .arrays import copy_into, copy_rows_into, largest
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

__all__ = [
    "BRAKING_SAMPLES",
    "GuardStage",
    "braking_profile",
    "guard",
    "holding_samples",
    "holding_water",
    "leave_velocity",
    "made_good_command",
]

BRAKING_SAMPLES = 8  # samples of the braking part of a plan
_BRAKING_SPAN = 4.0  # the last sample, in speed time constants
# the options tried for a command, in order
_COMMAND, _HALF_SPEED, _CREEP, _STOP_TURNING, _STOP = range(5)
_OPTIONS = 5
_LEAST_BUFFER = 0.02  # of the radius: the samples' own error is far below it
_ESCAPE_NORMALS = 8  # the most ways a fish's way out keeps clear of at once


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


@inner_kernel
def _braking(dt: float, speed_decay: float) -> float:  # pragma: no cover - compiled
    """The whole distance braking swims per unit of speed, as the fish model's steps add it
    up: the sum of dt (v_k + v_k+1) / 2 with v_k = a^k, i.e. (dt / 2) (1 + a) / (1 - a)."""
    return 0.5 * dt * (1.0 + speed_decay) / (1.0 - speed_decay)


@inner_kernel
def _turn_towards(dx: float, dy: float, heading: float) -> int:  # pragma: no cover - compiled
    """The hard direction gear (-7 left, 7 right) that turns a fish heading ``heading``
    towards the direction (dx, dy) the shorter way."""
    return -7 if math.sin(math.atan2(dy, dx) - heading) > 0.0 else 7


def holding_samples(
    dt: float, speed_time_constant: float, turn_time_constant: float, max_turn: float
) -> IntArray:
    """Moving water: after how many steps of the fish model a plan's samples are taken: after
    every step, up to a horizon in which a fish can turn round and hold its place,
    ``dt + 4 tau_v + pi / w_max + tau_w``. Every step, so that a plan's tail one step on is
    sampled at the same times as the plan that holds from there (what keeps the guard's
    induction in moving water: the plan allowed a step before is still an option)."""
    horizon = dt + 4.0 * speed_time_constant + math.pi / max_turn + turn_time_constant
    return np.arange(1, math.ceil(horizon / dt - 1e-9) + 1, dtype=np.int64)


@inner_kernel
def made_good_command(
    v: float,
    w: float,
    heading: float,
    speed: float,
    turn_rate: float,
    cx: float,
    cy: float,
    fish: FishModel,
    offset: float,
) -> tuple[float, float]:  # pragma: no cover - compiled
    """The command that gives a fish's controlled point (``offset`` ahead) the ground velocity
    that (v, w) gives it in still water, in the current (cx, cy) (``v' = v - c . e``,
    ``w' = w - (c . n) / d``, :func:`shoal.sim.drift.made_good`), saturated and, for a
    gear-driven fish, in gears: the nearest ones. A stopped fish (v = 0, turning or not) is
    given the speed that would bring its speed through the water (``speed`` now) to ``v'`` in
    one step (:func:`_deadbeat`; measured, a fish stopped and turning in 3.6 mm/s of water,
    less than half a speed gear, was given gear 0 and drifted 2.5 mm/s into a rock for 8 s),
    and one holding its place ((v, w) = (0, 0)), while ``w'`` is within half a gear of
    straight, the yaw rate that would bring its own (``turn_rate``) to ``w'`` in one step,
    with the turn that faces it upstream added (:func:`_upstream_turn`), kept within a gear
    either side; then their nearest gears. Between two gears it dithers
    about ``v'`` and ``w'`` instead of keeping the nearest gear, which lets it creep up or
    down stream or sideways by up to half a gear for as long as it holds. (Deadbeat turns
    beyond a gear were measured and not taken: fish swinging their bodies at the river's
    banks touched.) A fish holding its place that faces downstream (``c . e > 0``: it cannot
    swim against the water, and ``w'`` vanishes as it faces straight downstream) turns round
    at its full rate the shorter way upstream, instead of drifting while ``w'`` turns it at
    ``|c| / d``."""
    cos, sin = math.cos(heading), math.sin(heading)
    along, across = cx * cos + cy * sin, cy * cos - cx * sin
    cv = min(max(v - along, 0.0), fish.max_speed)
    cw = min(max(w - across / offset, -fish.max_turn), fish.max_turn)
    if v == 0.0 and w == 0.0 and along > 0.0:  # holding, facing downstream: turn round
        cw = -fish.max_turn if across > 0.0 else fish.max_turn
    if not fish.gear_drive:
        return cv, cw
    if v == 0.0:  # stopped (turning or not): the speed gear nearest to the deadbeat speed
        cv = min(max(_deadbeat(cv, speed, fish.speed_decay), 0.0), fish.max_speed)
    if v == 0.0 and w == 0.0:  # holding: the direction gear nearest to the deadbeat turn
        one = fish.turn_table[6] - fish.turn_table[7]  # one direction gear (gear 0 is index 7)
        if abs(cw) < 0.5 * one:
            cw += _upstream_turn(heading, cx, cy, fish)
            cw = min(max(_deadbeat(cw, turn_rate, fish.turn_decay), -one), one)
    speed_gear = nearest_gear(cv, fish.speed_table)
    return fish.speed_table[speed_gear], fish.turn_table[nearest_gear(cw, fish.turn_table)]


@numba.njit(cache=True, inline="always")
def _upstream_turn(
    heading: float, cx: float, cy: float, fish: FishModel
) -> float:  # pragma: no cover - compiled
    """A gear-driven fish holding its place in the current (cx, cy): the yaw rate, added to
    ``w' = -(c . n) / d``, that turns it to face upstream, ``e (1 - a) / (2 dt)`` for a heading
    ``e`` off upstream (``a`` = exp(-dt / tau_w)): from rest, deadbeat (:func:`_deadbeat`), it
    asks for half a direction gear (so rounds to one) while ``e`` is more than what a step of
    a gear turns the fish, ``one dt``. Its point ahead holds still only to within half a gear
    of turn, so a fish at an angle to slow water, whose ``w'`` is less than that, would creep
    across the water at ``c . n`` for as long as it holds (measured, draw 2205 of
    ``bench_odd_maps.py``: a leader at 34 degrees to a current of 1.4 mm/s crept 0.8 mm/s
    sideways into a follower holding beside it, over 74 s); facing upstream, it creeps across
    no more than about ``|c| sin(one dt)``."""
    if cx == 0.0 and cy == 0.0:
        return 0.0
    off = wrap(math.atan2(-cy, -cx) - heading)
    return off * (1.0 - fish.turn_decay) / (2.0 * fish.dt)


@numba.njit(cache=True, inline="always")
def _deadbeat(target: float, now: float, decay: float) -> float:  # pragma: no cover - compiled
    """The command that brings a first-order lag (``decay`` = exp(-dt / tau) a step) from
    ``now`` to ``target`` in one step: ``target + decay (target - now) / (1 - decay)``."""
    return target if decay <= 0.0 else target + decay * (target - now) / (1.0 - decay)


@numba.njit(cache=True, inline="always")
def _backing_distance(fish: FishModel, rules: GuardRules) -> float:  # pragma: no cover - compiled
    """How near (from its centre) to an obstacle or a wall a fish holding its place in moving
    water backs away from it: two buffers beyond its radius."""
    return fish.radius + 2.0 * max(rules.buffer, _LEAST_BUFFER * fish.radius)


@inner_kernel
def leave_velocity(
    x: float, y: float, fish: FishModel, rules: GuardRules, world: ObstacleArrays
) -> tuple[float, float]:  # pragma: no cover - compiled
    """Moving water: the ground velocity with which a fish at (x, y) holding its place backs
    away from the nearest obstacle or wall, where it is nearer than two buffers beyond its
    radius (``keep``): ``min((keep - gap) / tau_v, s_1 / 2)`` up the distance field's gradient
    (``s_1`` speed gear 1), else none. A gear-driven fish holds its place only to within its
    gears and creeps by up to ``gear d (1 - e^(-dt / tau_w)) / 2`` sideways (about a millimetre
    a second); backing away faster than that where it is near, it comes to rest about
    ``tau_v`` times that creep inside ``keep``, clear of its buffer, instead of creeping into
    the bank for as long as it is held."""
    keep = _backing_distance(fish, rules)
    gap = point_gap(x, y, world)[0]
    if gap >= keep:
        return 0.0, 0.0
    away_x, away_y = gap_gradient(x, y, gap, 0.25 * fish.radius, world)
    norm = hypot(away_x, away_y)
    if norm == 0.0:
        return 0.0, 0.0
    lag = max(fish.speed_time_constant, fish.dt)
    speed = min((keep - gap) / lag, 0.5 * fish.speed_table[1]) / norm
    return speed * away_x, speed * away_y


@inner_kernel
def holding_water(
    x: float,
    y: float,
    cx: float,
    cy: float,
    fish: FishModel,
    rules: GuardRules,
    world: ObstacleArrays,
) -> tuple[float, float]:  # pragma: no cover - compiled
    """The water a fish at (x, y) holding its place makes good, in a current (cx, cy): the
    current less :func:`leave_velocity` (holding its place in water moving at ``c - u`` moves
    it at ``u`` over the ground)."""
    ux, uy = leave_velocity(x, y, fish, rules, world)
    return cx - ux, cy - uy


@inner_kernel
def _plan_holding(
    i: int,
    school: School,
    v: float,
    w: float,
    made_good: bool,
    fish: FishModel,
    rules: GuardRules,
    world: ObstacleArrays,
    drift: FloatArray,
    points: FloatArray,
    travel: FloatArray,
) -> float:  # pragma: no cover - compiled
    """Fish ``i``'s plan in moving water, as the step will carry it out: one step of (v, w)
    (made good for the current if ``made_good``: :func:`made_good_command`), then holding its
    place (the command made good for (0, 0): it turns to face upstream and swims against the
    water; near an obstacle or a wall it backs away, :func:`leave_velocity`), stepped by the
    fish model (:func:`shoal.fish.advance`) with the water's ``drift``
    ((3, 2): the current at the fish now and its derivatives, :func:`_water_at`) added at
    each step at its middle (:class:`shoal.sim.drift.DriftStage`), sampled into ``points``
    and ``travel`` after the steps ``rules.holding`` (every step). Returns how far it may go
    in one more step (its ground speed at the end for ``dt``: the next step's plan looks
    further)."""
    x0, y0, heading = school.pose[i, 0], school.pose[i, 1], school.pose[i, 2]
    speed, turn_rate, dt = school.speed[i], school.turn_rate[i], fish.dt
    x, y = x0, y0
    points[0, 0], points[0, 1] = x, y
    travel[0], path, q = 0.0, 0.0, 1
    # how far it may swim before it could be near enough to anything to back away from it
    room = point_gap(x0, y0, world)[0] - _backing_distance(fish, rules)
    swum = 0.0
    for s in range(rules.holding[-1]):
        cx, cy = _water_at(x - x0, y - y0, drift)
        cv, cw = v, w
        if s > 0 or (made_good and v == 0.0 and w == 0.0):
            hx, hy = cx, cy
            if swum >= room:  # (else nothing is near enough for it to back away from)
                hx, hy = holding_water(x, y, cx, cy, fish, rules, world)
            cv, cw = made_good_command(
                0.0, 0.0, heading, speed, turn_rate, hx, hy, fish, rules.offset
            )
        elif made_good:
            cv, cw = made_good_command(v, w, heading, speed, turn_rate, cx, cy, fish, rules.offset)
        v1 = cv + (speed - cv) * fish.speed_decay
        w1 = cw + (turn_rate - cw) * fish.turn_decay
        middle = heading + 0.25 * dt * (turn_rate + w1)
        sx = dt * 0.5 * (speed + v1) * math.cos(middle)
        sy = dt * 0.5 * (speed + v1) * math.sin(middle)
        # the water at the middle of the step, as the drift stage takes it
        cx, cy = _water_at(x + 0.5 * (sx + dt * cx) - x0, y + 0.5 * (sy + dt * cy) - y0, drift)
        dx, dy = sx + dt * cx, sy + dt * cy
        x, y, heading = x + dx, y + dy, heading + 0.5 * dt * (turn_rate + w1)
        speed, turn_rate = v1, w1
        path += hypot(dx, dy)
        swum += hypot(dx, dy)
        if s + 1 == rules.holding[q - 1]:
            points[q, 0], points[q, 1], travel[q] = x, y, path
            path, q = 0.0, q + 1
    cx, cy = _water_at(x - x0, y - y0, drift)
    ground = hypot(speed * math.cos(heading) + cx, speed * math.sin(heading) + cy)
    return ground * dt


@numba.njit(cache=True, inline="always")
def _water_at(
    dx: float, dy: float, drift: FloatArray
) -> tuple[float, float]:  # pragma: no cover - compiled
    """The current (dx, dy) from a fish, to first order: ``c + (dc/dx) dx + (dc/dy) dy`` from
    ``drift`` (3, 2): the current at the fish and its derivatives along x and y."""
    return (
        drift[0, 0] + drift[1, 0] * dx + drift[2, 0] * dy,
        drift[0, 1] + drift[1, 1] * dx + drift[2, 1] * dy,
    )


@inner_kernel
def _extent(
    points: FloatArray, travel: FloatArray, left: float
) -> float:  # pragma: no cover - compiled
    """How far from its start a sampled plan may take a fish: on the interval between samples
    a and b, of path length s, no further than ``(|a| + |b| + s) / 2`` (an ellipse), after the
    last no further than it plus ``left``."""
    x0, y0 = points[0, 0], points[0, 1]
    before, far = 0.0, 0.0
    for q in range(1, points.shape[0]):
        here = hypot(points[q, 0] - x0, points[q, 1] - y0)
        far = max(far, 0.5 * (before + here + travel[q]))
        before = here
    return max(far, before + left)


@inner_kernel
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
    """The braking plan of one fish in still water for the command (v, w): its samples into
    ``points`` (K + 2, 2), what it swims between them into ``travel`` (K + 2; entry q for the
    interval ending at sample q). Returns what it swims after the last sample. The step is the
    fish model's own (:func:`shoal.fish.advance`)."""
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


@inner_kernel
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


@inner_kernel
def _margin(
    gaps: FloatArray, swum: FloatArray, left: float, keep: float, touching: float
) -> float:  # pragma: no cover - compiled
    """The least of a plan's gaps beyond what it keeps (positive: clear): ``gaps`` at the
    samples (to an obstacle, or to another fish), ``swum`` between them (entry q for the
    interval ending at sample q; for two fish, both), ``left`` after the last.

    Every sample keeps ``keep``; already closer than that (but not ``touching``), a plan is
    judged against where it is: it may only get further away. Between two samples the gap is
    bounded from below by ``(g_a + g_b - s) / 2`` (the fish could have swum half the interval
    straight at what it keeps from); that bound need only keep halfway into the buffer
    (between ``keep`` and ``touching``, and never less than ``touching``): it is far below
    the true gap of a fish swimming past a wall, and held to ``keep`` itself it would let a
    fish at the edge of its buffer leave only straight away from everything. The step itself
    (the first interval) of a fish already inside its buffer is judged by its end alone."""
    inside = gaps[0] < keep
    limit = max(gaps[0], touching) if inside else keep
    between = max(limit - 0.5 * (keep - touching), touching)
    worst = np.inf
    for q in range(1, gaps.shape[0]):
        worst = min(worst, gaps[q] - limit)
        if q > 1 or not inside:
            worst = min(worst, 0.5 * (gaps[q - 1] + gaps[q] - swum[q]) - between)
    return float(min(worst, gaps[-1] - left - limit))


@inner_kernel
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


@inner_kernel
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
        gaps[q] = hypot(points_i[q, 0] - points_j[q, 0], points_i[q, 1] - points_j[q, 1])
        swum[q] = travel_i[q] + travel_j[q]
    return _margin(gaps, swum, left_i + left_j, contact, touching)


@inner_kernel
def _best_escape(normals: FloatArray, count: int) -> tuple[float, float, float]:  # pragma: no cover
    """The unit direction u that opens every gap fastest, ``max_u min_k u . n_k`` over the
    first ``count`` unit normals ``n_k`` (rows of ``normals``), and that least rate. In the
    plane an optimum with a positive rate is one of the normals or the bisector of two of them
    (where two rates are equal, both within 90 degrees), so those are the candidates; where no
    direction opens every gap the rate returned is <= 0 (not necessarily the least bad)."""
    best, best_x, best_y = -np.inf, 0.0, 0.0
    for a in range(count):
        for b in range(a, count):
            ux, uy = normals[a, 0] + normals[b, 0], normals[a, 1] + normals[b, 1]
            norm = hypot(ux, uy)
            if norm < 1e-12:
                continue
            ux, uy = ux / norm, uy / norm
            worst = np.inf
            for k in range(count):
                worst = min(worst, ux * normals[k, 0] + uy * normals[k, 1])
            if worst > best:
                best, best_x, best_y = worst, ux, uy
    return best_x, best_y, best


@numba.njit(cache=True, inline="always")
def _add_normal(normals: FloatArray, count: int, dx: float, dy: float) -> int:  # pragma: no cover
    """Append the unit vector along (dx, dy) to ``normals`` if there is room; the new count."""
    norm = hypot(dx, dy)
    if norm < 1e-12 or count >= normals.shape[0]:
        return count
    normals[count, 0], normals[count, 1] = dx / norm, dy / norm
    return count + 1


@inner_kernel
def _way_out(
    i: int, threat: int, pose: FloatArray, sweep: SweepIndex, step: GuardPass, world: ObstacleArrays
) -> int:  # pragma: no cover - compiled
    """The direction gear (-7 left, 7 right) that turns fish ``i`` towards the way out.

    Everything within a radius of what the fish keeps from it (the obstacle or wall nearest,
    up the distance field, and each fish within reach beyond the contact distance), and the
    ``threat`` that kept it from its command (fish ``threat``, or the obstacles and walls for
    -1; -2 for none), is a way the fish must not go; the way out opens all of those gaps at
    once, as fast as can be (:func:`_best_escape`: between a wall and a neighbour, the bisector
    of the two ways away). With only one of them, or where no direction opens them all (hemmed
    in on every side), away from the threat, else from the nearest."""
    order, axis, place = sweep.order, sweep.axis[0], step.ranks[_PLACE]
    contact, clear_of, radius = step.limits[_CONTACT], step.limits[_CLEAR_OF], step.limits[_RADIUS]
    window = 2.0 * step.limits[_FARTHEST] + contact
    x, y = pose[i, 0], pose[i, 1]
    here = point_gap(x, y, world)[0]
    away_x, away_y = gap_gradient(x, y, here, 0.5 * radius, world)
    nearest = here - clear_of
    normals = np.empty((_ESCAPE_NORMALS, 2))
    count = _add_normal(normals, 0, away_x, away_y) if nearest < radius or threat == -1 else 0
    for direction in (-1, 1):
        a = place[i] + direction
        while 0 <= a < pose.shape[0]:
            j = order[a]
            if abs(pose[j, axis] - pose[i, axis]) > window:
                break
            a += direction
            dx, dy = x - pose[j, 0], y - pose[j, 1]
            apart = hypot(dx, dy) - contact
            if apart < radius or j == threat:
                count = _add_normal(normals, count, dx, dy)
            if apart < nearest and threat == -2:
                nearest, away_x, away_y = apart, dx, dy
    if threat >= 0:
        away_x, away_y = x - pose[threat, 0], y - pose[threat, 1]
    if count > 1:
        ux, uy, rate = _best_escape(normals, count)
        if rate > 0.0:
            away_x, away_y = ux, uy
    return _turn_towards(away_x, away_y, pose[i, 2])


class GuardPass(NamedTuple):
    """One step of the guard: what it works out per fish, in few arrays (each array a helper
    takes costs numba a reference count at every call, so the hot helpers take few).

    ``brief`` (6, n): per fish, how far it may go under any plan (``_REACH``), its plan in
    brief (``_V1``, ``_TURN``, ``_DISTANCE``: see :func:`_summary`; braking from now until it
    is decided) and its command (``_PLAN_V``, ``_PLAN_W``: both gears 0 until decided).
    ``ranks`` (3, n): where each fish is in the sweep order (``_PLACE``), its place in the order
    of priority (``_PRIORITY``), and the list of fish a candidate is compared with sample by
    sample (``_CLOSE``). ``candidate`` (K + 2, 2): one candidate plan's samples; ``samples``
    (3, K + 2): what it swims between them, and the margins' work space. ``limits`` (7,): what
    a fish keeps from obstacles and walls from its centre (``_CLEAR_OF``), from another fish
    (``_CONTACT``), the farthest reach of any fish (``_FARTHEST``), the braking distance per
    unit of speed (``_BRAKING``), 1 in moving water (``_MOVING``), the fish's radius
    (``_RADIUS``) and how many steps a way out is kept (``_ESCAPE``). ``work``: the plans'
    samples, kept from step to step."""

    brief: FloatArray
    ranks: IntArray
    candidate: FloatArray
    samples: FloatArray
    limits: FloatArray
    work: GuardWork


_REACH, _V1, _TURN, _DISTANCE, _PLAN_V, _PLAN_W = range(6)
_PLACE, _PRIORITY, _CLOSE = range(3)
_CLEAR_OF, _CONTACT, _FARTHEST, _BRAKING, _MOVING, _RADIUS, _ESCAPE = range(7)


@numba.njit(cache=True, inline="always")
def _begin(
    school: School,
    commands: Commands,
    fish: FishModel,
    rules: GuardRules,
    work: GuardWork,
    sweep: SweepIndex,
) -> GuardPass:  # pragma: no cover - compiled
    """A step's :class:`GuardPass`: every fish braking from now, nothing sampled yet."""
    speed, v, speed_table = school.speed, commands.v, fish.speed_table
    n, k = school.pose.shape[0], work.plans.shape[1]
    brief = np.zeros((6, n))
    ranks = np.empty((3, n), np.int64)
    for a in range(n):
        ranks[_PLACE, sweep.order[a]] = a
        ranks[_PRIORITY, rules.by_rank[a]] = a
    # how far any fish may go under any plan: one step at the largest of its speed, its
    # command and creeping, then its braking
    for i in range(n):
        brief[_REACH, i] = max(speed[i], v[i], speed_table[1]) * (
            fish.dt + fish.speed_time_constant
        )
        brief[_V1, i], brief[_TURN, i], brief[_DISTANCE, i] = _summary(
            speed[i], school.turn_rate[i], 0.0, 0.0, fish
        )
    work.planned[:] = False
    clear_of = fish.radius + max(rules.buffer, _LEAST_BUFFER * fish.radius)
    limits = np.array(
        (
            clear_of,
            2.0 * clear_of,
            largest(brief[_REACH]),
            _braking(fish.dt, fish.speed_decay),
            1.0 if rules.holding.shape[0] > 0 else 0.0,
            fish.radius,
            float(rules.escape_steps),
        )
    )
    return GuardPass(brief, ranks, np.empty((k, 2)), np.empty((3, k)), limits, work)


@inner_kernel
def _hold_from_now(
    school: School,
    fish: FishModel,
    rules: GuardRules,
    world: ObstacleArrays,
    drift: FloatArray,
    step: GuardPass,
) -> None:  # pragma: no cover - compiled
    """In moving water, every fish's plan at the start of a step: holding its place from now
    (:func:`_plan_holding`), sampled; its extent the fish's reach, and the farthest of them
    the step's (it grows as the fish decide)."""
    work, brief = step.work, step.brief
    made_good = step.limits[_MOVING] > 0.0  # (True; a literal would compile _plan_holding twice)
    for i in range(school.pose.shape[0]):
        left = _plan_holding(
            i,
            school,
            0.0,
            0.0,
            made_good,
            fish,
            rules,
            world,
            drift[i],
            work.plans[i],
            work.travel[i],
        )
        work.left[i], work.planned[i] = left, True
        brief[_REACH, i] = _extent(work.plans[i], work.travel[i], left)
    step.limits[_FARTHEST] = largest(brief[_REACH])


@numba.njit(cache=True, inline="always")
def _mode(
    i: int, wants_to_stop: bool, held: bool, memory: GuardMemory, escape_steps: int
) -> tuple[bool, bool, bool, int, bool]:  # pragma: no cover - compiled
    """How fish ``i`` is to be guarded this step: (it wants to stop, it is held (only creeping
    or turning in place will do), it is making way, the direction gear of its way out, whether
    that way out is still to be found (:func:`_way_out`)). Counts its memory down."""
    turn_away = 7  # the direction gear that turns towards the way out (set by option 0)
    find_way_out = False
    if memory.way_out[i] > 0:
        memory.way_out[i] -= 1
    making_way = memory.making_way[i] > 0
    if making_way:  # a fish of higher priority is stuck against it: move off
        memory.making_way[i] -= 1
        wants_to_stop, held = False, True
        turn_away = memory.escape_turn[i]
    elif memory.turning_free[i] > 0 and not wants_to_stop:  # still turning free: keep at it
        memory.turning_free[i] -= 1
        held = True
        turn_away = memory.escape_turn[i]
    elif held:
        memory.turning_free[i] = escape_steps
        find_way_out = True
    return wants_to_stop, held, making_way, turn_away, find_way_out


@numba.njit(cache=True, inline="always")
def _option(
    option: int,
    gears: tuple[int, int],
    v: float,
    w: float,
    fish: FishModel,
    turn_away: int,
    wants_to_stop: bool,
    held: bool,
) -> tuple[bool, int, int, float, float]:  # pragma: no cover - compiled
    """Option ``option`` for a fish whose command is ``gears`` = (speed gear, direction gear),
    (v, w) (see the module): (whether it is one, speed gear, direction gear, v, w).
    ``_STOP_TURNING`` for a fish that wants to stop is a plain stop; a fish that wants to stop
    tries no slower command, and one held by a given command only the creep and the stops."""
    if (wants_to_stop and _COMMAND < option < _STOP_TURNING) or (held and option < _CREEP):
        return False, 0, 0, 0.0, 0.0
    speed_gear, direction_gear = gears
    if option == _HALF_SPEED:
        speed_gear = gears[0] // 2
        if fish.gear_drive and speed_gear == 0:
            return False, 0, 0, 0.0, 0.0  # that is a stop: the creep and the stops try it
        v = fish.speed_table[speed_gear] if fish.gear_drive else 0.5 * v
    elif option == _CREEP:  # turning towards the way out
        speed_gear, v = 1, fish.speed_table[1]
        direction_gear, w = turn_away, fish.turn_table[turn_away + 7]
    elif option == _STOP_TURNING and not wants_to_stop:
        speed_gear, v = 0, 0.0
        direction_gear, w = turn_away, fish.turn_table[turn_away + 7]
    elif option == _STOP or option == _STOP_TURNING:
        speed_gear, direction_gear, v, w = 0, 0, 0.0, 0.0  # gear 0 is 0 (validated)
    return True, speed_gear, direction_gear, v, w


@numba.njit(cache=True, inline="always")
def _bound_neighbours(
    i: int,
    summary: tuple[float, float, float],
    pose: FloatArray,
    speed: FloatArray,
    order: IntArray,
    axis: int,
    dt: float,
    brief: FloatArray,
    ranks: IntArray,
    limits: FloatArray,
) -> tuple[float, int, int]:  # pragma: no cover - compiled
    """The fish near enough to fish ``i``'s candidate (its ``summary``: v1, turn, distance) to
    matter, taken along the sweep ``order`` on ``axis``: (the least margin of those the cheap
    bound clears, the fish it belongs to (-1: none), how many are too close to tell, listed in
    ``ranks[_CLOSE]``; ``brief``, ``ranks``, ``limits``: see :class:`GuardPass`)."""
    c_v1, c_turn, c_distance = summary
    contact, braking = limits[_CONTACT], limits[_BRAKING]
    x, y, reach = pose[i, 0], pose[i, 1], brief[_REACH, i]
    n = pose.shape[0]
    # int64 from the start: a literal -1 or 0 here would have numba compile the callers' next
    # kernel (_sampled_margin) a second time, for the literal types
    margin, threat, n_close = np.inf, np.int64(-1), np.int64(0)
    window = reach + limits[_FARTHEST] + contact
    for direction in (-1, 1):
        a = ranks[_PLACE, i] + direction
        while 0 <= a < n:
            j = order[a]
            if abs(pose[j, axis] - pose[i, axis]) > window:
                break
            a += direction
            # too far apart across the axis already: the distance, no shorter, would say so
            across = abs(pose[j, 1 - axis] - pose[i, 1 - axis])
            if across - reach - brief[_REACH, j] > contact:
                continue
            apart = hypot(pose[j, 0] - x, pose[j, 1] - y)
            if apart - reach - brief[_REACH, j] > contact:
                continue
            # the plans can part no more than their speeds and headings allow:
            # D(t) >= apart - what one can move relative to the other
            spread = min(2.0, abs(wrap(pose[i, 2] - pose[j, 2])) + c_turn + brief[_TURN, j])
            unlike = abs(c_v1 - brief[_V1, j])
            relative = (
                dt * max(abs(speed[i] - speed[j]), unlike)
                + unlike * braking
                + min(c_distance, brief[_DISTANCE, j]) * spread
            )
            if limits[_MOVING]:  # the plans hold their places: each no further than its extent
                relative = reach + brief[_REACH, j]
            pair = apart - relative - contact
            if pair <= 0.0:  # too close to tell: compare the samples
                ranks[_CLOSE, n_close] = j
                n_close += 1
            elif pair < margin:
                margin, threat = pair, j
    return margin, threat, n_close  # type: ignore[return-value]


@numba.njit(cache=True, inline="always")
def _combined(obstacle: float, pairs: float, moving: bool) -> float:  # pragma: no cover
    """An option's margin from its margins from the obstacles and walls and from the other
    fish: the least of them; in moving water, where no option may be clear, the sum of those
    below zero instead, each weighed by the room left (:func:`_weighted`; an option that
    closes on a wall while every option closes on a fish alike is the worse; measured, a fish
    held inside its buffer from another took the creep and the stops by turns, their margins
    from the fish equal within a millimetre, and crept into the rock beside it)."""
    if moving and (obstacle < 0.0 or pairs < 0.0):
        return min(obstacle, 0.0) + min(pairs, 0.0)
    return min(obstacle, pairs)


@numba.njit(cache=True, inline="always")
def _weighted(margin: float, room: float, buffer: float) -> float:  # pragma: no cover
    """Moving water: what an option lacks (a ``margin`` below zero) from something it is
    ``room`` from touching now, weighed by how little of its ``buffer`` is left: times
    ``buffer / room``, 1 outside the buffer, up to 1000 at contact. The sum of
    :func:`_combined` then weighs closing on a rock 3 mm away above closing on a fish 11 cm
    away (measured, draw 19015 of ``bench_random_draws.py``: a fish held between a rock
    behind it and a fish beside it, with every option short by millimetres on both, took
    those that closed on the rock by turns with those that closed on the fish, and drifted
    69 mm into the rock over 14 s). It is no larger for a worse margin, so the guard may
    still stop sampling an option once it is no better than one already tried."""
    if margin >= 0.0 or room >= buffer:
        return margin
    return margin * min(buffer / max(room, 1e-3 * buffer), 1000.0)


@numba.njit(cache=True, inline="always")
def _sample_decided(
    j: int, school: School, fish: FishModel, rules: GuardRules, step: GuardPass
) -> None:  # pragma: no cover - compiled
    """Fish ``j``'s plan, its command decided (``step.brief``), sampled into its row of
    ``step.work`` (in still water a plan is sampled only when another fish first needs it)."""
    work, brief = step.work, step.brief
    work.left[j] = _plan(
        school.pose[j, 0],
        school.pose[j, 1],
        school.pose[j, 2],
        school.speed[j],
        school.turn_rate[j],
        brief[_PLAN_V, j],
        brief[_PLAN_W, j],
        fish,
        rules.profile,
        work.plans[j],
        work.travel[j],
    )
    work.planned[j] = True


@numba.njit(cache=True, inline="always")
def _sampled_margin(
    i: int,
    v: float,
    w: float,
    near_obstacle: bool,
    bound: tuple[float, int, int],
    best_margin: float,
    school: School,
    world: ObstacleArrays,
    fish: FishModel,
    rules: GuardRules,
    step: GuardPass,
    left_here: float,
) -> tuple[float, int, float]:  # pragma: no cover - compiled
    """Fish ``i``'s candidate (v, w) sampled into ``step.candidate`` (unless ``left_here`` >= 0:
    sampled already, that is what it swims after its last sample); the margin and threat of
    ``bound`` (:func:`_bound_neighbours`) lowered by its samples against the obstacles (if
    ``near_obstacle``) and the close fish's plans (sampled when first needed), until no better
    than ``best_margin``. Returns (margin, threat, what it swims after its last sample)."""
    pose, speed, turn_rate = school.pose, school.speed, school.turn_rate
    work = step.work
    plans, travel, left, planned = work.plans, work.travel, work.left, work.planned
    candidate, samples = step.candidate, step.samples
    swum_here, gaps, swum = samples[0], samples[1], samples[2]
    margin, threat, n_close = bound
    if left_here < 0.0:
        left_here = _plan(
            pose[i, 0],
            pose[i, 1],
            pose[i, 2],
            speed[i],
            turn_rate[i],
            v,
            w,
            fish,
            rules.profile,
            candidate,
            swum_here,
        )
    moving = step.limits[_MOVING] > 0.0
    obstacle, pairs, least = np.inf, margin, margin  # the pairs' margin so far; the least
    clear_of = step.limits[_CLEAR_OF]
    if near_obstacle:
        obstacle = _obstacle_margin(
            candidate, swum_here, left_here, clear_of, fish.radius, world, gaps
        )
        if obstacle < least:
            least, threat = obstacle, -1
        if moving:
            obstacle = _weighted(obstacle, gaps[0] - fish.radius, clear_of - fish.radius)
    margin = _combined(obstacle, pairs, moving)
    for q in range(n_close):
        if margin <= best_margin:  # no better than an option already tried
            break
        j = step.ranks[_CLOSE, q]
        if not planned[j]:  # not sampled yet (in still water): its plan's samples
            _sample_decided(j, school, fish, rules, step)
        pair = _pair_margin(
            candidate,
            swum_here,
            left_here,
            plans[j],
            travel[j],
            left[j],
            step.limits[_CONTACT],
            2.0 * fish.radius,
            gaps,
            swum,
        )
        if pair < least:
            least, threat = pair, j
        if moving:
            pair = _weighted(pair, gaps[0] - 2.0 * fish.radius, 2.0 * (clear_of - fish.radius))
        pairs = min(pairs, pair)
        margin = _combined(obstacle, pairs, moving)
    return margin, threat, left_here


@numba.njit(cache=True, inline="always")
def _way_out_from(
    i: int,
    threat: int,
    pose: FloatArray,
    sweep: SweepIndex,
    step: GuardPass,
    world: ObstacleArrays,
    memory: GuardMemory,
) -> int:  # pragma: no cover - compiled
    """The direction gear that turns fish ``i`` away: the way out it took lately (no turning
    back), else :func:`_way_out`."""
    if memory.way_out[i] > 0:
        return int(memory.escape_turn[i])
    return _way_out(i, threat, pose, sweep, step, world)


@numba.njit(cache=True, inline="always")
def _make_way(
    i: int,
    threat: int,
    making_way: bool,
    turn_away: int,
    pose: FloatArray,
    memory: GuardMemory,
    step: GuardPass,
    sweep: SweepIndex,
    world: ObstacleArrays,
) -> None:  # pragma: no cover - compiled
    """Fish ``i`` was left creeping or stopped: remember its way out; if ``threat``, a fish of
    lower priority (or, while fish ``i`` is making way itself and has been blocked for a while,
    any follower), kept it from its command, that fish makes way, turning towards its own way
    out from fish ``i`` and whatever else is near it (:func:`_way_out`; at once if it is still
    to come this step, else from the next)."""
    priority, escape_steps = step.ranks[_PRIORITY], int(step.limits[_ESCAPE])
    memory.escape_turn[i], memory.way_out[i] = turn_away, escape_steps
    memory.blocked[i] += 1
    stuck = memory.blocked[i] >= escape_steps  # making way, and blocked, for a while
    pushes = threat >= 0 and (
        priority[threat] > priority[i] or (making_way and stuck and priority[threat] > 0)
    )
    if pushes and memory.making_way[threat] == 0:
        memory.escape_turn[threat] = _way_out(threat, i, pose, sweep, step, world)
        memory.making_way[threat] = 1  # renewed each step while it is in the way


@numba.njit(cache=True, inline="always")
def _holding_candidate(
    i: int,
    v: float,
    w: float,
    made_good: bool,
    school: School,
    fish: FishModel,
    rules: GuardRules,
    world: ObstacleArrays,
    drift: FloatArray,
    step: GuardPass,
) -> float:  # pragma: no cover - compiled
    """In moving water, fish ``i``'s candidate (v, w) as a plan that holds its place
    (:func:`_plan_holding`; ``made_good``: its first step made good for the current), sampled
    into ``step.candidate``, its extent made the fish's reach; returns what it swims after its
    last sample. ``drift`` (3, 2): the current at the fish and its derivatives."""
    candidate, travel = step.candidate, step.samples[0]
    left_here = _plan_holding(
        i, school, v, w, made_good, fish, rules, world, drift, candidate, travel
    )
    step.brief[_REACH, i] = _extent(candidate, travel, left_here)
    return left_here


@numba.njit(cache=True, inline="always")
def _keep_samples(i: int, step: GuardPass, left_here: float) -> None:  # pragma: no cover - compiled
    """The candidate's samples in ``step`` become fish ``i``'s plan's."""
    work = step.work
    copy_rows_into(work.plans[i], step.candidate)
    copy_into(work.travel[i], step.samples[0])
    work.left[i] = left_here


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
    drift: FloatArray | None,
) -> int:  # pragma: no cover - compiled
    """Replace, in place, every saturated command (``commands.v``, ``.w``, gears) whose braking
    plan is not clear, fish by fish in the order ``rules.by_rank`` (see the module); ``drift``
    (n, 3, 2) the current at each fish and its derivatives, None in still water (numba then
    prunes the moving-water plans by its type). Returns how many commands were replaced."""
    pose, speed, v, w = school.pose, school.speed, commands.v, commands.w
    gear_v, gear_p, escape_steps = commands.speed_gear, commands.direction_gear, rules.escape_steps
    order, axis, horizon = sweep.order, sweep.axis[0], fish.dt + fish.speed_time_constant
    no_threat: int = np.int64(-2)  # type: ignore[assignment]
    step = _begin(school, commands, fish, rules, work, sweep)
    if drift is not None:  # every fish holding its place from now
        _hold_from_now(school, fish, rules, world, drift, step)
    brief, limits = step.brief, step.limits
    for i in rules.by_rank:
        gap = point_gap(pose[i, 0], pose[i, 1], world)[0]
        best_margin, best, first_threat = -np.inf, _COMMAND, -2  # -2: no option tried yet
        wants_to_stop, held, making_way, turn_away, find_way_out = _mode(
            i, v[i] <= 0.0 and not commands.held[i], commands.held[i], memory, escape_steps
        )
        if find_way_out:  # (a literal threat would have numba compile _way_out a second time)
            turn_away = memory.escape_turn[i] = _way_out(i, no_threat, pose, sweep, step, world)
        for option in range(_OPTIONS):
            valid, speed_gear, direction_gear, cv, cw = _option(
                option, (gear_v[i], gear_p[i]), v[i], w[i], fish, turn_away, wants_to_stop, held
            )
            if not valid:
                continue
            made_good = option != _COMMAND or held  # the current's fallback will make it good
            left = -1.0  # in still water, not sampled yet
            if drift is not None:  # (a helper taking bundles costs their reference counts)
                left = _holding_candidate(
                    i, cv, cw, made_good, school, fish, rules, world, drift[i], step
                )
            near = gap - brief[_REACH, i] <= limits[_CLEAR_OF]  # to obstacles or walls
            summary = _summary(speed[i], school.turn_rate[i], cv, cw, fish)
            margin, threat, n_close = bound = _bound_neighbours(
                i, summary, pose, speed, order, axis, fish.dt, brief, step.ranks, limits
            )
            sampled = limits[_MOVING] > 0.0 or near or n_close > 0
            if near or n_close > 0:  # the samples, only when something needs them
                margin, threat, left = _sampled_margin(
                    i, cv, cw, near, bound, best_margin, school, world, fish, rules, step, left
                )
            first_threat = threat if first_threat == -2 else first_threat
            if option == _COMMAND and margin <= 0.0 and not held:
                turn_away = _way_out_from(i, threat, pose, sweep, step, world, memory)
            if margin > best_margin:
                best_margin, best, best_sampled = margin, option, sampled
                best_reach = brief[_REACH, i]
                brief[_V1, i], brief[_TURN, i], brief[_DISTANCE, i] = summary
                if sampled:  # its samples kept: later fish compare against them
                    _keep_samples(i, step, left)
                best_v, best_w, best_gears = cv, cw, (speed_gear, direction_gear)
            if best_margin > 0.0:
                break
        # decided: later fish compare against this plan (its samples now, or when needed)
        brief[_PLAN_V, i], brief[_PLAN_W, i], work.margin[i] = best_v, best_w, best_margin
        work.planned[i], work.replaced[i] = best_sampled, best != _COMMAND
        if best >= _CREEP:
            _make_way(i, first_threat, making_way, turn_away, pose, memory, step, sweep, world)
        else:
            memory.blocked[i] = 0
        if best != _COMMAND:
            v[i], w[i] = best_v, best_w
            gear_v[i], gear_p[i] = best_gears
            brief[_REACH, i] = max(speed[i], best_v, fish.speed_table[1]) * horizon
        if limits[_MOVING]:  # its plan's extent; the sweep's window still holds every plan
            brief[_REACH, i] = best_reach
            limits[_FARTHEST] = max(limits[_FARTHEST], best_reach)
    return int(np.sum(work.replaced))  # every fish was decided: each is in rules.by_rank


class GuardStage:
    """Stage: the guard (:func:`guard`): no command is sent after which a fish could not brake
    to a stop clear of everything. ``replaced`` counts the commands it replaced."""

    name = "guard"

    def __init__(self, setup: Setup) -> None:
        fish = setup.fish
        self.setup = setup
        self._guard = BoundKernel(guard, self.kernel_arguments)
        self.rules = GuardRules(
            buffer=max(0.5 * (setup.keep - fish.radius), 0.0),
            by_rank=np.argsort(setup.rank, kind="stable").astype(np.int64),
            escape_steps=max(1, round(4.0 * fish.turn_time_constant / setup.dt)),  # 4 tau_w
            profile=braking_profile(fish.speed_time_constant, fish.turn_time_constant),
            holding=holding_samples(
                setup.dt, fish.speed_time_constant, fish.turn_time_constant, fish.max_turn_rate
            )
            if setup.current is not None
            else np.zeros(0, dtype=np.int64),
            offset=fish.control_offset,
        )
        self.reset(setup)

    def reset(self, setup: Setup) -> None:
        n = setup.n_fish
        self.memory = GuardMemory(*(np.zeros(n, dtype=np.int64) for _ in range(5)))
        moving = len(self.rules.holding)
        samples = moving + 1 if moving else BRAKING_SAMPLES + 2
        self.work = GuardWork(
            plans=np.zeros((n, samples, 2)),
            travel=np.zeros((n, samples)),
            left=np.zeros(n),
            planned=np.zeros(n, dtype=bool),
            margin=np.zeros(n),
            replaced=np.zeros(n, dtype=bool),
        )
        # the current at each fish and its derivatives, in moving water (:meth:`_water`)
        self.drift = np.zeros((n, 3, 2)) if setup.current is not None else None
        self.replaced = 0
        self.least_bad = np.zeros(n, dtype=bool)

    def kernel_arguments(self, step: Step) -> tuple[Any, ...]:
        """What :func:`guard` takes from ``step`` and this stage (the numbers that
        change from step to step are given at each call)."""
        return (
            step.now,
            step.commands,
            self.setup.world,
            self.setup.model,
            self.rules,
            self.memory,
            self.work,
            step.sweep,
            self.drift,
        )

    def __call__(self, step: Step) -> None:
        moving = step.water is not None
        if moving:  # the water's drift
            self._water(step)
        self.replaced += self._guard(step)
        if moving:  # which commands it kept only as the least bad
            np.less_equal(self.work.margin, 0.0, out=self.least_bad)
            self.least_bad &= ~self.work.replaced

    @property
    def changed(self) -> np.ndarray:
        """(n,) bool: the fish whose command it replaced this step by another option (one of
        the same value included: ``GuardWork.replaced``)."""
        return self.work.replaced

    def _water(self, step: Step) -> None:
        """The current at each fish now and its derivatives along x and y (central
        differences over a tenth of a radius) into ``drift`` (n, 3, 2)."""
        assert step.water is not None and self.setup.current is not None
        assert self.drift is not None
        field, points, t = self.setup.current, step.now.pose[:, :2], step.time
        h = 0.1 * self.setup.fish.radius
        drift = self.drift
        drift[:, 0] = step.water
        for axis in (0, 1):
            ahead, behind = points.copy(), points.copy()
            ahead[:, axis] += h
            behind[:, axis] -= h
            drift[:, 1 + axis] = (field(ahead, t) - field(behind, t)) / (2.0 * h)
