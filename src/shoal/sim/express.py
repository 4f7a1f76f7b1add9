"""The express run: the built-in step, all of it compiled, many steps in one call.

A step of the built-in stages is a dozen compiled kernels with a little Python between them;
with 100 fish the crossings into compiled code (each kernel's arguments unboxed) and that
Python cost about 30 us a step, a third of it. :meth:`~shoal.sim.Simulation.run` on a step
made only of the built-in stages of still water (the contact checks, the leader, the slots,
the followers' controller, rejoining, the barrier layer, the gears, the guard, the fish, the
watchdog), with the scenario's own controller, l-psi or fuzzy, runs it here instead:
:func:`express_steps` calls the same kernels, in the same order, on the same arrays, with
what those stages do in Python written alongside in compiled form, and takes step after step
until one needs the Python of a stage: a contact to describe, a target reached, a follower
rejoining, a stall, the end of the record, or progress to report. It stops right after the
kernel whose result needs it and hands that result back (:class:`ExpressState`); the run
then finishes that step through the stages themselves (the stage takes the result,
:meth:`~shoal.sim.Simulation._advance`), so a run is the same, to the last bit, whichever
way its steps were taken (``tests/test_express.py`` compares them).

Any other step (a controller of the user's, the reactive layer, a current, the safety layers
off, an eased-off leader, a stage added or taken out, commands given to
:meth:`~shoal.sim.Simulation.step`) runs stage by stage, as every step taken through
``step()`` does. The loop is one kernel calling all the others: numba compiles it, once for
each controller, in 15-25 s (it optimises its callees again), so by default ``run()`` takes it
only for a run long enough to gain more than that over the runs to come
(:data:`~shoal.sim.loop.EXPRESS_FROM` fish-steps).
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numba
import numpy as np

from ..compiling import inner_kernel
from ..controllers.fuzzy import FuzzyStep, _fuzzy_gears, _slot_errors
from ..controllers.lpsi import LPsiStep, _lpsi
from ..fish import advance
from .barrier import BarrierStage, barrier
from .bundles import Commands, FloatArray, IntArray
from .contacts import ContactStage, contacts
from .control import ControllerStage, GivenCommands
from .guard import GuardStage, guard
from .leader import LeaderStage, lead
from .motion import GearStage, MotionStage, to_gears
from .rejoin import RejoinStage, find_lost
from .slots import SlotStage, formation_step
from .state import Setup, Step, keep_step
from .watchdog import WatchdogStage

__all__ = [
    "ExpressArguments",
    "ExpressFuzzy",
    "ExpressPlan",
    "ExpressRules",
    "ExpressState",
    "express_plan",
    "express_steps",
    "handed_back",
]

#: Where :func:`express_steps` stopped (``ExpressState.stopped``): after a stage's kernel whose
#: result needs the stage's Python (its index in the step), or between steps
BETWEEN_STEPS = -1


class ExpressArguments(NamedTuple):
    """Each kernel's arguments but those that change from step to step, as its stage gives
    them to it (the stage's ``kernel_arguments``), and the arrays the stages' Python writes:
    the commands, the slots' progress, the record's times. (The slots', the controller's and
    rejoining's are given apart: :func:`express_steps`.)"""

    contacts: tuple[Any, ...]
    lead: tuple[Any, ...]
    barrier: tuple[Any, ...]
    gears: tuple[Any, ...]
    guard: tuple[Any, ...]
    advance: tuple[Any, ...]
    keep: tuple[Any, ...]
    commands: Commands
    slot_progress: FloatArray
    times: FloatArray


class ExpressRules(NamedTuple):
    """What the express run keeps to: the record's steps, the stages' places in the step
    (where a hand-back resumes), the watchdog's body length and ``stall_time``
    (0: off), and when progress is next reported (the leader's fraction of the path
    ``progress / length`` more than ``reported`` by ``REPORT_EVERY``; ``reported`` inf:
    never)."""

    n_steps: int
    places: IntArray
    body_length: float
    stall_time: float
    length: float
    reported: float


#: ExpressRules.places: the step's indices of the contacts, leader, rejoin and watchdog stages
CONTACTS, LEADER, REJOIN, WATCHDOG = range(4)
REPORT_EVERY = 0.01  # as Simulation.run reports


class ExpressState(NamedTuple):
    """The run between the Python and the express steps, arrays of one: the next step ``k``,
    the leader's next target and progress, the watchdog's best progress and its time; what
    the steps did (the barrier's moved and stopped commands, the guard's replaced ones); where
    it stopped (``stopped``: a stage's index, or ``BETWEEN_STEPS``) and the result handed back
    (``counts``: the contacts' two counts, the targets reached, the followers rejoining;
    ``command``: the leader's progress and (v, w))."""

    k: IntArray
    next_target: IntArray
    progress: FloatArray
    best: FloatArray
    since: FloatArray
    moved: IntArray
    stopped_commands: IntArray
    replaced: IntArray
    stopped: IntArray
    counts: IntArray
    command: FloatArray


@numba.njit(cache=True, inline="always")
def _hand_back(
    state: ExpressState, place: int, a: int, b: int, progress: float, v: float, w: float
) -> None:  # pragma: no cover - compiled
    """Stop after the kernel of the stage at ``place``, handing back its result."""
    state.stopped[0] = place
    state.counts[0], state.counts[1] = a, b
    state.command[0], state.command[1], state.command[2] = progress, v, w


def handed_back(state: ExpressState, rules: ExpressRules) -> tuple[Any, ...] | None:
    """The result :func:`express_steps` handed back (``state.stopped`` a stage's place), as
    that stage's ``take`` takes it: the contacts' counts, the leader's (targets reached,
    progress, v, w), the followers rejoining; None for the watchdog, which has no kernel."""
    place, counts, command = int(state.stopped[0]), state.counts, state.command
    if place == rules.places[CONTACTS]:
        return int(counts[0]), int(counts[1])
    if place == rules.places[LEADER]:
        return int(counts[0]), float(command[0]), float(command[1]), float(command[2])
    if place == rules.places[REJOIN]:
        return (int(counts[0]),)
    return None


@inner_kernel
def _leader_command(commands: Commands, v: float, w: float) -> None:  # pragma: no cover
    """The leader stage's command written (row 0), as :meth:`LeaderStage.take` writes it."""
    commands.v[0] = commands.requested_v[0] = v
    commands.w[0] = commands.requested_w[0] = w
    commands.gears_chosen[0] = False


@inner_kernel
def _followers_requested(commands: Commands, chosen: bool) -> None:  # pragma: no cover
    """The controller stage's Python after the controller: the followers' commands kept as
    requested, their gears ``chosen`` by it (the fuzzy controller's) or not (the l-psi law's)."""
    for i in range(1, commands.v.shape[0]):
        commands.requested_v[i] = commands.v[i]
        commands.requested_w[i] = commands.w[i]
        commands.gears_chosen[i] = chosen


class ExpressFuzzy(NamedTuple):
    """The fuzzy controller's step (:class:`~shoal.controllers.fuzzy.FuzzyStep`, the
    convergent reading) as the express run takes it: its two kernels' leading arguments, the
    memory the controller stage keeps from step to step (copied in and out at each call,
    :meth:`~shoal.sim.Simulation._express`), a work array for the next one, and ``dt``."""

    errors: tuple[Any, ...]
    gears: tuple[Any, ...]
    memory: FloatArray
    remembered: FloatArray
    dt: float


@inner_kernel
def _fuzzy_step(fuzzy: ExpressFuzzy) -> None:  # pragma: no cover - compiled
    """The fuzzy controller's step as :meth:`FuzzyStep.__call__` takes it: its slot errors
    and aim angles, then its gears, remembering into ``remembered`` what then becomes the
    memory (the stage keeps the array the call returns, the same values)."""
    _slot_errors(*fuzzy.errors)
    _fuzzy_gears(*fuzzy.gears, fuzzy.memory, fuzzy.dt, fuzzy.remembered)  # type: ignore[call-arg]
    fuzzy.memory[:] = fuzzy.remembered


@numba.njit(cache=True)
def express_steps(
    arguments: ExpressArguments,
    following: tuple[Any, ...] | None,
    law: tuple[Any, ...] | None,
    fuzzy: ExpressFuzzy | None,
    rejoining: tuple[Any, ...] | None,
    rules: ExpressRules,
    state: ExpressState,
) -> None:  # pragma: no cover - compiled
    """Steps from ``state.k`` as the built-in stages take them (see the module), until one
    needs a stage's Python (``state.stopped``: that stage's index, its kernel's result in
    ``state``) or a step ends on the record's last row or with progress to report
    (``BETWEEN_STEPS``). ``following``: the slots' arguments, None for a leader alone; then
    the followers' controller, either the l-psi law's arguments (``law``) or the fuzzy
    controller's (``fuzzy``), the other None; ``rejoining``: :func:`find_lost`'s, None without
    rejoining (numba compiles a kernel of its own for each None, without the branch); a
    follower rejoining hands the step back to the stage, which steers it."""
    a, places = arguments, rules.places
    while True:
        k = state.k[0]
        now = a.times[k]
        hits, pairs = contacts(*a.contacts)
        if hits or pairs:
            return _hand_back(state, places[CONTACTS], hits, pairs, 0.0, 0.0, 0.0)
        reached, progress, v, w = lead(*a.lead, state.next_target[0], state.progress[0])  # type: ignore[call-arg]
        if reached != state.next_target[0] or v < 0.0:
            return _hand_back(state, places[LEADER], reached, 0, progress, v, w)
        state.progress[0] = progress
        _leader_command(a.commands, v, w)
        if following is not None:
            formation_step(*following, progress, k == 0)  # type: ignore[call-arg]
            if law is not None:
                _lpsi(*law)
            if fuzzy is not None:
                _fuzzy_step(fuzzy)
            _followers_requested(a.commands, fuzzy is not None)
            if rejoining is not None:  # a follower rejoining: the stage steers it
                count = find_lost(*rejoining, a.slot_progress[0])  # type: ignore[call-arg]
                if count:
                    return _hand_back(state, places[REJOIN], count, 0, 0.0, 0.0, 0.0)
        moved, short = barrier(*a.barrier)
        state.moved[0] += moved
        state.stopped_commands[0] += short
        to_gears(*a.gears)
        state.replaced[0] += guard(*a.guard)
        advance(*a.advance)
        if progress >= state.best[0] + rules.body_length:  # the watchdog
            state.best[0], state.since[0] = progress, now
        elif rules.stall_time > 0.0 and now - state.since[0] >= rules.stall_time:
            return _hand_back(state, places[WATCHDOG], 0, 0, 0.0, 0.0, 0.0)
        keep_step(*a.keep, k)  # type: ignore[call-arg]
        state.k[0] = k + 1
        if k + 1 == rules.n_steps or progress / rules.length - rules.reported >= REPORT_EVERY:
            state.stopped[0] = BETWEEN_STEPS
            return


class ExpressPlan(NamedTuple):
    """:func:`express_steps`'s arguments for one run (its rules' ``length`` and ``reported``
    set at each call where progress is reported)."""

    arguments: ExpressArguments
    following: tuple[Any, ...] | None
    law: tuple[Any, ...] | None
    fuzzy: ExpressFuzzy | None
    rejoining: tuple[Any, ...] | None
    rules: ExpressRules


#: The built-in stages the express run takes, in order (rejoining only with ``rejoin``)
EXPRESS_STAGES = (
    ContactStage,
    LeaderStage,
    SlotStage,
    ControllerStage,
    RejoinStage,
    GivenCommands,
    BarrierStage,
    GearStage,
    GuardStage,
    MotionStage,
    WatchdogStage,
)


def express_plan(stages: list[Any], setup: Setup, step: Step, record: Any) -> ExpressPlan | None:
    """The express run's arguments and rules for a run of ``stages`` on ``step`` (its
    working arrays) and ``record``, or None where the step is not the one it takes (see the
    module)."""
    kinds = tuple(type(stage) for stage in stages)
    wanted = tuple(
        kind
        for kind in EXPRESS_STAGES
        if kind is not RejoinStage or setup.scenario.simulation.rejoin
    )
    if kinds != wanted or setup.current is not None or not setup.safety:
        return None
    by_kind = {type(stage): stage for stage in stages}
    leader, control = by_kind[LeaderStage], by_kind[ControllerStage]
    if leader.ease_off > 0.0 or control.checks_commands:
        return None
    slots, rejoin_stage = by_kind[SlotStage], by_kind.get(RejoinStage)
    following = law = fuzzy = rejoining = None
    if setup.formation.followers:
        run = control.prepared(step).run
        if isinstance(run, LPsiStep):
            law = run.law_arguments()
        elif isinstance(run, FuzzyStep) and run.controller.reading == "convergent":
            fuzzy = _fuzzy_arguments(run, setup.dt)
        else:
            return None
        following = slots.kernel_arguments(step)
        if rejoin_stage is not None:
            rejoining = rejoin_stage.kernel_arguments(step)
    arguments = ExpressArguments(
        contacts=by_kind[ContactStage].kernel_arguments(step),
        lead=leader.kernel_arguments(step),
        barrier=by_kind[BarrierStage].kernel_arguments(step),
        gears=by_kind[GearStage].kernel_arguments(step),
        guard=by_kind[GuardStage].kernel_arguments(step),
        advance=MotionStage.kernel_arguments(step),
        keep=(record, step.now, step.next, step.commands, step.slots),
        commands=step.commands,
        slot_progress=slots.memory.progress,
        times=record.times,
    )
    places = [kinds.index(kind) for kind in (ContactStage, LeaderStage)]
    places += [kinds.index(RejoinStage) if rejoin_stage is not None else -1]
    places += [kinds.index(WatchdogStage)]
    rules = ExpressRules(
        n_steps=setup.n_steps,
        places=np.array(places, dtype=np.int64),
        body_length=setup.fish.length,
        stall_time=by_kind[WatchdogStage].limit,
        length=1.0,
        reported=np.inf,
    )
    return ExpressPlan(arguments, following, law, fuzzy, rejoining, rules)


def _fuzzy_arguments(run: FuzzyStep, dt: float) -> ExpressFuzzy:
    """The prepared fuzzy controller ``run``'s step as :func:`express_steps` takes it (its
    memory still to be copied in)."""
    m = len(run.found.errors)
    errors, gears = run.slot_error_arguments(), run.gear_arguments()
    return ExpressFuzzy(errors, gears, np.empty((m, 4)), np.empty((m, 4)), float(dt))
