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

import functools
from dataclasses import dataclass
from typing import Literal

import numpy as np

from ..config import ControllerSettings
from ..fish import FishParams, wrap_angle
from ..fuzzy import FuzzyVariable, MamdaniSystem, MembershipFunction, Rule
from . import Command, FloatArray, Observation, relative_state

__all__ = [
    "FuzzyFormationController",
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


@dataclass(frozen=True)
class FuzzyFormationController:
    """The two fuzzy systems driving the followers' gears.

    ``memory`` holds each follower's previous (e_L, e_psi), NaN before the first step (the rates
    are then taken as 0).
    """

    speed_system: MamdaniSystem
    direction_system: MamdaniSystem
    fish: FishParams
    centimetres_per_unit: float
    reading: Reading = "convergent"

    def initial_memory(self, followers: int) -> FloatArray:
        return np.full((followers, 2), np.nan)

    @functools.cached_property
    def _speed_table(self) -> FloatArray:
        """The speed of each speed gear, as an array."""
        return np.asarray(self.fish.speed_gears, dtype=float)

    @functools.cached_property
    def _turn_table(self) -> FloatArray:
        """The yaw rate of each direction gear -7..7, as an array."""
        return np.asarray(self.fish.turn_gears, dtype=float)

    def errors(self, observation: Observation) -> FloatArray:
        """(e_L [cm], e_psi [deg]) of each follower under this controller's reading."""
        offset = self.fish.control_offset
        if self.reading == "literal":
            distance, bearing, _ = relative_state(
                observation.pose, observation.reference_pose, offset
            )
            e_distance = observation.desired_distance - distance
            e_bearing = wrap_angle(observation.desired_bearing - bearing)
        else:
            reference = observation.reference_pose
            slot_angle = reference[:, 2] + observation.desired_bearing
            pose = observation.pose
            lead = observation.desired_distance
            heading = observation.desired_heading
            # the slot error, and an aim point one slot distance ahead of the slot along the
            # way the slot moves (so that a follower in its slot aims straight ahead)
            ex = (
                reference[:, 0]
                + lead * np.cos(slot_angle)
                - pose[:, 0]
                - offset * np.cos(pose[:, 2])
            )
            ey = (
                reference[:, 1]
                + lead * np.sin(slot_angle)
                - pose[:, 1]
                - offset * np.sin(pose[:, 2])
            )
            e_distance = ex * np.cos(heading) + ey * np.sin(heading)
            aim_x = ex + lead * np.cos(heading)
            aim_y = ey + lead * np.sin(heading)
            to_aim = np.arctan2(aim_y, aim_x) - pose[:, 2]
            e_bearing = -wrap_angle(to_aim)
        return np.stack([e_distance * self.centimetres_per_unit, np.degrees(e_bearing)], axis=1)

    def __call__(
        self, observation: Observation, memory: FloatArray, dt: float
    ) -> tuple[Command, FloatArray]:
        errors = self.errors(observation)
        rates = np.where(np.isnan(memory), 0.0, (errors - memory) / dt)
        speed_value = self.speed_system.evaluate(np.stack([errors[:, 0], rates[:, 0]], axis=1))
        direction_value = self.direction_system.evaluate(
            np.stack([errors[:, 1], rates[:, 1]], axis=1)
        )
        speed_gear = np.clip(np.rint(speed_value).astype(np.int64), 1, 15)
        direction_gear = np.clip(np.rint(direction_value).astype(np.int64), -7, 7)
        speeds = self._speed_table[speed_gear]
        turns = self._turn_table[direction_gear + 7]
        return Command(speeds, turns, speed_gear, direction_gear), errors


def create_fuzzy_controller(
    settings: ControllerSettings, fish: FishParams, metres_per_unit: float
) -> FuzzyFormationController:
    """Build the paper's fuzzy controller of ``settings`` for ``fish``."""
    return FuzzyFormationController(
        speed_system=paper_speed_system(settings.defuzzification, settings.resolution),
        direction_system=paper_direction_system(settings.defuzzification, settings.resolution),
        fish=fish,
        centimetres_per_unit=100.0 * metres_per_unit,
    )
