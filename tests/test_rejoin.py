"""Followers that lose their slot (shoal.sim.rejoin), the guard's way out between several
things (shoal.sim.guard), and the barrier's turn in place: closed forms, a brute-force search,
and the scenarios where followers were held for minutes before."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

import shoal
from shoal.compiling import call_compiled
from shoal.fish import pku_fish
from shoal.geometry import Circle, build_free_space
from shoal.metrics import evaluate
from shoal.scenario import FormationSettings
from shoal.sim import simulate
from shoal.sim.guard import _best_escape
from shoal.sim.rejoin import (
    ENTER,
    LEAVE,
    ROUTE_CORNERS,
    RejoinMemory,
    RejoinRules,
    pursue,
    rejoin,
    route_back,
)
from shoal.sim.trail import Trail
from shoal.sim.world import ObstacleArrays
from shoal.studies.generate import draw_scenario

FISH = pku_fish()
TOP, TURN = FISH.max_speed, FISH.max_turn_rate
WATER = np.zeros((2, 2))  # still water at both fish


def test_pursuit_swims_straight_at_an_aim_ahead_and_turns_in_place_to_one_behind():
    assert pursue(0.0, 0.0, 0.0, 2.0, 0.0, TOP, TURN) == (pytest.approx(TOP), pytest.approx(0.0))
    assert pursue(0.0, 0.0, 0.0, -1.0, 0.5, TOP, TURN) == (0.0, TURN)  # behind, to the left
    assert pursue(0.0, 0.0, 0.0, -1.0, -0.5, TOP, TURN) == (0.0, -TURN)


def test_pursuit_follows_the_arc_through_the_aim():
    # aim at bearing alpha, distance d: v = V cos(alpha), w = 2 v sin(alpha) / d (unsaturated);
    # near abeam v is kept at a fifth of V (an aim abeam would otherwise hold the fish still)
    alpha, d = math.radians(20.0), 3.0
    v, w = pursue(1.0, 1.0, 0.3, 1.0 + d * math.cos(0.3 + alpha), 1.0 + d * math.sin(0.3 + alpha),
                  TOP, TURN)  # fmt: skip
    assert v == pytest.approx(TOP * math.cos(alpha))
    assert w == pytest.approx(2.0 * v * math.sin(alpha) / d)
    assert abs(w) < TURN
    near_abeam = math.radians(80.0)  # cos 80 degrees = 0.17 < 0.2
    v, w = pursue(0.0, 0.0, 0.0, 3.0 * math.cos(near_abeam), 3.0 * math.sin(near_abeam), TOP, TURN)
    assert v == pytest.approx(0.2 * TOP)
    assert w == pytest.approx(2.0 * 0.2 * TOP * math.sin(near_abeam) / 3.0)


def _straight_trail(length: float = 20.0) -> Trail:
    points = np.array([[0.0, 0.0], [length, 0.0]])
    return Trail(points, np.array([0.0, length]), np.array([-1.0, 0.0]), 0.5,
                 np.array([1], np.int64), np.array([length]))  # fmt: skip


def _rules(patience: int = 5) -> RejoinRules:
    length = FISH.length
    return RejoinRules(
        enter=ENTER * length,
        leave=LEAVE * length,
        in_view=3.0 * length,
        closer=0.1 * length,
        patience=patience,
        held=0.2 * TOP * patience * 0.1,
        lookahead=length,
        offset=FISH.control_offset,
        clearance=FISH.radius,
        nose_keep=1.5 * FISH.radius,
        top_speed=TOP,
        max_turn=TURN,
        single_file=np.array([1.0]),
    )


def _memory() -> RejoinMemory:
    return RejoinMemory(
        rejoining=np.zeros(1, np.bool_),
        progress=np.zeros(1),
        best=np.full(1, np.inf),
        waited=np.zeros(1, np.int64),
        anchor=np.zeros((1, 2)),
        wants_route=np.zeros(1, np.bool_),
        route=np.zeros((1, ROUTE_CORNERS, 2)),
        route_length=np.zeros(1, np.int64),
        route_next=np.zeros(1, np.int64),
    )


def test_a_follower_far_from_its_slot_that_makes_no_headway_rejoins_along_the_trail():
    trail, rules, memory = _straight_trail(), _rules(patience=5), _memory()
    world = ObstacleArrays.build((-50.0, -50.0, 50.0, 50.0), ())
    pose = np.array([[10.0, 0.0, 0.0], [5.0, 3.0, math.pi / 2]])  # the follower faces away
    slot = np.array([[9.0, 0.0]])  # 5 m away: far beyond ENTER body lengths
    for _ in range(5):  # not yet lost: the first step sets its least error, then it waits 1..4
        v, w = np.array([0.3, 0.1]), np.array([0.0, 0.2])
        assert rejoin(trail, world, rules, pose, slot, memory, WATER, v, w, 10.0) == 0
        assert (v[1], w[1]) == (0.1, 0.2) and not memory.rejoining[0]
    v, w = np.array([0.3, 0.1]), np.array([0.0, 0.2])
    assert rejoin(trail, world, rules, pose, slot, memory, WATER, v, w, 10.0) == 1
    # from its nearest point of the trail (x = 5), it aims a look-ahead on, along the trail
    assert memory.rejoining[0] and memory.progress[0] == pytest.approx(5.0)
    assert (v[1], w[1]) == pursue(5.0, 3.0, math.pi / 2, 5.0 + FISH.length, 0.0, TOP, TURN)
    assert v[0] == 0.3  # the leader is not touched


def test_a_follower_coming_nearer_is_never_lost_and_one_near_its_slot_hands_back():
    trail, rules, memory = _straight_trail(), _rules(patience=3), _memory()
    world = ObstacleArrays.build((-50.0, -50.0, 50.0, 50.0), ())
    slot = np.array([[9.0, 0.0]])
    for x in np.linspace(2.0, 6.0, 20):  # far, but closing by more than CLOSER a step
        pose = np.array([[10.0, 0.0, 0.0], [x, 0.0, 0.0]])
        v, w = np.zeros(2), np.zeros(2)
        assert rejoin(trail, world, rules, pose, slot, memory, WATER, v, w, 10.0) == 0
    # rejoining (just lost: it wants a route), then within a body length of its slot: handed
    # back, and it wants no route any more
    memory.rejoining[0] = memory.wants_route[0] = True
    pose = np.array([[10.0, 0.0, 0.0], [9.0 - FISH.control_offset - 0.5 * FISH.length, 0.0, 0.0]])
    v, w = np.zeros(2), np.zeros(2)
    assert rejoin(trail, world, rules, pose, slot, memory, WATER, v, w, 10.0) == 0
    assert not memory.rejoining[0] and not memory.wants_route[0] and (v[1], w[1]) == (0.0, 0.0)
    # rejoining near its place in single file (9 m), its slot 3 m aside in clear water: handed
    # back; the same with a rock between it and its slot: it keeps on along the trail
    slot = np.array([[9.0, 3.0]])
    pose = np.array([[10.0, 0.0, 0.0], [8.8, 0.0, 0.0]])
    for rocks, expected in (((), 0), ((Circle((8.9, 1.5), 0.5),), 1)):
        memory.rejoining[0], memory.progress[0] = True, 8.8  # its progress on the trail
        world = ObstacleArrays.build((-50.0, -50.0, 50.0, 50.0), rocks)
        v, w = np.zeros(2), np.zeros(2)
        assert rejoin(trail, world, rules, pose, slot, memory, WATER, v, w, 10.0) == expected
        assert memory.rejoining[0] == bool(expected)


def test_a_rejoining_follower_that_makes_no_headway_wants_a_route_from_where_it_is():
    trail, rules = _straight_trail(), _rules(patience=5)
    world = ObstacleArrays.build((-50.0, -50.0, 50.0, 50.0), (Circle((9.0, 1.5), 0.5),))
    slot = np.array([[9.0, 3.0]])  # the rock between it and its slot: no hand-back
    for step_length, wants in ((0.0, True), (0.1, False)):  # held in place; swimming on
        memory = _memory()
        memory.rejoining[0], memory.progress[0] = True, 3.0
        memory.anchor[0] = (3.0, 0.0)  # where it was lost (the lost step sets it)
        for q in range(1, 11):
            pose = np.array([[10.0, 0.0, 0.0], [3.0 + q * step_length, 0.0, 0.0]])
            v, w = np.zeros(2), np.zeros(2)
            assert rejoin(trail, world, rules, pose, slot, memory, WATER, v, w, 10.0) == 1
            # judged every patience steps: held over the last five, it asks for a new route
            assert memory.wants_route[0] == (wants and q >= 5), (step_length, q)


@pytest.mark.parametrize("seed", range(12))
def test_the_way_out_opens_every_gap_as_fast_as_a_search_over_directions(seed):
    rng = np.random.default_rng(seed)
    count = int(rng.integers(1, 6))
    angles = rng.uniform(-math.pi, math.pi, count)
    if seed == 0:  # a wall and a neighbour at right angles: the bisector, at cos 45 degrees
        count, angles = 2, np.array([0.0, math.pi / 2])
    normals = np.zeros((8, 2))
    normals[:count] = np.column_stack([np.cos(angles), np.sin(angles)])
    ux, uy, rate = call_compiled(_best_escape, normals, count)
    directions, spacing = np.linspace(-math.pi, math.pi, 200_001, retstep=True)
    rates = np.min(np.cos(directions[:, None] - angles[None, :]), axis=1)
    # the least rate is 1-Lipschitz in the direction: the true optimum is no further above the
    # search's best than half its spacing; where it is positive it is found
    assert rate <= rates.max() + 0.5 * spacing
    if rates.max() > 0.0:
        assert rate >= rates.max() - 1e-12
    else:
        assert rate <= 0.0
    assert math.hypot(ux, uy) == pytest.approx(1.0)
    assert np.min(ux * normals[:count, 0] + uy * normals[:count, 1]) == pytest.approx(rate)
    if seed == 0:
        assert (ux, uy, rate) == pytest.approx((math.sqrt(0.5), math.sqrt(0.5), math.sqrt(0.5)))


def _generated(kind: str, n_targets: int, draw: int, seed: int, shape: str, followers: int):
    scenario = draw_scenario(kind, np.random.default_rng(draw), n_targets, seed)
    return dataclasses.replace(
        scenario,
        formation=FormationSettings(shape=shape, followers=followers),
        controller=dataclasses.replace(scenario.controller, kind="l-psi"),
    )


def _longest_hold(result: shoal.SimulationResult, dt: float) -> float:
    """The longest time any follower swam slower than 1 cm/s (s)."""
    longest = 0
    for k in range(1, result.speeds.shape[1]):
        run = 0
        for slow in result.speeds[:, k] < 0.01:
            run = run + 1 if slow else 0
            longest = max(longest, run)
    return longest * dt


@pytest.mark.parametrize(
    "kind, n_targets, draw, seed, shape, followers, bound",
    [
        ("narrow-gap", 7, 2001, 1, "line", 1, 4.0),  # held 160 s at the end of the wall, 15 L
        ("open-water", 8, 2000, 0, "line", 9, 4.0),  # two held 218 s against the wall, 30 L
        # rejoining, turning back and forth for 300 s at a polygon between it and the last
        # corner of its route (27 L; the worst of the others 4.87 L)
        ("polygons", 11, 2001, 1, "diamond", 9, 5.5),
    ],
)
def test_followers_once_held_for_minutes_get_free(
    kind, n_targets, draw, seed, shape, followers, bound
):
    scenario = _generated(kind, n_targets, draw, seed, shape, followers)
    tour = shoal.plan(scenario)
    result = simulate(scenario, tour)
    assert result.status == "completed" and not result.collisions
    length = FISH.length
    worst = max(evaluate(result, scenario).slot_error_rms) / length
    assert _longest_hold(result, scenario.simulation.dt) < 30.0
    assert worst < bound


def test_rejoining_is_a_stage_that_can_be_switched_off():
    scenario = _generated("open-water", 8, 2000, 0, "line", 9)
    # not narrowing ahead of the walls, a follower is held at one (the test above; narrowing,
    # none is lost there)
    scenario = dataclasses.replace(
        scenario, simulation=dataclasses.replace(scenario.simulation, narrowing=False)
    )
    tour = shoal.plan(scenario)
    on = shoal.Simulation(scenario, tour)
    assert [stage.name for stage in on.stages].index("rejoin") == 4  # right after the controller
    on.run()
    rejoining = next(stage for stage in on.stages if stage.name == "rejoin")
    assert rejoining.rejoining > 0  # a follower held at the wall in the test above rejoined
    off = dataclasses.replace(
        scenario, simulation=dataclasses.replace(scenario.simulation, rejoin=False)
    )
    assert "rejoin" not in [stage.name for stage in shoal.Simulation(off, tour).stages]


def test_in_a_current_a_rejoining_follower_crabs_at_top_speed():
    # current c across the course to the aim: the heading through the water that holds the
    # course over the ground is atan2(-c, sqrt(V^2 - c^2)) (the leader's crab), at speed V
    from shoal.sim.rejoin import _moving_water_command

    c = 0.1
    course = math.atan2(-c, math.sqrt(TOP**2 - c**2))
    rules = _rules()
    current = np.array([0.0, c])
    assert _moving_water_command(0.0, 0.0, course, 5.0, 0.0, current, rules) == (
        pytest.approx(TOP),
        pytest.approx(0.0, abs=1e-12),
    )
    # facing the other way: it turns hard towards the crab heading, still at top speed
    v, w = _moving_water_command(0.0, 0.0, math.pi, 5.0, 0.0, current, rules)
    assert v == TOP and abs(w) == TURN
    # a current it cannot stem: it leaves the fish to the safety layers
    assert _moving_water_command(0.0, 0.0, 0.0, 5.0, 0.0, np.array([-1.0, 0.0]), rules) == (0, 0)


def test_the_route_back_goes_round_a_rock_the_shortest_way():
    # a rock of radius R kept c from: round a circle of R' = R + c from (-d, 0) to (d, 0), two
    # tangents and the arc between them (the inflated rock is a 32-gon: within half a percent)
    big, keep, d = 1.0, 0.15, 3.0
    free = build_free_space((-10.0, -10.0, 10.0, 10.0), (Circle((0.0, 0.0), big),), keep)
    corners = route_back(free, np.array([-d, 0.0]), np.array([d, 0.0]))
    assert np.allclose(corners[-1], (d, 0.0))
    path = np.vstack([[-d, 0.0], corners])
    assert np.all(free.segments_free(path[:-1], path[1:]))
    length = float(np.hypot(*np.diff(path, axis=0).T).sum())
    r = big + keep
    expected = 2.0 * math.sqrt(d * d - r * r) + r * (math.pi - 2.0 * math.acos(r / d))
    assert length == pytest.approx(expected, rel=5e-3)
    # in clear water the route is the straight line; from within the inflation, out first
    assert np.allclose(route_back(free, np.array([-3.0, 5.0]), np.array([3.0, 5.0])), [[3.0, 5.0]])
    inside = route_back(free, np.array([-1.1, 0.0]), np.array([-3.0, 0.0]))
    assert free.contains_points(inside[:1])[0] and inside[0, 0] < -1.1
