"""A run's results: writing ``result.json``, the trajectory (CSV and Parquet) and the figures,
atomically, and reading them back (:func:`load_run`).

Units, one per kind of quantity, in every file: lengths in the scenario's unit
(``world.unit``), times in seconds, angles in degrees, speeds in units per second, turn rates
in degrees per second, gears as integers. ``result.json`` says so under ``"units"``, and the
Parquet file carries the same in its schema's metadata (key ``shoal.units``).
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from .errors import ShoalError, check_argument
from .io import atomic_path, write_json
from .metrics import Metrics, formation_errors
from .planning import Plan
from .plotting import Animation
from .scenario import Scenario, scenario_from_dict, scenario_to_dict
from .sim import SimulationResult
from .version import __version__

if TYPE_CHECKING:
    import pandas as pd


__all__ = [
    "FIGURE_FORMATS",
    "Run",
    "Views",
    "load_run",
    "result_dict",
    "result_units",
    "run_files",
    "save_animation",
    "save_figure",
    "save_video",
    "trajectory_table",
    "video_encoder",
    "write_run",
    "write_trajectory",
]

#: The trajectory's columns and the unit of each (``{length}`` is the scenario's unit).
TRAJECTORY_UNITS = {
    "t": "s",
    "fish": "index (0 = the leader)",
    "x": "{length}",
    "y": "{length}",
    "heading": "deg",
    "speed": "{length}/s",
    "turn_rate": "deg/s",
    "speed_gear": "gear",
    "direction_gear": "gear",
    "distance_error": "{length}",
    "bearing_error": "deg",
}

#: The unit of each of the metrics (:class:`~shoal.metrics.Metrics`).
METRIC_UNITS = {
    "mission_time": "s",
    "distance_error_rms": "{length}",
    "distance_error_rms_settled": "{length}",
    "distance_error_max": "{length}",
    "bearing_error_rms": "deg",
    "bearing_error_rms_settled": "deg",
    "bearing_error_max": "deg",
    "settling_time": "s",
    "min_obstacle_clearance": "{length}",
    "min_fish_separation": "{length}",
    "distance_swum": "{length}",
    "gear_changes": "count",
    "gear_jumps": "count",
    "guard_interventions": "count",
    "collisions": "count",
    "slot_error_rms": "{length}",
    "slot_error_rms_open": "{length}",
    "slot_error_max": "{length}",
}

#: The unit of the plan's quantities.
PLAN_UNITS = {
    "waypoints": "{length}",
    "length": "{length}",
    "min_clearance": "{length}",
    "optimum": "{length}",
    "gap_percent": "%",
    "legs.lengths": "{length}",
    "history": "{length}",
    "seconds": "s (wall clock)",
}


def result_units(length_unit: str) -> dict[str, Any]:
    """The units of every quantity in a run's files, with the scenario's length unit filled in."""

    def fill(table: dict[str, str]) -> dict[str, str]:
        return {key: unit.format(length=length_unit) for key, unit in table.items()}

    return {
        "trajectory": fill(TRAJECTORY_UNITS),
        "metrics": fill(METRIC_UNITS),
        "plan": fill(PLAN_UNITS),
        "target_times": "s",
        "collisions.time": "s",
    }


def result_dict(
    scenario: Scenario, plan: Plan, result: SimulationResult, metrics: Metrics
) -> dict[str, Any]:
    """Everything ``result.json`` holds: shoal's version, the seed, the resolved scenario (every
    default filled in), the units, the plan, and the simulation's status, metrics, collisions
    and target times."""
    return {
        "shoal_version": __version__,
        "seed": scenario.seed,
        "scenario": scenario_to_dict(scenario),
        "units": result_units(scenario.world.unit),
        "plan": plan.to_dict(),
        "simulation": {
            "status": result.status,
            "metrics": metrics.to_dict(),
            "collisions": [
                {"time": round(t, 6), "fish": fish, "with": what}
                for t, fish, what in result.collisions
            ],
            "target_times": [None if math.isnan(t) else float(t) for t in result.target_times],
            "stall": None if result.stall is None else result.stall.to_dict(),
            "overpowered": None if result.overpowered is None else result.overpowered.to_dict(),
        },
    }


def trajectory_table(result: SimulationResult) -> pd.DataFrame:
    """One row per fish per step, in the units of :data:`TRAJECTORY_UNITS`; the formation
    errors (l - l_d, psi - psi_d) are NaN for the leader."""
    import pandas as pd

    steps, n = result.poses.shape[:2]
    e_distance, e_bearing = formation_errors(result)
    leader_gap = np.full((steps, 1), np.nan)
    return pd.DataFrame(
        {
            "t": np.repeat(result.times, n),
            "fish": np.tile(np.arange(n, dtype=np.int64), steps),
            "x": result.poses[:, :, 0].ravel(),
            "y": result.poses[:, :, 1].ravel(),
            "heading": np.degrees(result.poses[:, :, 2]).ravel(),
            "speed": result.speeds.ravel(),
            "turn_rate": np.degrees(result.turn_rates).ravel(),
            "speed_gear": result.speed_gears.astype(np.int64).ravel(),
            "direction_gear": result.direction_gears.astype(np.int64).ravel(),
            "distance_error": np.hstack([leader_gap, e_distance]).ravel(),
            "bearing_error": np.degrees(np.hstack([leader_gap, e_bearing])).ravel(),
        }
    )


def write_trajectory(
    directory: Path, result: SimulationResult, length_unit: str, csv: bool = True
) -> list[Path]:
    """Write ``trajectory.parquet`` (full precision, units in its metadata) and, unless told
    not to, ``trajectory.csv`` (six significant digits, times to the millisecond; the
    leader's formation errors empty) into ``directory``, atomically; returns the paths."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    table = trajectory_table(result)
    units = result_units(length_unit)["trajectory"]
    arrow = pa.Table.from_pandas(table, preserve_index=False)
    arrow = arrow.replace_schema_metadata(
        {**(arrow.schema.metadata or {}), b"shoal.units": json.dumps(units).encode()}
    )
    written = [directory / "trajectory.parquet"]
    with atomic_path(written[0]) as temporary:
        pq.write_table(arrow, temporary)
    if csv:
        written.append(directory / "trajectory.csv")
        text = table.assign(t=table["t"].map("{:.3f}".format))
        with atomic_path(written[1]) as temporary:
            text.to_csv(temporary, index=False, float_format="%.6g", lineterminator="\n")
    return written


def save_figure(figure: Any, path: Path, dpi: int = 130) -> None:
    """Save a matplotlib figure atomically and close it."""
    import matplotlib.pyplot as plt

    with atomic_path(path) as temporary:
        figure.savefig(temporary, dpi=dpi)
    plt.close(figure)


def _frames(animation: Animation) -> Iterator[NDArray[np.uint8]]:
    """The animation's frames as RGBA arrays: the still part rendered once, each frame
    restoring it and drawing only the artists that move (blitting)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    figure, ax = animation.figure, animation.axes
    figure.set_dpi(animation.dpi)
    canvas: Any = FigureCanvasAgg(figure)  # whatever the backend: frames are rendered by Agg
    canvas.draw()
    still = canvas.copy_from_bbox(figure.bbox)
    for frame in range(animation.frames):
        canvas.restore_region(still)
        for artist in animation.draw(frame):
            ax.draw_artist(artist)
        yield np.array(canvas.buffer_rgba())  # a copy: the canvas is reused


def save_animation(animation: Animation, path: Path, fps: int = 15) -> None:
    """Write an :class:`~shoal.plotting.Animation` as a looping GIF, atomically (Pillow, one
    palette shared by every frame)."""
    import matplotlib.pyplot as plt
    from PIL import Image

    frames = [Image.fromarray(f) for f in _frames(animation)]
    palette = frames[-1].convert("RGB").quantize(colors=255)
    pictures = [
        f.convert("RGB").quantize(palette=palette, dither=Image.Dither.NONE) for f in frames
    ]
    with atomic_path(path) as temporary:
        pictures[0].save(
            temporary,
            format="GIF",
            save_all=True,
            append_images=pictures[1:],
            duration=round(1000 / fps),
            loop=0,
        )
    plt.close(animation.figure)


def video_encoder() -> str | None:
    """The ffmpeg to encode MP4 with: ``ffmpeg`` on the PATH, else the one the
    ``imageio-ffmpeg`` package carries (the ``video`` extra); None if neither."""
    import shutil

    found = shutil.which("ffmpeg")
    if found:
        return found
    try:
        import imageio_ffmpeg
    except ImportError:
        return None
    return str(imageio_ffmpeg.get_ffmpeg_exe())


def save_video(animation: Animation, path: Path, fps: int = 15, encoder: str | None = None) -> None:
    """Write the animation as an H.264 MP4 through ffmpeg (:func:`video_encoder`), atomically.

    Raises
    ------
    ShoalError
        If there is no encoder, or ffmpeg fails (its last line of output given).
    """
    import subprocess

    import matplotlib.pyplot as plt

    ffmpeg = encoder or video_encoder()
    if ffmpeg is None:
        raise ShoalError(f"{path}: no MP4 encoder: install ffmpeg or pip install imageio-ffmpeg")
    frames = _frames(animation)
    first = next(frames)
    height, width = first.shape[:2]
    with atomic_path(path) as temporary:
        command = [
            ffmpeg, "-loglevel", "error", "-y", "-f", "rawvideo", "-pix_fmt", "rgba",
            "-s", f"{width}x{height}", "-r", str(fps), "-i", "-",
            "-vf", "pad=ceil(iw/2)*2:ceil(ih/2)*2", "-c:v", "libx264", "-pix_fmt", "yuv420p",
            "-f", "mp4", str(temporary),
        ]  # fmt: skip
        with subprocess.Popen(command, stdin=subprocess.PIPE, stderr=subprocess.PIPE) as process:
            assert process.stdin is not None and process.stderr is not None
            try:
                for frame in (first, *frames):
                    process.stdin.write(frame.tobytes())
            finally:
                process.stdin.close()
                error = process.stderr.read().decode(errors="replace")
        if process.returncode != 0:
            last = error.strip().splitlines()[-1] if error.strip() else f"exit {process.returncode}"
            raise ShoalError(f"{path}: ffmpeg failed: {last}")
    plt.close(animation.figure)


@dataclass(frozen=True)
class Views:
    """What pictures a run gets: figures in ``format`` at ``dpi``, and an animation
    (``formation.gif``, and ``formation.mp4`` when an encoder is found) if ``animate``."""

    figures: bool = True
    format: str = "png"
    dpi: int = 130
    animate: bool = False
    frames: int | None = None


#: The figure formats a run can be drawn in, and the limits on their resolution.
FIGURE_FORMATS = ("png", "pdf", "svg")
MIN_DPI, MAX_DPI = 20, 600


def run_files(views: Views = Views()) -> tuple[str, ...]:
    """The names of the files :func:`write_run` may write with ``views``."""
    figures = ("trajectory", "errors", "gears") if views.figures else ()
    movies = ("formation.gif", "formation.mp4") if views.animate else ()
    return (
        "result.json",
        "trajectory.csv",
        "trajectory.parquet",
        *(f"{name}.{views.format}" for name in figures),
        *movies,
    )


def write_run(
    directory: Path,
    scenario: Scenario,
    plan: Plan,
    result: SimulationResult,
    metrics: Metrics,
    views: Views = Views(),
) -> list[Path]:
    """Write a run into ``directory``: the trajectory (Parquet and CSV), the figures
    (``trajectory``, and with followers ``errors`` and ``gears``, in ``views.format``) and the
    animation as ``views`` asks, and last ``result.json``, so that a folder with
    ``result.json`` holds a whole run. Returns the paths written."""
    from .plotting import animate, plot_errors, plot_school_gears, plot_trajectories

    directory.mkdir(parents=True, exist_ok=True)
    written = write_trajectory(directory, result, scenario.world.unit)
    figures = []
    if views.figures:
        figures.append(("trajectory", plot_trajectories(scenario, plan, result)))
        if result.poses.shape[1] > 1:
            figures.append(("errors", plot_errors(result, scenario.world.unit)))
            figures.append(("gears", plot_school_gears(result)))
    for name, figure in figures:
        path = directory / f"{name}.{views.format}"
        save_figure(figure, path, dpi=views.dpi)
        written.append(path)
    if views.animate:
        written.append(directory / "formation.gif")
        save_animation(animate(scenario, plan, result, frames=views.frames), written[-1])
        encoder = video_encoder()
        if encoder is not None:
            written.append(directory / "formation.mp4")
            movie = animate(scenario, plan, result, frames=views.frames)
            save_video(movie, written[-1], encoder=encoder)
    write_json(directory / "result.json", result_dict(scenario, plan, result, metrics))
    return [directory / "result.json", *written]


@dataclass(frozen=True)
class Run:
    """A run read back from its folder by :func:`load_run`.

    Attributes
    ----------
    directory : Path
    scenario : Scenario
        The resolved scenario the run was made from.
    plan : Plan
        The leader's plan (:meth:`Plan.from_dict`: the tour's legs only).
    metrics : Metrics
    status : str
    seed : int
    version : str
        The shoal that made the run.
    units : dict
        The unit of every quantity (``units["trajectory"]["heading"] == "deg"``).
    collisions : list of dict
        ``{"time", "fish", "with"}`` for every contact.
    target_times : list of float or None
    trajectory : pandas.DataFrame
        One row per fish per step, from ``trajectory.parquet``.
    """

    directory: Path
    scenario: Scenario
    plan: Plan
    metrics: Metrics
    status: str
    seed: int
    version: str
    units: dict[str, Any]
    collisions: list[dict[str, Any]]
    target_times: list[float | None]
    trajectory: pd.DataFrame


def load_run(directory: str | Path) -> Run:
    """Read the run that ``shoal run`` (or :func:`write_run`) wrote into ``directory``.

    Raises
    ------
    ShoalError
        One line naming the file, if ``result.json`` or ``trajectory.parquet`` is missing or is
        not what shoal writes.
    """
    import pandas as pd

    check_argument(directory, (str, os.PathLike), "load_run: directory", "a path")
    directory = Path(directory)
    path = directory / "result.json"
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
        simulation = data["simulation"]
        run = {
            "scenario": scenario_from_dict(data["scenario"], source=str(path)),
            "plan": Plan.from_dict(data["plan"]),
            "metrics": _metrics_from(simulation["metrics"]),
            "status": str(simulation["status"]),
            "seed": int(data["seed"]),
            "version": str(data["shoal_version"]),
            "units": data["units"],
            "collisions": list(simulation["collisions"]),
            "target_times": list(simulation["target_times"]),
        }
    except FileNotFoundError:
        raise ShoalError(f"{path}: no such file: {directory} holds no run") from None
    except (OSError, ValueError, KeyError, TypeError) as error:
        raise ShoalError(
            f"{path}: not a result of shoal run ({type(error).__name__}: {error})"
        ) from None
    table = directory / "trajectory.parquet"
    try:
        trajectory = pd.read_parquet(table)
    except FileNotFoundError:
        raise ShoalError(f"{table}: no such file: the run's trajectory is missing") from None
    except (OSError, ValueError) as error:
        raise ShoalError(f"{table}: cannot read the trajectory: {error}") from None
    _check_trajectory(trajectory, run["scenario"].formation.followers + 1, table)
    return Run(directory=directory, trajectory=trajectory, **run)


def _metrics_from(data: object) -> Metrics:
    """``result.json``'s metrics as :class:`~shoal.metrics.Metrics`, each value checked: the
    status a string, every other a number (or null), or a list of them; a ``ValueError``
    naming the first that is not."""
    if not isinstance(data, dict):
        raise ValueError(f"metrics: expected a table, got {type(data).__name__}")
    for name, value in data.items():
        values = value if isinstance(value, list) else [value]
        if name == "status":
            good = isinstance(value, str)
        else:
            good = all(v is None or _is_number(v) for v in values)
        if not good:
            raise ValueError(f"metrics.{name}: expected numbers, got {value!r}")
    return Metrics(**data)


def _is_number(value: object) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


def _check_trajectory(trajectory: pd.DataFrame, n_fish: int, table: Path) -> None:
    """Refuse, in one line naming ``table``, a trajectory that is not ``shoal run``'s for
    ``n_fish`` fish: its columns (:data:`TRAJECTORY_UNITS`), a row for fish 0..n-1 in turn
    at every step, one time a step and later each step, finite poses."""
    missing = sorted(set(TRAJECTORY_UNITS) - set(trajectory.columns))
    if missing:
        raise ShoalError(f"{table}: not a trajectory of shoal run: it has no column {missing[0]!r}")
    rows, fish = len(trajectory), trajectory["fish"].to_numpy()
    if (
        not rows
        or rows % n_fish
        or not np.array_equal(fish, np.tile(np.arange(n_fish), rows // n_fish))
    ):
        raise ShoalError(
            f"{table}: its {rows} rows are not whole steps of the run's {n_fish} fish (fish "
            f"0..{n_fish - 1} at each step, in turn)"
        )
    times = trajectory["t"].to_numpy().reshape(-1, n_fish)
    if not (np.all(times == times[:, :1]) and np.all(np.diff(times[:, 0]) > 0)):
        raise ShoalError(f"{table}: its times are not one a step, later at each step")
    poses = trajectory[["x", "y", "heading"]].to_numpy()
    if not np.all(np.isfinite(poses)):
        row = int(np.flatnonzero(~np.all(np.isfinite(poses), axis=1))[0])
        raise ShoalError(f"{table}: row {row}: its pose is not finite")
