"""How much the paper's run depends on tiny changes: its slot error over perturbed starts.

Run by hand::

    python benchmarks/bench_paper_spread.py [--draws 20] [--steering reactive barrier]
        [--no-feedforward]

The paper's two-fish mission (``examples/paper_2013.toml``), the follower started a little off
its parking place (uniformly within 5% of a body length, heading within 3 degrees), ``--draws``
times per safety layer (``--no-feedforward``: the fuzzy controller's rules alone, without its
speed feed-forward). Prints, per layer, the follower's slot error RMS of the unperturbed
run and the median, quartiles and range over the draws (world units: dm), and the median
mission time.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import statistics
from pathlib import Path

import numpy as np

import shoal
from shoal.scenario import fish_model
from shoal.sim import Simulation

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "paper_2013.toml"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--draws", type=int, default=20)
    parser.add_argument("--steering", nargs="+", default=["reactive", "barrier"])
    parser.add_argument(
        "--no-feedforward", action="store_true", help="[controller] feedforward = false"
    )
    args = parser.parse_args()
    base = shoal.load_scenario(EXAMPLE, {"controller.feedforward": not args.no_feedforward})
    tour = shoal.plan(base)
    length = fish_model(base).length
    print("| steering | unperturbed | median | quartiles | range | median mission |")
    print("|---|---|---|---|---|---|")
    for steering in args.steering:
        scenario = dataclasses.replace(
            base, simulation=dataclasses.replace(base.simulation, steering=steering)
        )
        sim = Simulation(scenario, tour)
        start = sim.state.poses.copy()
        rng = np.random.default_rng(2013)
        errors, times = [], []
        for draw in range(args.draws + 1):
            poses = start.copy()
            if draw:  # draw 0 is the run as shipped
                poses[1, :2] += rng.uniform(-0.05, 0.05, 2) * length
                poses[1, 2] += math.radians(rng.uniform(-3.0, 3.0))
            sim.reset(poses)
            result = sim.run()
            metrics = shoal.evaluate(result, scenario)
            errors.append(metrics.slot_error_rms[0])
            times.append(metrics.mission_time)
        spread = errors[1:]
        q1, _, q3 = statistics.quantiles(spread, n=4)
        print(
            f"| {steering} | {errors[0]:.2f} | {statistics.median(spread):.2f} | "
            f"{q1:.2f} - {q3:.2f} | {min(spread):.2f} - {max(spread):.2f} | "
            f"{statistics.median(times[1:]):.1f} s |",
            flush=True,
        )


if __name__ == "__main__":
    main()
