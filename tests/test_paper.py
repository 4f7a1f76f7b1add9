"""`shoal paper`: every file, non-blank images, no collision, a best length that never rises."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from PIL import Image

from conftest import EXAMPLES, REPO, run_cli

FILES = [
    "fig10_trajectory.png",
    "fig11_mean_length.png",
    "fig12_best_length.png",
    "fig13_speed_gear.png",
    "fig14_direction_gear.png",
    "formation.gif",
    "result.json",
    "report.md",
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
    for name in FILES[:6]:
        assert _not_blank(out / name), name
    with Image.open(out / "formation.gif") as gif:
        assert gif.n_frames == 8
    data = json.loads((out / "result.json").read_text())
    assert data["simulation"]["status"] == "completed"
    assert data["simulation"]["metrics"]["collisions"] == 0
    numbers = json.loads((out / "numbers.json").read_text())
    best = np.asarray(numbers["history"]["best"])
    assert len(best) == 50 and np.all(np.diff(best) <= 1e-12)
    assert np.all(np.diff(data["plan"]["history"]["best"]) <= 1e-12)
    assert numbers["default_planner"]["gap_percent"] <= 1.0
    report = (out / "report.md").read_text()
    assert "| collisions | 0 | 0 |" in report
    assert "41" in report and "49" in report  # the paper's numbers beside shoal's


def test_builtin_scenario_is_the_shipped_example():
    builtin = REPO / "src" / "shoal" / "data" / "paper_2013.toml"
    assert builtin.read_text() == (EXAMPLES / "paper_2013.toml").read_text()
