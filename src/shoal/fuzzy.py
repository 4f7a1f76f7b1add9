"""A small, fast Mamdani fuzzy inference engine, with MATLAB ``.fis`` files in and out.

A :class:`MamdaniSystem` has any number of inputs and one output, each a :class:`FuzzyVariable`
with named membership functions (triangular, trapezoidal, Gaussian); rules join one set of each
input (or any) to one output set. Inference follows Mamdani: AND by minimum or product,
implication by minimum (each output set clipped at its rule's strength), aggregation by maximum
over the output universe sampled at ``resolution`` points, then defuzzification by centroid,
bisector, or the mean, smallest or largest of the maxima.

Evaluation is compiled with numba and vectorised over a batch of inputs; since all rules with
the same consequent clip the same curve, the aggregation works on one strength per output set.
:meth:`MamdaniSystem.query_table` compiles the whole controller to the classic fuzzy control
query table.

References
----------
.. [1] E. H. Mamdani, S. Assilian, "An experiment in linguistic synthesis with a fuzzy logic
   controller", Int. J. Man-Machine Studies 7(1), 1975.
.. [2] MathWorks, Fuzzy Logic Toolbox, "Fuzzy Inference Process" and the FIS file format.
"""

from __future__ import annotations

import math
import os
import re
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal, cast

import numba
import numpy as np
from numpy.typing import NDArray

from .errors import ScenarioError
from .io import write_text

__all__ = [
    "DEFUZZIFICATION_METHODS",
    "FuzzyVariable",
    "MamdaniSystem",
    "MembershipFunction",
    "QueryTable",
    "Rule",
    "defuzzify",
    "read_fis",
    "write_fis",
]

FloatArray = NDArray[np.float64]
ShapeName = Literal["trimf", "trapmf", "gaussmf"]
AndMethod = Literal["min", "prod"]
Defuzzification = Literal["centroid", "bisector", "mom", "som", "lom"]

_SHAPES: dict[str, int] = {"trimf": 0, "trapmf": 1, "gaussmf": 2}
_PARAMETER_COUNT = {"trimf": 3, "trapmf": 4, "gaussmf": 2}
DEFUZZIFICATION_METHODS: tuple[str, ...] = ("centroid", "bisector", "mom", "som", "lom")


@numba.njit(cache=True, inline="always")
def _membership(kind: int, p: FloatArray, x: float) -> float:  # pragma: no cover - compiled
    if kind == 0:  # triangle a <= b <= c
        a, b, c = p[0], p[1], p[2]
        if x < a or x > c:
            return 0.0
        if x < b:
            return (x - a) / (b - a) if b > a else 1.0
        if x > b:
            return (c - x) / (c - b) if c > b else 1.0
        return 1.0
    if kind == 1:  # trapezoid a <= b <= c <= d
        a, b, c, d = p[0], p[1], p[2], p[3]
        if x < a or x > d:
            return 0.0
        if x < b:
            return (x - a) / (b - a) if b > a else 1.0
        if x > c:
            return (d - x) / (d - c) if d > c else 1.0
        return 1.0
    sigma, mean = p[0], p[1]  # Gaussian, MATLAB's parameter order [sigma mean]
    return math.exp(-0.5 * ((x - mean) / sigma) ** 2)


@dataclass(frozen=True)
class MembershipFunction:
    """A named fuzzy set: ``trimf`` [a b c], ``trapmf`` [a b c d] or ``gaussmf`` [sigma mean]."""

    name: str
    shape: ShapeName
    params: tuple[float, ...]

    def __post_init__(self) -> None:
        if self.shape not in _SHAPES:
            raise ScenarioError(f"membership function {self.name!r}: unknown shape {self.shape!r}")
        if len(self.params) != _PARAMETER_COUNT[self.shape]:
            raise ScenarioError(
                f"membership function {self.name!r}: {self.shape} takes "
                f"{_PARAMETER_COUNT[self.shape]} parameters, got {len(self.params)}"
            )
        if self.shape == "gaussmf":
            if self.params[0] <= 0:
                raise ScenarioError(f"membership function {self.name!r}: sigma must be > 0")
        elif list(self.params) != sorted(self.params):
            raise ScenarioError(
                f"membership function {self.name!r}: parameters must not decrease, "
                f"got {list(self.params)}"
            )

    def __call__(self, x: FloatArray | float) -> FloatArray:
        """Membership degree of each value of ``x``."""
        values = np.atleast_1d(np.asarray(x, dtype=float))
        p = np.asarray(self.params, dtype=float)
        kind = _SHAPES[self.shape]
        return np.array([_membership(kind, p, float(v)) for v in values.ravel()]).reshape(
            values.shape
        )


@dataclass(frozen=True)
class FuzzyVariable:
    """A linguistic variable: a name, its universe ``range`` = (low, high), and its sets."""

    name: str
    range: tuple[float, float]
    sets: tuple[MembershipFunction, ...]

    def __post_init__(self) -> None:
        if not self.range[0] < self.range[1]:
            raise ScenarioError(f"fuzzy variable {self.name!r}: range must increase")
        names = [s.name for s in self.sets]
        if len(set(names)) != len(names):
            raise ScenarioError(f"fuzzy variable {self.name!r}: set names repeat: {names}")

    def index(self, set_name: str) -> int:
        """Position of the set called ``set_name``."""
        for i, s in enumerate(self.sets):
            if s.name == set_name:
                return i
        raise ScenarioError(f"fuzzy variable {self.name!r} has no set {set_name!r}")


@dataclass(frozen=True)
class Rule:
    """IF input_0 is A_0 AND ... THEN output is B (with ``weight``); antecedent -1 means any."""

    antecedents: tuple[int, ...]
    consequent: int
    weight: float = 1.0


@numba.njit(cache=True)
def _defuzzify(
    universe: FloatArray, curve: FloatArray, method: int
) -> float:  # pragma: no cover - compiled
    """Defuzzify a sampled membership curve (0 centroid, 1 bisector, 2 mom, 3 som, 4 lom).

    The centroid and bisector treat the curve as piecewise linear between samples, which is
    exact for the sampled curve (and what scikit-fuzzy does). A curve of zero area gives the
    middle of the universe.
    """
    k = universe.shape[0]
    if method <= 1:
        total = 0.0
        moment = 0.0
        for i in range(k - 1):
            x1, x2 = universe[i], universe[i + 1]
            y1, y2 = curve[i], curve[i + 1]
            area = 0.5 * (x2 - x1) * (y1 + y2)
            total += area
            moment += (x2 - x1) * (y1 * (2.0 * x1 + x2) + y2 * (x1 + 2.0 * x2)) / 6.0
        if total <= 0.0:
            return float(0.5 * (universe[0] + universe[k - 1]))
        if method == 0:
            return moment / total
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
    peak = curve.max()
    if peak <= 0.0:
        return float(0.5 * (universe[0] + universe[k - 1]))
    total = 0.0
    count = 0
    smallest = np.inf
    largest = -np.inf
    for i in range(k):
        if curve[i] == peak:
            total += universe[i]
            count += 1
            smallest = min(smallest, universe[i])
            largest = max(largest, universe[i])
    if method == 2:
        return total / count
    if method == 3:
        return smallest
    return largest


def defuzzify(universe: FloatArray, curve: FloatArray, method: Defuzzification) -> float:
    """Defuzzify the membership ``curve`` sampled on ``universe`` by ``method``."""
    value: float = _defuzzify(
        np.ascontiguousarray(universe, dtype=float),
        np.ascontiguousarray(curve, dtype=float),
        DEFUZZIFICATION_METHODS.index(method),
    )
    return float(value)


@numba.njit(cache=True)
def _infer_row(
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
                degrees[i, s] = _membership(kinds[i, s], params[i, s], x)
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
    return float(_defuzzify(universe, curve, method))


@numba.njit(cache=True)
def _infer_range(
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
        out[row] = _infer_row(inputs[row], tables, degrees, strength, active, curve)


@numba.njit(cache=True)
def _infer(inputs: FloatArray, tables: tuple[Any, ...], out: FloatArray) -> None:
    """Mamdani inference for a small batch on one thread: ``inputs`` (N, n) -> ``out`` (N,)."""
    _infer_range(inputs, tables, out, 0, inputs.shape[0])  # pragma: no cover - compiled


@numba.njit(cache=True, parallel=True)
def _infer_blocks(inputs: FloatArray, tables: tuple[Any, ...], out: FloatArray) -> None:
    """The same for a large batch, in parallel over blocks of 512 rows."""
    n = inputs.shape[0]  # pragma: no cover - compiled
    block = 512
    for b in numba.prange((n + block - 1) // block):
        _infer_range(inputs, tables, out, b * block, min(n, (b + 1) * block))


def _scalar_function(tables: tuple[Any, ...], n_inputs: int) -> object:
    """A compiled ``f(a, b)`` for a two-input system with its tables frozen in as constants:
    one call then costs little more than the inference itself."""
    shape = (n_inputs, tables[2].shape[1])
    n_out, k = tables[9].shape

    @numba.njit
    def evaluate(a: float, b: float) -> float:  # pragma: no cover - compiled
        values = np.empty(2)
        values[0], values[1] = a, b
        return _infer_row(
            values,
            tables,
            np.empty(shape),
            np.empty(n_out),
            np.empty(n_out, dtype=np.int64),
            np.empty(k),
        )

    return evaluate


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
    """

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
        if self.resolution < 2:
            raise ScenarioError(f"fuzzy system {self.name!r}: resolution must be >= 2")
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

    @property
    def universe(self) -> FloatArray:
        """The sampled output universe."""
        low, high = self.output.range
        return np.linspace(low, high, self.resolution)

    def _arrays(self) -> tuple[object, ...]:
        cached = self._compiled.get("arrays")
        if cached is None:
            n_inputs = len(self.inputs)
            width = max(len(v.sets) for v in self.inputs)
            kinds = np.full((n_inputs, width), -1, dtype=np.int64)
            params = np.zeros((n_inputs, width, 4))
            for i, variable in enumerate(self.inputs):
                for s, mf in enumerate(variable.sets):
                    kinds[i, s] = _SHAPES[mf.shape]
                    params[i, s, : len(mf.params)] = mf.params
            universe = self.universe
            curves = np.stack([mf(universe) for mf in self.output.sets])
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
                DEFUZZIFICATION_METHODS.index(self.defuzzification),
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
        out = np.empty(len(x))
        # threads pay off only on large batches; a step of a simulation is a small one
        kernel = _infer_blocks if len(x) >= 4096 else _infer
        kernel(x, self._arrays(), out)
        return out

    def __call__(self, *values: float) -> float:
        """Crisp output for one set of input values: ``system(e, de)``.

        For two-input systems the first call compiles a function with this system's tables
        built in (about a second), which makes every later call a few microseconds.
        """
        if len(values) != 2 or len(self.inputs) != 2:
            return float(self.evaluate(values)[0])
        scalar = self._compiled.get("scalar")
        if scalar is None:
            scalar = self._compiled["scalar"] = _scalar_function(self._arrays(), 2)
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


# ---------------------------------------------------------------------------------------------
# MATLAB .fis files

_DEFUZZ_FROM_FIS = {
    "centroid": "centroid",
    "bisector": "bisector",
    "mom": "mom",
    "som": "som",
    "lom": "lom",
}


def _format_number(value: float) -> str:
    return f"{value:.10g}"


def write_fis(system: MamdaniSystem, path: str | os.PathLike[str]) -> None:
    """Write ``system`` as a MATLAB Fuzzy Logic Toolbox ``.fis`` file (atomically)."""
    lines = [
        "[System]",
        f"Name='{system.name}'",
        "Type='mamdani'",
        "Version=2.0",
        f"NumInputs={len(system.inputs)}",
        "NumOutputs=1",
        f"NumRules={len(system.rules)}",
        f"AndMethod='{system.and_method}'",
        "OrMethod='max'",
        "ImpMethod='min'",
        "AggMethod='max'",
        f"DefuzzMethod='{system.defuzzification}'",
        "",
    ]
    for title, variable in [(f"Input{i + 1}", v) for i, v in enumerate(system.inputs)] + [
        ("Output1", system.output)
    ]:
        lines += [
            f"[{title}]",
            f"Name='{variable.name}'",
            f"Range=[{_format_number(variable.range[0])} {_format_number(variable.range[1])}]",
            f"NumMFs={len(variable.sets)}",
        ]
        for s, mf in enumerate(variable.sets):
            numbers = " ".join(_format_number(p) for p in mf.params)
            lines.append(f"MF{s + 1}='{mf.name}':'{mf.shape}',[{numbers}]")
        lines.append("")
    lines.append("[Rules]")
    for rule in system.rules:
        antecedents = " ".join(str(a + 1) for a in rule.antecedents)
        lines.append(f"{antecedents}, {rule.consequent + 1} ({_format_number(rule.weight)}) : 1")
    write_text(path, "\n".join(lines) + "\n")


def _fis_sections(text: str, source: str) -> dict[str, list[str]]:
    sections: dict[str, list[str]] = {}
    current: list[str] | None = None
    for number, raw in enumerate(text.splitlines(), start=1):
        line = raw.split("%", 1)[0].strip() if not raw.strip().startswith("[") else raw.strip()
        if not line:
            continue
        header = re.fullmatch(r"\[(\w+)\]", line)
        if header:
            current = sections.setdefault(header.group(1), [])
            continue
        if current is None:
            raise ScenarioError(f"{source}: line {number}: text before the first [section]")
        current.append(line)
    return sections


def _fis_fields(lines: list[str]) -> dict[str, str]:
    fields_: dict[str, str] = {}
    for line in lines:
        if "=" in line:
            key, value = line.split("=", 1)
            fields_[key.strip()] = value.strip()
    return fields_


def _unquote(value: str) -> str:
    return value.strip().strip("'\"")


def _fis_variable(lines: list[str], source: str, title: str) -> FuzzyVariable:
    data = _fis_fields(lines)
    try:
        low, high = (float(v) for v in data["Range"].strip("[]").split())
        sets = []
        for s in range(int(data["NumMFs"])):
            match = re.fullmatch(r"'([^']*)'\s*:\s*'(\w+)'\s*,\s*\[([^\]]*)\]", data[f"MF{s + 1}"])
            if not match:
                raise ScenarioError(
                    f"{source}: [{title}] MF{s + 1}: cannot read {data[f'MF{s + 1}']!r}"
                )
            name, shape, numbers = match.groups()
            if shape not in _SHAPES:
                raise ScenarioError(
                    f"{source}: [{title}] MF{s + 1}: shape {shape!r} is not supported "
                    f"(supported: {', '.join(_SHAPES)})"
                )
            params = tuple(float(v) for v in numbers.replace(",", " ").split())
            sets.append(MembershipFunction(name, cast(ShapeName, shape), params))
    except KeyError as missing:
        raise ScenarioError(f"{source}: [{title}] lacks {missing.args[0]}") from None
    except ValueError as error:
        raise ScenarioError(f"{source}: [{title}]: {error}") from None
    return FuzzyVariable(_unquote(data.get("Name", title)), (low, high), tuple(sets))


def read_fis(path: str | os.PathLike[str], resolution: int = 101) -> MamdaniSystem:
    """Read a Mamdani system with one output from a MATLAB ``.fis`` file.

    Raises
    ------
    ScenarioError
        If the file cannot be read or uses what this engine does not support (Sugeno systems,
        several outputs, OR rules, other implication or aggregation methods).
    """
    source = str(path)
    try:
        text = Path(path).read_text(encoding="utf-8")
    except OSError as error:
        raise ScenarioError(f"{source}: cannot read the file: {error.strerror}") from None
    sections = _fis_sections(text, source)
    system = _fis_fields(sections.get("System", []))
    kind = _unquote(system.get("Type", "mamdani")).lower()
    if kind != "mamdani":
        raise ScenarioError(f"{source}: [System] Type: only 'mamdani' systems are supported")
    if int(system.get("NumOutputs", "1")) != 1:
        raise ScenarioError(f"{source}: [System] NumOutputs: only one output is supported")
    for key, allowed in [("ImpMethod", "min"), ("AggMethod", "max"), ("OrMethod", "max")]:
        if _unquote(system.get(key, allowed)) != allowed:
            raise ScenarioError(f"{source}: [System] {key}: only '{allowed}' is supported")
    defuzz = _DEFUZZ_FROM_FIS.get(_unquote(system.get("DefuzzMethod", "centroid")))
    if defuzz is None:
        raise ScenarioError(f"{source}: [System] DefuzzMethod: not supported")
    n_inputs = int(system.get("NumInputs", "0"))
    inputs = tuple(
        _fis_variable(sections.get(f"Input{i + 1}", []), source, f"Input{i + 1}")
        for i in range(n_inputs)
    )
    output = _fis_variable(sections.get("Output1", []), source, "Output1")
    rules = []
    for line in sections.get("Rules", []):
        match = re.fullmatch(r"([-\d\s]+),\s*(-?\d+)\s*\(([\d.eE+-]+)\)\s*:\s*(\d)", line)
        if not match:
            raise ScenarioError(f"{source}: [Rules]: cannot read {line!r}")
        antecedents, consequent, weight, connective = match.groups()
        if connective != "1":
            raise ScenarioError(f"{source}: [Rules]: only AND rules (': 1') are supported")
        numbers = [int(v) for v in antecedents.split()]
        if any(v < 0 for v in numbers) or int(consequent) <= 0:
            raise ScenarioError(f"{source}: [Rules]: negated sets are not supported: {line!r}")
        rules.append(Rule(tuple(v - 1 for v in numbers), int(consequent) - 1, float(weight)))
    return MamdaniSystem(
        name=_unquote(system.get("Name", Path(path).stem)),
        inputs=inputs,
        output=output,
        rules=tuple(rules),
        and_method=cast(AndMethod, _unquote(system.get("AndMethod", "min"))),
        defuzzification=cast(Defuzzification, defuzz),
        resolution=resolution,
    )
