"""The paper's fuzzy formation controller: two parallel Mamdani systems (paper 4.2, Fig. 4-9).

*Speed*: the distance error e_L and its rate give the speed gear V (1..15); *direction*: the
bearing error e_psi and its rate give the direction gear P (-7..7, negative = left). Rule tables
as printed (Tables 1-2); rows are indexed by the error, columns by its rate, both NB..PB.

Membership functions, read from the tick labels of Fig. 4-9 (every input: a left shoulder, three
triangles, a right shoulder, each peak at a tick, each foot at the neighbouring ticks)::

    e_L    [cm]     NB (-30 -30 -20 -10)  NS (-20 -10 0)  ZE (-10 0 10)  PS (0 10 20)
                    PB (10 20 30 30)
    de_L   [cm/s]   NB (-6 -6 -4 -2)  NS (-4 -2 0)  ZE (-2 0 2)  PS (0 2 4)  PB (2 4 6 6)
    e_psi  [deg]    NB (-60 -60 -15 -5)  NS (-15 -5 0)  ZE (-5 0 5)  PS (0 5 15)
                    PB (5 15 60 60)
    de_psi [deg/s]  NB (-15 -15 -10 -5)  NS (-10 -5 0)  ZE (-5 0 5)  PS (0 5 10)
                    PB (5 10 15 15)
    V      [gear]   VS (1 1 4.5)  LS (1 4.5 8)  ME (4.5 8 11.5)  LF (8 11.5 15)  VF (11.5 15 15)
    P      [gear]   LB (-7 -7 -4 -2)  LS (-4 -2 0)  ME (-2 0 2)  RS (0 2 4)  RB (2 4 7 7)

Units: distances in cm and angles in degrees, as the paper's (its speeds are in cm/s); the rates
are per second. shoal converts at this boundary from the world's unit and radians.

Signs, which the paper leaves unclear: Table 1 makes the fish faster as the error grows, so the
error must grow when the follower lags; Table 2 turns the fish right as the error grows. shoal's
reading (``"convergent"``, the default) takes both from the slot S (the point at l_d, psi_d from
the reference fish) and the follower's controlled point P_f:

* e_L = (S - P_f) . h_S, the slot error along the direction h_S the slot moves in (the
  reference's heading on a straight course; the leader's trail where the formation bends
  along it): positive when the slot is ahead. For a follower straight behind, this is l - l_d.
* e_psi = minus the angle, from the follower's heading, of the aim point A = S + l_d h_S (one
  slot distance ahead of the slot): positive when the follower must turn right. For a follower
  straight behind with the leader's heading, this is psi_d - psi to first order; unlike the
  bare bearing, it also tells a follower whose heading is off which way to turn.
* A lagging follower's e_L (> 0) is multiplied by cos(e_psi): it speeds up only as far as it
  faces its aim, and one facing away from it slows down to turn (unchanged within a few
  degrees; without it, a follower that had overshot its slot at a hairpin, its slot swinging
  round behind it, raced away at top gear).
* The rate of e_psi is its change wrapped to (-180, 180] degrees: an aim passing behind the
  fish is a small change, not a whole turn's.

Speed feed-forward (``[controller] feedforward``, default on; not in the paper): the rules
centre on ME, gear 8, the leader's cruise, so a slot running faster (the outer slots of a wide
school in a turn, up to the top speed) or slower (the inner ones, a column's slot at a hairpin,
standing still) than that was held only by a standing error, the rules needing e_L >= 20 cm for
top gear. The speed gear is moved by the slot's own speed in gears less 8 (its speed along h_S
since the step before, read between the gears' speeds), down to 0, a stop. Measured: the paper
run's slot error 1.84 -> 0.47 dm, 10-fish wedges in open water 1.2 -> 0.5 L (see
docs/benchmarks.md). Off, the gears are the rules' alone, 1..15, as the paper's.

The literal reading (``"literal"``: e_L = l_d - l, e_psi = psi_d - psi) drives a lagging
follower slower and falls apart; a test shows both.

The maximum-membership defuzzification of the paper jumps: a tiny change of input can move the
gear by two; centroid is offered beside it.

Semantics: both systems run on shoal's compiled :class:`~shoal.fuzzy.MamdaniSystem` (101 output
samples, min / max inference, piecewise-linear defuzzification, as scikit-fuzzy). For the
paper's mean of maxima this is exactly MATLAB's ``defuzz`` (tested on random inputs); for
centroid and bisector MATLAB's discrete sums differ by up to 0.07 and 0.3 gear (the speed
system; a :class:`~shoal.fuzzy.FisSystem` made by ``FisSystem.from_mamdani(system)`` evaluates
MATLAB's way).
"""

from __future__ import annotations

import dataclasses
import functools
import math
from dataclasses import dataclass
from typing import Any, ClassVar, Literal, NamedTuple, cast

import numba
import numpy as np

from ..compiling import BoundKernel, FastKernel, inner_kernel
from ..config import ControllerSettings
from ..errors import ScenarioError
from ..fish import FishParams, wrap, wrap_angle
from ..fuzzy import FuzzyVariable, MamdaniSystem, MembershipFunction, Rule
from ..fuzzy.inference import infer_range
from . import (
    Command,
    CommandRows,
    FloatArray,
    IntArray,
    Observation,
    relative_state,
    require_float_arrays,
)

__all__ = [
    "FuzzyFormationController",
    "FuzzyStep",
    "create_fuzzy_controller",
    "paper_direction_system",
    "paper_speed_system",
]


SPEED_RULES = """
VS VS LS LS LS
VS VS LS ME ME
VS LS ME LF VF
ME ME LF VF VF
LF LF LF VF VF
"""
DIRECTION_RULES = """
LB LB LB LS LS
LB LB LS ME ME
LS LS ME RS RS
ME ME RS RB RB
RS RS RB RB RB
"""

Reading = Literal["convergent", "literal"]


def _ticked_input(name: str, ticks: tuple[float, ...]) -> FuzzyVariable:
    """Five sets on seven ticks t0..t6: shoulder (t0 t0 t1 t2), triangles, shoulder."""
    t = ticks
    sets = (
        MembershipFunction("NB", "trapmf", (t[0], t[0], t[1], t[2])),
        MembershipFunction("NS", "trimf", (t[1], t[2], t[3])),
        MembershipFunction("ZE", "trimf", (t[2], t[3], t[4])),
        MembershipFunction("PS", "trimf", (t[3], t[4], t[5])),
        MembershipFunction("PB", "trapmf", (t[4], t[5], t[6], t[6])),
    )
    return FuzzyVariable(name, (t[0], t[6]), sets)


def _rules(table: str, output_sets: tuple[str, ...]) -> tuple[Rule, ...]:
    rows = [line.split() for line in table.strip().splitlines()]
    return tuple(
        Rule((i, j), output_sets.index(name))
        for i, row in enumerate(rows)
        for j, name in enumerate(row)
    )


def _paper_system(
    name: str,
    inputs: tuple[tuple[str, tuple[float, ...]], tuple[str, tuple[float, ...]]],
    output: FuzzyVariable,
    table: str,
    defuzzification: str,
    resolution: int,
) -> MamdaniSystem:
    """One of the paper's two controllers: two ticked inputs, five output sets, 25 rules."""
    return MamdaniSystem(
        name=name,
        inputs=tuple(_ticked_input(label, ticks) for label, ticks in inputs),
        output=output,
        rules=_rules(table, tuple(mf.name for mf in output.sets)),
        defuzzification=defuzzification,  # type: ignore[arg-type]
        resolution=resolution,
    )


def paper_speed_system(defuzzification: str = "mom", resolution: int = 101) -> MamdaniSystem:
    """The speed controller: (e_L [cm], de_L [cm/s]) -> speed gear V in [1, 15] (Table 1)."""
    output = FuzzyVariable(
        "V",
        (1.0, 15.0),
        (
            MembershipFunction("VS", "trimf", (1.0, 1.0, 4.5)),
            MembershipFunction("LS", "trimf", (1.0, 4.5, 8.0)),
            MembershipFunction("ME", "trimf", (4.5, 8.0, 11.5)),
            MembershipFunction("LF", "trimf", (8.0, 11.5, 15.0)),
            MembershipFunction("VF", "trimf", (11.5, 15.0, 15.0)),
        ),
    )
    inputs = (("eL", (-30, -20, -10, 0, 10, 20, 30)), ("deL", (-6, -4, -2, 0, 2, 4, 6)))
    return _paper_system("speed", inputs, output, SPEED_RULES, defuzzification, resolution)


def paper_direction_system(defuzzification: str = "mom", resolution: int = 101) -> MamdaniSystem:
    """The direction controller: (e_psi [deg], de_psi [deg/s]) -> direction gear P in [-7, 7]
    (Table 2; negative = left)."""
    output = FuzzyVariable(
        "P",
        (-7.0, 7.0),
        (
            MembershipFunction("LB", "trapmf", (-7.0, -7.0, -4.0, -2.0)),
            MembershipFunction("LS", "trimf", (-4.0, -2.0, 0.0)),
            MembershipFunction("ME", "trimf", (-2.0, 0.0, 2.0)),
            MembershipFunction("RS", "trimf", (0.0, 2.0, 4.0)),
            MembershipFunction("RB", "trapmf", (2.0, 4.0, 7.0, 7.0)),
        ),
    )
    inputs = (("epsi", (-60, -15, -5, 0, 5, 15, 60)), ("depsi", (-15, -10, -5, 0, 5, 10, 15)))
    return _paper_system("direction", inputs, output, DIRECTION_RULES, defuzzification, resolution)


@numba.njit(cache=True)
def _slot_errors(
    pose: FloatArray,
    reference: FloatArray,
    lead: FloatArray,
    bearing: FloatArray,
    heading: FloatArray,
    offset: float,
    centimetres: float,
    errors: FloatArray,
    aim_angle: FloatArray,
    slot: FloatArray,
) -> None:  # pragma: no cover - compiled
    """The convergent reading's e_L [cm] into ``errors[:, 0]``, the slot S into ``slot``
    (m, 2), and the world's angle of the aim point A seen from each follower's controlled
    point into ``aim_angle`` (m,): the slot S at (l_d, psi_d) from the reference, its error
    S - P_f along the slot's way h_S; A = S + l_d h_S (so that a follower in its slot aims
    straight ahead). The angle is libm's ``atan2``, as in every kernel of shoal; numpy's
    ``arctan2`` is the same function but on CPUs with AVX-512, where numpy has SIMD loops of
    its own."""
    for k in range(pose.shape[0]):
        slot_angle = reference[k, 2] + bearing[k]
        slot[k, 0] = reference[k, 0] + lead[k] * math.cos(slot_angle)
        slot[k, 1] = reference[k, 1] + lead[k] * math.sin(slot_angle)
        ex = slot[k, 0] - pose[k, 0]
        ex -= offset * math.cos(pose[k, 2])
        ey = slot[k, 1] - pose[k, 1]
        ey -= offset * math.sin(pose[k, 2])
        cos_h, sin_h = math.cos(heading[k]), math.sin(heading[k])
        errors[k, 0] = (ex * cos_h + ey * sin_h) * centimetres
        aim_angle[k] = math.atan2(ey + lead[k] * sin_h, ex + lead[k] * cos_h)


@numba.njit(cache=True)
def _bearing_errors(
    aim_angle: FloatArray, pose: FloatArray, errors: FloatArray
) -> None:  # pragma: no cover - compiled
    """e_psi [deg] into ``errors[:, 1]``: minus the aim point's angle (``aim_angle``, the
    world's) from each follower's heading, positive when it must turn right; and a lagging
    follower's e_L (> 0) scaled by the cosine of that angle, so that it speeds up only as far
    as it faces its aim (one facing away slows down to turn)."""
    for k in range(pose.shape[0]):
        to_aim = wrap(aim_angle[k] - pose[k, 2])
        errors[k, 1] = -to_aim * (180.0 / math.pi)
        if errors[k, 0] > 0.0:
            errors[k, 0] *= math.cos(to_aim)


@inner_kernel
def _inputs(
    errors: FloatArray,
    slot: FloatArray,
    previous: FloatArray,
    dt: float,
    speed_inputs: FloatArray,
    direction_inputs: FloatArray,
    remembered: FloatArray,
) -> None:  # pragma: no cover - compiled
    """Each system's rows (error, rate): the rate from the ``previous`` errors (NaN: none yet,
    taken as 0); the bearing error's change wrapped to (-180, 180] degrees (an aim passing
    behind the fish turns it by a little, not by a whole turn). Also what the next step
    remembers of this one, (e_L, e_psi, S_x, S_y), into ``remembered`` (m, 4)."""
    for k in range(errors.shape[0]):
        remembered[k, 0], remembered[k, 1] = errors[k, 0], errors[k, 1]
        remembered[k, 2], remembered[k, 3] = slot[k, 0], slot[k, 1]
        for c, rows in ((0, speed_inputs), (1, direction_inputs)):
            rows[k, 0] = errors[k, c]
            before = previous[k, c]
            change = errors[k, c] - before
            if c == 1 and change > 180.0:
                change -= 360.0
            elif c == 1 and change <= -180.0:
                change += 360.0
            rows[k, 1] = 0.0 if math.isnan(before) else change / dt


@inner_kernel
def _slot_speed_gears(
    slot: FloatArray,
    previous: FloatArray,
    heading: FloatArray,
    reference_speed: FloatArray,
    dt: float,
    speed_table: FloatArray,
    shift: FloatArray,
) -> None:  # pragma: no cover - compiled
    """How many speed gears each slot runs above or below the middle gear ME (8) into
    ``shift``: its speed along its way, from where it was the step before (``previous[:, 2:]``;
    NaN: its reference's speed), kept within the gears' speeds and read as a gear between the
    table's entries."""
    top = speed_table[speed_table.shape[0] - 1]
    for k in range(slot.shape[0]):
        if math.isnan(previous[k, 2]):
            speed = reference_speed[k]
        else:
            dx, dy = slot[k, 0] - previous[k, 2], slot[k, 1] - previous[k, 3]
            speed = (dx * math.cos(heading[k]) + dy * math.sin(heading[k])) / dt
        speed = min(max(speed, 0.0), top)
        gear = 0.0
        for g in range(1, speed_table.shape[0]):
            if speed <= speed_table[g]:
                low, high = speed_table[g - 1], speed_table[g]
                gear = g - 1 + (speed - low) / (high - low) if high > low else float(g)
                break
        shift[k] = gear - 8.0


@inner_kernel
def _gears(
    speed_value: FloatArray,
    shift: FloatArray,
    direction_value: FloatArray,
    speed_table: FloatArray,
    turn_table: FloatArray,
    speed_gear: IntArray,
    direction_gear: IntArray,
    speeds: FloatArray,
    turns: FloatArray,
) -> None:  # pragma: no cover - compiled
    """The systems' crisp outputs rounded to gears, the speed's moved by ``shift`` first (the
    feed-forward; 0 without) and kept in 0..15 (the rules' alone give 1..15), the direction's in
    -7..7; and those gears' (v, w)."""
    for k in range(speed_value.shape[0]):
        speed_gear[k] = min(max(int(np.rint(speed_value[k] + shift[k])), 0), 15)
        direction_gear[k] = min(max(int(np.rint(direction_value[k])), -7), 7)
        speeds[k] = speed_table[speed_gear[k]]
        turns[k] = turn_table[direction_gear[k] + 7]


class FuzzyOptions(NamedTuple):
    """What :func:`_fuzzy_gears` needs of the controller besides its two systems: the gears'
    speeds (16,) and yaw rates (15,), whether the speed feed-forward is on, and whether the
    errors are the convergent reading's (their e_psi still to be found from the aim's angle)."""

    speed_table: FloatArray
    turn_table: FloatArray
    feedforward: bool
    convergent: bool


class SlotErrors(NamedTuple):
    """Each follower's errors (m, 2) (for the convergent reading, e_psi still to come), its
    slot S (m, 2) and, for the convergent reading, the world's angle of its aim point (m,)."""

    errors: FloatArray
    slot: FloatArray
    aim_angle: FloatArray


@numba.njit(cache=True)
def _fuzzy_gears(
    speed_system: tuple[Any, ...],
    direction_system: tuple[Any, ...],
    options: FuzzyOptions,
    found: SlotErrors,
    pose: FloatArray,
    heading: FloatArray,
    reference_speed: FloatArray,
    rows: CommandRows,
    previous: FloatArray,
    dt: float,
    remembered: FloatArray,
) -> None:  # pragma: no cover - compiled
    """The controller's step after the slot errors, in one call: e_psi (the convergent
    reading, :func:`_bearing_errors`), each system's (error, rate) rows (:func:`_inputs`), the
    two Mamdani systems (:func:`~shoal.fuzzy.inference.infer_range`, their tables as
    :meth:`~shoal.fuzzy.MamdaniSystem.tables`), the feed-forward's shift
    (:func:`_slot_speed_gears`) and the gears and their (v, w) into ``rows``
    (:func:`_gears`); what the next step remembers into ``remembered`` (m, 4), not
    ``previous``."""
    errors, slot = found.errors, found.slot
    m = errors.shape[0]
    if options.convergent:
        _bearing_errors(found.aim_angle, pose, errors)
    speed_inputs, direction_inputs = np.empty((m, 2)), np.empty((m, 2))
    _inputs(errors, slot, previous, dt, speed_inputs, direction_inputs, remembered)
    speed_value, direction_value = np.empty(m), np.empty(m)
    infer_range(speed_inputs, speed_system, speed_value, 0, m)
    infer_range(direction_inputs, direction_system, direction_value, 0, m)
    shift = np.zeros(m)
    if options.feedforward:
        _slot_speed_gears(slot, previous, heading, reference_speed, dt, options.speed_table, shift)
    _gears(speed_value, shift, direction_value, options.speed_table, options.turn_table,
           rows.speed_gear, rows.direction_gear, rows.speed, rows.turn_rate)  # fmt: skip


# a controller's one-off calls (its __call__, errors): each argument a contiguous float array or
# a float, of one set of types; a prepared step binds its own instead (the gears' kernel is
# called through numba's dispatcher: a system's tables are typed by its defuzzification)
_SLOT_ERRORS = FastKernel(_slot_errors)
_BEARING_ERRORS = FastKernel(_bearing_errors)


@dataclass(frozen=True)
class FuzzyFormationController:
    """The two fuzzy systems driving the followers' gears.

    ``memory`` holds each follower's previous (e_L, e_psi, S_x, S_y), NaN before the first step
    (the rates are then taken as 0, the slot's speed as its reference's).
    """

    speed_system: MamdaniSystem
    direction_system: MamdaniSystem
    fish: FishParams
    centimetres_per_unit: float
    reading: Reading = "convergent"
    feedforward: bool = True
    #: It chooses the followers' gears (see :class:`~shoal.controllers.Controller`).
    chooses_gears: ClassVar[bool] = True

    def initial_memory(self, followers: int) -> FloatArray:
        return np.full((followers, 4), np.nan)

    @functools.cached_property
    def options(self) -> FuzzyOptions:
        """The gears' tables and the switches, as the compiled step takes them."""
        return FuzzyOptions(
            np.asarray(self.fish.speed_gears, dtype=float),
            np.asarray(self.fish.turn_gears, dtype=float),
            self.feedforward,
            self.reading == "convergent",
        )

    def errors(self, observation: Observation) -> FloatArray:
        """(e_L [cm], e_psi [deg]) of each follower under this controller's reading."""
        rows = _empty_rows(len(observation.pose))
        step = FuzzyStep(self, _as_floats(observation), rows, once=True)
        step.find_errors()
        found = step.found
        if self.reading == "convergent":
            _BEARING_ERRORS(found.aim_angle, step.observation.pose, found.errors)
        return found.errors

    def prepare(self, observation: Observation, rows: CommandRows) -> FuzzyStep:
        """This controller prepared for ``observation``, writing into ``rows`` (see
        :class:`~shoal.controllers.Controller`)."""
        return FuzzyStep(self, observation, rows)

    def __call__(
        self, observation: Observation, memory: FloatArray, dt: float
    ) -> tuple[Command, FloatArray]:
        rows = _empty_rows(len(observation.pose))
        memory = FuzzyStep(self, _as_floats(observation), rows, once=True)(memory, dt)
        return Command(*rows), memory


class FuzzyStep:
    """A :class:`FuzzyFormationController` prepared for one observation and the rows it
    writes: its work space made and its kernels bound once; each call is a step (see
    :class:`~shoal.controllers.Controller`).

    Two compiled calls a step: the slot errors and aim angles (:func:`_slot_errors`) and the
    rest (:func:`_fuzzy_gears`). ``once``: for a single step (the controller's
    own call), whose kernels are called as they are rather than bound (binding costs more than
    a step).
    """

    def __init__(
        self,
        controller: FuzzyFormationController,
        observation: Observation,
        rows: CommandRows,
        once: bool = False,
    ) -> None:
        m = len(observation.pose)
        if not once:  # (the controller's own call makes its arrays as the kernels take them)
            require_float_arrays(observation, "fuzzy controller")
            rows.check(m, "fuzzy controller")
        self.controller, self.observation, self.rows = controller, observation, rows
        self.found = SlotErrors(np.empty((m, 2)), np.empty((m, 2)), np.empty(m))
        self._once = once
        self._slot_errors = BoundKernel(_slot_errors, FuzzyStep.slot_error_arguments)
        self._gears = BoundKernel(_fuzzy_gears, FuzzyStep.gear_arguments)

    def slot_error_arguments(self) -> tuple[object, ...]:
        """What :func:`_slot_errors` takes: the observation, the fish's control offset, the
        units, and the arrays it writes."""
        o, c = self.observation, self.controller
        offset, centimetres = float(c.fish.control_offset), float(c.centimetres_per_unit)
        return (o.pose, o.reference_pose, o.desired_distance, o.desired_bearing,
                o.desired_heading, offset, centimetres, self.found.errors,
                self.found.aim_angle, self.found.slot)  # fmt: skip

    def gear_arguments(self) -> tuple[object, ...]:
        """The leading arguments of :func:`_fuzzy_gears` (the memory, ``dt`` and what it
        remembers follow): the systems' tables, the options, the errors, the rows."""
        o, c = self.observation, self.controller
        return (c.speed_system.tables(), c.direction_system.tables(), c.options, self.found,
                o.pose, o.desired_heading, o.reference_speed, self.rows)  # fmt: skip

    def find_errors(self) -> None:
        """The errors, slots and aim angles of the observation as it is now, into
        :attr:`found` (e_psi, for the convergent reading, still to come)."""
        if self.controller.reading == "literal":
            errors, slot = _literal_errors(self.controller, self.observation)
            self.found.errors[:], self.found.slot[:] = errors, slot
            return
        if self._once:
            _SLOT_ERRORS(*self.slot_error_arguments())
        else:
            self._slot_errors(self)

    def __call__(self, memory: FloatArray, dt: float) -> FloatArray:
        """One step: the followers' gears and (v, w) into the rows; returns the new memory
        (``memory`` itself is left as it is)."""
        m = len(self.found.errors)
        previous = np.ascontiguousarray(memory, dtype=float)
        if previous.shape != (m, 4):
            raise ScenarioError(
                f"fuzzy controller: memory must have shape ({m}, 4), a row per follower, got "
                f"{previous.shape}"
            )
        remembered = np.empty((m, 4))
        self.find_errors()
        if self._once:
            cast(Any, _fuzzy_gears)(*self.gear_arguments(), previous, float(dt), remembered)
        else:
            self._gears(self, previous, float(dt), remembered)
        return remembered


def _literal_errors(
    controller: FuzzyFormationController, observation: Observation
) -> tuple[FloatArray, FloatArray]:
    """The literal reading's (e_L [cm], e_psi [deg]) = (l_d - l, psi_d - psi), and each
    follower's slot."""
    distance, bearing, _ = relative_state(
        observation.pose, observation.reference_pose, controller.fish.control_offset
    )
    e_distance = observation.desired_distance - distance
    e_bearing = wrap_angle(observation.desired_bearing - bearing)
    errors = np.stack([e_distance * controller.centimetres_per_unit, np.degrees(e_bearing)], axis=1)
    return errors, _slot_points(observation)


def _as_floats(observation: Observation) -> Observation:
    """``observation`` with every array C-contiguous float64 (itself when they all are)."""
    given = tuple(getattr(observation, name) for name in _OBSERVATION_FIELDS)
    converted = tuple(np.ascontiguousarray(v, dtype=float) for v in given)
    if all(a is b for a, b in zip(converted, given, strict=True)):
        return observation
    return Observation(*converted)


_OBSERVATION_FIELDS = tuple(field.name for field in dataclasses.fields(Observation))


def _empty_rows(m: int) -> CommandRows:
    """Fresh rows for ``m`` followers' commands."""
    return CommandRows(np.empty(m), np.empty(m), np.empty(m, np.int64), np.empty(m, np.int64))


def _slot_points(observation: Observation) -> FloatArray:
    """Each follower's slot S, at (l_d, psi_d) from its reference, (m, 2)."""
    reference = observation.reference_pose
    angle = reference[:, 2] + observation.desired_bearing
    lead = observation.desired_distance
    return np.column_stack(
        [reference[:, 0] + lead * np.cos(angle), reference[:, 1] + lead * np.sin(angle)]
    )


def create_fuzzy_controller(
    settings: ControllerSettings, fish: FishParams, metres_per_unit: float
) -> FuzzyFormationController:
    """Build the paper's fuzzy controller of ``settings`` for ``fish``."""
    return FuzzyFormationController(
        speed_system=paper_speed_system(settings.defuzzification, settings.resolution),
        direction_system=paper_direction_system(settings.defuzzification, settings.resolution),
        fish=fish,
        centimetres_per_unit=100.0 * metres_per_unit,
        feedforward=settings.feedforward,
    )
