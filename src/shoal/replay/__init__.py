"""``replay.html``: one self-contained page that replays a run in any browser, offline.

The page holds its script, its style and the run's data (one JSON block) and loads nothing:
the water, obstacles, targets (marked as the leader reaches them) and the plan; the fish moving
in time with play / pause / speed and a time slider; fading trails; each follower's distance
and bearing errors with a cursor at the time shown; a fish's gears and errors on hover. Runs
longer than :data:`MAX_FISH_SAMPLES` fish-samples are shown every k-th step, so that the page
stays a few megabytes (the paper's run about 0.3 MB, ten fish for 3000 steps about 1.5 MB).
"""

from __future__ import annotations

import json
import math
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from ..config import Circle
from ..io import write_text
from ..plotting.animation import reach_times
from ..plotting.style import FISH_OUTLINE, fish_colours
from ..results import Run

__all__ = ["MAX_FISH_SAMPLES", "replay_data", "replay_html", "write_replay"]

#: The most fish-samples (fish x time steps) a page holds before it shows every k-th step.
MAX_FISH_SAMPLES = 120_000


def _decimals(span: float) -> int:
    """Decimals that keep positions to 1/10,000 of the water's size (at least one)."""
    return int(min(6, max(1, 4 - math.floor(math.log10(span)))))


def _rows(values: np.ndarray, decimals: int) -> list[list[float | None]]:
    """A (samples, fish) array as a list per fish, rounded, NaN as null."""
    rounded = np.round(values.T.astype(float), decimals)
    return [[None if math.isnan(v) else v for v in row] for row in rounded.tolist()]


def replay_data(run: Run) -> dict[str, Any]:
    """Everything the page shows, as plain data (positions to 1/10,000 of the water)."""
    table = run.trajectory
    n = int(table["fish"].max()) + 1
    steps = len(table) // n
    every = max(1, math.ceil(steps * n / MAX_FISH_SAMPLES))
    picks = np.unique(np.r_[np.arange(0, steps, every), steps - 1])

    def column(name: str) -> np.ndarray:
        return np.asarray(table[name].to_numpy().reshape(steps, n)[picks])

    world = run.scenario.world
    xmin, ymin, xmax, ymax = world.bounds
    digits = _decimals(max(xmax - xmin, ymax - ymin))
    targets = len(run.scenario.mission.targets)
    order = np.asarray(run.plan.order)
    passed = np.array([np.nan if t is None else t for t in run.target_times], dtype=float)
    reach = reach_times(order, passed, targets)
    return {
        "name": run.scenario.name or "run",
        "unit": world.unit,
        "bounds": list(world.bounds),
        "obstacles": [
            {"circle": [*o.center, o.radius]}
            if isinstance(o, Circle)
            else {"polygon": [list(v) for v in o.vertices]}
            for o in world.obstacles
        ],
        "start": list(run.scenario.mission.start),
        "targets": [list(t) for t in run.scenario.mission.targets],
        "reach": [None if math.isnan(t) else float(t) for t in reach],
        "plan": np.round(run.plan.waypoints, digits).tolist(),
        "shape": run.scenario.formation.shape,
        "controller": run.scenario.controller.kind,
        "status": run.status,
        "mission_time": run.metrics.mission_time,
        "collisions": run.metrics.collisions,
        "fish_length": _fish_length(run),
        "outline": FISH_OUTLINE.tolist(),
        "colours": fish_colours(n),
        "every": every,
        "times": np.round(column("t")[:, 0], 3).tolist(),
        "x": _rows(column("x"), digits),
        "y": _rows(column("y"), digits),
        "heading": _rows(column("heading"), 2),
        "speed_gear": column("speed_gear").T.astype(int).tolist(),
        "direction_gear": column("direction_gear").T.astype(int).tolist(),
        "distance_error": _rows(column("distance_error"), digits + 1),
        "bearing_error": _rows(column("bearing_error"), 2),
    }


def _fish_length(run: Run) -> float:
    from ..scenario import fish_model

    return float(fish_model(run.scenario).length)


def _asset(name: str) -> str:
    return resources.files(__package__).joinpath(name).read_text(encoding="utf-8")


def replay_html(run: Run) -> str:
    """The page's text: the template with its style, script and the run's data inlined."""
    payload = json.dumps(replay_data(run), separators=(",", ":"), allow_nan=False)
    payload = payload.replace("</", "<\\/")  # never closes the script element early
    title = (run.scenario.name or "run").replace("&", "&amp;").replace("<", "&lt;")
    page = _asset("template.html")
    for mark, text in (
        ("__STYLE__", _asset("replay.css")),
        ("__SCRIPT__", _asset("replay.js")),
        ("__TITLE__", title),
        ("__DATA__", payload),
    ):
        page = page.replace(mark, text, 1)
    return page


def write_replay(run: Run, path: str | Path) -> Path:
    """Write ``replay.html`` for ``run`` at ``path``, atomically; returns the path."""
    path = Path(path)
    write_text(path, replay_html(run))
    return path
