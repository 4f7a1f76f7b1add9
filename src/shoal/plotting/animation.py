"""A run drawn frame by frame: fish to scale as oriented fish shapes (never smaller than a
few pixels), fading trails, the plan, targets marked as the leader reaches them, the clock.

The still part of the picture (water, obstacles, plan) is drawn once; each frame moves only
the fish, the trails, the reached targets and the clock, so that frames can be blitted
(:func:`shoal.results.save_animation`)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from .figures import plot_map
from .style import fish_colours, fish_outline

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

    from ..planning import Plan
    from ..scenario import Scenario
    from ..sim import SimulationResult

__all__ = [
    "Animation",
    "animate",
    "check_frames",
    "default_frames",
    "reach_times",
    "target_reach_times",
]

#: The most frames an animation gets by default (at 15 frames per second, 10 s of video).
DEFAULT_MAX_FRAMES = 150
MAX_FRAMES = 5000
#: Points per trail drawn in a frame (a trail is subsampled to this many).
TRAIL_POINTS = 48


@dataclass(frozen=True)
class Animation:
    """A run drawn frame by frame: ``figure`` holds what does not move, ``draw(frame)`` moves
    the fish, trails, targets and clock to frame ``frame`` (0..``frames`` - 1) and returns the
    artists it moved; ``dpi`` is the resolution the fish sizes were chosen for.
    :func:`shoal.results.save_animation` writes it as a GIF (and :func:`~shoal.results.save_video`
    as an MP4); in a notebook, ``matplotlib.animation.FuncAnimation(a.figure, a.draw,
    frames=a.frames)`` plays it."""

    figure: Figure
    axes: Axes
    frames: int
    draw: Callable[[int], list[Any]]
    dpi: int = 72
    times: NDArray[np.float64] | None = None


def check_frames(count: int, name: str = "frames", error: type[Exception] = ValueError) -> None:
    """An animation's frame ``count`` within 2..MAX_FRAMES, else ``error`` naming ``name`` (the
    command line's ``--frames``, checked before any work)."""
    if not 2 <= count <= MAX_FRAMES:
        raise error(f"{name} must be 2..{MAX_FRAMES}, got {count}")


def default_frames(steps: int) -> int:
    """Frames for a run of ``steps`` steps: every step up to :data:`DEFAULT_MAX_FRAMES`."""
    return max(2, min(steps, DEFAULT_MAX_FRAMES))


def reach_times(
    order: NDArray[np.int64], passed: NDArray[np.float64], targets: int
) -> NDArray[np.float64]:
    """When the leader first reached each target, in file order (NaN if never), from the plan's
    ``order`` and the times it ``passed`` each point of it after the start."""
    reached = np.full(targets, np.nan)
    for j, point in enumerate(order[1:]):
        if point > 0 and j < len(passed):
            t = passed[j]
            if np.isfinite(t) and not t >= reached[point - 1]:
                reached[point - 1] = t
    return reached


def target_reach_times(plan: Plan, result: SimulationResult, targets: int) -> NDArray[np.float64]:
    """When the leader first reached each target of ``plan`` in ``result`` (file order)."""
    return reach_times(plan.order, result.target_times, targets)


def _pixels_per_unit(ax: Axes, figure: Figure, dpi: int) -> float:
    width_inches = ax.get_position().width * figure.get_figwidth()
    x0, x1 = ax.get_xlim()
    return float(width_inches * dpi / (x1 - x0))


def _trail_segments(
    poses: NDArray[np.float64], step: int, window: int, colours: list[Any]
) -> tuple[list[NDArray[np.float64]], NDArray[np.float64]]:
    """Each fish's last ``window`` steps as short segments, fading from clear to 0.8 opaque."""
    from matplotlib.colors import to_rgba

    segments, rgba = [], []
    first = max(0, step - window)
    picks = np.unique(np.linspace(first, step, TRAIL_POINTS).astype(int))
    if len(picks) < 2:
        return [], np.zeros((0, 4))
    fade = np.linspace(0.0, 0.8, len(picks) - 1)
    for i, colour in enumerate(colours):
        xy = poses[picks, i, :2]
        segments += [xy[j : j + 2] for j in range(len(picks) - 1)]
        base = np.array(to_rgba(colour))
        rgba.append(np.column_stack([np.tile(base[:3], (len(fade), 1)), fade]))
    return segments, np.vstack(rgba)


def animate(
    scenario: Scenario,
    plan: Plan,
    result: SimulationResult,
    frames: int | None = None,
    trail_seconds: float = 20.0,
    min_fish_pixels: float = 12.0,
    dpi: int = 100,
) -> Animation:
    """An animation of the school swimming the mission, ``frames`` frames evenly spaced in time
    (by default :func:`default_frames`).

    Parameters
    ----------
    frames : int, optional
        2..:data:`MAX_FRAMES`.
    trail_seconds : float
        How far back each fish's fading trail reaches.
    min_fish_pixels : float
        The least length a fish is drawn with, in pixels at ``dpi``: small fish in a big water
        stay visible (drawn larger than to scale).
    dpi : int
        The resolution the animation will be written at.
    """
    from matplotlib.collections import LineCollection
    from matplotlib.patches import Polygon as PolygonPatch

    steps = len(result.times)
    count = default_frames(steps) if frames is None else frames
    check_frames(count)
    figure, ax = _still(scenario, plan)
    n = result.poses.shape[1]
    colours = fish_colours(n)
    size = max(result.fish.length, min_fish_pixels / _pixels_per_unit(ax, figure, dpi))
    bodies = [
        PolygonPatch(
            fish_outline(0.0, 0.0, 0.0, size),
            closed=True,
            facecolor=c,
            edgecolor="black",
            linewidth=0.5,
            zorder=9,
            animated=True,
        )
        for c in colours
    ]
    for body in bodies:
        ax.add_patch(body)
    trails = LineCollection([], linewidths=1.3, zorder=4, animated=True)
    ax.add_collection(trails)
    reach = target_reach_times(plan, result, len(scenario.mission.targets))
    targets = np.asarray(scenario.mission.targets, dtype=float).reshape(-1, 2)
    reached = ax.scatter(
        [], [], marker="*", s=190, color="#2ca02c", edgecolor="black", linewidth=0.6, zorder=7,
        animated=True,
    )  # fmt: skip
    reached.set_gid("reached-targets")
    clock = ax.text(0.01, 0.97, "", transform=ax.transAxes, va="top", fontsize=9, animated=True)
    chosen = np.linspace(0, steps - 1, count).round().astype(int)
    dt = float(result.times[1] - result.times[0]) if steps > 1 else 1.0
    window = max(1, round(trail_seconds / dt))

    def draw(frame: int) -> list[Any]:
        k = int(chosen[frame])
        t = float(result.times[k])
        for i in range(n):
            x, y, heading = result.poses[k, i]
            bodies[i].set_xy(fish_outline(x, y, heading, size))
        segments, rgba = _trail_segments(result.poses, k, window, colours)
        trails.set_segments(segments)
        trails.set_color(rgba)  # type: ignore[arg-type]
        done = np.isfinite(reach) & (reach <= t + 1e-9)
        reached.set_offsets(targets[done] if done.any() else np.zeros((0, 2)))
        clock.set_text(f"t = {t:.1f} s   targets {int(done.sum())}/{len(targets)}")
        return [trails, reached, *bodies, clock]

    ax.set_title(f"{scenario.name}: {n} fish in {scenario.formation.shape} formation", fontsize=10)
    figure.draw_without_rendering()  # lay out once: the frames only move artists inside the axes
    figure.set_layout_engine("none")
    return Animation(figure, ax, count, draw, dpi, result.times[chosen])


def _still(scenario: Scenario, plan: Plan) -> tuple[Figure, Axes]:
    import matplotlib.pyplot as plt

    xmin, ymin, xmax, ymax = scenario.world.bounds
    aspect = (ymax - ymin) / (xmax - xmin)
    width = 8.0
    figure, ax = plt.subplots(
        figsize=(width, min(max(width * aspect + 0.9, 3.0), 9.0)), layout="constrained"
    )
    plot_map(scenario, ax)
    ax.plot(*plan.waypoints.T, linestyle="--", color="black", linewidth=0.8, zorder=3)
    return figure, ax
