"""The order colony at scale: shoal's default against the paper's colony size and LKH.

Run by hand (elkai, LKH's Python binding, is in the ``bench`` extra)::

    python benchmarks/bench_colony_scale.py [--seeds 5]

On every TSPLIB instance of ``../shared/data/tsplib``: MMAS (50 iterations, the paper's
alpha = beta = 2, rho = Q = 0.5) with the default colony (``local_search = "auto"``: beyond 12
points an ant per four points, at least 12, each tour improved by 2-opt then Or-opt with
neighbour lists) and with the
paper's three ants per city and 2-opt alone; and elkai's LKH (10 runs, its default), all in the
same run. Prints per instance and solver the seeds at the optimum and the median time.
``--random 130 200`` adds three random uniform instances of each size (cities in a 1000 x 1000
square, rounded distances, seeds 100-102), with LKH's tour as the best known.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from shoal.config import ColonySettings
from shoal.planning.order import order_tour, tour_length
from tsplib import DEFAULT_DATA, distance_matrix, optima, read_coordinates


def colony(settings: ColonySettings):
    def solve(lengths: np.ndarray, seed: int) -> float:
        return order_tour(lengths, "mmas", settings, rng=seed).length

    return solve


def lkh(lengths: np.ndarray, seed: int) -> float:
    import elkai

    tour = elkai.DistanceMatrix(np.rint(lengths).astype(int).tolist()).solve_tsp(runs=10)
    return tour_length(np.asarray(tour[:-1]), lengths)


SOLVERS = {
    "shoal default (n/4 ants, 2-opt + Or-opt)": colony(ColonySettings()),
    "paper's size (3 ants per city, 2-opt)": colony(ColonySettings(local_search="2-opt")),
    "LKH (elkai, 10 runs)": lkh,
}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument("--random", type=int, nargs="*", default=[], help="sizes of random ones")
    args = parser.parse_args()
    best = optima(DEFAULT_DATA)
    warm = np.ones((20, 20)) - np.eye(20)
    for solve in SOLVERS.values():
        solve(warm, 0)  # numba compiles (or loads its cache)
    instances = {
        f"{name} (opt {best[name]:g})": (
            distance_matrix(read_coordinates(DEFAULT_DATA / f"{name}.tsp")),
            best[name],
        )
        for name in sorted(best)
    }
    for size in args.random:
        for k in range(3):
            points = np.random.default_rng(100 + k).uniform(0, 1000, (size, 2))
            lengths = np.rint(np.hypot(*(points[:, None] - points[None]).transpose(2, 0, 1)))
            instances[f"random {size} #{k} (LKH's)"] = (lengths, lkh(lengths, 0))
    print("| instance | solver | at the optimum | median length | median time | time / LKH's |")
    print("|---|---|---|---|---|---|")
    for name, (lengths, optimum) in instances.items():
        rows = []
        for label, solve in SOLVERS.items():
            found, seconds = [], []
            for seed in range(args.seeds):
                started = time.perf_counter()
                found.append(solve(lengths, seed))
                seconds.append(time.perf_counter() - started)
            rows.append((label, found, statistics.median(seconds)))
        reference = rows[-1][2]
        for label, found, seconds in rows:
            hits = sum(f <= optimum + 1e-9 for f in found)
            print(
                f"| {name} | {label} | {hits}/{args.seeds} | "
                f"{statistics.median(found):g} | {seconds:.3f} s | {seconds / reference:.2f} |"
            )


if __name__ == "__main__":
    main()
