"""The formation's slots: where each follower should be this step, and whom it keeps it from.

Each follower keeps its slot from a virtual leader on the leader's trail (so that no follower
chases another's wobbles down the school). A column's slots are laid along the trail and bend
with it; other shapes sit in a rigid frame that turns slowly. A rigid school narrows ahead of
water too cluttered for its shape (:func:`narrowing`): every slot moves part of the way, or all
of it, to the follower's place in single file on the trail, which keeps the path's clearance,
and widens again once the water ahead is clear; a slot still too close to something is squeezed
towards single file on its own; at a cut hairpin whose way back runs along the waiting school,
it waits in a lane beside it, in single file. Before the start, each follower whose slot is not
clear or not in view waits at a parking place clear of the path until its slot comes by.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import TYPE_CHECKING, Any, NamedTuple

import numba
import numpy as np

from ..compiling import BoundKernel, hypot, inner_kernel
from ..errors import ScenarioError
from ..fish import wrap
from .arrays import interpolate, largest
from .bundles import FloatArray, IntArray, SlotOutput
from .lineup import parking, settling_time
from .trail import Trail, followers_trail, lay_lanes, trail_frame, trail_point
from .world import ObstacleArrays, point_gap, segment_clear

if TYPE_CHECKING:
    from .state import Setup, Step

__all__ = [
    "SlotLayout",
    "SlotMemory",
    "SlotStage",
    "formation_step",
    "narrowing",
    "slot_output",
]

_SQUEEZE = (0.75, 0.5, 0.25)  # fractions of the way from the trail to the nominal slot
_NARROWED = (1.0, 0.75, 0.5, 0.25, 0.0)  # the school's shapes, from nominal to single file
NARROWING_CHECK = 1.0  # s between two looks at the water ahead
NARROWING_WIDEN = 3  # looks in a row that find the water clear for a wider shape before it widens
NARROWING_SPEED = 0.5  # of the fish's spare speed (top less cruise): how fast slots may move
# (half: the rest is the followers' margin to keep up, measured against all of it)


class SlotLayout(NamedTuple):
    """The formation as the slot kernels read it, (m,) per follower unless said.

    Attributes
    ----------
    behind, beside :
        The nominal slot: how far behind the leader and to its left.
    single_file :
        How far behind the leader on the trail when squeezed to single file.
    parking : (m, 2)
        Where each follower waits while its slot is not clear (before the start).
    waits_until :
        How far along the trail a parked follower's slot gets before the follower joins it
        whatever it sees (:func:`_still_waiting`): its parking place's distance from the start
        and a spacing.
    keep : float
        The least distance a slot keeps from obstacles and walls (fish radius + safety margin).
    safety : bool
        Squeeze unsafe slots (and park).
    spacing : float
        How far ahead of its slot each follower's virtual leader is.
    rigid : bool
        A rigid frame (every shape but the column).
    frame_turn : float
        The most a rigid frame turns in one step (rad).
    max_speed, dt : float
        The fish's top speed, and the step.
    reach : float
        How far the farthest slot of the shape is from the leader.
    narrows : bool
        The school narrows ahead of cluttered water (:func:`narrowing`; ``[simulation]
        narrowing``, a rigid shape, the safety layer on).
    narrowing_step : float
        The most the school's narrowing changes in one step.
    look_every : int
        Steps between two looks at the water ahead.
    look_ahead : float
        How far along the trail ahead the school looks: as far as it swims while it narrows
        from its nominal shape to single file.
    lanes : (K, 2)
        Stretches of the followers' trail (from, to, in its arc length) where they pass a cut
        hairpin in a lane beside the leader's way back (:func:`~shoal.sim.trail.lay_lanes`):
        the school swims in single file while any of its slots is on one.
    clear_back : float
        How far behind the start the trail's extension (the line-up) keeps ``keep`` from
        everything; a slot further back than that, before the start, is behind a wall from the
        start and its follower waits at its parking place (inf: clear all the way).
    """

    behind: FloatArray
    beside: FloatArray
    single_file: FloatArray
    parking: FloatArray
    waits_until: FloatArray
    keep: float
    safety: bool
    spacing: float
    rigid: bool
    frame_turn: float
    max_speed: float
    dt: float
    reach: float
    narrows: bool
    narrowing_step: float
    look_every: int
    look_ahead: float
    lanes: FloatArray
    clear_back: float


class SlotMemory(NamedTuple):
    """Kept from step to step: the followers' progress on their trail (1,), the rigid frame's
    heading (1,), each virtual leader's heading (m,) and slot (m, 2) the step before, how far
    each follower still waiting at its parking place was from its slot (m,: -1 once it has
    joined, see :func:`_still_waiting`); the
    school's narrowing (1,: 1 its nominal shape, 0 single file), the narrowing it makes for
    (1,), steps since it last looked ahead (1,) and how many looks in a row found the water
    clear for a wider shape (1,) (:func:`narrowing`)."""

    progress: FloatArray
    frame: FloatArray
    previous_headings: FloatArray
    previous_slots: FloatArray
    waiting: FloatArray
    narrowing: FloatArray
    wanted: FloatArray
    since_look: IntArray
    clear_looks: IntArray


@inner_kernel
def _squeeze(
    trail: Trail,
    world: ObstacleArrays,
    layout: SlotLayout,
    k: int,
    leader_arc: float,
    x: float,
    y: float,
    heading: float,
) -> tuple[float, float, float]:  # pragma: no cover - compiled
    """Slot (x, y, heading) of follower ``k`` squeezed towards single file on the trail: 3/4,
    1/2, 1/4 of the way, then all the way, until it keeps ``layout.keep`` from everything."""
    tx, ty, trail_heading = trail_frame(trail, leader_arc - layout.single_file[k])
    fraction = 0.0
    for f in _SQUEEZE:
        cx, cy = tx + f * (x - tx), ty + f * (y - ty)
        if point_gap(cx, cy, world)[0] >= layout.keep:
            fraction = f
            break
    x, y = tx + fraction * (x - tx), ty + fraction * (y - ty)
    if fraction < 0.5:
        heading = trail_heading
    return x, y, heading


@numba.njit(cache=True, inline="always")
def _rigid_slot(
    behind: float,
    beside: float,
    anchor_x: float,
    anchor_y: float,
    cos_frame: float,
    sin_frame: float,
) -> tuple[float, float]:  # pragma: no cover - compiled
    """A slot ``behind`` the leader's point of the path (``anchor``) and ``beside`` it to its
    left in the rigid frame whose heading has cosine and sine ``cos_frame``, ``sin_frame``."""
    x = anchor_x - behind * cos_frame - beside * sin_frame
    y = anchor_y - behind * sin_frame + beside * cos_frame
    return x, y


@inner_kernel
def _toward_single_file(
    trail: Trail,
    single_file: float,
    leader_arc: float,
    narrowed: float,
    x: float,
    y: float,
    heading: float,
) -> tuple[float, float, float]:  # pragma: no cover - compiled
    """The slot (x, y, heading) of a follower whose place in single file is ``single_file``
    back along the trail from ``leader_arc``, in the school narrowed to ``narrowed``: that
    share of the way from its place to the slot; heading along the trail once the school is
    narrowed below half."""
    tx, ty, trail_heading = trail_frame(trail, leader_arc - single_file)
    x, y = tx + narrowed * (x - tx), ty + narrowed * (y - ty)
    return x, y, trail_heading if narrowed < 0.5 else heading


@numba.njit(cache=True, inline="always")
def _clear_ahead(
    trail: Trail,
    world: ObstacleArrays,
    layout: SlotLayout,
    leader_arc: float,
    frame_heading: float,
    narrowed: float,
) -> bool:  # pragma: no cover - compiled
    """Whether every slot of the school narrowed to ``narrowed`` keeps ``layout.keep`` from
    everything where the leader is now and at three points on to ``layout.look_ahead`` along
    the trail (there the frame is turned to the trail, as it soon would be). The shape itself
    is clear where the leader's point is ``reach`` + ``keep`` from everything (every slot is
    within ``reach`` of it): then its slots are not looked at one by one."""
    for q in range(4):
        arc = leader_arc + q * layout.look_ahead / 3.0
        anchor_x, anchor_y, along = trail_frame(trail, arc)
        if (
            narrowed == 1.0
            and point_gap(anchor_x, anchor_y, world)[0] >= layout.reach + layout.keep
        ):
            continue
        frame = frame_heading if q == 0 else along
        cos_frame, sin_frame = math.cos(frame), math.sin(frame)
        for k in range(layout.behind.shape[0]):
            x, y = _rigid_slot(
                layout.behind[k], layout.beside[k], anchor_x, anchor_y, cos_frame, sin_frame
            )
            if narrowed < 1.0:
                x, y, _ = _toward_single_file(
                    trail, layout.single_file[k], arc, narrowed, x, y, frame
                )
            if point_gap(x, y, world)[0] < layout.keep:
                return False
    return True


@numba.njit(cache=True, inline="always")
def _in_lane(layout: SlotLayout, leader_arc: float) -> bool:  # pragma: no cover - compiled
    """Whether any slot of the school, from ``leader_arc`` back to its last place in single
    file, or the trail ahead up to ``look_ahead``, is on one of ``layout.lanes``."""
    tail = leader_arc - largest(layout.single_file)
    for q in range(layout.lanes.shape[0]):
        if layout.lanes[q, 0] < leader_arc + layout.look_ahead and layout.lanes[q, 1] > tail:
            return True
    return False


@numba.njit(cache=True)
def _widest_clear(
    trail: Trail, world: ObstacleArrays, layout: SlotLayout, leader_arc: float, frame: float
) -> float:  # pragma: no cover - compiled
    """The widest of the school's shapes (nominal, 3/4, 1/2, 1/4 of the way from single file)
    whose slots are all clear now and on along the trail (:func:`_clear_ahead`); single file
    (0) on a lane, or where nothing wider is."""
    if _in_lane(layout, leader_arc):
        return 0.0
    for fraction in _NARROWED:
        if _clear_ahead(trail, world, layout, leader_arc, frame, fraction):
            return fraction
    return 0.0


@numba.njit(cache=True, inline="always")
def narrowing(
    trail: Trail,
    world: ObstacleArrays,
    layout: SlotLayout,
    leader_arc: float,
    frame_heading: float,
    memory: SlotMemory,
) -> float:  # pragma: no cover - compiled
    """The school's narrowing this step, in ``memory`` and returned: every ``look_every``
    steps it looks for the widest of its shapes whose slots are all clear now and on along
    the trail (:func:`_widest_clear`); it narrows towards a narrower one at once and widens
    to a wider one once ``NARROWING_WIDEN`` looks in a row have found it, moving by at most
    ``narrowing_step`` a step either way (its slots then move no faster than ``NARROWING_SPEED``
    of the spare speed). Each slot still unsafe is squeezed on its own (:func:`school_slots`)."""
    memory.since_look[0] += 1
    if memory.since_look[0] >= layout.look_every:
        memory.since_look[0] = 0
        widest = _widest_clear(trail, world, layout, leader_arc, frame_heading)
        if widest > memory.wanted[0]:  # wider: only after NARROWING_WIDEN looks in a row
            memory.clear_looks[0] += 1
            if memory.clear_looks[0] >= NARROWING_WIDEN:
                memory.wanted[0], memory.clear_looks[0] = widest, 0
        else:  # narrower (at once), or as it was
            memory.wanted[0], memory.clear_looks[0] = widest, 0
    now, wanted, most = memory.narrowing[0], memory.wanted[0], layout.narrowing_step
    memory.narrowing[0] = now + min(max(wanted - now, -most), most)
    return float(memory.narrowing[0])


@inner_kernel
def _still_waiting(
    world: ObstacleArrays,
    layout: SlotLayout,
    k: int,
    along: float,
    x: float,
    y: float,
    waiting: FloatArray,
) -> bool:  # pragma: no cover - compiled
    """Whether follower ``k``, waiting at its parking place, waits on for its slot (x, y), whose
    place on the trail is ``along``: while the slot is out of a straight swim's reach that keeps
    ``keep`` from everything, or, on the path (not in the line-up behind the start, where the
    follower swims to it), comes nearer, until it comes within ``spacing`` or, having come
    nearest, moves away again; and only until the slot has got further along the trail than
    ``waits_until[k]`` (the parking place's distance from the start and a spacing: then it has
    passed by, and a follower that cannot see it is rejoined round the obstacles; a slot coming
    round a loop towards the start would otherwise keep its follower waiting all the mission).
    Then the follower joins, for good: ``waiting[k]`` becomes -1. A slot that appears far off
    and runs away along the trail would otherwise leave its follower chasing it at the spare
    speed; measured, a wedge's followers parked at the back of a bay were 2-4 L from their
    slots for 30 s."""
    if waiting[k] < 0.0:
        return False
    if along > layout.waits_until[k]:
        waiting[k] = -1.0
        return False
    px, py = layout.parking[k, 0], layout.parking[k, 1]
    if not segment_clear(px, py, x, y, layout.keep, world):
        return True  # a slot behind a wall has not come by
    gap = hypot(x - px, y - py)
    if along < 0.0 or gap <= layout.spacing or gap > waiting[k]:
        waiting[k] = -1.0
        return False
    waiting[k] = gap
    return True


@numba.njit(cache=True)
def school_slots(
    trail: Trail,
    world: ObstacleArrays,
    layout: SlotLayout,
    leader_arc: float,
    frame_heading: float,
    park: bool,
    narrowed: float,
    waiting: FloatArray,
    out: SlotOutput,
) -> None:  # pragma: no cover - compiled
    """Each follower's slot, the way it moves, and the virtual leader it is kept from, into
    ``out.slot``, ``out.slot_heading`` and ``out.reference``.

    A follower ``behind[k]`` behind the leader and ``beside[k]`` to its left has its slot:

    * laid along the trail (a column): ``behind[k]`` back along the path from the leader's
      progress ``leader_arc``, ``beside[k]`` along the path's left normal there; the column
      bends with the path and goes round each target behind the leader instead of meeting it
      head on;
    * rigid (other shapes): in a frame at the leader's point of the path turned to
      ``frame_heading`` (which the caller turns slowly), so that the shape turns as one and the
      followers never cross each other.

    The school narrowed to ``narrowed`` (:func:`narrowing`) takes each slot that fraction of
    the way from its place in single file to the shape's. With ``layout.safety``, a slot
    closer than ``keep`` to an obstacle or wall is squeezed further towards single file
    (:func:`_squeeze`); with ``park``, a slot still unsafe (before the
    start, in a corner), or not yet come by a follower that waits for it (``waiting``,
    :func:`_still_waiting`), is replaced by the follower's parking place. Each follower keeps its
    slot from a virtual leader ``spacing`` ahead of the slot along the way the slot moves.
    """
    cos_frame, sin_frame = math.cos(frame_heading), math.sin(frame_heading)
    anchor_x, anchor_y = trail_point(trail, leader_arc)
    behind, beside, spacing = layout.behind, layout.beside, layout.spacing
    for k in range(behind.shape[0]):
        if layout.rigid:
            x, y = _rigid_slot(behind[k], beside[k], anchor_x, anchor_y, cos_frame, sin_frame)
            heading = frame_heading
        else:
            px, py, heading = trail_frame(trail, leader_arc - behind[k])
            x = px - beside[k] * math.sin(heading)
            y = py + beside[k] * math.cos(heading)
        if narrowed < 1.0:
            x, y, heading = _toward_single_file(
                trail, layout.single_file[k], leader_arc, narrowed, x, y, heading
            )
        gap = np.nan  # the slot's gap from everything, once it is known
        if layout.safety:
            gap = point_gap(x, y, world)[0]
            if gap < layout.keep:
                x, y, heading = _squeeze(trail, world, layout, k, leader_arc, x, y, heading)
                gap = np.nan  # moved
        if layout.rigid and narrowed > 0.0:
            out.reference[k, 0] = x + spacing * math.cos(heading)
            out.reference[k, 1] = y + spacing * math.sin(heading)
            out.reference[k, 2] = heading
        else:  # on the trail (a column, or a school in single file)
            along = layout.single_file[k] if layout.rigid else behind[k]
            out.reference[k, 0], out.reference[k, 1], out.reference[k, 2] = trail_frame(
                trail, leader_arc - along + spacing
            )
        depth = narrowed * behind[k] + (1.0 - narrowed) * layout.single_file[k]
        hidden = leader_arc - depth < -layout.clear_back  # beyond the line-up's clear part
        if park and math.isnan(gap):
            gap = point_gap(x, y, world)[0]
        if park and (
            hidden
            or gap < layout.keep
            or (  # (tested here too: the call alone, even inlined, costs its bundles'
                # reference counts, 20 us a step with 100 fish)
                waiting[k] >= 0.0
                and _still_waiting(world, layout, k, leader_arc - depth, x, y, waiting)
            )
        ):
            x, y = layout.parking[k, 0], layout.parking[k, 1]
        out.slot[k, 0], out.slot[k, 1], out.slot_heading[k] = x, y, heading


@numba.njit(cache=True, inline="always")
def _slot_ways(
    slot: FloatArray,
    previous: FloatArray,
    first: bool,
    single_file: bool,
    layout: SlotLayout,
    way: FloatArray,
) -> None:  # pragma: no cover - compiled
    """A rigid frame's slots move the way the frame turns them, not the way it faces (an
    inner slot of a wide school turning a corner slides sideways): each slot's ``way`` becomes
    the direction it moved since the step before, where it moved at a speed a fish can swim
    (between a tenth of the top speed and twice it: not standing, not jumping), and ``previous``
    its place now. In ``single_file`` the slots are a column's, on the trail, and keep its
    heading (which turns ahead of a hairpin, as a column's does)."""
    slowest = 0.1 * layout.max_speed * layout.dt
    fastest = 2.0 * layout.max_speed * layout.dt
    for k in range(slot.shape[0]):
        dx, dy = slot[k, 0] - previous[k, 0], slot[k, 1] - previous[k, 1]
        moved = hypot(dx, dy)
        if not first and not single_file and slowest < moved < fastest:
            way[k] = math.atan2(dy, dx)
        previous[k, 0], previous[k, 1] = slot[k, 0], slot[k, 1]


@numba.njit(cache=True)
def formation_step(
    trail: Trail,
    leader_breaks: FloatArray,
    follower_breaks: FloatArray,
    world: ObstacleArrays,
    layout: SlotLayout,
    memory: SlotMemory,
    out: SlotOutput,
    leader_arc: float,
    first: bool,
) -> None:  # pragma: no cover - compiled
    """This step's slots (:func:`school_slots`) and what the controllers see of them: each slot
    as (l_d, psi_d) from its virtual leader, and that leader's speed and turn rate (from the
    step before, kept in ``memory``; ``first``: there was none).

    ``trail`` is the followers' trail (see :func:`~shoal.sim.trail.followers_trail`); the
    leader's progress ``leader_arc`` maps to theirs through the breakpoints ``leader_breaks``
    -> ``follower_breaks``. A rigid frame first turns towards the trail's heading there, by at
    most ``layout.frame_turn``: no faster than the outermost follower can swing round."""
    followers_arc = interpolate(leader_arc, leader_breaks, follower_breaks)
    leader_speed = min(max((followers_arc - memory.progress[0]) / layout.dt, 0.0), layout.max_speed)
    memory.progress[0] = followers_arc
    frame = memory.frame
    if layout.rigid:
        wanted = trail_frame(trail, followers_arc)[2]
        turn_by = wrap(wanted - frame[0])
        frame[0] += min(max(turn_by, -layout.frame_turn), layout.frame_turn)
    narrowed = 1.0
    if layout.narrows:
        narrowed = narrowing(trail, world, layout, followers_arc, frame[0], memory)
    school_slots(
        trail, world, layout, followers_arc, frame[0], layout.safety, narrowed, memory.waiting, out
    )
    if layout.rigid:
        _slot_ways(
            out.slot, memory.previous_slots, first, narrowed == 0.0, layout, out.slot_heading
        )
    slot, reference, previous = out.slot, out.reference, memory.previous_headings
    for k in range(slot.shape[0]):
        dx, dy = slot[k, 0] - reference[k, 0], slot[k, 1] - reference[k, 1]
        out.desired_distance[k] = max(hypot(dx, dy), 1e-9)
        out.desired_bearing[k] = math.atan2(dy, dx) - reference[k, 2]
        turned = reference[k, 2] - previous[k]
        out.reference_turn[k] = 0.0 if first else wrap(turned) / layout.dt
        previous[k] = reference[k, 2]
        out.reference_speed[k] = leader_speed


def slot_output(m: int) -> SlotOutput:
    """Work arrays for the slots of ``m`` followers."""
    return SlotOutput(
        slot=np.zeros((m, 2)),
        slot_heading=np.zeros(m),
        reference=np.zeros((m, 3)),
        reference_speed=np.zeros(m),
        reference_turn=np.zeros(m),
        desired_distance=np.zeros(m),
        desired_bearing=np.zeros(m),
    )


def _layout(setup: Setup) -> SlotLayout:
    """The formation of ``setup`` as :class:`SlotLayout` (parking places still to be found)."""
    formation, fish, m = setup.formation, setup.fish, setup.formation.followers
    nominal = formation.at_origin if m else np.zeros((1, 2))
    behind = np.ascontiguousarray(-nominal[1:, 0])
    beside = np.ascontiguousarray(nominal[1:, 1])
    reach = float(np.max(np.hypot(behind, beside))) if m else 1.0
    cruise = fish.speed_gears[setup.scenario.simulation.leader_gear]
    spare = max(fish.max_speed - cruise, 0.1 * fish.max_speed)  # (a leader at top speed: a tenth)
    turn_limit = spare / reach  # the farthest slot swings round at the top speed
    single_file = np.ascontiguousarray(formation.trail_distances(), dtype=float)
    rigid = setup.scenario.formation.shape != "column"
    # the farthest any slot moves from the shape to single file, and how fast it may
    far = float(np.max(np.hypot(behind - single_file, beside))) if m else 0.0
    slot_speed = NARROWING_SPEED * spare
    narrowing_time = far / slot_speed
    return SlotLayout(
        behind=behind,
        beside=beside,
        single_file=single_file,
        parking=np.zeros((m, 2)),
        waits_until=np.zeros(m),
        keep=setup.keep,
        safety=setup.safety,
        spacing=float(np.min(formation.distance)) if m else 0.0,
        rigid=rigid,
        frame_turn=turn_limit * setup.dt,
        max_speed=fish.max_speed,
        dt=setup.dt,
        reach=reach if m else 0.0,
        narrows=bool(setup.safety and rigid and setup.scenario.simulation.narrowing and m),
        narrowing_step=setup.dt / narrowing_time if narrowing_time > 0.0 else 1.0,
        look_every=max(1, round(NARROWING_CHECK / setup.dt)),
        look_ahead=cruise * narrowing_time,
        lanes=np.zeros((0, 2)),
        clear_back=_clear_back(setup.trail, setup.world, setup.keep, reach + fish.length),
    )


def _clear_back(trail: Trail, world: ObstacleArrays, keep: float, reach: float) -> float:
    """How far behind the start, up to ``reach``, the trail's extension keeps ``keep`` from
    everything (sampled every quarter of ``keep``; inf if all of it does)."""
    behind = np.arange(0.0, reach + 0.25 * keep, 0.25 * keep)
    points = trail.points[0] + behind[:, None] * trail.back
    blocked = np.flatnonzero(world.gaps(points)[0] < keep)
    return math.inf if not len(blocked) else float(behind[max(blocked[0] - 1, 0)])


def _start_narrowing(
    trail: Trail, world: ObstacleArrays, layout: SlotLayout, frame: float
) -> float:
    """How narrowed the school starts: as :func:`narrowing` would make for at its first look
    (single file on a lane, else the widest of its shapes clear at the start and along the
    trail ahead), not its whole shape narrowing from there at the slots' speed (measured: a
    10-fish line in a bay took 88 s to reach single file, its outer followers' slots running
    through the bay's walls meanwhile); 1 for a school that does not narrow."""
    return _widest_clear(trail, world, layout, 0.0, frame) if layout.narrows else 1.0


def _start_drift(setup: Setup) -> Callable[[FloatArray], FloatArray] | None:
    """How far (k, 2) a follower waiting at each of some points (k, 2) may drift in the
    current at the start before it holds its place (the water's velocity there times
    :func:`~shoal.sim.lineup.settling_time`), or None in still water."""
    field = setup.current
    if field is None:
        return None
    settling = settling_time(setup.fish)

    def drift(points: FloatArray) -> FloatArray:
        carried: FloatArray = settling * field(points, 0.0)
        return carried

    return drift


def _start_poses(
    trail: Trail,
    layout: SlotLayout,
    first: SlotOutput,
    world: ObstacleArrays,
    offset: float,
) -> FloatArray:
    """Where each follower starts, (m, 3): one waiting at its slot has its controlled point
    (``offset`` ahead of its centre) there, its body behind it where that water is clear, and a
    rigid shape's faces the way its slot moves (the whole school facing one way, as the frame
    does at the start); one parked elsewhere, or in a column, heads for the start (a column's
    slot heading there), its centre at its parking place."""
    to_start = trail.points[0] - layout.parking
    far = np.hypot(to_start[:, 0], to_start[:, 1]) > 1e-9
    toward = np.where(far, np.arctan2(to_start[:, 1], to_start[:, 0]), trail.start_heading)
    at_slot = np.all(layout.parking == first.slot, axis=1)
    heading = np.where(at_slot & layout.rigid, first.slot_heading, toward)
    behind = layout.parking - offset * np.column_stack([np.cos(heading), np.sin(heading)])
    shift = at_slot & (world.gaps(behind)[0] >= layout.keep)
    centre = np.where(shift[:, None], behind, layout.parking)
    return np.column_stack([centre, heading])


class SlotStage:
    """Stage: this step's slots for every follower (:func:`formation_step`), laid on the
    followers' trail: the leader's with its hairpins cut where the way in and the way out would
    pass within two separations of each other (:func:`~shoal.sim.trail.followers_trail`), and
    the followers waiting there in a lane beside the leader's way back, a turning circle (at
    the top speed) or two separations aside (:func:`~shoal.sim.trail.lay_lanes`).

    ``parking_places``: where each follower waits at the start (see :func:`parking`);
    ``start_poses``: where the followers start by default (:func:`_start_poses`).
    """

    name = "slots"

    def __init__(self, setup: Setup) -> None:
        self.setup = setup
        self._formation_step = BoundKernel(formation_step, self.kernel_arguments)
        self.layout = _layout(setup)
        layout, world, trail = self.layout, setup.world, setup.trail
        separation = setup.fish.radius + setup.keep
        self.trail, self.leader_breaks, self.follower_breaks = followers_trail(
            trail,
            2.0 * separation,
            2.0 * float(np.max(layout.single_file, initial=0.0)) + 4.0 * separation,
            lambda line: world.gaps(line)[0] >= setup.keep,
        )
        school = float(np.max(layout.single_file, initial=0.0)) + layout.spacing
        turning_circle = 2.0 * setup.fish.max_speed / setup.fish.max_turn_rate
        self.trail, self.follower_breaks, lanes = lay_lanes(
            trail,
            self.trail,
            self.leader_breaks,
            self.follower_breaks,
            max(2.0 * separation, turning_circle),
            school,
            lambda line: world.gaps(line)[0] >= setup.keep,
        )
        self.layout = layout = layout._replace(lanes=np.ascontiguousarray(lanes))
        if setup.formation.followers:  # where the followers wait at the start
            first = slot_output(setup.formation.followers)
            frame = math.atan2(-trail.back[1], -trail.back[0])
            self.start_narrowing = _start_narrowing(self.trail, world, layout, frame)
            narrowed = self.start_narrowing
            school_slots(trail, world, layout, 0.0, frame, False, narrowed, np.zeros(0), first)
            try:
                layout.parking[:] = parking(
                    trail,
                    first.slot.copy(),
                    setup.rank,
                    setup.fish,
                    world,
                    setup.keep,
                    layout.spacing,
                    _start_drift(setup),
                )
            except ScenarioError as error:  # name the file, before any step
                raise ScenarioError(f"{setup.scenario.source}: {error}") from None
            self.start_poses = _start_poses(trail, layout, first, world, setup.fish.control_offset)
            self._parked = ~np.all(layout.parking == first.slot, axis=1)
            from_start = layout.parking - trail.points[0]
            layout.waits_until[:] = np.hypot(from_start[:, 0], from_start[:, 1]) + layout.spacing
        else:
            self.start_poses = np.zeros((0, 3))
            self._parked = np.zeros(0, dtype=bool)
            self.start_narrowing = 1.0
        self.reset(setup)

    @property
    def parking_places(self) -> FloatArray:
        """(m, 2): where each follower waits while its slot is not clear."""
        return self.layout.parking

    def reset(self, setup: Setup) -> None:
        trail = setup.trail
        self.memory = SlotMemory(
            progress=np.zeros(1),
            frame=np.array([math.atan2(-trail.back[1], -trail.back[0])]),
            previous_headings=np.zeros(setup.formation.followers),
            previous_slots=np.zeros((setup.formation.followers, 2)),
            waiting=np.where(self._parked, np.inf, -1.0),
            narrowing=np.full(1, self.start_narrowing),
            wanted=np.full(1, self.start_narrowing),
            since_look=np.full(1, 10**9, dtype=np.int64),  # look at the first step
            clear_looks=np.zeros(1, dtype=np.int64),
        )

    def kernel_arguments(self, step: Step) -> tuple[Any, ...]:
        """What :func:`formation_step` takes from ``step`` and this stage (the numbers that
        change from step to step are given at each call)."""
        return (
            self.trail,
            self.leader_breaks,
            self.follower_breaks,
            self.setup.world,
            self.layout,
            self.memory,
            step.slots,
        )

    def __call__(self, step: Step) -> None:
        if not self.setup.formation.followers:
            return
        self._formation_step(step, step.leader_progress, step.index == 0)
