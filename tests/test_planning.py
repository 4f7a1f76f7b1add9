"""Planner: closed forms, exact solvers and invariants as oracles."""

from __future__ import annotations

import dataclasses
import itertools
import json
import math

import numpy as np
import pytest
import shapely
from shapely.geometry import Point
from shapely.geometry import Polygon as ShapelyPolygon

import shoal
from conftest import EXAMPLES, run_cli
from shoal import Circle, Polygon, plan
from shoal.geometry import build_free_space, inflate_obstacle
from shoal.planning import find_legs
from shoal.planning.grid import EIGHT_NEIGHBOURS, SIXTEEN_NEIGHBOURS, build_grid, grid_colony
from shoal.planning.legs import visibility_legs
from shoal.planning.order import ORDER_METHODS, exact_order, order_tour, two_opt
from shoal.scenario import (
    ColonySettings,
    GridSettings,
    Mission,
    PlannerSettings,
    Scenario,
    World,
    grid_spacing,
    scenario_from_dict,
)


def _scenario(obstacles, start, targets, bounds=(0.0, 0.0, 10.0, 10.0), seed=0, **planner):
    return Scenario(
        world=World(bounds=bounds, obstacles=tuple(obstacles)),
        mission=Mission(start=start, targets=tuple(targets)),
        planner=PlannerSettings(**planner),
        seed=seed,
    )


def random_scenario(seed: int, n_targets: int = 5, n_obstacles: int = 4, **planner) -> Scenario:
    """Circles and triangles at random, targets where there is room for the clearance."""
    rng = np.random.default_rng(seed)
    clearance = planner.setdefault("clearance", 0.3)
    obstacles: list = []
    while len(obstacles) < n_obstacles:
        c = rng.uniform(1.5, 8.5, 2)
        if rng.random() < 0.5:
            obstacles.append(
                Circle(center=(float(c[0]), float(c[1])), radius=float(rng.uniform(0.3, 1)))
            )
        else:
            angles = np.sort(rng.uniform(0, 2 * np.pi, 3))
            vertices = c + rng.uniform(0.4, 1.2) * np.c_[np.cos(angles), np.sin(angles)]
            obstacles.append(Polygon(vertices=tuple(map(tuple, vertices.round(3)))))
    blocked = shapely.union_all([inflate_obstacle(o, clearance + 0.05) for o in obstacles])
    points: list[tuple[float, float]] = []
    while len(points) < n_targets + 1:
        p = rng.uniform(0.5, 9.5, 2)
        if not blocked.covers(Point(p)):
            points.append((float(p[0]), float(p[1])))
    return _scenario(obstacles, points[0], points[1:], seed=seed, **planner)


def independent_clearance(waypoints, scenario: Scenario) -> float:
    """Least distance of the path to obstacles and walls, computed here with shapely alone."""
    line = shapely.LineString(waypoints)
    xmin, ymin, xmax, ymax = scenario.world.bounds
    least = shapely.box(xmin, ymin, xmax, ymax).exterior.distance(line)
    for o in scenario.world.obstacles:
        if isinstance(o, Circle):
            least = min(least, line.distance(Point(o.center)) - o.radius)
        else:
            least = min(least, line.distance(ShapelyPolygon(o.vertices)))
    return least


def path_length(waypoints) -> float:
    return float(np.hypot(*np.diff(np.asarray(waypoints), axis=0).T).sum())


# --- legs ------------------------------------------------------------------------------------


@pytest.mark.parametrize(("radius", "half_distance"), [(1.0, 3.0), (0.5, 4.0), (2.0, 2.5)])
def test_visibility_matches_tangent_arc_tangent_around_one_circle(radius, half_distance):
    free = build_free_space((-10, -10, 10, 10), [Circle((0.0, 0.0), radius)], 0.0, segments=512)
    points = np.array([[-half_distance, 0.0], [half_distance, 0.0]])
    tangent = math.sqrt(half_distance**2 - radius**2)
    arc = radius * (math.pi - 2 * math.acos(radius / half_distance))
    exact = 2 * tangent + arc
    length = visibility_legs(free, points).lengths[0, 1]
    assert length >= exact - 1e-9  # the polygon is circumscribed: never shorter
    assert length == pytest.approx(exact, rel=1e-4)


def test_visibility_around_a_square_is_the_corner_path():
    # a square [-1, 1]^2 between (-3, 0) and (3, 0): over the top corners (or the bottom ones)
    square = Polygon(((-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)))
    free = build_free_space((-10, -10, 10, 10), [square], 0.0)
    legs = visibility_legs(free, np.array([[-3.0, 0.0], [3.0, 0.0]]))
    assert legs.lengths[0, 1] == pytest.approx(2 * math.hypot(2, 1) + 2)


def test_visibility_in_open_water_is_the_straight_line():
    free = build_free_space((0, 0, 10, 10), [], 0.0)
    points = np.array([[1.0, 1.0], [9.0, 4.0], [3.0, 8.0]])
    lengths = visibility_legs(free, points).lengths
    expected = np.hypot(*(points[:, None] - points[None]).transpose(2, 0, 1))
    np.testing.assert_allclose(lengths, expected, atol=1e-12)


@pytest.mark.parametrize("seed", range(6))
def test_visibility_is_never_longer_than_any_grid_path(seed):
    scenario = random_scenario(seed, n_targets=3)
    _, exact = find_legs(scenario)
    for method in ["grid-astar", "grid-aco"]:
        other = dataclasses.replace(
            scenario,
            planner=dataclasses.replace(
                scenario.planner, legs=method, grid=GridSettings(resolution=0.25, iterations=10)
            ),
        )
        _, result = find_legs(other)
        finite = np.isfinite(result.legs.lengths)
        assert np.all(exact.legs.lengths[finite] <= result.legs.lengths[finite] + 1e-9)


@pytest.mark.parametrize("seed", range(6))
def test_grid_aco_never_beats_grid_astar_on_the_same_grid(seed):
    scenario = random_scenario(seed, n_targets=2)
    free = build_free_space(scenario.world.bounds, scenario.world.obstacles, 0.3)
    grid = build_grid(free, np.asarray(scenario.mission.points), 0.3)
    from shoal.planning.grid import grid_astar_legs

    _, exact = grid_astar_legs(grid, free)
    rng = np.random.default_rng(seed)
    for rule in ["paper", "bounded"]:
        for i, j in [(0, 1), (1, 2), (0, 2)]:
            walk = grid_colony(grid, i, j, GridSettings(rule=rule, iterations=15), rng)
            assert walk.length >= exact[i, j] - 1e-9
            # the walk is a real walk on the grid: consecutive nodes are joined by an edge
            for a, b in itertools.pairwise(walk.nodes):
                assert b in grid.indices[grid.indptr[a] : grid.indptr[a + 1]]
            assert walk.nodes[0] == i and walk.nodes[-1] == j
            # best-so-far never increases
            assert np.all(np.diff(walk.best_history) <= 0)


@pytest.mark.parametrize("across", [1, 2, 3])
@pytest.mark.parametrize("steps", ["eight", "sixteen"])
def test_a_lattice_one_to_three_nodes_across_joins_only_nodes_one_step_apart(across, steps):
    """A lattice two nodes across, with the knight's steps, paired its rows with a slice that
    meant "to the end" instead of "none" (a broadcast ValueError from a 5 km x 10 m river's
    time grid). Oracle: the full lattice's edges, counted by hand from the steps, each one
    step long."""
    spacing, along = 1.0, 6
    free = build_free_space((0.0, 0.0, along - 1.0, across - 1.0), (), 0.0)
    neighbours = EIGHT_NEIGHBOURS if steps == "eight" else SIXTEEN_NEIGHBOURS
    grid = build_grid(free, np.empty((0, 2)), spacing, neighbours)
    assert len(grid.nodes) == along * across
    rows, cols, weights = grid.edges
    offsets = np.abs(np.rint(grid.nodes[cols] - grid.nodes[rows])).astype(int)
    allowed = {(abs(di), abs(dj)) for di, dj in neighbours}
    assert {tuple(o) for o in offsets} <= allowed | {(dj, di) for di, dj in allowed}
    np.testing.assert_allclose(weights, np.hypot(*offsets.T) * spacing)
    expected = sum(max(0, along - abs(di)) * max(0, across - abs(dj)) for di, dj in neighbours)
    assert len(weights) == expected


def test_the_default_grid_leaves_twenty_nodes_across_water_long_and_narrow():
    """By default a hundredth of the larger side: a river 5 km long and 10 m wide had 51 m
    between nodes, one row across, and its time legs "could not be reached"."""

    def spacing(width: float, height: float) -> float:
        return grid_spacing(
            scenario_from_dict(
                {
                    "world": {"bounds": [0.0, 0.0, width, height]},
                    "mission": {"start": [1.0, 1.0], "targets": [[2.0, 2.0]]},
                }
            )
        )

    assert spacing(20.0, 20.0) == pytest.approx(0.2)  # as before: 20 / 100
    assert spacing(30.0, 10.0) == pytest.approx(0.3)  # the river example, as before
    assert spacing(5000.0, 10.0) == pytest.approx(0.5)  # 10 / 20, not 5000 / 100


# --- order -----------------------------------------------------------------------------------


@pytest.mark.parametrize("method", sorted(ORDER_METHODS))
@pytest.mark.parametrize("closed", [True, False])
def test_every_point_on_the_start_is_ordered_at_length_zero(method, closed):
    """Three targets on the start (found by the property test's thorough profile): MAX-MIN's
    tau_max = Q / (rho L) divided by zero. Oracle: a tour of no length is the optimum."""
    tour = order_tour(np.zeros((4, 4)), method, rng=0, closed=closed)
    assert tour.length == 0.0
    assert sorted(tour.order[:4]) == [0, 1, 2, 3] and tour.order[0] == 0


def _brute_force(lengths, closed):
    n = len(lengths)
    best = math.inf
    for perm in itertools.permutations(range(1, n)):
        order = (0, *perm, 0) if closed else (0, *perm)
        best = min(best, sum(lengths[a, b] for a, b in itertools.pairwise(order)))
    return best


@pytest.mark.parametrize("closed", [True, False])
@pytest.mark.parametrize("seed", range(12))
def test_exact_matches_brute_force_and_nothing_beats_exact(seed, closed):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(2, 9))
    xy = rng.random((n, 2))
    lengths = np.hypot(*(xy[:, None] - xy[None]).transpose(2, 0, 1))
    brute = _brute_force(lengths, closed)
    assert exact_order(lengths, closed).length == pytest.approx(brute, abs=1e-12)
    for name in ORDER_METHODS:
        for local_search in ["2-opt", "none"]:
            settings = ColonySettings(iterations=10, local_search=local_search)
            result = order_tour(lengths, name, settings, rng=seed, closed=closed)
            order = result.order
            assert order[0] == 0
            assert sorted(order[:n]) == list(range(n))  # every point exactly once
            assert len(order) == n + closed
            if closed:
                assert order[-1] == 0
            assert result.length >= brute - 1e-9
            assert result.length == pytest.approx(
                sum(lengths[a, b] for a, b in itertools.pairwise(order))
            )


def test_colony_histories_are_consistent():
    rng = np.random.default_rng(5)
    xy = rng.random((20, 2))
    lengths = np.hypot(*(xy[:, None] - xy[None]).transpose(2, 0, 1))
    for name in ["ant-system", "acs", "mmas"]:
        result = order_tour(lengths, name, ColonySettings(iterations=30), rng=1)
        assert len(result.best_history) == len(result.mean_history) == 30
        assert np.all(np.diff(result.best_history) <= 0)  # best so far never increases
        assert np.all(result.mean_history >= result.best_history - 1e-9)
        assert result.best_history[-1] == pytest.approx(result.length)
        first = int(np.flatnonzero(result.best_history == result.best_history[-1])[0]) + 1
        assert result.best_iteration == first


def test_two_opt_reaches_a_local_optimum():
    rng = np.random.default_rng(3)
    xy = rng.random((40, 2))
    lengths = np.hypot(*(xy[:, None] - xy[None]).transpose(2, 0, 1))
    tour = two_opt(rng.permutation(40), lengths, neighbours=39)
    assert sorted(tour) == list(range(40))
    total = lengths[tour, np.roll(tour, -1)].sum()
    # no 2-opt move improves it any more
    n = len(tour)
    for i in range(n):
        for j in range(i + 2, n):
            a, b, c, d = tour[i], tour[(i + 1) % n], tour[j], tour[(j + 1) % n]
            if a == d:
                continue
            assert lengths[a, c] + lengths[b, d] >= lengths[a, b] + lengths[c, d] - 1e-9
    assert total > 0


# --- whole plans -----------------------------------------------------------------------------


ALL_LEGS = ["visibility", "grid-astar", "grid-aco"]


@pytest.mark.parametrize("legs", ALL_LEGS)
@pytest.mark.parametrize("seed", range(4))
def test_plans_keep_the_clearance_and_visit_every_target_once(seed, legs):
    scenario = random_scenario(seed, legs=legs, grid=GridSettings(iterations=10))
    result = plan(scenario)
    n = len(scenario.mission.points)
    assert sorted(result.order[:-1]) == list(range(n))
    assert result.order[0] == result.order[-1] == 0
    np.testing.assert_allclose(
        result.waypoints[result.visits], np.asarray(scenario.mission.points)[result.order]
    )
    clearance = independent_clearance(result.waypoints, scenario)
    assert clearance >= scenario.planner.clearance - 1e-9
    assert result.min_clearance == pytest.approx(clearance, abs=1e-9)
    assert result.length == pytest.approx(path_length(result.waypoints))
    assert result.optimum is not None
    assert result.length >= result.optimum - 1e-9  # nothing beats visibility + exact


@pytest.mark.parametrize("seed", range(8))
def test_default_plan_is_within_one_percent_of_the_optimum(seed):
    scenario = random_scenario(100 + seed, n_targets=7, n_obstacles=6)
    result = plan(scenario)
    assert result.gap_percent is not None
    assert result.gap_percent <= 1.0


def test_same_seed_same_plan_different_seed_different_walks():
    scenario = random_scenario(3, legs="grid-aco", grid=GridSettings(iterations=8))
    first, again = plan(scenario), plan(scenario)
    np.testing.assert_array_equal(first.waypoints, again.waypoints)
    np.testing.assert_array_equal(first.tour.mean_history, again.tour.mean_history)
    other = plan(dataclasses.replace(scenario, seed=4))
    first_walks = [w.best_history.tolist() for w in first.leg_result.colonies.values()]
    other_walks = [w.best_history.tolist() for w in other.leg_result.colonies.values()]
    assert first_walks != other_walks


def test_order_colony_depends_on_seed():
    rng = np.random.default_rng(0)
    xy = rng.random((30, 2))
    lengths = np.hypot(*(xy[:, None] - xy[None]).transpose(2, 0, 1))
    settings = ColonySettings(iterations=5, local_search="none")
    a = order_tour(lengths, "ant-system", settings, rng=1)
    b = order_tour(lengths, "ant-system", settings, rng=1)
    c = order_tour(lengths, "ant-system", settings, rng=2)
    np.testing.assert_array_equal(a.mean_history, b.mean_history)
    assert not np.array_equal(a.mean_history, c.mean_history)


def test_open_path_does_not_return():
    scenario = random_scenario(7)
    scenario = dataclasses.replace(
        scenario, mission=dataclasses.replace(scenario.mission, return_to_start=False)
    )
    result = plan(scenario)
    n = len(scenario.mission.points)
    assert len(result.order) == n and sorted(result.order) == list(range(n))
    assert result.order[0] == 0
    assert result.length >= result.optimum - 1e-9
    assert result.gap_percent <= 1.0


def test_unreachable_target_is_infeasible(tmp_path):
    # a target walled in by a ring of polygons
    text = """
    [world]
    bounds = [0.0, 0.0, 10.0, 10.0]
    obstacles = [
      { shape = "polygon", vertices = [[6, 6], [9, 6], [9, 6.5], [6, 6.5]] },
      { shape = "polygon", vertices = [[6, 8.5], [9, 8.5], [9, 9], [6, 9]] },
      { shape = "polygon", vertices = [[6, 6], [6.5, 6], [6.5, 9], [6, 9]] },
      { shape = "polygon", vertices = [[8.5, 6], [9, 6], [9, 9], [8.5, 9]] },
    ]
    [mission]
    start = [1.0, 1.0]
    targets = [[2.0, 8.0], [7.5, 7.5]]
    """
    path = tmp_path / "walled.toml"
    path.write_text(text)
    with pytest.raises(shoal.InfeasibleMissionError, match=r"targets\[1\].*\(7.5, 7.5\)"):
        plan(shoal.load_scenario(path))
    out = tmp_path / "out"
    result = run_cli("plan", str(path), "--out", str(out))
    assert result.returncode == 1
    assert len(result.stderr.strip().splitlines()) == 1
    assert "target 2 (7.5, 7.5) cannot be reached" in result.stderr
    assert not out.exists() or not any(out.iterdir())


@pytest.mark.parametrize("path", sorted(EXAMPLES.glob("*.toml")), ids=lambda p: p.stem)
def test_shoal_plan_on_every_example(path, tmp_path):
    result = run_cli("plan", str(path), "--out", str(tmp_path))
    assert result.returncode == 0, result.stderr
    data = json.loads((tmp_path / "plan.json").read_text())
    scenario = shoal.load_scenario(path)
    n = len(scenario.mission.points)
    assert sorted(data["order"][:-1]) == list(range(n))
    waypoints = np.asarray(data["waypoints"])
    assert data["length"] == pytest.approx(path_length(waypoints))
    assert independent_clearance(waypoints, scenario) >= scenario.planner.clearance - 1e-9
    assert data["min_clearance"] >= scenario.planner.clearance - 1e-9
    assert len(data["history"]["best"]) == len(data["history"]["mean"])
    if data["gap_percent"] is not None:
        assert data["gap_percent"] >= 0.0  # nothing beats the exact optimum
        if scenario.planner.legs == "visibility":  # shoal's planner (not the paper's)
            assert data["gap_percent"] <= 1.0
    assert "gap" in result.stdout and "length" in result.stdout


def test_plan_on_bad_input_exits_2(write_scenario, tmp_path):
    path = write_scenario(
        "[world]\nbounds = [0, 0, 1, 1]\n[mission]\nstart = [0.5, 0.5]\n"
        "targets = [[0.2, 0.2]]\ncolour = 1\n"
    )
    result = run_cli("plan", str(path), "--out", str(tmp_path / "out"))
    assert result.returncode == 2
    assert "mission.colour: unknown key" in result.stderr
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize(
    ("targets", "optimum"),
    [
        (((1.0, 1.0),), 0.0),  # the only target is the start
        (((1.0, 1.0), (9.0, 1.0), (9.0, 1.0)), 16.0),  # one at the start, two on one spot
    ],
)
@pytest.mark.parametrize("legs", ["visibility", "grid-astar"])
def test_degenerate_tours_have_their_true_optimum_and_warn_nothing(targets, optimum, legs):
    """Coincident points are joined in the leg graphs by a tiny weight, which is no length:
    the optimum is the true one (0 for a tour that never leaves the start, gap 0), and no
    numpy warning (overflow of a huge visibility) is raised on the way."""
    scenario = Scenario(
        world=World(bounds=(0.0, 0.0, 10.0, 10.0)),
        mission=Mission(start=(1.0, 1.0), targets=targets),
        planner=PlannerSettings(legs=legs),
    )
    with np.errstate(all="raise"):
        tour = plan(scenario)
    assert tour.optimum == pytest.approx(optimum, abs=1e-9)
    assert tour.length == pytest.approx(optimum, rel=0.02, abs=1e-9)
    assert tour.gap_percent is not None and 0.0 <= tour.gap_percent < 2.0


def test_a_target_on_the_start_plans_without_a_word_on_stderr(write_scenario, tmp_path):
    path = write_scenario(
        "[world]\nbounds = [0.0, 0.0, 10.0, 10.0]\n[mission]\nstart = [1.0, 1.0]\n"
        "targets = [[1.0, 1.0], [9.0, 9.0], [9.0, 9.0]]\n"
    )
    result = run_cli("plan", str(path), "--out", str(tmp_path / "out"))
    assert result.returncode == 0 and result.stderr == "", result.stderr
    assert "gap 0.00%" in result.stdout and "e-300" not in result.stdout
