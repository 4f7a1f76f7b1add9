"""Scenario generators: fresh maps of the kinds the benchmarks and studies use.

``generate(kind, seed, targets)`` draws a 20 m x 20 m scenario of one kind with the random
generator of ``seed`` and returns it validated; every one is reachable (each target has a
collision-free path from the start, checked on the exact visibility legs; a draw that fails is
drawn again from the same stream). The kinds:

* ``open-water``: no obstacles.
* ``narrow-gap``: a wall across the water with one gap 0.8-1.6 m wide.
* ``u-bay``: a concave U-shaped bay (three walls) somewhere in the water.
* ``circle-field``: 30 circular rocks, 0.3-0.9 m in radius, at least 0.7 m apart.
* ``polygons``: 10 random convex polygons.
* ``spur``: the start inside a U-shaped bay; the targets on one straight ray out of its mouth,
  up to about 12 m away, beside a circular rock, so that the tour goes out and comes back
  along the same line (an out-and-back spur).
* ``comb``: a wall with several dead-end bays (the teeth of a comb) and a target at the end of
  each; the start in the open water below them.

The first five draw exactly as ``benchmarks/bench_plan_quality.py`` always has (its tables are
the same from this module).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import shapely
from shapely.geometry import Point

from ..config import Circle, Obstacle, Polygon
from ..errors import ScenarioError
from ..geometry import inflate_obstacle
from ..planning import find_legs
from ..scenario import Scenario, scenario_from_dict, scenario_to_dict

__all__ = [
    "KINDS",
    "MAX_DRAWS",
    "Kind",
    "check_request",
    "draw_scenario",
    "file_data",
    "generate",
    "scenario_data",
]

SIZE = 20.0  # m: the water is SIZE x SIZE
CLEARANCE = 0.3  # m: the planner's clearance in every generated scenario
#: How many times a draw that is not reachable (or leaves no room for the points) is redrawn.
MAX_DRAWS = 50
MAX_SEED = 2**63 - 1

Points = list[tuple[float, float]]
Draw = Callable[[np.random.Generator, int], tuple[list[Obstacle], Points]]


@dataclass(frozen=True)
class Kind:
    """A kind of scenario: how to draw its obstacles and points, and how many targets."""

    draw: Draw
    default_targets: int
    max_targets: int
    min_targets: int = 1


def _rect(x0: float, y0: float, x1: float, y1: float) -> Polygon:
    return Polygon(vertices=((x0, y0), (x1, y0), (x1, y1), (x0, y1)))


def _free_points(rng: np.random.Generator, obstacles: list[Obstacle], count: int) -> Points:
    """``count`` points drawn uniformly 0.6 m inside the walls and 0.4 m clear of obstacles."""
    blocked = shapely.union_all([inflate_obstacle(o, CLEARANCE + 0.1) for o in obstacles])
    points: Points = []
    for _ in range(1000 * count):
        p = rng.uniform(0.6, SIZE - 0.6, 2)
        if blocked.is_empty or not blocked.covers(Point(p)):
            points.append((float(p[0]), float(p[1])))
            if len(points) == count:
                return points
    raise ScenarioError(f"generate: no room for {count} points clear of the obstacles")


def _with_points(make: Callable[[np.random.Generator], list[Obstacle]]) -> Draw:
    def draw(rng: np.random.Generator, targets: int) -> tuple[list[Obstacle], Points]:
        obstacles = make(rng)
        return obstacles, _free_points(rng, obstacles, targets + 1)

    return draw


def _open_water(rng: np.random.Generator) -> list[Obstacle]:
    return []


def _narrow_gap(rng: np.random.Generator) -> list[Obstacle]:
    x = rng.uniform(8, 12)
    gap = rng.uniform(3, 17)
    width = rng.uniform(0.8, 1.6)
    return [_rect(x, 0, x + 0.5, gap - width / 2), _rect(x, gap + width / 2, x + 0.5, SIZE)]


def _u_bay(rng: np.random.Generator) -> list[Obstacle]:
    x0, y0 = rng.uniform(5, 9), rng.uniform(5, 9)
    w, h, t = rng.uniform(5, 8), rng.uniform(5, 8), 0.6
    return [
        _rect(x0, y0, x0 + w, y0 + t),
        _rect(x0 + w - t, y0, x0 + w, y0 + h),
        _rect(x0, y0 + h - t, x0 + w, y0 + h),
    ]


def _circle_field(rng: np.random.Generator) -> list[Obstacle]:
    circles: list[Circle] = []
    while len(circles) < 30:
        c = rng.uniform(1, 19, 2)
        r = rng.uniform(0.3, 0.9)
        if all(np.hypot(*(c - o.center)) > o.radius + r + 0.7 for o in circles):
            circles.append(Circle(center=(float(c[0]), float(c[1])), radius=float(r)))
    return list(circles)


def _polygons(rng: np.random.Generator) -> list[Obstacle]:
    shapes: list[Obstacle] = []
    while len(shapes) < 10:
        c = rng.uniform(2, 18, 2)
        k = int(rng.integers(3, 7))
        angles = np.sort(rng.uniform(0, 2 * np.pi, k))
        xy = c + rng.uniform(0.8, 2.0) * np.c_[np.cos(angles), np.sin(angles)]
        candidate = Polygon(vertices=tuple((float(x), float(y)) for x, y in xy))
        if shapely.Polygon(candidate.vertices).is_valid:
            shapes.append(candidate)
    return shapes


def _spur(rng: np.random.Generator, targets: int) -> tuple[list[Obstacle], Points]:
    """A bay opening east at x = 5; the start inside it and the targets on one ray through
    the middle of its mouth, so that every target is straight out from the start."""
    y = rng.uniform(6, 14)
    depth, half, t = rng.uniform(2.5, 3.5), rng.uniform(1.4, 2.0), 0.5
    x_mouth = 5.0
    bay = [
        _rect(x_mouth - depth - t, y - half - t, x_mouth, y - half),  # south wall
        _rect(x_mouth - depth - t, y - half, x_mouth - depth, y + half),  # back wall
        _rect(x_mouth - depth - t, y + half, x_mouth, y + half + t),  # north wall
    ]
    reach = rng.uniform(10, 12.5)
    angle = rng.uniform(-0.25, 0.25)
    direction = np.array([np.cos(angle), np.sin(angle)])
    mouth = np.array([x_mouth, y])
    distances = np.sort(rng.uniform(0.35, 1.0, targets)) * reach
    distances[-1] = reach
    points = [mouth - depth / 2 * direction] + [mouth + d * direction for d in distances]
    beside = rng.choice([-1.0, 1.0]) * np.array([-direction[1], direction[0]])
    along, radius = rng.uniform(0.4, 0.7) * reach, rng.uniform(0.6, 1.2)
    rock = mouth + along * direction + (radius + rng.uniform(0.9, 1.5)) * beside
    rock_circle = Circle(center=(float(rock[0]), float(rock[1])), radius=float(radius))
    return [*bay, rock_circle], [(float(p[0]), float(p[1])) for p in points]


def _comb(rng: np.random.Generator, targets: int) -> tuple[list[Obstacle], Points]:
    """``targets`` dead-end bays side by side along the north of the water, each with a target
    at its far end; the start in open water below."""
    t = 0.4
    width = (SIZE - 2.0) / targets  # the pitch of the teeth
    depth = rng.uniform(5, 8)
    y0 = SIZE - depth  # the teeth run from y0 to the north wall
    obstacles: list[Obstacle] = [
        _rect(1.0 + k * width - t / 2, y0, 1.0 + k * width + t / 2, SIZE)
        for k in range(targets + 1)
    ]
    points: Points = [(float(rng.uniform(3, SIZE - 3)), float(rng.uniform(1.5, y0 - 3)))]
    for k in range(targets):
        x = 1.0 + (k + 0.5) * width + rng.uniform(-0.15, 0.15) * (width - t)
        points.append((float(x), float(SIZE - rng.uniform(0.8, 1.2))))
    return obstacles, points


KINDS: dict[str, Kind] = {
    "open-water": Kind(_with_points(_open_water), 8, 60),
    "narrow-gap": Kind(_with_points(_narrow_gap), 7, 60),
    "u-bay": Kind(_with_points(_u_bay), 7, 60),
    "circle-field": Kind(_with_points(_circle_field), 9, 60),
    "polygons": Kind(_with_points(_polygons), 11, 60),
    "spur": Kind(_spur, 1, 4),
    "comb": Kind(_comb, 4, 6, min_targets=2),
}


def _obstacle_data(obstacle: Obstacle) -> dict[str, Any]:
    if isinstance(obstacle, Circle):
        return {"shape": "circle", "center": list(obstacle.center), "radius": obstacle.radius}
    return {"shape": "polygon", "vertices": [list(v) for v in obstacle.vertices]}


def scenario_data(
    kind: str, obstacles: list[Obstacle], points: Points, seed: int
) -> dict[str, Any]:
    """The plain data (as a scenario file holds it) of a generated scenario."""
    return {
        "name": f"{kind}-{seed}",
        "seed": seed,
        "world": {
            "bounds": [0.0, 0.0, SIZE, SIZE],
            "obstacles": [_obstacle_data(o) for o in obstacles],
        },
        "mission": {"start": list(points[0]), "targets": [list(p) for p in points[1:]]},
        "planner": {"clearance": CLEARANCE},
    }


def _reachable(scenario: Scenario) -> bool:
    """Whether the planner's legs reach every target from the start."""
    _, legs = find_legs(scenario)
    return bool(np.isfinite(legs.legs.lengths[0]).all())


#: What a generated scenario's file holds (the rest is every setting's default).
FILE_KEYS = ("name", "seed", "world", "mission")


def file_data(scenario: Scenario) -> dict[str, Any]:
    """The plain data ``shoal generate`` writes for a generated scenario: its name, seed,
    world, mission and planner clearance; reading it gives ``scenario`` back."""
    data = scenario_to_dict(scenario)
    return {
        **{key: data[key] for key in FILE_KEYS},
        "planner": {"clearance": data["planner"]["clearance"]},
    }


def draw_scenario(kind: str, rng: np.random.Generator, targets: int, seed: int) -> Scenario:
    """A validated, reachable scenario of ``kind`` drawn from ``rng``; ``seed`` is its own
    (its planner's). Draws that are invalid or unreachable are drawn again, up to
    :data:`MAX_DRAWS` times."""
    for _ in range(MAX_DRAWS):
        obstacles, points = KINDS[kind].draw(rng, targets)
        try:
            scenario = scenario_from_dict(
                scenario_data(kind, obstacles, points, seed), source=f"generate {kind}"
            )
        except ScenarioError:
            continue
        if _reachable(scenario):
            return scenario
    raise ScenarioError(f"generate {kind}: no reachable scenario in {MAX_DRAWS} draws")


def check_request(kind: str, seed: int, targets: int | None) -> int:
    """Check a request before any work; returns the number of targets to draw."""
    if kind not in KINDS:
        raise ScenarioError(f"generate: unknown kind {kind!r}; the kinds are {', '.join(KINDS)}")
    if not 0 <= seed <= MAX_SEED:
        raise ScenarioError(f"generate {kind}: --seed must be 0..2^63-1, got {seed}")
    spec = KINDS[kind]
    count = spec.default_targets if targets is None else targets
    if not spec.min_targets <= count <= spec.max_targets:
        raise ScenarioError(
            f"generate {kind}: --targets must be {spec.min_targets}..{spec.max_targets} for "
            f"this kind, got {count}"
        )
    return count


def generate(kind: str, seed: int = 0, targets: int | None = None) -> Scenario:
    """A fresh scenario of ``kind`` (see the module's list), drawn from ``seed``.

    Parameters
    ----------
    kind : str
        One of :data:`KINDS`.
    seed : int
        Seeds both the drawing and the scenario's planner; the same seed gives the same
        scenario.
    targets : int, optional
        How many targets (the kind's default if not given; a spur's targets lie on one ray, a
        comb has a bay per target).

    Raises
    ------
    ScenarioError
        For an unknown kind, a seed or a number of targets out of range (one line).
    """
    count = check_request(kind, seed, targets)
    return draw_scenario(kind, np.random.default_rng(seed), count, seed)
