"""The simulation loop: a run that can be stepped, and :func:`simulate` built on it.

A step is an ordered list of stages (:class:`~shoal.sim.state.Stage`), each reading and writing
the :class:`~shoal.sim.state.Step` in place:

1. ``contacts``: exact collision checks where the school is now (fish are discs; touching an
   obstacle, a wall or another fish is a collision, each new contact counted once);
2. ``leader``: the leader's command by pure pursuit along the plan (targets in order); once
   every target is reached the run ends (in a current it crabs; where even its top speed
   makes no headway the run ends as ``overpowered``);
3. ``slots``: each follower's slot from its virtual leader on the leader's trail, squeezed
   towards single file where the water is narrow;
4. ``controller``: the formation controller's commands for all followers at once;
5. ``rejoin`` (with ``[simulation] rejoin``): a follower that has lost its slot swims back
   along the trail instead (:mod:`shoal.sim.rejoin`);
6. ``current`` (with a ``[current]``, for a controller whose ``current_feedforward`` is
   true: the l-psi law's): the followers' commands made good for the current
   (:mod:`shoal.sim.drift`);
7. ``given``: commands given for this step through :meth:`Simulation.step`;
8. ``barrier`` (with ``[simulation] safety``): each command moved as little as keeps every
   distance (:mod:`shoal.sim.barrier`); or, with ``steering = "reactive"``, ``reactive``:
   the reactive layer turns and slows fish about to come too close to anything;
9. ``gears``: commands to gears and back, saturated;
10. ``guard`` (with ``safety``): any command after which a fish could not brake to a stop
    clear of everything is replaced (in a current, its braking plans drift with the water);
11. ``fallback`` (with a ``[current]`` and ``safety``): what the safety stages replaced is
    made good for the current, so a stopped fish holds its place (:mod:`shoal.sim.drift`);
12. ``fish``: the fish model's step;
13. ``drift`` (with a ``[current]``): the water carries every fish;
14. ``watchdog``: the run ends as ``stalled`` when the leader has made no progress for
    ``[simulation] stall_time`` (:mod:`shoal.sim.watchdog`).

:meth:`Simulation.run` takes a step of exactly these stages in still water, with the
scenario's own controller (l-psi or fuzzy), the barrier layer and the leader not easing off,
in one compiled loop, :mod:`shoal.sim.express`, which hands a step back to the stages whenever
one needs its Python; the run is the same to the last bit.

The status is ``completed`` (the leader is back at the end of the plan), ``stalled``,
``overpowered``, ``timeout`` or ``collision`` (the run goes on after a collision, so that all
of it can be seen).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from ..compiling import BoundKernel, FastKernel
from ..controllers import Controller
from ..errors import ArgumentError, ShoalError, check_argument
from ..planning import Plan
from ..scenario import Scenario, check_for_simulation, check_scenario
from .avoid import ReactiveStage
from .barrier import BarrierStage
from .bundles import FloatArray, School, SweepIndex
from .contacts import ContactStage, contacts
from .control import ControllerStage, GivenCommands, check_commands
from .drift import CompensationStage, DriftStage, FallbackStage
from .express import (
    BETWEEN_STEPS,
    ExpressPlan,
    ExpressState,
    express_plan,
    express_steps,
    handed_back,
)
from .guard import GuardStage
from .leader import LeaderStage
from .motion import GearStage, MotionStage
from .rejoin import RejoinStage
from .slots import SlotStage, slot_output
from .state import (
    Record,
    Setup,
    SimulationResult,
    SimulationState,
    Stage,
    Step,
    empty_commands,
    keep_slots,
    keep_step,
)
from .trail import Trail
from .watchdog import WatchdogStage

__all__ = ["Simulation", "simulate"]


def _read_only(rows: np.ndarray) -> np.ndarray:
    """``rows`` (a view), made read-only."""
    rows.flags.writeable = False
    return rows


def _copy(rows: np.ndarray) -> np.ndarray:
    """A read-only copy of ``rows``."""
    return _read_only(rows.copy())


def _slots_so_far(rows: np.ndarray) -> np.ndarray:
    """A read-only copy of a running record's slot ``rows``, the last (the step not yet taken)
    those of the one before."""
    rows = rows.copy()
    rows[-1] = rows[-2]
    return _read_only(rows)


def _start_poses(trail: Trail, followers: FloatArray) -> FloatArray:
    """The leader at the start heading along the path; the followers at ``followers``."""
    poses = np.zeros((len(followers) + 1, 3))
    poses[0] = (trail.points[0, 0], trail.points[0, 1], trail.start_heading)
    poses[1:] = followers
    return poses


#: fish-steps: the least run :meth:`Simulation.run` takes express by default (a run that
#: long takes about 0.1 s stage by stage; compiling the express loop takes 15-25 s, once for
#: each controller)
EXPRESS_FROM = 100_000

#: rad: the largest heading a start pose may have (a float's step there is 1e-10 rad)
MAX_HEADING = 1e6


def _given_poses(poses: object, setup: Setup) -> FloatArray:
    """``poses`` as the (n, 3) float array a run starts from, checked: finite, headings within
    ``MAX_HEADING``, and no fish touching anything (:func:`_first_contact`); else a one-line
    :class:`~shoal.errors.ShoalError` naming the first fish at fault."""
    n = setup.n_fish
    try:
        start = np.array(poses, dtype=float)
    except (TypeError, ValueError):
        raise ShoalError(f"reset: poses must be {n} rows of numbers (x, y, heading)") from None
    if start.shape != (n, 3):
        raise ShoalError(f"reset: poses must be {n} rows (x, y, heading), got shape {start.shape}")
    bad = np.flatnonzero(~np.all(np.isfinite(start), axis=1) | (np.abs(start[:, 2]) > MAX_HEADING))
    if len(bad):
        i = int(bad[0])
        raise ShoalError(
            f"reset: poses[{i}] = {tuple(start[i].tolist())}: x and y must be finite and the "
            f"heading within +-{MAX_HEADING:g} rad"
        )
    problem = _first_contact(start, setup)
    if problem:
        raise ShoalError(f"reset: {problem}: a run starts with every fish clear of everything")
    return start


def _first_contact(start: FloatArray, setup: Setup) -> str:
    """What the first fish at ``start`` that touches something touches, or ``""``: the
    contacts stage's own test (:func:`~shoal.sim.contacts.contacts`, on a memory of its own),
    the obstacles and walls first."""
    probe = ContactStage(setup)
    sweep = SweepIndex(np.arange(setup.n_fish), np.zeros(1, dtype=np.int64))
    radius = setup.fish.radius
    n_obstacle, n_pairs = contacts(start, radius, setup.world, probe.memory, sweep)
    if n_obstacle:
        i, which = (int(v) for v in probe.memory.hit_obstacle[0])
        what = setup.world.describe(which)
        outside = what == "wall" and setup.world.gaps(start[i, :2])[0][0] < 0.0
        where = "outside the water" if outside else f"touching the {what}"
        x, y = start[i, 0], start[i, 1]
        return f"fish {i} at ({x:g}, {y:g}) is {where} (a fish is a disc of radius {radius:g})"
    if n_pairs:
        i, j = min(tuple(int(v) for v in pair) for pair in probe.memory.hit_pair[:n_pairs])
        apart = float(np.hypot(*(start[j, :2] - start[i, :2])))
        return f"fish {i} and fish {j} touch ({apart:g} apart, {2.0 * radius:g} or less)"
    return ""


class Simulation:
    """A run of the school swimming ``plan`` that can be stepped.

    ::

        sim = shoal.Simulation(scenario, plan)
        state = sim.step()                  # one step of dt, every stage
        state = sim.step({1: (15, -7)})     # follower 1 told full speed, hard left
        result = sim.run()                  # on to the end

    Parameters
    ----------
    scenario : Scenario
        Fish, formation, controller and simulation settings.
    plan : Plan
        The leader's path.
    controller : Controller, optional
        A formation controller to use instead of the scenario's ``[controller]`` (your own,
        built on the :class:`~shoal.controllers.Controller` protocol).

    Attributes
    ----------
    setup : Setup
        What the run reads and never changes.
    stages : list of Stage
        The step, in order (see the module); :meth:`add_stage` puts a new one in.
    """

    def __init__(self, scenario: Scenario, plan: Plan, controller: Controller | None = None):
        checked = check_for_simulation(check_scenario(scenario))
        check_argument(plan, Plan, "plan")
        if controller is not None and not (
            callable(controller) and hasattr(controller, "initial_memory")
        ):
            raise ArgumentError(
                f"controller: expected a Controller (callable, with initial_memory), got "
                f"{type(controller).__name__}"
            )
        self.setup = setup = Setup.build(checked, plan)
        self._contacts = ContactStage(setup)
        self._leader = LeaderStage(setup)
        self._slots = SlotStage(setup)
        self._guard = GuardStage(setup)
        self._watchdog = WatchdogStage(setup, self._leader)
        steering = setup.scenario.simulation.steering
        layer = BarrierStage(setup) if steering == "barrier" else ReactiveStage(setup)
        self._barrier = layer
        safety: list[Stage] = [layer] if setup.safety else []
        self._control = control = ControllerStage(setup, controller)
        field = setup.current
        feedforward = field is not None and getattr(
            control.controller, "current_feedforward", False
        )
        self.stages: list[Stage] = [
            self._contacts,
            self._leader,
            self._slots,
            control,
            *([RejoinStage(setup, self._slots)] if setup.scenario.simulation.rejoin else []),
            *([CompensationStage(setup)] if field is not None and feedforward else []),
            GivenCommands(setup),
            *safety,
            GearStage(setup),
            *([self._guard] if setup.safety else []),
            *([FallbackStage(setup, self._guard)] if field is not None and setup.safety else []),
            MotionStage(setup),
            *([DriftStage(setup, field)] if field is not None else []),
            self._watchdog,
        ]
        self._express_steps = FastKernel(express_steps)
        self._keep = BoundKernel(
            keep_step, lambda step: (self._record, step.now, step.next, step.commands, step.slots)
        )
        self.reset()

    def add_stage(self, stage: Stage, after: str = "fish") -> None:
        """Put ``stage`` in the step right after the stage named ``after`` (its name must be
        new to the step)."""
        if not callable(stage) or not isinstance(getattr(stage, "name", None), str):
            raise ArgumentError(
                f"add_stage: expected a stage (callable, with a name), got {type(stage).__name__}"
            )
        names = [s.name for s in self.stages]
        if after not in names:
            raise ShoalError(f"add_stage: no stage {after!r}; the stages are {names}")
        if stage.name in names:  # (names are how stages are found: `after`, the timings)
            raise ShoalError(
                f"add_stage: the step has a stage named {stage.name!r} already; give this one "
                "a name of its own"
            )
        self.stages.insert(names.index(after) + 1, stage)

    def reset(self, poses: FloatArray | None = None) -> SimulationState:
        """Start again: the leader at the start heading along the path and the followers at
        their parking places (their first slots where those are clear, with their controlled
        points there; a rigid shape's followers there face the way the school does, the others
        head for the start), or at ``poses`` ((n, 3): x, y, heading; refused, with nothing
        changed, where a fish would start outside the water or touching an obstacle, a wall or
        another fish); every fish at rest."""
        setup = self.setup
        n = setup.n_fish
        if poses is None:
            start = _start_poses(setup.trail, self._slots.start_poses)
        else:  # checked before anything changes
            start = _given_poses(poses, setup)
        self._record = Record.allocate(setup.n_steps, n, setup.dt)
        self._record.poses[0] = start
        for stage in self.stages:
            reset = getattr(stage, "reset", None)
            if reset is not None:
                reset(setup)
        self._step = Step(  # the run's working arrays (see Step)
            setup=setup,
            index=0,
            time=0.0,
            now=School(start, np.zeros(n), np.zeros(n)),
            next=School(np.zeros((n, 3)), np.zeros(n), np.zeros(n)),
            commands=empty_commands(n),
            slots=slot_output(setup.formation.followers),
            sweep=SweepIndex(np.arange(n), np.zeros(1, dtype=np.int64)),
            water=None if setup.current is None else np.zeros((n, 2)),
        )
        self._k = 0
        self._last = 0
        self._status = "running"
        return self.state

    @property
    def done(self) -> bool:
        """Whether the run has ended (completed or timed out)."""
        return self._status != "running"

    def step(self, commands: dict[int, tuple[float, float]] | None = None) -> SimulationState:
        """Advance one step of ``dt`` through every stage, and return the state after it.

        ``commands`` (optional) tells some fish what to do this step instead of their
        controller (or, for fish 0, the leader's pursuit): {fish: (speed gear, direction gear)}
        for a gear-driven fish, {fish: (v, w)} for a continuously driven one; the safety stages
        still apply (switch them off with ``[simulation] safety = false``).
        """
        if self.done:
            raise ShoalError(f"step: the run has ended ({self.status}); reset() starts again")
        given = None
        if commands:
            given = check_commands(commands, self.setup.n_fish, self.setup.model.gear_drive)
        self._advance(given)
        return self.state

    def _begin(self, k: int, given: dict[int, tuple[float, float]] | None) -> Step:
        """The run's step made ready for step ``k``: its index, time and ``given``; the water.
        (Past the record's last step, an error: the compiled kernels would write past its end.)"""
        if not 0 <= k < self.setup.n_steps:
            raise ShoalError(f"step {k} is past the run's last ({self.setup.n_steps - 1})")
        step, field = self._step, self.setup.current
        step.index, step.time = k, float(self._record.times[k])
        step.leader_progress, step.given, step.ended = self._leader.progress, given, None
        if step.water is not None and field is not None:
            step.water[:] = field(step.now.pose[:, :2], step.time)
        return step

    def _advance(
        self,
        given: dict[int, tuple[float, float]] | None = None,
        resume: tuple[int, tuple[Any, ...] | None] | None = None,
    ) -> None:
        """Step ``k`` through the stages; with ``resume`` = (i, result), the step the
        express run stopped in (:mod:`shoal.sim.express`): stage i takes ``result`` of its
        kernel, and the stages after it run (with ``result`` None, stage i and those after)."""
        k = self._k
        step = self._begin(k, given)
        stages = self.stages
        if resume is not None:
            first, result = resume
            if result is not None:
                stages[first].take(step, *result)  # type: ignore[attr-defined]
                first += 1
            stages = stages[first:] if step.ended is None else []
        for stage in stages:
            stage(step)
            if step.ended is not None:
                break
        self._last = k
        record = self._record
        if step.ended is not None:
            self._status = step.ended
            keep_slots(record, step.slots, k)
            if k and self.setup.formation.followers:  # the last record keeps the slots before
                record.reference_poses[k] = record.reference_poses[k - 1]
                record.desired_distance[k] = record.desired_distance[k - 1]
                record.desired_bearing[k] = record.desired_bearing[k - 1]
            return
        self._keep(step, k)
        self._k = k + 1
        if self._k == self.setup.n_steps:
            self._status = "timeout"

    def _express(self, express: ExpressPlan) -> None:
        """Steps taken by :func:`~shoal.sim.express.express_steps` as far as they go (the
        stages' counts and memories brought up to date), then the step it stopped in, if
        any, through the stages."""
        leader, watchdog = self._leader, self._watchdog
        state = ExpressState(
            k=np.full(1, self._k, dtype=np.int64),
            next_target=np.full(1, leader.next_target, dtype=np.int64),
            progress=np.full(1, leader.progress),
            best=np.full(1, watchdog.best),
            since=np.full(1, watchdog.since),
            moved=np.zeros(1, dtype=np.int64),
            stopped_commands=np.zeros(1, dtype=np.int64),
            replaced=np.zeros(1, dtype=np.int64),
            stopped=np.zeros(1, dtype=np.int64),
            counts=np.zeros(2, dtype=np.int64),
            command=np.zeros(3),
        )
        start = self._k
        fuzzy, control = express.fuzzy, self._control
        if fuzzy is not None:  # (its memory, the stage's, in and out: a step may replace it)
            fuzzy.memory[:] = control.memory
        self._express_steps(*express, state)
        if fuzzy is not None:
            control.memory = fuzzy.memory.copy()
        self._k = int(state.k[0])
        if self._k > start:
            self._last = self._k - 1
        leader.progress = float(state.progress[0])
        watchdog.best, watchdog.since = float(state.best[0]), float(state.since[0])
        layer = self._barrier
        assert isinstance(layer, BarrierStage)  # (the express run's layer)
        layer.moved += int(state.moved[0])
        layer.stopped += int(state.stopped_commands[0])
        self._guard.replaced += int(state.replaced[0])
        place = int(state.stopped[0])
        if place == BETWEEN_STEPS:
            if self._k == self.setup.n_steps:
                self._status = "timeout"
            return
        self._advance(resume=(place, handed_back(state, express.rules)))

    @property
    def status(self) -> str:
        """``"running"``, ``"completed"``, ``"stalled"``, ``"timeout"``, or ``"collision"``
        for a run that has ended with contacts."""
        if self._status != "running" and self._contacts.collisions:
            return "collision"
        return self._status

    @property
    def state(self) -> SimulationState:
        """The run now, read-only (see :class:`~shoal.sim.state.SimulationState`)."""
        return SimulationState.read(
            self.setup,
            self._record,
            self._k,
            self._step.slots.slot,
            self.status,
            self._leader.next_target,
            len(self._contacts.collisions),
            float(self._slots.memory.narrowing[0]),
        )

    def run(
        self, progress: Callable[[float], None] | None = None, express: bool | None = None
    ) -> SimulationResult:
        """Step until the run ends, and return it whole. ``progress`` is called now and then
        with the fraction done (by the leader's progress along the path). ``express``: take
        the steps in one compiled loop where the step is the one it takes
        (:mod:`shoal.sim.express`; the same run, faster, its loop compiled once for some
        seconds), True; stage by stage, False; by default, express for a run of at least
        ``EXPRESS_FROM`` fish-steps (its record's steps times its fish)."""
        if progress is not None and not callable(progress):
            raise ArgumentError(
                f"run: progress: expected a function, got {type(progress).__name__}"
            )
        if express is not None and not isinstance(express, bool):
            raise ArgumentError(f"run: express: expected True, False or None, got {express!r}")
        length = max(self.setup.trail.length, 1e-12)
        reported = -1.0
        if express is None:
            express = self.setup.n_steps * self.setup.n_fish >= EXPRESS_FROM
        plan = express_plan(self.stages, self.setup, self._step, self._record) if express else None
        while not self.done:
            if plan is None:
                self._advance()
            else:
                if progress is not None:
                    plan = plan._replace(
                        rules=plan.rules._replace(length=length, reported=reported)
                    )
                self._express(plan)
            if progress is not None and self._leader.progress / length - reported >= 0.01:
                reported = self._leader.progress / length
                progress(reported)
        if progress is not None:
            progress(1.0)
        return self.result()

    def result(self) -> SimulationResult:
        """The run so far as a :class:`~shoal.sim.state.SimulationResult`: up to the state now
        while it runs; once ended, up to the leader's arrival, or (timeout) the last step's
        start. Its arrays are read-only (``.copy()`` one to change it)."""
        end = self._last + 1 if self.done else self._k + 1
        record = self._record
        # an ended run's record is never written again (reset makes a new one): its rows are
        # handed over as they are, read-only; a run still going is copied, its last row's
        # slots (not yet found) those of the step before, as an ended run's are
        take = _read_only if self.done else _copy
        slots = take if self.done or end < 2 else _slots_so_far
        return SimulationResult(
            times=take(record.times[:end]),
            poses=take(record.poses[:end]),
            speeds=take(record.speeds[:end]),
            turn_rates=take(record.turn_rates[:end]),
            speed_gears=take(record.speed_gears[:end]),
            direction_gears=take(record.direction_gears[:end]),
            reference_poses=slots(record.reference_poses[:end]),
            desired_distance=slots(record.desired_distance[:end]),
            desired_bearing=slots(record.desired_bearing[:end]),
            status=self.status,
            collisions=list(self._contacts.collisions),
            target_times=self._leader.target_times.copy(),
            formation=self.setup.formation,
            fish=self.setup.fish,
            guarded=self._guard.replaced,
            stall=self._watchdog.report,
            overpowered=self._leader.overpowered,
        )


def simulate(
    scenario: Scenario,
    plan: Plan,
    progress: Callable[[float], None] | None = None,
    initial_poses: FloatArray | None = None,
    controller: Controller | None = None,
) -> SimulationResult:
    """Simulate the school swimming ``plan`` to the end (see :class:`Simulation`).

    Parameters
    ----------
    scenario : Scenario
        Fish, formation, controller and simulation settings.
    plan : Plan
        The leader's path.
    progress : callable, optional
        Called now and then with the fraction of the run done (by the leader's progress).
    initial_poses : (n, 3) array, optional
        Where the fish start (x, y, heading), each clear of everything (see
        :meth:`Simulation.reset`); by default the leader at the start heading along the path
        and the followers in their slots.
    controller : Controller, optional
        A formation controller to use instead of the scenario's ``[controller]``.
    """
    simulation = Simulation(scenario, plan, controller)
    if initial_poses is not None:
        simulation.reset(initial_poses)
    return simulation.run(progress)
