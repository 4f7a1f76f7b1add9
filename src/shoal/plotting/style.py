"""What every view of a run shares: a colour per fish and the outline a fish is drawn with."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

__all__ = ["LEADER_COLOUR", "fish_colours", "fish_outline", "legend_outside"]

LEADER_COLOUR = "#1f3b73"
#: Followers' colours while they are few (tab10 without its blue, which is near the leader's).
FOLLOWER_COLOURS = (
    "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b",
    "#e377c2", "#7f7f7f", "#bcbd22", "#17becf",
)  # fmt: skip

#: A fish of length 1 pointing along +x, nose at (0.5, 0): body, then a forked tail.
FISH_OUTLINE = np.array(
    [
        [0.50, 0.00], [0.32, 0.12], [0.05, 0.16], [-0.22, 0.10], [-0.34, 0.03],
        [-0.50, 0.17], [-0.44, 0.00], [-0.50, -0.17], [-0.34, -0.03], [-0.22, -0.10],
        [0.05, -0.16], [0.32, -0.12],
    ]
)  # fmt: skip


def fish_colours(n: int) -> list[str]:
    """A colour per fish, the leader first: distinct colours for up to nine followers, then
    evenly spaced along the viridis map."""
    if n - 1 <= len(FOLLOWER_COLOURS):
        return [LEADER_COLOUR, *FOLLOWER_COLOURS[: max(n - 1, 0)]]
    import matplotlib as mpl
    from matplotlib.colors import to_hex

    spread = mpl.colormaps["viridis"](np.linspace(0.1, 0.9, n - 1))
    return [LEADER_COLOUR, *(to_hex(c) for c in spread)]


def fish_outline(x: float, y: float, heading: float, length: float) -> NDArray[np.float64]:
    """The outline of a fish of ``length`` at (x, y) heading ``heading`` (rad), as (k, 2)."""
    c, s = np.cos(heading), np.sin(heading)
    rotation = np.array([[c, -s], [s, c]])
    return np.asarray(FISH_OUTLINE * length @ rotation.T + (x, y), dtype=float)


def legend_outside(ax: object, **options: object) -> object:
    """A legend to the right of the axes, where it covers no data."""
    return ax.legend(  # type: ignore[attr-defined]
        loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0.0, fontsize=8, **options
    )
