"""Compiled Mamdani inference over a batch of inputs: fuzzify, fire the rules, aggregate the
clipped output sets, defuzzify. The system's arrays come packed as one tuple (see
:meth:`shoal.fuzzy.MamdaniSystem.tables`).

The batch goes through in two loops over its rows, with no call per row: the input sets'
degrees and the rules' strengths (one per output set: rules with the same consequent clip the
same curve), a row at a time in a small work space; then aggregation and defuzzification.
Only the output sets that fire are aggregated, each only over the samples where it is above
zero (``support``); the rest of the aggregated curve is zero, which adds exactly nothing to a
centroid's sums and cannot be a maximum, so the result is the same, bit for bit, as
aggregating the whole universe. The bisector, which walks the whole curve, gets it whole.

A system packs the method of one phase and None for the other's (and no maxima tables for a
system defuzzified from its curve): numba then compiles, for each kind of system, only its own
phase (:func:`_defuzzify_rows`).
"""

from __future__ import annotations

from typing import Any

import numba
import numpy as np
from numpy.typing import NDArray

from ..compiling import inner_kernel
from .defuzzification import defuzzify_curve, defuzzify_range
from .membership import membership

__all__ = [
    "infer",
    "infer_parallel",
    "infer_range",
    "scalar_function",
]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

_BISECTOR, _MEAN_OF_MAXIMA, _SMALLEST_OF_MAXIMA = 1, 2, 3


@numba.njit(cache=True, inline="always")
def _degrees(
    inputs: FloatArray,
    row: int,
    low: FloatArray,
    high: FloatArray,
    kinds: IntArray,
    params: FloatArray,
    degrees: FloatArray,
) -> None:  # pragma: no cover - compiled
    """``degrees[i, s]``: the degree of input ``i`` of batch row ``row`` in its set ``s``, the
    input first clipped to its range [``low[i]``, ``high[i]``]."""
    for i in range(inputs.shape[1]):
        x = min(max(inputs[row, i], low[i]), high[i])
        for s in range(kinds.shape[1]):
            if kinds[i, s] >= 0:
                degrees[i, s] = membership(kinds[i, s], params[i, s], x)


@numba.njit(cache=True, inline="always")
def _strengths(
    degrees: FloatArray,
    antecedents: IntArray,
    consequents: IntArray,
    weights: FloatArray,
    product: bool,
    group_start: IntArray,
    group_order: IntArray,
    strength: FloatArray,
) -> None:  # pragma: no cover - compiled
    """``strength[c]``: the strongest firing, for one row's ``degrees`` (:func:`_degrees`), of
    the rules whose consequent is output set ``c`` (AND by minimum, or by product; times the
    rule's weight).

    Only the rules whose set of the first input has a degree above zero are fired, and those
    that take any value of it, and each only until an antecedent of degree zero: such a rule
    fires at zero, which changes no strength. The rules in ``group_order`` are grouped by
    their set of the first input, group s from ``group_start[s]`` (the last group: any)."""
    start, order = group_start, group_order
    n_groups = start.shape[0] - 1
    strength[:] = 0.0
    for group in range(n_groups):
        if group < n_groups - 1 and degrees[0, group] <= 0.0:
            continue
        for q in range(start[group], start[group + 1]):
            r = order[q]
            fire = 1.0
            for i in range(antecedents.shape[1]):
                a = antecedents[r, i]
                if a < 0:  # any
                    continue
                degree = degrees[i, a]
                if degree <= 0.0:  # it fires at zero: no strength changes
                    fire = 0.0
                    break
                fire = fire * degree if product else min(fire, degree)
            fire *= weights[r]
            c = consequents[r]
            if fire > strength[c]:
                strength[c] = fire


@numba.njit(cache=True, inline="always")
def _aggregate_rows(
    strength: FloatArray,
    curves: FloatArray,
    support: IntArray,
    universe: FloatArray,
    method: int,
    out: FloatArray,
) -> None:  # pragma: no cover - compiled
    """``out[row]``: the output sets clipped at their strengths and aggregated by maximum,
    each over the samples where it is above zero (``support[c]``: its first and last such
    sample), then defuzzified by ``method`` (centroid or bisector)."""
    n_out, k = curves.shape
    curve = np.zeros(k)
    for row in range(strength.shape[0]):
        # the samples where the aggregated curve may be above zero (int64 from the start: a
        # literal -1 would have numba compile defuzzify_range twice)
        low, high = k, np.int64(-1)
        for c in range(n_out):
            level = strength[row, c]
            if level > 0.0:
                low, high = min(low, support[c, 0]), max(high, support[c, 1])
                for j in range(support[c, 0], support[c, 1] + 1):
                    clipped = min(level, curves[c, j])
                    if clipped > curve[j]:
                        curve[j] = clipped
        if method == _BISECTOR:
            out[row] = defuzzify_curve(universe, curve, method)
        else:
            out[row] = defuzzify_range(universe, curve, method, low, high)  # type: ignore[arg-type]
        for j in range(low, high + 1):  # zero again, for the next row
            curve[j] = 0.0


@numba.njit(cache=True, inline="always")
def _reach_above(
    curve: FloatArray, crest: int, level: float, first: int, last: int
) -> tuple[int, int]:  # pragma: no cover - compiled
    """The first and last samples of ``curve`` at or above ``level`` (0 < level <= its top),
    for a curve that rises to its top at ``crest`` and falls after it: they are one run, found
    by bisection on each side (``first``, ``last``: its samples above zero)."""
    low, high = first, crest  # the first sample >= level on the rise
    while low < high:
        middle = (low + high) // 2
        if curve[middle] >= level:
            high = middle
        else:
            low = middle + 1
    start = low
    low, high = crest, last  # the last sample >= level on the fall
    while low < high:
        middle = (low + high + 1) // 2
        if curve[middle] >= level:
            low = middle
        else:
            high = middle - 1
    return start, low


@numba.njit(cache=True, inline="always")
def _peak_runs(
    curves: FloatArray,
    support: IntArray,
    crests: IntArray,
    peaking: IntArray,
    n_peaking: int,
    peak: float,
    runs: IntArray,
) -> None:  # pragma: no cover - compiled
    """Where each of the sets ``peaking[:n_peaking]`` (each rising then falling) is at or above
    ``peak``: its run of samples (:func:`_reach_above`), into ``runs`` in order of start."""
    for q in range(n_peaking):
        c = peaking[q]
        start, end = _reach_above(curves[c], crests[c], peak, support[c, 0], support[c, 1])
        at = q
        while at > 0 and runs[at - 1, 0] > start:
            runs[at, 0], runs[at, 1] = runs[at - 1, 0], runs[at - 1, 1]
            at -= 1
        runs[at, 0], runs[at, 1] = start, end


@numba.njit(cache=True, inline="always")
def _sum_runs(
    runs: IntArray, n_runs: int, universe: FloatArray
) -> tuple[float, int, float, float]:  # pragma: no cover - compiled
    """The sum, count, smallest and largest of ``universe`` over the union of the first
    ``n_runs`` runs (sorted by start), each sample once, in order."""
    total, count, smallest, largest = 0.0, 0, np.inf, -np.inf
    done = -1  # the last sample summed
    for q in range(n_runs):
        for j in range(max(runs[q, 0], done + 1), runs[q, 1] + 1):
            total += universe[j]
            count += 1
            smallest, largest = min(smallest, universe[j]), max(largest, universe[j])
        done = max(done, runs[q, 1])
    return total, count, smallest, largest


@numba.njit(cache=True, inline="always")
def _scan_runs(
    strength: FloatArray,
    curves: FloatArray,
    peaking: IntArray,
    n_peaking: int,
    peak: float,
    low: int,
    high: int,
    runs: IntArray,
) -> int:  # pragma: no cover - compiled
    """The runs of samples ``low..high`` where one of the sets ``peaking[:n_peaking]``, clipped
    at its ``strength``, is at ``peak``, into ``runs`` in order; returns how many. A scan, for
    sets that do not simply rise and fall."""
    n_runs = 0
    for j in range(low, high + 1):
        at_peak = False
        for q in range(n_peaking):
            c = peaking[q]
            at_peak = at_peak or min(strength[c], curves[c, j]) == peak
        if at_peak and n_runs > 0 and runs[n_runs - 1, 1] == j - 1:
            runs[n_runs - 1, 1] = j  # the run goes on
        elif at_peak:
            runs[n_runs, 0], runs[n_runs, 1] = j, j
            n_runs += 1
    return n_runs


@numba.njit(cache=True, inline="always")
def _maxima_rows(
    strength: FloatArray,
    curves: FloatArray,
    support: IntArray,
    heights: FloatArray,
    crests: IntArray,
    universe: FloatArray,
    method: int,
    out: FloatArray,
) -> None:  # pragma: no cover - compiled
    """``out[row]``: the mean (``method`` 2), smallest (3) or largest (4) of the maxima of the
    aggregated output, without aggregating it all.

    The aggregated curve's peak is the largest of min(strength_c, height_c) over the firing
    sets (``heights``: each sampled set's highest value; maxima and minima commute); only the
    sets that reach it can be at the peak, and set c is at the peak exactly where its curve is
    at or above it. For a set that rises and then falls (``crests[c]`` >= 0) those samples are
    one run, found by bisection; the maxima are the samples of the union of the runs, read in
    order: the same samples, summed in the same order, as a scan of the whole aggregated
    curve, which is how a row with another set at the peak finds its runs."""
    n_out, k = curves.shape
    middle = 0.5 * (universe[0] + universe[k - 1])
    peaking = np.empty(n_out, np.int64)  # the sets that reach the peak
    runs = np.empty((max(n_out, k), 2), np.int64)  # the runs of samples at the peak, by start
    for row in range(strength.shape[0]):
        peak = 0.0
        for c in range(n_out):
            if strength[row, c] > 0.0:
                peak = max(peak, min(strength[row, c], heights[c]))
        if peak <= 0.0:
            out[row] = middle
            continue
        low, high, n_peaking, runs_known = k, -1, 0, True
        for c in range(n_out):
            if strength[row, c] > 0.0 and min(strength[row, c], heights[c]) == peak:
                low, high = min(low, support[c, 0]), max(high, support[c, 1])
                peaking[n_peaking] = c
                n_peaking += 1
                runs_known = runs_known and crests[c] >= 0
        n_runs = n_peaking
        if runs_known:
            _peak_runs(curves, support, crests, peaking, n_peaking, peak, runs)
        else:
            n_runs = _scan_runs(strength[row], curves, peaking, n_peaking, peak, low, high, runs)
        total, count, smallest, largest = _sum_runs(runs, n_runs, universe)
        if method == _MEAN_OF_MAXIMA:
            out[row] = total / count
        else:
            out[row] = smallest if method == _SMALLEST_OF_MAXIMA else largest


@inner_kernel
def _firing(rows: FloatArray, tables: tuple[Any, ...]) -> FloatArray:  # pragma: no cover
    """The rules' strengths for each row of a batch, (N, n_output_sets): row by row, its input
    sets' degrees (:func:`_degrees`), then the rules fired (:func:`_strengths`)."""
    low, high, kinds, params, antecedents, consequents, weights, product = tables[:8]
    curves, group_start, group_order = tables[9], tables[14], tables[15]
    degrees = np.zeros((rows.shape[1], kinds.shape[1]))  # one row's, written over by the next
    strength = np.empty((rows.shape[0], curves.shape[0]))
    for row in range(rows.shape[0]):
        _degrees(rows, row, low, high, kinds, params, degrees)
        _strengths(
            degrees,
            antecedents,
            consequents,
            weights,
            product,
            group_start,
            group_order,
            strength[row],
        )
    return strength


@inner_kernel
def _defuzzify_rows(
    strength: FloatArray,
    universe: FloatArray,
    curves: FloatArray,
    support: IntArray,
    heights: FloatArray | None,
    crests: IntArray | None,
    curve_method: int | None,
    maxima_method: int | None,
    out: FloatArray,
) -> None:  # pragma: no cover - compiled
    """``out[row]``: the rules' ``strength`` (N, n_output_sets) defuzzified, from the aggregated
    curve by ``curve_method`` (:func:`_aggregate_rows`) or from the maxima by
    ``maxima_method`` (:func:`_maxima_rows`), whichever is not None. numba prunes the branch
    of the method that is None by its type: each kind of system compiles its own phase only."""
    if curve_method is not None:
        _aggregate_rows(strength, curves, support, universe, curve_method, out)
    if maxima_method is not None:  # (then heights and crests are arrays)
        _maxima_rows(
            strength,
            curves,
            support,
            heights,  # type: ignore[arg-type]
            crests,  # type: ignore[arg-type]
            universe,
            maxima_method,
            out,
        )


@inner_kernel
def infer_range(
    inputs: FloatArray, tables: tuple[Any, ...], out: FloatArray, start: int, stop: int
) -> None:  # pragma: no cover - compiled
    """Mamdani inference for rows ``start..stop`` of a batch, with their own work space.

    ``tables`` = (low, high, kinds, params, antecedents, consequents, weights, product,
    universe, output_curves, curve_method, support, heights, crests, group_start, group_order,
    maxima_method): the input ranges, the input sets as (n_inputs, max_sets) kinds and
    (n_inputs, max_sets, 4) parameters, the rules, the output sets sampled on ``universe`` as
    (n_output_sets, K), the defuzzification method if it is a curve's (0 centroid, 1
    bisector; else None), each output set's first and last sample above zero
    (n_output_sets, 2), for a system defuzzified by its maxima each set's highest sample and
    where a rising-then-falling one peaks (-1: it does not; see :func:`_maxima_rows`; else
    None), the rules grouped by their set of the first input (see :func:`_strengths`), and
    the method if it is by maxima (2 mean, 3 smallest, 4 largest; else None).
    """
    universe, curves, curve_method, support, heights, crests = tables[8:14]
    strength = _firing(inputs[start:stop], tables)
    _defuzzify_rows(
        strength, universe, curves, support, heights, crests, curve_method, tables[16],
        out[start:stop],
    )  # fmt: skip


@numba.njit(cache=True)
def infer(inputs: FloatArray, tables: tuple[Any, ...], out: FloatArray) -> None:
    """Mamdani inference for a batch on one thread: ``inputs`` (N, n) -> ``out`` (N,)."""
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

    @numba.njit
    def evaluate(a: float, b: float) -> float:  # pragma: no cover - compiled
        values = np.empty((1, 2))
        values[0, 0], values[0, 1] = a, b
        out = np.empty(1)
        infer_range(values, tables, out, 0, 1)
        return float(out[0])

    return evaluate
