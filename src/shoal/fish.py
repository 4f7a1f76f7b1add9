"""The robotic fish: a unicycle driven by speed and direction gears, with inertia.

State of the whole school, as arrays: ``pose`` (n, 3) = x, y, heading (rad, wrapped to
(-pi, pi]); ``speed`` (n,) and ``turn_rate`` (n,) are the fish's actual forward speed and yaw
rate, which follow their commands with first-order lags (time constants ``speed_time_constant``
and ``turn_time_constant``). The real platforms are driven by a speed gear 0..15 (0 = stop) and a
direction gear -7..7 (0 = straight, negative = left, i.e. counter-clockwise, positive turn rate);
:func:`gears_to_command` and :func:`command_to_gears` convert between gears and (v, w).

:func:`step` is pure: it returns the next state and changes nothing.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numba
import numpy as np
from numpy.typing import NDArray

from .compiling import inner_kernel

__all__ = [
    "FishParams",
    "command_to_gears",
    "gears_to_command",
    "pku_fish",
    "step",
    "wrap",
    "wrap_angle",
]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

SPEED_GEARS = 16  # 0..15
DIRECTION_GEARS = 15  # -7..7


@dataclass(frozen=True)
class FishParams:
    """One fish type, every length in world units and every time in seconds.

    Attributes
    ----------
    length : float
        Body length.
    radius : float
        Radius of the disc that stands for the fish in collision checks.
    speed_gears : tuple of 16 floats
        Forward speed of speed gears 0..15 (gear 0 must be 0; no swimming backwards).
    turn_gears : tuple of 15 floats
        Yaw rate (rad/s, counter-clockwise positive) of direction gears -7..7.
    speed_time_constant, turn_time_constant : float
        First-order lags of speed and yaw rate behind their commands.
    control_offset : float
        d, the distance of the controlled point ahead of the body centre (Desai et al.).
    drive : {"gears", "continuous"}
        ``"gears"``: every command is quantised to the nearest gears, as on the real platform.
    """

    length: float
    radius: float
    speed_gears: tuple[float, ...]
    turn_gears: tuple[float, ...]
    speed_time_constant: float
    turn_time_constant: float
    control_offset: float
    drive: str = "gears"

    @functools.cached_property
    def speed_table(self) -> FloatArray:
        """``speed_gears`` as an array."""
        return np.asarray(self.speed_gears, dtype=float)

    @functools.cached_property
    def turn_table(self) -> FloatArray:
        """``turn_gears`` as an array."""
        return np.asarray(self.turn_gears, dtype=float)

    @functools.cached_property
    def max_speed(self) -> float:
        """The speed of the top gear."""
        return float(max(self.speed_gears))

    @functools.cached_property
    def max_turn_rate(self) -> float:
        """The yaw rate at full rudder."""
        return float(max(abs(w) for w in self.turn_gears))


def pku_fish(metres_per_unit: float = 1.0) -> FishParams:
    """A PKU-class robotic fish, converted to a world whose unit is ``metres_per_unit`` m.

    About 0.4 m long, top speed 0.3 m/s (speed gear 15, gears linear), and at top speed a turn
    radius of about one body length (yaw rate 0.75 rad/s at direction gear +-7, gears linear);
    speed lag 1.5 s, yaw lag 0.5 s; collision disc of radius 0.1 m; controlled point 0.1 m
    ahead of the centre.
    """
    unit = 1.0 / metres_per_unit
    top_speed = 0.3 * unit
    top_turn = 0.75
    return FishParams(
        length=0.4 * unit,
        radius=0.1 * unit,
        speed_gears=tuple(top_speed * g / 15.0 for g in range(SPEED_GEARS)),
        turn_gears=tuple(-top_turn * p / 7.0 for p in range(-7, 8)),
        speed_time_constant=1.5,
        turn_time_constant=0.5,
        control_offset=0.1 * unit,
    )


def wrap_angle(angle: FloatArray | float) -> FloatArray:
    """Angles wrapped to (-pi, pi]."""
    wrapped = np.pi - np.mod(np.pi - np.asarray(angle, dtype=float), 2.0 * np.pi)
    return np.asarray(wrapped)


@inner_kernel
def wrap(angle: float) -> float:  # pragma: no cover - compiled
    """One angle wrapped to (-pi, pi], for compiled code (:func:`wrap_angle` for arrays):
    ``pi - ((pi - angle) mod 2 pi)``. An angle already in range skips the modulo (a call into
    numba's helper library), which there would return ``pi - angle`` unchanged: the same bits."""
    turned = math.pi - angle
    if 0.0 <= turned < 2.0 * math.pi:
        return math.pi - turned
    return math.pi - (turned % (2.0 * math.pi))


def gears_to_command(
    speed_gear: IntArray, direction_gear: IntArray, fish: FishParams
) -> tuple[FloatArray, FloatArray]:
    """Commanded (v, w) of each fish from its speed gear (0..15) and direction gear (-7..7)."""
    return fish.speed_table[np.asarray(speed_gear)], fish.turn_table[np.asarray(direction_gear) + 7]


@inner_kernel
def nearest_gear(value: float, table: FloatArray) -> int:  # pragma: no cover - compiled
    """Index into ``table`` of the entry nearest to ``value`` (the first on a tie)."""
    best = np.inf
    found = 0
    for g in range(table.shape[0]):
        d = abs(value - table[g])
        if d < best:
            best = d
            found = g
    return found


@inner_kernel
def nearest_in_order(value: float, table: FloatArray, rising: bool) -> int:  # pragma: no cover
    """:func:`nearest_gear`'s answer for a ``table`` that never falls (``rising``) or never
    rises, as a validated fish's gear tables are: found by bisection.

    On either side of where ``value`` would go in the table the distances to it only grow
    away from it (rounding keeps that order), so the nearest entry is the last before that
    place (the first of its equals in distance) or the first at or after it, the earlier on
    a tie; a NaN gives 0, as the scan does.
    """
    sign = 1.0 if rising else -1.0
    if value != value:
        return 0
    low, high = 0, table.shape[0]
    while low < high:  # the first entry at or beyond value, in the table's order
        middle = (low + high) // 2
        if sign * table[middle] < sign * value:
            low = middle + 1
        else:
            high = middle
    if low == 0:
        return 0
    left = low - 1
    distance = abs(value - table[left])
    while left > 0 and abs(value - table[left - 1]) == distance:
        left -= 1
    if low == table.shape[0] or distance <= abs(value - table[low]):
        return left
    return low


@numba.njit(cache=True)
def nearest_gears(values: FloatArray, table: FloatArray, out: IntArray) -> None:  # pragma: no cover
    """:func:`nearest_gear` of each of ``values``, into ``out``."""
    for i in range(values.shape[0]):
        out[i] = nearest_gear(values[i], table)


def command_to_gears(
    speed: FloatArray, turn_rate: FloatArray, fish: FishParams
) -> tuple[IntArray, IntArray]:
    """The nearest speed gear and direction gear to each commanded (v, w)."""
    v = np.ascontiguousarray(speed, dtype=float).ravel()
    w = np.ascontiguousarray(turn_rate, dtype=float).ravel()
    speed_gear = np.empty(len(v), dtype=np.int64)
    direction_gear = np.empty(len(w), dtype=np.int64)
    nearest_gears(v, fish.speed_table, speed_gear)
    nearest_gears(w, fish.turn_table, direction_gear)
    return speed_gear, direction_gear - 7


@numba.njit(cache=True)
def advance(
    pose: FloatArray,
    speed: FloatArray,
    turn_rate: FloatArray,
    speed_command: FloatArray,
    turn_command: FloatArray,
    speed_decay: float,
    turn_decay: float,
    dt: float,
    new_pose: FloatArray,
    new_speed: FloatArray,
    new_turn: FloatArray,
) -> None:  # pragma: no cover - compiled
    """One step of the lags and the unicycle for commands already saturated (see :func:`step`);
    ``speed_decay`` = exp(-dt / tau_v), ``turn_decay`` = exp(-dt / tau_w)."""
    for i in range(pose.shape[0]):
        v = speed_command[i] + (speed[i] - speed_command[i]) * speed_decay
        w = turn_command[i] + (turn_rate[i] - turn_command[i]) * turn_decay
        # integrate the unicycle with the mean of the old and new speeds over the step, along
        # the heading at mid-step (second order)
        v_mid = 0.5 * (speed[i] + v)
        w_mid = 0.5 * (turn_rate[i] + w)
        heading_mid = pose[i, 2] + 0.5 * dt * w_mid
        new_pose[i, 0] = pose[i, 0] + dt * v_mid * math.cos(heading_mid)
        new_pose[i, 1] = pose[i, 1] + dt * v_mid * math.sin(heading_mid)
        heading = pose[i, 2] + dt * w_mid
        new_pose[i, 2] = wrap(heading)
        new_speed[i] = v
        new_turn[i] = w


def decay(dt: float, time_constant: float) -> float:
    """exp(-dt / tau); a time constant of 0 means no lag."""
    return math.exp(-dt / time_constant) if time_constant > 0 else 0.0


def step(
    pose: FloatArray,
    speed: FloatArray,
    turn_rate: FloatArray,
    speed_command: FloatArray,
    turn_command: FloatArray,
    fish: FishParams,
    dt: float,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Advance every fish by ``dt`` seconds; returns new (pose, speed, turn_rate).

    Speed and yaw rate relax towards their commands exactly as first-order lags,
    ``v(t + dt) = v_c + (v(t) - v_c) exp(-dt / tau_v)``, after the commands are saturated to
    the fish's limits (0 <= v <= max speed, |w| <= max turn rate). The pose follows the unicycle
    x' = v cos(theta), y' = v sin(theta), theta' = w.
    """
    v_c = np.clip(np.asarray(speed_command, dtype=float), 0.0, fish.max_speed)
    w_c = np.clip(np.asarray(turn_command, dtype=float), -fish.max_turn_rate, fish.max_turn_rate)
    new_pose = np.empty_like(pose)
    new_speed = np.empty_like(speed)
    new_turn = np.empty_like(turn_rate)
    advance(
        pose,
        speed,
        turn_rate,
        v_c,
        w_c,
        decay(dt, fish.speed_time_constant),
        decay(dt, fish.turn_time_constant),
        dt,
        new_pose,
        new_speed,
        new_turn,
    )
    return new_pose, new_speed, new_turn
