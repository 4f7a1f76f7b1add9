"""`shoal paper`: every file, non-blank images, no collision, a best length that never rises."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from conftest import EXAMPLES, REPO, run_cli
from shoal.errors import ShoalError
from shoal.paper import run_paper

FILES = [
    "fig10_trajectory.png",
    "fig11_mean_length.png",
    "fig12_best_length.png",
    "fig13_speed_gear.png",
    "fig14_direction_gear.png",
    "supplement_grid_walks.png",
    "follower_errors.png",
    "formation.gif",
    "result.json",
    "report.md",
    "replay.html",
    "trajectory.csv",
]


def _not_blank(path: Path) -> bool:
    with Image.open(path) as image:
        pixels = np.asarray(image.convert("L"), dtype=float)
    # a real figure has ink: many pixels far from the background, and varied rows
    return pixels.std() > 10 and (np.abs(pixels - np.median(pixels)) > 60).mean() > 0.005


def test_shoal_paper_writes_everything(tmp_path):
    out = tmp_path / "paper"
    result = run_cli("paper", "--out", str(out), "--frames", "8")
    assert result.returncode == 0, result.stdout + result.stderr
    for name in FILES:
        assert (out / name).exists(), name
    for name in FILES[:8]:
        assert _not_blank(out / name), name
    with Image.open(out / "formation.gif") as gif:
        assert gif.n_frames == 8
    data = json.loads((out / "result.json").read_text())
    assert data["simulation"]["status"] == "completed"
    assert data["simulation"]["metrics"]["collisions"] == 0
    numbers = json.loads((out / "numbers.json").read_text())
    # Fig. 11-12 are the order colony's: 50 iterations of 12 ants over the targets, tours
    # measured along the plan's legs; its best is the plan's tour
    best = np.asarray(numbers["history"]["best"])
    mean = np.asarray(numbers["history"]["mean"])
    assert len(best) == 50 and np.all(np.diff(best) <= 1e-12)
    assert np.all(mean >= best - 1e-9)  # no iteration's mean below the best so far
    planner = numbers["paper_planner"]
    assert best[-1] == planner["tour_best"] == pytest.approx(planner["length"], abs=1e-6)
    assert planner["tour_mean_first"] == mean[0] and planner["tour_best_iteration"] >= 1
    walks = numbers["walk_history"]  # another colony: walks on the grid, before smoothing
    assert walks["mean"][-1] > 2 * best[-1] and walks["best"][-1] > best[-1]
    episodes = numbers["bearing_episodes"]
    assert abs(episodes["max_deg"]) == pytest.approx(numbers["fuzzy"]["bearing_error_max"][0])
    if episodes["episodes"]:  # the follower was on the wrong side of its reference for a while
        assert episodes["rms_deg_outside"] < episodes["rms_deg"]
    else:
        assert episodes["rms_deg_outside"] == episodes["rms_deg"]
        assert np.abs(episodes["max_deg"]) <= 90.0
    assert np.all(np.diff(data["plan"]["history"]["best"]) <= 1e-12)
    assert numbers["default_planner"]["gap_percent"] <= 1.0
    report = (out / "report.md").read_text()
    assert "| collisions | 0 | 0 |" in report
    assert "41" in report and "49" in report  # the paper's numbers beside shoal's
    assert "## The follower's errors" in report and "wrong side of its reference" in report
    assert f"{abs(episodes['max_deg']):.0f} deg at t = {episodes['max_time']:.1f} s" in report
    assert ("never on the wrong side" in report) == (not episodes["episodes"])


def test_builtin_scenario_is_the_shipped_example():
    builtin = REPO / "src" / "shoal" / "data" / "paper_2013.toml"
    assert builtin.read_text() == (EXAMPLES / "paper_2013.toml").read_text()


def test_plan_names_each_colony_and_its_own_iteration(tmp_path):
    import shoal

    scenario = shoal.load_scenario(EXAMPLES / "paper_2013.toml")
    tour = shoal.plan(scenario)
    walks = tour.walk_history()
    assert walks is not None
    settled = int(np.argmax(walks[1] <= walks[1][-1] + 1e-9)) + 1
    result = run_cli("plan", str(EXAMPLES / "paper_2013.toml"), "--out", str(tmp_path))
    assert result.returncode == 0, result.stderr
    assert (
        f"order colony (ant-system, over the targets): best tour found at iteration "
        f"{tour.tour.best_iteration} of 50" in result.stdout
    )
    assert (
        f"leg colonies (grid-aco, on the grid): best walks along the tour settled at iteration "
        f"{settled} of 50" in result.stdout
    )


@pytest.mark.parametrize("frames", ["0", "5001"])
def test_paper_frames_out_of_range_is_one_line_before_any_work(tmp_path, frames):
    """`shoal paper --frames 0` planned, simulated and drew every figure, then raised a
    ValueError traceback from the animation (drawn last), exit 1."""
    out = tmp_path / "paper"
    result = run_cli("paper", "--frames", frames, "--out", str(out))
    assert result.returncode == 2
    assert result.stderr.strip() == f"shoal: error: --frames must be 2..5000, got {frames}"
    assert not out.exists()
    with pytest.raises(ShoalError, match=f"frames must be 2..5000, got {frames}"):
        run_paper(out, frames=int(frames))
    assert not out.exists()


@pytest.mark.parametrize("cores", [1, 2])
def test_a_job_started_in_the_background_writes_its_file_or_raises_here(
    tmp_path, monkeypatch, cores
):
    """``shoal.paper._start_in_background`` (the animation, in a forked process where a second
    core is free, else at once): once waited for, the job's file is there with what it wrote,
    and a job that fails raises its own error here, whichever way it ran."""
    import os

    import shoal.paper as paper

    monkeypatch.setattr(paper, "usable_cores", lambda: cores)
    target = tmp_path / "written.txt"

    def write() -> None:
        target.write_text(f"written by {os.getpid()}")

    wait = paper._start_in_background(write)
    wait()
    assert target.read_text().startswith("written by ")
    forked = target.read_text() != f"written by {os.getpid()}"
    assert forked == (cores > 1 and "fork" in paper.multiprocessing.get_all_start_methods())

    def fail() -> None:
        raise ValueError("the job's own error")

    with pytest.raises(ValueError, match="the job's own error"):
        paper._start_in_background(fail)()
