"""Compiled Mamdani inference over a batch of inputs: fuzzify, fire the rules, aggregate the
clipped output sets, defuzzify. The system's arrays come packed as one tuple (see
:meth:`shoal.fuzzy.MamdaniSystem.tables`)."""

from __future__ import annotations

from typing import Any

import numba
import numpy as np
from numpy.typing import NDArray

from .defuzzify import defuzzify_curve
from .membership import membership

__all__ = ["infer", "infer_parallel", "infer_row", "scalar_function"]

FloatArray = NDArray[np.float64]


@numba.njit(cache=True)
def infer_row(
    values: FloatArray,
    tables: tuple[Any, ...],
    degrees: FloatArray,
    strength: FloatArray,
    active: NDArray[np.int64],
    curve: FloatArray,
) -> float:  # pragma: no cover - compiled
    """Mamdani inference for one set of input ``values``; the last four are scratch space.

    ``tables`` = (low, high, kinds, params, antecedents, consequents, weights, product,
    universe, output_curves, method): the input ranges, the input sets as (n_inputs, max_sets)
    kinds and (n_inputs, max_sets, 4) parameters, the rules, and the output sets sampled on
    ``universe`` as (n_output_sets, K).
    """
    (
        low,
        high,
        kinds,
        params,
        antecedents,
        consequents,
        weights,
        product,
        universe,
        output_curves,
        method,
    ) = tables
    n_inputs = values.shape[0]
    n_out, k = output_curves.shape
    for i in range(n_inputs):
        x = min(max(values[i], low[i]), high[i])
        for s in range(kinds.shape[1]):
            if kinds[i, s] >= 0:
                degrees[i, s] = membership(kinds[i, s], params[i, s], x)
    strength[:] = 0.0
    for r in range(antecedents.shape[0]):
        fire = 1.0
        for i in range(n_inputs):
            a = antecedents[r, i]
            if a < 0:
                continue
            if product:
                fire *= degrees[i, a]
            else:
                fire = min(fire, degrees[i, a])
        fire *= weights[r]
        c = consequents[r]
        if fire > strength[c]:
            strength[c] = fire
    # only the output sets that fire take part in the aggregation
    n_active = 0
    for c in range(n_out):
        if strength[c] > 0.0:
            active[n_active] = c
            n_active += 1
    for j in range(k):
        value = 0.0
        for a in range(n_active):
            c = active[a]
            clipped = min(strength[c], output_curves[c, j])
            if clipped > value:
                value = clipped
        curve[j] = value
    return float(defuzzify_curve(universe, curve, method))


@numba.njit(cache=True)
def infer_range(
    inputs: FloatArray, tables: tuple[Any, ...], out: FloatArray, start: int, stop: int
) -> None:  # pragma: no cover - compiled
    """Rows ``start..stop`` of a batch, with their own scratch space."""
    kinds, output_curves = tables[2], tables[9]
    n_out, k = output_curves.shape
    degrees = np.zeros((inputs.shape[1], kinds.shape[1]))
    strength = np.zeros(n_out)
    active = np.zeros(n_out, dtype=np.int64)
    curve = np.zeros(k)
    for row in range(start, stop):
        out[row] = infer_row(inputs[row], tables, degrees, strength, active, curve)


@numba.njit(cache=True)
def infer(inputs: FloatArray, tables: tuple[Any, ...], out: FloatArray) -> None:
    """Mamdani inference for a small batch on one thread: ``inputs`` (N, n) -> ``out`` (N,)."""
    infer_range(inputs, tables, out, 0, inputs.shape[0])  # pragma: no cover - compiled


@numba.njit(cache=True, parallel=True)
def infer_parallel(inputs: FloatArray, tables: tuple[Any, ...], out: FloatArray) -> None:
    """The same for a large batch, in parallel over blocks of 512 rows."""
    n = inputs.shape[0]  # pragma: no cover - compiled
    block = 512
    for b in numba.prange((n + block - 1) // block):
        infer_range(inputs, tables, out, b * block, min(n, (b + 1) * block))


def scalar_function(tables: tuple[Any, ...], n_inputs: int) -> object:
    """A compiled ``f(a, b)`` for a two-input system with its tables frozen in as constants:
    one call then costs little more than the inference itself."""
    shape = (n_inputs, tables[2].shape[1])
    n_out, k = tables[9].shape

    @numba.njit
    def evaluate(a: float, b: float) -> float:  # pragma: no cover - compiled
        values = np.empty(2)
        values[0], values[1] = a, b
        return infer_row(
            values,
            tables,
            np.empty(shape),
            np.empty(n_out),
            np.empty(n_out, dtype=np.int64),
            np.empty(k),
        )

    return evaluate
