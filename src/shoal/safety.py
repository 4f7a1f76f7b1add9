"""Keeping the school off the obstacles and off each other: compiled step kernels.

* :func:`school_slots`: where each follower's slot is this step, squeezed towards the leader's
  trail where the water is too narrow for the formation;
* :func:`avoid`: the reactive layer that slows and turns a fish about to swim into an obstacle,
  a wall or another fish (:func:`give_way`);
* :func:`contacts`: exact collision checks, every new contact once.

All take the trail (``points``, ``arc``, ``back``, ``delta``; see :mod:`shoal.trail`) and the
world (``circles``, ``edges``, ``edge_owner``, ``bounds``; see :mod:`shoal.obstacles`) as
arrays, and write into arrays the caller owns.
"""

from __future__ import annotations

import math

import numba
import numpy as np
from numpy.typing import NDArray

from .fish import wrap
from .obstacles import gap_gradient, point_gap
from .trail import trail_frame, trail_point

__all__ = ["avoid", "contacts", "give_way", "school_slots", "sweep_order"]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
BoolArray = NDArray[np.bool_]

_SQUEEZE = (0.75, 0.5, 0.25)  # fractions of the way from the trail to the nominal slot


@numba.njit(cache=True)
def sweep_order(pose: FloatArray, order: IntArray, axis: IntArray) -> None:  # pragma: no cover
    """Sort the fish along the school's longer axis, for sweep-and-prune pair tests, in place.

    ``order`` (n,) is the order of the step before and ``axis`` (1,) its axis (0 = x, 1 = y);
    the axis changes only once the other spread is 1.5 times wider. Insertion sort: between
    steps the order hardly changes, so this costs about n comparisons.
    """
    spread_x, spread_y = np.ptp(pose[:, 0]), np.ptp(pose[:, 1])
    if axis[0] == 0 and spread_y > 1.5 * spread_x:
        axis[0] = 1
    elif axis[0] == 1 and spread_x > 1.5 * spread_y:
        axis[0] = 0
    key = pose[:, axis[0]]
    for a in range(1, order.shape[0]):
        fish = order[a]
        b = a - 1
        while b >= 0 and key[order[b]] > key[fish]:
            order[b + 1] = order[b]
            b -= 1
        order[b + 1] = fish


@numba.njit(cache=True)
def school_slots(
    points: FloatArray,
    arc: FloatArray,
    back: FloatArray,
    delta: float,
    circles: FloatArray,
    edges: FloatArray,
    edge_owner: IntArray,
    bounds: FloatArray,
    leader_arc: float,
    frame_heading: float,
    rigid: bool,
    behind: FloatArray,
    beside: FloatArray,
    single_file: FloatArray,
    parking: FloatArray,
    park: bool,
    keep: float,
    safety: bool,
    spacing: float,
    slot: FloatArray,
    slot_heading: FloatArray,
    reference: FloatArray,
) -> None:  # pragma: no cover - compiled
    """Each follower's slot, the way it moves, and the virtual leader it is kept from.

    A follower ``behind[k]`` behind the leader and ``beside[k]`` to its left has its slot:

    * laid along the trail (``rigid`` False, for a column): ``behind[k]`` back along the path
      from the leader's progress ``leader_arc``, ``beside[k]`` along the path's left normal
      there; the column bends with the path and goes round each target behind the leader
      instead of meeting it head on;
    * rigid (other shapes): in a frame at the leader's point of the path turned to
      ``frame_heading`` (which the caller turns slowly), so that the shape turns as one and the
      followers never cross each other.

    With ``safety``, a slot closer than ``keep`` to an obstacle or wall is squeezed towards
    single file (``single_file[k]`` behind the leader on the path, which keeps the path
    clearance): 3/4, 1/2, 1/4 of the way, then all the way; with ``park``, a slot still unsafe
    (before the start, in a corner) is replaced by the follower's ``parking`` place. Each
    follower keeps its slot from a virtual leader (``reference``: x, y, heading) ``spacing``
    ahead of the slot along the way the slot moves.
    """
    cos_frame, sin_frame = math.cos(frame_heading), math.sin(frame_heading)
    anchor_x, anchor_y = trail_point(points, arc, back, leader_arc)
    for k in range(behind.shape[0]):
        if rigid:
            x = anchor_x - behind[k] * cos_frame - beside[k] * sin_frame
            y = anchor_y - behind[k] * sin_frame + beside[k] * cos_frame
            heading = frame_heading
        else:
            px, py, heading = trail_frame(points, arc, back, delta, leader_arc - behind[k])
            x = px - beside[k] * math.sin(heading)
            y = py + beside[k] * math.cos(heading)
        if safety and point_gap(x, y, circles, edges, edge_owner, bounds)[0] < keep:
            tx, ty, trail_heading = trail_frame(
                points, arc, back, delta, leader_arc - single_file[k]
            )
            fraction = 0.0
            for f in _SQUEEZE:
                cx, cy = tx + f * (x - tx), ty + f * (y - ty)
                if point_gap(cx, cy, circles, edges, edge_owner, bounds)[0] >= keep:
                    fraction = f
                    break
            x, y = tx + fraction * (x - tx), ty + fraction * (y - ty)
            if fraction < 0.5:
                heading = trail_heading
        if rigid:
            reference[k, 0] = x + spacing * math.cos(heading)
            reference[k, 1] = y + spacing * math.sin(heading)
            reference[k, 2] = heading
        else:
            reference[k, 0], reference[k, 1], reference[k, 2] = trail_frame(
                points, arc, back, delta, leader_arc - behind[k] + spacing
            )
        if park and point_gap(x, y, circles, edges, edge_owner, bounds)[0] < keep:
            x, y = parking[k, 0], parking[k, 1]
        slot[k, 0], slot[k, 1], slot_heading[k] = x, y, heading


@numba.njit(cache=True)
def avoid(
    pose: FloatArray,
    speed: FloatArray,
    turn_rate: FloatArray,
    v: FloatArray,
    w: FloatArray,
    circles: FloatArray,
    edges: FloatArray,
    edge_owner: IntArray,
    bounds: FloatArray,
    radius: float,
    keep: float,
    horizon: float,
    brake_time: float,
    max_speed: float,
    max_turn: float,
    rank: IntArray,
    order: IntArray,
    axis: int,
) -> None:  # pragma: no cover - compiled
    """The reactive safety layer: commands ``v``, ``w`` of a fish about to swim into an
    obstacle, a wall or another fish are slowed and turned away, in place.

    Each fish looks ``horizon`` ahead (its speed plus turn time constants: what it cannot avoid
    by then it will hit) along the arc it is on, at a quarter, half and all of the horizon, at
    the larger of its speed and its command. If the worst of those points comes closer than
    ``keep`` to an obstacle or wall (or the fish itself is), the fish turns towards the tangent
    of the obstacle's distance field nearer to where it means to go (straight away from it once
    closer than halfway between its radius and ``keep``), unless it already means to go away,
    turning the way that does not sweep its bow across the obstacle; its speed is cut in
    proportion to the gap ahead, and to nothing if it is itself closer than ``keep`` and
    heading in (the way out is then measured where it is). A fish nearly stopped (under a quarter
    of ``max_speed``) may still crawl into the water its probes found safe, no faster than it
    would cross it in the horizon: it turns and gets going instead of waiting in front of the
    obstacle for ever. Between fish, see :func:`give_way`,
    applied twice, so that a fish slowed by the first pass (behind another, say) is seen at its
    new speed by the fish behind it in the second. ``order`` and ``axis``: see
    :func:`sweep_order`.
    """
    n = pose.shape[0]
    step = 0.5 * radius
    cos, sin = np.cos(pose[:, 2]), np.sin(pose[:, 2])
    for i in range(n):
        x, y, heading = pose[i, 0], pose[i, 1], pose[i, 2]
        reach = min(max(speed[i], v[i], 1e-9), max_speed)
        gap_here = point_gap(x, y, circles, edges, edge_owner, bounds)[0]
        if gap_here - reach * horizon >= keep:  # no point within the horizon can be unsafe
            continue
        gap_ahead = np.inf
        ahead_x, ahead_y = x, y
        free = reach * horizon  # how far ahead the water is safe
        for fraction in (0.25, 0.5, 1.0):
            t = fraction * horizon
            mid = heading + 0.5 * turn_rate[i] * t
            px, py = x + reach * t * math.cos(mid), y + reach * t * math.sin(mid)
            gap = point_gap(px, py, circles, edges, edge_owner, bounds)[0]
            if gap < keep and free == reach * horizon:
                free = reach * t - reach * 0.25 * horizon
            if gap < gap_ahead:
                gap_ahead, ahead_x, ahead_y = gap, px, py
        if gap_ahead >= keep and gap_here >= keep:
            continue
        # the way out of the obstacle's reach: the gradient of its distance where it is nearest
        # (here if the fish is already too close, else at the worst probe ahead)
        near_x, near_y, near_gap = (
            (x, y, gap_here) if gap_here < keep else (ahead_x, ahead_y, gap_ahead)
        )
        away_x, away_y = gap_gradient(
            near_x, near_y, near_gap, step, circles, edges, edge_owner, bounds
        )
        away = math.atan2(away_y, away_x)
        # where the fish means to go: its heading turned by a second of its commanded rate
        intended = heading + min(max(w[i], -0.5 * math.pi), 0.5 * math.pi)
        if math.cos(intended - away) < 0.0:  # towards the obstacle: steer
            left, right = away + 0.5 * math.pi, away - 0.5 * math.pi
            wanted = left if abs(wrap(left - intended)) < abs(wrap(right - intended)) else right
            if gap_here < radius + 0.5 * (keep - radius):
                wanted = away
            # turn the way that does not sweep the bow across the obstacle
            turn = wrap(wanted - heading)
            into = wrap(away + math.pi - heading)
            if turn * into > 0 and abs(into) < abs(turn):
                turn -= math.copysign(2.0 * math.pi, turn)
            w[i] = min(max(2.0 * turn, -max_turn), max_turn)
        if gap_here < keep and math.cos(heading - away) < 0.0:  # too close, heading in: stop
            v[i] = 0.0
        elif gap_ahead <= gap_here:  # not already swimming away: slow down
            slowed = v[i] * min(max(gap_ahead / keep, 0.0), 1.0)
            crawl = free / horizon if speed[i] < 0.25 * max_speed else 0.0
            v[i] = min(v[i], max(slowed, crawl))
    if n > 1:
        separation = 2 * radius + (keep - radius)
        # each fish at the larger of its speed and its command, no faster than it can swim
        first_v, first_w = v.copy(), w.copy()
        planned = np.minimum(np.maximum(speed, v), max_speed)
        give_way(
            pose,
            cos,
            sin,
            speed,
            planned,
            rank,
            horizon,
            brake_time,
            separation,
            max_turn,
            0.1 * max_speed,
            order,
            axis,
            first_v,
            first_w,
        )
        if np.array_equal(first_v, v):  # nobody slowed: the second pass would do the same
            w[:] = first_w
            return
        planned = np.minimum(np.maximum(speed, first_v), max_speed)
        give_way(
            pose,
            cos,
            sin,
            speed,
            planned,
            rank,
            horizon,
            brake_time,
            separation,
            max_turn,
            0.1 * max_speed,
            order,
            axis,
            v,
            w,
        )


@numba.njit(cache=True)
def give_way(
    pose: FloatArray,
    cos: FloatArray,
    sin: FloatArray,
    speed: FloatArray,
    planned: FloatArray,
    rank: IntArray,
    horizon: float,
    brake_time: float,
    separation: float,
    max_turn: float,
    creep: float,
    order: IntArray,
    axis: int,
    v: FloatArray,
    w: FloatArray,
) -> None:  # pragma: no cover - compiled
    """Fish that would come closer than ``separation`` within ``horizon`` give way, in place.

    Going the same way in the same lane (within ``separation`` sideways), the fish behind (the
    one that sees the other ahead and is not itself ahead of it) keeps a time gap if the one
    ahead has the higher priority (lower ``rank``): no faster than the one ahead plus its gap
    beyond ``separation`` over ``brake_time`` (its speed lag: what it covers while slowing
    down). For each pair, the closest approach over the horizon is found at constant velocities
    (each fish at its ``planned`` speed); if it is too close: following as above, the fish
    behind slows to half the speed of the one ahead; otherwise (meeting head on, crossing, or in
    the way of a fish of higher priority), the fish of lower priority (higher ``rank``: the
    leader has rank 0, followers rank by their place in single file) crawls (at a quarter of the
    two speeds, but no slower than ``creep``, so that two stopped fish do not wait for each
    other for ever) and turns hard away from the other, which bears away and eases its speed.
    ``cos``, ``sin``: of the headings; ``order``, ``axis``: see :func:`sweep_order` (pairs are
    taken in that order, and no further once too far apart along the axis to meet).
    """
    n = pose.shape[0]
    fastest = planned.max()
    separation2 = separation * separation
    key = pose[order, axis]  # contiguous, in sweep order
    window = separation + fastest * horizon + planned[order] * horizon
    for a in range(n):
        for b in range(a + 1, n):
            if key[b] - key[a] >= window[a]:
                break
            p, r = order[a], order[b]
            i, j = min(p, r), max(p, r)
            ci, si = cos[i], sin[i]
            rx, ry = pose[j, 0] - pose[i, 0], pose[j, 1] - pose[i, 1]
            # too far apart to meet within the horizon: nothing to do
            reach = separation + (planned[i] + planned[j]) * horizon
            if rx * rx + ry * ry >= reach * reach:
                continue
            cj, sj = cos[j], sin[j]
            same_way = ci * cj + si * sj > 0.5
            ahead = rx * ci + ry * si  # j ahead of i, along i's heading
            behind = -(rx * cj + ry * sj)  # i ahead of j, along j's heading
            # one follows the other only if each sees it on its own side (two fish converging
            # side by side each see the other ahead: they cross) and the one ahead has the
            # higher priority (no fish waits behind one that may be waiting for it: a follower
            # in the leader's way gets out of it by the priority rule below)
            i_follows = same_way and ahead > 0 and behind <= 0 and rank[j] < rank[i]
            j_follows = same_way and behind > 0 and ahead <= 0 and rank[i] < rank[j]
            # in the same lane, the one behind keeps a time gap, no faster than the one ahead
            # plus what it can still close in a lag
            if i_follows and abs(ry * ci - rx * si) < separation:
                limit = speed[j] * (ci * cj + si * sj) + (ahead - separation) / brake_time
                v[i] = min(v[i], max(limit, 0.0))
            if j_follows and abs(ry * cj - rx * sj) < separation:
                limit = speed[i] * (ci * cj + si * sj) + (behind - separation) / brake_time
                v[j] = min(v[j], max(limit, 0.0))
            ux, uy = planned[j] * cj - planned[i] * ci, planned[j] * sj - planned[i] * si
            u2 = ux * ux + uy * uy
            t = 0.0 if u2 < 1e-18 else min(max(-(rx * ux + ry * uy) / u2, 0.0), horizon)
            cx, cy = rx + ux * t, ry + uy * t
            if cx * cx + cy * cy >= separation2:
                continue
            if i_follows or j_follows:
                # going the same way: the one behind slows to half the speed of the one ahead
                if i_follows:
                    v[i] = min(v[i], 0.5 * speed[j])
                else:
                    v[j] = min(v[j], 0.5 * speed[i])
                continue
            # meeting or crossing: the lesser fish crawls, and both turn away from each other
            low, high = (i, j) if rank[i] > rank[j] else (j, i)
            dx, dy = pose[high, 0] - pose[low, 0], pose[high, 1] - pose[low, 1]
            v[low] = min(v[low], max(0.25 * speed[high] + 0.25 * speed[low], creep))
            high_on_left = cos[low] * dy - sin[low] * dx > 0  # of the lesser fish
            low_on_left = cos[high] * dy - sin[high] * dx < 0  # of the other
            w[low] = -max_turn if high_on_left else max_turn
            w[high] = -0.5 * max_turn if low_on_left else 0.5 * max_turn
            v[high] = min(v[high], 0.5 * speed[high] + 0.5 * v[high])


@numba.njit(cache=True)
def contacts(
    pose: FloatArray,
    radius: float,
    circles: FloatArray,
    edges: FloatArray,
    edge_owner: IntArray,
    bounds: FloatArray,
    touching_obstacle: BoolArray,
    touching_fish: NDArray[np.int8],
    touching_pairs: IntArray,
    hit_obstacle: IntArray,
    hit_pair: IntArray,
    order: IntArray,
    sweep_axis: IntArray,
) -> tuple[int, int]:  # pragma: no cover - compiled
    """New contacts this step (fish are discs of ``radius``; touching counts).

    ``touching_obstacle`` (n,) and ``touching_fish`` (n, n; 1 where i < j touch) hold who
    touched what the step before, ``touching_pairs`` the touching pairs of fish as rows (i, j),
    ended by a row (-1, -1); all three are updated in place. A fish newly touching an obstacle
    or wall goes to ``hit_obstacle`` as a row (fish, which; see
    :func:`~shoal.obstacles.point_gap`), a pair of fish newly touching to ``hit_pair`` (rows
    i < j). Returns how many of each. ``order`` and
    ``sweep_axis`` are first brought up to date for this pose (see :func:`sweep_order`).
    """
    n = pose.shape[0]
    sweep_order(pose, order, sweep_axis)
    axis = sweep_axis[0]
    n_obstacle = 0
    for i in range(n):
        gap, which = point_gap(pose[i, 0], pose[i, 1], circles, edges, edge_owner, bounds)
        now = gap <= radius
        if now and not touching_obstacle[i]:
            hit_obstacle[n_obstacle, 0] = i
            hit_obstacle[n_obstacle, 1] = which
            n_obstacle += 1
        touching_obstacle[i] = now
    # pairs touching now (by sweep and prune; marked 2, new ones reported), then those of the
    # step before no longer touching (1 -> 0), then the list anew (2 -> 1)
    limit = 2.0 * radius
    n_new = 0
    for a in range(n):
        for b in range(a + 1, n):
            p, r = order[a], order[b]
            if pose[r, axis] - pose[p, axis] > limit:
                break
            dx, dy = pose[r, 0] - pose[p, 0], pose[r, 1] - pose[p, 1]
            if dx * dx + dy * dy <= limit * limit:
                i, j = min(p, r), max(p, r)
                if touching_fish[i, j] == 0 and n_new < hit_pair.shape[0]:
                    hit_pair[n_new, 0], hit_pair[n_new, 1] = i, j
                    n_new += 1
                touching_fish[i, j] = 2
    q = 0
    while q < touching_pairs.shape[0] and touching_pairs[q, 0] >= 0:
        i, j = touching_pairs[q, 0], touching_pairs[q, 1]
        if touching_fish[i, j] == 1:
            touching_fish[i, j] = 0
        q += 1
    q = 0
    for a in range(n):
        for b in range(a + 1, n):
            p, r = order[a], order[b]
            if pose[r, axis] - pose[p, axis] > limit:
                break
            i, j = min(p, r), max(p, r)
            if touching_fish[i, j] == 2:
                touching_fish[i, j] = 1
                touching_pairs[q, 0], touching_pairs[q, 1] = i, j
                q += 1
    if q < touching_pairs.shape[0]:
        touching_pairs[q] = -1
    return n_obstacle, n_new
