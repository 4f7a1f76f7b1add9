"""Figures: the map and trajectories, formation errors, gears, the colony's progress, and an
animation. matplotlib is imported lazily; every function takes ``ax=None`` and returns the
figure, and none of them shows it or chooses a backend."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from .geometry import Circle
from .metrics import formation_errors

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

    from .planning import Plan
    from .scenario import Scenario
    from .sim import SimulationResult

__all__ = [
    "Animation",
    "animate",
    "plot_errors",
    "plot_gears",
    "plot_history",
    "plot_map",
    "plot_trajectories",
]

_OBSTACLE = {"facecolor": "#8c8c8c", "edgecolor": "#4d4d4d", "linewidth": 1.0, "zorder": 2}


def _axes(ax: Axes | None, size: tuple[float, float] = (7.0, 4.5)) -> tuple[Figure, Axes]:
    import matplotlib.pyplot as plt

    if ax is None:
        figure, ax = plt.subplots(figsize=size, layout="constrained")
        return figure, ax
    return ax.figure, ax  # type: ignore[return-value]


def plot_map(scenario: Scenario, ax: Axes | None = None) -> Figure:
    """Walls, obstacles, the start and the numbered targets, with equal aspect."""
    from matplotlib.patches import Circle as CirclePatch
    from matplotlib.patches import Polygon as PolygonPatch
    from matplotlib.patches import Rectangle

    figure, ax = _axes(ax)
    xmin, ymin, xmax, ymax = scenario.world.bounds
    ax.add_patch(
        Rectangle(
            (xmin, ymin),
            xmax - xmin,
            ymax - ymin,
            fill=False,
            linewidth=2,
            edgecolor="black",
            zorder=1,
        )
    )
    for k, obstacle in enumerate(scenario.world.obstacles):
        patch = (
            CirclePatch(obstacle.center, obstacle.radius, **_OBSTACLE)
            if isinstance(obstacle, Circle)
            else PolygonPatch(np.asarray(obstacle.vertices), closed=True, **_OBSTACLE)
        )
        if k == 0:
            patch.set_label("obstacle")
        ax.add_patch(patch)
    targets = np.asarray(scenario.mission.targets)
    ax.scatter(
        targets[:, 0],
        targets[:, 1],
        marker="*",
        s=160,
        color="#d62728",
        zorder=6,
        edgecolor="black",
        linewidth=0.5,
        label="target",
    )
    for i, (x, y) in enumerate(targets, start=1):
        ax.annotate(str(i), (x, y), textcoords="offset points", xytext=(6, 6), fontsize=9, zorder=7)
    sx, sy = scenario.mission.start
    ax.scatter(
        [sx], [sy], marker="s", s=70, color="#2ca02c", edgecolor="black", zorder=6, label="start"
    )
    unit = scenario.world.unit
    ax.set_xlim(xmin - 0.02 * (xmax - xmin), xmax + 0.02 * (xmax - xmin))
    ax.set_ylim(ymin - 0.02 * (ymax - ymin), ymax + 0.02 * (ymax - ymin))
    ax.set_aspect("equal")
    ax.set_xlabel(f"x ({unit})")
    ax.set_ylabel(f"y ({unit})")
    return figure


def plot_trajectories(
    scenario: Scenario,
    plan: Plan,
    result: SimulationResult | None = None,
    ax: Axes | None = None,
    title: str | None = None,
) -> Figure:
    """The map, the planned path, and each fish's track (the leader's drawn thicker)."""
    figure, ax = _axes(ax, (8.0, 5.0))
    plot_map(scenario, ax)
    ax.plot(
        *plan.waypoints.T,
        linestyle="--",
        color="black",
        linewidth=1.0,
        zorder=3,
        label=f"plan ({plan.length:.3g} {scenario.world.unit})",
    )
    if result is not None:
        import matplotlib as mpl

        colours = mpl.colormaps["viridis"](
            np.linspace(0.15, 0.85, max(result.poses.shape[1] - 1, 1))
        )
        ax.plot(*result.poses[:, 0, :2].T, color="#1f77b4", linewidth=2.2, zorder=5, label="leader")
        for k in range(1, result.poses.shape[1]):
            label = "follower" if result.poses.shape[1] == 2 else ("followers" if k == 1 else None)
            ax.plot(
                *result.poses[:, k, :2].T,
                color=colours[k - 1],
                linewidth=1.3,
                zorder=4,
                label=label,
            )
        for t, fish, _ in result.collisions:
            step = int(np.searchsorted(result.times, t))
            x, y = result.poses[step, fish, :2]
            ax.scatter([x], [y], marker="x", s=80, color="red", zorder=8)
    ax.set_title(title or f"{scenario.name}: shortest tour and the school's tracks")
    ax.legend(loc="best", fontsize=8, framealpha=0.85)
    return figure


def plot_history(plan: Plan, which: str = "both", ax: Axes | None = None, unit: str = "") -> Figure:
    """The colony's mean and/or best tour length per iteration (paper Fig. 11-12)."""
    figure, ax = _axes(ax, (6.0, 3.8))
    best = plan.tour.best_history
    mean = plan.tour.mean_history
    iterations = np.arange(1, len(best) + 1)
    if which in ("both", "mean"):
        ax.plot(iterations, mean, color="#ff7f0e", marker=".", label="mean length of the colony")
    if which in ("both", "best"):
        ax.plot(iterations, best, color="#1f77b4", marker=".", label="best length so far")
    ax.set_xlabel("iteration")
    ax.set_ylabel(f"tour length ({unit})" if unit else "tour length")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return figure


def plot_errors(result: SimulationResult, unit: str = "", ax: Axes | None = None) -> Figure:
    """Each follower's distance and bearing error over time."""
    import matplotlib.pyplot as plt

    e_distance, e_bearing = formation_errors(result)
    if ax is None:
        figure, (top, bottom) = plt.subplots(
            2, 1, sharex=True, figsize=(7.0, 4.8), layout="constrained"
        )
    else:
        figure, top, bottom = ax.figure, ax, ax.twinx()  # type: ignore[assignment]
    for k in range(e_distance.shape[1]):
        top.plot(result.times, e_distance[:, k], linewidth=1.0, label=f"follower {k + 1}")
        bottom.plot(result.times, np.degrees(e_bearing[:, k]), linewidth=1.0)
    top.set_ylabel(f"l - l_d ({unit})" if unit else "l - l_d")
    bottom.set_ylabel("psi - psi_d (deg)")
    bottom.set_xlabel("time (s)")
    top.set_title("formation errors")
    for a in (top, bottom):
        a.grid(alpha=0.3)
    if e_distance.shape[1] <= 10:
        top.legend(fontsize=7, ncol=min(5, e_distance.shape[1]))
    return figure


def plot_gears(
    result: SimulationResult, fish: int = 1, which: str = "both", ax: Axes | None = None
) -> Figure:
    """A fish's speed gear and/or direction gear over time (paper Fig. 13-14)."""
    import matplotlib.pyplot as plt

    panels = ["speed", "direction"] if which == "both" else [which]
    if ax is None:
        figure, axes = plt.subplots(
            len(panels),
            1,
            sharex=True,
            figsize=(7.0, 2.4 * len(panels)),
            layout="constrained",
            squeeze=False,
        )
        axes_list = list(axes[:, 0])
    else:
        figure, axes_list = ax.figure, [ax]  # type: ignore[assignment]
    name = "leader" if fish == 0 else f"follower {fish}"
    for a, panel in zip(axes_list, panels, strict=True):
        if panel == "speed":
            a.step(result.times, result.speed_gears[:, fish], where="post", color="#1f77b4")
            a.set_ylabel("speed gear")
            a.set_ylim(-0.5, 15.5)
            a.set_title(f"speed gear of the {name}")
        else:
            a.step(result.times, result.direction_gears[:, fish], where="post", color="#9467bd")
            a.set_ylabel("direction gear\n(- left, + right)")
            a.set_ylim(-7.5, 7.5)
            a.set_title(f"direction gear of the {name}")
        a.grid(alpha=0.3)
    axes_list[-1].set_xlabel("time (s)")
    return figure


@dataclass(frozen=True)
class Animation:
    """A run drawn frame by frame: ``figure`` holds what does not move, ``draw(frame)`` moves
    the fish, trails and clock to frame ``frame`` (0..``frames`` - 1) and returns the artists it
    moved. :func:`shoal.results.save_animation` writes it as a GIF; in a notebook,
    ``matplotlib.animation.FuncAnimation(a.figure, a.draw, frames=a.frames)`` plays it."""

    figure: Figure
    axes: Axes
    frames: int
    draw: Callable[[int], list[Any]]


def animate(
    scenario: Scenario, plan: Plan, result: SimulationResult, frames: int = 80
) -> Animation:
    """An animation of the school swimming the mission, ``frames`` frames evenly spaced in time."""
    from matplotlib.patches import Circle as CirclePatch

    figure, ax = _axes(None, (7.0, 4.4))
    plot_map(scenario, ax)
    ax.plot(*plan.waypoints.T, linestyle="--", color="black", linewidth=0.8, zorder=3)
    n = result.poses.shape[1]
    colours = ["#1f77b4"] + ["#ff7f0e"] * (n - 1)
    bodies = [
        CirclePatch((0, 0), result.fish.radius, color=c, zorder=9, animated=True) for c in colours
    ]
    for body in bodies:
        ax.add_patch(body)
    heads = [
        ax.plot([], [], color="black", linewidth=1.2, zorder=10, animated=True)[0] for _ in range(n)
    ]
    trails = [
        ax.plot([], [], color=c, linewidth=1.0, alpha=0.6, zorder=4, animated=True)[0]
        for c in colours
    ]
    clock = ax.text(0.01, 0.97, "", transform=ax.transAxes, va="top", fontsize=9, animated=True)
    steps = np.linspace(0, len(result.times) - 1, max(2, frames)).astype(int)
    length = result.fish.length

    def draw(frame: int) -> list[Any]:
        k = steps[frame]
        for i in range(n):
            x, y, heading = result.poses[k, i]
            bodies[i].center = (x, y)
            heads[i].set_data(
                [x, x + 0.5 * length * np.cos(heading)], [y, y + 0.5 * length * np.sin(heading)]
            )
            trails[i].set_data(*result.poses[: k + 1, i, :2].T)
        clock.set_text(f"t = {result.times[k]:.0f} s")
        return [*trails, *bodies, *heads, clock]

    ax.set_title(f"{scenario.name}: {n} fish in {scenario.formation.shape} formation")
    # lay the figure out once: the frames only move artists inside the axes
    figure.draw_without_rendering()
    figure.set_layout_engine("none")
    return Animation(figure=figure, axes=ax, frames=len(steps), draw=draw)
