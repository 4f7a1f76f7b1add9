"""Tour order on TSPLIB: shoal's colonies beside acopy and scikit-opt, same ants and iterations.

Run by hand (the peers are in the ``bench`` extra)::

    python benchmarks/bench_order_tsplib.py [--seeds 5] [--peers] [--instances eil51 berlin52]

Prints a Markdown table: median tour length over the seeds, median gap to the optimum, median
wall-clock time per run (numba compilation excluded by a warm-up run).
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from shoal.planning.order import order_tour, tour_length
from shoal.scenario import ColonySettings
from tsplib import DEFAULT_DATA, distance_matrix, optima, read_coordinates

Solver = Callable[[np.ndarray, int, int, int], float]


def shoal_solver(method: str, local_search: str) -> Solver:
    def solve(lengths: np.ndarray, ants: int, iterations: int, seed: int) -> float:
        settings = ColonySettings(ants=ants, iterations=iterations, local_search=local_search)  # type: ignore[arg-type]
        return order_tour(lengths, method, settings, rng=seed).length

    return solve


def acopy_solver(lengths: np.ndarray, ants: int, iterations: int, seed: int) -> float:
    import random

    import acopy
    import networkx as nx

    random.seed(seed)
    graph = nx.Graph()
    n = len(lengths)
    for i in range(n):
        for j in range(i + 1, n):
            graph.add_edge(i, j, weight=float(lengths[i, j]))
    solver = acopy.Solver(rho=0.5, q=0.5)
    colony = acopy.Colony(alpha=2, beta=2)
    tour = solver.solve(graph, colony, gen_size=ants, limit=iterations)
    return float(tour.cost)


def skopt_solver(lengths: np.ndarray, ants: int, iterations: int, seed: int) -> float:
    if not hasattr(np, "int"):
        setattr(np, "int", int)  # noqa: B010  # scikit-opt 0.6.6 still uses the removed alias
    from sko.ACA import ACA_TSP

    np.random.seed(seed)  # noqa: NPY002  # scikit-opt draws from numpy's global generator

    def total(route: np.ndarray) -> float:
        return tour_length(np.asarray(route), lengths)

    aca = ACA_TSP(
        func=total,
        n_dim=len(lengths),
        size_pop=ants,
        max_iter=iterations,
        distance_matrix=lengths,
        alpha=2,
        beta=2,
        rho=0.5,
    )
    _, best = aca.run()
    return float(np.asarray(best).ravel()[0])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", type=Path, default=DEFAULT_DATA)
    parser.add_argument("--instances", nargs="+", default=["eil51", "berlin52", "kroA100"])
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument("--ants", type=int, default=None, help="default: 3 per city")
    parser.add_argument("--iterations", type=int, default=50)
    parser.add_argument("--peers", action="store_true", help="also run acopy and scikit-opt")
    parser.add_argument("--only-peers", action="store_true", help="run acopy and scikit-opt only")
    args = parser.parse_args()

    solvers: dict[str, Solver] = {
        "shoal mmas + 2-opt (default)": shoal_solver("mmas", "2-opt"),
        "shoal acs + 2-opt": shoal_solver("acs", "2-opt"),
        "shoal ant-system + 2-opt": shoal_solver("ant-system", "2-opt"),
        "shoal ant-system (paper, no local search)": shoal_solver("ant-system", "none"),
    }
    if args.only_peers:
        solvers = {}
    if args.peers or args.only_peers:
        solvers["acopy 0.7 (alpha=2, beta=2, rho=0.5, q=0.5)"] = acopy_solver
        solvers["scikit-opt 0.6 ACA_TSP (alpha=2, beta=2, rho=0.5)"] = skopt_solver

    best_known = optima(args.data)
    print("| instance | solver | ants x iterations | median length | median gap | median time |")
    print("|---|---|---|---|---|---|")
    for name in args.instances:
        lengths = distance_matrix(read_coordinates(args.data / f"{name}.tsp"))
        ants = args.ants or 3 * len(lengths)
        optimum = best_known[name]
        for label, solve in solvers.items():
            if label.startswith("shoal"):
                solve(lengths, ants, 2, 0)  # warm-up: numba compiles (or loads its cache)
            results, times = [], []
            for seed in range(args.seeds):
                started = time.perf_counter()
                results.append(solve(lengths, ants, args.iterations, seed))
                times.append(time.perf_counter() - started)
            median = statistics.median(results)
            gap = 100 * (median / optimum - 1)
            print(
                f"| {name} (opt {optimum:g}) | {label} | {ants} x {args.iterations} | "
                f"{median:g} | {gap:.2f}% | {statistics.median(times):.3f} s |",
                flush=True,
            )


if __name__ == "__main__":
    main()
