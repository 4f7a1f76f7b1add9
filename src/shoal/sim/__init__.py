"""The simulator: a steppable engine whose step is an ordered list of stages.

:class:`Simulation` runs one scenario's school along a plan: ``reset()``, ``step()``, a
read-only ``state`` and ``run()``; :func:`simulate` runs it to the end. Each stage of a step has
its own module, with its compiled kernel: the leader's steering (:mod:`~shoal.sim.leader`), the
followers' trail and slots (:mod:`~shoal.sim.trail`, :mod:`~shoal.sim.slots`), the formation
controller (:mod:`~shoal.sim.control`), the reactive safety layer (:mod:`~shoal.sim.avoid`), the
guard (:mod:`~shoal.sim.guard`), the fish model (:mod:`~shoal.sim.motion`) and the contact
checks (:mod:`~shoal.sim.contacts`); the kernels take the named bundles of
:mod:`~shoal.sim.bundles` and the world's arrays (:mod:`~shoal.sim.world`).
"""

from __future__ import annotations

from .loop import Simulation, simulate
from .state import SimulationResult, SimulationState, Stage, Stall, Step
from .world import ObstacleArrays, obstacle_distances

__all__ = [
    "ObstacleArrays",
    "Simulation",
    "SimulationResult",
    "SimulationState",
    "Stage",
    "Stall",
    "Step",
    "obstacle_distances",
    "simulate",
]
