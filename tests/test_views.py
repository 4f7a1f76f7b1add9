"""Seeing a run (issue 13): figures checked by what they hold, not by file sizes: a legend
entry per fish off the data, snapshots at round times, gears of every follower on whole
gears, the formats and resolutions asked for; the animation's frames, fish never smaller than
their least size, targets marked once reached; `plan` draws its plan."""

from __future__ import annotations

import json

import matplotlib
import numpy as np
import pytest
from PIL import Image

import shoal
from conftest import MINIMAL, run_cli
from shoal.plotting import (
    animate,
    fish_colours,
    fish_outline,
    plot_errors,
    plot_school_gears,
    plot_trajectories,
    snapshot_steps,
)
from shoal.plotting.animation import target_reach_times
from shoal.results import save_animation, save_video, video_encoder

matplotlib.use("Agg")


@pytest.fixture(scope="module")
def school_run():
    """Five fish on the minimal scenario, planned and simulated once for the module."""
    path_text = MINIMAL + '[formation]\nshape = "wedge"\nfollowers = 4\n'
    scenario = shoal.scenario_from_dict(__import__("tomllib").loads(path_text), "minimal")
    tour = shoal.plan(scenario)
    return scenario, tour, shoal.simulate(scenario, tour)


def _legend_texts(figure):
    legend = figure.axes[0].get_legend()
    return legend, [t.get_text() for t in legend.get_texts()]


def test_the_trajectory_figure_has_a_legend_entry_per_fish_outside_the_axes(school_run):
    scenario, tour, result = school_run
    figure = plot_trajectories(scenario, tour, result)
    legend, texts = _legend_texts(figure)
    fish = [t for t in texts if t.startswith(("leader", "follower"))]
    assert fish == ["leader", "follower 1", "follower 2", "follower 3", "follower 4"]
    figure.canvas.draw()
    box = legend.get_window_extent()
    axes_box = figure.axes[0].get_window_extent()
    assert box.x0 >= axes_box.x1  # right of the axes: over no data
    colours = [line.get_color() for line in figure.axes[0].get_lines()[1:]]
    assert len(set(colours)) == 5 and colours == fish_colours(5)


def test_a_big_school_shares_one_legend_entry_for_its_followers():
    assert len(set(fish_colours(40))) == 40  # still a colour per fish
    scenario = shoal.scenario_from_dict(
        __import__("tomllib").loads(MINIMAL + "[formation]\nfollowers = 14\nspacing = 0.5\n")
    )
    tour = shoal.plan(scenario)
    result = shoal.simulate(scenario, tour)
    _, texts = _legend_texts(plot_trajectories(scenario, tour, result))
    assert [t for t in texts if t.startswith(("leader", "follower"))] == [
        "leader",
        "followers 1-14",
    ]


def test_snapshots_are_taken_at_round_times_and_drawn_for_every_fish(school_run):
    scenario, tour, result = school_run
    steps = snapshot_steps(result.times, count=8)
    assert 5 <= len(steps) <= 12 and steps[0] == 0
    interval = result.times[steps[1]] - result.times[steps[0]]
    mantissa = interval / 10 ** np.floor(np.log10(interval))
    assert min(abs(mantissa - m) for m in (1, 2, 5, 10)) < 1e-6
    multiples = result.times[steps] / interval  # every snapshot at a whole multiple
    assert np.allclose(multiples, np.round(multiples), atol=1e-6)
    figure = plot_trajectories(scenario, tour, result, snapshots=8)
    patches = [p for p in figure.axes[0].patches if p.get_gid() == "snapshot"]
    assert len(patches) == len(steps) * 5
    labels = [t for t in figure.axes[0].texts if t.get_gid() == "snapshot-time"]
    assert [t.get_text() for t in labels] == [f"{result.times[k]:g} s" for k in steps]
    # each snapshot is the fish's outline where it was and as it headed, to scale
    size = max(result.fish.length, 0.015 * 10.0)
    for j in (0, 7, len(patches) - 1):
        k, i = steps[j // 5], j % 5
        expected = fish_outline(*result.poses[k, i], size)
        assert np.allclose(patches[j].get_xy()[: len(expected)], expected)


def test_gears_are_small_multiples_of_every_follower_on_whole_gears(school_run):
    _, _, result = school_run
    figure = plot_school_gears(result)
    assert len(figure.axes) == 2 * 4
    figure.canvas.draw()
    for ax in figure.axes:
        ticks = ax.get_yticks()
        assert np.allclose(ticks, np.round(ticks)) and len(ticks) <= 8
    labels = [ax.get_ylabel() for ax in figure.axes[::2]]
    assert labels == ["follower 1", "follower 2", "follower 3", "follower 4"]
    speeds = figure.axes[0].get_lines()[0].get_ydata()
    assert np.array_equal(speeds, result.speed_gears[:, 1])


def test_the_errors_figure_colours_each_follower_as_the_trajectory_does(school_run):
    _, _, result = school_run
    figure = plot_errors(result, "m")
    colours = [line.get_color() for line in figure.axes[0].get_lines()]
    assert colours == fish_colours(5)[1:]


def test_the_animation_marks_targets_reached_and_keeps_fish_visible(school_run):
    scenario, tour, result = school_run
    reach = target_reach_times(tour, result, len(scenario.mission.targets))
    assert np.isfinite(reach).all() and (reach > 0).all()
    movie = animate(scenario, tour, result, frames=12, min_fish_pixels=30.0, dpi=80)
    assert movie.frames == 12 and len(movie.times) == 12
    artists = movie.draw(0)
    reached = next(a for a in artists if a.get_gid() == "reached-targets")
    assert len(reached.get_offsets()) == 0  # at the start nothing is reached
    movie.figure.set_dpi(80)
    movie.figure.canvas.draw()
    body = next(a for a in movie.draw(11) if a.__class__.__name__ == "Polygon")
    pixels = movie.axes.transData.transform(body.get_xy())
    assert np.ptp(pixels, axis=0).max() >= 29.0  # at least the least size, in pixels
    assert len(reached.get_offsets()) == len(scenario.mission.targets)  # all, at the end
    assert "targets 2/2" in movie.draw(11)[-1].get_text()


def test_the_gif_and_the_mp4_hold_every_frame(school_run, tmp_path):
    scenario, tour, result = school_run
    save_animation(animate(scenario, tour, result, frames=9, dpi=60), tmp_path / "a.gif")
    with Image.open(tmp_path / "a.gif") as gif:
        assert gif.n_frames == 9
        size = gif.size
    encoder = video_encoder()
    assert encoder is not None, "imageio-ffmpeg is in the dev extra"
    save_video(animate(scenario, tour, result, frames=9, dpi=60), tmp_path / "a.mp4")
    import imageio_ffmpeg

    frames, _ = imageio_ffmpeg.count_frames_and_secs(str(tmp_path / "a.mp4"))
    assert frames == 9
    reader = imageio_ffmpeg.read_frames(str(tmp_path / "a.mp4"))
    meta = next(reader)
    reader.close()
    assert abs(meta["size"][0] - size[0]) <= 1 and abs(meta["size"][1] - size[1]) <= 1


@pytest.mark.parametrize("fmt", ["png", "pdf", "svg"])
def test_run_writes_figures_in_the_format_and_resolution_asked(write_scenario, tmp_path, fmt):
    path = write_scenario(MINIMAL)
    out = tmp_path / "out"
    result = run_cli("run", str(path), "--out", str(out), "--format", fmt, "--dpi", "50")
    assert result.returncode == 0, result.stderr
    magic = {"png": b"\x89PNG", "pdf": b"%PDF", "svg": b"<?xml"}[fmt]
    for name in ("trajectory", "errors", "gears"):
        assert (out / f"{name}.{fmt}").read_bytes()[:5].startswith(magic)
    if fmt == "png":
        with Image.open(out / "trajectory.png") as image:
            assert image.size == (450, 250)  # 9 x 5 inches at 50 dpi
    others = {"png", "pdf", "svg"} - {fmt}
    assert not [p for p in out.iterdir() if p.suffix[1:] in others]


def test_run_animate_writes_the_animation(write_scenario, tmp_path):
    out = tmp_path / "out"
    result = run_cli(
        "run", str(write_scenario(MINIMAL)), "--out", str(out), "--animate", "--frames", "6"
    )
    assert result.returncode == 0, result.stderr
    with Image.open(out / "formation.gif") as gif:
        assert gif.n_frames == 6
    assert (out / "formation.mp4").stat().st_size > 0
    assert json.loads((out / "result.json").read_text())["simulation"]["status"] == "completed"


def test_plan_draws_its_plan(write_scenario, tmp_path):
    result = run_cli("plan", str(write_scenario(MINIMAL)), "--out", str(tmp_path), "--dpi", "40")
    assert result.returncode == 0, result.stderr
    with Image.open(tmp_path / "plan.png") as image:
        assert image.size == (320, 200)  # 8 x 5 inches at 40 dpi
        pixels = np.asarray(image.convert("L"))
    assert (pixels < 100).mean() > 0.002  # ink: walls, obstacles, the plan


@pytest.mark.parametrize(
    ("arguments", "words"),
    [
        (["--dpi", "5"], "--dpi must be 20..600, got 5"),
        (["--dpi", "100000"], "--dpi must be 20..600"),
        (["--animate", "--frames", "1"], "--frames must be 2..5000, got 1"),
    ],
)
def test_bad_picture_options_are_one_line_before_any_work(
    write_scenario, tmp_path, arguments, words
):
    out = tmp_path / "out"
    result = run_cli("run", str(write_scenario(MINIMAL)), "--out", str(out), *arguments)
    assert result.returncode == 2
    errors = [line for line in result.stderr.splitlines() if "compiling" not in line]
    assert errors == [f"shoal: error: {words}"] or (len(errors) == 1 and words in errors[0])
    assert not out.exists()
