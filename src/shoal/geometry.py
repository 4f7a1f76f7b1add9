"""Obstacles, walls and the free space a fish's path may use.

Circles are kept exact for distance checks and approximated *from outside* by polygons for
planning: a circle of radius ``r`` inflated by the clearance ``c`` becomes a polygon whose every
edge lies at least ``r + c`` from the centre, so a path that avoids the polygon keeps the
clearance from the true circle. Polygons are inflated the same way (a round buffer whose radius is
raised so that its chords, not its vertices, sit at distance ``c``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import shapely
from numpy.typing import NDArray
from shapely.geometry import Point
from shapely.geometry import Polygon as ShapelyPolygon
from shapely.geometry.base import BaseGeometry

from .config import Circle, Obstacle, Polygon

__all__ = [
    "Circle",
    "FreeSpace",
    "Obstacle",
    "Polygon",
    "build_free_space",
    "inflate_obstacle",
    "path_clearance",
]

Bounds = tuple[float, float, float, float]

# A tiny extra margin on every inflation, so that floating-point rounding in the planner's
# geometry can never put a path a hair closer than the clearance the user asked for.
_SAFETY = 1e-9


def _outer_buffer(
    geometry: BaseGeometry, distance: float, segments: int, spread: float
) -> BaseGeometry:
    """Buffer ``geometry`` by ``distance`` so that the result contains the exact offset region.

    shapely approximates each round join with chords whose end points lie on the offset circle,
    each spanning at most ``spread`` quarter-turn quanta ``pi / (2 quad_segs)``; raising the
    radius by ``1 / cos(spread * pi / (4 quad_segs))`` moves every chord out to ``distance``.
    A full circle's chords span exactly one quantum; GEOS rounds the number of chords of a
    polygon's corner, so there a chord may span up to 1.5 quanta (2 is used, to be safe).
    """
    quad_segs = max(1, segments // 4)
    radius = distance / math.cos(spread * math.pi / (4 * quad_segs))
    return geometry.buffer(radius * (1 + _SAFETY) + _SAFETY, quad_segs=quad_segs)


def inflate_obstacle(obstacle: Obstacle, clearance: float, segments: int = 32) -> BaseGeometry:
    """The region a point path must avoid to keep ``clearance`` from ``obstacle``.

    Parameters
    ----------
    obstacle : Circle or Polygon
    clearance : float
        Least distance to keep, in world units (>= 0).
    segments : int
        Chords per full turn of a round edge; more is closer to the true shape and slower.
    """
    if isinstance(obstacle, Circle):
        return _outer_buffer(Point(obstacle.center), obstacle.radius + clearance, segments, 1.0)
    polygon = ShapelyPolygon(obstacle.vertices)
    if clearance <= 0.0:
        return polygon
    return _outer_buffer(polygon, clearance, segments, 2.0)


def path_clearance(
    waypoints: NDArray[np.float64], bounds: Bounds, obstacles: Sequence[Obstacle]
) -> float:
    """Least distance of the polyline ``waypoints`` to any of ``obstacles`` or the walls.

    Computed from the exact obstacle shapes with shapely (not from the planner's inflated
    polygons), so it is an independent check of the clearance a plan keeps.
    """
    waypoints = np.asarray(waypoints, dtype=float).reshape(-1, 2)
    xmin, ymin, xmax, ymax = bounds
    # The walls bound a convex box: a segment inside it is closest to a wall at an end point.
    least = float(
        np.min(
            np.stack(
                [
                    waypoints[:, 0] - xmin,
                    xmax - waypoints[:, 0],
                    waypoints[:, 1] - ymin,
                    ymax - waypoints[:, 1],
                ]
            )
        )
    )
    if len(waypoints) >= 2:
        line = shapely.linestrings(waypoints)
    else:
        line = shapely.points(waypoints[0])
    for obstacle in obstacles:
        if isinstance(obstacle, Circle):
            distance = shapely.distance(line, Point(obstacle.center)) - obstacle.radius
        else:
            distance = shapely.distance(line, ShapelyPolygon(obstacle.vertices))
        least = min(least, float(distance))
    return least


@dataclass(frozen=True)
class FreeSpace:
    """The water a point path may use: the box shrunk by the clearance, minus inflated obstacles.

    Attributes
    ----------
    region : shapely geometry
        The free region (Polygon or MultiPolygon), prepared for fast repeated predicates.
    blocked : shapely geometry
        The union of the inflated obstacles (may be empty).
    box : tuple of float
        ``(xmin, ymin, xmax, ymax)`` of the walls shrunk by the clearance.
    """

    region: Any
    blocked: Any
    box: tuple[float, float, float, float]

    def contains_points(self, points: NDArray[np.float64]) -> NDArray[np.bool_]:
        """True for each point of ``points`` (shape ``(n, 2)``) in the closed free region."""
        points = np.asarray(points, dtype=float).reshape(-1, 2)
        return np.asarray(shapely.covers(self.region, shapely.points(points)), dtype=bool)

    def segments_free(
        self, starts: NDArray[np.float64], ends: NDArray[np.float64]
    ) -> NDArray[np.bool_]:
        """True for each segment ``starts[i] -> ends[i]`` that lies wholly in the free region."""
        starts = np.asarray(starts, dtype=float).reshape(-1, 2)
        ends = np.asarray(ends, dtype=float).reshape(-1, 2)
        if len(starts) == 0:
            return np.zeros(0, dtype=bool)
        coords = np.stack([starts, ends], axis=1)
        lines = shapely.linestrings(coords)
        return np.asarray(shapely.covers(self.region, lines), dtype=bool)


def build_free_space(
    bounds: Bounds, obstacles: Sequence[Obstacle], clearance: float, segments: int = 32
) -> FreeSpace:
    """Inflate every obstacle and the walls by ``clearance`` and return the free region."""
    xmin, ymin, xmax, ymax = bounds
    box = (xmin + clearance, ymin + clearance, xmax - clearance, ymax - clearance)
    box_polygon = shapely.box(*box)
    inflated = [inflate_obstacle(o, clearance, segments) for o in obstacles]
    blocked = shapely.union_all(inflated) if inflated else ShapelyPolygon()
    region = box_polygon.difference(blocked) if inflated else box_polygon
    shapely.prepare(region)
    return FreeSpace(region=region, blocked=blocked, box=box)
