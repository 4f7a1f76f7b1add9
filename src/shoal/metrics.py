"""How well the school did: formation errors, clearances, collisions, effort.

:func:`evaluate` turns a :class:`~shoal.sim.SimulationResult` into plain numbers.

The headline is each follower's *slot error*: the distance from its controlled point to the
point its slot asks for (the point at l_d, psi_d from the reference it keeps its slot from,
after the safety layer's squeeze), RMS over the run (``slot_error_rms``) and over the steps
when its slot is in open water (``slot_error_rms_open``: the formation's own slot, unsqueezed,
puts the fish's body at least its radius plus the safety margin from every obstacle and wall,
so that the formation could be held there as designed). The distance error l - l_d and the
bearing error psi - psi_d (wrapped) of the same point from the same reference (Desai et al.'s
l and psi) are secondary: the bearing error is large whenever the follower is near its
reference, and near 180 deg when it is on the wrong side of it. A follower has *settled* once
both stay within 10% of l_d and 10 degrees for at least 5 s.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import numpy as np
from numpy.typing import NDArray

from .controllers import relative_state
from .errors import check_argument
from .fish import wrap_angle
from .scenario import Scenario, safety_margin
from .sim import SimulationResult, obstacle_distances

__all__ = [
    "Metrics",
    "evaluate",
    "formation_errors",
    "least_separation",
    "open_water_slots",
    "slot_errors",
]

FloatArray = NDArray[np.float64]

SETTLE_DISTANCE = 0.1  # of l_d
SETTLE_BEARING = np.radians(10.0)
SETTLE_HOLD = 5.0  # s


@dataclass(frozen=True)
class Metrics:
    """The numbers of one run; lengths in world units, angles in degrees, times in seconds.

    ``slot_error_rms`` and ``slot_error_rms_open`` (None for a follower whose slot is never in
    open water) are the headline: see the module's notes for how they are measured.

    Per-follower lists are in follower order (follower 1 first); per-fish lists start with the
    leader.

    ``min_obstacle_clearance`` is measured from the fish's disc (centre distance minus the
    radius: 0 is touching), ``min_fish_separation`` between centres (twice the radius is
    touching; None for a lone fish). ``gear_changes`` counts every change of either gear,
    ``gear_jumps`` those of two gears or more at once (maximum-membership chatter).
    ``guard_interventions``: how many commands the guard replaced (:mod:`shoal.sim.guard`), over
    all fish and steps.
    """

    status: str
    mission_time: float
    collisions: int
    distance_error_rms: list[float]
    distance_error_rms_settled: list[float]
    distance_error_max: list[float]
    bearing_error_rms: list[float]
    bearing_error_rms_settled: list[float]
    bearing_error_max: list[float]
    settling_time: list[float | None]
    min_obstacle_clearance: float
    min_fish_separation: float | None
    distance_swum: list[float]
    gear_changes: list[int]
    gear_jumps: list[int]
    guard_interventions: int
    slot_error_rms: list[float] = field(default_factory=list)
    slot_error_rms_open: list[float | None] = field(default_factory=list)
    slot_error_max: list[float] = field(default_factory=list)

    def to_dict(self) -> dict[str, object]:
        return asdict(self)


def formation_errors(result: SimulationResult) -> tuple[FloatArray, FloatArray]:
    """(l - l_d, wrap(psi - psi_d)) of every follower at every step, shapes (T, m)."""
    steps, m = result.desired_distance.shape
    if m == 0:
        return np.zeros((steps, 0)), np.zeros((steps, 0))
    poses = result.poses[:, 1:].reshape(-1, 3)
    references = result.reference_poses.reshape(-1, 3)
    distance, bearing, _ = relative_state(poses, references, result.fish.control_offset)
    e_distance = distance.reshape(steps, m) - result.desired_distance
    e_bearing = bearing.reshape(steps, m) - result.desired_bearing
    return e_distance, wrap_angle(e_bearing)


def slot_errors(result: SimulationResult) -> FloatArray:
    """How far each follower's controlled point is from the point its slot asks for, at every
    step, (T, m), in world units.

    The slot is the point at (l_d, psi_d) from the reference and the follower's point at (l, psi)
    (Desai et al.'s polar coordinates in the reference's frame), so the distance between them
    is, by the law of cosines, sqrt(l^2 + l_d^2 - 2 l l_d cos(psi - psi_d)).
    """
    steps, m = result.desired_distance.shape
    if m == 0:
        return np.zeros((steps, 0))
    poses = result.poses[:, 1:].reshape(-1, 3)
    references = result.reference_poses.reshape(-1, 3)
    distance, bearing, _ = relative_state(poses, references, result.fish.control_offset)
    length = distance.reshape(steps, m)
    wanted = result.desired_distance
    cross = 2.0 * length * wanted * np.cos(bearing.reshape(steps, m) - result.desired_bearing)
    return np.asarray(np.sqrt(np.maximum(length**2 + wanted**2 - cross, 0.0)), dtype=float)


def open_water_slots(result: SimulationResult, scenario: Scenario) -> NDArray[np.bool_]:
    """Whether each follower's own slot is in open water at each step, (T, m): the formation's
    slot (l_d, psi_d as designed, before any squeeze) from the reference the follower keeps it
    from puts the fish's body (``control_offset`` behind the slot point, with the reference's
    heading) at least its radius plus the safety margin from every obstacle and wall."""
    steps, m = result.desired_distance.shape
    if m == 0:
        return np.zeros((steps, 0), dtype=bool)
    reference = result.reference_poses  # (T, m, 3)
    heading = reference[..., 2]
    angle = heading + result.formation.bearing[None, :]
    slot = reference[..., :2] + result.formation.distance[None, :, None] * np.stack(
        [np.cos(angle), np.sin(angle)], axis=-1
    )
    body = slot - result.fish.control_offset * np.stack([np.cos(heading), np.sin(heading)], -1)
    clearance = obstacle_distances(scenario, body.reshape(-1, 2)).reshape(steps, m)
    return np.asarray(clearance >= result.fish.radius + safety_margin(scenario))


def _settling(
    e_distance: FloatArray, e_bearing: FloatArray, limit: FloatArray, times: FloatArray, dt: float
) -> list[float | None]:
    hold = max(1, round(SETTLE_HOLD / dt))
    inside = (np.abs(e_distance) <= SETTLE_DISTANCE * limit) & (np.abs(e_bearing) <= SETTLE_BEARING)
    out: list[float | None] = []
    for k in range(inside.shape[1]):
        column = inside[:, k].astype(int)
        runs = np.convolve(column, np.ones(hold, dtype=int), mode="valid")
        where = np.flatnonzero(runs == hold)
        out.append(float(times[where[0]]) if where.size else None)
    return out


def _rms(values: FloatArray) -> float:
    return float(np.sqrt(np.mean(values**2))) if values.size else 0.0


def least_separation(positions: FloatArray) -> float | None:
    """The least distance between the centres of two fish over a run, from their
    ``positions`` (T, n, 2); None for a lone fish. Every distance is ``np.hypot``'s.

    Up to ``_ALL_PAIRS_UP_TO`` fish, every pair at every step, a block of steps at a time
    (at most ``_PAIRS_AT_ONCE`` distances in memory); beyond, each step's nearest neighbour
    of every fish, found with a k-d tree (:class:`scipy.spatial.cKDTree`): time and memory
    n log n a step. (All pairs of all steps at once took T n^2 x 24 bytes: 2 GB for 150 fish
    over 3437 steps, more than the machine for a few hundred.)"""
    n = positions.shape[1]
    if n < 2:
        return None
    if n > _ALL_PAIRS_UP_TO:
        return _least_to_nearest(positions)
    least = np.inf
    block = max(1, _PAIRS_AT_ONCE // (n * n))
    for first in range(0, len(positions), block):
        frames = positions[first : first + block]
        apart = frames[:, :, None, :] - frames[:, None, :, :]
        distance = np.hypot(apart[..., 0], apart[..., 1])
        distance[:, np.arange(n), np.arange(n)] = np.inf
        least = min(least, float(distance.min()))
    return least


_ALL_PAIRS_UP_TO = 64  # fish (beyond, a k-d tree a step is the quicker: about 65 us a step)
_PAIRS_AT_ONCE = 2**22  # distances (100 MB of work space)


def _least_to_nearest(positions: FloatArray) -> float:
    """:func:`least_separation` through each step's nearest neighbours (a k-d tree)."""
    from scipy.spatial import cKDTree  # here: scipy.spatial is slow to import

    least = np.inf
    for frame in positions:
        _, nearest = cKDTree(frame).query(frame, k=2)
        # (fish at one point: the second nearest may be the fish itself, at 0 as the other)
        apart = frame - frame[nearest[:, 1]]
        least = min(least, float(np.hypot(apart[:, 0], apart[:, 1]).min()))
    return least


def evaluate(result: SimulationResult, scenario: Scenario) -> Metrics:
    """The metrics of ``result`` (a run of ``scenario``)."""
    check_argument(result, SimulationResult, "evaluate: result")
    check_argument(scenario, Scenario, "evaluate: scenario")
    times = result.times
    dt = float(times[1] - times[0]) if len(times) > 1 else scenario.simulation.dt
    e_distance, e_bearing = formation_errors(result)
    m = e_distance.shape[1]
    settle = _settling(e_distance, e_bearing, result.desired_distance, times, dt)
    settled_rms_d, settled_rms_b = [], []
    for k in range(m):
        start = 0 if settle[k] is None else round((settle[k] or 0.0) / dt)
        settled_rms_d.append(_rms(e_distance[start:, k]))
        settled_rms_b.append(float(np.degrees(_rms(e_bearing[start:, k]))))
    positions = result.poses[:, :, :2]
    gaps = obstacle_distances(scenario, positions.reshape(-1, 2)) - result.fish.radius
    separation = least_separation(positions)
    swum = np.hypot(*np.diff(positions, axis=0).transpose(2, 0, 1)).sum(axis=0)
    changes = (np.diff(result.speed_gears, axis=0) != 0).sum(axis=0) + (
        np.diff(result.direction_gears, axis=0) != 0
    ).sum(axis=0)
    jumps = (np.abs(np.diff(result.speed_gears, axis=0)) >= 2).sum(axis=0) + (
        np.abs(np.diff(result.direction_gears, axis=0)) >= 2
    ).sum(axis=0)
    slot = slot_errors(result)
    open_water = open_water_slots(result, scenario)
    return Metrics(
        status=result.status,
        mission_time=float(times[-1]),
        collisions=len(result.collisions),
        distance_error_rms=[_rms(e_distance[:, k]) for k in range(m)],
        distance_error_rms_settled=settled_rms_d,
        distance_error_max=[float(np.abs(e_distance[:, k]).max()) for k in range(m)],
        bearing_error_rms=[float(np.degrees(_rms(e_bearing[:, k]))) for k in range(m)],
        bearing_error_rms_settled=settled_rms_b,
        bearing_error_max=[float(np.degrees(np.abs(e_bearing[:, k]).max())) for k in range(m)],
        settling_time=settle,
        min_obstacle_clearance=float(gaps.min()),
        min_fish_separation=separation,
        distance_swum=[float(v) for v in swum],
        gear_changes=[int(v) for v in changes],
        gear_jumps=[int(v) for v in jumps],
        guard_interventions=result.guarded,
        slot_error_rms=[_rms(slot[:, k]) for k in range(m)],
        slot_error_rms_open=[
            _rms(slot[open_water[:, k], k]) if open_water[:, k].any() else None for k in range(m)
        ],
        slot_error_max=[float(slot[:, k].max()) for k in range(m)],
    )
