"""What a run is made of: its setup, the step the stages work on, and what a user reads.

* :class:`Setup`: everything a run reads and never changes, built once from the scenario and
  the plan (the world, the fish model, the leader's trail, the school's ranks, the steps);
* :class:`Record`: the whole run, preallocated, one row per step;
* :class:`Step`: the step being taken, as the stages see it: the school now and next, the
  commands being refined, this step's slots (working arrays of the run, written in place step
  after step and kept in the record as each step ends, :func:`keep_step`);
* :class:`SimulationState`: a read-only look at a run between steps;
* :class:`SimulationResult`: a whole run.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import NamedTuple, Protocol

import numba
import numpy as np

from ..controllers import relative_state
from ..currents import CurrentField, current_field
from ..errors import ScenarioError
from ..fish import FishParams, wrap_angle
from ..formation import Formation
from ..planning import Plan
from ..scenario import (
    MAX_RECORD_BYTES,
    Scenario,
    fish_model,
    record_bytes,
    safety_margin,
    school_formation,
)
from .bundles import Commands, FishModel, FloatArray, IntArray, School, SlotOutput, SweepIndex
from .bundles import fish_model as build_fish_model
from .lineup import line_up
from .trail import Trail
from .world import ObstacleArrays

__all__ = [
    "RECORD_FIELDS",
    "CommandMap",
    "ErrorBasis",
    "Overpowered",
    "Record",
    "Setup",
    "SimulationResult",
    "SimulationState",
    "Stage",
    "Stall",
    "Step",
    "empty_commands",
    "keep_slots",
    "keep_step",
]

#: A command given to some fish for one step: fish index -> (speed gear, direction gear) for a
#: gear-driven fish, (v, w) for a continuously driven one.
CommandMap = Mapping[int, tuple[float, float]]


#: The fields of :class:`SimulationResult` that record the run, step by step, in order.
RECORD_FIELDS = (
    "times",
    "poses",
    "speeds",
    "turn_rates",
    "speed_gears",
    "direction_gears",
    "reference_poses",
    "desired_distance",
    "desired_bearing",
    "target_times",
)


@dataclass(frozen=True)
class Stall:
    """Why a run stalled.

    Attributes
    ----------
    time : float
        When the watchdog ended the run (s).
    since : float
        Since when the leader had made no progress (s).
    leader : (x, y)
        Where the leader was.
    progress : float
        How far along its path it had come (world units) of ``length``.
    length : float
    blocking : int or None
        The fish nearest to the point the leader was making for (None for a lone leader).
    blocking_at : (x, y) or None
    blocking_distance : float or None
        That fish's distance from the leader's aim point.
    """

    time: float
    since: float
    leader: tuple[float, float]
    progress: float
    length: float
    blocking: int | None
    blocking_at: tuple[float, float] | None
    blocking_distance: float | None

    def describe(self, unit: str) -> str:
        """One line for the run's summary."""
        x, y = self.leader
        text = (
            f"stalled: the leader made no progress from t = {self.since:.1f} s to "
            f"{self.time:.1f} s at ({x:.3g}, {y:.3g}), {self.progress:.3g} of "
            f"{self.length:.3g} {unit} along its path"
        )
        if self.blocking is not None and self.blocking_at is not None:
            bx, by = self.blocking_at
            text += (
                f"; fish {self.blocking} at ({bx:.3g}, {by:.3g}) is in its way "
                f"({self.blocking_distance:.2g} {unit} from where it was heading)"
            )
        return text

    def to_dict(self) -> dict[str, object]:
        return {
            "time": self.time,
            "since": self.since,
            "leader": list(self.leader),
            "progress": self.progress,
            "length": self.length,
            "blocking": self.blocking,
            "blocking_at": None if self.blocking_at is None else list(self.blocking_at),
            "blocking_distance": self.blocking_distance,
        }


@dataclass(frozen=True)
class Overpowered:
    """Why a run ended in a current too strong for the leader (status ``"overpowered"``).

    Attributes
    ----------
    time : float
        When (s).
    leader : (x, y)
        Where the leader was.
    aim : (x, y)
        The point on its path it was making for.
    current : float
        The water's speed there (units/s).
    top_speed : float
        The leader's speed through the water at gear 15 (units/s): too little to make headway
        towards the aim against that current.
    """

    time: float
    leader: tuple[float, float]
    aim: tuple[float, float]
    current: float
    top_speed: float

    def describe(self, unit: str) -> str:
        """One line for the run's summary."""
        x, y = self.leader
        ax, ay = self.aim
        return (
            f"overpowered: at t = {self.time:.1f} s the leader at ({x:.3g}, {y:.3g}) could not "
            f"make headway towards ({ax:.3g}, {ay:.3g}): the current there is "
            f"{self.current:.3g} {unit}/s, its top speed {self.top_speed:.3g} {unit}/s"
        )

    def to_dict(self) -> dict[str, object]:
        return {
            "time": self.time,
            "leader": list(self.leader),
            "aim": list(self.aim),
            "current": self.current,
            "top_speed": self.top_speed,
        }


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
    status : {"completed", "stalled", "overpowered", "timeout", "collision"}
    collisions : list of (time, fish, what)
        Every new contact: ``what`` is ``"obstacle k"``, ``"wall"`` or ``"fish j"``.
    target_times : (n_targets,)
        When the leader passed each point of the plan's order after the start (NaN if never).
    formation : Formation
    fish : FishParams
    guarded : int
        How many commands the guard replaced (:mod:`shoal.sim.guard`), over all fish and steps.
    stall : Stall or None
        Why the run stalled (status ``"stalled"``, :mod:`shoal.sim.watchdog`).
    overpowered : Overpowered or None
        Why the current ended the run (status ``"overpowered"``).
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
    stall: Stall | None = None
    overpowered: Overpowered | None = None

    def ending(self, unit: str) -> str | None:
        """Why a run that did not complete ended, in one line with lengths in ``unit`` (None
        when nothing more than the status is known)."""
        reason = self.stall or self.overpowered
        return None if reason is None else reason.describe(unit)


@dataclass(frozen=True)
class Setup:
    """Everything a run reads and never changes.

    Attributes
    ----------
    scenario, plan :
        What is simulated.
    world : ObstacleArrays
    fish : FishParams
    model : FishModel
        The fish and the step as compiled code reads them.
    formation : Formation
    trail : Trail
        The leader's path, going on behind the start the way the school lines up.
    keep : float
        The least distance a fish keeps from obstacles and walls: radius + safety margin.
    rank : (n,) int
        Each fish's priority (0 the leader, followers by their place in single file).
    n_steps : int
        The most steps of the run (``max_time / dt``, rounded up, plus one).
    current : CurrentField or None
        The water's motion (None: still water).
    """

    scenario: Scenario
    plan: Plan
    world: ObstacleArrays
    fish: FishParams
    model: FishModel
    formation: Formation
    trail: Trail
    keep: float
    rank: IntArray
    n_steps: int
    current: CurrentField | None = None

    @classmethod
    def build(cls, scenario: Scenario, plan: Plan) -> Setup:
        """The setup of ``scenario`` swimming ``plan``."""
        settings = scenario.simulation
        fish = fish_model(scenario)
        formation = school_formation(scenario)
        world = ObstacleArrays.build(scenario.world.bounds, scenario.world.obstacles)
        keep = fish.radius + safety_margin(scenario)
        trail = Trail.from_plan(plan)
        if formation.followers:
            trail = Trail.from_plan(plan, line_up(trail, formation, fish, world, keep))
        cruise = fish.speed_gears[settings.leader_gear]
        # in a current the plan's time at cruise speed (nan for a plan made without it)
        planned = plan.planned_time if math.isfinite(plan.planned_time) else 0.0
        max_time = settings.max_time or 3.0 * max(trail.length / cruise, planned) + 60.0
        needed = record_bytes(scenario, max_time)
        if needed > MAX_RECORD_BYTES:  # a long path, a big school
            raise ScenarioError(
                f"{scenario.source}: simulation.max_time: the run may last {max_time:g} s (three"
                f" times the path at cruise speed, plus a minute); with "
                f"{formation.followers + 1} fish its record would need "
                f"{needed / 1024**3:.1f} GiB; set a shorter max_time"
            )
        single_file = np.asarray(formation.trail_distances(), dtype=float)
        rank = np.concatenate([[0], 1 + np.argsort(np.argsort(single_file, kind="stable"))])
        return cls(
            scenario=scenario,
            plan=plan,
            world=world,
            fish=fish,
            model=build_fish_model(fish, settings.dt),
            formation=formation,
            trail=trail,
            keep=keep,
            rank=rank.astype(np.int64),
            n_steps=math.ceil(max_time / settings.dt) + 1,
            current=current_field(scenario.current),
        )

    @property
    def n_fish(self) -> int:
        return self.formation.followers + 1

    @property
    def dt(self) -> float:
        return float(self.model.dt)

    @property
    def safety(self) -> bool:
        return self.scenario.simulation.safety


class Record(NamedTuple):
    """The whole run, preallocated: the state of every step and one more row for the step after
    the last (``times`` .. ``direction_gears``, (T + 1, ...)), and what each follower was asked
    at each step (``reference_poses`` .. ``desired_bearing``, (T, m, ...)). Row ``k + 1`` of the
    state and row ``k`` of the slots are written as step ``k`` ends (:func:`keep_step`)."""

    times: FloatArray
    poses: FloatArray
    speeds: FloatArray
    turn_rates: FloatArray
    speed_gears: IntArray
    direction_gears: IntArray
    reference_poses: FloatArray
    desired_distance: FloatArray
    desired_bearing: FloatArray

    @classmethod
    def allocate(cls, n_steps: int, n_fish: int, dt: float) -> Record:
        m = n_fish - 1
        return cls(
            times=np.arange(n_steps + 1, dtype=float) * dt,
            poses=np.zeros((n_steps + 1, n_fish, 3)),
            speeds=np.zeros((n_steps + 1, n_fish)),
            turn_rates=np.zeros((n_steps + 1, n_fish)),
            speed_gears=np.zeros((n_steps + 1, n_fish), dtype=np.int64),
            direction_gears=np.zeros((n_steps + 1, n_fish), dtype=np.int64),
            reference_poses=np.zeros((n_steps, m, 3)),
            desired_distance=np.zeros((n_steps, m)),
            desired_bearing=np.zeros((n_steps, m)),
        )


@dataclass
class Step:
    """The step being taken, from ``now`` (step ``index``, time ``time``) to ``next``: what the
    stages read and write, in order.

    Attributes
    ----------
    setup : Setup
    index : int
    time : float
    now, next : School
        The school at this step and the next; the fish model writes ``next``.
    commands : Commands
        What each fish is told, refined stage by stage.
    slots : SlotOutput
        This step's slots.
    sweep : SweepIndex
        The fish sorted for pair tests (brought up to date by the contact checks).
    leader_progress : float
        The leader's progress along its path (arc length), set by the leader's stage.
    given : mapping of fish -> (a, b), or None
        Commands given for this step through :meth:`~shoal.sim.Simulation.step`.
    water : (n, 2) or None
        The current's velocity at each fish now (None in still water), taken once a step for
        every stage that needs it.
    ended : str or None
        Set by a stage that ends the run (the leader is back: ``"completed"``); the stages
        after it are not called.

    A run has one ``Step`` from one reset to the next, and its arrays are the run's working
    arrays: each step, the stages write them in place (a stage replaces none of them), and once
    the step is taken they go into the record (:func:`keep_step`), ``next`` becomes ``now``
    and the rest starts again from zeros. Copy an array to keep it beyond the step (the
    record keeps them all: :meth:`~shoal.sim.Simulation.result`).
    """

    setup: Setup
    index: int
    time: float
    now: School
    next: School
    commands: Commands
    slots: SlotOutput
    sweep: SweepIndex
    leader_progress: float = 0.0
    given: CommandMap | None = None
    ended: str | None = None
    water: FloatArray | None = None


def empty_commands(n: int) -> Commands:
    """Work arrays for the commands of ``n`` fish."""
    return Commands(
        v=np.zeros(n),
        w=np.zeros(n),
        speed_gear=np.zeros(n, dtype=np.int64),
        direction_gear=np.zeros(n, dtype=np.int64),
        requested_v=np.zeros(n),
        requested_w=np.zeros(n),
        gears_chosen=np.zeros(n, dtype=bool),
        held=np.zeros(n, dtype=bool),
    )


@numba.njit(cache=True)
def keep_step(
    record: Record, now: School, next_: School, commands: Commands, slots: SlotOutput, k: int
) -> None:  # pragma: no cover - compiled
    """Step ``k`` taken: the school ``next_`` and the gears go into row ``k + 1`` of
    ``record``, the slots' references and (l_d, psi_d) into row ``k``; ``next_`` becomes
    ``now``, and ``next_``, the gears and those slot arrays start the next step from zeros, as
    a fresh row of the record would."""
    for i in range(now.pose.shape[0]):
        for c in range(3):
            record.poses[k + 1, i, c] = now.pose[i, c] = next_.pose[i, c]
            next_.pose[i, c] = 0.0
        record.speeds[k + 1, i] = now.speed[i] = next_.speed[i]
        record.turn_rates[k + 1, i] = now.turn_rate[i] = next_.turn_rate[i]
        next_.speed[i] = next_.turn_rate[i] = 0.0
        record.speed_gears[k + 1, i] = commands.speed_gear[i]
        record.direction_gears[k + 1, i] = commands.direction_gear[i]
        commands.speed_gear[i] = commands.direction_gear[i] = 0
    keep_slots(record, slots, k)


@numba.njit(cache=True)
def keep_slots(record: Record, slots: SlotOutput, k: int) -> None:  # pragma: no cover - compiled
    """The slots' references and (l_d, psi_d) of step ``k`` into row ``k`` of ``record``, and
    from zeros again."""
    for j in range(slots.reference.shape[0]):
        for c in range(3):
            record.reference_poses[k, j, c] = slots.reference[j, c]
            slots.reference[j, c] = 0.0
        record.desired_distance[k, j] = slots.desired_distance[j]
        record.desired_bearing[k, j] = slots.desired_bearing[j]
        slots.desired_distance[j] = slots.desired_bearing[j] = 0.0


def _frozen(array: np.ndarray) -> np.ndarray:
    view = array.view()
    view.flags.writeable = False
    return view


class ErrorBasis(NamedTuple):
    """What a :class:`SimulationState`'s errors are worked out from: each follower's reference
    (m, 3) and (l_d, psi_d), (m,) each, of the step just taken, and the fish's control offset."""

    reference: FloatArray
    desired_distance: FloatArray
    desired_bearing: FloatArray
    offset: float


@dataclass(frozen=True)
class SimulationState:
    """A read-only look at a run between steps (arrays are views that cannot be written).

    Attributes
    ----------
    step : int
        How many steps have been taken.
    time : float
        s.
    status : {"running", "completed", "timeout", "collision"}
        ``"collision"`` only once the run has ended with contacts.
    poses : (n, 3)
        x, y, heading (rad) of every fish, 0 the leader.
    speeds, turn_rates : (n,)
    speed_gears, direction_gears : (n,) int
        The gears of the step just taken (zeros before the first).
    slots : (m, 2)
        Where each follower's slot was, the step just taken.
    slot_errors : (m,)
        Distance from each follower's controlled point to its slot (world units): the
        headline's measure (:func:`shoal.metrics.slot_errors`).
    distance_errors, bearing_errors : (m,)
        l - l_d and psi - psi_d (rad, wrapped) from each follower's reference (Desai's l, psi).
    targets_reached : int
        How many points of the plan's order after the start the leader has passed.
    collisions : int
        New contacts so far.
    narrowing : float
        How far the school is narrowed ahead of cluttered water, the step just taken: 1 its
        shape, 0 single file (:func:`~shoal.sim.slots.narrowing`).

    The three errors are worked out when first read (from ``basis``: the record's rows, which
    a run never writes again, so a state read later gives what it would have given at once).
    """

    step: int
    time: float
    status: str
    poses: FloatArray
    speeds: FloatArray
    turn_rates: FloatArray
    speed_gears: IntArray
    direction_gears: IntArray
    slots: FloatArray
    targets_reached: int
    collisions: int
    narrowing: float
    basis: ErrorBasis | None = field(default=None, repr=False, compare=False)

    @classmethod
    def read(
        cls,
        setup: Setup,
        record: Record,
        k: int,
        slots: FloatArray,
        status: str,
        targets_reached: int,
        collisions: int,
        narrowing: float = 1.0,
    ) -> SimulationState:
        """The state after ``k`` steps of ``record``; ``slots`` those of the step before."""
        row = max(k - 1, 0)
        basis = None
        if setup.formation.followers and k:
            basis = ErrorBasis(
                record.reference_poses[row],
                record.desired_distance[row],
                record.desired_bearing[row],
                setup.fish.control_offset,
            )
        return cls(
            step=k,
            time=float(record.times[k]),
            status=status,
            poses=_frozen(record.poses[k]),
            speeds=_frozen(record.speeds[k]),
            turn_rates=_frozen(record.turn_rates[k]),
            speed_gears=_frozen(record.speed_gears[k]),
            direction_gears=_frozen(record.direction_gears[k]),
            slots=_frozen(slots.copy()),
            targets_reached=targets_reached,
            collisions=collisions,
            narrowing=narrowing,
            basis=basis,
        )

    @functools.cached_property
    def _errors(self) -> tuple[FloatArray, FloatArray, FloatArray]:
        """(slot, distance, bearing) errors of every follower (see the class)."""
        m = len(self.slots)
        if self.basis is None:
            return _frozen(np.zeros(m)), _frozen(np.zeros(m)), _frozen(np.zeros(m))
        pose, slots = self.poses, self.slots
        reference, desired_distance, desired_bearing, offset = self.basis
        distance, bearing, _ = relative_state(pose[1:], reference, offset)
        distance_error = distance - desired_distance
        bearing_error = wrap_angle(bearing - desired_bearing)
        heading = pose[1:, 2]
        point_x = pose[1:, 0] + offset * np.cos(heading)
        point_y = pose[1:, 1] + offset * np.sin(heading)
        slot_error = np.hypot(point_x - slots[:, 0], point_y - slots[:, 1])
        return (
            _frozen(np.asarray(slot_error, dtype=float)),
            _frozen(np.asarray(distance_error, dtype=float)),
            _frozen(np.asarray(bearing_error, dtype=float)),
        )

    @property
    def slot_errors(self) -> FloatArray:
        return self._errors[0]

    @property
    def distance_errors(self) -> FloatArray:
        return self._errors[1]

    @property
    def bearing_errors(self) -> FloatArray:
        return self._errors[2]


class Stage(Protocol):
    """One stage of a step: it reads and writes the :class:`Step`, in place.

    A stage may also have ``reset(setup)``, called when the run starts again, to forget what it
    kept from step to step. A new effect (a current that drifts the fish, sensor noise, another
    safety layer) is a new stage put in the step's list
    (:meth:`~shoal.sim.Simulation.add_stage`), not an edit of the loop.
    """

    name: str

    def __call__(self, step: Step) -> None: ...
