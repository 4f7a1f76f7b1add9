"""Sweeps on Dask (``shoal sweep``): the product of sources, seeds and grid values, each run
once in its own folder, on a real ``LocalCluster`` with two worker processes; a sweep killed
with SIGKILL and started again ends with every run exactly once; failures are rows."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import pandas as pd
import pytest

import shoal
from conftest import MINIMAL, run_cli
from shoal.studies.sweep import (
    MAX_RUNS,
    expand_sweep,
    parse_grid,
    parse_seeds,
    run_key,
    run_one,
    run_sweep,
)

#: A target inside a closed ring of walls: valid to read, impossible to plan.
WALLED_IN = """
[world]
bounds = [0.0, 0.0, 10.0, 10.0]
obstacles = [
  { shape = "polygon", vertices = [[6.0, 6.0], [9.0, 6.0], [9.0, 6.5], [6.0, 6.5]] },
  { shape = "polygon", vertices = [[6.0, 8.5], [9.0, 8.5], [9.0, 9.0], [6.0, 9.0]] },
  { shape = "polygon", vertices = [[6.0, 6.5], [6.5, 6.5], [6.5, 8.5], [6.0, 8.5]] },
  { shape = "polygon", vertices = [[8.5, 6.5], [9.0, 6.5], [9.0, 8.5], [8.5, 8.5]] },
]
[mission]
start = [1.0, 1.0]
targets = [[7.5, 7.5]]
"""


def test_a_grid_is_read_as_toml_values_split_at_top_level_commas():
    grid = parse_grid(
        ["formation.followers=1,2,4", "controller.kind=fuzzy,l-psi", "mission.start=[1,1],[2,2]"]
    )
    assert grid == {
        "formation.followers": [1, 2, 4],
        "controller.kind": ["fuzzy", "l-psi"],
        "mission.start": [[1, 1], [2, 2]],
    }


@pytest.mark.parametrize(
    ("texts", "words"),
    [
        (["seed"], "expected KEY=V1,V2"),
        (["seed="], "expected KEY=V1,V2"),
        (["seed=1,,2"], "an empty value"),
        (["seed=1", "seed=2"], "given twice"),
        # (these two named --set, the flag the user had not written)
        (["=1"], r"^--grid '=1': expected KEY=V1,V2"),
        (["a..b=1"], r"^--grid 'a\.\.b=1': 'a\.\.b' is not a dotted key"),
    ],
)
def test_a_bad_grid_is_one_line(texts, words):
    with pytest.raises(shoal.ScenarioError, match=words):
        parse_grid(texts)


def test_seeds_are_ranges_and_lists():
    assert parse_seeds("0-3,7,9-10") == [0, 1, 2, 3, 7, 9, 10]
    assert parse_seeds(None) is None
    for bad in ("a", "3-1", "-2", f"0-{MAX_RUNS}"):
        with pytest.raises(shoal.ScenarioError, match="--seeds"):
            parse_seeds(bad)


def test_a_sweep_is_the_product_each_run_once_named_by_its_scenario(write_scenario):
    path = str(write_scenario(MINIMAL))
    grid = {"formation.followers": [1, 2, 2], "controller.kind": ["fuzzy", "l-psi"]}
    specs = expand_sweep([path, "open-water"], grid, seeds=[0, 1])
    assert len(specs) == 2 * 2 * 2 * 2  # followers 2 twice is one run
    assert len({s.key for s in specs}) == len(specs)
    for spec in specs:
        scenario = shoal.scenario_from_dict(spec.scenario)
        assert spec.key == run_key(shoal.scenario_to_dict(scenario))
        assert scenario.formation.followers == spec.values["formation.followers"]
        assert scenario.controller.kind == spec.values["controller.kind"]
        assert scenario.seed == spec.seed
    # the map of a generator kind is drawn with the seed; a file's map stays
    kinds = [s for s in specs if s.source == "generate:open-water"]
    assert len({json.dumps(s.scenario["mission"]) for s in kinds}) == 2


def test_a_bad_point_of_the_product_stops_the_sweep_before_any_run(write_scenario):
    path = str(write_scenario(MINIMAL))
    with pytest.raises(shoal.ScenarioError, match=r"formation\.followers: must be >= 0"):
        expand_sweep([path], {"formation.followers": [1, -1]})
    with pytest.raises(shoal.ScenarioError, match="at most 100,000"):
        expand_sweep([path], {"seed": list(range(400))}, seeds=list(range(400)))


def test_a_sweep_on_a_local_cluster_of_two_workers_has_a_row_per_run(write_scenario, tmp_path):
    files = [str(write_scenario(MINIMAL)), str(write_scenario(WALLED_IN, "walled.toml"))]
    grid = {"formation.followers": [1, 2, 3], "controller.kind": ["fuzzy", "l-psi"]}
    specs = expand_sweep(files, grid)
    assert len(specs) == 12
    calls = []
    table = run_sweep(specs, tmp_path, workers=2, progress=lambda d, n: calls.append((d, n)))
    assert len(table) == 12 and sorted(table["run"]) == sorted(s.key for s in specs)
    assert calls[-1] == (12, 12)
    assert sorted(p.name for p in (tmp_path / "runs").iterdir()) == sorted(table["run"])
    for name in ("summary.parquet", "summary.csv", "summary.png"):
        assert (tmp_path / name).stat().st_size > 0
    pd.testing.assert_frame_equal(pd.read_parquet(tmp_path / "summary.parquet"), table)
    walled = table[table["source"].str.endswith("walled.toml")]
    assert (walled["status"] == "failed").all() and len(walled) == 6
    assert walled["error"].str.contains("cannot be reached from the start").all()
    for _, row in table[table["status"] != "failed"].iterrows():
        run = shoal.load_run(tmp_path / "runs" / row["run"])  # the row is its run's numbers
        assert run.scenario.formation.followers == row["formation.followers"]
        assert run.scenario.controller.kind == row["controller.kind"]
        assert row["mission_time"] == run.metrics.mission_time
        assert row["distance_error_rms"] == max(run.metrics.distance_error_rms)
        assert row["plan_length"] == run.plan.length
        assert row["planned_time"] == run.plan.planned_time > 0
    # in one process, one after another, a run gives the same row as on the cluster
    spec = next(s for s in specs if s.source == files[0])
    again = run_one(spec, str(tmp_path / "serial"))
    same = table.set_index("run").loc[spec.key]
    assert again["mission_time"] == same["mission_time"] and not again["reused"]


def _count(folder, name):
    return sum(1 for p in folder.glob(f"*/{name}"))


def test_a_sweep_killed_mid_way_and_started_again_runs_each_run_exactly_once(tmp_path):
    out = tmp_path / "sweep"
    command = [
        sys.executable, "-m", "shoal", "sweep", "spur", "--grid", "formation.followers=1,2,3,4",
        "--seeds", "0-3", "--out", str(out), "--workers", "2",
    ]  # fmt: skip
    process = subprocess.Popen(
        command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True
    )
    deadline = time.monotonic() + 300
    while _count(out / "runs", "result.json") < 3 and time.monotonic() < deadline:
        assert process.poll() is None, "the sweep ended before it could be killed"
        time.sleep(0.02)
    os.killpg(process.pid, signal.SIGKILL)  # the client, its scheduler and its workers
    process.wait()
    done_before = _count(out / "runs", "result.json")
    assert 3 <= done_before < 16
    result = run_cli(*command[3:])
    assert result.returncode == 0, result.stderr
    assert f"16 runs ({done_before} done before, {16 - done_before} run now)" in result.stdout
    table = pd.read_parquet(out / "summary.parquet")
    assert len(table) == 16 and table["run"].is_unique
    assert int(table["reused"].sum()) == done_before
    assert sorted(p.name for p in (out / "runs").iterdir()) == sorted(table["run"])
    assert _count(out / "runs", "result.json") == 16
    assert (table["status"] == "completed").all()


def test_readme_studies_example_runs(tmp_path, monkeypatch):
    import shutil
    from pathlib import Path

    repo = Path(__file__).resolve().parents[1]
    shutil.copytree(repo / "examples", tmp_path / "examples")
    monkeypatch.chdir(tmp_path)
    section = (repo / "README.md").read_text().split("## Studies", 1)[1]
    code = section.split("```python", 1)[1].split("```", 1)[0]
    namespace: dict[str, object] = {}
    exec(compile(code, "README.md", "exec"), namespace)
    table = namespace["table"]
    assert isinstance(table, pd.DataFrame) and len(table) == 16
    assert (table["status"] == "completed").all()
    run = namespace["run"]
    assert isinstance(run, shoal.Run) and run.status == "completed"


def test_a_sweep_runs_on_an_existing_cluster_by_its_address(tmp_path):
    import logging

    from distributed import LocalCluster

    specs = expand_sweep(["spur"], {"formation.followers": [1, 2]})
    with LocalCluster(
        n_workers=1, processes=True, dashboard_address=":0", silence_logs=logging.ERROR
    ) as cluster:
        table = run_sweep(specs, tmp_path, scheduler=cluster.scheduler_address)
        assert cluster.scheduler_address.startswith("tcp://")
    assert len(table) == 2 and (table["status"] == "completed").all()
    assert not table["reused"].any()


def test_an_address_with_no_scheduler_is_one_line(tmp_path):
    specs = expand_sweep(["spur"], {})
    with pytest.raises(shoal.ShoalError, match=r"--scheduler tcp://127\.0\.0\.1:9: cannot connect"):
        run_sweep(specs, tmp_path, scheduler="tcp://127.0.0.1:9")
