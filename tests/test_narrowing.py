"""A wide school narrowing ahead of cluttered water (shoal.sim.slots.narrowing): its slots are
the shape's in open water, all clear of everything through a gap narrower than the shape, and
they move no faster than the narrowing's bound allows."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import shoal
from shoal import Polygon
from shoal.compiling import call_compiled
from shoal.planning import Plan, plan_from_waypoints
from shoal.scenario import (
    FormationSettings,
    Mission,
    Scenario,
    SimulationSettings,
    World,
    fish_model,
)
from shoal.sim.slots import NARROWING_SPEED, _slot_ways, _still_waiting
from shoal.sim.world import point_gap

GAP = (29.0, 31.0, 9.0, 11.0)  # x0, x1, y0, y1: a 2 m gap in a wall across the water at x 29-31


def _school(shape: str, followers: int, walls: bool, narrowing: bool = True) -> Scenario:
    x0, x1, y0, y1 = GAP
    obstacles = (
        (Polygon(((x0, 0.0), (x1, 0.0), (x1, y0), (x0, y0))),
         Polygon(((x0, y1), (x1, y1), (x1, 20.0), (x0, 20.0))))
        if walls else ()
    )  # fmt: skip
    return Scenario(
        world=World(bounds=(0.0, 0.0, 60.0, 20.0), obstacles=obstacles),
        mission=Mission(start=(6.0, 10.0), targets=((54.0, 10.0),)),
        formation=FormationSettings(shape=shape, followers=followers),
        simulation=SimulationSettings(narrowing=narrowing),
    )


def _line_tour() -> Plan:
    return plan_from_waypoints(
        _school("line", 4, walls=False), np.array([[6.0, 10.0], [54.0, 10.0]])
    )


def _run(scenario: Scenario) -> tuple[shoal.Simulation, list[float], list[bool]]:
    """The run, the school's narrowing at every step, and whether every slot was clear."""
    tour = plan_from_waypoints(scenario, np.array([[6.0, 10.0], [54.0, 10.0]]))
    sim = shoal.Simulation(scenario, tour)
    keep, world = sim.setup.keep, sim.setup.world
    narrowed, clear = [], []
    while not sim.done:
        state = sim.step()
        narrowed.append(state.narrowing)
        clear.append(
            all(call_compiled(point_gap, x, y, world)[0] >= keep - 1e-9 for x, y in state.slots)
        )
    return sim, narrowed, clear


def test_in_open_water_the_school_keeps_its_shape():
    sim, narrowed, _ = _run(_school("line", 4, walls=False))
    assert sim.status == "completed"
    assert set(narrowed) == {1.0}


def test_a_line_narrows_before_a_gap_too_narrow_for_it_and_widens_after():
    scenario = _school("line", 4, walls=True)
    sim, narrowed, clear = _run(scenario)
    result = sim.result()
    assert result.status == "completed" and not result.collisions
    leader_x = result.poses[: len(narrowed), 0, 0]  # where the leader was at each step
    at_gap = (leader_x > GAP[0]) & (leader_x < GAP[1])  # the leader in the gap
    narrowed = np.array(narrowed)
    assert narrowed[at_gap].max() <= 0.5  # narrowed to pass (half-way is enough here)
    assert narrowed[-1] == 1.0  # and its shape again in the open water beyond
    assert all(clear)  # every slot clear of everything at every step
    # no faster than the bound: each slot moves at most NARROWING_SPEED of the spare speed (top
    # less cruise) more than the school
    layout = next(stage for stage in sim.stages if stage.name == "slots").layout
    assert np.max(np.abs(np.diff(narrowed))) <= layout.narrowing_step + 1e-12
    fish = fish_model(scenario)
    cruise = fish.speed_gears[scenario.simulation.leader_gear]
    far = np.max(np.hypot(layout.behind - layout.single_file, layout.beside))
    slot_speed = far * layout.narrowing_step / scenario.simulation.dt
    assert slot_speed == pytest.approx(NARROWING_SPEED * (fish.max_speed - cruise))
    # it started narrowing while the gap was still about as far ahead as it swims meanwhile
    first = int(np.argmax(narrowed < 1.0))
    ahead = GAP[0] - leader_x[first]
    assert ahead == pytest.approx(layout.look_ahead, abs=0.35 * layout.look_ahead)


def test_narrowing_can_be_switched_off_and_a_column_never_narrows():
    _, narrowed, _ = _run(_school("line", 4, walls=True, narrowing=False))
    assert set(narrowed) == {1.0}
    sim, narrowed, _ = _run(_school("column", 4, walls=True))
    assert sim.status == "completed" and set(narrowed) == {1.0}


@pytest.mark.parametrize("shape", ["wedge", "diamond"])
def test_other_wide_shapes_pass_the_gap_with_every_slot_clear(shape):
    sim, narrowed, clear = _run(_school(shape, 6, walls=True))
    assert sim.status == "completed" and not sim.result().collisions
    assert min(narrowed) < 1.0 and narrowed[-1] == 1.0 and all(clear)
    layout = next(stage for stage in sim.stages if stage.name == "slots").layout
    assert np.max(np.abs(np.diff(narrowed))) <= layout.narrowing_step + 1e-12


@pytest.mark.parametrize(("shape", "followers"), [("line", 9), ("wedge", 9), ("diamond", 4)])
def test_the_rigid_frame_turns_no_faster_than_its_farthest_slot_can_swing(shape, followers):
    # round a corner the farthest slot swings at the cruise speed plus reach x turn rate: at most
    # the top speed (a floor of 0.05 rad/s once asked 0.31 m/s of a 10-fish line, top 0.3)
    scenario = Scenario(
        world=World(bounds=(-60.0, -60.0, 60.0, 60.0)),
        mission=Mission(start=(0.0, 0.0), targets=((20.0, 20.0),)),
        formation=FormationSettings(shape=shape, followers=followers),
    )
    tour = plan_from_waypoints(scenario, np.array([[0.0, 0.0], [20.0, 0.0], [20.0, 20.0]]))
    sim = shoal.Simulation(scenario, tour)
    slots = next(stage for stage in sim.stages if stage.name == "slots")
    layout, fish = slots.layout, fish_model(scenario)
    cruise = fish.speed_gears[scenario.simulation.leader_gear]
    assert cruise + layout.reach * layout.frame_turn / layout.dt <= fish.max_speed + 1e-12
    frames = []
    while not sim.done:
        sim.step()
        frames.append(float(slots.memory.frame[0]))
    turns = np.abs(np.diff(frames))
    assert turns.max() <= layout.frame_turn + 1e-12
    assert np.sum(turns) == pytest.approx(np.pi / 2, abs=0.01)  # and it did turn the corner
    assert sim.status == "completed"


def test_a_rigid_slot_moves_the_way_it_moved_unless_it_stood_or_jumped():
    # the frame faces east; slot 0 slid north-east (a turning frame), slot 1 hardly moved, slot 2
    # jumped (a squeeze), slot 3 moved at the frame's heading
    sim = shoal.Simulation(_school("line", 4, walls=False), _line_tour())
    layout = next(stage for stage in sim.stages if stage.name == "slots").layout
    step = layout.max_speed * layout.dt
    previous = np.zeros((4, 2))
    slot = np.array([[0.5 * step, 0.5 * step], [0.01 * step, 0.0], [3.0 * step, 0.0], [step, 0.0]])
    way = np.zeros(4)
    _slot_ways(slot, previous, False, False, layout, way)
    np.testing.assert_allclose(way, [np.pi / 4, 0.0, 0.0, 0.0], rtol=0, atol=1e-15)
    np.testing.assert_array_equal(previous, slot)  # kept for the next step
    way[:] = 1.0
    _slot_ways(slot + [[0.0, 0.5 * step]] * 4, previous, True, False, layout, way)  # the first
    np.testing.assert_array_equal(way, 1.0)
    # in single file the slots keep the trail's heading, and their places are kept
    _slot_ways(slot + [[0.0, 0.5 * step]] * 4, previous, False, True, layout, way)
    np.testing.assert_array_equal(way, 1.0)
    np.testing.assert_array_equal(previous, slot + [[0.0, 0.5 * step]] * 4)


def test_a_parked_follower_waits_until_its_slot_comes_by_in_reach():
    # follower 0 waits at (20, 12); its slot runs east along y = 10: it waits while the slot
    # comes nearer and joins the step after the nearest, when the slot moves away again
    sim = shoal.Simulation(_school("line", 4, walls=True), _line_tour())
    slots = next(stage for stage in sim.stages if stage.name == "slots")
    layout = slots.layout._replace(parking=np.array([[20.0, 12.0]] * 4))
    world = sim.setup.world
    waiting = np.full(4, np.inf)
    answers = [
        call_compiled(_still_waiting, world, layout, 0, 0.0, x, 10.0, waiting)
        for x in np.arange(16, 24.1, 0.5)
    ]
    nearest = int(np.argmin(np.abs(np.arange(16, 24.1, 0.5) - 20.0)))
    assert answers == [True] * (nearest + 1) + [False] * (len(answers) - nearest - 1)
    assert waiting[0] == -1.0  # joined, for good
    # a slot within the formation's spacing is joined at once
    assert not call_compiled(
        _still_waiting, world, layout, 1, 0.0, 20.0, 12.0 - 0.9 * layout.spacing, waiting
    )
    # a slot behind the wall of the gap (x 29-31) has not come by, however near
    layout = layout._replace(parking=np.array([[28.5, 5.0]] * 4))
    assert call_compiled(_still_waiting, world, layout, 2, 0.0, 31.5, 5.0, waiting)
    assert waiting[2] == np.inf  # and nothing about it was kept
    # ... until the slot has got further along the trail than the parking place is from the
    # start (and a spacing): then it joins, whatever it sees
    layout.waits_until[:] = 3.0
    assert call_compiled(_still_waiting, world, layout, 2, 3.0, 31.5, 5.0, waiting)
    assert not call_compiled(_still_waiting, world, layout, 2, 3.01, 31.5, 5.0, waiting)
    assert waiting[2] == -1.0
    # a slot in view coming nearer is waited for on the path, and swum to at once in the
    # line-up behind the start
    fresh = np.full(4, np.inf)
    assert (
        call_compiled(_still_waiting, world, layout, 3, 0.5, 26.0, 5.0, fresh) and fresh[3] == 2.5
    )
    assert not call_compiled(_still_waiting, world, layout, 3, -0.5, 26.0, 5.0, np.full(4, np.inf))


def test_segment_clear_agrees_with_the_exact_distance_to_the_obstacles():
    import shapely

    from shoal.sim.lineup import _obstacle_shapes
    from shoal.sim.world import ObstacleArrays, segment_clear
    from shoal.studies.generate import generate

    scenario = generate("polygons", 3)
    world = ObstacleArrays.build(scenario.world.bounds, scenario.world.obstacles)
    shapes = _obstacle_shapes(world)
    keep = 0.15
    rng = np.random.default_rng(5)
    ends = rng.uniform(1.0, 19.0, (400, 2, 2))
    exact = shapely.distance(shapely.linestrings(ends), shapes)
    walls = np.minimum(world.gaps(ends[:, 0])[0], world.gaps(ends[:, 1])[0])
    inside = shapely.contains_xy(shapes, ends[:, 0, 0], ends[:, 0, 1])
    least = np.where(inside, -1.0, np.minimum(exact, walls))  # the water less keep is convex
    clear = np.array([segment_clear(*a, *b, keep, world) for a, b in ends])
    sure = np.abs(least - keep) > keep / 16  # the walk may miss a pass closer by less
    assert sure.sum() > 300 and 50 < clear.sum() < 350
    np.testing.assert_array_equal(clear[sure], least[sure] >= keep)


@pytest.mark.parametrize("shape", ["line", "wedge"])
def test_a_school_starts_as_narrowed_as_its_first_look_makes_for(shape):
    # a 10-fish school starting in a bay: it starts at the narrowing its first look ahead
    # chooses (not at its whole shape, narrowing from there at the slots' speed), and every
    # follower starts at its slot or waits at a parking place in clear water
    from shoal.studies.generate import generate

    scenario = generate("spur", 4, targets=1)
    scenario = dataclasses.replace(scenario, formation=FormationSettings(shape=shape, followers=9))
    sim = shoal.Simulation(scenario, shoal.plan(scenario))
    slots = next(stage for stage in sim.stages if stage.name == "slots")
    assert slots.start_narrowing < 1.0  # the bay is too narrow for the shape
    state = sim.step()
    assert slots.memory.wanted[0] == slots.start_narrowing  # the first look agrees
    assert state.narrowing == slots.start_narrowing
    keep, world = sim.setup.keep, sim.setup.world
    assert all(call_compiled(point_gap, x, y, world)[0] >= keep for x, y in slots.parking_places)
