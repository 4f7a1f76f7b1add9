"""Figures: the map, the plan, the school's tracks with snapshots of its shape, formation
errors, gears, the colony's progress. matplotlib is imported lazily; every function returns the
figure, and none of them shows it or chooses a backend."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from ..geometry import Circle
from ..metrics import formation_errors
from .style import fish_colours, fish_outline, legend_outside

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

    from ..planning import Plan
    from ..scenario import Scenario
    from ..sim import SimulationResult

__all__ = [
    "LEGEND_FISH",
    "plot_errors",
    "plot_gears",
    "plot_history",
    "plot_map",
    "plot_plan",
    "plot_school_gears",
    "plot_trajectories",
    "snapshot_steps",
]

#: Up to this many fish, each has its own legend entry; beyond, the followers share one.
LEGEND_FISH = 12
#: Up to this many followers get their own panels of gears.
GEAR_PANELS = 12

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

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
    _plot_current(scenario, ax)
    unit = scenario.world.unit
    ax.set_xlim(xmin - 0.02 * (xmax - xmin), xmax + 0.02 * (xmax - xmin))
    ax.set_ylim(ymin - 0.02 * (ymax - ymin), ymax + 0.02 * (ymax - ymin))
    ax.set_aspect("equal")
    ax.set_xlabel(f"x ({unit})")
    ax.set_ylabel(f"y ({unit})")
    return figure


#: Arrows of the current across the longer side of the water.
CURRENT_ARROWS = 24


def _plot_current(scenario: Scenario, ax: Axes) -> None:
    """The water's velocity at t = 0 as grey arrows on a lattice, labelled with its fastest
    speed (nothing in still water)."""
    from ..currents import current_field

    field = current_field(scenario.current)
    if field is None:
        return
    xmin, ymin, xmax, ymax = scenario.world.bounds
    step = max(xmax - xmin, ymax - ymin) / CURRENT_ARROWS
    gx, gy = np.meshgrid(
        np.arange(xmin + step / 2, xmax, step), np.arange(ymin + step / 2, ymax, step)
    )
    velocity = field(np.column_stack([gx.ravel(), gy.ravel()]), 0.0)
    fastest = float(np.hypot(*velocity.T).max())
    if fastest <= 0.0:
        return
    ax.quiver(
        gx.ravel(),
        gy.ravel(),
        velocity[:, 0],
        velocity[:, 1],
        color="#7f7f7f",
        alpha=0.6,
        angles="xy",
        scale_units="xy",
        scale=fastest / (0.9 * step),  # the fastest water's arrow is 0.9 lattice steps long
        width=0.002,
        zorder=2,
        label=f"current (up to {fastest:.2g} {scenario.world.unit}/s)",
    )


def _plot_path(scenario: Scenario, plan: Plan, ax: Axes) -> None:
    ax.plot(
        *plan.waypoints.T,
        linestyle="--",
        color="black",
        linewidth=1.0,
        zorder=3,
        label=f"plan ({plan.length:.3g} {scenario.world.unit})",
    )


def plot_plan(scenario: Scenario, plan: Plan, title: str | None = None) -> Figure:
    """The map and the planned tour, the order of the targets along it."""
    figure, ax = _axes(None, (8.0, 5.0))
    plot_map(scenario, ax)
    _plot_path(scenario, plan, ax)
    order = " -> ".join(str(int(i)) for i in plan.order)
    ax.set_title(title or f"{scenario.name}: planned tour {order}", fontsize=10)
    legend_outside(ax)
    return figure


def snapshot_steps(times: FloatArray, count: int = 8) -> IntArray:
    """The steps of about ``count`` + 1 snapshots at round times: 0, dt_s, 2 dt_s, ..., with dt_s
    1, 2 or 5 times a power of ten seconds, the nearest (in ratio) to the span / ``count``."""
    span = float(times[-1] - times[0])
    if span <= 0.0:
        return np.zeros(1, dtype=np.int64)
    rough = span / count
    power = 10.0 ** np.floor(np.log10(rough))
    interval = min((m * power for m in (1.0, 2.0, 5.0, 10.0)), key=lambda v: abs(np.log(v / rough)))
    wanted = np.arange(times[0], times[-1] + 1e-9, interval)
    return np.unique(np.searchsorted(times, wanted - 1e-9).clip(0, len(times) - 1))


def _plot_snapshots(
    result: SimulationResult, ax: Axes, colours: list[str], size: float, count: int
) -> None:
    from matplotlib.patches import Polygon as PolygonPatch

    for k in snapshot_steps(result.times, count):
        for i in range(result.poses.shape[1]):
            x, y, heading = result.poses[k, i]
            patch = PolygonPatch(
                fish_outline(x, y, heading, size),
                closed=True,
                facecolor=colours[i],
                edgecolor="black",
                linewidth=0.4,
                zorder=7,
            )
            patch.set_gid("snapshot")
            ax.add_patch(patch)
        x, y = result.poses[k, 0, :2]
        ax.annotate(
            f"{result.times[k]:g} s",
            (x, y),
            textcoords="offset points",
            xytext=(0, 7),
            ha="center",
            fontsize=6.5,
            zorder=8,
            gid="snapshot-time",
        )


def plot_trajectories(
    scenario: Scenario,
    plan: Plan,
    result: SimulationResult | None = None,
    ax: Axes | None = None,
    title: str | None = None,
    snapshots: int = 8,
) -> Figure:
    """The map, the planned path, each fish's track in its own colour, and about
    ``snapshots`` + 1 snapshots of the school (fish drawn to scale, at least 1.5% of the water's
    width, at round times) showing its shape and heading. The legend sits outside the axes:
    an entry per fish up to :data:`LEGEND_FISH` fish."""
    figure, ax = _axes(ax, (9.0, 5.0))
    plot_map(scenario, ax)
    _plot_path(scenario, plan, ax)
    if result is not None:
        n = result.poses.shape[1]
        colours = fish_colours(n)
        for k in range(n):
            if k == 0:
                label: str | None = "leader"
            elif n <= LEGEND_FISH:
                label = f"follower {k}"
            else:
                label = f"followers 1-{n - 1}" if k == 1 else None
            ax.plot(
                *result.poses[:, k, :2].T,
                color=colours[k],
                linewidth=2.0 if k == 0 else 1.1,
                alpha=0.9,
                zorder=5 if k == 0 else 4,
                label=label,
            )
        xmin, _, xmax, _ = scenario.world.bounds
        size = max(result.fish.length, 0.015 * (xmax - xmin))
        if snapshots:
            _plot_snapshots(result, ax, colours, size, snapshots)
        for t, fish, _ in result.collisions:
            step = int(np.searchsorted(result.times, t))
            x, y = result.poses[step, fish, :2]
            ax.scatter([x], [y], marker="x", s=80, color="red", zorder=8)
    ax.set_title(title or f"{scenario.name}: shortest tour and the school's tracks", fontsize=10)
    legend_outside(ax)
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


def plot_errors(result: SimulationResult, unit: str = "") -> Figure:
    """Each follower's slot error (the headline), distance error and bearing error over time,
    in its own colour."""
    import matplotlib.pyplot as plt

    from ..metrics import slot_errors

    e_distance, e_bearing = formation_errors(result)
    slot = slot_errors(result)
    figure, (top, middle, bottom) = plt.subplots(
        3, 1, sharex=True, figsize=(7.0, 6.4), layout="constrained"
    )
    colours = fish_colours(e_distance.shape[1] + 1)
    for k in range(e_distance.shape[1]):
        label = f"follower {k + 1}" if e_distance.shape[1] < LEGEND_FISH else None
        colour = colours[k + 1]
        top.plot(result.times, slot[:, k], linewidth=1.0, color=colour, label=label)
        middle.plot(result.times, e_distance[:, k], linewidth=1.0, color=colour)
        bottom.plot(result.times, np.degrees(e_bearing[:, k]), linewidth=1.0, color=colour)
    top.set_ylabel(f"slot error ({unit})" if unit else "slot error")
    middle.set_ylabel(f"l - l_d ({unit})" if unit else "l - l_d")
    bottom.set_ylabel("psi - psi_d (deg)")
    bottom.set_xlabel("time (s)")
    top.set_title("formation errors: distance to the slot, and Desai's l and psi")
    for a in (top, middle, bottom):
        a.grid(alpha=0.3)
    if 0 < e_distance.shape[1] < LEGEND_FISH:
        legend_outside(top)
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
        _integer_ticks(a)
        a.grid(alpha=0.3)
    axes_list[-1].set_xlabel("time (s)")
    return figure


def _integer_ticks(ax: Axes) -> None:
    """Gears are integers: ticks only on whole gears (at most about six of them)."""
    from matplotlib.ticker import MaxNLocator

    ax.yaxis.set_major_locator(MaxNLocator(nbins=6, integer=True))


def plot_school_gears(result: SimulationResult) -> Figure:
    """Every follower's speed and direction gears over time, as small multiples: a row per
    follower (the first :data:`GEAR_PANELS`), speed on the left, direction on the right, one
    time axis, ticks on whole gears."""
    import matplotlib.pyplot as plt

    followers = result.poses.shape[1] - 1
    rows = max(1, min(followers, GEAR_PANELS))
    figure, axes = plt.subplots(
        rows,
        2,
        sharex=True,
        figsize=(9.0, 1.0 + 1.15 * rows),
        layout="constrained",
        squeeze=False,
    )
    colours = fish_colours(followers + 1)
    for row in range(rows):
        fish = min(row + 1, followers) if followers else 0
        speed, direction = axes[row]
        speed.step(result.times, result.speed_gears[:, fish], where="post", color=colours[fish])
        direction.step(
            result.times, result.direction_gears[:, fish], where="post", color=colours[fish]
        )
        speed.set_ylim(-0.5, 15.5)
        direction.set_ylim(-7.5, 7.5)
        name = "leader" if fish == 0 else f"follower {fish}"
        speed.set_ylabel(name, fontsize=8)
        for a in (speed, direction):
            _integer_ticks(a)
            a.tick_params(labelsize=7)
            a.grid(alpha=0.3)
    axes[0, 0].set_title("speed gear (0..15)", fontsize=9)
    axes[0, 1].set_title("direction gear (- left, + right)", fontsize=9)
    for a in axes[-1]:
        a.set_xlabel("time (s)")
    shown = f"the first {rows} of {followers} followers" if followers > rows else "every follower"
    figure.suptitle(f"gears of {shown}", fontsize=10)
    return figure
