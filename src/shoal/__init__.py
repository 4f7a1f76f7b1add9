"""shoal: plan and simulate missions of robotic fish that swim in formation.

The front door::

    import shoal
    scenario = shoal.load_scenario("examples/paper_2013.toml")
    tour = shoal.plan(scenario)
    result = shoal.simulate(scenario, tour)        # or step it: shoal.Simulation(scenario, tour)
    metrics = shoal.evaluate(result, scenario)
    run = shoal.load_run("shoal-run-1")               # what `shoal run` wrote, read back

References
----------
S. Shan, Z. Ji, J. Gao, "The Shortest Motion Path of Multi-robot Fish Formation Based on Ant
Colony Algorithm and Fuzzy Control Mechanism", Scientific Journal of Control Engineering 3(5),
2013, pp. 301-309.
"""

from __future__ import annotations

# first, so that every kernel's disk cache stands for all of shoal's sources (shoal.compiling)
from . import compiling  # noqa: F401
from .errors import ArgumentError, InfeasibleMissionError, ScenarioError, ShoalError
from .geometry import Circle, Polygon
from .metrics import Metrics, evaluate
from .planning import Plan, plan
from .results import Run, load_run
from .scenario import Scenario, load_scenario, scenario_from_dict, scenario_to_dict
from .sim import Simulation, SimulationResult, SimulationState, Stage, Step, simulate
from .version import __version__

__all__ = [
    "ArgumentError",
    "Circle",
    "InfeasibleMissionError",
    "Metrics",
    "Plan",
    "Polygon",
    "Run",
    "Scenario",
    "ScenarioError",
    "ShoalError",
    "Simulation",
    "SimulationResult",
    "SimulationState",
    "Stage",
    "Step",
    "__version__",
    "evaluate",
    "load_run",
    "load_scenario",
    "plan",
    "scenario_from_dict",
    "scenario_to_dict",
    "simulate",
]
