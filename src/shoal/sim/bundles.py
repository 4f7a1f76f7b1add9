"""The named bundles of arrays that the simulation's compiled kernels take whole.

numba reads a ``NamedTuple`` of arrays and numbers as one argument, so a kernel takes a few
bundles (the world, the fish model, the school, its commands, a stage's memory) instead of
dozens of loose arrays. Arrays in a bundle are written in place; the numbers are constants of
the run. The world's bundle is :class:`~shoal.sim.world.ObstacleArrays` and the path's
:class:`~shoal.sim.trail.Trail`.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from ..fish import FishParams, decay

__all__ = [
    "Commands",
    "ContactMemory",
    "FishModel",
    "GuardMemory",
    "GuardRules",
    "GuardWork",
    "School",
    "SlotOutput",
    "SweepIndex",
    "fish_model",
]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
BoolArray = NDArray[np.bool_]


class FishModel(NamedTuple):
    """The fish type and the step as compiled code reads them (:class:`~shoal.fish.FishParams`).

    ``speed_decay`` = exp(-dt / tau_v) and ``turn_decay`` = exp(-dt / tau_w): one step of the
    first-order lags; ``gear_drive``: every command is one of the gears.
    """

    radius: float
    max_speed: float
    max_turn: float
    speed_time_constant: float
    turn_time_constant: float
    speed_decay: float
    turn_decay: float
    dt: float
    speed_table: FloatArray
    turn_table: FloatArray
    gear_drive: bool


def fish_model(fish: FishParams, dt: float) -> FishModel:
    """The :class:`FishModel` of ``fish`` stepped by ``dt`` seconds."""
    return FishModel(
        radius=fish.radius,
        max_speed=fish.max_speed,
        max_turn=fish.max_turn_rate,
        speed_time_constant=fish.speed_time_constant,
        turn_time_constant=fish.turn_time_constant,
        speed_decay=decay(dt, fish.speed_time_constant),
        turn_decay=decay(dt, fish.turn_time_constant),
        dt=dt,
        speed_table=fish.speed_table,
        turn_table=fish.turn_table,
        gear_drive=fish.drive == "gears",
    )


class School(NamedTuple):
    """The state of every fish (row 0 the leader): ``pose`` (n, 3) = x, y, heading; the actual
    ``speed`` (n,) and yaw rate ``turn_rate`` (n,)."""

    pose: FloatArray
    speed: FloatArray
    turn_rate: FloatArray


class Commands(NamedTuple):
    """What each fish is told this step, as the stages refine it.

    Attributes
    ----------
    v, w : (n,)
        The command (forward speed, yaw rate), changed in place by each stage.
    speed_gear, direction_gear : (n,) int
        The gears (0..15, -7..7) it is sent as.
    requested_v, requested_w : (n,)
        The command as the leader's pursuit, the controller or the user asked for it, before
        any safety stage.
    gears_chosen : (n,) bool
        The gears were chosen with the command (the fuzzy controller's, or given by the user),
        not to be rounded from (v, w) again unless a safety stage changed the command.
    held : (n,) bool
        Stopped by the reactive layer although it asked to go.
    """

    v: FloatArray
    w: FloatArray
    speed_gear: IntArray
    direction_gear: IntArray
    requested_v: FloatArray
    requested_w: FloatArray
    gears_chosen: BoolArray
    held: BoolArray


class SweepIndex(NamedTuple):
    """The fish sorted along one axis for sweep-and-prune pair tests: ``order`` (n,), and
    ``axis`` (1,), 0 = x, 1 = y (see :func:`~shoal.sim.contacts.sweep_order`)."""

    order: IntArray
    axis: IntArray


class ContactMemory(NamedTuple):
    """Who touched what, kept from step to step so that each new contact counts once.

    ``touching_obstacle`` (n,); ``touching_fish`` (n, n), 1 where fish i < j touch;
    ``touching_pairs`` the touching pairs as rows (i, j) ended by (-1, -1); ``hit_obstacle``
    (n, 2) and ``hit_pair`` (n^2, 2): this step's new contacts, (fish, which) and (i, j).
    """

    touching_obstacle: BoolArray
    touching_fish: NDArray[np.int8]
    touching_pairs: IntArray
    hit_obstacle: IntArray
    hit_pair: IntArray


class GuardRules(NamedTuple):
    """The guard's constants: ``buffer`` kept beyond each disc, ``by_rank`` the fish in order
    of priority, ``escape_steps`` how long a way out is kept, ``profile`` the braking samples
    (:func:`~shoal.sim.guard.braking_profile`); in moving water, ``holding`` the steps after
    which a plan that holds its place is sampled (:func:`~shoal.sim.guard.holding_samples`;
    empty in still water) and ``offset`` the fish's control offset (the point the current's
    stages make good)."""

    buffer: float
    by_rank: IntArray
    escape_steps: int
    profile: FloatArray
    holding: IntArray
    offset: float


class GuardMemory(NamedTuple):
    """What the guard remembers of each fish from step to step, (n,) each.

    Attributes
    ----------
    escape_turn :
        The direction gear of the way out it keeps to (-7 or 7).
    turning_free :
        Steps it has left turning free after the reactive layer held it.
    way_out :
        Steps during which, its command failing, it keeps the way out it took.
    making_way :
        Steps it has left making way for a fish of higher priority.
    blocked :
        For how many steps in a row its command has failed.
    """

    escape_turn: IntArray
    turning_free: IntArray
    way_out: IntArray
    making_way: IntArray
    blocked: IntArray


class GuardWork(NamedTuple):
    """The guard's work space: each fish's braking plan, sampled (``plans`` (n, K + 2, 2),
    ``travel`` (n, K + 2), ``left`` (n,)) only where the cheap bound cannot clear it
    (``planned`` (n,)); ``margin`` (n,) how clear the plan it chose for each fish is (below
    0: no option was clear, it took the least bad); ``replaced`` (n,) whether it chose another
    option than the fish's command (even one of the same value: a stop for a fish that asked
    to stop, which in moving water the current's fallback makes good, as the option's plan
    assumes)."""

    plans: FloatArray
    travel: FloatArray
    left: FloatArray
    planned: BoolArray
    margin: FloatArray
    replaced: BoolArray


class SlotOutput(NamedTuple):
    """This step's slots, (m,) per follower unless said: ``slot`` (m, 2) and the way it moves
    ``slot_heading``; the virtual ``reference`` (m, 3) it is kept from, with that leader's speed
    and turn rate; the slot as (l_d, psi_d) from it."""

    slot: FloatArray
    slot_heading: FloatArray
    reference: FloatArray
    reference_speed: FloatArray
    reference_turn: FloatArray
    desired_distance: FloatArray
    desired_bearing: FloatArray
