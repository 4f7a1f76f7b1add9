"""``shoal view``: one self-contained ``replay.html`` per run, its data checked against the
run's trajectory, its size within bounds, and the page itself driven in a real browser
(Debian's chromium through Playwright): no console error, no request beyond the file, the
fish drawn where ``trajectory.csv`` puts them at three times, visible in a screenshot, gears
on hover, play and pause."""

from __future__ import annotations

import json
import os
import re
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from PIL import Image

import shoal
from conftest import EXAMPLES, MINIMAL, run_cli
from shoal.replay import replay_data, replay_html

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
BROWSER_FLAGS = [
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    """A three-fish run and its replay, made through the command line."""
    folder = tmp_path_factory.mktemp("replay")
    scenario = folder / "scenario.toml"
    scenario.write_text(MINIMAL)
    out = folder / "run"
    made = run_cli("run", str(scenario), "--out", str(out), "--set", "formation.followers=2")
    assert made.returncode == 0, made.stderr
    viewed = run_cli("view", str(out))
    assert viewed.returncode == 0, viewed.stderr
    assert f"wrote {out / 'replay.html'}" in viewed.stdout
    return out


def _data(page_text: str) -> dict:
    block = re.search(
        r'<script id="shoal-data" type="application/json">(.*?)</script>', page_text, re.S
    )
    assert block is not None
    return json.loads(block.group(1))


def test_the_page_holds_the_runs_data_to_a_ten_thousandth_of_the_water(run_dir):
    data = _data((run_dir / "replay.html").read_text())
    table = pd.read_parquet(run_dir / "trajectory.parquet")
    n = 3
    steps = len(table) // n
    assert data["every"] == 1 and len(data["times"]) == steps and len(data["x"]) == n
    x = table["x"].to_numpy().reshape(steps, n).T
    assert np.abs(np.asarray(data["x"]) - x).max() <= 0.5e-3 + 1e-12  # 10 m water: 3 decimals
    gears = table["speed_gear"].to_numpy().reshape(steps, n).T
    assert np.array_equal(np.asarray(data["speed_gear"]), gears)
    assert all(v is None for v in data["distance_error"][0])  # the leader has no slot
    assert data["reach"][0] is not None and data["colours"] == shoal.plotting.fish_colours(3)


def test_the_page_loads_nothing_from_anywhere(run_dir):
    text = (run_dir / "replay.html").read_text()
    assert not re.search(r"\b(src|href)\s*=", text)
    assert "http://" not in text and "https://" not in text
    assert "<link" not in text and "import(" not in text


def test_a_long_run_is_shown_every_kth_step_with_its_last(run_dir, monkeypatch):
    import shoal.replay as replay

    run = shoal.load_run(run_dir)
    monkeypatch.setattr(replay, "MAX_FISH_SAMPLES", 900)
    data = replay_data(run)
    steps = len(run.trajectory) // 3
    every = data["every"]
    assert every == int(np.ceil(steps * 3 / 900))
    assert data["times"][-1] == pytest.approx(run.trajectory["t"].iloc[-1], abs=1e-3)
    assert data["times"][1] - data["times"][0] == pytest.approx(0.1 * every, abs=1e-6)
    assert len(data["times"]) * 3 <= 900 + 3


def test_pages_are_small_enough(tmp_path):
    # the paper's run: at most 2 MB; ten fish for 3000 steps: at most 5 MB
    paper = tmp_path / "paper"
    assert run_cli("run", str(EXAMPLES / "paper_2013.toml"), "--out", str(paper)).returncode == 0
    school = tmp_path / "school"
    made = run_cli(
        "run", str(EXAMPLES / "harbour.toml"), "--out", str(school),
        "--set", "formation.followers=9", "--set", "simulation.max_time=300",
    )  # fmt: skip
    assert made.returncode in (0, 1), made.stderr  # a mission cut short still writes its run
    run = shoal.load_run(school)
    assert len(run.trajectory) >= 10 * 3000
    for folder, limit in ((paper, 2e6), (school, 5e6)):
        size = len(replay_html(shoal.load_run(folder)).encode())
        assert size <= limit, (folder.name, size)


def test_view_of_a_folder_that_holds_no_run_is_one_line(tmp_path):
    result = run_cli("view", str(tmp_path))
    assert result.returncode == 2
    assert result.stderr.strip().splitlines()[-1].startswith(f"shoal: error: {tmp_path}")
    assert not (tmp_path / "replay.html").exists()


# --- in a real browser ------------------------------------------------------------------------


@pytest.fixture(scope="module")
def browser():
    if CHROMIUM is None:
        message = "browser tests need Debian's chromium: apt-get install chromium (.ci/run does)"
        if os.environ.get("SHOAL_REQUIRE_BROWSER"):
            pytest.fail(message)
        pytest.skip(message)
    playwright = pytest.importorskip("playwright.sync_api", reason="pip install -e '.[dev]'")
    with playwright.sync_playwright() as driver:
        chromium = driver.chromium.launch(executable_path=CHROMIUM, args=BROWSER_FLAGS)
        yield chromium
        chromium.close()


@pytest.fixture
def page(browser, run_dir):
    page = browser.new_page(viewport={"width": 1100, "height": 900}, device_scale_factor=1)
    problems: list[str] = []
    requests: list[str] = []
    page.on(
        "console", lambda m: problems.append(m.text) if m.type in ("error", "warning") else None
    )
    page.on("pageerror", lambda error: problems.append(str(error)))
    page.on("request", lambda request: requests.append(request.url))
    url = (run_dir / "replay.html").as_uri()
    page.goto(url)
    page.wait_for_function("window.shoalReplay && window.shoalReplay.ready === true")
    yield page
    assert problems == [], problems
    assert requests == [url], requests  # nothing but the file itself
    page.close()


def _rows_at(run_dir: Path, t: float) -> pd.DataFrame:
    csv = pd.read_csv(run_dir / "trajectory.csv")
    rows = csv[np.isclose(csv["t"], t, atol=1e-6)].sort_values("fish")
    assert len(rows) == 3
    return rows


def _fish_pixels_seen(shot: np.ndarray, point, colour: str, reach: int) -> int:
    target = np.array([int(colour[k : k + 2], 16) for k in (1, 3, 5)], dtype=float)
    x, y = (round(v) for v in point)
    window = shot[max(0, y - reach) : y + reach + 1, max(0, x - reach) : x + reach + 1, :3]
    return int((np.abs(window.astype(float) - target).sum(axis=2) < 40).sum())


def test_the_fish_stand_where_the_trajectory_says_at_three_times(page, run_dir, tmp_path):
    samples = page.evaluate("shoalReplay.samples")
    colours = page.evaluate("shoalReplay.colours")
    earlier = None
    for fraction in (0.2, 0.5, 0.85):
        index = round(fraction * (samples - 1))
        page.locator("#slider").fill(str(index))  # moved as a user moves it
        assert page.evaluate("shoalReplay.frame()") == index
        t = page.evaluate("shoalReplay.time()")
        assert page.locator("#clock").inner_text().startswith(f"t = {t:.1f} s")
        rows = _rows_at(run_dir, t)
        drawn = np.asarray(page.evaluate("shoalReplay.fishWorld()"))
        assert np.allclose(drawn[:, 0], rows["x"], atol=1e-3)
        assert np.allclose(drawn[:, 1], rows["y"], atol=1e-3)
        assert np.allclose(drawn[:, 2], rows["heading"], atol=0.01)
        pixels = page.evaluate("shoalReplay.fishPixels()")
        page.locator("#map").screenshot(path=str(tmp_path / "map.png"))
        shot = np.asarray(Image.open(tmp_path / "map.png").convert("RGB"))
        for point, colour in zip(pixels, colours, strict=True):
            assert _fish_pixels_seen(shot, point, colour, 3) >= 4, (fraction, point, colour)
        if earlier is not None:  # where the leader was before, it is no longer drawn
            before = earlier[0]
            if min(np.hypot(*(np.asarray(p) - before)) for p in pixels) > 30:
                assert _fish_pixels_seen(shot, before, colours[0], 2) == 0
        earlier = pixels


def test_a_fish_shows_its_gears_and_errors_on_hover(page):
    page.locator("#slider").fill(str(page.evaluate("Math.round(shoalReplay.samples / 2)")))
    box = page.locator("#map").bounding_box()
    x, y = page.evaluate("shoalReplay.fishPixels()")[1]
    page.mouse.move(box["x"] + x, box["y"] + y)
    tooltip = page.locator("#tooltip")
    assert tooltip.is_visible()
    text = tooltip.inner_text()
    assert text.startswith("follower 1") and "speed gear" in text and "psi - psi_d" in text
    page.mouse.move(box["x"] + 2, box["y"] + 2)
    assert not tooltip.is_visible()


def test_play_moves_time_on_and_pause_holds_it(page):
    page.locator("#slider").fill("0")
    page.locator("#play").click()
    page.wait_for_function("shoalReplay.frame() > 5")
    page.locator("#play").click()
    held = page.evaluate("shoalReplay.frame()")
    assert not page.evaluate("shoalReplay.playing()")
    page.wait_for_timeout(300)
    assert page.evaluate("shoalReplay.frame()") == held
    assert page.locator("#play").inner_text() == "Play"
