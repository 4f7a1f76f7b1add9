"""Desai, Ostrowski & Kumar's separation-bearing (l-psi) leader-follower law (paper eq. 3-5).

With the follower's controlled point a distance d ahead of its centre, the relative kinematics
are (paper eq. 3)::

    l'   = v_f cos(gamma) - v_L cos(psi) + d w_f sin(gamma)
    psi' = (v_L sin(psi) - v_f sin(gamma) + d w_f cos(gamma) - l w_L) / l

Imposing l' = a1 (l_d - l) and psi' = a2 (psi_d - psi) (eq. 4) and solving the 2 x 2 rotation
for (v_f, d w_f)::

    p = a1 (l_d - l) + v_L cos(psi)
    q = a2 l wrap(psi_d - psi) - v_L sin(psi) + l w_L
    v_f = p cos(gamma) - q sin(gamma),     d w_f = p sin(gamma) + q cos(gamma)

which is eq. 4 without its 1/cos(gamma) (not a real singularity). The result is saturated to
the fish's limits (eq. 5) by the fish model. It needs d != 0 (the fish parameters refuse
d <= 0); at l = 0 the bearing is taken as 0 and the law stays finite; v_L = 0 is allowed.

References
----------
.. [1] J. P. Desai, J. Ostrowski, V. Kumar, "Controlling formations of multiple mobile robots",
   IEEE ICRA 1998, pp. 2864-2869.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numba
import numpy as np

from ..compiling import BoundKernel, hypot
from ..config import ControllerSettings
from ..errors import ScenarioError
from ..fish import FishParams, wrap
from . import Command, CommandRows, FloatArray, Observation, require_float_arrays

__all__ = ["LPsiController", "LPsiStep", "create_lpsi_controller", "lpsi_law"]


@numba.njit(cache=True)
def _lpsi(
    pose: FloatArray,
    reference_pose: FloatArray,
    v_lead: FloatArray,
    w_lead: FloatArray,
    desired_distance: FloatArray,
    desired_bearing: FloatArray,
    distance_gain: float,
    bearing_gain: float,
    offset: float,
    speed: FloatArray,
    turn_rate: FloatArray,
) -> None:  # pragma: no cover - compiled
    for k in range(pose.shape[0]):
        cos_f, sin_f = math.cos(pose[k, 2]), math.sin(pose[k, 2])
        cos_l, sin_l = math.cos(reference_pose[k, 2]), math.sin(reference_pose[k, 2])
        px = pose[k, 0] + offset * cos_f - reference_pose[k, 0]
        py = pose[k, 1] + offset * sin_f - reference_pose[k, 1]
        distance = hypot(px, py)
        # psi and gamma from the relative vector turned into the leader's and the follower's
        # frames: cos(psi) = (P . e_L) / l, cos(gamma) = (P . e_f) / l, and so on
        along_l, across_l = cos_l * px + sin_l * py, cos_l * py - sin_l * px
        bearing = math.atan2(across_l, along_l)
        if distance > 1e-12:
            cos_b, sin_b = along_l / distance, across_l / distance
            cos_g = (cos_f * px + sin_f * py) / distance
            sin_g = (cos_f * py - sin_f * px) / distance
        else:  # at the leader's point: psi = 0 by convention (atan2(0, 0))
            gamma = reference_pose[k, 2] - pose[k, 2]
            cos_b, sin_b, cos_g, sin_g = 1.0, 0.0, math.cos(gamma), math.sin(gamma)
        error = wrap(desired_bearing[k] - bearing)
        p = distance_gain * (desired_distance[k] - distance) + v_lead[k] * cos_b
        q = bearing_gain * distance * error - v_lead[k] * sin_b + distance * w_lead[k]
        speed[k] = p * cos_g - q * sin_g
        turn_rate[k] = (p * sin_g + q * cos_g) / offset


def lpsi_law(
    observation: Observation,
    distance_gain: float,
    bearing_gain: float,
    offset: float,
    out: tuple[FloatArray, FloatArray] | None = None,
) -> tuple[FloatArray, FloatArray]:
    """The unsaturated (v_f, w_f) of every follower under the l-psi law (eq. 4, solved as in
    the module docstring), with (l, psi, gamma) as :func:`~shoal.controllers.relative_state`;
    into ``out`` ((m,) float arrays) if given."""
    m = len(observation.pose)
    speed, turn_rate = out if out is not None else (np.empty(m), np.empty(m))
    if np.shape(speed) != (m,) or np.shape(turn_rate) != (m,):
        raise ScenarioError(
            f"lpsi_law: out must be two arrays of shape ({m},), one row per follower, got "
            f"{np.shape(speed)} and {np.shape(turn_rate)}"
        )
    _lpsi(
        np.asarray(observation.pose, dtype=float),
        np.asarray(observation.reference_pose, dtype=float),
        np.asarray(observation.reference_speed, dtype=float),
        np.asarray(observation.reference_turn_rate, dtype=float),
        np.asarray(observation.desired_distance, dtype=float),
        np.asarray(observation.desired_bearing, dtype=float),
        distance_gain,
        bearing_gain,
        offset,
        speed,
        turn_rate,
    )
    return speed, turn_rate


@dataclass(frozen=True)
class LPsiController:
    """The l-psi law with gains a1 (``distance_gain``) and a2 (``bearing_gain``), 1/s."""

    distance_gain: float
    bearing_gain: float
    fish: FishParams
    #: Its command is a velocity for the controlled point, so in a current the engine's
    #: ``current`` stage turns it into the one that gives that point the same velocity over
    #: the ground (:mod:`shoal.sim.drift`).
    current_feedforward = True
    #: It leaves the gears to the fish model (see :class:`~shoal.controllers.Controller`).
    chooses_gears: ClassVar[bool] = False

    def initial_memory(self, followers: int) -> FloatArray:
        return np.zeros((followers, 0))

    def __call__(
        self, observation: Observation, memory: FloatArray, dt: float
    ) -> tuple[Command, FloatArray]:
        m = len(observation.pose)
        speed, turn_rate = np.empty(m), np.empty(m)
        self.commands_into(observation, memory, dt, speed, turn_rate)
        return Command(speed=speed, turn_rate=turn_rate), memory

    def prepare(self, observation: Observation, rows: CommandRows) -> LPsiStep:
        """This controller prepared for ``observation``, writing (v, w) into ``rows`` (see
        :class:`~shoal.controllers.Controller`)."""
        return LPsiStep(self, observation, rows)

    def commands_into(
        self,
        observation: Observation,
        memory: FloatArray,
        dt: float,
        speed: FloatArray,
        turn_rate: FloatArray,
    ) -> FloatArray:
        """The law's (v_f, w_f) written into ``speed`` and ``turn_rate`` ((m,) float arrays);
        returns the memory (none: the law keeps nothing)."""
        lpsi_law(
            observation,
            self.distance_gain,
            self.bearing_gain,
            self.fish.control_offset,
            (speed, turn_rate),
        )
        return memory


class LPsiStep:
    """An :class:`LPsiController` prepared for one observation and the rows it writes: the
    law's kernel bound to their arrays once; each call is a step, which keeps no memory."""

    def __init__(
        self, controller: LPsiController, observation: Observation, rows: CommandRows
    ) -> None:
        require_float_arrays(observation, "l-psi controller")
        rows.check(len(observation.pose), "l-psi controller")
        self.controller, self.observation, self.rows = controller, observation, rows
        self._law = BoundKernel(_lpsi, LPsiStep.law_arguments)

    def law_arguments(self) -> tuple[object, ...]:
        """What the law's kernel takes (:func:`_lpsi`): the observation, the gains, the rows."""
        o, c = self.observation, self.controller
        gains = (float(c.distance_gain), float(c.bearing_gain), float(c.fish.control_offset))
        return (o.pose, o.reference_pose, o.reference_speed, o.reference_turn_rate,
                o.desired_distance, o.desired_bearing, *gains, self.rows.speed,
                self.rows.turn_rate)  # fmt: skip

    def __call__(self, memory: FloatArray, dt: float) -> FloatArray:
        """One step: every follower's (v, w) into the rows; returns ``memory`` (none kept)."""
        self._law(self)
        return memory


def create_lpsi_controller(settings: ControllerSettings, fish: FishParams) -> LPsiController:
    """Build the l-psi controller of ``settings`` for ``fish``."""
    return LPsiController(settings.distance_gain, settings.bearing_gain, fish)
