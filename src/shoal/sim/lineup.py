"""Where the school starts: the direction it lines up in behind the start, and where each
follower waits until its slot is clear. Both are found once, before the first step."""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import shapely
from numpy.typing import NDArray

from ..errors import ScenarioError
from ..fish import FishParams
from ..formation import Formation
from .bundles import FloatArray, IntArray
from .trail import Trail
from .world import ObstacleArrays, segment_clear

__all__ = ["line_up", "parking", "settling_time"]


def line_up(
    trail: Trail, formation: Formation, fish: FishParams, world: ObstacleArrays, keep: float
) -> FloatArray:
    """The direction in which the school lines up behind the start: straight back from the
    path's first segment if that water is clear, else the nearest clear direction (turning
    away from straight back in steps of 15 degrees), so that no follower starts on the path
    ahead of the leader."""
    reach = float(np.max(formation.trail_distances())) + fish.length
    steps = np.linspace(0.0, reach, 32)[1:]
    base = math.atan2(trail.back[1], trail.back[0])
    for turn in np.radians([0, 15, -15, 30, -30, 45, -45, 60, -60, 75, -75, 90, -90]):
        direction = np.array([math.cos(base + turn), math.sin(base + turn)])
        line = trail.points[0] + steps[:, None] * direction
        if np.min(world.gaps(line)[0]) >= keep:
            return direction
    return trail.back


def parking(
    trail: Trail,
    slots: FloatArray,
    rank: IntArray,
    fish: FishParams,
    world: ObstacleArrays,
    keep: float,
    spacing: float,
    drift: Callable[[FloatArray], FloatArray] | None = None,
) -> FloatArray:
    """Where each follower waits at the start: its first slot if that water is clear and in
    view of the start, else the nearest such point of a lattice around the start that keeps
    off the path and off the fish already placed (followers placed in their order in the
    school).

    Clear water keeps ``keep`` from every obstacle and wall; in moving water, where it can, so
    does all the way a fish starting there at rest may be carried before it holds its place,
    ``drift(points)`` (k, 2) (the water's velocity there times :func:`settling_time`;
    measured, followers parked 7 cm from a wall the water ran onto at 0.13 m/s touched it in
    their first second).

    The lattice is spaced by the formation's ``spacing``; where that leaves a follower without
    a place (a wide formation in narrow water), by the least separation of two fish; where
    even that leaves one without a place in moving water, the school is placed as in still
    water. A school that still cannot be placed is refused before any step
    (:class:`~shoal.errors.ScenarioError`)."""
    least = 2 * fish.radius + 2 * (keep - fish.radius)
    shapes = _obstacle_shapes(world)
    separations = [max(least, spacing)] + ([least] if spacing > least else [])
    for carried in [drift, None] if drift is not None else [None]:  # then as in still water
        clear = _clear_water(world, keep, carried)
        for separation in separations:
            out, placed = _place(trail, slots, rank, clear, shapes, keep, separation)
            if placed.all():
                return out
    k = int(np.flatnonzero(~placed)[0])
    x, y = slots[k]
    raise ScenarioError(
        f"formation: follower {k + 1} has no place to wait at the start: its slot ({x:g}, "
        f"{y:g}) is not clear water or is taken, and no clear water near the start keeps "
        f"{least:g} from the path and the followers placed before it (fewer followers, a "
        "smaller spacing or more room around the start)"
    )


def _clear_water(
    world: ObstacleArrays, keep: float, drift: Callable[[FloatArray], FloatArray] | None
) -> Callable[[FloatArray], NDArray[np.bool_]]:
    """Whether each of some points (k, 2) keeps ``keep`` from every obstacle and wall, and
    (unless ``drift`` is None) so does the segment from it to it plus ``drift(points)``."""

    def clear(points: FloatArray) -> NDArray[np.bool_]:
        result: NDArray[np.bool_] = world.gaps(points)[0] >= keep
        if drift is not None:
            ends = points + drift(points)
            for k in np.flatnonzero(result):
                x, y = points[k]
                result[k] = segment_clear(x, y, ends[k, 0], ends[k, 1], keep, world)
        return result

    return clear


def _in_view(
    start: FloatArray, points: FloatArray, shapes: shapely.Geometry | None, keep: float
) -> NDArray[np.bool_]:
    """Whether each of ``points`` can be swum to from ``start`` in a straight line that keeps
    ``keep`` from every obstacle (``shapes``, :func:`_obstacle_shapes`). A place behind a wall
    is clear water but no place to wait: measured, a school lined up into the back of a bay
    was parked behind it, and took 40 s round the bay to reach the path. The walls need no
    check: both ends keep ``keep`` from them, and so does every point between (the water less
    ``keep`` is a rectangle)."""
    if shapes is None:
        return np.ones(len(points), dtype=bool)
    ends = np.stack([np.broadcast_to(start, points.shape), points], axis=1)
    clear: NDArray[np.bool_] = shapely.distance(shapely.linestrings(ends), shapes) >= keep
    return clear


def _obstacle_shapes(world: ObstacleArrays) -> shapely.Geometry | None:
    """The obstacles of ``world`` as one shapely geometry (circles as 128-gons inside them, a
    few ten-thousandths of the radius short), or None if there are none."""
    circles = [shapely.Point(x, y).buffer(r, quad_segs=32) for x, y, r in world.circles]
    polygons = [
        shapely.Polygon(world.edges[world.edge_owner == k, :2])
        for k in range(len(world.polygon_index))
    ]
    shapes = circles + polygons
    return shapely.union_all(shapes) if shapes else None


def _place(
    trail: Trail,
    slots: FloatArray,
    rank: IntArray,
    clear_water: Callable[[FloatArray], NDArray[np.bool_]],
    shapes: shapely.Geometry | None,
    keep: float,
    separation: float,
) -> tuple[FloatArray, NDArray[np.bool_]]:
    """:func:`parking` on a lattice spaced by ``separation``: the places, and which
    followers got one (a slot, or a lattice point, in ``clear_water``)."""
    reach = separation * (4 + 2 * math.sqrt(len(slots)))
    enough = separation * (1.0 - 1e-9)  # a slot exactly ``spacing`` from another is fine
    ticks = np.arange(-reach, reach + 1e-9, separation)
    gx, gy = np.meshgrid(ticks, ticks)
    lattice = trail.points[0] + np.stack([gx.ravel(), gy.ravel()], axis=1)
    line = (
        shapely.LineString(trail.points)
        if len(trail.points) > 1
        else shapely.Point(trail.points[0])
    )
    off_path = shapely.distance(shapely.points(lattice), line) >= separation
    start = trail.points[0]
    clear = off_path & clear_water(lattice)
    clear[clear] = _in_view(start, lattice[clear], shapes, keep)  # only clear water is looked at
    candidates = lattice[clear]
    slot_clear = clear_water(slots)
    slot_clear[slot_clear] = _in_view(start, slots[slot_clear], shapes, keep)
    # distance from each candidate, and from each slot, to the nearest fish placed so far
    to_candidates = np.hypot(*(candidates - trail.points[0]).T)
    to_slots = np.hypot(*(slots - trail.points[0]).T)
    out = slots.copy()
    placed = np.ones(len(slots), dtype=bool)
    unseen: list[int] = []  # followers placed since to_candidates last took them in
    for k in np.argsort(rank[1:], kind="stable"):
        if not (slot_clear[k] and to_slots[k] >= enough):
            for j in unseen:  # (the same minimums in the same order: taken in when needed)
                to_candidates = np.minimum(to_candidates, np.hypot(*(candidates - out[j]).T))
            unseen.clear()
            free = to_candidates >= enough
            if free.any():
                pool = np.flatnonzero(free)
                out[k] = candidates[pool[np.argmin(np.hypot(*(candidates[pool] - slots[k]).T))]]
            else:
                placed[k] = False
        unseen.append(k)
        to_slots = np.minimum(to_slots, np.hypot(*(slots - out[k]).T))
    return out, placed


def settling_time(fish: FishParams) -> float:
    """How long a fish at rest, facing anywhere, takes to hold its place in moving water, at
    most: turning half round at its top yaw rate (reached after its yaw lag), then its speed
    lag, ``tau_w + pi / r_max + tau_v`` (the water carries it meanwhile, at the water's speed
    at most)."""
    return fish.turn_time_constant + math.pi / fish.max_turn_rate + fish.speed_time_constant
