"""The barrier layer (shoal.sim.barrier): the exact two-unknown QP, and commands changed by
nothing when safe and minimally when not, against closed forms."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from scipy.optimize import minimize

import shoal
from conftest import EXAMPLES
from shoal.compiling import call_compiled
from shoal.fish import pku_fish
from shoal.geometry import Circle
from shoal.sim import simulate
from shoal.sim.barrier import BarrierRules, barrier, nearest_feasible
from shoal.sim.bundles import School, SweepIndex, fish_model
from shoal.sim.contacts import sweep_order
from shoal.sim.world import ObstacleArrays

FISH = pku_fish()
MODEL = fish_model(FISH, 0.1)
GAIN = 0.5
RULES_KEEP = 0.125
OFFSET = FISH.control_offset


def _rules(n: int, lag: float = 0.0) -> BarrierRules:
    return BarrierRules(
        offset=OFFSET,
        obstacle_distance=RULES_KEEP,
        pair_distance=2 * RULES_KEEP,
        gain=GAIN,
        reach=2 * FISH.max_speed / GAIN,
        lag=lag,
        rank=np.arange(n, dtype=np.int64),
    )


def _barrier(pose, v, w, world, drift=None, speed=None, lag=0.0):
    """One call of the layer (the fish at ``speed``, at rest by default, not turning); ``v``,
    ``w`` changed in place; returns ``changed``."""
    pose = np.asarray(pose, dtype=float)
    n = len(pose)
    sweep = SweepIndex(np.arange(n), np.zeros(1, np.int64))
    call_compiled(sweep_order, pose, sweep.order, sweep.axis)
    changed = np.zeros(n, np.int64)
    speeds = np.zeros(n) if speed is None else np.asarray(speed, dtype=float)
    school = School(pose, speeds, np.zeros(n))
    water = np.zeros((n, 2)) if drift is None else np.asarray(drift, dtype=float)
    moved, short = barrier(school, v, w, water, world, MODEL, _rules(n, lag), sweep, changed)
    # what it returns is what it marked, fish by fish
    assert (moved, short) == (np.count_nonzero(changed == 1), np.count_nonzero(changed == 2))
    return changed


def _qp_reference(a, b, target):
    """The same QP by scipy's SLSQP, from a feasible start."""
    result = minimize(
        lambda u: float(np.sum((u - target) ** 2)),
        np.zeros(2),
        jac=lambda u: 2 * (u - target),
        constraints=[{"type": "ineq", "fun": lambda u: a @ u - b, "jac": lambda u: a}],
        method="SLSQP",
        options={"ftol": 1e-12, "maxiter": 200},
    )
    assert result.success
    return result.x


def test_nearest_feasible_leaves_a_feasible_target():
    a = np.array([[1.0, 0.0], [0.0, 1.0]])
    b = np.array([-1.0, -1.0])
    assert call_compiled(nearest_feasible, a, b, 2, 0.3, -0.2) == (0.3, -0.2, True)


def test_nearest_feasible_projects_onto_one_line_and_into_a_corner():
    a = np.array([[1.0, 0.0], [0.0, 1.0]])
    b = np.array([1.0, 2.0])
    # only the first violated: the projection onto x = 1
    x, y, found = call_compiled(nearest_feasible, a, b, 2, 0.0, 3.0)
    assert found and (x, y) == pytest.approx((1.0, 3.0))
    # both violated: the corner
    x, y, found = call_compiled(nearest_feasible, a, b, 2, 0.0, 0.0)
    assert found and (x, y) == pytest.approx((1.0, 2.0))


def test_nearest_feasible_says_when_nothing_is_feasible():
    a = np.array([[1.0, 0.0], [-1.0, 0.0]])
    b = np.array([1.0, 0.0])  # x >= 1 and x <= 0
    assert not call_compiled(nearest_feasible, a, b, 2, 0.5, 0.0)[2]


def test_nearest_feasible_matches_a_general_solver():
    rng = np.random.default_rng(7)
    for _ in range(200):
        k = int(rng.integers(1, 9))
        angles = rng.uniform(-np.pi, np.pi, k)
        a = np.column_stack([np.cos(angles), np.sin(angles)])
        b = -rng.uniform(0.05, 1.0, k)  # the origin is always feasible
        target = rng.uniform(-3, 3, 2)
        x, y, found = call_compiled(nearest_feasible, a, b, k, *target)
        assert found
        assert np.all(a @ np.array([x, y]) >= b - 1e-9)
        np.testing.assert_allclose([x, y], _qp_reference(a, b, target), atol=1e-5)


def test_a_safe_command_is_not_changed():
    world = ObstacleArrays.build((0.0, 0.0, 10.0, 10.0), (Circle((8.0, 8.0), 0.5),))
    v, w = np.array([0.25]), np.array([0.3])
    changed = _barrier([[3.0, 3.0, 0.4]], v, w, world)
    assert changed[0] == 0 and v[0] == 0.25 and w[0] == 0.3


def test_a_fish_heading_at_a_wall_is_slowed_to_the_barrier_rate():
    # heading straight at the wall x = 0; the controlled point at x = 0.3 + OFFSET
    world = ObstacleArrays.build((0.0, 0.0, 10.0, 10.0), ())
    v, w = np.array([0.3]), np.array([0.0])
    changed = _barrier([[0.3 + OFFSET, 5.0, math.pi]], v, w, world)
    h = 0.3 - RULES_KEEP
    assert changed[0] == 1
    assert v[0] == pytest.approx(GAIN * h) and w[0] == pytest.approx(0.0, abs=1e-12)


def test_a_fish_already_swimming_at_a_wall_counts_its_braking_distance_off_the_barrier():
    # at speed s towards the wall, the barrier is the gap less lag s: the command is cut further
    world = ObstacleArrays.build((0.0, 0.0, 10.0, 10.0), ())
    lag, s = 1.5, 0.1
    v, w = np.array([0.3]), np.array([0.0])
    _barrier([[0.5 + OFFSET, 5.0, math.pi]], v, w, world, speed=[s], lag=lag)
    assert v[0] == pytest.approx(GAIN * (0.5 - RULES_KEEP - lag * s))
    # swimming away, nothing is counted off
    v, w = np.array([0.3]), np.array([0.0])
    changed = _barrier([[0.5 + OFFSET, 5.0, 0.0]], v, w, world, speed=[s], lag=lag)
    assert changed[0] == 0 and v[0] == 0.3


def test_a_fish_at_an_angle_to_a_wall_keeps_its_sideways_motion():
    # heading 15 degrees off the wall's inward normal: the normal part is cut to the barrier
    # rate, the sideways part kept; v and w follow from u by the offset point's map
    world = ObstacleArrays.build((0.0, 0.0, 10.0, 10.0), ())
    theta = math.pi - math.radians(15)  # within the turn limit: |w| < max_turn
    x = 0.3
    qx = x + OFFSET * math.cos(theta)
    v0 = 0.3
    v, w = np.array([v0]), np.array([0.0])
    _barrier([[x, 5.0, theta]], v, w, world)
    ux, uy = -GAIN * (qx - RULES_KEEP), v0 * math.sin(theta)
    c, s = math.cos(theta), math.sin(theta)
    assert v[0] == pytest.approx(c * ux + s * uy)
    assert w[0] == pytest.approx((-s * ux + c * uy) / OFFSET)
    assert abs(w[0]) < FISH.max_turn_rate


def test_the_leader_keeps_its_command_and_a_follower_takes_the_whole_share():
    # fish 1 swims straight at fish 0 (the leader), which swims away more slowly
    world = ObstacleArrays.build((0.0, 0.0, 10.0, 10.0), ())
    pose = [[5.0, 5.0, 0.0], [4.6, 5.0, 0.0]]
    v, w = np.array([0.1, 0.3]), np.array([0.0, 0.0])
    changed = _barrier(pose, v, w, world)
    assert changed[0] == 0 and v[0] == 0.1
    d = 0.4  # between the controlled points, both OFFSET ahead on the same heading
    allowed = 0.1 + GAIN * (d - 2 * RULES_KEEP)  # closing no faster than gain h
    assert v[1] == pytest.approx(allowed) and w[1] == pytest.approx(0.0, abs=1e-12)


def test_two_followers_share_the_barrier_equally():
    world = ObstacleArrays.build((0.0, 0.0, 10.0, 10.0), ())
    pose = [[1.0, 1.0, 0.0], [5.0, 5.0, 0.0], [5.5, 5.0, math.pi]]  # 1 and 2 head on
    v, w = np.array([0.0, 0.3, 0.3]), np.array([0.0, 0.0, 0.0])
    _barrier(pose, v, w, world)
    d = 0.5 - 2 * OFFSET
    shortfall = -GAIN * (d - 2 * RULES_KEEP) + 0.6  # closing at 0.6 now
    assert v[1] == pytest.approx(0.3 - 0.5 * shortfall)
    assert v[2] == pytest.approx(0.3 - 0.5 * shortfall)


def test_the_current_counts_in_the_barrier():
    # carried at 0.1 towards the wall, a still fish must swim out at the barrier's rate
    world = ObstacleArrays.build((0.0, 0.0, 10.0, 10.0), ())
    v, w = np.array([0.0]), np.array([0.0])
    x = 0.2
    _barrier([[x, 5.0, 0.0]], v, w, world, drift=[[-0.1, 0.0]])
    h = x + OFFSET - RULES_KEEP
    assert v[0] == pytest.approx(max(0.1 - GAIN * h, 0.0))


def test_where_nothing_is_feasible_the_least_violation_is_taken():
    # too close to the wall and facing it: a fish cannot back away; the nearest command that
    # falls short by least is a hard turn at no speed or away
    world = ObstacleArrays.build((0.0, 0.0, 10.0, 10.0), ())
    v, w = np.array([0.3]), np.array([0.0])
    changed = _barrier([[0.11 - OFFSET + 0.1, 5.0, math.pi]], v, w, world)
    assert changed[0] == 2
    assert v[0] == pytest.approx(0.0, abs=1e-6)


@pytest.mark.parametrize("kind", ["fuzzy", "l-psi"])
def test_a_school_steered_by_barriers_completes_clean(kind):
    scenario = shoal.load_scenario(EXAMPLES / "narrow_gap.toml")
    scenario = dataclasses.replace(
        scenario,
        formation=dataclasses.replace(scenario.formation, shape="wedge", followers=4),
        controller=dataclasses.replace(scenario.controller, kind=kind),
        simulation=dataclasses.replace(scenario.simulation, steering="barrier"),
    )
    result = simulate(scenario, shoal.plan(scenario))
    assert result.status == "completed" and not result.collisions


def test_the_sweep_only_saves_work_whichever_axis_it_runs_along():
    # the pairs found along x and along y are the same pairs: the same commands, bit for bit
    rng = np.random.default_rng(11)
    world = ObstacleArrays.build((0.0, 0.0, 6.0, 6.0), (Circle((3.0, 3.0), 0.6),))
    n = 40
    pose = np.column_stack(
        [rng.uniform(0.3, 5.7, n), rng.uniform(0.3, 5.7, n), rng.uniform(-np.pi, np.pi, n)]
    )
    v0, w0 = rng.uniform(0, FISH.max_speed, n), rng.uniform(-0.7, 0.7, n)
    results = []
    for axis in (0, 1):
        sweep = SweepIndex(np.argsort(pose[:, axis], kind="stable"), np.array([axis]))
        v, w = v0.copy(), w0.copy()
        school = School(pose, np.zeros(n), np.zeros(n))
        changed = np.zeros(n, np.int64)
        barrier(school, v, w, np.zeros((n, 2)), world, MODEL, _rules(n), sweep, changed)
        results.append((v, w, changed))
    assert np.count_nonzero(results[0][2]) > 5  # the school is crowded: barriers bind
    for first, second in zip(results[0], results[1], strict=True):
        np.testing.assert_array_equal(first, second)
