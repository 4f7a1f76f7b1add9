"""The steppable engine (shoal.sim): stepping is running, commands are obeyed, stages plug in."""

from __future__ import annotations

import dataclasses
import re

import numpy as np
import pytest

import shoal
from conftest import EXAMPLES, REPO
from shoal.compiling import call_compiled
from shoal.controllers import Command
from shoal.errors import ScenarioError
from shoal.fish import pku_fish, step
from shoal.metrics import formation_errors, slot_errors
from shoal.scenario import FishSettings, FormationSettings, Mission, Scenario, World, fish_model
from shoal.sim.state import RECORD_FIELDS


def _assert_same_run(a: shoal.SimulationResult, b: shoal.SimulationResult) -> None:
    for name in RECORD_FIELDS:
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    assert (a.status, a.collisions, a.guarded) == (b.status, b.collisions, b.guarded)


def _paper(kind: str, followers: int = 2, shape: str = "wedge") -> tuple[Scenario, shoal.Plan]:
    scenario = shoal.load_scenario(EXAMPLES / "paper_2013.toml")
    scenario = dataclasses.replace(
        scenario,
        formation=dataclasses.replace(scenario.formation, shape=shape, followers=followers),
        controller=dataclasses.replace(scenario.controller, kind=kind),
    )
    return scenario, shoal.plan(scenario)


@pytest.mark.parametrize("kind", ["fuzzy", "l-psi"])
def test_stepping_to_the_end_is_running_and_reset_runs_it_again(kind):
    scenario, tour = _paper(kind)
    whole = shoal.simulate(scenario, tour)
    simulation = shoal.Simulation(scenario, tour)
    steps = 0
    while not simulation.done:
        state = simulation.step()
        steps += 1
        assert state.step == steps or simulation.done
    assert simulation.status == whole.status == "completed"
    _assert_same_run(simulation.result(), whole)
    # the same object, reset, runs the same run again
    simulation.reset()
    assert simulation.state.step == 0 and simulation.state.status == "running"
    _assert_same_run(simulation.run(), whole)


class _CalledOnly:
    """A controller that the engine can only call (no ``prepare``): the one it wraps."""

    def __init__(self, inner):
        self.inner = inner
        self.current_feedforward = getattr(inner, "current_feedforward", False)

    def initial_memory(self, followers):
        return self.inner.initial_memory(followers)

    def __call__(self, observation, memory, dt):
        return self.inner(observation, memory, dt)


@pytest.mark.parametrize("kind", ["fuzzy", "l-psi"])
def test_a_controller_that_is_only_called_runs_the_run_its_prepared_self_runs(kind):
    scenario, tour = _paper(kind, followers=3)
    prepared = shoal.Simulation(scenario, tour)
    control = next(stage for stage in prepared.stages if stage.name == "controller")
    assert hasattr(control.controller, "prepare")
    called = shoal.Simulation(scenario, tour, controller=_CalledOnly(control.controller))
    _assert_same_run(called.run(), prepared.run())  # gears chosen by the fuzzy one, both ways


def test_state_is_read_only_and_says_where_the_school_is():
    scenario, tour = _paper("l-psi")
    simulation = shoal.Simulation(scenario, tour)
    for _ in range(50):
        state = simulation.step()
    record = simulation.result()  # the run so far, up to and with this state
    np.testing.assert_array_equal(record.poses[-1], state.poses)
    assert len(record.times) == 51
    assert state.time == pytest.approx(50 * scenario.simulation.dt)
    with pytest.raises(ValueError):
        state.poses[0, 0] = 1.0
    for _ in range(30):  # the errors are worked out when first read: later, the same
        simulation.step()
    # the slot error is the headline's: from each follower's controlled point to its slot,
    # here directly, there from Desai's (l, psi) by the law of cosines
    assert state.slot_errors.shape == (2,)
    np.testing.assert_allclose(state.slot_errors, slot_errors(record)[-1], rtol=0, atol=1e-12)
    distance_errors, bearing_errors = formation_errors(record)
    np.testing.assert_allclose(state.distance_errors, distance_errors[-1], rtol=0, atol=1e-12)
    np.testing.assert_allclose(state.bearing_errors, bearing_errors[-1], rtol=0, atol=1e-12)
    assert np.all(np.abs(state.bearing_errors) <= np.pi)
    with pytest.raises(ValueError):
        state.slot_errors[0] = 1.0


def test_a_result_is_read_only_and_outlives_the_next_run():
    scenario, tour = _paper("l-psi")
    simulation = shoal.Simulation(scenario, tour)
    for _ in range(30):
        simulation.step()
    partial = simulation.result()  # a copy: the run goes on
    first = simulation.run()  # the ended run's record, handed over
    np.testing.assert_array_equal(first.poses[:31], partial.poses)
    kept = first.poses.copy()
    for array in (partial.poses, first.poses, first.speed_gears, first.desired_bearing):
        with pytest.raises(ValueError):
            array[0] = 0
    simulation.reset(first.poses[0] + [[0.0, 0.0, 0.0], [0.3, 0.0, 0.2], [0.0, 0.3, 0.0]])
    second = simulation.run()  # a new record: the first result is untouched
    assert not np.array_equal(second.poses[:50], kept[:50])
    np.testing.assert_array_equal(first.poses, kept)


@pytest.mark.parametrize(
    ("move", "message"),
    [
        (
            lambda p: p.__setitem__((1, 0), -6.0),
            r"^reset: fish 1 at \(-6, .*\) is outside the water",
        ),
        (
            lambda p: p.__setitem__((2, slice(0, 2)), (4.0, 1.6)),
            r"^reset: fish 2 .* the obstacle 0 ",
        ),
        (
            lambda p: p.__setitem__((1, slice(0, 2)), (15.2, 7.2)),
            r"^reset: fish 1 .* the obstacle 2 ",
        ),
        (lambda p: p.__setitem__((0, 0), -4.99), r"^reset: fish 0 .* touching the wall "),
        (
            lambda p: p.__setitem__((2, slice(0, 2)), p[1, :2] + 0.1),
            r"^reset: fish 1 and fish 2 touch",
        ),
        (
            lambda p: p.__setitem__((1, 1), np.nan),
            r"^reset: poses\[1\] = \(.*nan.*\): x and y must",
        ),
        (lambda p: p.__setitem__((2, 2), 2e6), r"^reset: poses\[2\] = .* heading within \+-1e\+06"),
    ],
)
def test_a_start_where_a_fish_touches_anything_is_refused_and_changes_nothing(move, message):
    # (the paper's water: x from -5 to 20 dm, y from -2 to 10; circle 0 at (4, 1.6), radius 1;
    # polygon 2 has its edge from (15.2, 6.6) to (15.6, 8.0); a fish is a disc of radius 0.25 dm)
    scenario, tour = _paper("l-psi")
    simulation = shoal.Simulation(scenario, tour)
    for _ in range(20):
        simulation.step()
    poses = simulation.state.poses.copy()
    poses[:, :2] = [[0.0, 5.0], [2.0, 5.0], [4.0, 5.0]]  # clear of everything
    simulation.reset(poses)  # accepted as it is
    np.testing.assert_array_equal(simulation.state.poses, poses)
    for _ in range(20):
        simulation.step()
    before = simulation.state
    move(poses)
    with pytest.raises(shoal.ShoalError, match=message):
        simulation.reset(poses)
    after = simulation.state
    assert after.step == before.step == 20
    np.testing.assert_array_equal(after.poses, before.poses)
    np.testing.assert_array_equal(simulation.result().poses, simulation.run().poses[:21])


def _lone_fish(safety: bool, drive: str = "gears") -> tuple[Scenario, shoal.Plan]:
    scenario = Scenario(
        world=World(bounds=(-50.0, -50.0, 50.0, 50.0)),
        mission=Mission(start=(0.0, 0.0), targets=((30.0, 0.0),)),
        formation=FormationSettings(followers=1),
        fish=FishSettings(drive=drive),  # type: ignore[arg-type]
    )
    scenario = dataclasses.replace(
        scenario, simulation=dataclasses.replace(scenario.simulation, safety=safety)
    )
    return scenario, shoal.plan(scenario)


class _Scripted:
    """A controller of the user's whose command for m followers is ``make(m)``; with
    ``prepared``, one prepared for the run that writes ``make(m)`` into the step's rows."""

    def __init__(self, make, prepared: bool = False) -> None:
        self.make, self.chooses_gears = make, prepared
        if prepared:
            self.prepare = self._prepare

    def initial_memory(self, m):
        return None

    def __call__(self, observation, memory, dt):
        return self.make(len(observation.pose)), memory

    def _prepare(self, observation, rows):
        def step(memory, dt):
            command = self.make(len(observation.pose))
            rows.speed[:], rows.turn_rate[:] = command.speed, command.turn_rate
            rows.speed_gear[:], rows.direction_gear[:] = command.speed_gear, command.direction_gear
            return memory

        return step


def _full(m, v=0.1, w=0.0, gears=(8, 0)):
    return Command(np.full(m, v), np.full(m, w), np.full(m, gears[0]), np.full(m, gears[1]))


@pytest.mark.parametrize(
    ("make", "prepared", "message"),
    [
        (lambda m: _full(m, v=np.nan), False, r"^controller: speed of follower 1 \(row 0\) is nan"),
        (
            lambda m: _full(m, w=np.inf),
            True,
            r"^controller: turn_rate of follower 1 .* inf: it must",
        ),
        (lambda m: _full(m, gears=(16, 0)), False, r"^controller: speed_gear .* 16.0: .* 0..15$"),
        (
            lambda m: _full(m, gears=(3, -8)),
            True,
            r"^controller: direction_gear .* -8.0: .* -7..7$",
        ),
        (lambda m: Command(np.ones(m + 1), np.zeros(m + 1)), False, r"expected 2 values, one per"),
        (lambda m: Command(np.ones(m), np.zeros(m), np.full(m, 2.5), np.zeros(m)), False, r"2.5"),
        (
            lambda m: (np.ones(m), np.zeros(m)),
            False,
            r"^controller: expected a Command, got tuple$",
        ),
        (
            lambda m: Command(np.array(["a"] * m), np.zeros(m)),
            False,
            r"^controller: speed: expected",
        ),
    ],
)
def test_a_controllers_command_the_step_cannot_carry_out_is_refused(make, prepared, message):
    # (the stages index the gear tables by a controller's gears: 99 would read past them)
    scenario, tour = _paper("l-psi")
    simulation = shoal.Simulation(scenario, tour, controller=_Scripted(make, prepared))
    with pytest.raises(shoal.ShoalError, match=message):
        simulation.step()
    assert simulation.state.step == 0
    good = shoal.Simulation(scenario, tour, controller=_Scripted(_full, prepared))
    for _ in range(5):  # the same controller with a command it can carry out
        state = good.step()
    np.testing.assert_array_equal(state.speed_gears[1:], 8)


def test_a_controller_that_returns_no_pair_is_refused():
    scenario, tour = _paper("l-psi")

    class Lone(_Scripted):
        def __call__(self, observation, memory, dt):
            return _full(len(observation.pose))  # forgot the memory

    with pytest.raises(shoal.ShoalError, match=r"^controller: expected \(Command, memory\)"):
        shoal.Simulation(scenario, tour, controller=Lone(_full)).step()


@pytest.mark.parametrize("drive", ["gears", "continuous"])
def test_given_commands_are_obeyed_exactly(drive):
    """With the safety stages off, a fish told (gears) or (v, w) moves exactly as the fish
    model says for that command (the closed-form lag and unicycle step of shoal.fish.step)."""
    scenario, tour = _lone_fish(safety=False, drive=drive)
    fish = fish_model(scenario)
    simulation = shoal.Simulation(scenario, tour)
    given = (15, -7) if drive == "gears" else (0.2, 0.3)
    v, w = (fish.speed_gears[15], fish.turn_gears[0]) if drive == "gears" else given
    before = simulation.state
    for _ in range(30):
        after = simulation.step({1: given})
        expected_pose, expected_speed, expected_turn = step(
            np.array(before.poses[1:2]),
            np.array(before.speeds[1:2]),
            np.array(before.turn_rates[1:2]),
            np.array([v]),
            np.array([w]),
            fish,
            scenario.simulation.dt,
        )
        np.testing.assert_array_equal(after.poses[1:2], expected_pose)
        np.testing.assert_array_equal(after.speeds[1:2], expected_speed)
        np.testing.assert_array_equal(after.turn_rates[1:2], expected_turn)
        before = after
    if drive == "gears":
        assert (after.speed_gears[1], after.direction_gears[1]) == given
    assert after.speeds[1] > 0.5 * v  # it did swim: the lag has mostly caught up


def test_a_safe_given_command_passes_the_safety_stages_unchanged():
    scenario, tour = _lone_fish(safety=True)
    simulation = shoal.Simulation(scenario, tour)
    state = simulation.step({0: (8, 0)})  # the leader, slowly straight on, open water ahead
    assert (state.speed_gears[0], state.direction_gears[0]) == (8, 0)


@pytest.mark.parametrize(
    "commands, message",
    [
        ({5: (1, 0)}, "fish 5 is not one of 0..1"),
        ({1: (16, 0)}, "commands[1]: a gear-driven fish takes"),
        ({1: (1.5, 0)}, "commands[1]: a gear-driven fish takes"),
        ({1: (float("nan"), 0)}, "is not finite"),
        ({1: "fast"}, "expected two numbers"),
        ([1, 2], "expected a dict"),
    ],
)
def test_bad_commands_are_one_line_errors_that_change_nothing(commands, message):
    scenario, tour = _lone_fish(safety=True)
    simulation = shoal.Simulation(scenario, tour)
    with pytest.raises(shoal.ScenarioError, match=re.escape(message)) as error:
        simulation.step(commands)
    assert "\n" not in str(error.value)
    assert simulation.state.step == 0  # nothing was stepped


class _Drift:
    """A test stage: a current of ``u`` per second along x carries every fish after it swims."""

    name = "drift"

    def __init__(self, u: float) -> None:
        self.u, self.calls = u, 0

    def __call__(self, step: shoal.Step) -> None:
        self.calls += 1
        step.next.pose[:, 0] += self.u * step.setup.dt


def test_a_custom_stage_is_called_every_step_and_acts_on_the_school():
    scenario, tour = _lone_fish(safety=False)
    simulation = shoal.Simulation(scenario, tour)
    drift = _Drift(0.05)
    simulation.add_stage(drift, after="fish")
    start = simulation.state.poses.copy()
    for k in range(1, 41):  # both fish told to stay (gears 0): only the current moves them
        state = simulation.step({0: (0, 0), 1: (0, 0)})
        assert drift.calls == k
        np.testing.assert_allclose(state.poses[:, 0], start[:, 0] + 0.05 * 0.1 * k, atol=1e-12)
        np.testing.assert_array_equal(state.poses[:, 1:], start[:, 1:])
    # and through a whole run: once per step that moved the school
    simulation.reset()
    drift.calls = 0
    result = simulation.run()
    assert drift.calls == len(result.times) - 1
    with pytest.raises(shoal.ShoalError, match="no stage 'current'"):
        simulation.add_stage(_Drift(0.1), after="current")
    stages = list(simulation.stages)
    with pytest.raises(shoal.ShoalError, match=r"^add_stage: the step has a stage named 'drift'"):
        simulation.add_stage(_Drift(0.1), after="contacts")
    assert simulation.stages == stages


class _Watch:
    """A test stage: which arrays the step gives, and copies of what they hold."""

    name = "watch"

    def __init__(self) -> None:
        self.arrays: set[tuple[int, ...]] = set()
        self.now: list[np.ndarray] = []
        self.next: list[np.ndarray] = []
        self.gears: list[np.ndarray] = []
        self.references: list[np.ndarray] = []

    def __call__(self, step: shoal.Step) -> None:
        self.arrays.add(tuple(map(id, (step.now.pose, step.next.pose, step.commands.speed_gear))))
        self.now.append(step.now.pose.copy())
        self.next.append(step.next.pose.copy())
        self.gears.append(step.commands.speed_gear.copy())
        self.references.append(step.slots.reference.copy())


def test_the_step_is_the_runs_working_arrays_and_the_record_keeps_every_step():
    scenario, tour = _lone_fish(safety=True)
    simulation = shoal.Simulation(scenario, tour)
    watch = _Watch()
    simulation.add_stage(watch, after="fish")  # sees each step's next, once the fish swam
    result = simulation.run()
    # the last step ends at the leader's stage (back at the end): the watch sees the others
    steps = len(result.times) - 1
    assert result.status == "completed" and len(watch.now) == steps > 100
    assert len(watch.arrays) == 1  # the same arrays at every step of a run
    np.testing.assert_array_equal(np.array(watch.now), result.poses[:steps])
    np.testing.assert_array_equal(np.array(watch.next), result.poses[1:])
    np.testing.assert_array_equal(np.array(watch.gears), result.speed_gears[1:])
    np.testing.assert_array_equal(np.array(watch.references), result.reference_poses[:steps])
    simulation.reset()  # a new run: new arrays, and the last run's result untouched
    poses = result.poses.copy()
    simulation.step()
    assert len(watch.arrays) == 2
    np.testing.assert_array_equal(result.poses, poses)


def test_the_record_is_never_written_past_its_end():
    scenario, tour = _lone_fish(safety=True)
    scenario = dataclasses.replace(
        scenario, simulation=dataclasses.replace(scenario.simulation, max_time=1.0)
    )
    simulation = shoal.Simulation(scenario, tour)
    result = simulation.run()
    assert result.status == "timeout" and len(result.times) == simulation.setup.n_steps
    # past the last step (which step() refuses): an error, not compiled writes past the end
    with pytest.raises(shoal.ShoalError, match="past the run's last"):
        simulation._advance()


def test_stepping_an_ended_run_is_an_error():
    scenario, tour = _lone_fish(safety=True)
    simulation = shoal.Simulation(scenario, tour)
    simulation.run()
    with pytest.raises(shoal.ShoalError, match="the run has ended"):
        simulation.step()


def test_the_front_door_names_an_argument_of_the_wrong_kind():
    """Arguments swapped or missing: a one-line error naming the argument and both types,
    before any work (not an AttributeError from deep inside)."""
    scenario, tour = _lone_fish(safety=False)
    result = shoal.simulate(scenario, tour)
    calls = [
        (lambda: shoal.simulate(tour, scenario), "^scenario: expected a Scenario, got Plan$"),
        (lambda: shoal.Simulation(scenario, None), "^plan: expected a Plan, got NoneType$"),
        (lambda: shoal.plan("open_water.toml"), "^scenario: expected a Scenario, got str$"),
        (
            lambda: shoal.evaluate(scenario, result),
            "^evaluate: result: expected a SimulationResult, got Scenario$",
        ),
        (
            lambda: shoal.evaluate(result, tour),
            "^evaluate: scenario: expected a Scenario, got Plan$",
        ),
        (lambda: shoal.plan(scenario, rng="x"), "^plan: rng: expected a seed >= 0 or a Generator"),
        (lambda: shoal.plan(scenario, rng=-1), "^plan: rng: expected a seed >= 0 .*, got -1$"),
        (lambda: shoal.load_scenario(None), "^load_scenario: path: expected a path, got NoneType$"),
        (lambda: shoal.load_run(5), "^load_run: directory: expected a path, got int$"),
        (lambda: scenario.with_changes("x"), "^with_changes: changes: expected a mapping"),
        (lambda: shoal.scenario_to_dict(tour), "^scenario_to_dict: scenario: expected a Scenario"),
        (lambda: shoal.Simulation(scenario, tour, controller=5), "^controller: expected a Contr"),
        (lambda: shoal.Simulation(scenario, tour).run(progress=5), "^run: progress: expected a f"),
        (lambda: shoal.Simulation(scenario, tour).add_stage(5), "^add_stage: expected a stage"),
    ]
    for call, message in calls:
        with pytest.raises(shoal.ArgumentError, match=message) as caught:
            call()
        assert isinstance(caught.value, TypeError) and isinstance(caught.value, shoal.ShoalError)
    with pytest.raises(shoal.ShoalError, match=r"^reset: poses must be 2 rows of numbers"):
        shoal.Simulation(scenario, tour).reset("abc")


def test_readme_python_api_example_runs():
    readme = (REPO / "README.md").read_text()
    section = readme.split("## Python API", 1)[1]
    code = section.split("```python", 1)[1].split("```", 1)[0]
    namespace: dict[str, object] = {}
    exec(compile(code, "README.md", "exec"), namespace)
    metrics = namespace["metrics"]
    assert isinstance(metrics, shoal.Metrics) and metrics.status == "completed"


def test_fish_model_is_the_preset_for_this_test_module():
    # the lone-fish tests above rely on the default PKU fish: top gear 0.3 m/s, full rudder
    fish = pku_fish(1.0)
    assert fish.speed_gears[15] == pytest.approx(0.3) and fish.turn_gears[0] == pytest.approx(0.75)


def test_a_wide_formation_in_narrow_water_starts_in_clear_water() -> None:
    """A line whose spacing puts its slots outside the walls at the start (issue 15): the
    followers wait in clear water instead, and the run touches nothing."""
    scenario = Scenario(
        world=World(bounds=(0.0, 0.0, 20.0, 10.0)),
        mission=Mission(start=(2.0, 5.0), targets=((18.0, 5.0),)),
        formation=FormationSettings(shape="line", followers=4, spacing=5.0),
    )
    simulation = shoal.Simulation(scenario, shoal.plan(scenario))
    start = simulation.state.poses
    gaps = simulation.setup.world.gaps(start[:, :2])[0]
    assert np.all(gaps >= fish_model(scenario).radius)  # every fish in the water, clear
    result = simulation.run()
    assert result.status == "completed" and not result.collisions


def test_a_school_with_no_room_at_the_start_is_refused_before_any_step(tmp_path) -> None:
    scenario = Scenario(
        world=World(bounds=(0.0, 0.0, 3.0, 3.0)),
        mission=Mission(start=(1.5, 1.5), targets=((2.5, 2.5),)),
        formation=FormationSettings(shape="line", followers=200),
        source="cramped.toml",
    )
    with pytest.raises(ScenarioError, match=r"^cramped\.toml: formation: follower \d+ has no "):
        shoal.Simulation(scenario, shoal.plan(scenario))


# --- liveness: the trail's projection and the watchdog -----------------------------------------


def test_a_held_leader_stalls_the_run_naming_the_fish_nearest_its_aim():
    scenario, tour = _lone_fish(safety=True)
    scenario = scenario.with_changes({"simulation.stall_time": 5.0, "formation.followers": 3})
    tour = shoal.plan(scenario)
    simulation = shoal.Simulation(scenario, tour)
    while not simulation.done:
        state = simulation.step({0: (0, 0)})  # the leader told to stay where it is
    result = simulation.result()
    assert result.status == "stalled" and state.status == "stalled"
    stall = result.stall
    assert stall.since == 0.0 and stall.time == pytest.approx(5.0, abs=0.11)
    assert stall.leader == pytest.approx(tuple(result.poses[-1, 0, :2]), abs=0.05)
    # the aim: one lookahead (a body length by default) along the path from where it stands
    lookahead = fish_model(scenario).length
    start, target = np.array(tour.waypoints[0]), np.array(tour.waypoints[1])
    aim = start + lookahead * (target - start) / np.linalg.norm(target - start)
    followers = result.poses[-1, 1:, :2]  # where they stood when the watchdog looked
    nearest = int(np.argmin(np.hypot(*(followers - aim).T))) + 1
    assert stall.blocking == nearest
    assert stall.blocking_distance == pytest.approx(
        np.hypot(*(followers[nearest - 1] - aim)), abs=0.05
    )
    assert "stalled: the leader made no progress from t = 0.0 s" in stall.describe("m")


def test_a_stall_time_of_zero_switches_the_watchdog_off():
    scenario, _ = _lone_fish(safety=True)
    scenario = scenario.with_changes({"simulation.stall_time": 0.0})
    simulation = shoal.Simulation(scenario, shoal.plan(scenario))
    for _ in range(300):
        simulation.step({0: (0, 0)})
    assert simulation.status == "running" and simulation.result().stall is None


@pytest.mark.parametrize(("followers", "shape"), [(1, "column"), (4, "line"), (9, "diamond")])
def test_a_spur_that_used_to_deadlock_completes(followers, shape):
    # the formation issue's deadlock: on an out-and-back spur the leader's progress was read
    # off the way back as it left its bay, the followers ran ahead to the target and parked
    # there, and the leader circled (a line of 5 stalled); progress now stays in its window
    from shoal.studies.generate import generate

    base = generate("spur", 4000)
    tour = shoal.plan(base)
    scenario = base.with_changes({"formation.followers": followers, "formation.shape": shape})
    result = shoal.simulate(scenario, tour)
    assert result.status == "completed" and not result.collisions
    # every target reached in order, the leader back at the start
    assert np.all(np.diff(result.target_times) > 0)
    reach = 0.5 * fish_model(scenario).length + 1e-9  # the default target radius
    assert np.hypot(*(result.poses[-1, 0, :2] - tour.waypoints[-1])) < reach


def test_run_reports_a_stall_in_one_line_and_exits_1(tmp_path):
    from conftest import MINIMAL, run_cli

    path = tmp_path / "s.toml"
    path.write_text(MINIMAL + "[simulation]\nstall_time = 1.0\n")  # less than a body length takes
    result = run_cli("run", str(path), "--out", str(tmp_path / "out"))
    assert result.returncode == 1
    line = result.stderr.strip().splitlines()[-1]
    assert line.startswith("shoal: the mission ended with status 'stalled': stalled: the leader")
    data = __import__("json").loads((tmp_path / "out" / "result.json").read_text())
    assert data["simulation"]["status"] == "stalled"
    assert data["simulation"]["stall"]["since"] == 0.0


@pytest.mark.parametrize(("behind", "expected_gear"), [(0.0, 8), (1.25, 6), (6.0, 4)])
def test_the_leader_eases_off_while_its_follower_lags(behind, expected_gear):
    """ease_off = 0.5: the leader keeps 1 - 0.5 * clip((lag - 0.5 L) / 1.5 L, 0, 1) of its
    speed: a follower in its slot, 1.25 L and 6 L behind gives 1, 0.75 and 0.5 of gear 8's
    speed: gears 8, 6 and 4 (linear gears)."""
    scenario, tour = _lone_fish(safety=False)
    scenario = scenario.with_changes({"simulation.ease_off": 0.5})
    simulation = shoal.Simulation(scenario, tour)
    length = fish_model(scenario).length
    offset = fish_model(scenario).control_offset
    simulation.step({1: (0, 0)})  # the slots of a first step
    slot = np.array(simulation.state.slots[0])
    follower = (slot[0] - offset - behind * length, slot[1], 0.0)  # its point behind, heading +x
    leader = tuple(simulation.state.poses[0])
    simulation.reset(np.array([leader, follower]))
    simulation.step({1: (0, 0)})
    state = simulation.step({1: (0, 0)})
    assert state.speed_gears[0] == expected_gear


def test_the_leader_takes_no_progress_from_the_far_side_of_a_wall() -> None:
    """A leader pushed beside a wall, the path running on along the wall's other side (from a
    gap): the nearest point of the path is behind the wall, so it is not progress (else the
    leader follows the path's far side along the wall and stalls at its end)."""
    from shoal.geometry import Polygon
    from shoal.sim.leader import lead
    from shoal.sim.trail import trail_point, trail_project
    from shoal.sim.world import segment_clear

    walls = (
        Polygon(((9.8, 0.0), (10.2, 0.0), (10.2, 4.4), (9.8, 4.4))),
        Polygon(((9.8, 5.6), (10.2, 5.6), (10.2, 20.0), (9.8, 20.0))),
    )
    scenario = Scenario(
        world=World(bounds=(0.0, 0.0, 20.0, 20.0), obstacles=walls),
        mission=Mission(start=(5.0, 5.0), targets=((10.6, 15.0),)),
        formation=FormationSettings(followers=0),
    )
    scenario = dataclasses.replace(
        scenario, simulation=dataclasses.replace(scenario.simulation, lookahead=1.0)
    )
    simulation = shoal.Simulation(scenario, shoal.plan(scenario))
    setup, pursuit = simulation.setup, simulation._leader.pursuit
    trail = setup.trail
    arcs = np.linspace(0.0, trail.length, 2001)
    at_gap = float(arcs[np.argmin([abs(trail_point(trail, a)[0] - 10.0) for a in arcs])])
    leader = np.array([9.5, 6.2, np.pi / 2])  # west of the wall, beside the path's far side
    nearest = call_compiled(trail_project, trail, leader[0], leader[1], at_gap, 2.0 + 1e-9)
    far_side = trail_point(trail, nearest)
    assert far_side[0] > 10.2  # the nearest point of the path is on the wall's other side
    assert not segment_clear(*leader[:2], *far_side, pursuit.sight, setup.world)
    _, progress, v, w = lead(leader, trail, pursuit, np.zeros(2), setup.world, 0, at_gap)
    assert progress == at_gap  # no progress from behind the wall
    # its aim further on is out of view too: it turns back (right, from facing north) towards
    # the path at the gap, south-east of it, instead of swimming on north along the wall
    aim = trail_point(trail, at_gap + pursuit.lookahead)
    assert not segment_clear(*leader[:2], *aim, pursuit.sight, setup.world)
    assert v > 0.0 and w < 0.0
    result = simulation.run()
    assert result.status == "completed" and not result.collisions
