"""Defuzzification: a sampled output membership curve to one crisp value (centroid, bisector,
mean / smallest / largest of maxima)."""

from __future__ import annotations

import math
from typing import Literal

import numba
import numpy as np
from numpy.typing import NDArray

from ..compiling import inner_kernel

__all__ = [
    "DEFUZZIFICATION_METHODS",
    "Defuzzification",
    "defuzzify",
    "defuzzify_curve",
    "defuzzify_range",
]

FloatArray = NDArray[np.float64]
Defuzzification = Literal["centroid", "bisector", "mom", "som", "lom"]
DEFUZZIFICATION_METHODS: tuple[str, ...] = ("centroid", "bisector", "mom", "som", "lom")


@numba.njit(cache=True)
def defuzzify_curve(
    universe: FloatArray, curve: FloatArray, method: int
) -> float:  # pragma: no cover - compiled
    """Defuzzify a sampled membership curve (0 centroid, 1 bisector, 2 mom, 3 som, 4 lom).

    The centroid and bisector treat the curve as piecewise linear between samples, which is
    exact for the sampled curve (and what scikit-fuzzy does). A curve of zero area gives the
    middle of the universe.
    """
    k = universe.shape[0]
    if method != 1:
        # int64: a literal 0 would have numba compile defuzzify_range a second time
        return defuzzify_range(universe, curve, method, np.int64(0), k - 1)  # type: ignore[arg-type]
    total = 0.0
    for i in range(k - 1):
        total += 0.5 * (universe[i + 1] - universe[i]) * (curve[i] + curve[i + 1])
    if total <= 0.0:
        return float(0.5 * (universe[0] + universe[k - 1]))
    half = 0.5 * total
    running = 0.0
    for i in range(k - 1):
        x1, x2 = universe[i], universe[i + 1]
        y1, y2 = curve[i], curve[i + 1]
        area = 0.5 * (x2 - x1) * (y1 + y2)
        if running + area >= half:
            # solve for the split point inside this trapezoid: area left of t = need
            need = half - running
            width = x2 - x1
            slope = (y2 - y1) / width
            if abs(slope) < 1e-15:
                return float(x1 + need / y1 if y1 > 0 else x1)
            # y1 t + slope t^2 / 2 = need
            disc = y1 * y1 + 2.0 * slope * need
            t = (-y1 + math.sqrt(max(disc, 0.0))) / slope
            return float(x1 + min(max(t, 0.0), width))
        running += area
    return float(universe[k - 1])


@inner_kernel
def defuzzify_range(
    universe: FloatArray, curve: FloatArray, method: int, low: int, high: int
) -> float:  # pragma: no cover - compiled
    """:func:`defuzzify_curve` (but the bisector) of a curve that is zero outside the samples
    ``low..high`` (none if ``high < low``), reading only those: the centroid's sums skip
    intervals where the curve is zero at both ends, which add exactly zero; a maximum above
    zero lies inside. The same result, bit for bit."""
    k = universe.shape[0]
    if high < low:
        return float(0.5 * (universe[0] + universe[k - 1]))
    if method == 0:
        total = 0.0
        moment = 0.0
        for i in range(max(low - 1, 0), min(high, k - 2) + 1):
            x1, x2 = universe[i], universe[i + 1]
            y1, y2 = curve[i], curve[i + 1]
            total += 0.5 * (x2 - x1) * (y1 + y2)
            moment += (x2 - x1) * (y1 * (2.0 * x1 + x2) + y2 * (x1 + 2.0 * x2)) / 6.0
        if total <= 0.0:
            return float(0.5 * (universe[0] + universe[k - 1]))
        return moment / total
    peak = 0.0
    for i in range(low, high + 1):
        peak = max(peak, curve[i])
    if peak <= 0.0:
        return float(0.5 * (universe[0] + universe[k - 1]))
    total = 0.0
    count = 0
    smallest = np.inf
    largest = -np.inf
    for i in range(low, high + 1):
        if curve[i] == peak:
            total += universe[i]
            count += 1
            smallest = min(smallest, universe[i])
            largest = max(largest, universe[i])
    if method == 2:
        return total / count
    if method == 3:
        return float(smallest)
    return float(largest)


def defuzzify(universe: FloatArray, curve: FloatArray, method: Defuzzification) -> float:
    """Defuzzify the membership ``curve`` sampled on ``universe`` by ``method``."""
    value: float = defuzzify_curve(
        np.ascontiguousarray(universe, dtype=float),
        np.ascontiguousarray(curve, dtype=float),
        DEFUZZIFICATION_METHODS.index(method),
    )
    return float(value)
