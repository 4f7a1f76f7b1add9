"""Results that describe themselves and read back: ``result.json`` holds the resolved scenario,
shoal's version, the seed and the units; the trajectory is Parquet beside the CSV;
``shoal.load_run`` returns what ``shoal run`` wrote, and the run it describes can be made
again from it, bit for bit."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pandas as pd
import pyarrow.parquet as pq
import pytest

import shoal
from conftest import MINIMAL, run_cli
from shoal.planning import Plan
from shoal.results import TRAJECTORY_UNITS, run_files

#: MINIMAL ten times larger, in decimetres.
DECIMETRES = """
seed = 3
[world]
bounds = [0.0, 0.0, 100.0, 100.0]
unit = "dm"
obstacles = [{ shape = "circle", center = [50.0, 50.0], radius = 10.0 }]
[mission]
start = [10.0, 10.0]
targets = [[90.0, 90.0], [10.0, 90.0]]
"""


@pytest.fixture(scope="module")
def written_run(tmp_path_factory):
    """``shoal run`` on a small scenario with two ``--set`` changes, as a user would."""
    folder = tmp_path_factory.mktemp("run")
    path = folder / "scenario.toml"
    path.write_text(DECIMETRES)
    out = folder / "out"
    result = run_cli(
        "run", str(path), "--out", str(out), "--set", "formation.followers=2",
        "--set", "planner.order=exact",
    )  # fmt: skip
    assert result.returncode == 0, result.stderr
    expected = shoal.load_scenario(path, {"formation.followers": 2, "planner.order": "exact"})
    return out, expected


def test_run_writes_every_file(written_run):
    out, _ = written_run
    assert sorted(p.name for p in out.iterdir()) == sorted(run_files())


def test_result_json_says_which_scenario_version_seed_and_units(written_run):
    out, expected = written_run
    data = json.loads((out / "result.json").read_text())
    assert data["shoal_version"] == shoal.__version__
    assert data["seed"] == expected.seed == 3
    resolved = shoal.scenario_from_dict(data["scenario"])
    assert resolved == expected  # every default filled in, the changes made
    assert data["scenario"]["simulation"]["dt"] == 0.1  # a default, written out
    units = data["units"]
    assert units["trajectory"]["x"] == "dm" and units["trajectory"]["speed"] == "dm/s"
    assert {units["trajectory"][k] for k in ("heading", "bearing_error")} == {"deg"}
    assert units["trajectory"]["turn_rate"] == "deg/s"
    assert units["metrics"]["bearing_error_rms"] == "deg"
    assert units["metrics"]["distance_error_rms"] == "dm"
    assert set(units["trajectory"]) == set(TRAJECTORY_UNITS)


def test_load_run_returns_what_run_wrote(written_run):
    out, expected = written_run
    run = shoal.load_run(out)
    assert run.scenario == expected and run.seed == 3 and run.version == shoal.__version__
    assert run.status == "completed" and run.metrics.status == "completed"
    csv = pd.read_csv(out / "trajectory.csv")
    assert list(run.trajectory.columns) == list(csv.columns) == list(TRAJECTORY_UNITS)
    # the CSV holds six significant digits of the Parquet's values (times to 1 ms): %.6g is
    # within half a unit of the sixth digit, 5e-6 of the value
    rest = [c for c in csv.columns if c != "t"]
    pd.testing.assert_frame_equal(
        run.trajectory[rest], csv[rest], rtol=5.01e-6, atol=1e-300, check_dtype=False
    )
    assert np.abs(run.trajectory["t"] - csv["t"]).max() <= 5e-4
    assert {run.trajectory[c].dtype for c in ("fish", "speed_gear")} == {np.dtype(np.int64)}
    leader = run.trajectory[run.trajectory["fish"] == 0]
    assert leader["distance_error"].isna().all() and leader["bearing_error"].isna().all()
    units = json.loads(pq.read_schema(out / "trajectory.parquet").metadata[b"shoal.units"])
    assert units == run.units["trajectory"]


def test_the_loaded_run_makes_the_same_run_again_bit_for_bit(written_run):
    out, _ = written_run
    run = shoal.load_run(out)
    again = shoal.simulate(run.scenario, run.plan)
    n = again.poses.shape[1]
    table = run.trajectory
    assert len(table) == again.poses.shape[0] * n
    assert np.array_equal(table["x"].to_numpy().reshape(-1, n), again.poses[:, :, 0])
    assert np.array_equal(table["y"].to_numpy().reshape(-1, n), again.poses[:, :, 1])
    headings = np.degrees(again.poses[:, :, 2])
    assert np.array_equal(table["heading"].to_numpy().reshape(-1, n), headings)
    assert np.array_equal(table["speed_gear"].to_numpy().reshape(-1, n), again.speed_gears)
    assert shoal.evaluate(again, run.scenario) == run.metrics


def test_a_plan_reads_back_as_itself_with_its_tour_legs(write_scenario):
    scenario = shoal.load_scenario(write_scenario(MINIMAL))
    tour = shoal.plan(scenario)
    back = Plan.from_dict(json.loads(json.dumps(tour.to_dict())))
    assert back.to_dict() == tour.to_dict()
    for i, j in zip(tour.order[:-1], tour.order[1:], strict=True):
        for a, b in ((i, j), (j, i)):
            assert np.array_equal(back.leg_result.legs.path(a, b), tour.leg_result.legs.path(a, b))


@pytest.mark.parametrize("damage", ["missing", "not-json", "no-scenario", "no-trajectory"])
def test_a_folder_that_holds_no_run_is_one_line(written_run, tmp_path, damage):
    out, _ = written_run
    folder = tmp_path / "broken"
    folder.mkdir()
    if damage != "missing":
        data = json.loads((out / "result.json").read_text())
        if damage == "no-scenario":
            del data["scenario"]
        text = "{ not json" if damage == "not-json" else json.dumps(data)
        (folder / "result.json").write_text(text)
    with pytest.raises(shoal.ShoalError) as caught:
        shoal.load_run(folder)
    message = str(caught.value)
    assert "\n" not in message and str(folder) in message
    wanted = "trajectory.parquet" if damage == "no-trajectory" else "result.json"
    assert wanted in message


def _spoil_rows(table):
    return table.iloc[:-1]  # a row short of the last step


def _spoil_column(table):
    return table.drop(columns=["heading"])


def _spoil_pose(table):
    table = table.copy()
    table.loc[7, "x"] = np.nan
    return table


def _spoil_times(table):
    table = table.copy()
    table.loc[table["t"] > 1.0, "t"] = 0.0  # time going back
    return table


@pytest.mark.parametrize(
    ("spoil_json", "spoil_table", "message"),
    [
        (
            None,
            _spoil_rows,
            r"trajectory.parquet: its \d+ rows are not whole steps of the run's 3 fish",
        ),
        (None, _spoil_column, r"trajectory.parquet: not a trajectory of shoal run: .* 'heading'$"),
        (None, _spoil_pose, r"trajectory.parquet: row 7: its pose is not finite$"),
        (None, _spoil_times, r"trajectory.parquet: its times are not one a step, later at each"),
        (("scenario", "formation", "followers", 5), None, r"not whole steps of the run's 6 fish"),
        (("simulation", "metrics", "mission_time", "long"), None, r"metrics.mission_time: expec"),
        (("simulation", "metrics", "gear_jumps", [1, True]), None, r"metrics.gear_jumps: expec"),
    ],
)
def test_a_run_whose_files_do_not_agree_is_one_line(
    written_run, tmp_path, spoil_json, spoil_table, message
):
    out, _ = written_run
    folder = tmp_path / "spoiled"
    shutil.copytree(out, folder)
    if spoil_json is not None:
        *keys, last, value = spoil_json
        data = json.loads((folder / "result.json").read_text())
        inner = data
        for key in keys:
            inner = inner[key]
        inner[last] = value
        (folder / "result.json").write_text(json.dumps(data))
    if spoil_table is not None:
        table = pd.read_parquet(folder / "trajectory.parquet")
        spoil_table(table).to_parquet(folder / "trajectory.parquet")
    with pytest.raises(shoal.ShoalError, match=message) as caught:
        shoal.load_run(folder)
    assert "\n" not in str(caught.value)
