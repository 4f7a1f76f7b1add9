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

from dataclasses import dataclass

import numpy as np

from ..fish import FishParams
from ..scenario import ControllerSettings
from . import Command, FloatArray, Observation, _wrap, relative_state

__all__ = ["LPsiController", "create_lpsi_controller", "lpsi_law"]


def lpsi_law(
    observation: Observation, distance_gain: float, bearing_gain: float, offset: float
) -> tuple[FloatArray, FloatArray]:
    """The unsaturated (v_f, w_f) of every follower under the l-psi law."""
    distance, bearing, gamma = relative_state(observation.pose, observation.reference_pose, offset)
    v_lead = observation.reference_speed
    w_lead = observation.reference_turn_rate
    p = distance_gain * (observation.desired_distance - distance) + v_lead * np.cos(bearing)
    q = (
        bearing_gain * distance * _wrap(observation.desired_bearing - bearing)
        - v_lead * np.sin(bearing)
        + distance * w_lead
    )
    speed = p * np.cos(gamma) - q * np.sin(gamma)
    turn_rate = (p * np.sin(gamma) + q * np.cos(gamma)) / offset
    return speed, turn_rate


@dataclass(frozen=True)
class LPsiController:
    """The l-psi law with gains a1 (``distance_gain``) and a2 (``bearing_gain``), 1/s."""

    distance_gain: float
    bearing_gain: float
    fish: FishParams

    def initial_memory(self, followers: int) -> FloatArray:
        return np.zeros((followers, 0))

    def __call__(
        self, observation: Observation, memory: FloatArray, dt: float
    ) -> tuple[Command, FloatArray]:
        speed, turn_rate = lpsi_law(
            observation, self.distance_gain, self.bearing_gain, self.fish.control_offset
        )
        return Command(speed=speed, turn_rate=turn_rate), memory


def create_lpsi_controller(
    settings: ControllerSettings, fish: FishParams, metres_per_unit: float
) -> LPsiController:
    """Build the l-psi controller of ``settings`` for ``fish``."""
    return LPsiController(settings.distance_gain, settings.bearing_gain, fish)
