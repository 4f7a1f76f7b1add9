"""Small array helpers for the compiled kernels, written out as loops.

numba compiles its own versions of ``np.interp``, ``np.searchsorted``, ``np.ptp``, ``np.max`` and of
copying one array into a slice of another for every kernel that uses them, with their error
handling (message formatting included): seconds of compilation on the first run for a few
lines of work. These helpers do the same arithmetic, in the same order, with none of that.
"""

from __future__ import annotations

import math

import numba

from ..compiling import inner_kernel
from .bundles import FloatArray

__all__ = [
    "copy_into",
    "copy_rows_into",
    "interpolate",
    "largest",
    "search_left",
    "search_right",
    "spread",
]


@inner_kernel
def search_left(a: FloatArray, x: float) -> int:  # pragma: no cover - compiled
    """The first index i of the sorted ``a`` with a[i] >= x (``np.searchsorted(a, x)``)."""
    low, high = 0, a.shape[0]
    while low < high:
        middle = (low + high) >> 1
        if a[middle] < x:
            low = middle + 1
        else:
            high = middle
    return low


@inner_kernel
def search_right(a: FloatArray, x: float) -> int:  # pragma: no cover - compiled
    """The first index i of the sorted ``a`` with a[i] > x (``side="right"``)."""
    low, high = 0, a.shape[0]
    while low < high:
        middle = (low + high) >> 1
        if a[middle] <= x:
            low = middle + 1
        else:
            high = middle
    return low


@numba.njit(cache=True)
def interpolate(x: float, xp: FloatArray, fp: FloatArray) -> float:  # pragma: no cover - compiled
    """``np.interp(x, xp, fp)`` for one ``x``: the same cases and the same formula (numpy's
    ``arr_interp``), so the same bits."""
    n = xp.shape[0]
    if n == 1:
        return float(fp[0])
    if math.isnan(x):
        return x
    if x > xp[n - 1]:
        return float(fp[n - 1])
    if x < xp[0]:
        return float(fp[0])
    j = search_right(xp, x) - 1
    if j == n - 1 or xp[j] == x:
        return float(fp[j])
    slope = (fp[j + 1] - fp[j]) / (xp[j + 1] - xp[j])
    y: float = slope * (x - xp[j]) + fp[j]
    if math.isnan(y):  # nan one way: try the other
        y = slope * (x - xp[j + 1]) + fp[j + 1]
        if math.isnan(y) and fp[j] == fp[j + 1]:
            y = fp[j]
    return y


@numba.njit(cache=True)
def spread(values: FloatArray) -> float:  # pragma: no cover - compiled
    """max - min of a non-empty 1-D array (``np.ptp``)."""
    low = high = values[0]
    for value in values[1:]:
        low, high = min(low, value), max(high, value)
    return float(high - low)


@numba.njit(cache=True)
def largest(values: FloatArray) -> float:  # pragma: no cover - compiled
    """The largest value of a 1-D array (``np.max``: NaN if any value is NaN), or -inf if it
    is empty (where ``np.max`` raises)."""
    best = -math.inf
    for value in values:
        if math.isnan(value):
            return float(value)
        best = max(best, value)
    return float(best)


@inner_kernel
def copy_into(target: FloatArray, source: FloatArray) -> None:  # pragma: no cover - compiled
    """target[:] = source, for 1-D arrays of the same length."""
    for k in range(target.shape[0]):
        target[k] = source[k]


@inner_kernel
def copy_rows_into(target: FloatArray, source: FloatArray) -> None:  # pragma: no cover
    """target[:, :] = source, for 2-D arrays of the same shape."""
    for k in range(target.shape[0]):
        for c in range(target.shape[1]):
            target[k, c] = source[k, c]
