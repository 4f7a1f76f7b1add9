"""Travel through moving water: ground speed along a course, the heading that holds it, and
the time a straight segment or a polyline takes.

A fish that swims at speed V through water moving at c, and wants to go along the unit
direction d over the ground, heads so that its velocity through the water plus c points along
d. Its ground speed is then the positive root g of |g d - c| = V::

    g = c . d + sqrt(V^2 - |c x d|^2)

(Garau et al. 2005, eq. 3; Soulignac 2011). Where ``|c x d| > V`` or g <= 0 the course cannot
be held: the water carries the fish off it faster than it can swim, and the time is infinite.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from .fields import CurrentField

__all__ = ["crab_heading", "ground_speed", "path_time", "segment_times"]

FloatArray = NDArray[np.float64]

#: Sub-segments per grid spacing when a segment's time is integrated.
SAMPLES_PER_SPACING = 2


def ground_speed(current: FloatArray, direction: FloatArray, water_speed: float) -> FloatArray:
    """g = c . d + sqrt(V^2 - |c x d|^2) for each row (see the module); 0 where the course
    cannot be held.

    Parameters
    ----------
    current : (n, 2)
        The water's velocity c.
    direction : (n, 2)
        Unit courses d over the ground.
    water_speed : float
        V, the fish's speed through the water.
    """
    along = current[:, 0] * direction[:, 0] + current[:, 1] * direction[:, 1]
    across = current[:, 0] * direction[:, 1] - current[:, 1] * direction[:, 0]
    room = water_speed * water_speed - across * across
    speed = along + np.sqrt(np.maximum(room, 0.0))
    return np.where((room >= 0.0) & (speed > 0.0), speed, 0.0)


def crab_heading(current: FloatArray, direction: FloatArray, water_speed: float) -> FloatArray:
    """The heading (rad) through the water that holds each course d: the angle of g d - c.
    Where the course cannot be held, the heading straight along d."""
    speed = ground_speed(current, direction, water_speed)
    through_water = speed[:, None] * direction - current
    held = speed > 0.0
    return np.where(
        held,
        np.arctan2(through_water[:, 1], through_water[:, 0]),
        np.arctan2(direction[:, 1], direction[:, 0]),
    )


def segment_times(
    field: CurrentField, start: FloatArray, end: FloatArray, water_speed: float, step: float
) -> FloatArray:
    """The time to swim each straight segment start -> end at ``water_speed`` through the
    water: the integral of ds / g along it, by the midpoint rule on pieces no longer than
    ``step`` (exact for a uniform current); inf where the course cannot be held somewhere.

    Parameters
    ----------
    field : CurrentField
        The current (taken at t = 0: plans are made on the steady field).
    start, end : (n, 2)
    water_speed : float
    step : float
        The longest piece, in world units.
    """
    start = np.asarray(start, dtype=float).reshape(-1, 2)
    end = np.asarray(end, dtype=float).reshape(-1, 2)
    delta = end - start
    length = np.hypot(delta[:, 0], delta[:, 1])
    times = np.zeros(len(start))
    moving = length > 0.0
    if not moving.any():
        return times
    pieces = np.maximum(1, np.ceil(length[moving] / step)).astype(np.int64)
    owner = np.repeat(np.flatnonzero(moving), pieces)
    first = np.concatenate([[0], np.cumsum(pieces)[:-1]])
    within = np.arange(int(pieces.sum())) - np.repeat(first, pieces)
    fraction = (within + 0.5) / np.repeat(pieces, pieces)
    midpoints = start[owner] + fraction[:, None] * delta[owner]
    direction = delta[owner] / length[owner, None]
    speed = ground_speed(field(midpoints, 0.0), direction, water_speed)
    with np.errstate(divide="ignore"):
        piece_time = np.where(
            speed > 0.0, (length[owner] / np.repeat(pieces, pieces)) / speed, math.inf
        )
    np.add.at(times, owner, piece_time)
    return times


def path_time(field: CurrentField, path: FloatArray, water_speed: float, step: float) -> float:
    """The time to swim the polyline ``path`` (k, 2), as :func:`segment_times` summed."""
    path = np.asarray(path, dtype=float).reshape(-1, 2)
    if len(path) < 2:
        return 0.0
    return float(segment_times(field, path[:-1], path[1:], water_speed, step).sum())
