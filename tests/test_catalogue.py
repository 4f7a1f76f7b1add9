"""The catalogue of bad and extreme inputs (issue 15), each through the real command line in a
subprocess: bad input is one line on stderr, exit 2, no traceback and nothing written; inputs
that used to give wrong results now give right ones, without a word on stderr."""

from __future__ import annotations

from pathlib import Path

import pytest

from conftest import MINIMAL, run_cli

#: What shoal says on stderr, once, when it compiles its kernels (not an error).
COMPILING = "shoal: compiling kernels (once: they are cached for later runs) ..."
WORLD = "[world]\nbounds = [0.0, 0.0, 10.0, 10.0]\n"
ONE_TARGET = "[mission]\nstart = [1.0, 1.0]\ntargets = [[9.0, 9.0]]\n"


def _circles(count: int) -> str:
    items = ", ".join(
        f'{{ shape = "circle", center = [{1.5 + 0.02 * k:.2f}, 5.0], radius = 0.005 }}'
        for k in range(count)
    )
    return f"[world]\nbounds = [0.0, 0.0, 10.0, 10.0]\nobstacles = [{items}]\n" + ONE_TARGET


REFUSED = [  # (id, command, scenario text, words in the one line)
    (
        "cruise-gear-at-rest",
        "run",
        MINIMAL + "[fish]\nspeed_gears = [" + "0, " * 15 + "0.3]\n",
        ["simulation.leader_gear", "speed 0"],
    ),
    (
        "grid-terabytes",
        "plan",
        MINIMAL + '[planner]\nlegs = "grid-aco"\n[planner.grid]\nresolution = 1e-6\n',
        ["planner.grid.resolution", "nodes", "at most 4,000,000"],
    ),
    (
        "max-time-terabytes",
        "run",
        MINIMAL + "[simulation]\nmax_time = 9e6\ndt = 0.001\n",
        ["simulation.max_time", "GiB", "at most 2 GiB"],
    ),
    (
        "followers-30000",
        "run",
        MINIMAL + "[formation]\nfollowers = 30000\n",
        ["formation.followers", "<= 5,000"],
    ),
    (
        "circle-segments-hang",
        "plan",
        MINIMAL + "[planner]\ncircle_segments = 1000000\n",
        ["planner.circle_segments", "<= 1,024"],
    ),
    (
        "many-circles-hang",
        "plan",
        _circles(400),
        ["planner.legs", "12,800 corners", "at most 10,000"],
    ),
    (
        "colony-iterations-hang",
        "plan",
        MINIMAL + "[planner.colony]\niterations = 10000000\n",
        ["planner.colony.iterations", "<= 100,000"],
    ),
    (
        "colony-walks",
        "plan",
        MINIMAL + "[planner.colony]\nants = 5000\niterations = 5000\n",
        ["planner.colony.iterations", "25,000,000 ant walks", "at most 10,000,000"],
    ),
    (
        "fuzzy-resolution-hang",
        "run",
        MINIMAL + "[controller]\nresolution = 10000000\n",
        ["controller.resolution", "<= 10,001"],
    ),
    (
        "max-speed-1e308",
        "run",
        MINIMAL + "[fish]\nmax_speed = 1e308\n",
        ["fish.max_speed", "<= 10"],
    ),
    (
        "target-radius-1000",
        "run",
        MINIMAL + "[simulation]\ntarget_radius = 1000\n",
        ["simulation.target_radius", "takes in two mission points"],
    ),
    (
        "obstacle-outside",
        "plan",
        MINIMAL.replace("[5.0, 5.0]", "[50.0, 50.0]"),
        ["world.obstacles", "outside the world"],
    ),
    (
        "bounds-1e308",
        "plan",
        MINIMAL.replace("[0.0, 0.0, 10.0, 10.0]", "[-1e308, -1e308, 1e308, 1e308]"),
        ["world.bounds", "at most 100000 m"],
    ),
    (
        "exact-17-targets",
        "plan",
        WORLD
        + "[mission]\nstart = [1.0, 1.0]\ntargets = ["
        + ", ".join(f"[{1 + 0.5 * (k % 16)}, {3 + 0.5 * (k // 16)}]" for k in range(17))
        + ']\n[planner]\norder = "exact"\n',
        ["planner.order", "at most 16 mission points, got 18"],
    ),
    (
        "lookahead-beyond-the-water",
        "plan",
        MINIMAL + "[simulation]\nlookahead = 1e6\n",
        ["simulation.lookahead", "more than the water's size"],
    ),
    (
        "missing-shape",
        "validate",
        MINIMAL.replace('shape = "circle", ', ""),
        ["world.obstacles[0].shape", "needs a shape"],
    ),
    (
        "first-slot-reference",
        "validate",
        MINIMAL + '[formation]\nshape = "custom"\nslots = '
        "[{ distance = 1.0, bearing = 180.0, reference = 1 }]\n",
        ["formation.slots[0].reference", "leader (0), got 1"],
    ),
    (
        "no-room-at-start",
        "run",
        "[world]\nbounds = [0.0, 0.0, 3.0, 3.0]\n[mission]\nstart = "
        '[1.5, 1.5]\ntargets = [[2.5, 2.5]]\n[formation]\nshape = "line"\nfollowers = 200\n',
        ["formation: follower", "no place to wait"],
    ),
]


@pytest.mark.parametrize(
    ("command", "text", "words"), [pytest.param(*case[1:], id=case[0]) for case in REFUSED]
)
def test_bad_input_is_one_line_exit_2_and_nothing_written(tmp_path, command, text, words):
    path = tmp_path / "scenario.toml"
    path.write_text(text)
    out = tmp_path / "out"
    extra = [] if command == "validate" else ["--out", str(out)]
    result = run_cli(command, str(path), *extra)
    assert result.returncode == 2, result.stderr
    errors = [line for line in result.stderr.splitlines() if line != COMPILING]
    assert len(errors) == 1 and errors[0].startswith(f"shoal: error: {path}: "), result.stderr
    for word in words:
        assert word in errors[0], errors[0]
    assert not out.exists() or not any(out.iterdir())  # nothing written


RIGHT_NOW = [  # (id, command, scenario text, words in stdout)
    (
        "target-at-start",
        "plan",
        WORLD + "[mission]\nstart = [1.0, 1.0]\ntargets = [[1.0, 1.0]]\n",
        ["exact optimum: 0 m", "gap 0.00%"],
    ),
    (
        "duplicate-targets",
        "plan",
        WORLD + "[mission]\nstart = [1.0, 1.0]\ntargets = [[9.0, 9.0], [9.0, 9.0]]\n",
        ["gap 0.00%"],
    ),
    (
        "line-outside-the-walls",
        "run",
        "[world]\nbounds = [0.0, 0.0, 20.0, 10.0]\n[mission]\n"
        'start = [2.0, 5.0]\ntargets = [[18.0, 5.0]]\n[formation]\nshape = "line"\nfollowers = 4\n'
        "spacing = 5.0\n",
        ["simulation: completed", "0 collisions"],
    ),
]


@pytest.mark.parametrize(
    ("command", "text", "words"), [pytest.param(*case[1:], id=case[0]) for case in RIGHT_NOW]
)
def test_inputs_that_gave_wrong_results_give_right_ones(tmp_path, command, text, words):
    path = tmp_path / "scenario.toml"
    path.write_text(text)
    result = run_cli(command, str(path), "--out", str(tmp_path / "out"))
    assert result.returncode == 0, result.stderr
    assert result.stderr.replace(COMPILING + "\n", "") == "", result.stderr  # no warning
    for word in words:
        assert word in result.stdout, result.stdout


def test_a_byte_order_mark_is_no_error(tmp_path):
    path = tmp_path / "bom.toml"
    path.write_bytes(b"\xef\xbb\xbf" + (WORLD + ONE_TARGET).encode())
    result = run_cli("validate", str(path))
    assert result.returncode == 0 and result.stderr == "", result.stderr


OUTPUTS = [
    pytest.param(lambda tmp: tmp / "a-file", "it is not a folder", id="a-file"),
    pytest.param(lambda tmp: Path("/dev/null"), "it is not a folder", id="dev-null"),
    pytest.param(lambda tmp: Path("/proc/shoal-out"), "cannot write results there", id="proc"),
    pytest.param(lambda tmp: Path("/sys/kernel/shoal"), "cannot write results there", id="sys"),
]


@pytest.mark.parametrize("command", ["plan", "run", "paper"])
@pytest.mark.parametrize(("where", "reason"), OUTPUTS)
def test_an_output_folder_that_cannot_be_written_is_one_line_before_any_work(
    tmp_path, command, where, reason
):
    (tmp_path / "a-file").write_text("kept\n")
    out = where(tmp_path)
    path = tmp_path / "scenario.toml"
    path.write_text(WORLD + ONE_TARGET)
    scenario = [] if command == "paper" else [str(path)]
    result = run_cli(command, *scenario, "--out", str(out))
    assert result.returncode == 2, result.stderr
    lines = result.stderr.strip().splitlines()
    assert lines == [lines[-1]] and lines[-1].startswith(f"shoal: error: {out}: "), result.stderr
    assert reason in lines[-1] and result.stdout == ""  # no work was done
    assert (tmp_path / "a-file").read_text() == "kept\n"


def test_a_folder_in_place_of_a_result_file_is_one_line(tmp_path):
    (tmp_path / "plan.json").mkdir()
    path = tmp_path / "scenario.toml"
    path.write_text(WORLD + ONE_TARGET)
    result = run_cli("plan", str(path), "--out", str(tmp_path))
    assert result.returncode == 2
    assert "plan.json: cannot write it: a folder of that name is there" in result.stderr


@pytest.mark.parametrize("max_time", [None, 5.0, 1e4])
def test_a_time_limit_shorter_than_the_plan_is_told_before_the_run(tmp_path, max_time):
    """``shoal run`` warns, before simulating, when the given ``max_time`` cannot see the
    mission through at cruise speed (the planned time), and says nothing otherwise."""
    from shoal import load_scenario, plan
    from shoal.cli import short_time_limit

    limit = "" if max_time is None else f"[simulation]\nmax_time = {max_time}\n"
    path = tmp_path / "s.toml"
    path.write_text(MINIMAL + limit)
    scenario = load_scenario(path)
    tour = plan(scenario)
    warning = short_time_limit(scenario, tour)
    if max_time is not None and max_time < tour.planned_time:
        assert warning is not None
        assert f"max_time = {max_time:g} s" in warning and f"{tour.planned_time:.4g} s" in warning
    else:
        assert warning is None
