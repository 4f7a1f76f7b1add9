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
from collections.abc import Callable

import numpy as np
import shapely
from shapely.geometry import Point

from shoal import Circle, Polygon, plan
from shoal.geometry import inflate_obstacle
from shoal.scenario import Mission, PlannerSettings, Scenario, World

CLEARANCE = 0.3


def _rect(x0: float, y0: float, x1: float, y1: float) -> Polygon:
    return Polygon(vertices=((x0, y0), (x1, y0), (x1, y1), (x0, y1)))


def _points(rng: np.random.Generator, obstacles: list, count: int, size: float = 20.0) -> list:
    blocked = shapely.union_all([inflate_obstacle(o, CLEARANCE + 0.1) for o in obstacles])
    points: list[tuple[float, float]] = []
    while len(points) < count:
        p = rng.uniform(0.6, size - 0.6, 2)
        if blocked.is_empty or not blocked.covers(Point(p)):
            points.append((float(p[0]), float(p[1])))
    return points


def open_water(rng: np.random.Generator) -> list:
    return []


def narrow_gap(rng: np.random.Generator) -> list:
    x = rng.uniform(8, 12)
    gap = rng.uniform(3, 17)
    width = rng.uniform(0.8, 1.6)
    return [_rect(x, 0, x + 0.5, gap - width / 2), _rect(x, gap + width / 2, x + 0.5, 20)]


def u_shape(rng: np.random.Generator) -> list:
    x0, y0 = rng.uniform(5, 9), rng.uniform(5, 9)
    w, h, t = rng.uniform(5, 8), rng.uniform(5, 8), 0.6
    return [
        _rect(x0, y0, x0 + w, y0 + t),
        _rect(x0 + w - t, y0, x0 + w, y0 + h),
        _rect(x0, y0 + h - t, x0 + w, y0 + h),
    ]


def circle_field(rng: np.random.Generator) -> list:
    circles: list = []
    while len(circles) < 30:
        c = rng.uniform(1, 19, 2)
        r = rng.uniform(0.3, 0.9)
        if all(np.hypot(*(c - o.center)) > o.radius + r + 0.7 for o in circles):
            circles.append(Circle(center=(float(c[0]), float(c[1])), radius=float(r)))
    return circles


def polygons(rng: np.random.Generator) -> list:
    shapes: list = []
    while len(shapes) < 10:
        c = rng.uniform(2, 18, 2)
        k = int(rng.integers(3, 7))
        angles = np.sort(rng.uniform(0, 2 * np.pi, k))
        xy = c + rng.uniform(0.8, 2.0) * np.c_[np.cos(angles), np.sin(angles)]
        candidate = Polygon(vertices=tuple(map(tuple, xy)))
        if shapely.Polygon(candidate.vertices).is_valid:
            shapes.append(candidate)
    return shapes


def random_scenario(
    make: Callable[[np.random.Generator], list], n_targets: int, draw: int, seed: int
) -> Scenario:
    """A 20 x 20 scenario of one kind: obstacles and points drawn with the generator of
    seed ``draw``; ``seed`` is the scenario's own (its planner's)."""
    rng = np.random.default_rng(draw)
    obstacles = make(rng)
    points = _points(rng, obstacles, n_targets + 1)
    return Scenario(
        world=World(bounds=(0.0, 0.0, 20.0, 20.0), obstacles=tuple(obstacles)),
        mission=Mission(start=points[0], targets=tuple(points[1:])),
        planner=PlannerSettings(clearance=CLEARANCE),
        seed=seed,
    )


KINDS = {
    "open water, 8 targets": (open_water, 8),
    "wall with a narrow gap, 7 targets": (narrow_gap, 7),
    "concave U, 7 targets": (u_shape, 7),
    "30 circles, 9 targets": (circle_field, 9),
    "10 polygons, 11 targets": (polygons, 11),
}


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
