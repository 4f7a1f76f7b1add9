"""The leader's path as the school sees it: the plan's polyline by arc length.

Before its start the path goes straight on along a direction ``back`` (where the followers line
up behind the leader), and after its end it stays at the end. :class:`Trail` is the bundle of
the path's arrays that the compiled functions below, and the simulation's step kernels, take
whole; it has a few Python conveniences besides.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable
from typing import NamedTuple

import numba
import numpy as np
import scipy.spatial
import shapely
from numpy.typing import NDArray

from ..compiling import hypot, inner_kernel
from ..planning import Plan
from .arrays import search_left, search_right

__all__ = ["Trail", "followers_trail", "lay_lanes", "trail_frame", "trail_point", "trail_project"]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


@numba.njit(cache=True)
def trail_point(trail: Trail, s: float) -> tuple[float, float]:  # pragma: no cover - compiled
    """The point at arc length ``s`` (straight on along ``back`` before the start, clamped at
    the end)."""
    points, arc, back = trail.points, trail.arc, trail.back
    n = points.shape[0]
    if s <= 0.0 or n == 1:
        before = min(s, 0.0)
        return points[0, 0] - before * back[0], points[0, 1] - before * back[1]
    if s >= arc[n - 1]:
        return points[n - 1, 0], points[n - 1, 1]
    k = min(search_right(arc, s) - 1, n - 2)
    length = arc[k + 1] - arc[k]
    t = (s - arc[k]) / length if length > 0 else 0.0
    return (
        points[k, 0] + t * (points[k + 1, 0] - points[k, 0]),
        points[k, 1] + t * (points[k + 1, 1] - points[k, 1]),
    )


@numba.njit(cache=True)
def trail_points(trail: Trail, arcs: FloatArray) -> FloatArray:  # pragma: no cover - compiled
    """:func:`trail_point` at each of ``arcs``, as rows (one compiled call, not one a point)."""
    points = np.empty((arcs.shape[0], 2))
    for q in range(arcs.shape[0]):
        points[q, 0], points[q, 1] = trail_point(trail, arcs[q])
    return points


@numba.njit(cache=True)
def trail_frame(trail: Trail, s: float) -> tuple[float, float, float]:  # pragma: no cover
    """The point at arc length ``s`` and the path's heading there, from the chord between
    ``s - delta`` and ``s + delta`` (a path's corners are turned smoothly over 2 delta)."""
    x, y = trail_point(trail, s)
    ax, ay = trail_point(trail, s + trail.delta)
    bx, by = trail_point(trail, s - trail.delta)
    return x, y, math.atan2(ay - by, ax - bx)


@inner_kernel
def trail_project(
    trail: Trail, x: float, y: float, near: float, window: float
) -> float:  # pragma: no cover - compiled
    """Arc length of the point of the path nearest to (x, y) within [near, near + window].

    Only that stretch counts, even of a segment that runs on beyond it: on an out-and-back leg
    the way in and the way out are one line, and progress read off the way out would jump
    ahead (the school would run to the target and wait there for a leader yet to come).
    """
    points, arc = trail.points, trail.arc
    n = points.shape[0]
    if n < 2:
        return near
    lo = max(0, search_right(arc, near) - 1)
    hi = min(n - 1, search_left(arc, near + window) + 1)
    best = np.inf
    found = near
    for k in range(lo, hi):
        dx, dy = points[k + 1, 0] - points[k, 0], points[k + 1, 1] - points[k, 1]
        length2 = max(dx * dx + dy * dy, 1e-300)
        length = math.sqrt(length2)
        first = max((near - arc[k]) / length, 0.0)  # the part of the segment in the window
        last = min((near + window - arc[k]) / length, 1.0)
        if first > last:
            continue
        t = ((x - points[k, 0]) * dx + (y - points[k, 1]) * dy) / length2
        t = min(max(t, first), last)
        d = hypot(points[k, 0] + t * dx - x, points[k, 1] + t * dy - y)
        if d < best:
            best = d
            found = arc[k] + t * length
    return found


class Trail(NamedTuple):
    """The plan's polyline with arc length, extended behind its start along ``back``.

    Attributes
    ----------
    points : (P, 2)
        The plan's waypoints.
    arc : (P,)
        Arc length at each waypoint.
    back : (2,)
        Unit vector: before the start the path goes straight on this way.
    delta : float
        Half the chord :func:`trail_frame` takes headings from.
    visit_index : (V,)
        Row of ``points`` of each point of the order after the start, and ``visit_arc`` its arc
        length.
    """

    points: FloatArray
    arc: FloatArray
    back: FloatArray
    delta: float
    visit_index: IntArray
    visit_arc: FloatArray

    @classmethod
    def from_plan(cls, plan: Plan, back: FloatArray | None = None) -> Trail:
        """The trail of ``plan``'s waypoints, going on along ``back`` before the start (by
        default straight back from the first segment)."""
        points = np.ascontiguousarray(plan.waypoints, dtype=float).reshape(-1, 2)
        arc = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(points, axis=0).T))])
        visits = np.asarray(plan.visits[1:], dtype=np.int64)
        if back is None:
            back = np.array([-1.0, 0.0])
            if len(points) > 1:
                d = points[1] - points[0]
                back = -d / max(float(np.hypot(*d)), 1e-12)
        delta = 0.25 * max(float(arc[-1]), 1e-9) / len(points)
        return cls(points, arc, np.asarray(back, dtype=float), delta, visits, arc[visits])

    @property
    def length(self) -> float:
        return float(self.arc[-1])

    @property
    def start_heading(self) -> float:
        """The heading of the path's first segment (of -back for a single point)."""
        if len(self.points) > 1:
            d = self.points[1] - self.points[0]
            return math.atan2(d[1], d[0])
        return math.atan2(-self.back[1], -self.back[0])

    def point(self, s: float) -> FloatArray:
        return np.array(trail_point(self, s))

    def heading(self, s: float) -> float:
        return trail_frame(self, s)[2]


def _way_out_of_reach(samples: FloatArray, i: int, j: int, width: float) -> int:
    """The last sample from ``j`` on while the way out is still within ``width`` of sample
    ``i``: a cut limited by its window would otherwise end part of the way out of the water the
    way in crossed, and the followers' trail kink back into it (measured: at a comb's first bay
    the trail went 0.3 m up into the bay and back, and a follower swam up it behind the bay's
    wall)."""
    while j + 1 < len(samples) and np.hypot(*(samples[j + 1] - samples[i])) <= width:
        j += 1
    return j


def _chord_clear(
    samples: FloatArray, cut: tuple[int, int], is_clear: Callable[[FloatArray], NDArray[np.bool_]]
) -> bool:
    """Whether the chord between the samples of ``cut`` is clear (``is_clear`` at 16 points)."""
    a, b = samples[cut[0]], samples[cut[1]]
    return bool(np.all(is_clear(a + np.linspace(0.0, 1.0, 16)[:, None] * (b - a))))


def _where_the_legs_part(
    samples: FloatArray, arcs: FloatArray, i: int, j: int, width: float, first: int, reach: float
) -> tuple[int, int]:
    """A cut (``i``, ``j``) moved back along the way in, and on along the way out, for as long
    as the two legs run within ``width`` of each other (no further back than sample ``first``):
    to where the legs part, when they part within ``reach`` of arc length before ``i`` and no
    nearer than two widths (a V whose shared stretch, a corridor, the window left uncut, as a
    spur entered through a gap: the school would wait in the gap, on the leader's way back out
    of it, and no lane fits there; measured, moving the cut of a V's tip by a sample or two
    lost the lane the tip's cut had). The way out is looked for within two widths on of
    where it was, so that a later pass of the tour near the way in is not taken for it (it
    would carry the cut's end that far on). Legs still together after ``reach``, or back to
    ``first``, are an out-and-back along one line: (``i``, ``j``) as they were, the lanes' case
    (:func:`lay_lanes`)."""
    start, end = i, j
    while start - 1 >= first and arcs[i] - arcs[start - 1] <= reach:
        ahead = samples[end : end + 8]  # two widths on: where the way out can have gone
        near = np.hypot(*(ahead - samples[start - 1]).T)
        if near.min() > width:  # parted: a shared stretch of two widths or more is a corridor
            if arcs[i] - arcs[start] < 2.0 * width:
                return i, j  # (a V's tip: the window's cut, and its lane, as they were)
            return start, _way_out_of_reach(samples, start, end, width)
        start, end = start - 1, end + int(np.argmin(near))
    return i, j


def _clear_cut(
    samples: FloatArray,
    arcs: FloatArray,
    pair: tuple[int, int],
    width: float,
    first: int,
    reach: float,
    is_clear: Callable[[FloatArray], NDArray[np.bool_]],
) -> tuple[int, int] | None:
    """The cut for the ``pair`` of samples within ``width`` of each other: its way out carried
    on out of reach, then moved to where the legs part (:func:`_where_the_legs_part`) if that
    chord is clear, else as it was if that one is; None if neither is (each chord tried once)."""
    i, j = pair[0], _way_out_of_reach(samples, pair[0], pair[1], width)
    wider = _where_the_legs_part(samples, arcs, i, j, width, first, reach)
    return next(
        (c for c in dict.fromkeys((wider, (i, j))) if _chord_clear(samples, c, is_clear)), None
    )


def followers_trail(
    trail: Trail,
    width: float,
    window: float,
    is_clear: Callable[[FloatArray], NDArray[np.bool_]],
) -> tuple[Trail, FloatArray, FloatArray]:
    """The trail the followers lay their slots on: the leader's, with its hairpins cut.

    Where the path comes back within ``width`` of itself after a detour (a hairpin at a target,
    an out-and-back), fish on the way in and fish on the way out would meet: a leader on its
    way back meets the followers still on their way in. The followers need not visit the
    targets, so their trail takes the chord instead, from the first point of the way in that
    is within ``width`` of the way out to the furthest point of the way out still within
    ``width`` of it. Only detours shorter than ``window`` (the length of the school along the
    trail and a little more: longer ones are never occupied at both ends at once) and than half
    the trail (a school as long as the mission would otherwise cut the whole tour, from the
    start straight back to it), longer than twice their chord, are cut, and only where the
    chord is clear (``is_clear`` of points along it); a cut then ends where the way out leaves
    ``width`` of the chord's start (:func:`_way_out_of_reach`), and where the legs run on
    together before it and part within half a window, it begins and ends where they part
    (:func:`_where_the_legs_part`, if that chord is clear too).

    Returns the followers' trail and the map from the leader's arc length to theirs, as
    breakpoints (leader's, followers') of a piecewise linear function: while the leader swims
    a cut detour, the followers' progress crawls along the chord.
    """
    step = width / 4.0
    arcs = np.arange(0.0, trail.length + step, step)
    arcs[-1] = min(arcs[-1], trail.length)
    samples = trail_points(trail, arcs)
    pairs = scipy.spatial.cKDTree(samples).query_pairs(width, output_type="ndarray")
    if len(pairs):
        gap = arcs[pairs[:, 1]] - arcs[pairs[:, 0]]
        chord = np.hypot(*(samples[pairs[:, 1]] - samples[pairs[:, 0]]).T)
        longest = min(window, 0.5 * trail.length)  # more is most of the mission, not a hairpin
        pairs = pairs[(gap <= longest) & (gap > 2.0 * np.maximum(chord, width))]
    cuts: list[tuple[float, float]] = []
    position = 0
    for i in np.unique(pairs[:, 0]) if len(pairs) else []:
        if i < position:
            continue
        for j in sorted(pairs[pairs[:, 0] == i, 1], reverse=True):
            chord = _clear_cut(samples, arcs, (i, j), width, position, 0.5 * window, is_clear)
            if chord is not None:
                cuts.append((float(arcs[chord[0]]), float(arcs[chord[1]])))
                position = chord[1]
                break
    if not cuts:
        identity = np.array([0.0, max(trail.length, 1e-9)])
        return trail, identity, identity
    vertices = [trail.points[0]]
    leader_breaks, follower_breaks = [0.0], [0.0]
    done = 0.0  # leader's arc up to which the followers' trail is built
    for start, end in cuts:
        inside = (trail.arc > done) & (trail.arc < start)
        vertices.extend(trail.points[inside])
        a, b = trail.point(start), trail.point(end)
        vertices.extend([a, b])
        followers_start = follower_breaks[-1] + (start - leader_breaks[-1])
        leader_breaks.extend([start, end])
        follower_breaks.extend([followers_start, followers_start + float(np.hypot(*(b - a)))])
        done = end
    vertices.extend(trail.points[trail.arc > done])
    leader_breaks.append(trail.length)
    follower_breaks.append(follower_breaks[-1] + trail.length - done)
    points = np.asarray(vertices, dtype=float)
    keep = np.concatenate([[True], np.hypot(*np.diff(points, axis=0).T) > 1e-12])
    points = points[keep]
    arc = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(points, axis=0).T))])
    cut = Trail(
        points=points,
        arc=arc,
        visit_index=np.zeros(0, dtype=np.int64),
        visit_arc=np.zeros(0),
        back=trail.back,
        delta=trail.delta,
    )
    return cut, np.asarray(leader_breaks), np.asarray(follower_breaks)


def _left_normals(trail: Trail, arcs: FloatArray, reach: float) -> FloatArray:
    """The path's unit left normal at each of ``arcs``, from the chord ``reach`` either side
    that stays within ``arcs`` ahead (not round the hairpin that follows)."""
    last = float(arcs[-1])
    ahead = trail_points(trail, np.minimum(arcs + reach, last))
    behind = trail_points(trail, arcs - reach)
    along = ahead - behind
    normal: FloatArray = np.column_stack([-along[:, 1], along[:, 0]])
    normal /= np.maximum(np.hypot(normal[:, 0], normal[:, 1]), 1e-12)[:, None]
    return normal


def _parallel(points: FloatArray, stretch: FloatArray, lift: FloatArray) -> bool:
    """Whether ``points``, the polyline ``stretch`` moved ``lift`` aside point by point, is a
    lane alongside it: a simple line, each point at least nine tenths of its lift from the
    stretch (moved aside on the inside of a corner, a point comes back near the stretch and the
    line folds over itself; measured, at the paper's hairpin such a loop led the follower 5 body
    lengths astray)."""
    line = shapely.LineString(points)
    away = shapely.distance(shapely.points(points), shapely.LineString(stretch))
    return bool(line.is_simple and np.all(away >= 0.9 * lift - 1e-9))


def _densify(points: FloatArray, step: float) -> FloatArray:
    """The polyline ``points`` sampled at most ``step`` apart along every segment (its
    vertices kept), for a clearance check that sees between them."""
    out = [points[:1]]
    for a, b in itertools.pairwise(points):
        n = max(1, math.ceil(float(np.hypot(*(b - a))) / step))
        out.append(a + np.linspace(0.0, 1.0, n + 1)[1:, None] * (b - a))
    dense: FloatArray = np.concatenate(out)
    return dense


def _lane_side(
    stretch: FloatArray,
    normal: FloatArray,
    lift: FloatArray,
    waiting: NDArray[np.bool_],
    way_back: scipy.spatial.cKDTree,
    chord_end: FloatArray,
    step: float,
    is_clear: Callable[[FloatArray], NDArray[np.bool_]],
) -> FloatArray | None:
    """The lane of :func:`lay_lanes`: ``stretch`` moved ``lift`` along ``normal`` to the left
    or to the right, whichever keeps its ``waiting`` points further from the leader's way back
    (``way_back``) while every one keeps nine tenths of its lift from it, runs alongside the
    stretch (:func:`_parallel`) and is clear with its chord to ``chord_end`` (looked at every
    ``step``); None if neither side is."""
    best, best_gap = None, -1.0
    for side in (1.0, -1.0):
        points = stretch + (side * lift)[:, None] * normal
        away = way_back.query(points[waiting])[0]
        lane_and_chord = _densify(np.vstack([points, chord_end]), step)
        aside = bool(np.all(away >= 0.9 * lift[waiting]))
        if aside and away.min() > best_gap and _parallel(points, stretch, lift):
            if np.all(is_clear(lane_and_chord)):
                best, best_gap = points, float(away.min())
    return best


def lay_lanes(
    leader: Trail,
    followers: Trail,
    leader_breaks: FloatArray,
    follower_breaks: FloatArray,
    lane: float,
    school: float,
    is_clear: Callable[[FloatArray], NDArray[np.bool_]],
) -> tuple[Trail, FloatArray, FloatArray]:
    """The followers' trail with a lane beside the leader's way back at each cut hairpin.

    At a cut detour (:func:`followers_trail`) the followers wait, their slots on the stretch
    of their trail before the chord, ``school`` long, until the leader comes back out, within
    a chord of them. Where its way back runs along that stretch, within ``lane`` of at least
    half of it (an out-and-back along one line, where it would swim back through the waiting
    school; not a V whose legs part), the stretch is moved aside by ``lane``, to the side
    where it and the chord from it are clear (``is_clear``, looked at every sixteenth of a
    lane) and where each of its points keeps nine tenths of the way it was moved from the
    leader's way out (the further if both do; a lane that bends back to the way out is none),
    over a ramp four lanes long
    before it: the school waits in a lane beside the leader's way back, lets it by, and turns in
    behind it through the chord, as a column follows the leader round a hairpin (``lane``
    should be at least the fish's turning circle: measured, a lane of two separations was too
    tight a turn for a fuzzy follower at speed, which swung 1 m wide).

    Returns the trail, the new ``follower_breaks`` (the same points of it, at their new arc
    lengths) and the lanes as (K, 2) intervals of the followers' arc length, from where each
    ramp begins to the chord's far end (a wide school swims in single file while any of it is
    there).
    """
    step = lane / 4.0
    ramp = 4.0 * lane
    vertices, old_arcs = list(followers.points), list(followers.arc)
    lanes: list[tuple[float, float]] = []
    done = 0.0
    for cut in range(1, len(leader_breaks) - 1, 2):
        begin, end = follower_breaks[cut], follower_breaks[cut + 1]
        leader_end = leader_breaks[cut + 1]
        first = max(done, begin - school - ramp)
        done = end
        if begin - first < 2.0 * step:
            continue
        arcs = np.append(np.arange(first, begin, step), begin)
        share = np.clip((arcs - first) / ramp, 0.0, 1.0)
        lift = lane * share * share * (3.0 - 2.0 * share)  # smooth in and out of the ramp
        way_out = trail_points(leader, np.arange(leader_end, leader_end + school + ramp, step))
        waiting = arcs >= begin - school
        stretch = trail_points(followers, arcs)
        way_back = scipy.spatial.cKDTree(way_out)
        if np.mean(way_back.query(stretch[waiting])[0] < lane) < 0.5:
            continue  # the way back leaves the waiting school (a V): no lane
        chord_end = np.array(trail_point(followers, end))
        normal = _left_normals(followers, arcs, lane)
        best = _lane_side(stretch, normal, lift, waiting, way_back, chord_end, step / 4, is_clear)
        if best is None:
            continue
        keep = [k for k, s in enumerate(old_arcs) if not first <= s <= begin]
        vertices = [vertices[k] for k in keep] + list(best)
        old_arcs = [old_arcs[k] for k in keep] + list(arcs)
        lanes.append((first, end))
    if not lanes:
        return followers, follower_breaks, np.zeros((0, 2))
    order = np.argsort(old_arcs, kind="stable")
    points = np.asarray(vertices, dtype=float)[order]
    old = np.asarray(old_arcs)[order]
    arc = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(points, axis=0).T))])
    laned = followers._replace(points=points, arc=arc)
    return laned, np.interp(follower_breaks, old, arc), np.interp(np.asarray(lanes), old, arc)
