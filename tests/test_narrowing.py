"""A wide school narrowing ahead of cluttered water (shoal.sim.slots.narrowing): its slots are
the shape's in open water, all clear of everything through a gap narrower than the shape, and
they move no faster than the narrowing's bound allows."""

from __future__ import annotations

import numpy as np
import pytest

import shoal
from shoal import Polygon
from shoal.planning import Plan, plan_from_waypoints
from shoal.scenario import (
    FormationSettings,
    Mission,
    Scenario,
    SimulationSettings,
    World,
    fish_model,
)
from shoal.sim.slots import NARROWING_SPEED, _slot_ways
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
        clear.append(all(point_gap(x, y, world)[0] >= keep - 1e-9 for x, y in state.slots))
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
    _slot_ways(slot, previous, False, layout, way)
    np.testing.assert_allclose(way, [np.pi / 4, 0.0, 0.0, 0.0], rtol=0, atol=1e-15)
    np.testing.assert_array_equal(previous, slot)  # kept for the next step
    way[:] = 1.0
    _slot_ways(slot + [[0.0, 0.5 * step]] * 4, previous, True, layout, way)  # the first step
    np.testing.assert_array_equal(way, 1.0)
