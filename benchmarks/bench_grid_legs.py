"""Grid legs: the grid ant colony against the exact grid path and the visibility graph.

Run by hand::

    python benchmarks/bench_grid_legs.py [--seeds 5]

For each map and each pair of its mission points, the colony's best walk is compared with the
exact shortest walk on the same grid (``grid-astar``): the gap is measured before smoothing,
where the two are comparable. After line-of-sight smoothing both are compared with the exact
Euclidean shortest path (``visibility``). Medians over legs and seeds.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np

from shoal import Polygon, load_scenario
from shoal.geometry import build_free_space
from shoal.planning.grid import _path_length, build_grid, grid_astar_legs, grid_colony, smooth_path
from shoal.planning.legs import visibility_legs
from shoal.scenario import GridSettings, Mission, PlannerSettings, Scenario, World

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def blocks20() -> Scenario:
    """The classic 20 x 20 cell map of grid ant colony papers: blocks of cells between corners."""
    cells = [
        (2, 2, 4, 6),
        (6, 1, 8, 4),
        (5, 6, 9, 8),
        (11, 2, 13, 7),
        (15, 3, 18, 5),
        (2, 9, 5, 11),
        (7, 10, 10, 14),
        (12, 9, 16, 11),
        (16, 12, 18, 16),
        (3, 13, 5, 17),
        (10, 16, 14, 18),
        (6, 16, 8, 19),
        (13, 13, 15, 15),
    ]
    obstacles = tuple(
        Polygon(vertices=((x0, y0), (x1, y0), (x1, y1), (x0, y1))) for x0, y0, x1, y1 in cells
    )
    return Scenario(
        world=World(bounds=(0.0, 0.0, 20.0, 20.0), obstacles=obstacles),
        mission=Mission(start=(0.5, 0.5), targets=((19.5, 19.5), (19.5, 0.5), (0.5, 19.5))),
        planner=PlannerSettings(clearance=0.0, grid=GridSettings(resolution=1.0)),
        name="blocks20 (20 x 20 cells)",
    )


def maps() -> list[Scenario]:
    found = [blocks20()]
    for name in ["paper_2013", "u_trap", "narrow_gap", "circle_field"]:
        found.append(load_scenario(EXAMPLES / f"{name}.toml"))
    return found


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=5)
    args = parser.parse_args()
    print(
        "| map | grid nodes | rule | legs x seeds | median gap to grid-astar | worst gap "
        "| smoothed: median gap to visibility (astar / aco) | time per leg (astar / aco) |"
    )
    print("|---|---|---|---|---|---|---|---|")
    for scenario in maps():
        world, planner = scenario.world, scenario.planner
        free = build_free_space(
            world.bounds, world.obstacles, planner.clearance, planner.circle_segments
        )
        points = np.asarray(scenario.mission.points, dtype=float)
        spacing = (
            planner.grid.resolution
            or max(world.bounds[2] - world.bounds[0], world.bounds[3] - world.bounds[1]) / 100
        )
        grid = build_grid(free, points, spacing)
        started = time.perf_counter()
        astar_legs, exact = grid_astar_legs(grid, free)
        n = len(points)
        pairs = [(i, j) for i in range(n) for j in range(i + 1, n)]
        astar_time = (time.perf_counter() - started) / len(pairs)
        optimal = visibility_legs(free, points).lengths
        astar_smooth = [astar_legs.lengths[i, j] / optimal[i, j] - 1 for i, j in pairs]
        for rule in ["bounded", "paper"]:
            settings = GridSettings(rule=rule)  # type: ignore[arg-type]
            grid_colony(grid, 0, 1, GridSettings(rule=rule, iterations=1), np.random.default_rng(0))  # type: ignore[arg-type]
            gaps, smooth_gaps, times = [], [], []
            for seed in range(args.seeds):
                rng = np.random.default_rng(seed)
                for i, j in pairs:
                    started = time.perf_counter()
                    walk = grid_colony(grid, i, j, settings, rng)
                    smoothed = smooth_path(grid.nodes[walk.nodes], free)
                    times.append(time.perf_counter() - started)
                    gaps.append(walk.length / exact[i, j] - 1)
                    smooth_gaps.append(_path_length(smoothed) / optimal[i, j] - 1)
            print(
                f"| {scenario.name} | {len(grid.nodes)} | {rule} | {len(pairs)} x {args.seeds} | "
                f"{100 * statistics.median(gaps):.2f}% | {100 * max(gaps):.2f}% | "
                f"{100 * statistics.median(astar_smooth):.2f}% / "
                f"{100 * statistics.median(smooth_gaps):.2f}% | "
                f"{1000 * astar_time:.1f} ms / {1000 * statistics.median(times):.1f} ms |",
                flush=True,
            )


if __name__ == "__main__":
    sys.exit(main())
