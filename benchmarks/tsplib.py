"""Reading the TSPLIB instances of ../shared/data/tsplib (EUC_2D only), for the benchmarks."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

DEFAULT_DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "tsplib"


def read_coordinates(path: Path) -> NDArray[np.float64]:
    """The city coordinates of a TSPLIB ``.tsp`` file with ``EDGE_WEIGHT_TYPE : EUC_2D``."""
    text = path.read_text()
    if not re.search(r"EDGE_WEIGHT_TYPE\s*:\s*EUC_2D", text):
        raise ValueError(f"{path}: only EUC_2D instances are supported")
    section = text.split("NODE_COORD_SECTION", 1)[1]
    rows = []
    for line in section.splitlines():
        parts = line.split()
        if not parts or parts[0] == "EOF":
            continue
        rows.append((float(parts[1]), float(parts[2])))
    return np.asarray(rows)


def distance_matrix(xy: NDArray[np.float64]) -> NDArray[np.float64]:
    """TSPLIB's EUC_2D distances: Euclidean, rounded half up to an integer (``nint``)."""
    d = np.hypot(*(xy[:, None, :] - xy[None, :, :]).transpose(2, 0, 1))
    return np.floor(d + 0.5)


def optima(data: Path) -> dict[str, float]:
    """The optimal tour lengths listed in the data folder's README table."""
    found = {}
    for line in (data / "README.md").read_text().splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) == 3 and cells[2].isdigit():
            found[cells[0]] = float(cells[2])
    return found
