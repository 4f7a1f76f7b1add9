"""The express run (shoal.sim.express) is the run stage by stage, to the last bit.

Oracle: the same run taken stage by stage (``run(express=False)``): every array of the record,
the status, the contacts, the targets' times, the stall report and every stage's counts equal
exactly. Each case makes the express run hand a step back to the stages in its own way (a
target reached, followers rejoining, a stall, the record's end, progress to report)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import shoal
from conftest import EXAMPLES
from shoal.controllers.lpsi import create_lpsi_controller
from shoal.scenario import fish_model
from shoal.sim.express import express_plan
from shoal.sim.state import RECORD_FIELDS


class _Nothing:
    """A stage that does nothing: with it in the step, the run goes stage by stage."""

    name = "nothing"

    def __call__(self, step: shoal.Step) -> None:
        pass


CONTROLLERS = ["l-psi", "fuzzy"]


def _scenario(
    followers: int = 4, shape: str = "diamond", controller: str = "l-psi", **simulation
) -> shoal.Scenario:
    scenario = shoal.load_scenario(EXAMPLES / "paper_2013.toml")
    return dataclasses.replace(
        scenario,
        formation=dataclasses.replace(scenario.formation, shape=shape, followers=followers),
        controller=dataclasses.replace(scenario.controller, kind=controller),
        simulation=dataclasses.replace(scenario.simulation, **simulation),
    )


def _both(scenario, poses=None, progress=False):
    """The run of ``scenario`` taken express and stage by stage: (result, simulation,
    progress reports) of each."""
    tour = shoal.plan(scenario)
    runs = []
    for express in (True, False):
        simulation = shoal.Simulation(scenario, tour)
        if poses is not None:
            simulation.reset(poses)
        plan = express_plan(
            simulation.stages, simulation.setup, simulation._step, simulation._record
        )
        assert plan is not None  # the step is one the express run takes
        reports: list[float] = []
        result = simulation.run(reports.append if progress else None, express=express)
        runs.append((result, simulation, reports))
    return runs


def _assert_same(express, staged) -> None:
    (a, sim_a, reports_a), (b, sim_b, reports_b) = express, staged
    for name in RECORD_FIELDS:
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    assert (a.status, a.collisions, a.guarded, a.stall) == (
        b.status,
        b.collisions,
        b.guarded,
        b.stall,
    )
    np.testing.assert_array_equal(a.target_times, b.target_times)
    counts = {}
    for sim in (sim_a, sim_b):
        stages = {stage.name: stage for stage in sim.stages}
        counts[id(sim)] = (
            stages["barrier"].moved,
            stages["barrier"].stopped,
            getattr(stages.get("rejoin"), "rejoining", None),
            stages["watchdog"].best,
            stages["watchdog"].since,
        )
    assert counts[id(sim_a)] == counts[id(sim_b)]
    # the controller's memory (the fuzzy controller's last errors and slots) where it ended
    np.testing.assert_array_equal(sim_a._control.memory, sim_b._control.memory)
    assert reports_a == reports_b


@pytest.mark.parametrize("controller", CONTROLLERS)
def test_a_completed_run_is_the_same_both_ways(controller):
    runs = _both(_scenario(controller=controller))
    _assert_same(*runs)
    assert runs[0][0].status == "completed"
    assert np.all(np.isfinite(runs[0][0].target_times))  # every target a hand-back


@pytest.mark.parametrize("controller", CONTROLLERS)
def test_followers_rejoining_from_far_off_are_the_same_both_ways(controller):
    scenario = _scenario(followers=3, shape="column", controller=controller)
    tour = shoal.plan(scenario)
    start = shoal.Simulation(scenario, tour).state.poses.copy()
    start[1:, :2] = [[12.0, -1.0], [16.0, 1.0], [4.0, 8.0]]  # clear water, far from the slots
    runs = _both(scenario, poses=start)
    _assert_same(*runs)
    rejoin = next(stage for stage in runs[0][1].stages if stage.name == "rejoin")
    assert rejoin.rejoining > 0  # every step of it handed back


@pytest.mark.parametrize("controller", CONTROLLERS)
def test_a_stall_is_the_same_both_ways(controller):
    runs = _both(_scenario(controller=controller, stall_time=1.0))
    _assert_same(*runs)
    assert runs[0][0].status == "stalled"


@pytest.mark.parametrize("controller", CONTROLLERS)
def test_the_records_end_and_progress_reports_are_the_same_both_ways(controller):
    runs = _both(_scenario(controller=controller, max_time=20.0), progress=True)
    _assert_same(*runs)
    assert runs[0][0].status == "timeout" and len(runs[0][2]) > 5


@pytest.mark.parametrize("followers, rejoin", [(0, True), (2, False)])
def test_a_leader_alone_and_followers_that_never_rejoin_are_the_same_both_ways(followers, rejoin):
    runs = _both(_scenario(followers=followers, rejoin=rejoin), progress=True)
    _assert_same(*runs)
    assert runs[0][0].status == "completed"


@pytest.mark.parametrize("controller", CONTROLLERS)
def test_a_run_taken_on_after_some_steps_is_the_same_both_ways(controller):
    """``run()`` after ``step()``: the express loop starts where the stages left off (the
    fuzzy controller's memory with it)."""
    scenario = _scenario(followers=3, controller=controller)
    tour = shoal.plan(scenario)
    results = []
    for express in (True, False):
        simulation = shoal.Simulation(scenario, tour)
        for _ in range(25):
            simulation.step()
        results.append(simulation.run(express=express))
    for name in RECORD_FIELDS:
        np.testing.assert_array_equal(getattr(results[0], name), getattr(results[1], name))
    assert results[0].status == results[1].status == "completed"


def test_a_step_resumed_after_the_contact_checks_is_the_step_taken_whole():
    """The hand-back after the contact checks (a contact to describe, which the safety
    layers keep from happening here): their kernel's counts given to the stage, then the rest
    of the step through the stages, is the step."""
    scenario = _scenario()
    tour = shoal.plan(scenario)
    whole, resumed = shoal.Simulation(scenario, tour), shoal.Simulation(scenario, tour)
    for _ in range(30):
        whole.step()
        step = resumed._begin(resumed._k, None)
        counts = resumed._contacts._contacts(step)
        resumed._advance(resume=(0, counts))
    for name in RECORD_FIELDS:
        np.testing.assert_array_equal(
            getattr(whole.result(), name), getattr(resumed.result(), name), err_msg=name
        )


@pytest.mark.parametrize(
    "change",
    [
        {"controller": "a user's"},
        {"steering": "reactive"},
        {"safety": False},
        {"ease_off": 0.3},
        {"stage": True},
    ],
)
def test_any_other_step_goes_stage_by_stage(change):
    settings = {k: v for k, v in change.items() if k not in ("controller", "stage")}
    scenario = _scenario(**settings)
    controller = None
    if "controller" in change:  # (the l-psi law, but given: its commands are checked)
        controller = create_lpsi_controller(scenario.controller, fish_model(scenario))
    simulation = shoal.Simulation(scenario, shoal.plan(scenario), controller)
    if "stage" in change:
        simulation.add_stage(_Nothing())
    assert (
        express_plan(simulation.stages, simulation.setup, simulation._step, simulation._record)
        is None
    )


def test_by_default_only_a_long_run_is_taken_express(monkeypatch):
    """``run()`` takes the express loop for a run of EXPRESS_FROM fish-steps or more (its
    compiling pays off there): seen by which way its steps go."""
    from shoal.sim import loop

    scenario = _scenario(followers=2)
    tour = shoal.plan(scenario)
    taken = []
    monkeypatch.setattr(
        loop.Simulation, "_express", lambda self, plan: taken.append(plan) or self._advance()
    )
    simulation = shoal.Simulation(scenario, tour)
    size = simulation.setup.n_steps * simulation.setup.n_fish
    monkeypatch.setattr(loop, "EXPRESS_FROM", size + 1)
    simulation.run()
    assert not taken
    monkeypatch.setattr(loop, "EXPRESS_FROM", size)
    simulation.reset()
    simulation.run()
    assert taken
    with pytest.raises(shoal.ShoalError, match="run: express: expected True, False or None"):
        simulation.run(express="yes")
