"""Simulating the school: the leader swims the plan, the followers keep formation.

Fixed step ``dt``; all fish are advanced together as arrays by :func:`shoal.fish.step`, and the
whole run is recorded in preallocated arrays. Each step:

1. the leader's command from pure pursuit along the plan's waypoints (it must pass within
   ``target_radius`` of each target in order before it may look past it);
2. each follower's slot, from its reference fish; with ``safety`` on, a slot that falls within
   the fish radius plus the safety margin of an obstacle or wall is squeezed towards the
   leader's trail (the planned path behind the leader, which keeps the path clearance) until it
   is clear: the formation narrows to single file where the water is narrow, and widens again;
3. the controller's commands for all followers at once, quantised to gears on a gear-driven fish;
4. the fish model's step, then exact collision checks: fish are discs of radius ``radius``;
   touching an obstacle, a wall or another fish is a collision.

The status is ``completed`` (the leader is back at the end of the plan), ``timeout`` or
``collision`` (the run goes on after a collision, so that all of it can be seen; every new
contact is counted).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numba
import numpy as np
import shapely
from numpy.typing import NDArray

from .controllers import CONTROLLERS, Controller, Observation
from .fish import FishParams, command_to_gears, gears_to_command, step
from .formation import Formation
from .geometry import Circle, Obstacle
from .planning import Plan
from .scenario import Scenario

__all__ = ["SimulationResult", "obstacle_distances", "simulate"]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


@dataclass(frozen=True)
class SimulationResult:
    """A whole run, recorded at every step.

    Attributes
    ----------
    times : (T,)
    poses : (T, n, 3)
        x, y, heading of every fish (0 = the leader).
    speeds, turn_rates : (T, n)
        Actual forward speed and yaw rate.
    speed_gears, direction_gears : (T, n) int
        The gears each fish was driven with (for a continuously driven fish: the nearest).
    reference_poses : (T, m, 3)
        The virtual leader each follower kept its slot from, at each step.
    desired_distance, desired_bearing : (T, m)
        The slot (l_d, psi_d) each follower was asked to hold from it (after the safety layer).
    status : {"completed", "timeout", "collision"}
    collisions : list of (time, fish, what)
        Every new contact: ``what`` is ``"obstacle k"``, ``"wall"`` or ``"fish j"``.
    target_times : (n_targets,)
        When the leader passed each point of the plan's order after the start (NaN if never).
    formation : Formation
    fish : FishParams
    """

    times: FloatArray
    poses: FloatArray
    speeds: FloatArray
    turn_rates: FloatArray
    speed_gears: IntArray
    direction_gears: IntArray
    reference_poses: FloatArray
    desired_distance: FloatArray
    desired_bearing: FloatArray
    status: str
    collisions: list[tuple[float, int, str]]
    target_times: FloatArray
    formation: Formation
    fish: FishParams


# ---------------------------------------------------------------------------------------------
# Obstacles as arrays, for exact distances in compiled code


@dataclass(frozen=True)
class _ObstacleArrays:
    circles: FloatArray  # (C, 3): x, y, r
    circle_index: IntArray  # obstacle index of each circle
    edges: FloatArray  # (E, 4): x0, y0, x1, y1 of every polygon edge
    edge_owner: IntArray  # polygon number (0..P-1) of each edge
    polygon_index: IntArray  # obstacle index of each polygon
    bounds: FloatArray  # xmin, ymin, xmax, ymax


def _obstacle_arrays(bounds: tuple[float, ...], obstacles: tuple[Obstacle, ...]) -> _ObstacleArrays:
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
            w = np.roll(v, -1, axis=0)
            edges.append(np.hstack([v, w]))
            owner.extend([len(polygon_index)] * len(v))
            polygon_index.append(k)
    return _ObstacleArrays(
        circles=np.asarray(circles, dtype=float).reshape(-1, 3),
        circle_index=np.asarray(circle_index, dtype=np.int64),
        edges=np.vstack(edges) if edges else np.zeros((0, 4)),
        edge_owner=np.asarray(owner, dtype=np.int64),
        polygon_index=np.asarray(polygon_index, dtype=np.int64),
        bounds=np.asarray(bounds, dtype=float),
    )


@numba.njit(cache=True)
def _obstacle_gaps(
    points: FloatArray,
    circles: FloatArray,
    edges: FloatArray,
    edge_owner: IntArray,
    n_polygons: int,
    bounds: FloatArray,
    gaps: FloatArray,
    which: IntArray,
) -> None:  # pragma: no cover - compiled
    """Exact distance of each point to the nearest obstacle or wall (negative inside).

    ``which`` gets the nearest thing: -1 a wall, c for circle c, C + p for polygon p.
    """
    n_circles = circles.shape[0]
    inside = np.zeros(n_polygons, dtype=np.bool_)
    for i in range(points.shape[0]):
        x, y = points[i, 0], points[i, 1]
        best = min(x - bounds[0], bounds[2] - x, y - bounds[1], bounds[3] - y)
        nearest = -1
        for c in range(n_circles):
            d = math.hypot(x - circles[c, 0], y - circles[c, 1]) - circles[c, 2]
            if d < best:
                best = d
                nearest = c
        inside[:] = False
        for e in range(edges.shape[0]):
            x0, y0, x1, y1 = edges[e, 0], edges[e, 1], edges[e, 2], edges[e, 3]
            dx, dy = x1 - x0, y1 - y0
            length2 = dx * dx + dy * dy
            t = ((x - x0) * dx + (y - y0) * dy) / length2 if length2 > 0 else 0.0
            t = min(max(t, 0.0), 1.0)
            d = math.hypot(x - (x0 + t * dx), y - (y0 + t * dy))
            p = edge_owner[e]
            if d < best:
                best = d
                nearest = n_circles + p
            if (y0 > y) != (y1 > y) and x < x0 + (y - y0) * dx / dy:
                inside[p] = not inside[p]
        for p in range(n_polygons):
            if inside[p]:
                best = -1e-12 if best > 0 else best
                nearest = n_circles + p
        gaps[i] = best
        which[i] = nearest


@numba.njit(cache=True)
def _closest_pair(points: FloatArray) -> tuple[float, int, int]:  # pragma: no cover
    best = np.inf
    a = b = -1
    n = points.shape[0]
    for i in range(n):
        for j in range(i + 1, n):
            d = math.hypot(points[i, 0] - points[j, 0], points[i, 1] - points[j, 1])
            if d < best:
                best, a, b = d, i, j
    return best, a, b


@numba.njit(cache=True)
def _new_contacts(
    points: FloatArray, limit: float, touching: NDArray[np.bool_], found: IntArray
) -> int:  # pragma: no cover - compiled
    """Pairs of fish closer than ``limit`` that were not touching the step before.

    ``touching`` (n, n) is updated in place; the new pairs go to ``found`` (rows i < j) and
    their number is returned.
    """
    n = points.shape[0]
    count = 0
    for i in range(n):
        for j in range(i + 1, n):
            now = math.hypot(points[i, 0] - points[j, 0], points[i, 1] - points[j, 1]) <= limit
            if now and not touching[i, j] and count < found.shape[0]:
                found[count, 0] = i
                found[count, 1] = j
                count += 1
            touching[i, j] = now
    return count


class _Distances:
    """Distance from points to the nearest obstacle or wall, exact (compiled)."""

    def __init__(self, arrays: _ObstacleArrays) -> None:
        self.arrays = arrays
        self.n_polygons = len(arrays.polygon_index)

    def __call__(self, points: FloatArray) -> tuple[FloatArray, IntArray]:
        points = np.ascontiguousarray(points, dtype=float).reshape(-1, 2)
        gaps = np.empty(len(points))
        which = np.empty(len(points), dtype=np.int64)
        a = self.arrays
        _obstacle_gaps(
            points, a.circles, a.edges, a.edge_owner, self.n_polygons, a.bounds, gaps, which
        )
        return gaps, which

    def describe(self, which: int) -> str:
        if which < 0:
            return "wall"
        n_circles = len(self.arrays.circles)
        if which < n_circles:
            return f"obstacle {int(self.arrays.circle_index[which])}"
        return f"obstacle {int(self.arrays.polygon_index[which - n_circles])}"


def obstacle_distances(scenario: Scenario, points: FloatArray) -> FloatArray:
    """Exact distance from each point to the nearest obstacle or wall of ``scenario``
    (negative inside a circle, about zero inside a polygon)."""
    return _Distances(_obstacle_arrays(scenario.world.bounds, scenario.world.obstacles))(points)[0]


# ---------------------------------------------------------------------------------------------
# The leader's path


@dataclass(frozen=True)
class _Path:
    """The plan's polyline with arc length, extended behind its start for the followers."""

    points: FloatArray
    arc: FloatArray
    visit_index: IntArray  # row of ``points`` of each point of the order after the start
    visit_arc: FloatArray  # and its arc length
    back: FloatArray  # unit vector: before the start the path goes straight on this way

    @classmethod
    def from_plan(cls, plan: Plan, back: FloatArray | None = None) -> _Path:
        points = np.asarray(plan.waypoints, dtype=float)
        arc = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(points, axis=0).T))])
        visits = np.asarray(plan.visits[1:], dtype=np.int64)
        if back is None:
            back = np.array([-1.0, 0.0])
            if len(points) > 1:
                d = points[1] - points[0]
                back = -d / max(float(np.hypot(*d)), 1e-12)
        return cls(points, arc, visits, arc[visits], np.asarray(back, dtype=float))

    @property
    def length(self) -> float:
        return float(self.arc[-1])

    def at(self, s: FloatArray | float) -> FloatArray:
        """Points at arc lengths ``s``, clamped at the end; before the start the path goes
        straight on along ``back`` (where the school lines up)."""
        s = np.atleast_1d(np.asarray(s, dtype=float))
        if len(self.points) == 1:
            return np.asarray(self.points[0] - np.minimum(s, 0.0)[:, None] * self.back)
        out = np.empty((len(s), 2))
        out[:, 0] = np.interp(s, self.arc, self.points[:, 0])
        out[:, 1] = np.interp(s, self.arc, self.points[:, 1])
        before = s < 0
        if before.any():
            out[before] = self.points[0] - s[before, None] * self.back
        return out

    def frame(self, s: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Points at arc lengths ``s`` and the unit left normals of the path there."""
        s = np.atleast_1d(np.asarray(s, dtype=float))
        delta = 0.25 * max(self.length, 1e-9) / max(len(self.points), 1)
        here, ahead, behind = np.split(self.at(np.concatenate([s, s + delta, s - delta])), 3)
        tangent = ahead - behind
        norm = np.maximum(np.hypot(tangent[:, 0], tangent[:, 1]), 1e-12)
        normal = np.stack([-tangent[:, 1], tangent[:, 0]], axis=1) / norm[:, None]
        return here, normal

    def project(self, point: FloatArray, near: float, window: float) -> float:
        """Arc length of the point of the path nearest to ``point`` within [near, near+window]."""
        lo = max(0, int(np.searchsorted(self.arc, near, side="right")) - 1)
        hi = min(len(self.points) - 1, int(np.searchsorted(self.arc, near + window)) + 1)
        a = self.points[lo:hi]
        b = self.points[lo + 1 : hi + 1]
        if len(a) == 0:
            return near
        d = b - a
        length2 = np.maximum(np.sum(d * d, axis=1), 1e-300)
        t = np.clip(np.sum((point - a) * d, axis=1) / length2, 0.0, 1.0)
        closest = a + t[:, None] * d
        k = int(np.argmin(np.hypot(*(closest - point).T)))
        return float(self.arc[lo + k] + t[k] * math.sqrt(length2[k]))


def _pursuit(
    pose: FloatArray, target: FloatArray, cruise: float, fish: FishParams
) -> tuple[float, float]:
    """Pure pursuit: the arc through ``target`` tangent to the heading, at cruise speed;
    slow down to turn when the target is far off the bow."""
    dx, dy = target[0] - pose[0], target[1] - pose[1]
    distance = math.hypot(dx, dy)
    if distance < 1e-12:
        return 0.0, 0.0
    alpha = math.atan2(dy, dx) - pose[2]
    alpha = math.pi - ((math.pi - alpha) % (2 * math.pi))
    speed = cruise * max(0.2, math.cos(alpha)) if abs(alpha) < math.pi / 2 else 0.2 * cruise
    turn = 2.0 * speed * math.sin(alpha) / distance
    if abs(alpha) >= math.pi / 2:
        turn = math.copysign(fish.max_turn_rate, alpha)
    return speed, turn


# ---------------------------------------------------------------------------------------------
# The safety layer


_FRACTIONS = np.array([1.0, 0.75, 0.5, 0.25, 0.0])


def _trail_slots(
    path: _Path,
    leader_arc: float,
    behind: FloatArray,
    beside: FloatArray,
    single_file: FloatArray,
    distances: _Distances,
    keep: float,
    safety: bool,
    spacing: float,
    frame_heading: float | None = None,
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """Where each follower's controlled point should be, the way its slot moves, and the
    virtual leader it keeps the slot from (points and headings).

    A follower ``behind[k]`` behind the leader and ``beside[k]`` to its left has its slot:

    * laid along the trail (``frame_heading`` None, for a column): ``behind[k]`` back along the
      planned path from the leader's progress ``leader_arc``, ``beside[k]`` along the path's
      left normal there; the column bends with the path and goes round each target behind the
      leader instead of meeting it head on;
    * rigid (other shapes): the slot in a frame at the leader's point of the path, turned to
      ``frame_heading`` (which the caller turns slowly): the shape turns as one, so that the
      followers never cross each other.

    With ``safety``, a slot closer than ``keep`` to an obstacle or wall is squeezed towards
    single file (``single_file[k]`` behind the leader on the path, which keeps the path
    clearance): 3/4, 1/2, 1/4 of the way, then all the way. Each follower keeps its slot from a
    virtual leader ``spacing`` ahead of the slot, along the way the slot moves.
    """
    trail_points, trail_normals = path.frame(leader_arc - single_file)
    trail_headings = np.arctan2(-trail_normals[:, 0], trail_normals[:, 1])
    if frame_heading is None:
        points, normals = path.frame(leader_arc - behind)
        nominal = points + beside[:, None] * normals
        headings = np.arctan2(-normals[:, 0], normals[:, 1])
    else:
        c, s = math.cos(frame_heading), math.sin(frame_heading)
        anchor = path.at(leader_arc)[0]
        nominal = anchor + np.column_stack([-behind * c - beside * s, -behind * s + beside * c])
        headings = np.full(len(behind), frame_heading)
    slots, slot_headings = nominal, headings
    if safety:
        unsafe = distances(nominal)[0] < keep
        if unsafe.any():
            k = np.flatnonzero(unsafe)
            fractions = _FRACTIONS[1:, None]
            candidates = trail_points[k] + fractions[..., None] * (nominal[k] - trail_points[k])
            gaps, _ = distances(candidates.reshape(-1, 2))
            ok = gaps.reshape(len(fractions), -1) >= keep
            ok[-1] = True
            first = np.argmax(ok, axis=0)
            slots = nominal.copy()
            slot_headings = headings.copy()
            slots[k] = candidates[first, np.arange(len(k))]
            slot_headings[k] = np.where(fractions[first, 0] >= 0.5, headings[k], trail_headings[k])
    if frame_heading is None:  # along the trail: the virtual leader swims the trail too
        lead, lead_normals = path.frame(leader_arc - behind + spacing)
        return slots, slot_headings, lead, np.arctan2(-lead_normals[:, 0], lead_normals[:, 1])
    lead = slots + spacing * np.column_stack([np.cos(slot_headings), np.sin(slot_headings)])
    return slots, slot_headings, lead, slot_headings


def _avoid(
    pose: FloatArray,
    speed: FloatArray,
    turn_rate: FloatArray,
    command_v: FloatArray,
    command_w: FloatArray,
    fish: FishParams,
    distances: _Distances,
    keep: float,
    rank: IntArray,
) -> tuple[FloatArray, FloatArray]:
    """The reactive safety layer: a fish about to swim into an obstacle, a wall or another fish
    is slowed down and turned away.

    Each fish looks ahead the distance it covers in ``speed_time_constant + turn_time_constant``
    at its present speed (its inertia: what it cannot avoid by then it will hit). If that point
    comes closer than ``keep`` to an obstacle or wall, the fish turns towards the tangent of the
    obstacle's distance field (straight away from it once closer than its own radius) and its
    speed is cut in proportion. Between fish, see :func:`_give_way`.
    """
    horizon = fish.speed_time_constant + fish.turn_time_constant
    heading = pose[:, 2]
    n = len(pose)
    # probes along the arc the fish is on: a quarter, a half and all of the horizon ahead
    reach = np.maximum(np.maximum(speed, command_v), 1e-9)
    probes = []
    for fraction in (0.25, 0.5, 1.0):
        t = fraction * horizon
        swept = heading[:, None] + np.array([0.5, 1.0])[None, :] * turn_rate[:, None] * t
        mid = swept[:, 0]
        probes.append(pose[:, :2] + (reach * t)[:, None] * np.stack([np.cos(mid), np.sin(mid)], 1))
    arc_points = np.concatenate(probes)
    gaps_arc, _ = distances(arc_points)
    worst = np.argmin(gaps_arc.reshape(3, n), axis=0)
    ahead = arc_points.reshape(3, n, 2)[worst, np.arange(n)]
    step_size = 0.5 * fish.radius
    shift_x, shift_y = np.array([step_size, 0.0]), np.array([0.0, step_size])
    gaps, _ = distances(np.concatenate([ahead, ahead + shift_x, ahead + shift_y, pose[:, :2]]))
    gap_ahead, gap_x, gap_y, gap_here = (
        gaps[:n],
        gaps[n : 2 * n],
        gaps[2 * n : 3 * n],
        gaps[3 * n :],
    )
    danger = (gap_ahead < keep) | (gap_here < keep)
    v = command_v.copy()
    w = command_w.copy()
    if danger.any():
        gx, gy = gap_x - gap_ahead, gap_y - gap_ahead
        away = np.arctan2(gy, gx)
        wrap = _wrap_angle
        # where the fish means to go: its heading turned by a second of its commanded rate
        intended = heading + np.clip(command_w * 1.0, -np.pi / 2, np.pi / 2)
        harmless = np.cos(intended - away) >= 0.0  # not towards the obstacle: let it be
        # else along the obstacle: the tangent nearer to where it means to go
        left, right = away + np.pi / 2, away - np.pi / 2
        tangent = np.where(
            np.abs(wrap(left - intended)) < np.abs(wrap(right - intended)), left, right
        )
        wanted = np.where(gap_here < fish.radius + 0.5 * (keep - fish.radius), away, tangent)
        turn = np.clip(2.0 * wrap(wanted - heading), -fish.max_turn_rate, fish.max_turn_rate)
        # slow down in proportion to the gap ahead, unless already swimming away
        slow = np.where(gap_ahead > gap_here, 1.0, np.clip(gap_ahead / keep, 0.0, 1.0))
        steer = danger & ~harmless
        w = np.where(steer, turn, w)
        v = np.where(danger, np.minimum(v, slow * v), v)
    if n > 1:
        # Twice: a fish slowed by the first pass (behind another, say) is seen at its new speed
        # by the fish behind it in the second.
        separation = 2 * fish.radius + (keep - fish.radius)
        first_v, first_w = v.copy(), w.copy()
        _give_way(
            pose,
            speed,
            np.maximum(speed, v),
            rank,
            horizon,
            separation,
            fish.max_turn_rate,
            first_v,
            first_w,
        )
        _give_way(
            pose,
            speed,
            np.maximum(speed, first_v),
            rank,
            horizon,
            separation,
            fish.max_turn_rate,
            v,
            w,
        )
    return v, w


@numba.njit(cache=True)
def _give_way(
    pose: FloatArray,
    speed: FloatArray,
    planned: FloatArray,
    rank: IntArray,
    horizon: float,
    separation: float,
    max_turn: float,
    v: FloatArray,
    w: FloatArray,
) -> None:  # pragma: no cover - compiled
    """Fish that would come closer than ``separation`` within ``horizon`` give way, in place.

    For each pair, the closest approach over the horizon is found at constant velocities (each
    fish at the larger of its speed and its ``planned`` speed); if it
    is too close: going the same way, the fish behind slows to half the speed of the one ahead;
    meeting head on or crossing, the fish of lower priority (higher ``rank``: the leader has
    rank 0, followers rank by their place in single file) stops and turns away from the other,
    which bears away and eases its speed.
    """
    n = pose.shape[0]
    cos = np.cos(pose[:, 2])
    sin = np.sin(pose[:, 2])
    for i in range(n):
        ci, si = cos[i], sin[i]
        for j in range(i + 1, n):
            rx, ry = pose[j, 0] - pose[i, 0], pose[j, 1] - pose[i, 1]
            # too far apart to meet within the horizon: nothing to do
            if math.hypot(rx, ry) - (planned[i] + planned[j]) * horizon >= separation:
                continue
            cj, sj = cos[j], sin[j]
            ux, uy = planned[j] * cj - planned[i] * ci, planned[j] * sj - planned[i] * si
            u2 = ux * ux + uy * uy
            t = 0.0 if u2 < 1e-18 else min(max(-(rx * ux + ry * uy) / u2, 0.0), horizon)
            if math.hypot(rx + ux * t, ry + uy * t) >= separation:
                continue
            same_way = ci * cj + si * sj > 0.5
            if same_way:
                # going the same way: the one behind slows to half the speed of the one ahead
                if rx * ci + ry * si > 0:
                    v[i] = min(v[i], 0.5 * speed[j])
                if -(rx * cj + ry * sj) > 0:
                    v[j] = min(v[j], 0.5 * speed[i])
                continue
            # meeting or crossing: the lesser fish stops, and both turn away from each other
            low, high = (i, j) if rank[i] > rank[j] else (j, i)
            c_low, s_low = (ci, si) if low == i else (cj, sj)
            c_high, s_high = (cj, sj) if low == i else (ci, si)
            dx, dy = pose[high, 0] - pose[low, 0], pose[high, 1] - pose[low, 1]
            # it sidesteps at a crawl, turning hard away
            v[low] = min(v[low], 0.25 * speed[high] + 0.25 * speed[low])
            side_low = 1.0 if c_low * dy - s_low * dx > 0 else -1.0  # the other on its left?
            side_high = 1.0 if -(c_high * dy - s_high * dx) > 0 else -1.0
            w[low] = -side_low * max_turn
            w[high] = -side_high * 0.5 * max_turn
            v[high] = min(v[high], 0.5 * speed[high] + 0.5 * v[high])


def _wrap_angle(angle: FloatArray) -> FloatArray:
    return np.asarray(np.pi - np.mod(np.pi - angle, 2.0 * np.pi))


def _line_up(
    path: _Path, formation: Formation, fish: FishParams, distances: _Distances, keep: float
) -> FloatArray:
    """The direction in which the school lines up behind the start: straight back from the
    path's first segment if that water is clear, else the nearest clear direction (turning
    away from straight back in steps of 15 degrees), so that no follower starts on the path
    ahead of the leader."""
    reach = float(np.max(formation.trail_distances())) + fish.length
    steps = np.linspace(0.0, reach, 32)[1:]
    base = math.atan2(path.back[1], path.back[0])
    for turn in np.radians([0, 15, -15, 30, -30, 45, -45, 60, -60, 75, -75, 90, -90]):
        direction = np.array([math.cos(base + turn), math.sin(base + turn)])
        line = path.points[0] + steps[:, None] * direction
        if np.min(distances(line)[0]) >= keep:
            return direction
    return path.back


def _parking(
    path: _Path,
    slots: FloatArray,
    rank: IntArray,
    fish: FishParams,
    distances: _Distances,
    keep: float,
    spacing: float,
) -> FloatArray:
    """Where each follower waits at the start: its first slot if that water is clear, else the
    nearest clear point of a lattice around the start that keeps off the path and off the
    fish already placed (followers placed in their order in the school)."""
    separation = max(2 * fish.radius + 2 * (keep - fish.radius), spacing)
    reach = separation * (4 + 2 * math.sqrt(len(slots)))
    ticks = np.arange(-reach, reach + 1e-9, separation)
    gx, gy = np.meshgrid(ticks, ticks)
    lattice = path.points[0] + np.stack([gx.ravel(), gy.ravel()], axis=1)
    line = (
        shapely.LineString(path.points) if len(path.points) > 1 else shapely.Point(path.points[0])
    )
    off_path = shapely.distance(shapely.points(lattice), line) >= separation
    clear = distances(lattice)[0] >= keep
    candidates = lattice[off_path & clear]
    slot_clear = distances(slots)[0] >= keep
    placed = [path.points[0]]
    out = slots.copy()
    for k in np.argsort(rank[1:], kind="stable"):
        taken = np.asarray(placed)
        if slot_clear[k] and np.min(np.hypot(*(taken - slots[k]).T)) >= separation:
            out[k] = slots[k]
        elif len(candidates):
            free = (
                np.min(np.hypot(*(candidates[:, None, :] - taken[None]).transpose(2, 0, 1)), axis=1)
                >= separation
            )
            if free.any():
                pool = candidates[free]
                out[k] = pool[np.argmin(np.hypot(*(pool - slots[k]).T))]
        placed.append(out[k])
    return out


def _initial_poses(path: _Path, points: FloatArray) -> FloatArray:
    """The leader at the start heading along the path; the followers at ``points``, each
    heading for the start."""
    n = len(points) + 1
    heading = 0.0
    if len(path.points) > 1:
        d = path.points[1] - path.points[0]
        heading = math.atan2(d[1], d[0])
    poses = np.zeros((n, 3))
    poses[0] = (path.points[0, 0], path.points[0, 1], heading)
    poses[1:, :2] = points
    to_start = path.points[0] - points
    poses[1:, 2] = np.where(
        np.hypot(*to_start.T) > 1e-9, np.arctan2(to_start[:, 1], to_start[:, 0]), heading
    )
    return poses


# ---------------------------------------------------------------------------------------------
# The loop


def simulate(
    scenario: Scenario,
    plan: Plan,
    rng: np.random.Generator | int | None = None,
    progress: Callable[[float], None] | None = None,
    initial_poses: FloatArray | None = None,
    controller: Controller | None = None,
) -> SimulationResult:
    """Simulate the school swimming ``plan``.

    Parameters
    ----------
    scenario : Scenario
        Fish, formation, controller and simulation settings.
    plan : Plan
        The leader's path.
    rng : Generator, int or None
        Reserved for disturbances; the simulation itself is deterministic.
    progress : callable, optional
        Called now and then with the fraction of the run done (by the leader's progress).
    initial_poses : (n, 3) array, optional
        Where the fish start (x, y, heading); by default the leader at the start heading along
        the path and the followers in their slots.
    controller : Controller, optional
        A formation controller to use instead of the scenario's ``[controller]`` (your own,
        built on the :class:`~shoal.controllers.Controller` protocol).
    """
    settings = scenario.simulation
    fish = scenario.fish_params
    formation = scenario.school
    m = formation.followers
    n = m + 1
    dt = settings.dt
    distances = _Distances(_obstacle_arrays(scenario.world.bounds, scenario.world.obstacles))
    keep = fish.radius + scenario.safety_margin
    path = _Path.from_plan(plan)
    if m:
        path = _Path.from_plan(plan, _line_up(path, formation, fish, distances, keep))
    if controller is None:
        controller = CONTROLLERS[scenario.controller.kind](
            scenario.controller, fish, scenario.world.metres_per_unit
        )
    cruise = fish.speed_gears[settings.leader_gear]
    lookahead = settings.lookahead or fish.length
    target_radius = settings.target_radius or 0.5 * fish.length
    max_time = settings.max_time or 3.0 * path.length / cruise + 60.0
    n_steps = math.ceil(max_time / dt) + 1

    times = np.zeros(n_steps)
    poses = np.zeros((n_steps, n, 3))
    speeds = np.zeros((n_steps, n))
    turns = np.zeros((n_steps, n))
    speed_gears = np.zeros((n_steps, n), dtype=np.int64)
    direction_gears = np.zeros((n_steps, n), dtype=np.int64)
    wanted_reference = np.zeros((n_steps, m, 3))
    wanted_distance = np.zeros((n_steps, m))
    wanted_bearing = np.zeros((n_steps, m))

    nominal = formation.nominal_positions() if m else np.zeros((1, 2))
    behind, beside = -nominal[1:, 0], nominal[1:, 1]
    single_file = formation.trail_distances()
    rank = np.concatenate([[0], 1 + np.argsort(np.argsort(single_file, kind="stable"))])
    rank = rank.astype(np.int64)
    spacing = float(np.min(formation.distance)) if m else 0.0
    previous_arc = 0.0
    previous_headings = np.zeros(m)
    frame_heading = float(math.atan2(-path.back[1], -path.back[0]))
    reach = float(np.max(np.hypot(behind, beside))) if m else 1.0
    turn_limit = max(0.05, (fish.max_speed - fish.speed_gears[settings.leader_gear]) / reach)

    rigid = scenario.formation.shape != "column"

    def slots_at(
        arc: float, heading: float | None = None
    ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        return _trail_slots(
            path,
            arc,
            behind,
            beside,
            single_file,
            distances,
            keep,
            settings.safety,
            spacing,
            heading if rigid else None,
        )

    parking = (
        _parking(path, slots_at(0.0, frame_heading)[0], rank, fish, distances, keep, spacing)
        if m
        else np.zeros((0, 2))
    )
    pose = (
        _initial_poses(path, parking)
        if initial_poses is None
        else np.array(initial_poses, dtype=float).reshape(n, 3)
    )
    speed = np.zeros(n)
    turn = np.zeros(n)
    gear_v = np.zeros(n, dtype=np.int64)
    gear_p = np.zeros(n, dtype=np.int64)
    memory = controller.initial_memory(m)
    target_times = np.full(len(path.visit_arc), np.nan)
    next_target = 0
    progress_arc = 0.0
    touching_obstacle = np.zeros(n, dtype=bool)
    touching_fish = np.zeros((n, n), dtype=bool)
    new_contacts = np.zeros((n * n, 2), dtype=np.int64)
    collisions: list[tuple[float, int, str]] = []
    status = "timeout"
    targets = path.points[path.visit_index]
    reported = -1.0

    last = 0
    for k in range(n_steps):
        t = k * dt
        times[k], poses[k], speeds[k], turns[k] = t, pose, speed, turn
        speed_gears[k], direction_gears[k] = gear_v, gear_p
        last = k

        # collisions, exact: every new contact counts once
        gaps, which = distances(pose[:, :2])
        hitting = gaps <= fish.radius
        for i in np.flatnonzero(hitting & ~touching_obstacle):
            collisions.append((t, int(i), distances.describe(int(which[i]))))
        touching_obstacle = hitting
        if n > 1:
            count = _new_contacts(
                np.ascontiguousarray(pose[:, :2]), 2 * fish.radius, touching_fish, new_contacts
            )
            for i, j in new_contacts[:count]:
                collisions.append((t, int(i), f"fish {int(j)}"))

        # the leader: targets in order, then pure pursuit along the path
        while next_target < len(targets) and (
            math.hypot(*(pose[0, :2] - targets[next_target])) <= target_radius
        ):
            target_times[next_target] = t
            next_target += 1
        if next_target == len(targets):
            status = "completed"
            if k and m:  # the last record keeps the slots of the step before
                wanted_reference[k] = wanted_reference[k - 1]
                wanted_distance[k] = wanted_distance[k - 1]
                wanted_bearing[k] = wanted_bearing[k - 1]
            break
        limit = path.visit_arc[next_target]
        progress_arc = min(path.project(pose[0, :2], progress_arc, 2 * lookahead + 1e-9), limit)
        aim = path.at(min(progress_arc + lookahead, limit))[0]
        lead_v, lead_w = _pursuit(pose[0], aim, cruise, fish)
        if progress is not None and progress_arc / max(path.length, 1e-12) - reported >= 0.01:
            reported = progress_arc / max(path.length, 1e-12)
            progress(reported)

        command_v = np.empty(n)
        command_w = np.empty(n)
        command_v[0], command_w[0] = lead_v, lead_w
        if m:
            # Each follower keeps its slot from a virtual leader (see _trail_slots): no
            # follower chases another's wobbles down the school. A rigid frame turns towards
            # the path's heading at the leader, no faster than the outermost follower can
            # swing round.
            if rigid:
                _, normal = path.frame(np.array([progress_arc]))
                wanted = math.atan2(-normal[0, 0], normal[0, 1])
                turn_by = math.remainder(wanted - frame_heading, 2 * math.pi)
                frame_heading += min(max(turn_by, -turn_limit * dt), turn_limit * dt)
            slot_points, slot_headings, lead_points, lead_headings = slots_at(
                progress_arc, frame_heading
            )
            if settings.safety:
                # a slot still in unsafe water (before the start, in a corner): wait parked
                unsafe = distances(slot_points)[0] < keep
                slot_points = np.where(unsafe[:, None], parking, slot_points)
            lead_speed = min(max((progress_arc - previous_arc) / dt, 0.0), fish.max_speed)
            lead_turn = _wrap_angle(lead_headings - previous_headings) / dt if k else np.zeros(m)
            previous_arc, previous_headings = progress_arc, lead_headings
            ref_pose = np.column_stack([lead_points, lead_headings])
            delta = slot_points - lead_points
            desired_distance = np.maximum(np.hypot(delta[:, 0], delta[:, 1]), 1e-9)
            desired_bearing = np.arctan2(delta[:, 1], delta[:, 0]) - lead_headings
            wanted_distance[k], wanted_bearing[k] = desired_distance, desired_bearing
            wanted_reference[k] = ref_pose
            observation = Observation(
                pose=pose[1:],
                reference_pose=ref_pose,
                reference_speed=np.full(m, lead_speed),
                reference_turn_rate=lead_turn,
                desired_distance=desired_distance,
                desired_bearing=desired_bearing,
                desired_heading=slot_headings,
            )
            command, memory = controller(observation, memory, dt)
            command_v[1:], command_w[1:] = command.speed, command.turn_rate
            if command.speed_gear is not None and command.direction_gear is not None:
                gear_v[1:], gear_p[1:] = command.speed_gear, command.direction_gear
            else:
                gear_v[1:], gear_p[1:] = command_to_gears(command.speed, command.turn_rate, fish)
        if settings.safety:
            command_v, command_w = _avoid(
                pose, speed, turn, command_v, command_w, fish, distances, keep, rank
            )
            if m:
                gear_v[1:], gear_p[1:] = command_to_gears(command_v[1:], command_w[1:], fish)
        leader_gears = command_to_gears(command_v[:1], command_w[:1], fish)
        gear_v[0], gear_p[0] = leader_gears[0][0], leader_gears[1][0]
        if fish.drive == "gears":
            command_v, command_w = gears_to_command(gear_v, gear_p, fish)
        pose, speed, turn = step(pose, speed, turn, command_v, command_w, fish, dt)

    if progress is not None:
        progress(1.0)
    if collisions:
        status = "collision"
    end = last + 1
    return SimulationResult(
        times=times[:end].copy(),
        poses=poses[:end].copy(),
        speeds=speeds[:end].copy(),
        turn_rates=turns[:end].copy(),
        speed_gears=speed_gears[:end].copy(),
        direction_gears=direction_gears[:end].copy(),
        reference_poses=wanted_reference[:end].copy(),
        desired_distance=wanted_distance[:end].copy(),
        desired_bearing=wanted_bearing[:end].copy(),
        status=status,
        collisions=collisions,
        target_times=target_times,
        formation=formation,
        fish=fish,
    )
