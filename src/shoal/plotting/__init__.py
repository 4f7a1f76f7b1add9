"""Views of plans and runs: figures (:mod:`~shoal.plotting.figures`) and animations
(:mod:`~shoal.plotting.animation`), sharing a colour per fish and a fish outline
(:mod:`~shoal.plotting.style`). matplotlib is imported only when something is drawn."""

from __future__ import annotations

from .animation import Animation, animate
from .figures import (
    plot_errors,
    plot_gears,
    plot_history,
    plot_map,
    plot_plan,
    plot_school_gears,
    plot_trajectories,
    snapshot_steps,
)
from .style import fish_colours, fish_outline

__all__ = [
    "Animation",
    "animate",
    "fish_colours",
    "fish_outline",
    "plot_errors",
    "plot_gears",
    "plot_history",
    "plot_map",
    "plot_plan",
    "plot_school_gears",
    "plot_trajectories",
    "snapshot_steps",
]
