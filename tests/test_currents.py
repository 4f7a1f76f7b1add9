"""Currents: the fields against their closed forms, travel times, the ``[current]`` table, legs
priced in time, tours on asymmetric costs, and fish that drift."""

from __future__ import annotations

import itertools
import json
import math

import numpy as np
import pytest
from scipy.integrate import quad

import shoal
from conftest import EXAMPLES, run_cli
from shoal.compiling import call_compiled
from shoal.currents import (
    GriddedCurrent,
    ShearCurrent,
    Tide,
    UniformCurrent,
    Vortex,
    crab_heading,
    current_field,
    ground_speed,
    path_time,
    segment_times,
)
from shoal.errors import InfeasibleMissionError, ScenarioError
from shoal.planning import cruise_speed
from shoal.planning.order import exact_order, or_opt, order_tour, tour_length
from shoal.scenario import fish_model, scenario_from_dict, scenario_to_dict

OPEN_WATER = EXAMPLES / "open_water.toml"
RNG = np.random.default_rng(20261216)

# ---------------------------------------------------------------------------------------------
# Fields


def test_a_vortex_is_lamb_oseen_counter_clockwise():
    vortex = Vortex(center=(1.0, -2.0), circulation=3.0, core_radius=0.7)
    r = np.array([1e-3, 0.3, 0.7, 0.7 * 1.12091, 2.0, 9.0])
    angle = RNG.uniform(-math.pi, math.pi, len(r))
    xy = np.column_stack([1.0 + r * np.cos(angle), -2.0 + r * np.sin(angle)])
    velocity = vortex(xy)
    expected = 3.0 / (2 * math.pi * r) * (1 - np.exp(-(r**2) / 0.7**2))
    np.testing.assert_allclose(np.hypot(*velocity.T), expected, rtol=1e-9)  # 1 - exp cancels
    # tangential and counter-clockwise: r x v > 0, r . v = 0
    radial = xy - (1.0, -2.0)
    np.testing.assert_allclose((radial * velocity).sum(axis=1), 0.0, atol=1e-12)
    assert np.all(radial[:, 0] * velocity[:, 1] - radial[:, 1] * velocity[:, 0] > 0)
    np.testing.assert_array_equal(vortex(np.array([[1.0, -2.0]])), [[0.0, 0.0]])
    peak = expected[3]  # the fastest water, at 1.12091 core radii
    assert peak == pytest.approx(0.63817 * 3.0 / (2 * math.pi * 0.7), rel=1e-5)


def test_a_shear_is_a_parabola_across_the_flow_and_still_beyond():
    river = ShearCurrent(axis="y", speed=-0.4, centre_line=2.0, half_width=1.5)
    x = np.array([2.0, 2.75, 0.5, 3.5, 5.0, -1.0])
    velocity = river(np.column_stack([x, RNG.uniform(-9, 9, len(x))]))
    np.testing.assert_allclose(velocity[:, 0], 0.0)
    np.testing.assert_allclose(velocity[:, 1], -0.4 * np.maximum(0, 1 - ((x - 2.0) / 1.5) ** 2))
    assert velocity[0, 1] == -0.4 and velocity[1, 1] == pytest.approx(-0.3)


def test_a_gridded_field_is_bilinear_so_it_reproduces_a_linear_field_exactly():
    x, y = np.linspace(-1.0, 3.0, 5), np.linspace(0.0, 2.0, 4)
    gx, gy = np.meshgrid(x, y)  # (ny, nx)
    u, v = 0.1 + 0.02 * gx - 0.03 * gy, -0.05 * gx
    field = GriddedCurrent(x=x, y=y, u=u, v=v, source="test")
    points = np.column_stack([RNG.uniform(-1, 3, 50), RNG.uniform(0, 2, 50)])
    velocity = field(points)
    np.testing.assert_allclose(velocity[:, 0], 0.1 + 0.02 * points[:, 0] - 0.03 * points[:, 1])
    np.testing.assert_allclose(velocity[:, 1], -0.05 * points[:, 0])
    # beyond the grid: the nearest edge's value
    np.testing.assert_allclose(field(np.array([[9.0, 1.0]])), field(np.array([[3.0, 1.0]])))


def test_a_tide_scales_the_field_by_one_plus_a_sine():
    tide = Tide(UniformCurrent((0.2, -0.1)), amplitude=0.5, period=100.0)
    xy = np.zeros((1, 2))
    for t, factor in [(0.0, 1.0), (25.0, 1.5), (50.0, 1.0), (75.0, 0.5)]:
        np.testing.assert_allclose(tide(xy, t), [[0.2 * factor, -0.1 * factor]], atol=1e-15)


# ---------------------------------------------------------------------------------------------
# Travel


def test_ground_speed_is_the_positive_root_and_the_crab_heading_holds_the_course():
    current = RNG.uniform(-0.3, 0.3, (200, 2))
    angle = RNG.uniform(-math.pi, math.pi, 200)
    course = np.column_stack([np.cos(angle), np.sin(angle)])
    speed = ground_speed(current, course, 0.35)
    held = speed > 0
    assert held.sum() > 150
    heading = crab_heading(current, course, 0.35)
    through_water = 0.35 * np.column_stack([np.cos(heading), np.sin(heading)])
    # the water velocity plus the current is the ground velocity g d
    np.testing.assert_allclose(
        (through_water + current)[held], speed[held, None] * course[held], atol=1e-12
    )
    # still water: V; a current along the course adds, against it subtracts
    d = np.array([[1.0, 0.0]])
    assert ground_speed(np.zeros((1, 2)), d, 0.3)[0] == 0.3
    assert ground_speed(np.array([[0.1, 0.0]]), d, 0.3)[0] == pytest.approx(0.4)
    assert ground_speed(np.array([[-0.1, 0.0]]), d, 0.3)[0] == pytest.approx(0.2)
    # too strong across or against: the course cannot be held
    assert ground_speed(np.array([[0.0, 0.31]]), d, 0.3)[0] == 0.0
    assert ground_speed(np.array([[-0.3, 0.0]]), d, 0.3)[0] == 0.0


def test_segment_time_is_exact_in_a_uniform_current_and_converges_in_a_vortex():
    c = np.array([0.05, -0.02])
    start, end = RNG.uniform(0, 10, (20, 2)), RNG.uniform(0, 10, (20, 2))
    length = np.hypot(*(end - start).T)
    d = (end - start) / length[:, None]
    cross = c[0] * d[:, 1] - c[1] * d[:, 0]
    closed_form = length / (d @ c + np.sqrt(0.16**2 - cross**2))
    np.testing.assert_allclose(
        segment_times(UniformCurrent(tuple(c)), start, end, 0.16, 0.5), closed_form, rtol=1e-12
    )
    vortex = Vortex((5.0, 5.0), 1.0, 1.5)
    a, b = np.array([1.0, 2.0]), np.array([9.0, 7.0])
    u = (b - a) / np.hypot(*(b - a))

    def rate(s: float) -> float:
        g = ground_speed(vortex((a + s * u)[None]), u[None], 0.3)[0]
        return 1.0 / g

    exact, _ = quad(rate, 0.0, float(np.hypot(*(b - a))), epsabs=1e-12)
    assert segment_times(vortex, a[None], b[None], 0.3, 0.05)[0] == pytest.approx(exact, rel=1e-4)
    assert path_time(vortex, np.array([a, b]), 0.3, 0.05) == pytest.approx(exact, rel=1e-4)
    # a course the current makes impossible takes forever
    ahead = a + np.array([1.0, 0.0])
    against = segment_times(UniformCurrent((-0.5, 0.0)), a[None], ahead[None], 0.3, 0.1)
    assert against[0] == math.inf


# ---------------------------------------------------------------------------------------------
# The [current] table


def _with(changes: dict[str, object], path=OPEN_WATER) -> shoal.Scenario:
    return shoal.load_scenario(path, changes)


KINDS = {
    "uniform": {"current.kind": "uniform", "current.velocity": [0.05, 0.02]},
    "vortex": {
        "current.kind": "vortex",
        "current.center": [6.0, 4.0],
        "current.circulation": 1.0,
        "current.core_radius": 1.5,
    },
    "shear": {
        "current.kind": "shear",
        "current.axis": "x",
        "current.speed": 0.08,
        "current.centre_line": 4.0,
        "current.half_width": 4.0,
    },
    "tide": {
        "current.kind": "uniform",
        "current.velocity": [0.04, 0.0],
        "current.tide_amplitude": 0.5,
        "current.tide_period": 600.0,
    },
}


@pytest.mark.parametrize("kind", sorted(KINDS))
def test_every_kind_reads_and_round_trips(kind):
    scenario = _with(KINDS[kind])
    again = scenario_from_dict(scenario_to_dict(scenario), source="again")
    assert again.current == scenario.current
    field = current_field(scenario.current)
    assert field is not None and field(np.array([[3.0, 3.0]])).shape == (1, 2)


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        (
            {"current.kind": "vortex", "current.velocity": [1, 0]},
            "current.velocity: belongs to a 'uniform' current, not a 'vortex' one",
        ),
        ({"current.kind": "uniform"}, "current.velocity: is required"),
        ({"current.kind": "whirl"}, "current.kind: must be one of"),
        ({"current.kind": "uniform", "current.velocity": [20.0, 0.0]}, "the water reaches 20"),
        (
            {"current.kind": "uniform", "current.velocity": [0.1, 0], "current.tide_amplitude": 1},
            "current.tide_period: a tide needs its period",
        ),
        (
            {
                "current.kind": "vortex",
                "current.center": [1, 1],
                "current.circulation": 1.0,
                "current.core_radius": 0.0,
            },
            "current.core_radius: must be > 0",
        ),
        ({"current.kind": "shear", "current.axis": "z"}, "current.axis: must be one of"),
        ({"current.kind": "grid"}, "current.file: a 'grid' current needs the file"),
        ({"current.kind": "grid", "current.file": "nowhere.npz"}, "cannot read"),
        ({"current.kind": "grid", "current.file": "open_water.toml"}, "must be an .npz or"),
        ({"planner.cost": "time", "planner.legs": "visibility"}, "planner.legs: legs priced in"),
        ({"planner.cost": "money"}, "planner.cost: must be one of"),
    ],
)
def test_bad_currents_are_one_line_errors_naming_the_key(changes, message):
    with pytest.raises(ScenarioError, match=message) as error:
        _with(changes)
    assert "\n" not in str(error.value) and "open_water.toml" in str(error.value)


def _write_grid(path, x, y, u, v):
    np.savez(path, x=x, y=y, u=u, v=v)
    return path


def test_a_gridded_current_is_read_from_npz_and_netcdf_beside_the_scenario(tmp_path):
    x, y = np.linspace(-1.0, 13.0, 15), np.linspace(-1.0, 9.0, 11)
    gx, gy = np.meshgrid(x, y)
    u, v = 0.01 * gy, -0.005 * gx
    _write_grid(tmp_path / "field.npz", x, y, u, v)
    xarray = pytest.importorskip("xarray")
    xarray.Dataset({"u": (("y", "x"), u), "v": (("y", "x"), v)}, coords={"x": x, "y": y}).to_netcdf(
        tmp_path / "field.nc", engine="scipy"
    )
    scenario_text = OPEN_WATER.read_text() + '\n[current]\nkind = "grid"\nfile = "FILE"\n'
    probes = np.array([[2.5, 3.5], [11.0, 7.2]])
    for name in ("field.npz", "field.nc"):
        path = tmp_path / f"{name}.toml"
        path.write_text(scenario_text.replace("FILE", name))
        scenario = shoal.load_scenario(path)
        assert scenario.current.file == str((tmp_path / name).resolve())
        field = current_field(scenario.current)
        assert field is not None
        np.testing.assert_allclose(
            field(probes),
            np.column_stack([0.01 * probes[:, 1], -0.005 * probes[:, 0]]),
            atol=1e-15,
        )


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ("short", "covers x -1..5, y -1..9; the water is x 0..12, y 0..8"),
        ("nan", "u has 1 values that are not finite"),
        ("shape", "v has shape (10, 15); it must be (len(y), len(x)) = (11, 15)"),
        ("decreasing", "x must be finite and strictly increasing"),
        ("missing", "has no array 'v'"),
    ],
)
def test_a_bad_grid_file_is_a_one_line_error_naming_the_file(tmp_path, change, message):
    x, y = np.linspace(-1.0, 13.0, 15), np.linspace(-1.0, 9.0, 11)
    u, v = np.zeros((11, 15)), np.zeros((11, 15))
    arrays = {"x": x, "y": y, "u": u, "v": v}
    if change == "short":
        arrays["x"] = np.linspace(-1.0, 5.0, 15)
    elif change == "nan":
        u[3, 4] = np.nan
    elif change == "shape":
        arrays["v"] = np.zeros((10, 15))
    elif change == "decreasing":
        arrays["x"] = x[::-1].copy()
    else:
        del arrays["v"]
    np.savez(tmp_path / "bad.npz", **arrays)
    with pytest.raises(ScenarioError, match=message.replace("(", r"\(").replace(")", r"\)")) as e:
        _with({"current.kind": "grid", "current.file": str(tmp_path / "bad.npz")})
    assert "bad.npz" in str(e.value) and "current.file" in str(e.value)
    assert "\n" not in str(e.value)


# ---------------------------------------------------------------------------------------------
# Legs priced in time


def _uniform_time_plan(velocity=(0.08, 0.03)):
    scenario = _with(
        {"current.kind": "uniform", "current.velocity": list(velocity), "planner.cost": "time"}
    )
    return scenario, shoal.plan(scenario)


def test_in_a_uniform_current_planned_legs_take_the_closed_form_time():
    """Open water, uniform current: the fastest leg is the straight one, taking L / g."""
    scenario, tour = _uniform_time_plan()
    speed, c = cruise_speed(scenario), np.array([0.08, 0.03])
    points = np.array(scenario.mission.points)
    for i, j in itertools.permutations(range(len(points)), 2):
        delta = points[j] - points[i]
        length = math.hypot(*delta)
        d = delta / length
        g = d @ c + math.sqrt(speed**2 - (c[0] * d[1] - c[1] * d[0]) ** 2)
        assert tour.leg_times[i, j] == pytest.approx(length / g, rel=5e-3)
        assert tour.leg_lengths[i, j] == pytest.approx(length, rel=1e-9)  # straight
    assert not np.allclose(tour.leg_times, tour.leg_times.T)  # asymmetric
    # the order is Held-Karp's on those times, and the planned time is the tour's
    best = exact_order(tour.leg_times, closed=True)
    assert tour.planned_time == pytest.approx(best.length, rel=1e-9)
    assert tour.optimum == pytest.approx(best.length, rel=1e-12) and tour.gap_percent == 0.0


@pytest.mark.parametrize("example", ["river", "vortex"])
def test_time_legs_are_never_slower_than_their_grid_paths_and_stay_clear(example):
    scenario = shoal.load_scenario(EXAMPLES / f"{example}.toml")
    tour = shoal.plan(scenario)
    times, grid_times = tour.leg_times, tour.leg_result.grid_lengths
    assert times is not None and grid_times is not None
    off = ~np.eye(len(times), dtype=bool)
    assert np.all(times[off] <= grid_times[off] * (1 + 1e-12))
    assert tour.min_clearance >= scenario.planner.clearance - 1e-9
    # the tour is the best on those times, and its time is what the order minimised
    assert tour.tour.length == pytest.approx(tour.planned_time, rel=1e-9)
    assert tour.gap_percent == pytest.approx(0.0, abs=1e-9)
    # distance-priced, the same scenario's tour is slower through the current
    by_distance = shoal.plan(scenario.with_changes({"planner.cost": "distance"}))
    assert by_distance.planned_time > tour.planned_time
    assert by_distance.length <= tour.length + 1e-9


def test_a_target_the_current_keeps_the_leader_from_is_unreachable():
    with pytest.raises(InfeasibleMissionError, match="makes headway against the current"):
        shoal.plan(
            _with(
                {"current.kind": "uniform", "current.velocity": [-0.2, 0.0], "planner.cost": "time"}
            )
        )


# ---------------------------------------------------------------------------------------------
# Tours on asymmetric costs


def _brute_force(costs: np.ndarray, closed: bool) -> float:
    n = len(costs)
    best = math.inf
    for rest in itertools.permutations(range(1, n)):
        order = (0, *rest, *((0,) if closed else ()))
        best = min(best, sum(costs[a, b] for a, b in itertools.pairwise(order)))
    return best


@pytest.mark.parametrize("closed", [True, False])
def test_held_karp_and_the_colonies_are_exact_on_asymmetric_costs(closed):
    for trial in range(12):
        n = int(RNG.integers(4, 8))
        costs = RNG.uniform(1.0, 10.0, (n, n))
        np.fill_diagonal(costs, 0.0)
        exact = _brute_force(costs, closed)
        assert exact_order(costs, closed).length == pytest.approx(exact, rel=1e-12)
        for method in ("mmas", "acs", "ant-system"):
            found = order_tour(costs, method, rng=trial, closed=closed)
            assert found.length == pytest.approx(exact, rel=1e-12), (trial, method)
            assert sorted(found.order[:n]) == list(range(n))


def test_or_opt_keeps_a_permutation_and_never_lengthens_a_tour():
    for _ in range(30):
        n = int(RNG.integers(5, 40))
        costs = RNG.uniform(0.0, 1.0, (n, n))
        tour = RNG.permutation(n)
        better = or_opt(tour, costs)
        assert sorted(better) == list(range(n))
        assert tour_length(better, costs) <= tour_length(tour, costs) + 1e-12
        # a local optimum: a second pass finds nothing
        np.testing.assert_array_equal(or_opt(better, costs), better)


# ---------------------------------------------------------------------------------------------
# Fish that drift


def _drifting(changes: dict[str, object]) -> shoal.Simulation:
    scenario = _with({**changes, "simulation.safety": False, "formation.followers": 2})
    return shoal.Simulation(
        scenario, shoal.plan(scenario.with_changes({"planner.cost": "distance"}))
    )


def test_a_fish_with_no_command_moves_exactly_with_a_uniform_current():
    simulation = _drifting(KINDS["uniform"])
    start = np.array(simulation.state.poses)
    stop = {i: (0, 0) for i in range(3)}
    for k in range(1, 201):
        state = simulation.step(stop)
        np.testing.assert_allclose(
            state.poses[:, :2], start[:, :2] + k * 0.1 * np.array([0.05, 0.02]), atol=1e-12
        )
        np.testing.assert_array_equal(state.poses[:, 2], start[:, 2])  # the water only carries


def test_a_fish_with_no_command_circles_a_vortex_at_the_closed_form_rate():
    """A particle in a Lamb-Oseen vortex keeps its radius r and turns at v(r) / r."""
    changes = dict(KINDS["vortex"])
    simulation = _drifting(changes)
    vortex = current_field(simulation.setup.scenario.current)
    assert isinstance(vortex, Vortex)
    start = np.array(simulation.state.poses[:, :2]) - vortex.center
    stop = {i: (0, 0) for i in range(3)}
    steps = 600
    for _ in range(steps):
        state = simulation.step(stop)
    end = np.array(state.poses[:, :2]) - vortex.center
    r = np.hypot(*start.T)
    rate = np.hypot(*vortex(start + vortex.center).T) / r
    turned = np.arctan2(end[:, 1], end[:, 0]) - np.arctan2(start[:, 1], start[:, 0])
    np.testing.assert_allclose(np.hypot(*end.T), r, rtol=1e-3)
    np.testing.assert_allclose(np.angle(np.exp(1j * (turned - rate * steps * 0.1))), 0, atol=1e-3)


@pytest.mark.parametrize("kind", sorted(KINDS))
@pytest.mark.parametrize("controller", ["fuzzy", "l-psi"])
def test_a_school_completes_its_mission_in_every_kind_of_current(kind, controller):
    scenario = _with({**KINDS[kind], "formation.followers": 2, "controller.kind": controller})
    result = shoal.simulate(scenario, shoal.plan(scenario))
    assert result.status == "completed", result.ending(scenario.world.unit)
    metrics = shoal.evaluate(result, scenario)
    # the l-psi law is made good for the current (0.14-0.32 L measured); the paper's fuzzy
    # controller only feels it through its errors (0.32-1.91 L, the worst across a shear)
    bound = 1.0 if controller == "l-psi" else 2.5
    assert max(metrics.slot_error_rms) < bound * fish_model(scenario).length


def test_followers_wait_where_the_current_cannot_carry_them_onto_a_wall_before_they_settle(
    monkeypatch,
):
    # the school starts 0.45 m off the bottom wall with 0.15 m/s of water running onto it: a
    # follower waiting in its slot, at rest, is carried onto the wall before it has turned
    # into the water and come up to speed (measured: it touches 1.4 s in). Each waits where
    # the water's speed times the settling time (0.5 + pi / 0.75 + 1.5 = 6.2 s) still leaves
    # it its keep from the wall, and the run touches nothing.
    from shoal.sim import slots as slot_module
    from shoal.sim.lineup import settling_time
    from shoal.sim.world import point_gap

    changes = {
        "mission.start": [6.0, 0.45],
        "mission.targets": [[11.0, 4.0]],
        "formation.followers": 3,
        "formation.shape": "line",
    }
    scenario = _with({**changes, "current.kind": "uniform", "current.velocity": [0.0, -0.15]})
    tour = shoal.plan(scenario)
    simulation = shoal.Simulation(scenario, tour)
    setup = simulation.setup
    assert settling_time(setup.fish) == pytest.approx(0.5 + math.pi / 0.75 + 1.5)
    slots = next(stage for stage in simulation.stages if stage.name == "slots")
    for x, y in slots.parking_places:  # the water runs straight at the wall
        assert (
            call_compiled(point_gap, x, y, setup.world)[0] - 0.15 * settling_time(setup.fish)
            >= setup.keep
        )
    result = simulation.run()
    assert result.status == "completed" and not result.collisions
    # waiting in their slots (the still-water places) instead, they are carried onto the wall
    monkeypatch.setattr(slot_module, "_start_drift", lambda setup: None)
    unsettled = shoal.Simulation(scenario, tour)
    still = shoal.Simulation(_with(changes), tour)
    np.testing.assert_array_equal(
        next(s for s in unsettled.stages if s.name == "slots").parking_places,
        next(s for s in still.stages if s.name == "slots").parking_places,
    )
    assert any(kind == "wall" for _, _, kind in unsettled.run().collisions)


def test_where_no_water_leaves_room_to_settle_the_followers_wait_as_in_still_water():
    # a current that would carry a resting fish 100 m onto the bottom wall: no place near the
    # start leaves room, so the school is placed as in still water (not refused, as it ran)
    from shoal.sim.lineup import parking

    scenario = _with({"mission.start": [6.0, 0.45], "formation.followers": 3})
    setup = shoal.Simulation(scenario, shoal.plan(scenario)).setup
    slots = np.array([[4.8, 0.5], [4.1, 0.55], [3.4, 0.6]])  # behind the start, by the wall
    arguments = (setup.trail, slots, setup.rank, setup.fish, setup.world, setup.keep, 0.6)
    still = parking(*arguments)
    np.testing.assert_array_equal(still, slots)  # clear water, in view of the start
    onto_the_wall = np.array([0.0, -100.0])
    np.testing.assert_array_equal(parking(*arguments, lambda p: p * 0 + onto_the_wall), still)
    # no drift changes nothing either, nor one away from the wall; one that carries them 0.5 m
    # onto it moves every follower off its slot, to where 0.5 m more still keeps keep
    for away in ([0.0, 0.0], [0.0, 0.5], [0.5, 0.0]):
        np.testing.assert_array_equal(parking(*arguments, lambda p, a=away: p * 0 + a), still)
    moved = parking(*arguments, lambda p: p * 0 + [0.0, -0.5])
    assert np.all(moved[:, 1] >= 0.5 + setup.keep) and not np.any(np.all(moved == still, axis=1))


def test_a_current_too_strong_for_the_leader_ends_the_run_overpowered():
    # the plan is made for still water; the run meets 0.4 m/s against the first leg's course
    still = _with({"formation.followers": 0})
    tour = shoal.plan(still)
    first = tour.waypoints[1] - tour.waypoints[0]
    against = -0.4 * first / np.hypot(*first)
    scenario = still.with_changes(
        {"current.kind": "uniform", "current.velocity": [float(v) for v in against]}
    )
    result = shoal.simulate(scenario, tour)
    assert result.status == "overpowered"
    assert result.overpowered is not None and result.overpowered.time == 0.0
    assert result.overpowered.current == pytest.approx(0.4)
    line = result.ending("m")
    assert line is not None and "could not make headway" in line and "top speed 0.3" in line


def test_cli_plans_and_runs_in_a_current_and_reports_the_times(tmp_path):
    plan = run_cli("plan", str(EXAMPLES / "river.toml"), "--out", str(tmp_path / "plan"))
    assert plan.returncode == 0, plan.stderr
    assert "planned time" in plan.stdout
    run = run_cli(
        "run",
        str(OPEN_WATER),
        "--out",
        str(tmp_path / "run"),
        "--set",
        "current.kind='uniform'",
        "--set",
        "current.velocity=[0.03, 0.01]",
    )
    assert run.returncode == 0, run.stderr
    assert "planned time" in run.stdout and "simulated" in run.stdout
    bad = run_cli("validate", str(OPEN_WATER), "--set", "current.kind='vortex'")
    assert bad.returncode == 2 and "current.center: is required" in bad.stderr
    loaded = shoal.load_run(tmp_path / "run")
    assert loaded.scenario.current.kind == "uniform"
    assert loaded.plan.planned_time == pytest.approx(
        shoal.plan(loaded.scenario).planned_time, rel=1e-12
    )


def test_switching_cost_or_current_kind_drops_what_hung_on_the_old_choice():
    vortex = shoal.load_scenario(EXAMPLES / "vortex.toml")
    assert (vortex.planner.cost, vortex.planner.legs) == ("time", "grid-astar")
    by_distance = vortex.with_changes({"planner.cost": "distance"})
    assert by_distance.planner.legs == "visibility"  # the default legs again
    assert by_distance.with_changes({"planner.cost": "time"}).planner.legs == "grid-astar"
    still = shoal.load_scenario(EXAMPLES / "vortex.toml", {"current.kind": "none"})
    assert still.current == shoal.scenario.CurrentSettings()
    # what the changes set themselves stays, and is checked
    with pytest.raises(ScenarioError, match=r"current\.center: belongs to a 'vortex' current"):
        vortex.with_changes(
            {
                "current.kind": "uniform",
                "current.velocity": [0.1, 0.0],
                "current.center": [1.0, 1.0],
            }
        )


def test_a_command_made_good_gives_the_controlled_point_its_still_water_velocity():
    from shoal.sim.drift import made_good

    n, offset = 50, 0.1
    v, w = RNG.uniform(0, 0.3, n), RNG.uniform(-0.7, 0.7, n)
    heading, c = RNG.uniform(-math.pi, math.pi, n), RNG.uniform(-0.1, 0.1, (n, 2))
    e = np.column_stack([np.cos(heading), np.sin(heading)])
    normal = np.column_stack([-e[:, 1], e[:, 0]])
    v2, w2 = made_good(v, w, heading, c, offset)
    np.testing.assert_allclose(
        v2[:, None] * e + offset * w2[:, None] * normal + c,
        v[:, None] * e + offset * w[:, None] * normal,
        atol=1e-15,
    )


def test_a_stop_made_good_turns_a_fish_upstream_and_holds_it_there():
    """A stop made good (v' = max(0, -c . e), w' = -(c . n) / d), stepped with the fish model
    and the drift: facing upstream is where it settles, and there it stays put."""
    from shoal.fish import pku_fish, step
    from shoal.sim.drift import made_good

    fish = pku_fish()  # shoal.fish.step: continuous commands, clipped to the fish's limits
    c = np.array([[0.05, 0.02]])
    pose, speed, turn = np.array([[0.0, 0.0, 0.3]]), np.zeros(1), np.zeros(1)  # downstream
    for _ in range(1200):
        v, w = made_good(np.zeros(1), np.zeros(1), pose[:, 2], c, fish.control_offset)
        before = pose.copy()
        pose, speed, turn = step(pose, speed, turn, v, w, fish, 0.1)
        pose[:, :2] += 0.1 * c  # a uniform current's drift, exactly
    ground = np.hypot(*(pose[0, :2] - before[0, :2])) / 0.1
    assert ground < 1e-6
    upstream = math.atan2(-0.02, -0.05)
    assert abs(np.angle(np.exp(1j * (pose[0, 2] - upstream)))) < 1e-6


def test_a_gear_driven_fish_holding_its_place_keeps_within_its_gears_dead_zone():
    """A stop made good in gears (shoal.sim.guard.made_good_command), stepped with the fish
    model in uniform currents between its speed gears (0.101-0.1197 m/s; gears every 0.02 m/s
    and 0.107 rad/s), started facing upstream and 23 deg off it: from 60 s to 120 s its
    controlled point moves no more than the dead zone of deadbeat commands rounded to gears
    allows, ``dv / 2 (1 + L_v)`` along the stream and ``d dw / 2 (1 + L_w)`` across it per
    second, ``L = a / (1 - a)``, ``a = exp(-dt / tau)``. The nearest gears to v' = -c . e
    and w' = -(c . n) / d alone creep up to 9 mm/s, beyond that bound (checked too, so that
    the test can fail)."""
    from shoal.fish import advance, pku_fish
    from shoal.sim.bundles import fish_model
    from shoal.sim.guard import made_good_command

    fish, dt = pku_fish(), 0.1
    model = fish_model(fish, dt)
    offset = fish.control_offset

    def held_point(c, heading, nearest):
        """The controlled point from 60 s to 120 s."""
        pose, speed, turn = np.array([[0.0, 0.0, heading]]), np.zeros(1), np.zeros(1)
        points = []
        for _ in range(1200):
            v, w = call_compiled(
                made_good_command, 0.0, 0.0, pose[0, 2], speed[0], turn[0], *c, model, offset
            )
            if nearest:
                e = np.array([math.cos(pose[0, 2]), math.sin(pose[0, 2])])
                along, across = -(c @ e), -(c[1] * e[0] - c[0] * e[1]) / offset
                v = fish.speed_table[np.argmin(abs(fish.speed_table - along))]
                w = fish.turn_table[np.argmin(abs(fish.turn_table - across))]
            commands = np.array([v]), np.array([w])
            new = (np.empty((1, 3)), np.empty(1), np.empty(1))
            advance(pose, speed, turn, *commands, model.speed_decay, model.turn_decay, dt, *new)
            pose, speed, turn = new
            pose[0, :2] += dt * c  # a uniform current's drift, exactly
            heading_now = np.array([math.cos(pose[0, 2]), math.sin(pose[0, 2])])
            points.append(pose[0, :2] + offset * heading_now)
        return np.array(points[600:])

    def dead_zone(gear, decay):
        return gear / (2.0 * (1.0 + decay / (1.0 - decay)))

    one_gear = fish.turn_table[6] - fish.turn_table[7]
    bound = 60.0 * math.hypot(
        dead_zone(0.02, model.speed_decay), offset * dead_zone(one_gear, model.turn_decay)
    )  # 69.9 mm
    worst_nearest = 0.0
    for water in (0.1197, 0.119, 0.115, 0.111, 0.105, 0.101):
        for heading in (math.pi, math.pi + 0.4):
            c = np.array([water, 0.0])
            held = held_point(c, heading, nearest=False)
            assert np.hypot(*(held - held[0]).T).max() <= bound
            nearest = held_point(c, heading, nearest=True)
            worst_nearest = max(worst_nearest, np.hypot(*(nearest - nearest[0]).T).max())
    assert worst_nearest > 5.0 * bound


@pytest.mark.parametrize("water", [0.0014, 0.004, 0.008])
def test_a_gear_driven_fish_holding_at_an_angle_to_slow_water_faces_upstream(water):
    """A stop made good in gears (shoal.sim.guard.made_good_command) in a current too slow
    for ``w' = -(c . n) / d`` to reach half a direction gear, the fish started 0.2-1.0 rad off
    upstream on either side: it turns a gear at a time until, its yaw rate died away, it is
    within one step of a gear (``dw dt``) of upstream; from 30 s to 60 s its controlled point
    then moves across the stream no more than ``(|c| + dv / 2) sin(dw dt)`` a second (a fish
    left at its angle would creep across at ``|c| sin(angle)``, over twice that here)."""
    from shoal.fish import advance, pku_fish, wrap_angle
    from shoal.sim.bundles import fish_model
    from shoal.sim.guard import made_good_command

    fish, dt = pku_fish(), 0.1
    model = fish_model(fish, dt)
    offset, one_gear = fish.control_offset, fish.turn_table[6] - fish.turn_table[7]
    c = np.array([water, 0.0])
    upstream = math.pi
    for off in (0.2, -0.2, 0.6, -0.6, 1.0, -1.0):
        pose, speed, turn = np.array([[0.0, 0.0, upstream + off]]), np.zeros(1), np.zeros(1)
        across = []
        for _ in range(600):
            v, w = call_compiled(
                made_good_command, 0.0, 0.0, pose[0, 2], speed[0], turn[0], *c, model, offset
            )
            new = (np.empty((1, 3)), np.empty(1), np.empty(1))
            commands = np.array([v]), np.array([w])
            advance(pose, speed, turn, *commands, model.speed_decay, model.turn_decay, dt, *new)
            pose, speed, turn = new
            pose[0, :2] += dt * c  # a uniform current's drift, exactly
            across.append(pose[0, 1] + offset * math.sin(pose[0, 2]))
        assert abs(wrap_angle(pose[0, 2] - upstream)) <= one_gear * dt + 1e-12
        creep = abs(across[-1] - across[299]) / 30.0
        bound = (water + 0.5 * fish.speed_table[1]) * math.sin(one_gear * dt)
        assert creep <= bound, (off, creep, bound)
        assert water * math.sin(abs(off)) > 2.0 * bound


@pytest.mark.parametrize("seed", range(8))
def test_the_guards_plan_in_moving_water_is_what_the_step_carries_out(seed):
    """shoal.sim.guard._plan_holding (one step of a command made good, then holding its
    place) against the same commands stepped one by one: the fish model (shoal.fish.advance),
    the fallback's command (shoal.sim.drift.make_good: made_good_command, a fish told to stop
    backing away from what it is near) in the water at the fish, and the drift stage's rule
    (the water at the middle of the step), in a current that varies linearly in space (uniform
    for seed 0), which the plan's first-order current is exactly: every sample agrees to 1e-12
    m, and the path between samples is never shorter than the chord. From seed 4 on a rock is
    within the fish's two buffers (and seeds 6 and 7 start stopped), so that it backs away."""
    from shoal.fish import advance, pku_fish
    from shoal.geometry import Circle
    from shoal.sim.bundles import Commands, GuardRules, School, fish_model
    from shoal.sim.drift import make_good
    from shoal.sim.guard import _plan_holding, braking_profile, holding_samples
    from shoal.sim.world import ObstacleArrays

    rng = np.random.default_rng(seed)
    fish, dt = pku_fish(), 0.1
    model = fish_model(fish, dt)
    holding = holding_samples(
        dt, fish.speed_time_constant, fish.turn_time_constant, fish.max_turn_rate
    )
    rules = GuardRules(
        0.05, np.arange(1), 1, braking_profile(1.5, 0.5), holding, fish.control_offset
    )
    start = np.array([rng.uniform(-1, 1), rng.uniform(-1, 1)])
    drift = np.vstack([rng.uniform(-0.1, 0.1, 2), rng.uniform(-0.02, 0.02, (2, 2)) * (seed > 0)])
    rocks = ()
    if seed >= 4:  # a rock whose edge is 0.02-0.09 m from the fish's (its buffers: 0.1)
        bearing, rock = rng.uniform(-math.pi, math.pi), 0.3
        centre = start + (fish.radius + rng.uniform(0.02, 0.09) + rock) * np.array(
            [math.cos(bearing), math.sin(bearing)]
        )
        rocks = (Circle((float(centre[0]), float(centre[1])), rock),)
    world = ObstacleArrays.build((-5.0, -5.0, 5.0, 5.0), rocks)

    def water(p):  # c + (dc/dx) dx + (dc/dy) dy, exactly
        return drift[0] + drift[1] * (p[0] - start[0]) + drift[2] * (p[1] - start[1])

    school = School(
        np.array([[*start, rng.uniform(-math.pi, math.pi)]]),
        rng.uniform(0.0, 0.3, 1),
        rng.uniform(-0.7, 0.7, 1),
    )
    v, w = fish.speed_table[rng.integers(16)], fish.turn_table[rng.integers(15)]
    if seed >= 6:  # at rest in the water (facing upstream at its speed), told to stop
        c = water(start)
        school = School(
            np.array([[*start, math.atan2(-c[1], -c[0])]]), np.array([math.hypot(*c)]), np.zeros(1)
        )
        v, w = 0.0, 0.0
    points, travel = np.zeros((len(holding) + 1, 2)), np.zeros(len(holding) + 1)
    call_compiled(_plan_holding, 0, school, v, w, True, model, rules, world, drift, points, travel)

    pose, speed, turn = school.pose.copy(), school.speed.copy(), school.turn_rate.copy()
    stepped = [pose[0, :2].copy()]
    for s in range(holding[-1]):
        here = water(pose[0, :2])
        command = v if s == 0 else 0.0, w if s == 0 else 0.0
        sent = Commands(*(np.array([c]) for c in command), *(np.zeros(1, int),) * 2,
                        *(np.zeros(1),) * 2, *(np.zeros(1, bool),) * 2)  # fmt: skip
        make_good(np.zeros(1, np.int64), sent, School(pose, speed, turn), here[None], model,
                  rules, world)  # fmt: skip
        new = (np.empty((1, 3)), np.empty(1), np.empty(1))
        advance(pose, speed, turn, sent.v, sent.w, model.speed_decay, model.turn_decay, dt, *new)
        middle = pose[0, :2] + 0.5 * (new[0][0, :2] - pose[0, :2]) + 0.5 * dt * here
        pose, speed, turn = new
        pose[0, :2] += dt * water(middle)
        stepped.append(pose[0, :2].copy())
    np.testing.assert_allclose(points, np.array(stepped)[np.r_[0, holding]], atol=1e-12)
    assert np.all(travel[1:] >= np.hypot(*np.diff(points, axis=0).T) - 1e-12)
    if seed >= 6:  # held by the rock, it backs away to about its two buffers (0.1 m)
        began, ended = world.gaps(start)[0][0], world.gaps(pose[:, :2])[0][0]
        assert began + 0.01 < ended < fish.radius + 0.1 + 0.01


def test_a_fish_that_asks_to_stop_upstream_of_a_wall_holds_its_place_clear_of_it():
    """A fish whose own command is a stop, in a current of 0.05 m/s onto a wall 0.02 m beyond
    its radius (inside its buffer): drifting (the command as it is) would take it onto the
    wall within a second, so the guard chooses its option "stop", planned as holding its place
    made good for the current. That option has the command's value; ``GuardWork.replaced``
    marks it all the same (a value comparison did not, and the fish drifted as asked), and the
    fallback (``make_good``) has it swim against the water. Stepped for a minute, guard,
    fallback, fish model and drift, it never touches the wall and ends backed away to its two
    buffers."""
    from shoal.fish import advance, pku_fish
    from shoal.sim.bundles import Commands, GuardMemory, GuardRules, GuardWork, School, SweepIndex
    from shoal.sim.bundles import fish_model as model_of
    from shoal.sim.drift import make_good
    from shoal.sim.guard import braking_profile, guard, holding_samples
    from shoal.sim.world import ObstacleArrays

    fish, dt, buffer, flow = pku_fish(), 0.1, 0.05, 0.05
    model = model_of(fish, dt)
    world = ObstacleArrays.build((0.0, 0.0, 4.0, 3.0), ())
    holding = holding_samples(
        dt, fish.speed_time_constant, fish.turn_time_constant, fish.max_turn_rate
    )
    rules = GuardRules(
        buffer,
        np.arange(1),
        20,
        braking_profile(fish.speed_time_constant, fish.turn_time_constant),
        holding,
        fish.control_offset,
    )
    work = GuardWork(
        np.zeros((1, len(holding) + 1, 2)),
        np.zeros((1, len(holding) + 1)),
        np.zeros(1),
        np.zeros(1, bool),
        np.zeros(1),
        np.zeros(1, bool),
    )
    drift = np.zeros((1, 3, 2))
    drift[0, 0] = flow, 0.0  # uniform, towards the wall at x = 4
    memory = GuardMemory(*(np.zeros(1, np.int64) for _ in range(5)))
    pose = np.array([[4.0 - fish.radius - 0.02, 1.5, math.pi]])  # facing upstream
    speed, turn = np.array([flow]), np.zeros(1)  # at rest in the water: holding its place
    began = world.gaps(pose[:, :2])[0][0]
    least = np.inf
    for k in range(600):
        commands = Commands(
            np.zeros(1), np.zeros(1), np.zeros(1, np.int64), np.zeros(1, np.int64),
            np.zeros(1), np.zeros(1), np.ones(1, bool), np.zeros(1, bool),
        )  # fmt: skip
        school = School(pose, speed, turn)
        guard(
            school,
            commands,
            world,
            model,
            rules,
            memory,
            work,
            SweepIndex(np.zeros(1, np.int64), np.zeros(1, np.int64)),
            drift,
        )
        if k == 0:  # the stop it chose has the command's value, and is marked
            assert work.replaced[0] and commands.v[0] == 0.0 and commands.w[0] == 0.0
        make_good(np.flatnonzero(work.replaced), commands, school, drift[:, 0], model, rules, world)
        if k == 0:
            assert commands.v[0] > 0.0  # it swims against the water
        new = (np.empty((1, 3)), np.empty(1), np.empty(1))
        advance(
            pose, speed, turn, commands.v, commands.w, model.speed_decay, model.turn_decay, dt, *new
        )
        pose, speed, turn = new
        pose[0, 0] += dt * flow
        least = min(least, world.gaps(pose[:, :2])[0][0] - fish.radius)
    assert least > 0.0
    ended = world.gaps(pose[:, :2])[0][0]
    assert began < ended < fish.radius + 2.0 * buffer + 0.01


def test_a_fish_holding_its_place_facing_downstream_turns_round_at_its_full_rate():
    """Holding its place facing downstream, a fish cannot swim against the water (v' =
    max(-c . e, 0) = 0), and the made-good yaw ``-(c . n) / d`` vanishes as it faces straight
    downstream: it would drift. It turns at its full rate the shorter way upstream instead
    (direction gear 7 to the left, -7 to the right), and, stepped with the fish model in a
    uniform current of 0.02 m/s, it faces within 90 degrees of upstream within pi / w_max + 4
    tau_w and stays there."""
    from shoal.fish import advance, pku_fish
    from shoal.sim.bundles import fish_model as model_of
    from shoal.sim.guard import made_good_command

    fish, dt, flow = pku_fish(), 0.1, 0.02
    model = model_of(fish, dt)
    for heading, turn in [(0.0, 1), (0.3, 1), (-0.3, -1), (1.4, 1), (-1.4, -1)]:
        v, w = call_compiled(made_good_command, 0.0, 0.0, heading, 0.0, 0.0, flow, 0.0, model, 0.1)
        assert v == 0.0 and w == turn * fish.turn_table[0]  # gear 7 (or -7): full rate
    # facing upstream it holds with the made-good law as before (not a full turn)
    v, w = call_compiled(
        made_good_command, 0.0, 0.0, math.pi - 0.3, 0.0, 0.0, flow, 0.0, model, 0.1
    )
    assert v > 0.0 and abs(w) < fish.turn_table[0]
    pose, speed, turn_rate = np.array([[0.0, 0.0, 0.05]]), np.zeros(1), np.zeros(1)
    turned = None
    for k in range(400):
        v, w = call_compiled(
            made_good_command, 0.0, 0.0, pose[0, 2], speed[0], turn_rate[0], flow, 0.0, model, 0.1
        )
        new = (np.empty((1, 3)), np.empty(1), np.empty(1))
        advance(pose, speed, turn_rate, np.array([v]), np.array([w]), model.speed_decay,
                model.turn_decay, dt, *new)  # fmt: skip
        pose, speed, turn_rate = new
        upstream = math.cos(pose[0, 2]) < 0.0
        if turned is None and upstream:
            turned = (k + 1) * dt
        assert turned is None or upstream
    assert turned is not None
    assert turned <= math.pi / fish.max_turn_rate + 4.0 * fish.turn_time_constant


def test_a_fish_stopped_and_turning_in_slow_water_still_swims_against_it():
    """Water slower than half a speed gear (3.6 mm/s; gear 1 is 20 mm/s): the speed a fish
    stopped and turning needs to hold its place rounds to gear 0, and with gear 0 it drifts
    with the water, exactly ``|c| t`` (10.8 mm in 3 s). Its speed is the deadbeat one, as a
    fish holding its place gets, so it dithers between gears 0 and 1 and drifts a fifth of
    that or less while it turns from facing upstream (measured: gears 0, 1 and 3)."""
    from shoal.fish import advance, pku_fish
    from shoal.sim.bundles import fish_model as model_of
    from shoal.sim.guard import made_good_command

    fish, dt, flow = pku_fish(), 0.1, 0.0036
    model = model_of(fish, dt)
    for gear in (1, -1, 2, -2):
        pose, speed, turn_rate = np.array([[0.0, 0.0, math.pi]]), np.zeros(1), np.zeros(1)
        gears = set()
        for _ in range(30):
            v, w = call_compiled(made_good_command,
                0.0, model.turn_table[gear + 7], pose[0, 2], speed[0], turn_rate[0], flow, 0.0,
                model, fish.control_offset,
            )  # fmt: skip
            gears.add(round(v / model.speed_table[1]))
            new = (np.empty((1, 3)), np.empty(1), np.empty(1))
            advance(pose, speed, turn_rate, np.array([v]), np.array([w]), model.speed_decay,
                    model.turn_decay, dt, *new)  # fmt: skip
            pose, speed, turn_rate = new
            pose[0, 0] += dt * flow  # the drift stage, a uniform current
        assert 0 in gears and len(gears) > 1  # it dithers, not gear 0 throughout
        assert abs(pose[0, 0]) <= 0.2 * flow * 3.0


def test_two_and_or_opt_keeps_a_permutation_and_never_lengthens_a_symmetric_tour():
    from shoal.planning.order import two_and_or_opt, two_opt

    for _ in range(30):
        n = int(RNG.integers(6, 80))
        points = RNG.uniform(0, 100, (n, 2))
        costs = np.hypot(*(points[:, None] - points[None]).transpose(2, 0, 1))
        tour = RNG.permutation(n)
        better = two_and_or_opt(tour, costs)
        assert sorted(better) == list(range(n))
        assert tour_length(better, costs) <= tour_length(two_opt(tour, costs), costs) + 1e-9
        assert tour_length(better, costs) <= tour_length(tour, costs) + 1e-9


@pytest.mark.parametrize("kind", [*sorted(KINDS), "grid"])
def test_shoal_plan_and_run_work_with_every_current_kind(tmp_path, kind):
    if kind == "grid":
        x, y = np.linspace(-1.0, 13.0, 8), np.linspace(-1.0, 9.0, 6)
        gx, gy = np.meshgrid(x, y)
        np.savez(tmp_path / "field.npz", x=x, y=y, u=0.004 * gy, v=-0.003 * gx)
        changes = {"current.kind": "'grid'", "current.file": f"'{tmp_path / 'field.npz'}'"}
    else:
        changes = {key: repr(value).replace("'", '"') for key, value in KINDS[kind].items()}
    settings = [arg for key, value in changes.items() for arg in ("--set", f"{key}={value}")]
    settings += ["--set", "planner.cost='time'", "--set", "formation.followers=1"]
    planned = run_cli("plan", str(OPEN_WATER), "--out", str(tmp_path / "plan"), *settings)
    assert planned.returncode == 0, planned.stderr
    assert (
        "legs priced in time" in planned.stdout
        and f"a {kind if kind != 'tide' else 'uniform'} current" in planned.stdout
    )
    ran = run_cli("run", str(OPEN_WATER), "--out", str(tmp_path / "run"), *settings)
    assert ran.returncode == 0, ran.stderr
    assert "simulation: completed" in ran.stdout
    assert shoal.load_run(tmp_path / "run").scenario.current.kind == (
        "uniform" if kind == "tide" else kind
    )


def test_the_map_draws_the_current_and_validate_names_it(tmp_path):
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.quiver import Quiver

    from shoal.plotting import plot_map

    river = shoal.load_scenario(EXAMPLES / "river.toml")
    figure = plot_map(river)
    arrows = [c for c in figure.axes[0].collections if isinstance(c, Quiver)]
    assert len(arrows) == 1 and arrows[0].get_label() == "current (up to 0.12 m/s)"
    assert not [
        c
        for c in plot_map(shoal.load_scenario(OPEN_WATER)).axes[0].collections
        if isinstance(c, Quiver)
    ]
    said = run_cli("validate", str(EXAMPLES / "river.toml"))
    assert said.returncode == 0 and "a shear current, legs priced in time" in said.stdout


def test_a_path_the_current_makes_impossible_has_no_planned_time(tmp_path):
    changes = {"current.kind": "uniform", "current.velocity": [0.25, 0.0]}  # cruise is 0.16
    assert shoal.plan(_with(changes)).planned_time == math.inf
    said = run_cli(
        "plan",
        str(OPEN_WATER),
        "--out",
        str(tmp_path),
        "--set",
        "current.kind='uniform'",
        "--set",
        "current.velocity=[0.25, 0.0]",
    )
    assert said.returncode == 0
    assert "planned time: none: somewhere on this path a uniform current is faster" in said.stdout
    assert json.loads((tmp_path / "plan.json").read_text())["planned_time"] is None


def test_readme_currents_example_runs():
    readme = (EXAMPLES.parent / "README.md").read_text()
    section = readme.split("## Currents", 1)[1]
    code = section.split("```python", 1)[1].split("```", 1)[0]
    namespace: dict[str, object] = {}
    exec(compile(code, "README.md", "exec"), namespace)
    fastest, shortest = namespace["fastest"], namespace["shortest"]
    assert isinstance(fastest, shoal.Plan) and isinstance(shortest, shoal.Plan)
    assert fastest.planned_time < shortest.planned_time and shortest.length <= fastest.length
    result = namespace["result"]
    assert isinstance(result, shoal.SimulationResult) and result.status == "completed"
    assert float(result.times[-1]) == pytest.approx(fastest.planned_time, rel=0.05)


def test_a_grid_file_too_big_or_not_an_archive_is_refused_before_it_is_read(tmp_path):
    np.savez(
        tmp_path / "huge.npz",
        x=np.arange(3000.0) - 10,
        y=np.arange(2000.0) - 10,
        u=np.zeros((1, 1)),  # the node count is checked on x and y, before u and v are read
        v=np.zeros((1, 1)),
    )
    with pytest.raises(ScenarioError, match="3000 x 2000 nodes; at most 4,000,000 in all"):
        _with({"current.kind": "grid", "current.file": str(tmp_path / "huge.npz")})
    (tmp_path / "text.npz").write_text("not an archive")
    with pytest.raises(ScenarioError, match=r"text\.npz is not an \.npz archive"):
        _with({"current.kind": "grid", "current.file": str(tmp_path / "text.npz")})
