"""Default plans against the exact optimum on varied scenarios it has never seen.

Run by hand::

    python benchmarks/bench_plan_quality.py [--instances 10]

Five kinds of random scenario (open water; a wall with a narrow gap; a concave U; a field of many
circles; 7+ targets among polygons), each drawn fresh per seed. The exact optimum is visibility
legs + Held-Karp order; the gap is the default plan's length above it.
"""

from __future__ import annotations

import argparse
import statistics

import numpy as np

from shoal import Scenario, plan
from shoal.studies.generate import KINDS as GENERATORS
from shoal.studies.generate import draw_scenario

#: The table's rows: a label, the generator kind (``shoal generate KIND``) and its targets.
KINDS = {
    "open water, 8 targets": ("open-water", 8),
    "wall with a narrow gap, 7 targets": ("narrow-gap", 7),
    "concave U, 7 targets": ("u-bay", 7),
    "30 circles, 9 targets": ("circle-field", 9),
    "10 polygons, 11 targets": ("polygons", 11),
}
assert all(kind in GENERATORS for kind, _ in KINDS.values())


def random_scenario(kind: str, n_targets: int, draw: int, seed: int) -> Scenario:
    """A 20 x 20 scenario of one kind: obstacles and points drawn with the generator of
    seed ``draw``; ``seed`` is the scenario's own (its planner's)."""
    return draw_scenario(kind, np.random.default_rng(draw), n_targets, seed)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--instances", type=int, default=10)
    args = parser.parse_args()
    print("| kind | instances | median gap | worst gap | at optimum | median time |")
    print("|---|---|---|---|---|---|")
    for label, (make, n_targets) in KINDS.items():
        gaps, times, hits = [], [], 0
        for seed in range(args.instances):
            scenario = random_scenario(make, n_targets, 1000 + seed, seed)
            result = plan(scenario)
            assert result.gap_percent is not None
            gaps.append(result.gap_percent)
            hits += result.gap_percent < 1e-6
            times.append(result.seconds["legs"] + result.seconds["order"])
        print(
            f"| {label} | {args.instances} | {statistics.median(gaps):.3f}% | {max(gaps):.3f}% "
            f"| {hits}/{args.instances} | {statistics.median(times):.3f} s |",
            flush=True,
        )


if __name__ == "__main__":
    main()
