"""Rejoining: a follower that has lost its slot finds its way back to it.

The formation controllers (Desai's l-psi law, the paper's fuzzy rules) are local: they bring a
follower onto a slot that is near and in view. A follower that the safety layers have stopped
against a wall or a neighbour, or that went round the wrong side of an obstacle, can be many
body lengths from its slot with a wall between them; its controller then asks for a turn the
barrier will not give and a speed it cannot swim (l-psi asks to swim backwards), and the fish
stays where it is while its slot swims away (measured: followers held for 150-200 s in the
unseen scenarios' narrow gaps and at the walls of open water).

A follower is *lost* once it is more than ``enter`` from its slot (its controlled point from the
slot point), has not come ``closer`` nearer to it for ``patience`` seconds, and either has hardly
moved in that time or has an obstacle between it and its slot (one that swims on behind its
slot in clear water lags, and its controller brings it back). Once its place is on the path
(not while the school lines up at the start), a lost follower *rejoins* at top speed, by pure
pursuit of an aim at most a look-ahead away: while its slot is in view (nothing between them)
straight for it; else by the shortest way round the obstacles (:func:`route_back`) to the
followers' trail (the leader's path, clear of everything) and along it towards its place in
single file behind the leader, ``single_file`` back from the leader's progress. It hands back
to its controller once it is within ``leave`` of its slot, or once its slot is in view and
within ``in_view`` of it or it is within a look-ahead of its place in single file. A rejoining
follower that moves less than ``held`` in ``patience`` seconds (a neighbour, or the barrier at
a corner between it and its aim, holds it off the route it was given) gets a route from where
it is. The safety layers still apply to the rejoining command. In a current it steers as the
leader does, for the heading through the water that holds its course over the ground.
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import numba
import numpy as np
import shapely
import shapely.ops

from ..compiling import BoundKernel, hypot
from ..fish import wrap
from ..geometry import FreeSpace, build_free_space
from ..planning.legs import visibility_legs
from .bundles import BoolArray, FloatArray, IntArray
from .leader import crab, pursuit_command
from .slots import SlotStage
from .state import Setup, Step
from .trail import Trail, trail_point, trail_project
from .world import ObstacleArrays, point_gap

__all__ = [
    "RejoinMemory",
    "RejoinRules",
    "RejoinStage",
    "find_lost",
    "pursue",
    "rejoin",
    "route_back",
    "steer_rejoining",
]

ENTER = 1.5  # body lengths from its slot beyond which a follower that makes no headway is lost
LEAVE = 1.0  # body lengths from its slot within which a rejoining follower hands back
IN_VIEW = 3.0  # ... or within which it does once nothing stands between it and its slot
PATIENCE = 5.0  # s without coming CLOSER nearer before a follower far from its slot is lost
CLOSER = 0.1  # body lengths: what counts as coming nearer to its slot
HELD = 0.2  # of its top speed: a follower that moved less in the PATIENCE is held
ROUTE_CORNERS = 32  # the most corners of a lost follower's route back to the trail


class RejoinRules(NamedTuple):
    """When a follower is lost and how it rejoins (lengths in world units, times in steps).

    Attributes
    ----------
    enter, leave, in_view, closer :
        See the module (``ENTER``, ``LEAVE``, ``IN_VIEW``, ``CLOSER`` body lengths).
    patience : int
        Steps without coming ``closer`` nearer before a far follower is lost.
    held :
        Less than this far in those steps, it is held (a fifth of its top speed over them).
    lookahead :
        How far along the trail ahead of its own nearest point a rejoining follower aims.
    offset :
        The controlled point's distance ahead of the fish's centre.
    clearance :
        What a straight line from a fish to its slot keeps from obstacles and walls to count as
        clear (the fish's radius).
    nose_keep :
        What the controlled point keeps from obstacles and walls while a fish turns in place
        (the barrier layer's distance: radius and half the safety margin).
    top_speed, max_turn :
        The fish's limits: the rejoining command swims at ``top_speed``.
    single_file : (m,)
        Each follower's place in single file, behind the leader along the trail.
    """

    enter: float
    leave: float
    in_view: float
    closer: float
    patience: int
    held: float
    lookahead: float
    offset: float
    clearance: float
    nose_keep: float
    top_speed: float
    max_turn: float
    single_file: FloatArray


class RejoinMemory(NamedTuple):
    """Kept from step to step, (m,) each: whether each follower is rejoining, its progress
    along the trail while it does, the least slot error it has had lately, for how many steps
    it has not come nearer than that, and (m, 2) where it was when that wait, or its last
    ``patience`` steps, began; its route back
    to the trail round whatever is in the way (``route`` (m, ROUTE_CORNERS, 2), the first
    ``route_length`` rows of it, the next corner to make for ``route_next``), and whether it
    wants one, just lost or held while it rejoins (``wants_route``: the stage finds it)."""

    rejoining: BoolArray
    progress: FloatArray
    best: FloatArray
    waited: IntArray
    anchor: FloatArray
    wants_route: BoolArray
    route: FloatArray
    route_length: IntArray
    route_next: IntArray


@numba.njit(cache=True, inline="always")
def pursue(
    x: float, y: float, heading: float, aim_x: float, aim_y: float, speed: float, max_turn: float
) -> tuple[float, float]:  # pragma: no cover - compiled
    """Pure pursuit of the aim as the leader's in still water
    (:func:`~shoal.sim.leader.pursuit_command`: ``w = 2 v sin(alpha) / distance``,
    ``v = speed max(0.2, cos(alpha))``), but an aim 90 degrees or more off the bow is turned to
    in place, and the turn is held to ``max_turn``."""
    dx, dy = aim_x - x, aim_y - y
    distance = hypot(dx, dy)
    if distance < 1e-12:
        return 0.0, 0.0
    alpha = wrap(math.atan2(dy, dx) - heading)
    # (np.bool_, as every caller passes: a literal would have pursuit_command compiled again)
    v, w = pursuit_command(alpha, distance, speed, np.bool_(True), 0.0, max_turn)  # type: ignore[arg-type]
    return v, min(max(w, -max_turn), max_turn)


@numba.njit(cache=True, inline="always")
def _turn_left_over(
    x: float, y: float, heading: float, turn: float, rules: RejoinRules, world: ObstacleArrays
) -> float:  # pragma: no cover - compiled
    """How much of a turn in place by ``turn`` (rad, signed) from ``heading`` is left when the
    controlled point first comes closer than ``rules.nose_keep`` to an obstacle or wall (or,
    already closer, closer than it is now), sampled every 10 degrees: 0 if it never does."""
    offset = rules.offset
    now = point_gap(x + offset * math.cos(heading), y + offset * math.sin(heading), world)[0]
    least = min(rules.nose_keep, now) - 1e-9
    samples = int(abs(turn) / math.radians(10.0)) + 1
    for q in range(1, samples + 1):
        angle = heading + turn * q / samples
        if point_gap(x + offset * math.cos(angle), y + offset * math.sin(angle), world)[0] < least:
            return abs(turn) * (samples - q + 1) / samples
    return 0.0


@numba.njit(cache=True, inline="always")
def _turn_in_place(
    x: float, y: float, heading: float, alpha: float, rules: RejoinRules, world: ObstacleArrays
) -> float:  # pragma: no cover - compiled
    """The yaw rate that turns a fish in place to face ``alpha`` off its bow: the shorter way,
    unless its controlled point would swing into something sooner that way than the other
    (the barrier would stop the turn there, and the fish would stay facing the obstacle): the
    way that comes nearer to facing the aim before anything is in the way."""
    short = math.copysign(rules.max_turn, alpha)
    short_left = _turn_left_over(x, y, heading, alpha, rules, world)
    if short_left == 0.0:
        return short
    long_way = alpha - math.copysign(2.0 * math.pi, alpha)
    return -short if _turn_left_over(x, y, heading, long_way, rules, world) < short_left else short


@numba.njit(cache=True, inline="always")
def _still_water_command(
    x: float,
    y: float,
    heading: float,
    aim_x: float,
    aim_y: float,
    rules: RejoinRules,
    world: ObstacleArrays,
) -> tuple[float, float]:  # pragma: no cover - compiled
    """:func:`pursue` at top speed, turning in place the way :func:`_turn_in_place` finds."""
    v, w = pursue(x, y, heading, aim_x, aim_y, rules.top_speed, rules.max_turn)
    if v == 0.0 and w != 0.0:
        alpha = wrap(math.atan2(aim_y - y, aim_x - x) - heading)
        w = _turn_in_place(x, y, heading, alpha, rules, world)
    return v, w


@numba.njit(cache=True, inline="always")
def _moving_water_command(
    x: float,
    y: float,
    heading: float,
    aim_x: float,
    aim_y: float,
    current: FloatArray,
    rules: RejoinRules,
) -> tuple[float, float]:  # pragma: no cover - compiled
    """In a current, as the leader steers (:func:`shoal.sim.leader.lead`): for the heading
    through the water that holds the course to the aim over the ground (:func:`crab`), at top
    speed through turns too (slowing would hand the fish to the current); (0, 0) where even
    top speed makes no headway (the safety layers then hold it)."""
    dx, dy = aim_x - x, aim_y - y
    distance = hypot(dx, dy)
    if distance < 1e-12:
        return 0.0, 0.0
    course, speed = crab(current, dx / distance, dy / distance, rules.top_speed, rules.top_speed)
    if speed <= 0.0:
        return 0.0, 0.0
    v, w = pursuit_command(
        wrap(course - heading),
        distance,
        speed,
        np.bool_(False),  # type: ignore[arg-type]
        speed,
        rules.max_turn,
    )
    return v, min(max(w, -rules.max_turn), rules.max_turn)


@numba.njit(cache=True, inline="always")
def _clear_line(
    x0: float, y0: float, x1: float, y1: float, clearance: float, world: ObstacleArrays
) -> bool:  # pragma: no cover - compiled
    """Whether the segment (x0, y0)-(x1, y1), sampled every half ``clearance``, keeps
    ``clearance`` from every obstacle and wall."""
    samples = int(hypot(x1 - x0, y1 - y0) / (0.5 * clearance)) + 1
    for q in range(samples + 1):
        t = q / samples
        if point_gap(x0 + t * (x1 - x0), y0 + t * (y1 - y0), world)[0] < clearance:
            return False
    return True


@numba.njit(cache=True, inline="always")
def _start_waiting(
    k: int, x: float, y: float, error: float, memory: RejoinMemory
) -> None:  # pragma: no cover - compiled
    """Follower ``k`` is as near its slot as it has been lately: count its wait from here."""
    memory.best[k], memory.waited[k] = error, 0
    memory.anchor[k, 0], memory.anchor[k, 1] = x, y


@numba.njit(cache=True, inline="always")
def _lost(
    k: int,
    x: float,
    y: float,
    error: float,
    slot: FloatArray,
    rules: RejoinRules,
    memory: RejoinMemory,
    world: ObstacleArrays,
) -> bool:  # pragma: no cover - compiled
    """Whether follower ``k`` (centre (x, y), ``error`` from its slot) is lost: it has been
    further than ``enter`` from its slot for ``patience`` steps (or a multiple) without coming
    ``closer``, and in the last ``patience`` steps it has hardly moved (less than ``held``: the
    safety layers hold it) or something stands between it and its slot. A follower that swims
    on behind its slot in clear water is lagging, not lost: its controller has it."""
    if error <= rules.enter or error <= memory.best[k] - rules.closer:
        _start_waiting(k, x, y, error, memory)
        return False
    moved = _moved_lately(k, x, y, rules, memory)
    if moved < 0.0:
        return False
    return moved < rules.held or not _clear_line(
        x, y, slot[k, 0], slot[k, 1], rules.clearance, world
    )


@numba.njit(cache=True, inline="always")
def _moved_lately(
    k: int, x: float, y: float, rules: RejoinRules, memory: RejoinMemory
) -> float:  # pragma: no cover - compiled
    """Counts a step of follower ``k``'s wait; every ``patience`` steps, how far it has moved
    from where the last ``patience`` began (which is then here), else -1 (not judged now)."""
    memory.waited[k] += 1
    if memory.waited[k] % rules.patience != 0:
        return -1.0
    moved = hypot(x - memory.anchor[k, 0], y - memory.anchor[k, 1])
    memory.anchor[k, 0], memory.anchor[k, 1] = x, y  # the next patience is judged from here
    return moved


@numba.njit(cache=True, inline="always")
def _held(
    k: int, x: float, y: float, rules: RejoinRules, memory: RejoinMemory
) -> bool:  # pragma: no cover - compiled
    """Whether rejoining follower ``k``, now at (x, y), has moved less than ``held`` over the
    last ``patience`` steps (judged every ``patience`` steps): whatever holds it (a neighbour,
    the barrier at an obstacle's corner between it and its aim) keeps it from the route it
    was given, and it wants one from where it is."""
    moved = _moved_lately(k, x, y, rules, memory)
    return 0.0 <= moved < rules.held


@numba.njit(cache=True, inline="always")
def _within_lookahead(
    x: float, y: float, aim_x: float, aim_y: float, lookahead: float
) -> tuple[float, float]:  # pragma: no cover - compiled
    """The aim brought in along the line to it to at most ``lookahead`` from (x, y): pure
    pursuit turns by ``2 sin(alpha) / distance``, and for a far aim (a slot across the water,
    a far corner of a route) that would be no turn at all."""
    dx, dy = aim_x - x, aim_y - y
    distance = hypot(dx, dy)
    if distance <= lookahead:
        return aim_x, aim_y
    return x + dx * lookahead / distance, y + dy * lookahead / distance


@numba.njit(cache=True, inline="always")
def _aim(
    k: int, x: float, y: float, goal: float, trail: Trail, rules: RejoinRules, memory: RejoinMemory
) -> tuple[float, float]:  # pragma: no cover - compiled
    """Where rejoining follower ``k`` at (x, y) aims: the next corner of its route back to the
    trail while it has one (passed once within a look-ahead of it), then a look-ahead along the
    trail from its progress there (which is kept up to date), never past ``goal``."""
    route, corner = memory.route[k], memory.route_next[k]
    while corner < memory.route_length[k]:
        if hypot(x - route[corner, 0], y - route[corner, 1]) > rules.lookahead:
            return route[corner, 0], route[corner, 1]
        corner += 1
        memory.route_next[k] = corner
    memory.route_length[k] = 0
    progress = min(
        trail_project(trail, x, y, memory.progress[k], 2.0 * rules.lookahead + 1e-9), goal
    )
    memory.progress[k] = progress
    return trail_point(trail, min(progress + rules.lookahead, goal))


@numba.njit(cache=True, inline="always")
def _slot_error(
    k: int, pose: FloatArray, slot: FloatArray, offset: float
) -> float:  # pragma: no cover - compiled
    """How far follower ``k``'s controlled point (``offset`` ahead of its centre) is from its
    slot."""
    x, y, heading = pose[k + 1, 0], pose[k + 1, 1], pose[k + 1, 2]
    px, py = x + offset * math.cos(heading), y + offset * math.sin(heading)
    return hypot(px - slot[k, 0], py - slot[k, 1])


@numba.njit(cache=True)
def find_lost(
    trail: Trail,
    world: ObstacleArrays,
    rules: RejoinRules,
    pose: FloatArray,
    slot: FloatArray,
    memory: RejoinMemory,
    followers_arc: float,
) -> int:  # pragma: no cover - compiled
    """The followers that are lost this step start rejoining (``memory.rejoining``, from a
    trail point behind their place, :func:`trail_project`), and those rejoining that make no
    headway want a route from where they are (see the module); ``pose`` (n, 3) the school's,
    ``slot`` (m, 2) this step's slots, ``followers_arc`` the leader's progress along the
    followers' trail. Returns how many followers are rejoining (:func:`steer_rejoining`
    steers them)."""
    rejoining = 0
    for k in range(slot.shape[0]):
        x, y = pose[k + 1, 0], pose[k + 1, 1]
        near = hypot(x - slot[k, 0], y - slot[k, 1]) <= rules.enter - rules.offset
        if near and not memory.rejoining[k]:  # within enter of its slot: nothing to count
            _start_waiting(k, x, y, rules.enter, memory)  # (any least error <= enter will do)
            continue
        error = _slot_error(k, pose, slot, rules.offset)
        goal = followers_arc - rules.single_file[k]
        if not memory.rejoining[k]:
            if goal <= 0.0:  # its place is not on the path yet: it is lining up at the start
                _start_waiting(k, x, y, error, memory)
                continue
            if not _lost(k, x, y, error, slot, rules, memory, world):
                continue
            start = max(goal - 3.0 * (error + rules.single_file[k]) - 2.0 * rules.lookahead, 0.0)
            memory.rejoining[k], memory.wants_route[k] = True, True
            memory.progress[k] = trail_project(trail, x, y, start, goal - start)
            _start_waiting(k, x, y, error, memory)  # its headway is judged from here on
        elif _held(k, x, y, rules, memory):  # rejoining, and no headway: a route from here
            memory.wants_route[k] = True
        rejoining += 1
    return rejoining


@numba.njit(cache=True)
def steer_rejoining(
    trail: Trail,
    world: ObstacleArrays,
    rules: RejoinRules,
    pose: FloatArray,
    slot: FloatArray,
    memory: RejoinMemory,
    water: FloatArray,
    v: FloatArray,
    w: FloatArray,
    followers_arc: float,
) -> int:  # pragma: no cover - compiled
    """The command (``v``, ``w``, rows 1..m, in place) of every follower rejoining after
    :func:`find_lost`, or its hand back to its controller once it is near its slot or has it
    in view (see the module); ``water`` (n, 2) the current at each fish (zeros in still
    water). Returns how many followers rejoin this step. Compiled apart from
    :func:`find_lost`: a run in which no follower is lost never compiles it."""
    rejoining = 0
    for k in range(slot.shape[0]):
        if not memory.rejoining[k]:
            continue
        x, y, heading = pose[k + 1, 0], pose[k + 1, 1], pose[k + 1, 2]
        error = _slot_error(k, pose, slot, rules.offset)
        goal = followers_arc - rules.single_file[k]
        in_view = _clear_line(x, y, slot[k, 0], slot[k, 1], rules.clearance, world)
        if error <= rules.leave or (
            in_view and (error <= rules.in_view or memory.progress[k] >= goal - rules.lookahead)
        ):
            memory.rejoining[k], memory.wants_route[k], memory.route_length[k] = False, False, 0
            _start_waiting(k, x, y, error, memory)
            continue
        if in_view:  # straight for its slot
            aim_x, aim_y = slot[k, 0], slot[k, 1]
        else:
            aim_x, aim_y = _aim(k, x, y, goal, trail, rules, memory)
        aim_x, aim_y = _within_lookahead(x, y, aim_x, aim_y, rules.lookahead)
        if water[k + 1, 0] == 0.0 and water[k + 1, 1] == 0.0:
            v[k + 1], w[k + 1] = _still_water_command(x, y, heading, aim_x, aim_y, rules, world)
        else:
            v[k + 1], w[k + 1] = _moving_water_command(
                x, y, heading, aim_x, aim_y, water[k + 1], rules
            )
        rejoining += 1
    return rejoining


@numba.njit(cache=True)
def rejoin(
    trail: Trail,
    world: ObstacleArrays,
    rules: RejoinRules,
    pose: FloatArray,
    slot: FloatArray,
    memory: RejoinMemory,
    water: FloatArray,
    v: FloatArray,
    w: FloatArray,
    followers_arc: float,
) -> int:  # pragma: no cover - compiled
    """A step of rejoining, as the stage takes it: :func:`find_lost`, then, if any follower is
    rejoining, :func:`steer_rejoining`. Returns how many followers rejoin this step."""
    if find_lost(trail, world, rules, pose, slot, memory, followers_arc) == 0:
        return 0
    return steer_rejoining(trail, world, rules, pose, slot, memory, water, v, w, followers_arc)


def route_back(free: FreeSpace, start: FloatArray, join: FloatArray) -> FloatArray:
    """The shortest way from ``start`` to ``join`` (a point of the trail) through ``free``
    (the water with every obstacle and wall inflated by what a fish keeps): its corners after
    ``start``, (k, 2), ending at ``join``; from a ``start`` within that inflation, by way of the
    nearest free point first. Empty where ``free`` has no way (then the follower makes for the
    trail straight)."""
    start, join = np.asarray(start, dtype=float), np.asarray(join, dtype=float)
    first = start
    if not free.contains_points(start)[0]:
        nearest = shapely.ops.nearest_points(free.region, shapely.Point(start))[0]
        first = np.array([nearest.x, nearest.y])
        out = first - start
        first = first + 1e-6 * out / max(float(np.hypot(*out)), 1e-12)  # inside, not on the edge
    legs = visibility_legs(free, np.array([first, join]))
    if not np.isfinite(legs.lengths[0, 1]):
        return np.zeros((0, 2))
    path = legs.path(0, 1)
    return path if first is not start else path[1:]


class RejoinStage:
    """Stage: lost followers rejoin (:func:`rejoin`), their command replacing the controller's;
    after the controller, before the safety layers. Reads the slots stage's trail and progress;
    finds the route of a follower just lost (:func:`route_back`, on the free water built at the
    first need). ``rejoining``: follower-steps spent rejoining since the reset."""

    name = "rejoin"

    def __init__(self, setup: Setup, slots: SlotStage) -> None:
        fish = setup.fish
        self.setup, self.slots = setup, slots
        self._find_lost = BoundKernel(find_lost, self.kernel_arguments)
        self._steer = BoundKernel(steer_rejoining, self.steering_arguments)
        lookahead = setup.scenario.simulation.lookahead or fish.length
        self.rules = RejoinRules(
            enter=ENTER * fish.length,
            leave=LEAVE * fish.length,
            in_view=IN_VIEW * fish.length,
            closer=CLOSER * fish.length,
            patience=max(1, round(PATIENCE / setup.dt)),
            held=HELD * fish.max_speed * PATIENCE,
            lookahead=lookahead,
            offset=fish.control_offset,
            clearance=fish.radius,
            nose_keep=0.5 * (fish.radius + setup.keep),
            top_speed=fish.max_speed,
            max_turn=fish.max_turn_rate,
            single_file=slots.layout.single_file,
        )
        self._still = np.zeros((setup.n_fish, 2))
        self._free: FreeSpace | None = None  # built when a follower first needs a route
        self.reset(setup)

    def _find_route(self, k: int, start: FloatArray) -> None:
        """Follower ``k``, just lost at ``start``, gets its route back to the trail point it
        rejoins at (its ``progress``): :func:`route_back`, its last ``ROUTE_CORNERS``."""
        setup, memory = self.setup, self.memory
        if self._free is None:
            world = setup.scenario.world
            self._free = build_free_space(world.bounds, world.obstacles, setup.keep)
        join = self.slots.trail.point(float(memory.progress[k]))
        corners = route_back(self._free, start, join)[-ROUTE_CORNERS:]
        memory.route[k, : len(corners)] = corners
        memory.route_length[k], memory.route_next[k] = len(corners), 0
        memory.wants_route[k] = False

    def reset(self, setup: Setup) -> None:
        m = setup.formation.followers
        self.memory = RejoinMemory(
            rejoining=np.zeros(m, dtype=np.bool_),
            progress=np.zeros(m),
            best=np.full(m, np.inf),
            waited=np.zeros(m, dtype=np.int64),
            anchor=np.zeros((m, 2)),
            wants_route=np.zeros(m, dtype=np.bool_),
            route=np.zeros((m, ROUTE_CORNERS, 2)),
            route_length=np.zeros(m, dtype=np.int64),
            route_next=np.zeros(m, dtype=np.int64),
        )
        self.rejoining = 0

    def kernel_arguments(self, step: Step) -> tuple[Any, ...]:
        """What :func:`find_lost` takes from ``step`` and this stage (the leader's progress
        along the followers' trail follows at each call)."""
        return (
            self.slots.trail,
            self.setup.world,
            self.rules,
            step.now.pose,
            step.slots.slot,
            self.memory,
        )

    def steering_arguments(self, step: Step) -> tuple[Any, ...]:
        """What :func:`steer_rejoining` takes from ``step`` and this stage (the leader's
        progress follows at each call)."""
        return (
            *self.kernel_arguments(step),
            self._still if step.water is None else step.water,
            step.commands.v,
            step.commands.w,
        )

    def __call__(self, step: Step) -> None:
        if not self.setup.formation.followers:
            return
        self.take(step, self._find_lost(step, float(self.slots.memory.progress[0])))

    def take(self, step: Step, lost: int) -> None:
        """What :func:`find_lost` found this step (``lost`` followers rejoining): their
        commands (:func:`steer_rejoining`), kept as requested, and a route for each follower
        just lost."""
        if not lost:
            return
        count = self._steer(step, float(self.slots.memory.progress[0]))
        commands = step.commands
        if count:  # (a follower that wants a route is rejoining)
            for k in np.flatnonzero(self.memory.wants_route):
                self._find_route(int(k), step.now.pose[k + 1, :2])
            self.rejoining += count
            moved = self.memory.rejoining
            commands.requested_v[1:][moved] = commands.v[1:][moved]
            commands.requested_w[1:][moved] = commands.w[1:][moved]
            commands.gears_chosen[1:][moved] = False
