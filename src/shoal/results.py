"""Writing a run's results: ``result.json``, ``trajectory.csv`` and the figures, atomically."""

from __future__ import annotations

import csv
import math
from pathlib import Path
from typing import Any

import numpy as np

from .io import atomic_path, write_json
from .metrics import Metrics, formation_errors
from .planning import Plan
from .plotting import Animation
from .scenario import Scenario
from .sim import SimulationResult

#: The files ``shoal run`` writes into its folder.
RUN_FILES = ("result.json", "trajectory.csv", "trajectory.png", "errors.png", "gears.png")

__all__ = [
    "RUN_FILES",
    "result_dict",
    "save_animation",
    "save_figure",
    "write_run",
    "write_trajectory",
]

TRAJECTORY_COLUMNS = (
    "t",
    "fish",
    "x",
    "y",
    "heading",
    "speed",
    "turn_rate",
    "speed_gear",
    "direction_gear",
    "distance_error",
    "bearing_error",
)


def result_dict(plan: Plan, result: SimulationResult, metrics: Metrics) -> dict[str, Any]:
    """``{"plan": ..., "simulation": {"status", "metrics", "collisions", "target_times"}}``."""
    return {
        "plan": plan.to_dict(),
        "simulation": {
            "status": result.status,
            "metrics": metrics.to_dict(),
            "collisions": [
                {"time": round(t, 6), "fish": fish, "with": what}
                for t, fish, what in result.collisions
            ],
            "target_times": [None if math.isnan(t) else float(t) for t in result.target_times],
        },
    }


def write_trajectory(path: Path, result: SimulationResult) -> None:
    """One row per fish per step; the formation errors (l - l_d in world units, psi - psi_d
    in degrees) are empty for the leader."""
    e_distance, e_bearing = formation_errors(result)
    steps, n = result.poses.shape[:2]
    with atomic_path(path) as temporary, open(temporary, "w", newline="", encoding="utf-8") as f:
        writer = csv.writer(f)
        writer.writerow(TRAJECTORY_COLUMNS)
        for k in range(steps):
            t = f"{result.times[k]:.3f}"
            for i in range(n):
                x, y, heading = result.poses[k, i]
                errors = (
                    ("", "")
                    if i == 0
                    else (f"{e_distance[k, i - 1]:.6g}", f"{np.degrees(e_bearing[k, i - 1]):.6g}")
                )
                writer.writerow(
                    (
                        t,
                        i,
                        f"{x:.6g}",
                        f"{y:.6g}",
                        f"{heading:.6g}",
                        f"{result.speeds[k, i]:.6g}",
                        f"{result.turn_rates[k, i]:.6g}",
                        int(result.speed_gears[k, i]),
                        int(result.direction_gears[k, i]),
                        *errors,
                    )
                )


def save_figure(figure: Any, path: Path, dpi: int = 130) -> None:
    """Save a matplotlib figure atomically and close it."""
    import matplotlib.pyplot as plt

    with atomic_path(path) as temporary:
        figure.savefig(temporary, dpi=dpi)
    plt.close(figure)


def save_animation(animation: Animation, path: Path, fps: int = 10, dpi: int = 72) -> None:
    """Write an :class:`~shoal.plotting.Animation` as a looping GIF, atomically.

    The still part of the figure is rendered once; each frame restores it and draws only the
    artists that move (blitting), then Pillow writes the frames with one shared palette."""
    import matplotlib.pyplot as plt
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from PIL import Image

    figure, ax = animation.figure, animation.axes
    figure.set_dpi(dpi)
    canvas: Any = FigureCanvasAgg(figure)  # whatever the backend: frames are rendered by Agg
    canvas.draw()
    still = canvas.copy_from_bbox(figure.bbox)
    frames = []
    for frame in range(animation.frames):
        canvas.restore_region(still)
        for artist in animation.draw(frame):
            ax.draw_artist(artist)
        frames.append(
            Image.fromarray(np.array(canvas.buffer_rgba()))
        )  # a copy: the canvas is reused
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
    plt.close(figure)


def write_run(
    directory: Path, scenario: Scenario, plan: Plan, result: SimulationResult, metrics: Metrics
) -> list[Path]:
    """Write ``result.json``, ``trajectory.csv``, ``trajectory.png``, ``errors.png`` and
    ``gears.png`` into ``directory``; returns the paths written."""
    from .plotting import plot_errors, plot_gears, plot_trajectories

    directory.mkdir(parents=True, exist_ok=True)
    written = [directory / "result.json", directory / "trajectory.csv"]
    write_json(written[0], result_dict(plan, result, metrics))
    write_trajectory(written[1], result)
    unit = scenario.world.unit
    save_figure(plot_trajectories(scenario, plan, result), directory / "trajectory.png")
    written.append(directory / "trajectory.png")
    if result.poses.shape[1] > 1:
        save_figure(plot_errors(result, unit), directory / "errors.png")
        save_figure(plot_gears(result, fish=1), directory / "gears.png")
        written += [directory / "errors.png", directory / "gears.png"]
    return written
