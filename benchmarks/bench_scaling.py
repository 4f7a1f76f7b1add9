"""How planning time grows with the number of targets (5 to 200) and obstacles (0 to 100).

Run by hand::

    python benchmarks/bench_scaling.py [--repeats 3]

Random circle and polygon fields in a 100 x 100 m world, clearance 0.5 m, default planner
(visibility legs, MMAS order with 2-opt). Prints the median time of each stage.
"""

from __future__ import annotations

import argparse
import statistics

import numpy as np
import shapely
from shapely.geometry import Point

from shoal import Circle, Polygon, plan
from shoal.geometry import inflate_obstacle
from shoal.scenario import Mission, PlannerSettings, Scenario, World


def field(n_targets: int, n_obstacles: int, seed: int) -> Scenario:
    rng = np.random.default_rng(seed)
    obstacles: list[Circle | Polygon] = []
    for _ in range(n_obstacles):
        c = rng.uniform(5, 95, 2)
        if rng.random() < 0.5:
            obstacles.append(
                Circle(center=(float(c[0]), float(c[1])), radius=float(rng.uniform(1, 3)))
            )
        else:
            angles = np.sort(rng.uniform(0, 2 * np.pi, 5))
            xy = c + rng.uniform(1.5, 3.5) * np.c_[np.cos(angles), np.sin(angles)]
            obstacles.append(Polygon(vertices=tuple(map(tuple, xy))))
    blocked = (
        shapely.union_all([inflate_obstacle(o, 0.6) for o in obstacles]) if obstacles else None
    )
    points: list[tuple[float, float]] = []
    while len(points) < n_targets + 1:
        p = rng.uniform(1, 99, 2)
        if blocked is None or not blocked.covers(Point(p)):
            points.append((float(p[0]), float(p[1])))
    return Scenario(
        world=World(bounds=(0.0, 0.0, 100.0, 100.0), obstacles=tuple(obstacles)),
        mission=Mission(start=points[0], targets=tuple(points[1:])),
        planner=PlannerSettings(clearance=0.5),
        seed=seed,
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    plan(field(5, 3, 0))  # warm-up: numba compiles (or loads its cache)
    print(
        "| targets | obstacles | legs | order | optimum | total (median of "
        f"{args.repeats}) | gap to exact | lower bound | at most above it |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    cases = [(t, 20) for t in (5, 10, 20, 50, 100, 200)] + [(50, o) for o in (0, 10, 50, 100)]
    cases.append((200, 100))
    for n_targets, n_obstacles in cases:
        runs = [plan(field(n_targets, n_obstacles, seed)) for seed in range(args.repeats)]
        stage = {k: statistics.median(r.seconds[k] for r in runs) for k in runs[0].seconds}
        total = statistics.median(sum(r.seconds.values()) for r in runs)
        gaps = [r.gap_percent for r in runs if r.gap_percent is not None]
        gap = f"{statistics.median(gaps):.2f}%" if gaps else "n/a (> 12 points)"
        bounds = [r.bound_gap_percent for r in runs if r.bound_gap_percent is not None]
        bound = (
            f"{stage['bound']:.3f} s | {statistics.median(bounds):.2f}%"
            if bounds
            else "(the optimum instead) | -"
        )
        print(
            f"| {n_targets} | {n_obstacles} | {stage['legs']:.3f} s | {stage['order']:.3f} s | "
            f"{stage['optimum']:.3f} s | {total:.3f} s | {gap} | {bound} |",
            flush=True,
        )


if __name__ == "__main__":
    main()
