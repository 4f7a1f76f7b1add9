"""Simulation speed: fish-steps per second for schools of 2 to 100 fish, and the paper's mission.

Run by hand::

    python benchmarks/bench_simulation.py [--repeats 3] [--schools 2 10 100 1000] [--least]
        [--controllers l-psi fuzzy] [--no-paper]

A diamond school swims a straight 200 m leg in open water (safety layer on, gear-driven fish),
with the l-psi controller and with the fuzzy one; then the paper's two-fish mission as
``shoal paper`` runs it. Medians over the repeats; numba compilation excluded by a warm-up.
``--least`` takes the least time of the repeats instead: on a shared host, whose load only
ever adds time, it is the figure to compare two versions by, alternated (another checkout on
``PYTHONPATH``; one from before the engine, such as a331fba, works too).
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from shoal.paper import paper_scenario
from shoal.planning import plan, plan_from_waypoints
from shoal.scenario import (
    ControllerSettings,
    FormationSettings,
    Mission,
    Scenario,
    SimulationSettings,
    World,
)

try:
    from shoal.sim import simulate
except ImportError:  # a checkout from before the engine (a331fba, issue 9's baseline)
    from shoal.simulation import simulate  # type: ignore[no-redef]


def school(n_fish: int, kind: str) -> Scenario:
    return Scenario(
        world=World(bounds=(-100.0, -200.0, 300.0, 200.0)),
        mission=Mission(start=(0.0, 0.0), targets=((200.0, 0.0),)),
        formation=FormationSettings(shape="diamond", followers=n_fish - 1),
        controller=ControllerSettings(kind=kind),  # type: ignore[arg-type]
        simulation=SimulationSettings(max_time=300.0),
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument(
        "--schools", type=int, nargs="+", default=[2, 10, 100], help="school sizes, in fish"
    )
    parser.add_argument("--least", action="store_true", help="the least time, not the median")
    parser.add_argument("--controllers", nargs="+", default=["l-psi", "fuzzy"])
    parser.add_argument("--no-paper", action="store_true", help="leave out the paper's mission")
    args = parser.parse_args()
    measure = min if args.least else statistics.median
    label = "least time" if args.least else "median time"
    print(f"| school | controller | steps | {label} | fish-steps per second |")
    print("|---|---|---|---|---|")
    for kind in args.controllers:
        for n_fish in args.schools:
            scenario = school(n_fish, kind)
            tour = plan_from_waypoints(scenario, np.array([[0.0, 0.0], [200.0, 0.0]]))
            simulate(scenario, tour)  # warm-up
            times, steps = [], 0
            for _ in range(args.repeats):
                started = time.perf_counter()
                result = simulate(scenario, tour)
                times.append(time.perf_counter() - started)
                steps = len(result.times)
            median = measure(times)
            print(
                f"| {n_fish} fish, diamond | {kind} | {steps} | {median:.3f} s | "
                f"{n_fish * steps / median:,.0f} |",
                flush=True,
            )
    if args.no_paper:
        return
    scenario = paper_scenario()
    tour = plan(scenario)
    simulate(scenario, tour)
    times = []
    for _ in range(args.repeats):
        started = time.perf_counter()
        result = simulate(scenario, tour)
        times.append(time.perf_counter() - started)
    median = measure(times)
    print(
        f"| paper mission, 2 fish | fuzzy | {len(result.times)} | {median:.3f} s | "
        f"{2 * len(result.times) / median:,.0f} |"
    )


if __name__ == "__main__":
    main()
