"""Scenario files: every bad input named in the foundation issue, and the round trip."""

from __future__ import annotations

import dataclasses
import re
import textwrap
import tomllib
from pathlib import Path

import pytest

from conftest import EXAMPLES, MINIMAL, run_cli
from shoal import (
    Circle,
    Polygon,
    ScenarioError,
    Simulation,
    load_scenario,
    plan,
    scenario_from_dict,
)
from shoal.scenario import (
    ColonySettings,
    PlannerSettings,
    Scenario,
    check_for_simulation,
    scenario_to_dict,
)

# Each case: (a change to the minimal scenario, words the one-line error must contain).
BAD_INPUTS = [
    pytest.param("[world\nbounds = [0, 0, 1, 1]\n", ["invalid TOML", "line 1"], id="toml-syntax"),
    pytest.param(
        MINIMAL.replace("targets =", "targetz ="),
        ["mission.targetz", "did you mean 'targets'"],
        id="unknown-key",
    ),
    pytest.param(
        MINIMAL + "[planner]\nclearence = 0.1\n",
        ["planner.clearence", "did you mean 'clearance'"],
        id="unknown-planner-key",
    ),
    pytest.param(MINIMAL + "[fsh]\n", ["fsh", "unknown key"], id="unknown-table"),
    pytest.param(
        MINIMAL + '[simulation]\nsteering = "orca"\n',
        ["simulation.steering", "reactive", "barrier"],
        id="unknown-steering",
    ),
    pytest.param(
        MINIMAL.replace("[1.0, 1.0]", '"here"'), ["mission.start", "point"], id="wrong-type"
    ),
    pytest.param(
        MINIMAL.replace("[1.0, 1.0]", "[1.0, 1.0, 2.0]"),
        ["mission.start", "point"],
        id="wrong-shape",
    ),
    pytest.param(
        MINIMAL.replace("radius = 1.0", "radius = -1.0"),
        ["world.obstacles[0].radius", "> 0"],
        id="negative-radius",
    ),
    pytest.param(
        MINIMAL.replace("radius = 1.0", "radius = 0"),
        ["world.obstacles[0].radius", "> 0"],
        id="zero-radius",
    ),
    pytest.param(
        MINIMAL.replace(
            '{ shape = "circle", center = [5.0, 5.0], radius = 1.0 }',
            '{ shape = "polygon", vertices = [[4, 4], [6, 4]] }',
        ),
        ["world.obstacles[0].vertices", "at least 3"],
        id="polygon-two-vertices",
    ),
    pytest.param(
        MINIMAL.replace(
            '{ shape = "circle", center = [5.0, 5.0], radius = 1.0 }',
            '{ shape = "polygon", vertices = [[4, 4], [6, 6], [6, 4], [4, 6]] }',
        ),
        ["world.obstacles[0].vertices", "not simple", "Self-intersection"],
        id="bowtie",
    ),
    pytest.param(
        MINIMAL.replace('"circle"', '"square"'),
        ["world.obstacles[0].shape", "'circle', 'polygon'"],
        id="unknown-shape",
    ),
    pytest.param(
        MINIMAL.replace("[0.0, 0.0, 10.0, 10.0]", "[10.0, 0.0, 0.0, 10.0]"),
        ["world.bounds", "xmin (10) must be less than xmax (0)"],
        id="bounds-x",
    ),
    pytest.param(
        MINIMAL.replace("[0.0, 0.0, 10.0, 10.0]", "[0.0, 5.0, 10.0, 5.0]"),
        ["world.bounds", "ymin"],
        id="bounds-y",
    ),
    pytest.param(
        MINIMAL.replace("[9.0, 9.0]", "[19.0, 9.0]"),
        ["mission.targets[0]", "target 1 (19, 9)", "outside the world bounds"],
        id="target-outside",
    ),
    pytest.param(
        MINIMAL.replace("[1.0, 1.0]\n", "[-1.0, 1.0]\n"),
        ["mission.start", "outside"],
        id="start-outside",
    ),
    pytest.param(
        MINIMAL.replace("[1.0, 9.0]", "[5.2, 5.3]"),
        ["mission.targets[1]", "target 2 (5.2, 5.3)", "world.obstacles[0]"],
        id="target-in-obstacle",
    ),
    pytest.param(
        MINIMAL.replace("[1.0, 9.0]", "[6.2, 5.0]") + "[planner]\nclearance = 0.5\n",
        ["mission.targets[1]", "inflated by clearance 0.5"],
        id="target-in-inflated-obstacle",
    ),
    pytest.param(
        MINIMAL.replace("[1.0, 9.0]", "[0.2, 9.0]") + "[planner]\nclearance = 0.5\n",
        ["mission.targets[1]", "wall"],
        id="target-near-wall",
    ),
    pytest.param(
        MINIMAL + "[planner]\nclearance = -0.5\n",
        ["planner.clearance", ">= 0"],
        id="negative-clearance",
    ),
    pytest.param(
        MINIMAL + '[planner]\norder = "mmass"\n',
        ["planner.order", "did you mean 'mmas'"],
        id="unknown-choice",
    ),
    pytest.param(
        MINIMAL + "[planner.colony]\nevaporation_rate = 1.5\n",
        ["planner.colony.evaporation_rate", "<= 1"],
        id="rho-above-one",
    ),
    pytest.param(
        MINIMAL + "[planner.colony]\nants = 2.5\n",
        ["planner.colony.ants", "integer"],
        id="float-ants",
    ),
    pytest.param(
        MINIMAL.replace("targets = [[9.0, 9.0], [1.0, 9.0]]", "targets = []"),
        ["mission.targets", "at least one"],
        id="no-targets",
    ),
    pytest.param(MINIMAL.split("[mission]")[0], ["mission", "required"], id="no-mission"),
    pytest.param(
        MINIMAL.replace('unit = "m"', "") + "[world.extra]\n",
        ["world.extra", "unknown key"],
        id="unknown-world-table",
    ),
    pytest.param("seed = -3\n" + MINIMAL, ["seed", ">= 0"], id="negative-seed"),
    pytest.param(
        MINIMAL.replace("[0.0, 0.0, 10.0, 10.0]", "[0.0, 0.0, 10.0, nan]"),
        ["world.bounds", "finite"],
        id="nan-bound",
    ),
]


@pytest.mark.parametrize(("text", "words"), BAD_INPUTS)
def test_bad_input_raises_one_line_error_naming_file_and_key(write_scenario, text, words):
    path = write_scenario(text)
    with pytest.raises(ScenarioError) as caught:
        load_scenario(path)
    message = str(caught.value)
    assert "\n" not in message
    assert message.startswith(str(path))
    for word in words:
        assert word in message


@pytest.mark.parametrize(("text", "words"), BAD_INPUTS)
def test_bad_input_through_the_cli_exits_2_with_one_line(write_scenario, tmp_path, text, words):
    path = write_scenario(text)
    before = sorted(p.name for p in tmp_path.iterdir())
    result = run_cli("validate", str(path))
    assert result.returncode == 2
    assert result.stdout == ""
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    assert "Traceback" not in result.stderr
    for word in words:
        assert word in lines[0]
    assert sorted(p.name for p in tmp_path.iterdir()) == before  # nothing else happened


def test_missing_file_is_a_clear_error(tmp_path):
    result = run_cli("validate", str(tmp_path / "nope.toml"))
    assert result.returncode == 2
    assert "nope.toml: cannot read the file" in result.stderr


def test_minimal_file_gets_every_documented_default(write_scenario):
    scenario = load_scenario(write_scenario(MINIMAL))
    assert scenario.planner == PlannerSettings()
    assert scenario.planner.colony == ColonySettings(
        ants=None,
        iterations=50,
        pheromone_weight=2.0,
        heuristic_weight=2.0,
        evaporation_rate=0.5,
        deposit=0.5,
        local_search="auto",
    )
    assert scenario.seed == 0
    assert scenario.world.unit == "m"
    assert scenario.mission.return_to_start is True
    assert scenario.name == "scenario"  # the file's stem when no name is given
    assert scenario.mission.points == ((1.0, 1.0), (9.0, 9.0), (1.0, 9.0))


def test_array_of_tables_obstacles_load_the_same(write_scenario):
    inline = load_scenario(
        write_scenario(
            MINIMAL.replace(
                'obstacles = [{ shape = "circle", center = [5.0, 5.0], radius = 1.0 }]',
                'obstacles = [{ shape = "circle", center = [5.0, 5.0], radius = 1.0 },'
                ' { shape = "polygon", vertices = [[7, 1], [8, 1], [8, 2]] }]',
            ),
            name="a.toml",
        )
    )
    tables = load_scenario(
        write_scenario(
            """
        [world]
        bounds = [0.0, 0.0, 10.0, 10.0]
        [[world.obstacles]]
        shape = "circle"
        center = [5.0, 5.0]
        radius = 1.0
        [[world.obstacles]]
        shape = "polygon"
        vertices = [[7, 1], [8, 1], [8, 2]]
        [mission]
        start = [1.0, 1.0]
        targets = [[9.0, 9.0], [1.0, 9.0]]
        """,
            name="a2.toml",
        )
    )
    assert dataclasses.replace(tables, name="x") == dataclasses.replace(inline, name="x")
    assert tables.world.obstacles == (
        Circle(center=(5.0, 5.0), radius=1.0),
        Polygon(vertices=((7.0, 1.0), (8.0, 1.0), (8.0, 2.0))),
    )


@pytest.mark.parametrize("path", sorted(EXAMPLES.glob("*.toml")), ids=lambda p: p.stem)
def test_round_trip_load_dict_load_is_identity(path: Path):
    scenario = load_scenario(path)
    again = scenario_from_dict(scenario_to_dict(scenario), source="again")
    assert again == scenario
    # and the dict survives TOML-compatible types: only dicts, lists, str, float, int, bool
    data = scenario_to_dict(scenario)
    assert scenario_from_dict(tomllib.loads(_to_toml(data))) == scenario


def _toml_value(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(value, list):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{ " + ", ".join(f"{k} = {_toml_value(v)}" for k, v in value.items()) + " }"
    return repr(value)


def _to_toml(data: dict, prefix: str = "") -> str:
    """A tiny TOML writer for plain nested data, enough for the round trip test."""
    scalars = [f"{k} = {_toml_value(v)}" for k, v in data.items() if not isinstance(v, dict)]
    text = (f"[{prefix}]\n" if prefix else "") + "\n".join(scalars) + "\n"
    for key, value in data.items():
        if isinstance(value, dict):
            text += _to_toml(value, f"{prefix}.{key}" if prefix else key)
    return text


def test_validate_prints_a_summary_paragraph():
    result = run_cli("validate", str(EXAMPLES / "paper_2013.toml"))
    assert result.returncode == 0, result.stderr
    summary = result.stdout.strip()
    assert "\n" not in summary
    for words in [
        "25 x 12 dm",
        "(-5, -2) to (20, 10)",
        "4 obstacles (3 circles, 1 polygon)",
        "start (0, 0)",
        "3 targets",
        "closed tour",
    ]:
        assert words in summary


def test_version_and_help():
    import shoal

    assert run_cli("--version").stdout.strip() == f"shoal {shoal.__version__}"
    for command in ["validate", "plan", "run", "paper"]:
        result = run_cli(command, "--help")
        assert result.returncode == 0
        assert "usage: shoal " + command in result.stdout


def test_a_long_derived_run_is_refused_before_allocating(write_scenario):
    """max_time is not given: the run's length follows from the path; a school too big for it
    is refused when the simulation is set up, naming simulation.max_time."""
    from shoal import plan
    from shoal.sim import Simulation

    scenario = load_scenario(
        write_scenario(
            MINIMAL.replace("[0.0, 0.0, 10.0, 10.0]", "[0.0, 0.0, 60000.0, 10.0]")
            .replace("[[9.0, 9.0], [1.0, 9.0]]", "[[59000.0, 5.0]]")
            .replace('{ shape = "circle", center = [5.0, 5.0], radius = 1.0 }', "")
            + "[formation]\nfollowers = 200\n[planner]\nclearance = 0.5\n"
        )
    )
    with pytest.raises(ScenarioError, match=r"simulation\.max_time: .* GiB"):
        Simulation(scenario, plan(scenario))


def test_a_byte_order_mark_is_read_past(tmp_path):
    path = tmp_path / "bom.toml"
    path.write_bytes(b"\xef\xbb\xbf" + textwrap.dedent(MINIMAL).encode())
    assert load_scenario(path).mission.start == (1.0, 1.0)


@pytest.mark.parametrize(
    ("text", "words"),
    [
        pytest.param(
            MINIMAL.replace('shape = "circle", ', ""),
            ["world.obstacles[0].shape", "needs a shape"],
            id="missing-shape",
        ),
        pytest.param(
            MINIMAL + '[formation]\nshape = "custom"\nslots = [{ distance = 1.0, bearing = 180.0,'
            " reference = 1 }]\n",
            ["formation.slots[0].reference", "may follow the leader (0), got 1"],
            id="first-slot-reference",
        ),
    ],
)
def test_unclear_messages_are_clear(write_scenario, text, words):
    with pytest.raises(ScenarioError) as caught:
        load_scenario(write_scenario(text))
    for word in words:
        assert word in str(caught.value), str(caught.value)
    assert "''" not in str(caught.value) and "(1..0)" not in str(caught.value)


def test_run_without_out_writes_a_fresh_folder_each_time(write_scenario, tmp_path):
    path = write_scenario(MINIMAL.replace("[[9.0, 9.0], [1.0, 9.0]]", "[[9.0, 1.0]]"))
    work = tmp_path / "work"
    work.mkdir()
    for _ in range(2):
        result = run_cli("run", str(path), cwd=work)
        assert result.returncode == 0, result.stderr
    assert sorted(p.name for p in work.iterdir()) == ["shoal-run-1", "shoal-run-2"]
    assert (work / "shoal-run-2" / "result.json").is_file()


def test_the_number_of_targets_has_a_limit_checked_at_load():
    from shoal.scenario import MAX_TARGETS, MAX_TIME_COST_TARGETS

    def scenario(n: int, cost: str) -> dict:
        points = [[1.0 + (k % 90), 1.0 + 0.09 * (k // 90)] for k in range(n + 1)]
        return {
            "world": {"bounds": [0.0, 0.0, 100.0, 100.0]},
            "mission": {"start": points[0], "targets": points[1:]},
            "planner": {"cost": cost},
        }

    with pytest.raises(ScenarioError, match=f"at most {MAX_TARGETS:,}"):
        scenario_from_dict(scenario(MAX_TARGETS + 1, "distance"))
    with pytest.raises(ScenarioError, match=f"planner.cost: .* at most {MAX_TIME_COST_TARGETS}"):
        scenario_from_dict(scenario(MAX_TIME_COST_TARGETS + 1, "time"))
    assert len(scenario_from_dict(scenario(MAX_TIME_COST_TARGETS, "time")).mission.targets)


def test_a_spacing_or_slot_distance_beyond_the_worlds_diagonal_is_refused_at_load():
    """A spacing of 1e9 m asked numpy for 199 GiB of slot samples (an ArrayMemoryError and a
    traceback); now one line names the key and the world's diagonal, before any work."""

    def scenario(formation: dict) -> dict:
        return {
            "world": {"bounds": [0.0, 0.0, 30.0, 40.0]},  # a diagonal of 50 m
            "mission": {"start": [5.0, 5.0], "targets": [[25.0, 35.0]]},
            "formation": formation,
        }

    for formation, key in [
        ({"shape": "line", "followers": 2, "spacing": 1e9}, r"formation\.spacing"),
        (
            {"shape": "custom", "slots": [{"reference": 0, "distance": 51.0, "bearing": 180.0}]},
            r"formation\.slots\[0\]\.distance",
        ),
    ]:
        with pytest.raises(
            ScenarioError, match=rf"{key}: must be at most the world's diagonal \(50 m\)"
        ):
            scenario_from_dict(scenario(formation))
    kept = scenario_from_dict(scenario({"shape": "line", "followers": 2, "spacing": 50.0}))
    assert kept.formation.spacing == 50.0  # the diagonal itself is allowed


def test_a_fish_too_long_for_the_default_target_radius_is_refused_before_a_run():
    """With no target_radius a target counts as reached within half a fish length; a fish of
    1e6 m took in every target from the start and the run "completed" in 0 s. A plan alone
    never uses the radius, so it is checked where a run starts, naming fish.length; it is
    refused only where it takes in every target from the start (generated missions have
    points closer than the preset fish's length, and run well)."""

    def scenario(fish_length: float, radius: float | None = None) -> Scenario:
        simulation = {} if radius is None else {"target_radius": radius}
        return scenario_from_dict(
            {
                "world": {"bounds": [0.0, 0.0, 30.0, 30.0]},
                # the targets 4 and 5 m from the start (and 3 m apart)
                "mission": {"start": [5.0, 5.0], "targets": [[9.0, 5.0], [9.0, 8.0]]},
                "fish": {"length": fish_length},
                "simulation": simulation,
            }
        )

    too_long = scenario(10.0)  # half of it, 5 m, takes in both targets from the start
    tour = plan(too_long)  # planning does not need the radius
    assert tour.length > 0
    message = (
        r"fish\.length: 10 m makes the default target radius \(half a length, 5 m\) take in"
        r" every target from the start, the farthest 5 m away: the run would end where it began"
    )
    with pytest.raises(ScenarioError, match=message):
        Simulation(too_long, tour)
    with pytest.raises(ScenarioError, match=message):
        check_for_simulation(too_long)
    assert check_for_simulation(scenario(9.99)) is not None  # the farther target is not in it
    assert check_for_simulation(scenario(10.0, radius=1.0)).fish.length == 10.0  # radius given
    on_the_start = dataclasses.replace(
        too_long, mission=dataclasses.replace(too_long.mission, targets=((5.0, 5.0),))
    )
    assert check_for_simulation(on_the_start) is on_the_start  # done at the start by any fish


# Limits found by benchmarks/bench_bad_input.py (random spoilt values): each value past it was
# let in and crashed, overflowed or hung later; each is refused at load now, the limit itself
# allowed. (appended to MINIMAL; its water is 10 x 10 m, a diagonal of 14.1421 m)
LIMITS = [
    (
        "[fish]\nspeed_time_constant = {}\n[simulation]\ndt = 1.0\n",  # 2405 steps at 600
        600.0,
        1e300,
        "fish.speed_time_constant: must be <= 600",
    ),
    (
        "[fish]\nturn_time_constant = {}\n[simulation]\ndt = 1.0\n",
        600.0,
        2**63,
        "fish.turn_time_constant: must be <= 600",
    ),
    ("[planner.colony]\npheromone_weight = {}\n", 10.0, 1e300, "pheromone_weight: must be <= 10"),
    ("[planner.grid]\nheuristic_weight = {}\n", 10.0, 2**63, "heuristic_weight: must be <= 10"),
    ("[planner.colony]\ndeposit = {}\n", 1000.0, 1e300, "colony.deposit: must be <= 1000"),
    (
        "[planner.colony]\nevaporation_rate = {}\n",
        1e-3,
        1e-300,
        "evaporation_rate: must be >= 0.001",
    ),
    ("[controller]\ndistance_gain = {}\n", 1000.0, 2**63, "distance_gain: must be <= 1000"),
    (
        "[fish]\nspeed_time_constant = 0\nturn_time_constant = 0\nmax_turn_rate = 100\n"
        "[simulation]\ndt = {}\n",
        1e-4,  # this fish stops and turns round in 0.0315 s, 315 steps of 1e-4 s
        1e-9,
        "simulation.dt: must be >= 0.0001",
    ),
    ("[planner]\nclearance = {}\n", 0.1, 1e300, "planner.clearance: must be at most the world's"),
    ("[fish]\nradius = {}\n", 1.42e-6, 1e-300, "fish.radius: must be at least 1.41421e-06 m"),
    ("[fish]\ncontrol_offset = {}\n", 14.0, 1e300, "fish.control_offset: must be at most the"),
    ("seed = {}\n", 2**63 - 1, 2**64, "seed: must be <= 9,223,372,036,854,775,807"),
    (
        "[fish]\nspeed_gears = [0,1,2,3,4,5,6,7,8,9,10,10,10,10,10,{}]\n",
        10.0,
        1e300,
        "fish.speed_gears: gear 15 must be at most 10",
    ),
]


@pytest.mark.parametrize(
    ("table", "limit", "beyond", "words"), LIMITS, ids=[words.split(":")[0] for *_, words in LIMITS]
)
def test_a_value_past_its_limit_is_refused_at_load_and_the_limit_allowed(
    table, limit, beyond, words
):
    def data(value: float) -> dict:
        text = table.format(value)
        head = text if text.startswith("seed") else ""
        return tomllib.loads(head + MINIMAL + ("" if head else text))

    with pytest.raises(ScenarioError, match=re.escape(words)) as caught:
        scenario_from_dict(data(beyond))
    assert "\n" not in str(caught.value)
    scenario_from_dict(data(limit))  # the limit itself is a valid value


def test_an_obstacle_or_a_corner_too_far_away_is_refused_before_shapely_sees_it():
    """A circle of radius 1e300 overflowed shapely's buffer (a RuntimeWarning) before the
    start was found inside it; a map 1e15 m from the origin loses a fish's step to rounding."""
    with pytest.raises(ScenarioError, match=r"obstacle \[0\] reaches more than 1e\+06 m from"):
        scenario_from_dict(tomllib.loads(MINIMAL.replace("radius = 1.0", "radius = 1e300")))
    land = '{ shape = "polygon", vertices = [[-500, -500], [0.5, -500], [0.5, 500], [-500, 500]] }'
    coast = MINIMAL.replace('{ shape = "circle", center = [5.0, 5.0], radius = 1.0 }', land)
    scenario_from_dict(tomllib.loads(coast))  # land far beyond a 10 m water: allowed
    far = MINIMAL.replace("[0.0, 0.0, 10.0, 10.0]", "[1e15, 0.0, 1.00000000000001e15, 10.0]")
    with pytest.raises(ScenarioError, match=r"world.bounds: a corner is more than 1e\+06 m"):
        scenario_from_dict(tomllib.loads(far))


def test_a_fish_that_takes_too_many_steps_to_stop_and_turn_round_is_refused_naming_why():
    """The guard plans over every step of dt + 4 tau_v + pi / w_max + tau_w (10.69 s and dt for
    the preset fish); a max_turn_rate of 1e-9 asked numpy for 234 GiB. At most 20,000 steps:
    the key named is the one that makes it long."""

    def load(extra: str) -> None:
        scenario_from_dict(tomllib.loads(MINIMAL + extra))

    with pytest.raises(ScenarioError, match=r"simulation\.dt: a fish needs 10\.6893 s") as caught:
        load("[simulation]\ndt = 0.0005\n")  # 10.6893 / 0.0005 = 21,379 steps
    assert "21,379 steps of 0.0005 s; at most 20,000" in str(caught.value)
    load("[simulation]\ndt = 0.00055\n")  # 19,435 steps
    with pytest.raises(ScenarioError, match=r"fish\.max_turn_rate: a fish needs 3\.14159e\+09 s"):
        load("[fish]\nmax_turn_rate = 1e-9\n")
    with pytest.raises(ScenarioError, match=r"fish\.speed_time_constant: a fish needs 2404\.79 s"):
        load("[fish]\nspeed_time_constant = 600\n")
