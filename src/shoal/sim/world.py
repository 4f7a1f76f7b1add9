"""Obstacles and walls as flat arrays, for exact distances in compiled code.

The simulation asks, thousands of times a step, how far a point is from the nearest obstacle
or wall. :class:`ObstacleArrays` holds the world in the form compiled code reads (circles as
rows x, y, r; polygons as their edges), and :func:`point_gap` answers for one point exactly:
the distance to the nearest circle, polygon edge or wall, negative (or -1e-12) inside.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, NamedTuple

import numba
import numpy as np
from numpy.typing import NDArray

from ..compiling import hypot, inner_kernel
from ..geometry import Circle, Obstacle

if TYPE_CHECKING:
    from ..scenario import Scenario

__all__ = [
    "ObstacleArrays",
    "gap_gradient",
    "nearest_on_edge",
    "obstacle_distances",
    "obstacle_gaps",
    "point_gap",
]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


class ObstacleArrays(NamedTuple):
    """A world's obstacles and walls, flattened: the bundle every compiled kernel takes whole.

    Attributes
    ----------
    circles : (C, 3)
        x, y, r of every circular obstacle.
    circle_index : (C,)
        The obstacle number (in the scenario) of each circle.
    edges : (E, 4)
        x0, y0, x1, y1 of every polygon edge.
    edge_owner : (E,)
        The polygon (0..P-1) each edge belongs to.
    polygon_index : (P,)
        The obstacle number of each polygon.
    bounds : (4,)
        xmin, ymin, xmax, ymax of the walls.
    """

    circles: FloatArray
    circle_index: IntArray
    edges: FloatArray
    edge_owner: IntArray
    polygon_index: IntArray
    bounds: FloatArray

    @classmethod
    def build(cls, bounds: tuple[float, ...], obstacles: tuple[Obstacle, ...]) -> ObstacleArrays:
        """The arrays of ``obstacles`` inside the walls ``bounds`` (xmin, ymin, xmax, ymax)."""
        circles: list[tuple[float, float, float]] = []
        circle_index: list[int] = []
        edges: list[FloatArray] = []
        owner: list[int] = []
        polygon_index: list[int] = []
        for k, obstacle in enumerate(obstacles):
            if isinstance(obstacle, Circle):
                circles.append((*obstacle.center, obstacle.radius))
                circle_index.append(k)
            else:
                v = np.asarray(obstacle.vertices, dtype=float)
                edges.append(np.hstack([v, np.roll(v, -1, axis=0)]))
                owner.extend([len(polygon_index)] * len(v))
                polygon_index.append(k)
        return cls(
            circles=np.asarray(circles, dtype=float).reshape(-1, 3),
            circle_index=np.asarray(circle_index, dtype=np.int64),
            edges=np.vstack(edges) if edges else np.zeros((0, 4)),
            edge_owner=np.asarray(owner, dtype=np.int64),
            polygon_index=np.asarray(polygon_index, dtype=np.int64),
            bounds=np.asarray(bounds, dtype=float),
        )

    @property
    def n_polygons(self) -> int:
        return len(self.polygon_index)

    def gaps(self, points: FloatArray) -> tuple[FloatArray, IntArray]:
        """Distance of each point to the nearest obstacle or wall, and what that is (see
        :func:`point_gap`)."""
        points = np.ascontiguousarray(points, dtype=float).reshape(-1, 2)
        gaps = np.empty(len(points))
        which = np.empty(len(points), dtype=np.int64)
        obstacle_gaps(points, self, gaps, which)
        return gaps, which

    def describe(self, which: int) -> str:
        """``"wall"`` or ``"obstacle k"`` for a ``which`` of :func:`point_gap`."""
        if which < 0:
            return "wall"
        n_circles = len(self.circles)
        if which < n_circles:
            return f"obstacle {int(self.circle_index[which])}"
        return f"obstacle {int(self.polygon_index[self.edge_owner[which - n_circles]])}"


@numba.njit(cache=True, inline="always")
def nearest_on_edge(
    x: float, y: float, edges: FloatArray, e: int
) -> tuple[float, float, float]:  # pragma: no cover - compiled
    """The point of polygon edge ``e`` (a row x0, y0, x1, y1 of ``edges``) nearest to (x, y),
    and its distance."""
    x0, y0, x1, y1 = edges[e, 0], edges[e, 1], edges[e, 2], edges[e, 3]
    dx, dy = x1 - x0, y1 - y0
    length2 = dx * dx + dy * dy
    t = ((x - x0) * dx + (y - y0) * dy) / length2 if length2 > 0 else 0.0
    t = min(max(t, 0.0), 1.0)
    px, py = x0 + t * dx, y0 + t * dy
    return px, py, hypot(x - px, y - py)


@inner_kernel
def point_gap(x: float, y: float, world: ObstacleArrays) -> tuple[float, int]:  # pragma: no cover
    """Exact distance from (x, y) to the nearest obstacle or wall of ``world``, and which it is.

    Negative inside a circle or outside the walls; -1e-12 inside a polygon (even-odd rule over
    its edges). The second value is -1 for a wall, c for circle c, C + e for polygon edge e.
    """
    circles, edges, edge_owner, bounds = world.circles, world.edges, world.edge_owner, world.bounds
    best = min(x - bounds[0], bounds[2] - x, y - bounds[1], bounds[3] - y)
    nearest = -1
    n_circles = circles.shape[0]
    for c in range(n_circles):
        d = hypot(x - circles[c, 0], y - circles[c, 1]) - circles[c, 2]
        if d < best:
            best = d
            nearest = c
    inside = False  # inside the polygon being read (even-odd rule over its edges)
    first_edge = 0
    for e in range(edges.shape[0]):
        if e > 0 and edge_owner[e] != edge_owner[e - 1]:
            if inside:  # nothing outside that polygon can be nearer
                break
            first_edge = e
        d = nearest_on_edge(x, y, edges, e)[2]
        if d < best:
            best = d
            nearest = n_circles + e
        x0, y0, x1, y1 = edges[e, 0], edges[e, 1], edges[e, 2], edges[e, 3]
        if (y0 > y) != (y1 > y) and x < x0 + (y - y0) * (x1 - x0) / (y1 - y0):
            inside = not inside
    if inside:
        best = min(best, -1e-12)
        nearest = n_circles + first_edge
    return best, nearest


@numba.njit(cache=True)
def segment_clear(
    x0: float, y0: float, x1: float, y1: float, keep: float, world: ObstacleArrays
) -> bool:  # pragma: no cover - compiled
    """Whether the segment from (x0, y0) to (x1, y1) keeps ``keep`` from everything in
    ``world``, looked at by sphere tracing: from a point ``gap`` from the nearest thing, the
    next ``gap - keep`` of the segment is clear (the distance field is 1-Lipschitz), and the
    walk steps at least a quarter of ``keep`` (so a stretch passing closer than that by less
    than a sixteenth of ``keep`` may be missed)."""
    length = hypot(x1 - x0, y1 - y0)
    done = 0.0
    while True:
        t = min(done / length, 1.0) if length > 0.0 else 1.0
        gap = point_gap(x0 + t * (x1 - x0), y0 + t * (y1 - y0), world)[0]
        if gap < keep:
            return False
        if t >= 1.0:
            return True
        done += max(gap - keep, 0.25 * keep)


@inner_kernel
def gap_gradient(
    x: float, y: float, here: float, step: float, world: ObstacleArrays
) -> tuple[float, float]:  # pragma: no cover - compiled
    """Forward differences over ``step`` of the distance field at (x, y), whose value there is
    ``here``: the way out of the nearest obstacle's or wall's reach (not normalised)."""
    gap_x = point_gap(x + step, y, world)[0]
    gap_y = point_gap(x, y + step, world)[0]
    return gap_x - here, gap_y - here


@numba.njit(cache=True)
def obstacle_gaps(
    points: FloatArray, world: ObstacleArrays, gaps: FloatArray, which: IntArray
) -> None:  # pragma: no cover - compiled
    """:func:`point_gap` of every row of ``points``, into ``gaps`` and ``which``."""
    for i in range(points.shape[0]):
        gaps[i], which[i] = point_gap(points[i, 0], points[i, 1], world)


def obstacle_distances(scenario: Scenario, points: FloatArray) -> FloatArray:
    """Exact distance from each point to the nearest obstacle or wall of ``scenario``
    (negative inside a circle, about zero inside a polygon)."""
    world = ObstacleArrays.build(scenario.world.bounds, scenario.world.obstacles)
    return world.gaps(points)[0]
