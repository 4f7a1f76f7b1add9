"""Where a simulation step goes: each stage of a step of 100 fish, timed.

Run by hand::

    python benchmarks/bench_simulation.py  # the whole runs
    python benchmarks/bench_step.py [--fish 100] [--controller l-psi] [--repeats 3]

The diamond school of ``bench_simulation.py`` is simulated with every stage of the step wrapped
in a timer (after a warm-up run that compiles the kernels); prints the median time per call of
each stage over the run's steps (the median over the repeats), beside the whole step unwrapped
(the median run's time over its steps). A stage's time includes its Python and numba's
dispatch.
"""

from __future__ import annotations

import argparse
import statistics
import time
from typing import Any

import numpy as np

from bench_simulation import school
from shoal.planning import plan_from_waypoints
from shoal.sim import Simulation, Step


class _Timed:
    """A stage that times the stage it wraps."""

    def __init__(self, stage: Any) -> None:
        self.stage, self.name, self.times = stage, stage.name, []

    def reset(self, setup: Any) -> None:
        reset = getattr(self.stage, "reset", None)
        if reset is not None:
            reset(setup)

    def __call__(self, step: Step) -> None:
        started = time.perf_counter()
        self.stage(step)
        self.times.append(time.perf_counter() - started)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--fish", type=int, default=100)
    parser.add_argument("--controller", default="l-psi")
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    scenario = school(args.fish, args.controller)
    tour = plan_from_waypoints(scenario, np.array([[0.0, 0.0], [200.0, 0.0]]))
    simulation = Simulation(scenario, tour)
    simulation.run()  # warm-up: compile
    whole = []
    for _ in range(args.repeats):
        simulation.reset()
        started = time.perf_counter()
        result = simulation.run()
        whole.append((time.perf_counter() - started) / len(result.times))
    per_stage: dict[str, list[float]] = {}
    for _ in range(args.repeats):
        timed = Simulation(scenario, tour)
        timed.stages = [_Timed(stage) for stage in timed.stages]
        timed.reset()
        timed.run()
        for stage in timed.stages:
            per_stage.setdefault(stage.name, []).append(statistics.median(stage.times))
    print(f"| {args.fish} fish, diamond, {args.controller} | median per call |")
    print("|---|---|")
    print(f"| whole step (median of {args.repeats} runs, time / steps) | "
          f"{1e6 * statistics.median(whole):.1f} us |")  # fmt: skip
    for name, times in per_stage.items():
        print(f"| {name} | {1e6 * statistics.median(times):.1f} us |")


if __name__ == "__main__":
    main()
