"""Changing a scenario by dotted keys (``--set``, ``Scenario.with_changes``): validated exactly
as the file is, with the same one-line errors; and a scenario made invalid in code
(``dataclasses.replace``) cannot reach the planner or the simulation unchecked."""

from __future__ import annotations

import dataclasses

import pytest

import shoal
from conftest import MINIMAL, run_cli
from shoal.overrides import MAX_CHANGES, apply_changes, parse_setting, parse_settings
from shoal.scenario import load_scenario, scenario_from_dict, scenario_to_dict

COMPILING = "shoal: compiling kernels (once: they are cached for later runs) ..."


@pytest.mark.parametrize(
    ("text", "key", "value"),
    [
        ("formation.followers=5", "formation.followers", 5),
        ("planner.clearance = 0.25", "planner.clearance", 0.25),
        ("simulation.safety=false", "simulation.safety", False),
        ("mission.start=[1, 2.5]", "mission.start", [1, 2.5]),
        ("controller.kind=l-psi", "controller.kind", "l-psi"),  # not TOML: a bare string
        ('name="a b"', "name", "a b"),
        ("name=x=y", "name", "x=y"),  # only the first '=' splits
    ],
)
def test_a_setting_is_read_as_toml_or_else_as_text(text, key, value):
    assert parse_setting(text) == (key, value)


@pytest.mark.parametrize("text", ["formation", "=5", "formation..followers=1", "a b=1"])
def test_a_malformed_setting_is_one_line(text):
    with pytest.raises(shoal.ScenarioError, match="--set") as caught:
        parse_setting(text)
    assert "\n" not in str(caught.value)


def test_the_later_of_two_settings_of_one_key_wins():
    assert parse_settings(["seed=1", "seed=2"]) == {"seed": 2}


def test_changes_write_into_a_copy_and_create_tables():
    data = {"world": {"bounds": [0, 0, 1, 1]}}
    changed = apply_changes(data, {"formation.followers": 3, "world.unit": "dm"})
    assert changed == {
        "world": {"bounds": [0, 0, 1, 1], "unit": "dm"},
        "formation": {"followers": 3},
    }
    assert data == {"world": {"bounds": [0, 0, 1, 1]}}  # untouched


def test_a_change_through_a_value_is_refused():
    with pytest.raises(shoal.ScenarioError, match=r"world\.bounds is a value, not a table"):
        apply_changes({"world": {"bounds": [0, 0, 1, 1]}}, {"world.bounds.x": 1})


def test_too_many_changes_are_refused():
    with pytest.raises(shoal.ScenarioError, match=f"at most {MAX_CHANGES}"):
        apply_changes({}, {f"k{i}": i for i in range(MAX_CHANGES + 1)})


def test_with_changes_equals_the_file_with_the_value_written_in(write_scenario):
    base = load_scenario(write_scenario(MINIMAL))
    changed = base.with_changes({"formation.followers": 4, "controller.kind": "l-psi"})
    written = load_scenario(
        write_scenario(MINIMAL + '[formation]\nfollowers = 4\n[controller]\nkind = "l-psi"\n')
    )
    assert changed == written
    assert base.formation.followers == 1  # the original is not changed


def test_load_with_changes_equals_with_changes_on_the_loaded_file(write_scenario):
    path = write_scenario(MINIMAL)
    changes = {"planner.order": "exact", "seed": 9, "formation.shape": "wedge"}
    assert load_scenario(path, changes) == load_scenario(path).with_changes(changes)


@pytest.mark.parametrize(
    ("changes", "words"),
    [
        ({"formation.followers": -2}, "formation.followers: must be >= 0, got -2"),
        ({"formation.folowers": 2}, "formation.folowers: unknown key (did you mean 'followers'?)"),
        ({"planner.order": "exakt"}, "planner.order: must be one of"),
        ({"world.bounds": [0, 0, 1]}, "world.bounds"),
    ],
)
def test_a_bad_change_gets_the_files_one_line_error(write_scenario, changes, words):
    scenario = load_scenario(write_scenario(MINIMAL))
    with pytest.raises(shoal.ScenarioError) as caught:
        scenario.with_changes(changes)
    message = str(caught.value)
    assert words in message and "\n" not in message
    assert message.startswith(f"{scenario.source} (with changes): ")


@pytest.mark.parametrize(
    ("setting", "words"),
    [
        ("formation.followers=-2", "formation.followers: must be >= 0, got -2"),
        ("controller.kind=pid", "controller.kind: must be one of"),
        ("formation", "--set 'formation': expected KEY=VALUE"),
        ("world.bounds.x=1", "world.bounds.x: world.bounds is a value, not a table"),
        ("simulation.dt=1e9", "simulation.dt"),
    ],
)
@pytest.mark.parametrize("command", ["validate", "plan", "run"])
def test_a_bad_set_is_one_line_exit_2_and_nothing_written(
    write_scenario, tmp_path, command, setting, words
):
    path = write_scenario(MINIMAL)
    out = tmp_path / "out"
    extra = [] if command == "validate" else ["--out", str(out)]
    result = run_cli(command, str(path), "--set", setting, *extra)
    assert result.returncode == 2, result.stderr
    errors = [line for line in result.stderr.splitlines() if line != COMPILING]
    assert len(errors) == 1 and errors[0].startswith("shoal: error: "), result.stderr
    assert words in errors[0]
    assert not out.exists()


def test_set_reaches_the_run(write_scenario, tmp_path):
    path = write_scenario(MINIMAL)
    result = run_cli("validate", str(path), "--set", "formation.followers=3", "--set", "seed=4")
    assert result.returncode == 0, result.stderr
    assert "4 fish in column formation" in result.stdout and "seed 4." in result.stdout


def test_an_invalid_replace_is_stopped_before_planning_and_simulating(write_scenario):
    scenario = load_scenario(write_scenario(MINIMAL))
    tour = shoal.plan(scenario)
    bad = dataclasses.replace(
        scenario, formation=dataclasses.replace(scenario.formation, followers=-2)
    )
    for attempt in (lambda: shoal.plan(bad), lambda: shoal.Simulation(bad, tour)):
        with pytest.raises(shoal.ScenarioError, match=r"formation\.followers: must be >= 0"):
            attempt()


def test_the_resolved_scenario_reads_back_as_itself(write_scenario):
    scenario = load_scenario(write_scenario(MINIMAL + "[formation]\nfollowers = 2\n"))
    assert scenario_from_dict(scenario_to_dict(scenario)) == scenario
