"""Fish model, l-psi law, both controllers in closed loop, collisions, metrics, shoal run."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest
import shapely
from PIL import Image

import shoal
from conftest import EXAMPLES, run_cli
from shoal import Circle, Polygon
from shoal.compiling import call_compiled
from shoal.controllers import CommandRows, Observation, relative_state
from shoal.controllers.fuzzy import _inputs as fuzzy_inputs
from shoal.controllers.fuzzy import create_fuzzy_controller
from shoal.controllers.lpsi import create_lpsi_controller, lpsi_law
from shoal.fish import command_to_gears, gears_to_command, pku_fish, step
from shoal.formation import build_formation
from shoal.metrics import evaluate, formation_errors, least_separation, slot_errors
from shoal.planning import plan_from_waypoints
from shoal.scenario import (
    ControllerSettings,
    FormationSettings,
    Mission,
    Scenario,
    SimulationSettings,
    World,
    fish_model,
)
from shoal.sim import simulate

# --- fish --------------------------------------------------------------------------------------


def test_first_order_lag_matches_its_closed_form():
    fish = pku_fish()
    pose = np.zeros((1, 3))
    speed, turn = np.zeros(1), np.zeros(1)
    dt, steps = 0.1, 40
    for _ in range(steps):
        pose, speed, turn = step(pose, speed, turn, np.array([0.2]), np.array([0.0]), fish, dt)
    t = dt * steps
    assert speed[0] == pytest.approx(0.2 * (1 - math.exp(-t / fish.speed_time_constant)), rel=1e-12)
    assert pose[0, 1] == 0.0 and pose[0, 2] == 0.0
    # distance = integral of v: 0.2 (t - tau (1 - e^{-t/tau})), trapezoid-exact to O(dt^2)
    tau = fish.speed_time_constant
    assert pose[0, 0] == pytest.approx(0.2 * (t - tau * (1 - math.exp(-t / tau))), rel=2e-3)


def test_limits_no_backwards_and_turn_saturation():
    fish = pku_fish()
    _, speed, turn = step(
        np.zeros((1, 3)), np.zeros(1), np.zeros(1), np.array([-5.0]), np.array([50.0]), fish, 100.0
    )
    assert speed[0] == 0.0
    assert turn[0] == pytest.approx(fish.max_turn_rate)


def test_gears_round_trip_and_sign_convention():
    fish = pku_fish()
    gears_v, gears_p = np.arange(16), np.arange(-7, 8)
    v, _ = gears_to_command(gears_v, np.zeros(16, dtype=int), fish)
    _, w = gears_to_command(np.zeros(15, dtype=int), gears_p, fish)
    back_v, _ = command_to_gears(v, np.zeros(16), fish)
    _, back_p = command_to_gears(np.zeros(15), w, fish)
    np.testing.assert_array_equal(back_v, gears_v)
    np.testing.assert_array_equal(back_p, gears_p)
    assert v[15] == pytest.approx(0.3) and v[0] == 0.0
    assert w[0] > 0 > w[-1]  # negative gears turn left (counter-clockwise)


def test_dm_world_converts_the_preset():
    fish = pku_fish(metres_per_unit=0.1)
    assert fish.length == pytest.approx(4.0) and fish.max_speed == pytest.approx(3.0)


# --- the l-psi law ------------------------------------------------------------------------------


def _observation(rng, m=64):
    leader = np.column_stack([rng.uniform(-5, 5, (m, 2)), rng.uniform(-np.pi, np.pi, m)])
    follower = np.column_stack([rng.uniform(-5, 5, (m, 2)), rng.uniform(-np.pi, np.pi, m)])
    return Observation(
        pose=follower,
        reference_pose=leader,
        reference_speed=rng.uniform(0.0, 0.3, m),
        reference_turn_rate=rng.uniform(-0.5, 0.5, m),
        desired_distance=rng.uniform(0.5, 2.0, m),
        desired_bearing=rng.uniform(-np.pi, np.pi, m),
        desired_heading=leader[:, 2],
    )


def test_lpsi_law_imposes_the_desired_rates_exactly():
    """On the unsaturated unicycle, l' = a1 (l_d - l) and psi' = a2 (psi_d - psi) hold."""
    rng = np.random.default_rng(4)
    obs = _observation(rng)
    a1, a2, d = 0.7, 1.3, 0.15
    v_f, w_f = lpsi_law(obs, a1, a2, d)
    l0, psi0, _ = relative_state(obs.pose, obs.reference_pose, d)
    h = 1e-5

    def advance(pose, v, w, dt):  # the unicycle, exactly, over dt at constant (v, w)
        heading = pose[:, 2] + dt * w
        small = np.abs(w) < 1e-12
        safe_w = np.where(small, 1.0, w)
        dx = np.where(
            small, v * dt * np.cos(pose[:, 2]), v / safe_w * (np.sin(heading) - np.sin(pose[:, 2]))
        )
        dy = np.where(
            small, v * dt * np.sin(pose[:, 2]), -v / safe_w * (np.cos(heading) - np.cos(pose[:, 2]))
        )
        return np.column_stack([pose[:, 0] + dx, pose[:, 1] + dy, heading])

    def state(dt):
        return relative_state(
            advance(obs.pose, v_f, w_f, dt),
            advance(obs.reference_pose, obs.reference_speed, obs.reference_turn_rate, dt),
            d,
        )

    (l_plus, psi_plus, _), (l_minus, psi_minus, _) = state(h), state(-h)
    dl = (l_plus - l_minus) / (2 * h)  # central differences: O(h^2)
    dpsi = np.angle(np.exp(1j * (psi_plus - psi_minus))) / (2 * h)
    np.testing.assert_allclose(dl, a1 * (obs.desired_distance - l0), rtol=1e-5, atol=1e-6)
    wrapped = np.angle(np.exp(1j * (obs.desired_bearing - psi0)))
    np.testing.assert_allclose(dpsi, a2 * wrapped, rtol=1e-5, atol=1e-6)


def test_lpsi_commands_into_writes_what_its_call_returns():
    rng = np.random.default_rng(5)
    obs = _observation(rng, m=9)
    controller = create_lpsi_controller(ControllerSettings(kind="l-psi"), pku_fish())
    command, memory = controller(obs, controller.initial_memory(9), 0.1)
    speed, turn_rate = np.full(9, np.nan), np.full(9, np.nan)
    kept = controller.commands_into(obs, memory, 0.1, speed, turn_rate)
    assert kept is memory
    np.testing.assert_array_equal(speed, command.speed)  # the same law, bit for bit
    np.testing.assert_array_equal(turn_rate, command.turn_rate)
    with pytest.raises(shoal.ScenarioError, match=r"out must be two arrays of shape \(9,\)"):
        controller.commands_into(obs, memory, 0.1, np.zeros(8), turn_rate)  # never past an end


def _controller(kind: str, defuzzification: str = "mom", reading: str = "convergent"):
    settings = ControllerSettings(kind=kind, defuzzification=defuzzification)  # type: ignore[arg-type]
    if kind == "l-psi":
        return create_lpsi_controller(settings, pku_fish())
    fuzzy = create_fuzzy_controller(settings, pku_fish(), 100.0)
    return dataclasses.replace(fuzzy, reading=reading)


def _bindable(observation):
    """``observation`` with every array a C-contiguous copy (a prepared controller binds the
    arrays themselves)."""
    return Observation(
        *(np.ascontiguousarray(getattr(observation, f)) for f in _OBSERVATION_FIELDS)
    )


def _rows(m):
    return CommandRows(np.full(m, np.nan), np.full(m, np.nan), np.full(m, -99), np.full(m, -99))


@pytest.mark.parametrize(
    ("kind", "defuzzification", "reading"),
    [("l-psi", "mom", ""), ("fuzzy", "mom", "convergent"), ("fuzzy", "centroid", "convergent"),
     ("fuzzy", "mom", "literal")],
)  # fmt: skip
def test_a_prepared_controller_steps_as_its_call_does_bit_for_bit(kind, defuzzification, reading):
    rng = np.random.default_rng(11)
    controller = _controller(kind, defuzzification, reading)
    obs, rows = _bindable(_observation(rng, m=40)), _rows(40)
    step = controller.prepare(obs, rows)
    memory = controller.initial_memory(40)
    for _ in range(6):  # the engine's way: the observation's arrays changed in place
        for field in _OBSERVATION_FIELDS:
            array = getattr(obs, field)
            array += rng.normal(0.0, 0.05, array.shape)
        given = memory.copy()
        kept = step(memory, 0.1)
        np.testing.assert_array_equal(memory, given)  # the memory given is left as it was
        copied = Observation(*(getattr(obs, f).copy() for f in _OBSERVATION_FIELDS))
        command, expected = controller(copied, given, 0.1)
        np.testing.assert_array_equal(kept, expected)
        np.testing.assert_array_equal(rows.speed, command.speed)
        np.testing.assert_array_equal(rows.turn_rate, command.turn_rate)
        if controller.chooses_gears:
            np.testing.assert_array_equal(rows.speed_gear, command.speed_gear)
            np.testing.assert_array_equal(rows.direction_gear, command.direction_gear)
        else:  # left alone
            assert command.speed_gear is None and np.all(rows.speed_gear == -99)
        memory = kept
    assert controller.chooses_gears or np.all(np.isfinite(rows.speed))


@pytest.mark.parametrize("kind", ["l-psi", "fuzzy"])
def test_a_controller_is_not_prepared_for_arrays_its_kernels_could_not_write_or_bind(kind):
    controller = _controller(kind)
    obs = _bindable(_observation(np.random.default_rng(12), m=9))
    where = f"{kind} controller"
    wrong_rows = {
        "speed": _rows(9)._replace(speed=np.zeros(8)),  # a row short: never past an end
        "turn_rate": _rows(9)._replace(turn_rate=np.zeros(18)[::2]),  # not contiguous
        "speed_gear": _rows(9)._replace(speed_gear=np.zeros(9)),  # floats
        "direction_gear": _rows(9)._replace(direction_gear=np.zeros(9, np.int64)),
    }
    wrong_rows["direction_gear"].direction_gear.flags.writeable = False
    for name, rows in wrong_rows.items():
        with pytest.raises(shoal.ScenarioError, match=rf"^{where}: rows\.{name} must be"):
            controller.prepare(obs, rows)
    strided = dataclasses.replace(obs, desired_bearing=np.repeat(obs.desired_bearing, 2)[::2])
    with pytest.raises(shoal.ScenarioError, match=rf"^{where}: Observation\.desired_bearing"):
        controller.prepare(strided, _rows(9))
    memory = controller.initial_memory(9)  # its call takes such arrays, as copies
    by_strided, by_arrays = controller(strided, memory, 0.1)[0], controller(obs, memory, 0.1)[0]
    np.testing.assert_array_equal(by_strided.speed, by_arrays.speed)
    if kind == "fuzzy":  # its memory is read row by row
        with pytest.raises(shoal.ScenarioError, match=r"memory must have shape \(9, 4\)"):
            controller.prepare(obs, _rows(9))(np.zeros((8, 4)), 0.1)


def test_the_fuzzy_controllers_own_call_binds_no_kernel_and_a_prepared_step_binds_once(
    monkeypatch,
):
    # binding a kernel to its arguments costs more than a step (measured: a call of 99
    # followers took 3.3 ms when it bound its kernels, 0.1 ms when it did not)
    from shoal import compiling

    bound = []
    binding = compiling._bound_entry
    monkeypatch.setattr(compiling, "_bound_entry", lambda *a: bound.append(a) or binding(*a))
    controller = _controller("fuzzy")
    obs = _bindable(_observation(np.random.default_rng(13), m=5))
    memory = controller.initial_memory(5)
    for _ in range(3):
        controller(obs, memory, 0.1)
        controller.errors(obs)
    assert not bound
    step = controller.prepare(obs, _rows(5))
    for _ in range(3):
        memory = step(memory, 0.1)
    assert len(bound) == 2  # its two kernels, once each


def test_lpsi_law_has_no_nan_at_its_edges():
    obs = Observation(
        pose=np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]]),
        reference_pose=np.array([[0.1, 0.0, 0.0], [1.0, 0.0, 0.0]]),  # l = 0 in the first row
        reference_speed=np.zeros(2),  # v_L = 0
        reference_turn_rate=np.zeros(2),
        desired_distance=np.array([0.5, 0.5]),
        desired_bearing=np.array([np.pi, np.pi]),
        desired_heading=np.zeros(2),
    )
    v, w = lpsi_law(obs, 0.5, 0.5, 0.1)
    assert np.all(np.isfinite(v)) and np.all(np.isfinite(w))


# --- closed loop -------------------------------------------------------------------------------


def _open_water(kind: str, defuzzification: str = "mom") -> Scenario:
    return Scenario(
        world=World(bounds=(-60.0, -60.0, 60.0, 60.0)),
        mission=Mission(start=(0.0, 0.0), targets=((40.0, 0.0),)),
        controller=ControllerSettings(kind=kind, defuzzification=defuzzification),  # type: ignore[arg-type]
    )


def _circle(radius=2.5, turns=0.95, points=400):
    angle = np.linspace(0.0, 2 * np.pi * turns, points)
    return np.column_stack([radius * np.sin(angle), radius - radius * np.cos(angle)])


PATHS = {"straight": np.array([[-20.0, 0.0], [40.0, 0.0]]), "circling": _circle()}


@pytest.mark.parametrize("path", ["straight", "circling"])
@pytest.mark.parametrize(
    ("kind", "defuzz"), [("l-psi", "mom"), ("fuzzy", "mom"), ("fuzzy", "centroid")]
)
def test_controllers_bring_a_perturbed_follower_back_into_its_slot(kind, defuzz, path):
    scenario = _open_water(kind, defuzz)
    waypoints = PATHS[path]
    tour = plan_from_waypoints(scenario, waypoints)
    start = waypoints[0]
    initial = np.array([[start[0], start[1], 0.0], [start[0] - 1.1, start[1] + 0.4, 0.5]])
    result = simulate(scenario, tour, initial_poses=initial)
    assert result.status == "completed"
    e_distance, e_bearing = formation_errors(result)
    assert abs(e_distance[0, 0]) > 0.3  # it did start out of its slot
    last = result.times > result.times[-1] - 15.0
    spacing = result.formation.distance[0]
    assert np.sqrt(np.mean(e_distance[last, 0] ** 2)) < 0.1 * spacing
    assert np.degrees(np.sqrt(np.mean(e_bearing[last, 0] ** 2))) < 10.0


def test_literal_reading_of_the_paper_signs_falls_apart():
    scenario = _open_water("fuzzy")
    controller = dataclasses.replace(
        create_fuzzy_controller(scenario.controller, fish_model(scenario), 1.0), reading="literal"
    )
    tour = plan_from_waypoints(scenario, PATHS["straight"])
    initial = np.array([[-20.0, 0.0, 0.0], [-21.1, 0.4, 0.5]])
    result = simulate(scenario, tour, initial_poses=initial, controller=controller)
    e_distance, _ = formation_errors(result)
    assert np.abs(e_distance[-50:, 0]).mean() > 1.0  # lost, many spacings away


@pytest.mark.parametrize("kind", ["fuzzy", "l-psi"])
@pytest.mark.parametrize(("shape", "followers"), [("line", 1), ("line", 2), ("wedge", 2)])
def test_a_wide_school_starts_facing_one_way_and_no_follower_crosses_the_leader(
    kind, shape, followers
):
    # the followers start at their slots beside the leader; facing the start (as they once did)
    # a fuzzy follower of a line swam across the leader's bows and was held on the wrong side
    scenario = dataclasses.replace(
        _open_water(kind), formation=FormationSettings(shape=shape, followers=followers)
    )
    tour = plan_from_waypoints(scenario, PATHS["straight"])
    sim = shoal.Simulation(scenario, tour)
    start = sim.state.poses
    assert np.allclose(start[1:, 2], start[0, 2])  # the line-up is straight back: one heading
    # ... and each follower's controlled point on its first slot, its body behind it
    (slots,) = (stage for stage in sim.stages if stage.name == "slots")
    offset = sim.setup.fish.control_offset
    heading = start[1:, 2]
    points = start[1:, :2] + offset * np.column_stack([np.cos(heading), np.sin(heading)])
    np.testing.assert_allclose(points, slots.parking_places, rtol=0, atol=1e-12)
    side = np.sign(start[1:, 1] - start[0, 1])  # the path runs along y = 0: left or right
    assert np.all(side != 0)
    while not sim.done and sim.state.poses[0, 0] < 30.0:
        poses = sim.step().poses
        assert np.all(np.sign(poses[1:, 1] - poses[0, 1]) == side)
    errors = sim.state.slot_errors
    assert np.all(errors < 0.25 * fish_model(scenario).length)  # and holds its slot


def _convergent_errors_in_numpy(observation, offset, centimetres):
    """The convergent reading as the controller's docstring defines it, in numpy."""
    reference, pose = observation.reference_pose, observation.pose
    lead, heading = observation.desired_distance, observation.desired_heading
    slot_angle = reference[:, 2] + observation.desired_bearing
    ex = reference[:, 0] + lead * np.cos(slot_angle) - pose[:, 0] - offset * np.cos(pose[:, 2])
    ey = reference[:, 1] + lead * np.sin(slot_angle) - pose[:, 1] - offset * np.sin(pose[:, 2])
    e_distance = ex * np.cos(heading) + ey * np.sin(heading)
    # libm's atan2, as the compiled kernel's (numpy's arctan2 has SIMD loops of its own on CPUs
    # with AVX-512, which differ from it in the last bit)
    aim_y, aim_x = ey + lead * np.sin(heading), ex + lead * np.cos(heading)
    to_aim = np.frompyfunc(math.atan2, 2, 1)(aim_y, aim_x).astype(float) - pose[:, 2]
    e_bearing = -(np.pi - np.mod(np.pi - to_aim, 2.0 * np.pi))
    e_distance = e_distance * centimetres
    e_distance = np.where(e_distance > 0, e_distance * np.cos(e_bearing), e_distance)
    return np.stack([e_distance, np.degrees(e_bearing)], axis=1)


def _feedforward_in_numpy(observation, memory, dt, speed_table):
    """How many gears each slot runs above ME, as the controller's docstring defines it."""
    reference = observation.reference_pose
    angle = reference[:, 2] + observation.desired_bearing
    lead = observation.desired_distance
    slot_x = reference[:, 0] + lead * np.cos(angle)
    slot_y = reference[:, 1] + lead * np.sin(angle)
    heading = observation.desired_heading
    dx, dy = slot_x - memory[:, 2], slot_y - memory[:, 3]
    speed = (dx * np.cos(heading) + dy * np.sin(heading)) / dt
    speed = np.where(np.isnan(memory[:, 2]), observation.reference_speed, speed)
    speed = np.minimum(np.maximum(speed, 0.0), speed_table[-1])
    g = np.maximum(np.searchsorted(speed_table, speed, side="left"), 1)
    low, high = speed_table[g - 1], speed_table[g]
    gear = g - 1 + (speed - low) / (high - low)
    return np.column_stack([slot_x, slot_y]), gear - 8.0


@pytest.mark.parametrize("feedforward", [True, False])
def test_fuzzy_controller_errors_rates_and_gears_are_their_definitions_bit_for_bit(feedforward):
    scenario = _open_water("fuzzy")
    settings = dataclasses.replace(scenario.controller, feedforward=feedforward)
    controller = create_fuzzy_controller(settings, fish_model(scenario), 1.0)
    rng = np.random.default_rng(7)
    m, dt = 300, 0.1
    observation = Observation(
        pose=rng.uniform([-5, -5, -7], [5, 5, 7], (m, 3)),
        reference_pose=rng.uniform([-5, -5, -7], [5, 5, 7], (m, 3)),
        reference_speed=rng.uniform(0, 0.3, m),
        reference_turn_rate=rng.uniform(-1, 1, m),
        desired_distance=rng.uniform(0.1, 1.0, m),
        desired_bearing=rng.uniform(-4, 4, m),
        desired_heading=rng.uniform(-7, 7, m),
    )
    speed_table = np.asarray(controller.fish.speed_gears)
    slots, _ = _feedforward_in_numpy(observation, np.zeros((m, 4)), dt, speed_table)
    moved = rng.uniform(-0.5, 0.5, (m, 2)) * dt  # where each slot was the step before
    memory = np.column_stack([rng.uniform(-40, 40, m), rng.uniform(-180, 180, m), slots - moved])
    memory[::7] = np.nan  # no previous errors yet: rate 0, the slot's speed its reference's
    offset = controller.fish.control_offset
    errors = _convergent_errors_in_numpy(observation, offset, 100.0)
    command, kept = controller(observation, memory, dt)
    assert np.array_equal(kept, np.hstack([errors, slots]))  # the new memory
    change = errors - memory[:, :2]
    turned = change[:, 1]  # wrapped to (-180, 180]
    change[:, 1] = np.where(
        turned > 180, turned - 360, np.where(turned <= -180, turned + 360, turned)
    )
    rates = np.where(np.isnan(memory[:, :2]), 0.0, change / dt)
    assert np.any(np.abs(errors[:, 1] - memory[:, 1]) > 180.0)  # some wrapped
    rows, remembered = (np.empty((m, 2)), np.empty((m, 2))), np.empty((m, 4))
    call_compiled(
        fuzzy_inputs, errors, slots, memory, dt, *rows, remembered
    )  # what the two systems are given
    assert np.array_equal(rows[0], np.stack([errors[:, 0], rates[:, 0]], axis=1))
    assert np.array_equal(rows[1], np.stack([errors[:, 1], rates[:, 1]], axis=1))
    assert np.array_equal(remembered, np.hstack([errors, slots]))
    speed = controller.speed_system.evaluate(np.stack([errors[:, 0], rates[:, 0]], axis=1))
    turn = controller.direction_system.evaluate(np.stack([errors[:, 1], rates[:, 1]], axis=1))
    if feedforward:
        _, shift = _feedforward_in_numpy(observation, memory, dt, speed_table)
        speed_gear = np.clip(np.rint(speed + shift).astype(np.int64), 0, 15)
        assert np.any(speed_gear == 0) and np.any(speed_gear == 15)
    else:
        speed_gear = np.clip(np.rint(speed).astype(np.int64), 1, 15)
    direction_gear = np.clip(np.rint(turn).astype(np.int64), -7, 7)
    assert np.array_equal(command.speed_gear, speed_gear)
    assert np.array_equal(command.direction_gear, direction_gear)
    assert np.array_equal(command.speed, speed_table[speed_gear])
    turns = np.asarray(controller.fish.turn_gears)[direction_gear + 7]
    assert np.array_equal(command.turn_rate, turns)
    assert len(set(speed_gear)) > 5 and len(set(direction_gear)) > 5  # many gears met


def test_the_speed_feed_forward_holds_the_paper_runs_follower_near_its_slot():
    # at the second target's hairpin the follower's slot stands still for 3 s and then turns
    # back: the rules alone (gear >= 1, no slot speed) overshoot it; with the feed-forward the
    # follower stops and turns with it (measured 0.47 L RMS, 1.84 L without)
    scenario = shoal.load_scenario(EXAMPLES / "paper_2013.toml")
    tour = shoal.plan(scenario)
    rms = {}
    for feedforward in (True, False):
        settings = dataclasses.replace(scenario.controller, feedforward=feedforward)
        result = simulate(dataclasses.replace(scenario, controller=settings), tour)
        assert result.status == "completed" and not result.collisions
        errors = slot_errors(result)[:, 0] / fish_model(scenario).length
        rms[feedforward] = float(np.sqrt(np.mean(errors**2)))
    assert rms[True] < 0.6 and rms[False] > 1.0


# --- collisions, determinism, metrics ----------------------------------------------------------


def test_a_collision_placed_on_purpose_is_detected():
    scenario = Scenario(
        world=World(bounds=(0.0, 0.0, 20.0, 10.0), obstacles=(Circle((10.0, 5.0), 1.0),)),
        mission=Mission(start=(2.0, 5.0), targets=((18.0, 5.0),)),
        simulation=SimulationSettings(safety=False),
        formation=FormationSettings(followers=0),
    )
    tour = plan_from_waypoints(scenario, np.array([[2.0, 5.0], [18.0, 5.0]]))  # straight through
    result = simulate(scenario, tour)
    assert result.status == "collision"
    t, fish, what = result.collisions[0]
    assert fish == 0 and what == "obstacle 0"
    x = result.poses[round(t / scenario.simulation.dt), 0, 0]
    assert 10.0 - 1.0 - 0.1 - 0.05 <= x <= 10.0 - 1.0 - 0.1 + 0.05  # touching: centre at r + R


class _Tailgate:
    """A stage that puts fish 1 0.15 behind fish 0 after every step (radii 0.1: touching)."""

    name = "tailgate"

    def __call__(self, step) -> None:
        step.next.pose[1] = step.next.pose[0] - (0.15, 0.0, 0.0)


def test_fish_touching_each_other_is_a_collision():
    scenario = _open_water("l-psi")
    tour = plan_from_waypoints(scenario, PATHS["straight"])
    simulation = shoal.Simulation(scenario, tour)
    simulation.add_stage(_Tailgate(), after="fish")
    for _ in range(5):
        simulation.step()
    result = simulation.result()
    dt = scenario.simulation.dt
    assert result.collisions == [(dt, 0, "fish 1")]  # (a start that touches is refused)


def test_same_scenario_same_trajectories():
    scenario = shoal.load_scenario(EXAMPLES / "narrow_gap.toml")
    tour = shoal.plan(scenario)
    a, b = simulate(scenario, tour), simulate(scenario, tour)
    np.testing.assert_array_equal(a.poses, b.poses)
    np.testing.assert_array_equal(a.speed_gears, b.speed_gears)


def _every_pair(positions):
    """The least of np.hypot over every pair of fish at every step, one step at a time."""
    least = np.inf
    for frame in positions:
        for i in range(len(frame)):
            for j in range(i + 1, len(frame)):
                least = min(least, float(np.hypot(*(frame[i] - frame[j]))))
    return least


@pytest.mark.parametrize("n", [2, 5, 64, 65, 150])
def test_least_separation_is_the_least_of_every_pair(n):
    rng = np.random.default_rng(n)
    positions = rng.uniform(0.0, 10.0, (6, n, 2))
    positions[3, n - 1] = positions[3, 0]  # two fish at one point: 0 apart
    assert least_separation(positions) == 0.0
    positions[3, n - 1] += 1e-3
    assert least_separation(positions) == _every_pair(positions)
    assert least_separation(positions[:, :1]) is None


def test_least_separation_keeps_its_memory_small():
    import tracemalloc

    positions = np.random.default_rng(0).uniform(0.0, 100.0, (40, 400, 2))  # 256 kB
    tracemalloc.start()
    least_separation(positions)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert peak < 5e6  # every pair of every step at once: 40 x 400^2 x 24 bytes = 154 MB


def test_metrics_clearance_matches_shapely():
    scenario = shoal.load_scenario(EXAMPLES / "circle_field.toml")
    tour = shoal.plan(scenario)
    result = simulate(scenario, tour)
    metrics = evaluate(result, scenario)
    points = shapely.points(result.poses[:, :, :2].reshape(-1, 2))
    xmin, ymin, xmax, ymax = scenario.world.bounds
    least = float(np.min(shapely.distance(points, shapely.box(xmin, ymin, xmax, ymax).exterior)))
    for o in scenario.world.obstacles:
        least = min(
            least, float(np.min(shapely.distance(points, shapely.Point(o.center)))) - o.radius
        )
    assert metrics.min_obstacle_clearance == pytest.approx(least - result.fish.radius, abs=1e-9)
    assert metrics.collisions == 0 and metrics.status == "completed"
    assert len(metrics.distance_swum) == 2 and min(metrics.distance_swum) > tour.length * 0.9


@pytest.mark.parametrize("shape", ["column", "line", "wedge", "diamond"])
def test_formation_presets_keep_fish_apart(shape):
    formation = build_formation(FormationSettings(shape=shape, followers=6), fish_length=0.4)
    points = formation.nominal_positions()
    gaps = np.hypot(*(points[:, None] - points[None]).transpose(2, 0, 1))
    np.fill_diagonal(gaps, np.inf)
    assert gaps.min() >= 0.6 - 1e-9  # one spacing (1.5 body lengths) at least
    assert formation.followers == 6


def test_custom_slots_and_too_tight_formation_are_validated(write_scenario):
    text = """
    [world]
    bounds = [0.0, 0.0, 10.0, 10.0]
    [mission]
    start = [5.0, 5.0]
    targets = [[8.0, 8.0]]
    [formation]
    shape = "custom"
    slots = [
      { reference = 0, distance = 0.8, bearing = 150 },
      { reference = 2, distance = 0.8, bearing = 180 },
    ]
    """
    with pytest.raises(shoal.ScenarioError, match=r"formation.slots\[1\].reference"):
        shoal.load_scenario(write_scenario(text))
    tight = text.replace("reference = 2", "reference = 1").replace(
        "distance = 0.8, bearing = 180", "distance = 0.1, bearing = 180"
    )
    with pytest.raises(shoal.ScenarioError, match=r"would be 0\.1 apart"):
        shoal.load_scenario(write_scenario(tight))


# --- shoal run ---------------------------------------------------------------------------------


@pytest.mark.parametrize("path", sorted(EXAMPLES.glob("*.toml")), ids=lambda p: p.stem)
def test_shoal_run_on_every_example_has_no_collision(path, tmp_path):
    result = run_cli("run", str(path), "--out", str(tmp_path), "--animate", "--frames", "12")
    assert result.returncode == 0, result.stdout + result.stderr
    data = json.loads((tmp_path / "result.json").read_text())
    assert data["simulation"]["status"] == "completed"
    assert data["simulation"]["metrics"]["collisions"] == 0
    assert data["simulation"]["metrics"]["min_obstacle_clearance"] > 0
    assert set(data["plan"]) >= {"order", "waypoints", "length", "min_clearance", "history"}
    header = (tmp_path / "trajectory.csv").read_text().splitlines()[0].split(",")
    assert header[:9] == [
        "t",
        "fish",
        "x",
        "y",
        "heading",
        "speed",
        "turn_rate",
        "speed_gear",
        "direction_gear",
    ]
    for name in ["trajectory.png", "errors.png", "gears.png"]:
        assert (tmp_path / name).stat().st_size > 10_000
    with Image.open(tmp_path / "formation.gif") as gif:  # every example animates
        assert gif.n_frames == 12
    viewed = run_cli("view", str(tmp_path))  # and replays
    assert viewed.returncode == 0, viewed.stderr
    page = (tmp_path / "replay.html").read_text()
    assert page.count('<script id="shoal-data"') == 1 and data["plan"]["order"] is not None


# --- safety: hairpins, time gaps, contacts ------------------------------------------------------


def _trail(points, back=(-1.0, 0.0)):
    from shoal.sim.trail import Trail

    tour = plan_from_waypoints(_open_water("l-psi"), np.asarray(points, dtype=float))
    return Trail.from_plan(tour, np.asarray(back))


def test_followers_trail_cuts_a_hairpin_where_the_legs_are_one_width_apart():
    from shoal.sim.trail import followers_trail

    trail = _trail([[0.0, 0.0], [10.0, 0.0], [0.0, 1.0]])  # a hairpin at (10, 0)
    width = 0.5
    cut, leader_arc, follower_arc = followers_trail(
        trail, width, 30.0, lambda p: np.ones(len(p), bool)
    )
    # the legs are x sin(phi) apart at x from the apex: the followers turn back where that is
    # the width (to within the sampling step, width / 4), and cross over on a chord <= width
    sin_phi = 1.0 / math.hypot(10.0, 1.0)
    deepest = float(np.max(cut.points[:, 0]))
    assert deepest == pytest.approx(10.0 - width / sin_phi, abs=width / 4 / sin_phi + 1e-9)
    segments = np.hypot(*np.diff(cut.points, axis=0).T)
    chord = int(np.argmin(segments))  # from the way in to the way out, at the deepest point
    assert segments[chord] <= width
    assert min(cut.points[chord, 0], cut.points[chord + 1, 0]) > deepest - width
    # the arc map is monotone and runs end to end
    assert np.all(np.diff(leader_arc) >= 0) and np.all(np.diff(follower_arc) >= 0)
    assert leader_arc[-1] == pytest.approx(trail.length)
    assert follower_arc[-1] == pytest.approx(cut.length)


def test_followers_trail_leaves_a_straight_path_and_long_loops_alone():
    from shoal.sim.trail import followers_trail

    always = lambda p: np.ones(len(p), bool)  # noqa: E731
    straight = _trail([[0.0, 0.0], [10.0, 0.0]])
    assert followers_trail(straight, 0.5, 30.0, always)[0] is straight
    # a loop back to near its start, longer than the window: never occupied at both ends at
    # once; and its right-angled corners are no hairpins
    loop = _trail([[0.0, 0.0], [10.0, 0.0], [10.0, 5.0], [0.0, 5.0], [0.0, 0.3]])
    assert followers_trail(loop, 0.5, 20.0, always)[0] is loop
    # a hairpin whose chord would cross an obstacle
    hairpin = _trail([[0.0, 0.0], [10.0, 0.0], [0.0, 1.0]])
    assert followers_trail(hairpin, 0.5, 30.0, lambda p: np.zeros(len(p), bool))[0] is hairpin
    # the same loop with a school longer than it (window 100): still no cut straight from
    # the start back to it, which would leave the followers nothing to swim
    assert followers_trail(loop, 0.5, 100.0, always)[0] is loop


def test_lay_lanes_moves_the_waiting_school_beside_the_leaders_way_back():
    from shoal.sim.trail import followers_trail, lay_lanes

    always = lambda p: np.ones(len(p), bool)  # noqa: E731
    spur = _trail([[0.0, 0.0], [10.0, 0.0], [0.0, 0.0]])  # out and back along the x axis
    cut, leader_arc, follower_arc = followers_trail(spur, 0.5, 8.0, always)
    lane, school = 0.8, 2.0
    laned, moved, lanes = lay_lanes(spur, cut, leader_arc, follower_arc, lane, school, always)
    # the chord's end and everything after it stay; the school's stretch before the chord is
    # a lane's width off the axis (the way back), after a ramp of four lanes that starts on it
    begin, end = moved[1], moved[2]
    waiting = np.array([laned.point(s) for s in np.linspace(begin - school, begin, 9)])
    np.testing.assert_allclose(np.abs(waiting[:, 1]), lane, rtol=0, atol=1e-9)
    assert np.all(np.sign(waiting[:, 1]) == np.sign(waiting[0, 1]))  # all on one side
    np.testing.assert_allclose(laned.point(end), cut.point(follower_arc[2]), atol=1e-12)
    np.testing.assert_allclose(laned.point(laned.length), [0.0, 0.0], atol=1e-12)
    ramp_start = follower_arc[1] - school - 4.0 * lane
    np.testing.assert_allclose(laned.point(ramp_start - 0.1), cut.point(ramp_start - 0.1))
    # the breaks are the same points at their new arc lengths, and the lane runs from the
    # ramp to the chord's end
    np.testing.assert_allclose(laned.point(moved[1]) * [1, 0], cut.point(follower_arc[1]) * [1, 0])
    assert moved[-1] == pytest.approx(laned.length) and np.all(np.diff(moved) >= 0)
    np.testing.assert_allclose(lanes, [[ramp_start, end]], atol=1e-9)
    # no lane where neither side is clear, and none without a cut
    assert (
        lay_lanes(spur, cut, leader_arc, follower_arc, lane, school, lambda p: p[:, 1] == 0)[0]
        is cut
    )
    straight = _trail([[0.0, 0.0], [10.0, 0.0]])
    same = lay_lanes(
        straight, straight, np.array([0.0, 10.0]), np.array([0.0, 10.0]), 0.8, 2.0, always
    )
    assert same[0] is straight and same[2].shape == (0, 2)


def test_a_lane_is_only_laid_where_it_runs_alongside_the_trail():
    from shoal.sim.trail import _parallel

    # an L turning left at (4, 0): moved 1 aside to the right (outside the corner) every point
    # stays 1 away; to the left (inside), points near the corner come back within 1 of the
    # other leg, and the line folds
    corner = np.array([[0.0, 0.0], [4.0, 0.0], [4.0, 4.0]])
    stretch = np.array(
        [*np.linspace(corner[0], corner[1], 9), *np.linspace(corner[1], corner[2], 9)[1:]]
    )
    ways = np.array([[1.0, 0.0]] * 9 + [[0.0, 1.0]] * 8)
    right = np.column_stack([ways[:, 1], -ways[:, 0]])
    lift = np.ones(len(stretch))
    outside = stretch + right
    assert not _parallel(stretch - right, stretch, lift)  # inside the corner
    outside[8] = corner[1] + np.array([1.0, -1.0]) / np.sqrt(2)  # the corner, moved outward
    assert _parallel(outside, stretch, lift)


@pytest.mark.parametrize("kind", ["spur", "comb"])
def test_a_cut_ends_where_the_way_out_leaves_its_start_and_lanes_only_beside_a_way_back(kind):
    from shoal.studies.generate import generate

    scenario = generate(kind, 4, targets=4 if kind == "comb" else 2)
    scenario = dataclasses.replace(
        scenario, formation=dataclasses.replace(scenario.formation, followers=9)
    )
    sim = shoal.Simulation(scenario, shoal.plan(scenario))
    slots = next(stage for stage in sim.stages if stage.name == "slots")
    separation = sim.setup.fish.radius + sim.setup.keep
    leader, breaks = sim.setup.trail, slots.leader_breaks
    assert len(breaks) > 2  # something was cut
    for start, end in zip(breaks[1:-1:2], breaks[2:-1:2], strict=True):
        # the way out, a sampling step past the cut's end, is out of the chord start's reach
        past = leader.point(min(end + separation / 2, leader.length))
        assert np.hypot(*(past - leader.point(start))) > 2 * separation
    # a spur's way back runs along the waiting school: it waits in a lane a turning circle
    # aside, a wide school in single file there; a comb's bays are Vs whose legs part
    lanes, chords = slots.layout.lanes, slots.follower_breaks[1:-1:2]
    assert len(lanes) == (len(chords) if kind == "spur" else 0)
    turning = 2 * sim.setup.fish.max_speed / sim.setup.fish.max_turn_rate
    path = shapely.LineString(leader.points)
    for (begin, _), chord in zip(lanes, chords if len(lanes) else [], strict=True):
        waiting = np.linspace(max(begin + 4 * turning, chord - 5.0), chord, 12)
        gaps = [path.distance(shapely.Point(slots.trail.point(s))) for s in waiting]
        np.testing.assert_allclose(gaps, turning, rtol=0.01)


def test_a_spur_entered_through_a_gap_is_cut_where_the_legs_part_not_in_the_gap():
    """A target beyond a wall's gap, reached and left through it (draw 2143 of
    bench_random_draws.py): the way in and the way out run together through the gap and part
    beyond it, a V. The cut begins where they part, so no follower waits on the leader's way
    back (it waited in the gap, the leader could not get back out: stalled), and the run
    completes."""
    from shoal.studies.generate import generate

    scenario = generate("narrow-gap", 2143, targets=2).with_changes(
        {"formation.followers": 13, "formation.shape": "wedge"}
    )
    sim = shoal.Simulation(scenario, shoal.plan(scenario))
    slots = next(stage for stage in sim.stages if stage.name == "slots")
    separation = sim.setup.fish.radius + sim.setup.keep
    leader, breaks = sim.setup.trail, slots.leader_breaks
    assert len(breaks) == 4  # one cut: the spur through the gap
    end = breaks[2]
    school = float(slots.layout.single_file.max()) + slots.layout.spacing
    way_back = shapely.LineString(
        [leader.point(s) for s in np.linspace(end, min(end + school, leader.length), 50)]
    )
    waiting = [
        slots.trail.point(s)
        for s in np.linspace(slots.follower_breaks[1] - school, slots.follower_breaks[1], 30)
    ]
    gaps = [way_back.distance(shapely.Point(p)) for p in waiting]
    assert min(gaps) >= 1.5 * separation  # nobody waits on the leader's way back (it was 0)
    result = sim.run()
    assert result.status == "completed" and result.collisions == []


def _school_run(path, kind=None, **formation):
    """Simulate the example at ``path`` with its formation changed as given (and its
    controller, if ``kind``); the run must complete without a contact. Returns the result and
    its metrics."""
    scenario = shoal.load_scenario(path)
    controller = (
        scenario.controller if kind is None else dataclasses.replace(scenario.controller, kind=kind)
    )
    scenario = dataclasses.replace(
        scenario,
        formation=dataclasses.replace(scenario.formation, **formation),
        controller=controller,
    )
    result = simulate(scenario, shoal.plan(scenario))
    assert result.status == "completed" and result.collisions == []
    return result, evaluate(result, scenario)


def test_a_school_starting_in_a_bay_waits_in_view_of_the_start_not_behind_its_wall():
    # a U-shaped bay opening east, the start inside it: the school lines up west, into the
    # bay's back wall, and its followers once waited in the clear water behind that wall
    bay = (
        Polygon(((1.0, 8.1), (1.5, 8.1), (1.5, 11.2), (1.0, 11.2))),
        Polygon(((1.0, 7.6), (5.0, 7.6), (5.0, 8.1), (1.0, 8.1))),
        Polygon(((1.0, 11.2), (5.0, 11.2), (5.0, 11.7), (1.0, 11.7))),
    )
    scenario = Scenario(
        world=World(bounds=(0.0, 0.0, 20.0, 20.0), obstacles=bay),
        mission=Mission(start=(3.3, 9.9), targets=((16.8, 7.9),)),
        formation=FormationSettings(followers=9),
        controller=ControllerSettings(kind="l-psi"),
    )
    tour = plan_from_waypoints(scenario, np.array([[3.3, 9.9], [16.8, 7.9]]))
    sim = shoal.Simulation(scenario, tour)
    (slots,) = (stage for stage in sim.stages if stage.name == "slots")
    walls = shapely.union_all([shapely.Polygon(o.vertices) for o in bay])
    for x, y in slots.parking_places:
        sight = shapely.LineString([(3.3, 9.9), (x, y)])
        assert sight.distance(walls) >= sim.setup.keep - 1e-9, (x, y)
    result = sim.run()
    assert result.status == "completed" and not result.collisions
    worst = max(shoal.evaluate(result, scenario).slot_error_rms) / fish_model(scenario).length
    assert worst < 2.0  # waiting behind the wall, the last followers were 8 L from their slots


def test_a_school_longer_than_half_the_tour_still_swims_it():
    # 20 fish in column in the paper's tank: the school (28.5 dm in single file) is longer
    # than half the tour (46.5 dm); every follower leaves the start and swims the course
    # (l-psi: its followers stop dead in a slot that does not move, the fuzzy ones never do)
    _, metrics = _school_run(EXAMPLES / "paper_2013.toml", "l-psi", followers=19)
    swum = metrics.distance_swum
    assert min(swum[1:]) > 5.0  # dm; the last of them trails the leader by the school's length


def _given_way(pose, speed, rank, order, brake_time=1.5, separation=0.3):
    """give_way for a few fish (horizon 1 s, top turn 0.75, creep 0.03) along x: their v."""
    from shoal.sim.avoid import GiveWayRules, give_way
    from shoal.sim.bundles import SweepIndex

    v, w = speed.copy(), np.zeros(len(speed))
    cos, sin = np.cos(pose[:, 2]), np.sin(pose[:, 2])
    rules = GiveWayRules(rank, 1.0, brake_time, separation, 0.75, 0.03)
    sweep = SweepIndex(np.asarray(order, dtype=np.int64), np.zeros(1, np.int64))
    call_compiled(give_way, pose, cos, sin, speed, speed, rules, sweep, v, w)
    return v


def _world(bounds, circles=()):
    from shoal.sim.world import ObstacleArrays

    return ObstacleArrays.build(bounds, tuple(circles))


def test_the_fish_behind_keeps_a_time_gap_of_one_speed_lag():
    separation, brake = 0.3, 1.5
    speed = np.array([0.1, 0.3])

    def given_way(pose):
        return _given_way(pose, speed, np.array([0, 1]), np.array([1, 0]), brake, separation)

    # fish 1 half a metre behind fish 0, in its lane, faster (a 1 s horizon: the closest
    # approach rule stays out of it)
    v = given_way(np.array([[2.0, 0.0, 0.0], [1.5, 0.05, 0.0]]))
    assert v[0] == 0.1  # the one ahead is not held back
    assert v[1] == pytest.approx(0.1 + (0.5 - separation) / brake)  # 0.233 < 0.3
    # further back: the limit (0.1 + 0.6 / 1.5 = 0.5) does not bite
    assert given_way(np.array([[2.0, 0.0, 0.0], [1.1, 0.05, 0.0]]))[1] == 0.3


def test_a_long_contact_counts_once_and_a_new_one_again():
    from shoal.sim.bundles import ContactMemory, SweepIndex
    from shoal.sim.contacts import contacts

    n = 3
    memory = ContactMemory(
        touching_obstacle=np.zeros(n, bool),
        touching_fish=np.zeros((n, n), np.int8),
        touching_pairs=np.full((n * n, 2), -1, np.int64),
        hit_obstacle=np.zeros((n, 2), np.int64),
        hit_pair=np.zeros((n * n, 2), np.int64),
    )
    sweep = SweepIndex(np.arange(n), np.zeros(1, np.int64))
    world = _world((-9.0, -9.0, 9.0, 9.0))
    counts = []
    for gap in [1.0, 0.15, 0.15, 0.12, 1.0, 0.19]:  # radius 0.1: touching at <= 0.2
        pose = np.array([[0.0, 0.0, 0.0], [gap, 0.0, 0.0], [5.0, 5.0, 0.0]])
        counts.append(contacts(pose, 0.1, world, memory, sweep)[1])
    assert counts == [0, 1, 0, 0, 0, 1]
    assert tuple(memory.hit_pair[0]) == (0, 1)


@pytest.mark.parametrize("followers", [4, 9])
@pytest.mark.parametrize("path", sorted(EXAMPLES.glob("*.toml")), ids=lambda p: p.stem)
def test_every_example_with_5_and_10_fish_completes_untouched(path, followers):
    # the scenario as written (its shape and controller; the default fuzzy column if it says
    # none), with more fish: no contact between any two discs, or with anything else
    result, metrics = _school_run(path, followers=followers)
    assert metrics.min_obstacle_clearance > 0.0  # between disc and obstacle
    separation = metrics.min_fish_separation
    assert separation is not None and separation > 2 * result.fish.radius


@pytest.mark.parametrize("followers", [4, 9])
def test_paper_column_of_5_and_10_lpsi_has_no_collision(followers):
    result, metrics = _school_run(EXAMPLES / "paper_2013.toml", "l-psi", followers=followers)
    separation = metrics.min_fish_separation  # between centres
    assert separation is not None and separation > 2 * result.fish.radius


def _avoid_one(pose, speed, v, w, world, radius):
    """The reactive layer for one fish (keep 0.15, horizon 2 s, brake time 1.5 s, top speed
    0.3, top turn 0.75): its commands (v, w) after it."""
    from shoal.sim.avoid import AvoidRules, avoid
    from shoal.sim.bundles import FishModel, School, SweepIndex

    v, w = np.array([v]), np.array([w])
    one = np.zeros(1, np.int64)
    fish = FishModel(radius, 0.3, 0.75, 1.5, 0.5, 0.9, 0.8, 0.1, np.zeros(16), np.zeros(15), True)
    school = School(pose, np.array([speed]), np.zeros(1))
    avoid(school, v, w, world, fish, AvoidRules(0.15, 2.0, 1.5, one), SweepIndex(one, one))
    return v[0], w[0]


def test_a_stopped_fish_facing_a_wall_may_crawl_towards_the_safe_water_ahead():
    world = _world((-9.0, -9.0, 1.0, 9.0))
    pose = np.array([[0.5, 0.0, 0.0]])  # heading for the wall at x = 1

    def commanded_after_avoid(speed):
        # radius 0.1, keep 0.15, horizon 2 s, top speed 0.3: probes 0.15, 0.3 and 0.6 ahead
        return _avoid_one(pose, speed, 0.5, 0.0, world, 0.1)[0]

    # the last probe is past the wall: safe water for 0.6 - 0.15 = 0.45 ahead, crossed in no
    # less than the horizon: 0.225; a fish still under way is stopped instead
    assert commanded_after_avoid(0.0) == pytest.approx(0.45 / 2.0)
    assert commanded_after_avoid(0.2) == 0.0


def test_a_fish_too_close_to_a_wall_stops_and_turns_the_way_away_from_it():
    world = _world((-9.0, -9.0, 1.0, 9.0))
    # 0.12 from the wall at x = 1 (radius 0.05, keep 0.15), heading a little east of south,
    # and its controller asks for a left turn: that would sweep the bow across the wall
    pose = np.array([[0.88, 0.0, math.radians(-80.0)]])
    v, w = _avoid_one(pose, 0.1, 0.2, 0.75, world, 0.05)
    assert v == 0.0  # heading in: stop
    assert w < 0.0  # and turn right, through south to west, not left through east


def test_give_way_follow_rule_needs_the_one_ahead_to_lead_and_not_to_be_behind():
    def given_way(pose, speed, rank):
        return _given_way(pose, speed, rank, np.argsort(pose[:, 0]))

    # fish 1 is 0.45 ahead of fish 0 in its lane and slower (they would not meet within the
    # 1 s horizon): the follower keeps the time gap 0.2 + (0.45 - 0.3) / 1.5, the leader is
    # not held back
    ahead = np.array([[0.0, 0.0, 0.0], [0.45, 0.0, 0.0]])
    faster = np.array([0.32, 0.2])
    assert given_way(ahead, faster, np.array([1, 0]))[0] == pytest.approx(0.2 + 0.15 / 1.5)
    assert given_way(ahead, faster, np.array([1, 0]))[1] == 0.2
    # the same with fish 0 the leader: it does not wait behind a follower (which gets out of
    # its way by the priority rule instead)
    assert given_way(ahead, faster, np.array([0, 1]))[0] == 0.32
    speed = np.array([0.2, 0.2])
    # two fish converging side by side (headings 70 and 110 degrees, 0.2 apart) each see the
    # other ahead: neither follows, so neither is stopped; the lesser one crawls
    side_by_side = np.array([[0.0, 0.0, math.radians(70)], [0.2, 0.0, math.radians(110)]])
    v = given_way(side_by_side, speed, np.array([0, 1]))
    assert v[0] == 0.2 and v[1] == pytest.approx(0.25 * 0.4)


@pytest.mark.parametrize("shape", ["line", "wedge", "diamond"])
def test_paper_school_of_10_in_lateral_shapes_completes_untouched(shape):
    result, metrics = _school_run(EXAMPLES / "paper_2013.toml", shape=shape, followers=9)
    separation = metrics.min_fish_separation
    assert separation is not None and separation > 2 * result.fish.radius


def test_slot_error_is_the_distance_from_the_followers_point_to_its_slot():

    scenario = shoal.load_scenario(EXAMPLES / "paper_2013.toml").with_changes(
        {"formation.followers": 3, "formation.shape": "wedge", "planner.legs": "visibility"}
    )
    result = simulate(scenario, shoal.plan(scenario))
    got = slot_errors(result)
    # the oracle: both points in world coordinates, straight from the poses
    ref = result.reference_poses  # (T, m, 3)
    angle = ref[..., 2] + result.desired_bearing
    slot = ref[..., :2] + result.desired_distance[..., None] * np.stack(
        [np.cos(angle), np.sin(angle)], axis=-1
    )
    heading = result.poses[:, 1:, 2]
    offset = result.fish.control_offset
    point = result.poses[:, 1:, :2] + offset * np.stack([np.cos(heading), np.sin(heading)], -1)
    want = np.hypot(*(point - slot).transpose(2, 0, 1))
    np.testing.assert_allclose(got, want, atol=1e-9)
    assert got.shape == (len(result.times), 3) and got.max() > 0


def test_slots_in_open_water_are_those_whose_body_keeps_clear_of_everything():
    from shoal.metrics import open_water_slots
    from shoal.scenario import safety_margin

    scenario = shoal.load_scenario(EXAMPLES / "narrow_gap.toml").with_changes(
        {"formation.followers": 2, "formation.shape": "line"}
    )
    result = simulate(scenario, shoal.plan(scenario))
    mask = open_water_slots(result, scenario)
    assert mask.any() and not mask.all()  # the line cannot keep its shape through the gap
    # the oracle: shapely's distance from each body to the walls and obstacles
    xmin, ymin, xmax, ymax = scenario.world.bounds
    solids = [
        shapely.Point(o.center).buffer(o.radius, 256)
        if isinstance(o, Circle)
        else shapely.Polygon(o.vertices)
        for o in scenario.world.obstacles
    ]
    keep = result.fish.radius + safety_margin(scenario)
    steps = np.random.default_rng(0).choice(len(result.times), 60, replace=False)
    for k in steps:
        for j in range(2):
            ref = result.reference_poses[k, j]
            angle = ref[2] + result.formation.bearing[j]
            slot = ref[:2] + result.formation.distance[j] * np.array([np.cos(angle), np.sin(angle)])
            body = slot - result.fish.control_offset * np.array([np.cos(ref[2]), np.sin(ref[2])])
            point = shapely.Point(body)
            walls = min(body[0] - xmin, xmax - body[0], body[1] - ymin, ymax - body[1])
            clear = min([walls, *(point.distance(s) for s in solids)])
            if (
                abs(clear - keep) > 1e-3
            ):  # away from the boundary, where the circle's polygon differs
                assert mask[k, j] == (clear >= keep), (k, j, clear, keep)
    metrics = evaluate(result, scenario)
    slot = slot_errors(result)
    for j in range(2):
        assert metrics.slot_error_rms[j] == pytest.approx(np.sqrt(np.mean(slot[:, j] ** 2)))
        open_rms = np.sqrt(np.mean(slot[mask[:, j], j] ** 2))
        assert metrics.slot_error_rms_open[j] == pytest.approx(open_rms)


def test_progress_on_an_out_and_back_leg_does_not_jump_to_the_way_back():
    from shoal.sim.trail import trail_project

    # out to (10, 0) and back a hair to the left: near the start the way back is nearer, but
    # the leader has not been to the end yet; its progress stays within its window
    trail = _trail([[0.0, 0.0], [10.0, 0.0], [0.0, 0.002]])
    progress = call_compiled(trail_project, trail, 1.0, 0.0015, 0.5, 2.0)
    assert progress == pytest.approx(1.0)
    # past the turn, the way back is found as the window reaches it
    assert call_compiled(trail_project, trail, 9.0, 0.0018, 10.5, 2.0) == pytest.approx(
        11.0, abs=1e-3
    )
    # never beyond the window, however near the point is to the path further on
    assert call_compiled(trail_project, trail, 5.0, 0.0, 0.0, 2.0) == pytest.approx(2.0)


@pytest.mark.parametrize("followers", [0, 1, 2, 3, 9, 36, 37, 199])
def test_the_diamond_lattice_is_the_first_points_of_the_rows_sorted(followers):
    from shoal.formation import _diamond_lattice

    m = followers
    everything = ((i, j) for i in range(m + 1) for j in range(m + 1) if 0 < i + j)
    assert _diamond_lattice(m) == sorted(everything, key=lambda ij: (ij[0] + ij[1], ij[0]))[:m]


_OBSERVATION_FIELDS = tuple(field.name for field in dataclasses.fields(Observation))


@pytest.mark.parametrize("field", _OBSERVATION_FIELDS)
@pytest.mark.parametrize("wrong", ["a row short", "a column", "a scalar"])
def test_an_observation_of_the_wrong_shape_is_refused_naming_its_field(
    field: str, wrong: str
) -> None:
    # the compiled controllers loop over the poses' rows and would read past a shorter array
    m = 4
    arrays = {name: np.zeros((m, 3)) for name in ("pose", "reference_pose")}
    arrays |= {name: np.ones(m) for name in _OBSERVATION_FIELDS[2:]}
    good = arrays[field]
    arrays[field] = {
        "a row short": good[:-1],
        "a column": good[:, None] if good.ndim == 1 else good[:, :2],
        "a scalar": np.float64(1.0),
    }[wrong]
    # the pose's rows are the followers: a pose a row short makes the next field the odd one
    named = "reference_pose" if (field, wrong) == ("pose", "a row short") else field
    with pytest.raises(shoal.ScenarioError, match=rf"^Observation\.{named}: expected shape"):
        Observation(**arrays)


def test_an_observation_of_lists_of_the_right_shapes_is_taken_and_steered_as_arrays() -> None:
    controller = create_fuzzy_controller(ControllerSettings(kind="fuzzy"), pku_fish(), 1.0)
    lists = Observation([[0.0, 0.0, 0.0]], [[1.0, 0.0, 0.0]], [0.1], [0.0], [0.5], [math.pi], [0.0])
    arrays = Observation(*(np.asarray(getattr(lists, f), dtype=float) for f in _OBSERVATION_FIELDS))
    memory = controller.initial_memory(1)
    by_lists, by_arrays = controller(lists, memory, 0.1)[0], controller(arrays, memory, 0.1)[0]
    assert by_lists.speed_gear == by_arrays.speed_gear
    assert by_lists.direction_gear == by_arrays.direction_gear
