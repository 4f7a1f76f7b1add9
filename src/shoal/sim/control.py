"""The followers' commands: the formation controller's, then any the user gives for the step."""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

import numpy as np

from ..controllers import CONTROLLERS, Command, CommandRows, Controller, Observation
from ..errors import ScenarioError, ShoalError
from .state import Setup, Step

__all__ = ["ControllerStage", "GivenCommands", "check_command", "check_commands"]


class ControllerStage:
    """Stage: every follower's command from the formation controller (rows 1..m), which sees
    its slot as :class:`~shoal.controllers.Observation`; the controller's ``memory`` is kept
    here from step to step, so that the controller itself stays a pure function.

    The observation is built once a run (its arrays are the step's, which change in place). A
    controller with ``prepare`` (:class:`~shoal.controllers.Controller`) is prepared for it
    once a run too, and writes its commands straight into the step's; any other returns a
    :class:`~shoal.controllers.Command`, copied in."""

    name = "controller"

    def __init__(self, setup: Setup, controller: Controller | None = None) -> None:
        scenario = setup.scenario
        self.setup = setup
        self.controller: Controller = controller or CONTROLLERS[scenario.controller.kind](
            scenario.controller, setup.fish, scenario.world.metres_per_unit
        )
        #: a controller of the user's: its commands are checked (and no express run)
        self.checks_commands = controller is not None
        self.reset(setup)

    def reset(self, setup: Setup) -> None:
        self.memory = self.controller.initial_memory(setup.formation.followers)
        self._seen: tuple[Step, _Prepared] | None = None

    @staticmethod
    def observation(step: Step) -> Observation:
        """What the followers know at ``step`` (its slots already found)."""
        slots = step.slots
        return Observation(
            pose=step.now.pose[1:],
            reference_pose=slots.reference,
            reference_speed=slots.reference_speed,
            reference_turn_rate=slots.reference_turn,
            desired_distance=slots.desired_distance,
            desired_bearing=slots.desired_bearing,
            desired_heading=slots.slot_heading,
        )

    def prepared(self, step: Step) -> _Prepared:
        """The observation, the followers' rows of ``step``'s commands and, for a controller
        that can be prepared, its prepared step: made once a step object (a run)."""
        if self._seen is None or self._seen[0] is not step:
            c = step.commands
            rows = _FollowerRows(
                *(c.v[1:], c.w[1:], c.speed_gear[1:], c.direction_gear[1:]),
                *(c.requested_v[1:], c.requested_w[1:], c.gears_chosen[1:]),
            )
            observation = self.observation(step)
            prepare = getattr(self.controller, "prepare", None)
            written = CommandRows(rows.v, rows.w, rows.speed_gear, rows.direction_gear)
            run = prepare(observation, written) if prepare is not None else None
            self._seen = (step, _Prepared(observation, rows, run))
        return self._seen[1]

    def __call__(self, step: Step) -> None:
        if not self.setup.formation.followers:
            return
        observation, rows, run = self.prepared(step)
        if run is not None:
            memory = run(self.memory, self.setup.dt)
            chosen = bool(getattr(self.controller, "chooses_gears", False))
            if self.checks_commands:
                gears = (rows.speed_gear, rows.direction_gear) if chosen else (None, None)
                check_command(Command(rows.v, rows.w, *gears), len(rows.v))
        else:
            returned = self.controller(observation, self.memory, self.setup.dt)
            if not (isinstance(returned, tuple) and len(returned) == 2):
                raise ShoalError(
                    "controller: expected (Command, memory) from the controller's call, got "
                    f"{type(returned).__name__}"
                )
            command, memory = returned
            if self.checks_commands:
                check_command(command, len(rows.v))
            chosen = _copied(command, rows)
        self.memory = memory
        np.copyto(rows.requested_v, rows.v)
        np.copyto(rows.requested_w, rows.w)
        rows.gears_chosen.fill(chosen)


class _FollowerRows(NamedTuple):
    """The followers' rows (1..m) of a step's :class:`~shoal.sim.state.Commands`."""

    v: np.ndarray
    w: np.ndarray
    speed_gear: np.ndarray
    direction_gear: np.ndarray
    requested_v: np.ndarray
    requested_w: np.ndarray
    gears_chosen: np.ndarray


class _Prepared(NamedTuple):
    """What the stage makes once a run: the observation, the rows, the prepared controller."""

    observation: Observation
    rows: _FollowerRows
    run: Callable[[np.ndarray, float], np.ndarray] | None


def _copied(command: Command, rows: _FollowerRows) -> bool:
    """``command`` copied into the followers' ``rows``; whether it chose gears."""
    rows.v[:], rows.w[:] = command.speed, command.turn_rate
    if command.speed_gear is None or command.direction_gear is None:
        return False
    rows.speed_gear[:], rows.direction_gear[:] = command.speed_gear, command.direction_gear
    return True


def check_command(command: object, m: int) -> None:
    """Refuse a command for ``m`` followers, from a controller of the user's, that the step
    could not carry out: not a :class:`~shoal.controllers.Command`, not ``m`` values a field,
    (v, w) not finite, or gears (where it chose them) that are not whole numbers within
    0..15 and -7..7 (the stages index the gear tables by them). Raises a one-line
    :class:`~shoal.errors.ShoalError` naming the field and the follower (fish k + 1 for row
    k)."""
    if not isinstance(command, Command):
        raise ShoalError(f"controller: expected a Command, got {type(command).__name__}")
    fields: dict[str, object] = {"speed": command.speed, "turn_rate": command.turn_rate}
    if command.speed_gear is not None and command.direction_gear is not None:
        fields |= {"speed_gear": command.speed_gear, "direction_gear": command.direction_gear}
    for name, values in fields.items():
        try:
            array = np.asarray(values, dtype=float)
        except (TypeError, ValueError):
            raise ShoalError(f"controller: {name}: expected numbers, got {values!r}") from None
        if array.shape != (m,):
            raise ShoalError(
                f"controller: {name}: expected {m} values, one per follower, got shape "
                f"{array.shape}"
            )
        low, high = _GEAR_RANGES.get(name, (-np.inf, np.inf))
        wrong = ~np.isfinite(array) | (array < low) | (array > high)
        if name in _GEAR_RANGES:
            wrong |= array != np.round(array)
        for k in np.flatnonzero(wrong)[:1]:
            allowed = f"a whole number {low:g}..{high:g}" if name in _GEAR_RANGES else "finite"
            raise ShoalError(
                f"controller: {name} of follower {k + 1} (row {k}) is {float(array[k])!r}: it "
                f"must be {allowed}"
            )


#: What a gear may be (the gear tables' rows), a controller's or one given for a step
_GEAR_RANGES = {"speed_gear": (0.0, 15.0), "direction_gear": (-7.0, 7.0)}


def _is_gear(value: float, name: str) -> bool:
    """Whether ``value`` is a whole number within ``_GEAR_RANGES[name]``."""
    low, high = _GEAR_RANGES[name]
    return value == round(value) and low <= value <= high


def check_commands(given: object, n_fish: int, gear_drive: bool) -> dict[int, tuple[float, float]]:
    """``given`` as {fish: (a, b)}, checked: fish 0..n-1; gears 0..15 and -7..7 for a
    gear-driven fish, finite (v, w) otherwise. Raises :class:`~shoal.errors.ScenarioError`
    naming the fish and the value."""
    if not isinstance(given, dict):
        raise ScenarioError(f"commands: expected a dict fish -> (a, b), got {type(given).__name__}")
    checked: dict[int, tuple[float, float]] = {}
    for fish, pair in given.items():
        if (
            isinstance(fish, bool)
            or not isinstance(fish, int | np.integer)
            or not (0 <= fish < n_fish)
        ):
            raise ScenarioError(f"commands: fish {fish!r} is not one of 0..{n_fish - 1}")
        try:
            a, b = (float(x) for x in pair)
        except (TypeError, ValueError):
            raise ScenarioError(f"commands[{fish}]: expected two numbers, got {pair!r}") from None
        if not (np.isfinite(a) and np.isfinite(b)):
            raise ScenarioError(f"commands[{fish}]: {pair!r} is not finite")
        if gear_drive and not (_is_gear(a, "speed_gear") and _is_gear(b, "direction_gear")):
            raise ScenarioError(
                f"commands[{fish}]: a gear-driven fish takes (speed gear 0..15, direction gear"
                f" -7..7), got {pair!r}"
            )
        checked[int(fish)] = (a, b)
    return checked


class GivenCommands:
    """Stage: the commands given for this step through :meth:`~shoal.sim.Simulation.step`
    replace the leader's or the controller's for those fish (the safety stages still apply):
    gears for a gear-driven fish, (v, w) for a continuously driven one."""

    name = "given"

    def __init__(self, setup: Setup) -> None:
        self.setup = setup

    def __call__(self, step: Step) -> None:
        if not step.given:
            return
        model, commands = self.setup.model, step.commands
        for fish, (a, b) in step.given.items():
            if model.gear_drive:  # the gears as given; (v, w) theirs
                commands.speed_gear[fish], commands.direction_gear[fish] = int(a), int(b)
                v, w = model.speed_table[int(a)], model.turn_table[int(b) + 7]
            else:  # (v, w) as given; the gears rounded from them later
                v, w = a, b
            commands.gears_chosen[fish] = model.gear_drive
            commands.v[fish] = commands.requested_v[fish] = v
            commands.w[fish] = commands.requested_w[fish] = w
