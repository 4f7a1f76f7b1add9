"""The guard (shoal.sim.guard): whatever the fish are told, none ever touches anything."""

from __future__ import annotations

import functools
import math
import tempfile
from pathlib import Path

import numpy as np
import pytest

from shoal.compiling import call_compiled
from shoal.fish import advance, decay, pku_fish
from shoal.geometry import Circle, Polygon
from shoal.sim.bundles import (
    Commands,
    GuardMemory,
    GuardRules,
    GuardWork,
    School,
    SweepIndex,
    fish_model,
)
from shoal.sim.contacts import sweep_order
from shoal.sim.guard import BRAKING_SAMPLES, braking_profile, guard
from shoal.sim.world import ObstacleArrays

BOUNDS = (0.0, 0.0, 4.0, 3.0)
OBSTACLES = (
    Circle((1.2, 1.0), 0.35),
    Circle((2.9, 2.1), 0.25),
    Polygon(((2.0, 0.3), (2.6, 0.3), (2.6, 0.9), (2.3, 0.6), (2.0, 0.9))),  # concave
)


def _memory(n):
    return GuardMemory(*(np.zeros(n, np.int64) for _ in range(5)))


def _guard(pose, speed, turn, held, v, w, gear_v, gear_p, world, fish, dt, buffer, memory):
    """One call of the guard, every fish gear-driven, priority in fish order; ``v``, ``w``,
    the gears and ``memory`` are changed in place."""
    n = len(pose)
    sweep = SweepIndex(np.arange(n), np.zeros(1, np.int64))
    call_compiled(sweep_order, pose, sweep.order, sweep.axis)
    rules = GuardRules(
        buffer,
        np.arange(n),
        20,
        braking_profile(fish.speed_time_constant, fish.turn_time_constant),
        np.zeros(0, np.int64),  # still water
        fish.control_offset,
    )
    work = GuardWork(
        np.zeros((n, BRAKING_SAMPLES + 2, 2)),
        np.zeros((n, BRAKING_SAMPLES + 2)),
        np.zeros(n),
        np.zeros(n, bool),
        np.zeros(n),
        np.zeros(n, bool),
    )
    commands = Commands(v, w, gear_v, gear_p, v.copy(), w.copy(), np.ones(n, bool), held)
    school = School(pose, speed, turn)
    model = fish_model(fish, dt)
    return guard(school, commands, world, model, rules, memory, work, sweep, None)  # still water


def _start(rng: np.random.Generator, world: ObstacleArrays, n: int, radius: float):
    """n fish at rest, at random places clear of everything and of each other."""
    poses = np.zeros((n, 3))
    placed = 0
    while placed < n:
        x, y = rng.uniform(BOUNDS[0], BOUNDS[2]), rng.uniform(BOUNDS[1], BOUNDS[3])
        clear_of_world = world.gaps(np.array([x, y]))[0][0] > 1.5 * radius
        clear_of_fish = np.all(np.hypot(poses[:placed, 0] - x, poses[:placed, 1] - y) > 3 * radius)
        if clear_of_world and clear_of_fish:
            poses[placed] = (x, y, rng.uniform(-math.pi, math.pi))
            placed += 1
    return poses


@pytest.mark.parametrize("buffer", [0.0, 0.025])
@pytest.mark.parametrize("seed", range(4))
def test_random_commands_never_make_a_fish_touch_anything(seed, buffer):
    """An invariant: from rest, clear of everything, no sequence of commands passed through the
    guard lets a fish touch an obstacle, a wall or another fish, or come within the buffer it
    keeps (0, or a quarter of its radius). The commands are random gears
    (half of them full speed), changed every second; without the guard the same commands
    collide (checked too, so that the test cannot pass by the fish sitting still)."""
    fish = pku_fish(1.0)
    rng = np.random.default_rng(seed)
    world = ObstacleArrays.build(BOUNDS, OBSTACLES)
    n, dt, steps = 12, 0.1, 1500
    radius = fish.radius
    start = _start(rng, world, n, radius)
    speed_table, turn_table = fish.speed_table, fish.turn_table
    speed_decay = decay(dt, fish.speed_time_constant)
    turn_decay = decay(dt, fish.turn_time_constant)
    commands = rng.integers(0, 16, size=(steps // 10 + 1, n))
    commands[rng.random(commands.shape) < 0.5] = 15
    turns = rng.integers(-7, 8, size=(steps // 10 + 1, n))

    def run(guarded: bool) -> tuple[float, float]:
        pose, speed, turn = start.copy(), np.zeros(n), np.zeros(n)
        memory = _memory(n)
        least, swum = np.inf, 0.0
        for k in range(steps):
            gear_v, gear_p = commands[k // 10].copy(), turns[k // 10].copy()
            v, w = speed_table[gear_v], turn_table[gear_p + 7]
            if guarded:
                held = np.zeros(n, bool)
                _guard(
                    pose, speed, turn, held, v, w, gear_v, gear_p, world, fish, dt, buffer, memory
                )
                # what the guard sends is what gears it names
                np.testing.assert_array_equal(v, speed_table[gear_v])
                np.testing.assert_array_equal(w, turn_table[gear_p + 7])
            new_pose, new_speed, new_turn = np.empty_like(pose), np.empty(n), np.empty(n)
            advance(
                pose,
                speed,
                turn,
                v,
                w,
                speed_decay,
                turn_decay,
                dt,
                *(new_pose,),
                new_speed,
                new_turn,
            )
            swum += float(np.sum(np.hypot(*(new_pose[:, :2] - pose[:, :2]).T)))
            pose, speed, turn = new_pose, new_speed, new_turn
            to_world = world.gaps(pose[:, :2])[0] - radius
            between = np.hypot(*(pose[:, None, :2] - pose[None, :, :2]).transpose(2, 0, 1))
            between[np.diag_indices(n)] = np.inf
            # what each disc keeps beyond its own radius: from the world, and half of what
            # lies between two discs
            least = min(least, float(to_world.min()), 0.5 * (float(between.min()) - 2 * radius))
        return least, swum

    least, swum = run(guarded=True)
    unguarded_least, unguarded_swum = run(guarded=False)
    assert least > 0.99 * buffer  # nobody came within the buffer of anything
    assert unguarded_least <= 0.0  # the same commands unguarded do collide
    assert swum > 0.1 * unguarded_swum  # and the guarded fish did not just sit still


def test_braking_profile_splits_the_braking_distance_evenly():
    # fractions of v tau_v: K equal parts and what is left add up to the whole distance
    profile = braking_profile(1.5, 0.5)
    assert profile[0].sum() + profile[2, 0] == pytest.approx(1.0)
    assert np.all(profile[0] == profile[0, 0])
    # the heading swing grows towards the whole w tau_w
    assert np.all(np.diff(profile[1]) > 0) and 0 < profile[1, -1] < 1


def _guard_once(pose, speed, turn, held, v, w, world, fish, memory):
    """One call of the guard for a small scene (every fish gear-driven, dt 0.1 s)."""
    gear_v = np.rint(v / fish.speed_table[1]).astype(np.int64)
    gear_p = np.rint(-w / fish.turn_table[0] * 7).astype(np.int64)
    held = np.asarray(held) != 0  # a fish with a nonzero entry is held
    _guard(pose, speed, turn, held, v, w, gear_v, gear_p, world, fish, 0.1, 0.0, memory)
    return v, w, gear_v, gear_p


def test_a_clear_command_passes_unchanged_and_one_into_a_fish_at_rest_does_not():
    fish = pku_fish(1.0)
    world = ObstacleArrays.build((-10.0, -10.0, 10.0, 10.0), ())
    escape = (_memory(2),)
    # fish 1 at rest 0.5 m ahead of fish 0, which swims at it at top speed: braking from
    # 0.3 m/s takes 0.45 m, more than the 0.3 m between their discs
    pose = np.array([[0.0, 0.0, 0.0], [0.5, 0.0, 0.0]])
    speed, turn = np.array([0.3, 0.0]), np.zeros(2)
    v, w = np.array([0.3, 0.0]), np.zeros(2)
    v, w, *_ = _guard_once(pose, speed, turn, np.zeros(2, bool), v, w, world, fish, *escape)
    assert v[0] < 0.3
    # three metres apart instead: nothing to do
    pose[1, 0] = 3.0
    v, w = np.array([0.3, 0.0]), np.zeros(2)
    v, w, *_ = _guard_once(pose, speed, turn, np.zeros(2, bool), v, w, world, fish, *escape)
    assert v[0] == 0.3 and w[0] == 0.0


def test_a_fish_held_against_a_wall_turns_away_from_it_and_keeps_turning():
    fish = pku_fish(1.0)
    world = ObstacleArrays.build((-10.0, -10.0, 10.0, 1.0), ())  # a wall at y = 1
    memory = _memory(1)
    # at rest 0.105 from the wall (radius 0.1), facing it a little left of straight on; its
    # controller wants to go, the layer above held it (v = 0) and asked for a left turn
    pose = np.array([[0.0, 0.895, math.radians(80.0)]])
    turns = []
    for _ in range(5):
        v, w = np.array([0.0]), np.array([0.5])
        _, w, _, gear_p = _guard_once(
            pose,
            np.zeros(1),
            np.zeros(1),
            np.array([0.2]),
            v,
            w,
            world,
            fish,
            memory,
        )
        turns.append(int(gear_p[0]))
    # the way out is straight down (-90 deg): from 80 deg the shorter way is right (gear 7),
    # and it keeps to it whatever it is asked
    assert turns == [7] * 5
    assert memory.turning_free[0] == 20 - 4


def test_a_fish_in_the_way_of_one_of_higher_priority_makes_way():
    fish = pku_fish(1.0)
    world = ObstacleArrays.build((-10.0, -10.0, 10.0, 10.0), ())
    memory = _memory(2)
    # the leader (fish 0) at rest wants to swim east at top speed (braking from its first
    # step would take it 0.03 further); fish 1 rests across its bow, 0.21 away (the discs
    # 0.01 apart), and wants to stay where it is
    pose = np.array([[0.0, 0.0, 0.0], [0.21, 0.0, 0.5 * math.pi]])
    v, w = np.array([0.3, 0.0]), np.zeros(2)
    v, w, gear_v, gear_p = _guard_once(
        pose, np.zeros(2), np.zeros(2), np.zeros(2, bool), v, w, world, fish, memory
    )
    # the leader may only creep; fish 1 creeps too, turning right (to the east, away from the
    # leader), and keeps to that turn
    assert gear_v[0] <= 1
    assert gear_v[1] == 1 and v[1] == fish.speed_table[1]
    assert gear_p[1] == 7 and memory.making_way[1] == 0  # one step, renewed while in the way


def test_making_way_is_passed_on_to_the_follower_in_the_way():
    fish = pku_fish(1.0)
    world = ObstacleArrays.build((-10.0, -10.0, 10.0, 10.0), ())
    memory = _memory(3)
    # the leader (0) wants to swim east; fish 2 rests across its bow, 0.21 away, and fish 1
    # (of higher priority than fish 2) rests 0.205 north of fish 2: fish 2 cannot make way
    # without coming closer to fish 1 (the discs keep 0.204 apart here)
    # (the scene is not advanced: the guard is called on the same poses again and again)
    pose = np.array([[0.0, 0.0, 0.0], [0.21, 0.205, 0.0], [0.21, 0.0, 0.5 * math.pi]])
    args = (np.zeros(3), np.zeros(3), np.zeros(3, bool))
    asked = []
    for _ in range(21):  # the same moment, over and over: fish 2 stays blocked
        v, w = np.array([0.3, 0.0, 0.0]), np.zeros(3)
        v, w, gear_v, gear_p = _guard_once(pose, *args, v, w, world, fish, memory)
        asked.append(int(memory.making_way[1]))
    # blocked for 20 steps (4 tau_w), fish 2 asks fish 1 to make way, from the next step
    assert asked[:19] == [0] * 19 and asked[19] == 1
    assert (gear_v[1], gear_p[1]) != (0, 0)  # and fish 1 does, although it wants to stay


def test_the_least_bad_option_in_moving_water_sums_what_it_lacks():
    """An option's margin is the least of its margins from the obstacles and from the fish;
    in moving water, once either is below zero, their sum below zero instead: of two options
    that close on a fish alike, the one that also closes on a wall is the worse."""
    from shoal.sim.guard import _combined

    rng = np.random.default_rng(3)
    for obstacle, pairs in rng.uniform(-0.05, 0.05, (200, 2)):
        assert _combined(obstacle, pairs, False) == min(obstacle, pairs)
        expected = min(obstacle, pairs)
        if expected < 0.0:
            expected = min(obstacle, 0.0) + min(pairs, 0.0)
        assert _combined(obstacle, pairs, True) == pytest.approx(expected, abs=1e-15)
        # no worse a pair makes it better: the guard may stop comparing once it is no better
        # than an option already tried
        assert _combined(obstacle, pairs - 0.01, True) <= _combined(obstacle, pairs, True)
        assert _combined(np.inf, pairs, True) == pairs  # no obstacle near: the fish alone
    tied = _combined(-0.001, -0.023, True), _combined(-0.006, -0.023, True)
    assert tied[0] > tied[1] and min(-0.001, -0.023) == min(-0.006, -0.023)


def test_in_moving_water_what_an_option_lacks_weighs_more_the_less_room_is_left():
    """A shortfall is weighed by buffer / room (1 outside the buffer, up to 1000 at contact),
    so that closing a millimetre on a rock 3 mm away counts for more than closing ten on a fish
    11 cm away; it is no larger for a worse margin, and a margin at or above zero is itself."""
    from shoal.sim.guard import _weighted

    buffer = 0.2
    assert _weighted(0.004, 0.001, buffer) == 0.004  # clear: as it is
    assert _weighted(-0.004, 0.25, buffer) == -0.004  # outside its buffer: as it is
    assert _weighted(-0.004, 0.05, buffer) == pytest.approx(-0.004 * 4.0, rel=1e-15)
    assert _weighted(-0.004, 0.0, buffer) == pytest.approx(-4.0, rel=1e-15)  # at contact
    assert _weighted(-0.004, -0.01, buffer) == pytest.approx(-4.0, rel=1e-15)  # beyond it
    assert _weighted(-0.001, 0.003, buffer) < _weighted(-0.010, 0.11, buffer)  # the rock worse
    rng = np.random.default_rng(8)
    margins, rooms = rng.uniform(-0.05, 0.05, 300), rng.uniform(-0.01, 0.3, 300)
    for margin, room in zip(margins, rooms, strict=True):
        worse = _weighted(margin - 0.01, room, buffer)
        assert worse <= _weighted(margin, room, buffer) <= max(margin, 0.0)
        assert (worse < 0.0) == (margin - 0.01 < 0.0)  # its sign kept: clear stays clear


@pytest.mark.parametrize("seed", range(16))
def test_random_commands_in_a_uniform_current_never_make_a_fish_touch_anything(seed):
    """The invariant above in moving water: a uniform current of 0.04-0.08 m/s in a random
    direction carries every fish, which start holding their places (facing upstream at the
    current's speed: the moving-water rest, from which each can stay put); the guard plans
    with it (shoal.sim.guard._plan_holding: one
    step of a command, then holding its place), every command it replaced, or kept only as
    the least bad, is made good for the current as the fallback stage does
    (shoal.sim.drift.make_good), and no fish touches an obstacle, a wall or another fish.
    Without the guard the same commands and current collide (checked too). (Before fish
    holding their places turned to face upstream, shoal.sim.guard._upstream_turn, 8 seeds of
    0-31 touched, 0.03-4.45 mm deep, 3 of them here: 5, 8 and 9.)"""
    from shoal.sim.drift import make_good
    from shoal.sim.guard import holding_samples

    fish = pku_fish(1.0)
    rng = np.random.default_rng(100 + seed)
    world = ObstacleArrays.build(BOUNDS, OBSTACLES)
    n, dt, steps = 12, 0.1, 1500
    model = fish_model(fish, dt)
    start = _start(rng, world, n, fish.radius)
    angle = rng.uniform(-math.pi, math.pi)
    current = rng.uniform(0.04, 0.08) * np.array([math.cos(angle), math.sin(angle)])
    water = np.tile(current, (n, 1))
    drift = np.zeros((n, 3, 2))
    drift[:, 0] = current  # uniform: no derivatives
    commands = rng.integers(0, 16, size=(steps // 10 + 1, n))
    commands[rng.random(commands.shape) < 0.5] = 15
    turns = rng.integers(-7, 8, size=(steps // 10 + 1, n))
    holding = holding_samples(
        dt, fish.speed_time_constant, fish.turn_time_constant, fish.max_turn_rate
    )
    rules = GuardRules(
        0.0,
        np.arange(n),
        20,
        braking_profile(fish.speed_time_constant, fish.turn_time_constant),
        holding,
        fish.control_offset,
    )

    def run(guarded: bool) -> float:
        pose, speed, turn = start.copy(), np.full(n, math.hypot(*current)), np.zeros(n)
        pose[:, 2] = math.atan2(-current[1], -current[0])  # holding its place
        memory = _memory(n)
        work = GuardWork(
            np.zeros((n, len(holding) + 1, 2)),
            np.zeros((n, len(holding) + 1)),
            np.zeros(n),
            np.zeros(n, bool),
            np.zeros(n),
            np.zeros(n, bool),
        )
        least = np.inf
        for k in range(steps):
            gear_v, gear_p = commands[k // 10].copy(), turns[k // 10].copy()
            v, w = fish.speed_table[gear_v], fish.turn_table[gear_p + 7]
            if guarded:
                held = np.zeros(n, bool)
                sent = Commands(v, w, gear_v, gear_p, v.copy(), w.copy(), np.ones(n, bool), held)
                sweep = SweepIndex(np.arange(n), np.zeros(1, np.int64))
                call_compiled(sweep_order, pose, sweep.order, sweep.axis)
                school = School(pose, speed, turn)
                guard(school, sent, world, model, rules, memory, work, sweep, drift)
                replaced = work.replaced | (work.margin <= 0.0)
                make_good(np.flatnonzero(replaced), sent, school, water, model, rules, world)
            new_pose, new_speed, new_turn = np.empty_like(pose), np.empty(n), np.empty(n)
            advance(
                pose,
                speed,
                turn,
                v,
                w,
                model.speed_decay,
                model.turn_decay,
                dt,
                new_pose,
                new_speed,
                new_turn,
            )
            new_pose[:, :2] += dt * current
            pose, speed, turn = new_pose, new_speed, new_turn
            to_world = world.gaps(pose[:, :2])[0] - fish.radius
            between = np.hypot(*(pose[:, None, :2] - pose[None, :, :2]).transpose(2, 0, 1))
            between[np.diag_indices(n)] = np.inf
            least = min(
                least, float(to_world.min()), 0.5 * (float(between.min()) - 2 * fish.radius)
            )
        return least

    guarded = run(guarded=True)
    assert run(guarded=False) < 0.0
    assert guarded > 0.0, f"a fish came {-guarded * 1e3:.2f} mm into something"


#: A crowded tiny water in a current far below the lowest speed gear (draw 2205 of
#: ``benchmarks/bench_odd_maps.py --first-seed 2200 --schools 20 40 60``)
_TINY_CROWDED_WATER = """
name = "odd-tiny-2205"
[world]
bounds = [0.000, 0.000, 4.366, 4.366]
obstacles = [{ shape = "circle", center = [2.183, 2.183], radius = 0.311 }]
[mission]
start = [0.500, 0.500]
targets = [[1.674, 1.406], [3.080, 2.355], [3.732, 2.728]]
[planner]
clearance = 0.4
[formation]
shape = "wedge"
followers = 40
[controller]
kind = "l-psi"
[simulation]
steering = "reactive"
[current]
kind = "uniform"
velocity = [%s, 0.0]
"""


@functools.cache
def _tiny_crowded_run(current: str) -> object:
    """The run of :data:`_TINY_CROWDED_WATER` in a current ``current`` m/s along x (once a
    session for both tests)."""
    import shoal

    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "tiny.toml"
        path.write_text(_TINY_CROWDED_WATER % current)
        scenario = shoal.load_scenario(path)
        return shoal.simulate(scenario, shoal.plan(scenario))


@pytest.mark.parametrize("current", ["0.0", "0.0014"])
def test_a_school_of_41_in_a_tiny_water_touches_nothing(current):
    """Oracle: no contact over the whole run (the guard's invariant), for 41 fish in water
    4.4 m square around a rock, the reactive layer steering, in still water and in a current
    far below the lowest speed gear (there, before fish holding their places turned to face
    upstream, the leader crept sideways into a follower holding beside it: 9 um deep at
    122.7 s; :func:`shoal.sim.guard._upstream_turn`)."""
    assert not _tiny_crowded_run(current).collisions


@pytest.mark.parametrize(
    "current",
    [
        "0.0",
        pytest.param(
            "0.0014",
            marks=pytest.mark.xfail(
                strict=True,
                reason="a deadlock: the leader, back from its last target, is held inside "
                "its school (followers in their slots 50 mm from it on both sides, holding "
                "their places in the current) from 100 s until the run times out at 211 s",
            ),
        ),
    ],
)
def test_a_school_of_41_in_a_tiny_water_completes_its_mission(current):
    """Oracle: the run's status; in still water the tiny crowded water's mission completes."""
    assert _tiny_crowded_run(current).status == "completed"
