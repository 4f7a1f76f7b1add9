"""The formation's slots: where each follower should be this step, and whom it keeps it from.

Each follower keeps its slot from a virtual leader on the leader's trail (so that no follower
chases another's wobbles down the school). A column's slots are laid along the trail and bend
with it; other shapes sit in a rigid frame that turns slowly. Where the water is too narrow for
the shape, a slot is squeezed towards single file on the trail, which keeps the path clearance.
Before the start, each follower waits at a parking place clear of the path.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, NamedTuple

import numba
import numpy as np

from ..compiling import FastKernel
from ..errors import ScenarioError
from ..fish import wrap
from .arrays import interpolate
from .bundles import FloatArray, SlotOutput
from .lineup import parking
from .trail import Trail, followers_trail, trail_frame, trail_point
from .world import ObstacleArrays, point_gap

if TYPE_CHECKING:
    from .state import Setup, Step

__all__ = [
    "SlotLayout",
    "SlotMemory",
    "SlotStage",
    "formation_step",
    "slot_output",
]

_SQUEEZE = (0.75, 0.5, 0.25)  # fractions of the way from the trail to the nominal slot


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
    """

    behind: FloatArray
    beside: FloatArray
    single_file: FloatArray
    parking: FloatArray
    keep: float
    safety: bool
    spacing: float
    rigid: bool
    frame_turn: float
    max_speed: float
    dt: float


class SlotMemory(NamedTuple):
    """Kept from step to step: the followers' progress on their trail (1,), the rigid frame's
    heading (1,), and each virtual leader's heading the step before (m,)."""

    progress: FloatArray
    frame: FloatArray
    previous_headings: FloatArray


@numba.njit(cache=True)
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


@numba.njit(cache=True)
def school_slots(
    trail: Trail,
    world: ObstacleArrays,
    layout: SlotLayout,
    leader_arc: float,
    frame_heading: float,
    park: bool,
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

    With ``layout.safety``, a slot closer than ``keep`` to an obstacle or wall is squeezed
    towards single file (:func:`_squeeze`); with ``park``, a slot still unsafe (before the
    start, in a corner) is replaced by the follower's parking place. Each follower keeps its
    slot from a virtual leader ``spacing`` ahead of the slot along the way the slot moves.
    """
    cos_frame, sin_frame = math.cos(frame_heading), math.sin(frame_heading)
    anchor_x, anchor_y = trail_point(trail, leader_arc)
    behind, beside, spacing = layout.behind, layout.beside, layout.spacing
    for k in range(behind.shape[0]):
        if layout.rigid:
            x = anchor_x - behind[k] * cos_frame - beside[k] * sin_frame
            y = anchor_y - behind[k] * sin_frame + beside[k] * cos_frame
            heading = frame_heading
        else:
            px, py, heading = trail_frame(trail, leader_arc - behind[k])
            x = px - beside[k] * math.sin(heading)
            y = py + beside[k] * math.cos(heading)
        if layout.safety and point_gap(x, y, world)[0] < layout.keep:
            x, y, heading = _squeeze(trail, world, layout, k, leader_arc, x, y, heading)
        if layout.rigid:
            out.reference[k, 0] = x + spacing * math.cos(heading)
            out.reference[k, 1] = y + spacing * math.sin(heading)
            out.reference[k, 2] = heading
        else:
            out.reference[k, 0], out.reference[k, 1], out.reference[k, 2] = trail_frame(
                trail, leader_arc - behind[k] + spacing
            )
        if park and point_gap(x, y, world)[0] < layout.keep:
            x, y = layout.parking[k, 0], layout.parking[k, 1]
        out.slot[k, 0], out.slot[k, 1], out.slot_heading[k] = x, y, heading


@numba.njit(cache=True)
def formation_step(
    trail: Trail,
    leader_breaks: FloatArray,
    follower_breaks: FloatArray,
    world: ObstacleArrays,
    layout: SlotLayout,
    leader_arc: float,
    first: bool,
    memory: SlotMemory,
    out: SlotOutput,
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
    school_slots(trail, world, layout, followers_arc, frame[0], layout.safety, out)
    slot, reference, previous = out.slot, out.reference, memory.previous_headings
    for k in range(slot.shape[0]):
        dx, dy = slot[k, 0] - reference[k, 0], slot[k, 1] - reference[k, 1]
        out.desired_distance[k] = max(math.hypot(dx, dy), 1e-9)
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
    nominal = formation.nominal_positions() if m else np.zeros((1, 2))
    behind = np.ascontiguousarray(-nominal[1:, 0])
    beside = np.ascontiguousarray(nominal[1:, 1])
    reach = float(np.max(np.hypot(behind, beside))) if m else 1.0
    cruise = fish.speed_gears[setup.scenario.simulation.leader_gear]
    turn_limit = max(0.05, (fish.max_speed - cruise) / reach)
    return SlotLayout(
        behind=behind,
        beside=beside,
        single_file=np.ascontiguousarray(formation.trail_distances(), dtype=float),
        parking=np.zeros((m, 2)),
        keep=setup.keep,
        safety=setup.safety,
        spacing=float(np.min(formation.distance)) if m else 0.0,
        rigid=setup.scenario.formation.shape != "column",
        frame_turn=turn_limit * setup.dt,
        max_speed=fish.max_speed,
        dt=setup.dt,
    )


class SlotStage:
    """Stage: this step's slots for every follower (:func:`formation_step`), laid on the
    followers' trail: the leader's with its hairpins cut where the way in and the way out would
    pass within two separations of each other (:func:`~shoal.sim.trail.followers_trail`).

    ``parking``: where each follower waits at the start (see :func:`parking`), also where the
    followers start by default.
    """

    name = "slots"

    def __init__(self, setup: Setup) -> None:
        self.setup = setup
        self._formation_step = FastKernel(formation_step)
        self.layout = _layout(setup)
        layout, world, trail = self.layout, setup.world, setup.trail
        separation = setup.fish.radius + setup.keep
        self.trail, self.leader_breaks, self.follower_breaks = followers_trail(
            trail,
            2.0 * separation,
            2.0 * float(np.max(layout.single_file, initial=0.0)) + 4.0 * separation,
            lambda line: world.gaps(line)[0] >= setup.keep,
        )
        if setup.formation.followers:  # where the followers wait at the start
            first = slot_output(setup.formation.followers)
            frame = math.atan2(-trail.back[1], -trail.back[0])
            school_slots(trail, world, layout, 0.0, frame, False, first)
            try:
                layout.parking[:] = parking(
                    trail,
                    first.slot.copy(),
                    setup.rank,
                    setup.fish,
                    world,
                    setup.keep,
                    layout.spacing,
                )
            except ScenarioError as error:  # name the file, before any step
                raise ScenarioError(f"{setup.scenario.source}: {error}") from None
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
        )

    def __call__(self, step: Step) -> None:
        if not self.setup.formation.followers:
            return
        self._formation_step(
            self.trail,
            self.leader_breaks,
            self.follower_breaks,
            self.setup.world,
            self.layout,
            step.leader_progress,
            step.index == 0,
            self.memory,
            step.slots,
        )
