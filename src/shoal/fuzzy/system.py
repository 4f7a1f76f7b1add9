"""Mamdani systems: rules joining input sets to output sets, evaluated in batches, and the
classic query table a system compiles to."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import ClassVar, Literal, cast

import numpy as np
from numpy.typing import NDArray

from ..compiling import FastKernel
from ..errors import ScenarioError
from .defuzzification import DEFUZZIFICATION_METHODS, Defuzzification
from .inference import infer, infer_parallel, scalar_function
from .membership import SHAPES, FuzzyVariable

__all__ = ["AndMethod", "MamdaniSystem", "QueryTable", "Rule"]

FloatArray = NDArray[np.float64]
#: The most samples of an output universe (the scenario's limit on ``controller.resolution``).
MAX_RESOLUTION = 10_001
AndMethod = Literal["min", "prod"]


@dataclass(frozen=True)
class Rule:
    """IF input_0 is A_0 AND ... THEN output is B (with ``weight``); antecedent -1 means any."""

    antecedents: tuple[int, ...]
    consequent: int
    weight: float = 1.0


def _supports(curves: FloatArray) -> NDArray[np.int64]:
    """Each sampled curve's first and last sample above zero, (n, 2); (K, -1) if none."""
    k = curves.shape[1]
    support = np.tile(np.array([k, -1], dtype=np.int64), (len(curves), 1))
    for c, curve in enumerate(curves):
        above = np.flatnonzero(curve > 0.0)
        if above.size:
            support[c] = above[0], above[-1]
    return support


def _crests(curves: FloatArray) -> NDArray[np.int64]:
    """Each sampled curve's first highest sample where the curve rises to it and falls after
    it (never down, then never up: a triangle, a trapezoid, a bell), else -1."""
    crests = np.full(len(curves), -1, dtype=np.int64)
    for c, curve in enumerate(curves):
        top = int(np.argmax(curve))
        if np.all(np.diff(curve[: top + 1]) >= 0.0) and np.all(np.diff(curve[top:]) <= 0.0):
            crests[c] = top
    return crests


def _rule_groups(rules: Sequence[Rule], n_sets: int) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """The rules grouped by their set of the first input (``n_sets`` of them; a last group
    for the rules that take any value of it): (start (n_sets + 2,), order (n_rules,))."""
    first = np.array([r.antecedents[0] if r.antecedents[0] >= 0 else n_sets for r in rules])
    order = np.argsort(first, kind="stable").astype(np.int64)
    counts = np.bincount(first, minlength=n_sets + 1) if len(rules) else np.zeros(n_sets + 1)
    start = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
    return start, order


@dataclass(frozen=True)
class MamdaniSystem:
    """A Mamdani fuzzy inference system with one output.

    Attributes
    ----------
    name : str
    inputs : tuple of FuzzyVariable
    output : FuzzyVariable
    rules : tuple of Rule
    and_method : {"min", "prod"}
    defuzzification : {"centroid", "bisector", "mom", "som", "lom"}
    resolution : int
        Number of samples of the output universe (MATLAB's default is 101).
    semantics : "piecewise"
        How the sampled output is defuzzified: as a piecewise-linear curve (scikit-fuzzy's
        reading). :class:`~shoal.fuzzy.matlab.FisSystem` evaluates MATLAB's way.
    """

    semantics: ClassVar[str] = "piecewise"

    name: str
    inputs: tuple[FuzzyVariable, ...]
    output: FuzzyVariable
    rules: tuple[Rule, ...]
    and_method: AndMethod = "min"
    defuzzification: Defuzzification = "centroid"
    resolution: int = 101
    _compiled: dict[str, object] = field(default_factory=dict, compare=False, repr=False)

    def __post_init__(self) -> None:
        if self.and_method not in ("min", "prod"):
            raise ScenarioError(f"fuzzy system {self.name!r}: unknown AND method")
        if self.defuzzification not in DEFUZZIFICATION_METHODS:
            raise ScenarioError(
                f"fuzzy system {self.name!r}: unknown defuzzification {self.defuzzification!r}"
            )
        if not 2 <= self.resolution <= MAX_RESOLUTION:
            raise ScenarioError(
                f"fuzzy system {self.name!r}: resolution must be 2..{MAX_RESOLUTION:,}, got "
                f"{self.resolution:,}"
            )
        for variable in (*self.inputs, self.output):
            for mf in variable.sets:
                if mf.shape not in SHAPES:
                    raise ScenarioError(
                        f"fuzzy system {self.name!r}: {variable.name!r} set {mf.name!r} is a "
                        f"{mf.shape}; this compiled engine takes {', '.join(SHAPES)} (a FisSystem "
                        "takes every MATLAB shape)"
                    )
        for r, rule in enumerate(self.rules):
            if len(rule.antecedents) != len(self.inputs):
                raise ScenarioError(f"fuzzy system {self.name!r}: rule {r + 1} has the wrong size")
            for i, a in enumerate(rule.antecedents):
                if not -1 <= a < len(self.inputs[i].sets):
                    raise ScenarioError(
                        f"fuzzy system {self.name!r}: rule {r + 1} names set {a + 1} of input "
                        f"{self.inputs[i].name!r}, which has {len(self.inputs[i].sets)}"
                    )
            if not 0 <= rule.consequent < len(self.output.sets):
                raise ScenarioError(f"fuzzy system {self.name!r}: rule {r + 1} has a bad output")
            if not 0.0 <= rule.weight <= 1.0:  # NaN fails too
                raise ScenarioError(
                    f"fuzzy system {self.name!r}: rule {r + 1}'s weight must be 0..1, got "
                    f"{rule.weight:g}"
                )

    @property
    def universe(self) -> FloatArray:
        """The sampled output universe."""
        low, high = self.output.range
        return np.linspace(low, high, self.resolution)

    def tables(self) -> tuple[object, ...]:
        """The system packed as the compiled kernels read it (see
        :func:`~shoal.fuzzy.inference.infer_range`), built once."""
        cached = self._compiled.get("arrays")
        if cached is None:
            n_inputs = len(self.inputs)
            width = max(len(v.sets) for v in self.inputs)
            kinds = np.full((n_inputs, width), -1, dtype=np.int64)
            params = np.zeros((n_inputs, width, 4))
            for i, variable in enumerate(self.inputs):
                for s, mf in enumerate(variable.sets):
                    kinds[i, s] = SHAPES[mf.shape]
                    params[i, s, : len(mf.params)] = mf.params
            universe = self.universe
            curves = np.stack([mf(universe) for mf in self.output.sets])
            method = DEFUZZIFICATION_METHODS.index(self.defuzzification)
            by_maxima = self.defuzzification in ("mom", "som", "lom")
            cached = (
                np.array([v.range[0] for v in self.inputs], dtype=float),
                np.array([v.range[1] for v in self.inputs], dtype=float),
                kinds,
                params,
                np.array([r.antecedents for r in self.rules], dtype=np.int64).reshape(
                    len(self.rules), n_inputs
                ),
                np.array([r.consequent for r in self.rules], dtype=np.int64),
                np.array([r.weight for r in self.rules], dtype=float),
                self.and_method == "prod",
                universe,
                np.ascontiguousarray(curves),
                None if by_maxima else method,  # the curve's defuzzification
                _supports(curves),
                # the maxima's tables, for a system defuzzified by its maxima only
                np.ascontiguousarray(curves.max(axis=1)) if by_maxima else None,
                _crests(curves) if by_maxima else None,
                *_rule_groups(self.rules, len(self.inputs[0].sets)),
                method if by_maxima else None,  # the maxima's
            )
            self._compiled["arrays"] = cached
        return cast(tuple[object, ...], cached)

    def evaluate(self, inputs: Sequence[float] | FloatArray) -> FloatArray:
        """Crisp output for each row of ``inputs`` (shape (N, n_inputs), or one row).

        Inputs outside their variable's range are clipped to it; where no rule fires the output
        is the middle of the output range.
        """
        x = np.ascontiguousarray(np.atleast_2d(np.asarray(inputs, dtype=float)))
        if x.shape[1] != len(self.inputs):
            raise ValueError(f"{self.name}: expected {len(self.inputs)} inputs, got {x.shape[1]}")
        if not x.flags.writeable:  # one type of argument for the bound kernel
            x = x.copy()
        out = np.empty(len(x))
        self.evaluate_into(x, out)
        return out

    def evaluate_into(self, inputs: FloatArray, out: FloatArray) -> None:
        """:meth:`evaluate` for ``inputs`` already a C-contiguous, writeable (N, n_inputs)
        float array, into ``out`` (N,): nothing is checked (for callers that build the batch
        themselves, such as a controller at every step)."""
        # threads pay off only on large batches; a step of a simulation is a small one
        if len(inputs) >= 4096:
            infer_parallel(inputs, self.tables(), out)
        else:
            serial = self._compiled.get("serial")
            if serial is None:
                serial = self._compiled["serial"] = FastKernel(infer)
            cast(FastKernel, serial)(inputs, self.tables(), out)

    def __call__(self, *values: float) -> float:
        """Crisp output for one set of input values: ``system(e, de)``.

        For two-input systems the first call compiles a function with this system's tables
        built in (about a second), which makes every later call a few microseconds.
        """
        if len(values) != 2 or len(self.inputs) != 2:
            return float(self.evaluate(values)[0])
        scalar = self._compiled.get("scalar")
        if scalar is None:
            scalar = self._compiled["scalar"] = scalar_function(self.tables(), 2)
        return float(scalar(float(values[0]), float(values[1])))  # type: ignore[operator]

    def aggregated(self, values: Sequence[float]) -> FloatArray:
        """The aggregated output membership curve on :attr:`universe`, for inspection."""
        degrees = [
            np.array([float(mf(min(max(v, var.range[0]), var.range[1]))[0]) for mf in var.sets])
            for v, var in zip(values, self.inputs, strict=True)
        ]
        strength = np.zeros(len(self.output.sets))
        for rule in self.rules:
            parts = [degrees[i][a] for i, a in enumerate(rule.antecedents) if a >= 0]
            fire = float(np.prod(parts)) if self.and_method == "prod" else min(parts, default=1.0)
            strength[rule.consequent] = max(strength[rule.consequent], fire * rule.weight)
        universe = self.universe
        curves = np.stack([mf(universe) for mf in self.output.sets])
        return np.asarray(np.max(np.minimum(strength[:, None], curves), axis=0))

    def query_table(self, points: int | Sequence[int] = 61) -> QueryTable:
        """Compile the system to a lookup table over the inputs' ranges (the classic fuzzy
        control query table): ``points`` samples per input, evaluated once."""
        counts = [points] * len(self.inputs) if isinstance(points, int) else list(points)
        axes = [np.linspace(*v.range, c) for v, c in zip(self.inputs, counts, strict=True)]
        mesh = np.meshgrid(*axes, indexing="ij")
        grid = np.stack([m.ravel() for m in mesh], axis=1)
        values = self.evaluate(grid).reshape([len(a) for a in axes])
        return QueryTable(tuple(axes), values)


@dataclass(frozen=True)
class QueryTable:
    """A fuzzy controller compiled to a table: the output at the nearest table node."""

    axes: tuple[FloatArray, ...]
    values: FloatArray

    def __call__(self, *values: float) -> float:
        """Output at the node nearest to one set of input values."""
        index = []
        for value, axis in zip(values, self.axes, strict=True):
            step = (axis[-1] - axis[0]) / (len(axis) - 1)
            index.append(min(max(round((value - axis[0]) / step), 0), len(axis) - 1))
        return float(self.values[tuple(index)])

    def evaluate(self, inputs: Sequence[float] | FloatArray) -> FloatArray:
        """Output at the node nearest to each row of ``inputs`` (clipped to the table)."""
        x = np.atleast_2d(np.asarray(inputs, dtype=float))
        index = []
        for i, axis in enumerate(self.axes):
            step = axis[1] - axis[0]
            index.append(np.clip(np.rint((x[:, i] - axis[0]) / step), 0, len(axis) - 1).astype(int))
        return np.asarray(self.values[tuple(index)])
