"""The fish model's stages: commands to gears (and back), then one step of the fish.

The fish model itself (lags, unicycle, gears) is :mod:`shoal.fish`; these stages apply it to
the whole school.
"""

from __future__ import annotations

from typing import Any

import numba

from ..compiling import BoundKernel
from ..fish import advance, nearest_in_order
from .bundles import Commands, FishModel
from .state import Setup, Step

__all__ = ["GearStage", "MotionStage", "to_gears"]


@numba.njit(cache=True)
def to_gears(commands: Commands, fish: FishModel, safety: bool) -> None:  # pragma: no cover
    """Each fish's gears and final command, in place.

    The gears are the nearest to its command, unless they were chosen with it (the fuzzy
    controller's, or given) and no stage since changed the command (a crawl a safety stage
    asked for is not rounded to a stop); a gear-driven fish is then commanded exactly its gears'
    (v, w); every command is saturated to the fish's limits. Also marks the fish that a safety
    stage stopped although they asked to go (``commands.held``).
    """
    v, w = commands.v, commands.w
    speed_table, turn_table = fish.speed_table, fish.turn_table
    for i in range(v.shape[0]):
        commands.held[i] = v[i] <= 0.0 and commands.requested_v[i] > 0.0
        changed = safety and (v[i] != commands.requested_v[i] or w[i] != commands.requested_w[i])
        if not commands.gears_chosen[i] or changed:
            commands.speed_gear[i] = nearest_in_order(v[i], speed_table, True)
            commands.direction_gear[i] = nearest_in_order(w[i], turn_table, False) - 7
            if changed and v[i] > 0.0 and commands.speed_gear[i] == 0:
                commands.speed_gear[i] = 1  # a crawl asked for is not rounded to a stop
        if fish.gear_drive:
            v[i] = speed_table[commands.speed_gear[i]]
            w[i] = turn_table[commands.direction_gear[i] + 7]
        v[i] = min(max(v[i], 0.0), fish.max_speed)
        w[i] = min(max(w[i], -fish.max_turn), fish.max_turn)


class GearStage:
    """Stage: commands to gears and back, saturated (:func:`to_gears`)."""

    name = "gears"

    def __init__(self, setup: Setup) -> None:
        self.setup = setup
        self._to_gears = BoundKernel(to_gears, self.kernel_arguments)

    def kernel_arguments(self, step: Step) -> tuple[Any, ...]:
        """What :func:`to_gears` takes, from ``step``: its commands, the fish model, and
        whether the safety layers are on."""
        return step.commands, self.setup.model, self.setup.safety

    def __call__(self, step: Step) -> None:
        self._to_gears(step)


class MotionStage:
    """Stage: one step of every fish's lags and unicycle (:func:`shoal.fish.advance`), from
    ``step.now`` to ``step.next``."""

    name = "fish"

    def __init__(self, setup: Setup) -> None:
        self.setup = setup
        self._advance = BoundKernel(advance, MotionStage.kernel_arguments)

    def __call__(self, step: Step) -> None:
        self._advance(step)

    @staticmethod
    def kernel_arguments(step: Step) -> tuple[Any, ...]:
        """What :func:`~shoal.fish.advance` takes, from ``step``: the school now, the
        commands, the fish model's lags, and the school next, written."""
        model, now, next_ = step.setup.model, step.now, step.next
        return (
            now.pose,
            now.speed,
            now.turn_rate,
            step.commands.v,
            step.commands.w,
            model.speed_decay,
            model.turn_decay,
            model.dt,
            next_.pose,
            next_.speed,
            next_.turn_rate,
        )
