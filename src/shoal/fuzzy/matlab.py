"""Mamdani inference exactly as MATLAB's Fuzzy Logic Toolbox defines it, for ``.fis`` files.

A :class:`FisSystem` holds what a ``.fis`` file holds: every MATLAB membership shape, rules
joined by AND (connection 1) or OR (connection 2), NOT (a negative set index, 1 - mu), "any"
(index 0), rule weights, and the system's AND (min, prod), OR (max, probor), implication (min,
prod) and aggregation (max, sum, probor) methods. Evaluation follows the Toolbox's steps
(fuzzify, combine the antecedents, weight, imply on the output universe sampled at
``samples`` points, aggregate, defuzzify) with numpy, over a batch of inputs.

Defuzzification, ``semantics="matlab"`` (the default), is MATLAB's ``defuzz`` on the sampled
universe x_1..x_K with aggregated degrees mu_i:

* centroid: sum(mu_i x_i) / sum(mu_i);
* bisector: the first x_k at which mu_1 + ... + mu_k reaches half of sum(mu_i);
* mom: the mean of the x_i where mu_i is largest;
* som / lom: of the x_i where mu_i is largest, the one smallest / largest in absolute value
  (the first such on a tie), as ``defuzz`` has always done;
* and, as ``evalfis`` does, the middle of the output range when no rule fires (all mu_i = 0).

"Largest" and "reaches half" are read to a relative :data:`TIE` of 1e-12: degrees within it of
the largest count as maxima, a running sum within it of the half counts as reaching it. MATLAB
compares exactly, but which of two samples equal to the last few bits comes out larger
depends on how exp or a sum of rules was rounded (numpy's vectorised exp and the C library's
differ in the last bit), and would move the answer a whole sample for nothing.

``semantics="piecewise"`` defuzzifies the same sampled curve as a piecewise-linear function
(the centroid and bisector of its area, som / lom the smallest / largest maximum), as
scikit-fuzzy does and as shoal's compiled :class:`~shoal.fuzzy.system.MamdaniSystem` does.

References
----------
MathWorks, Fuzzy Logic Toolbox: "Fuzzy Inference Process", "Defuzzification Methods", the
``defuzz`` and ``evalfis`` reference pages, and the FIS file format.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from ..errors import ScenarioError
from .defuzzification import DEFUZZIFICATION_METHODS, Defuzzification, defuzzify
from .membership import FuzzyVariable
from .system import MAX_RESOLUTION, MamdaniSystem, Rule

__all__ = [
    "AGGREGATION_METHODS",
    "FisRule",
    "FisSystem",
    "Semantics",
    "matlab_defuzz",
]

FloatArray = NDArray[np.float64]
Semantics = Literal["matlab", "piecewise"]
AND_METHODS = ("min", "prod")
OR_METHODS = ("max", "probor")
IMPLICATION_METHODS = ("min", "prod")
AGGREGATION_METHODS = ("max", "sum", "probor")
#: Inputs evaluated at once (bounds the (batch, samples) working arrays).
BATCH = 2048
#: Relative tolerance of "largest" and "reaches half" in the defuzzification (see above).
TIE = 1e-12


@dataclass(frozen=True)
class FisRule:
    """A rule as a ``.fis`` file writes it: for each input the 1-based index of its set,
    negative for NOT, 0 for any; the output's set likewise (0: the rule sets nothing); the
    weight 0..1; ``connection`` 1 for AND, 2 for OR."""

    antecedents: tuple[int, ...]
    consequent: int
    weight: float = 1.0
    connection: int = 1


def matlab_defuzz(universe: FloatArray, curves: FloatArray, method: str) -> FloatArray:
    """MATLAB's ``defuzz`` of each row of ``curves`` (batch, K) sampled at ``universe`` (K,),
    with ``evalfis``'s middle of the range for a row of zeros."""
    curves = np.atleast_2d(np.asarray(curves, dtype=float))
    x = np.asarray(universe, dtype=float)
    total = curves.sum(axis=1)
    out = np.full(len(curves), 0.5 * (x[0] + x[-1]))
    fired = total > 0.0
    c = curves[fired]
    if method == "centroid":
        out[fired] = (c * x).sum(axis=1) / total[fired]
    elif method == "bisector":
        reached = np.cumsum(c, axis=1) >= 0.5 * total[fired][:, None] * (1.0 - TIE)
        out[fired] = x[np.argmax(reached, axis=1)]
    else:
        at_max = c >= c.max(axis=1, keepdims=True) * (1.0 - TIE)
        if method == "mom":
            out[fired] = (at_max * x).sum(axis=1) / at_max.sum(axis=1)
        elif method in ("som", "lom"):
            size = np.where(at_max, np.abs(x), np.inf if method == "som" else -np.inf)
            pick = np.argmin(size, axis=1) if method == "som" else np.argmax(size, axis=1)
            out[fired] = x[pick]
        else:
            raise ValueError(f"unknown defuzzification {method!r}")
    return out


@dataclass(frozen=True)
class FisSystem:
    """A Mamdani system with one output, as MATLAB reads and evaluates a ``.fis`` file.

    Attributes
    ----------
    name : str
    inputs : tuple of FuzzyVariable
    output : FuzzyVariable
    rules : tuple of FisRule
    and_method, or_method, implication, aggregation : str
        ``min``/``prod``, ``max``/``probor``, ``min``/``prod``, ``max``/``sum``/``probor``.
    defuzzification : {"centroid", "bisector", "mom", "som", "lom"}
    samples : int
        Points of the output universe (MATLAB's default 101).
    semantics : {"matlab", "piecewise"}
        How the sampled output is defuzzified (see the module's notes).
    """

    name: str
    inputs: tuple[FuzzyVariable, ...]
    output: FuzzyVariable
    rules: tuple[FisRule, ...]
    and_method: str = "min"
    or_method: str = "max"
    implication: str = "min"
    aggregation: str = "max"
    defuzzification: Defuzzification = "centroid"
    samples: int = 101
    semantics: Semantics = "matlab"

    def __post_init__(self) -> None:
        where = f"fuzzy system {self.name!r}"
        for label, value, allowed in (
            ("AND method", self.and_method, AND_METHODS),
            ("OR method", self.or_method, OR_METHODS),
            ("implication", self.implication, IMPLICATION_METHODS),
            ("aggregation", self.aggregation, AGGREGATION_METHODS),
            ("defuzzification", self.defuzzification, DEFUZZIFICATION_METHODS),
            ("semantics", self.semantics, ("matlab", "piecewise")),
        ):
            if value not in allowed:
                raise ScenarioError(
                    f"{where}: {label} {value!r} is not one of {', '.join(allowed)}"
                )
        if not 2 <= self.samples <= MAX_RESOLUTION:
            raise ScenarioError(f"{where}: samples must be 2..{MAX_RESOLUTION:,}")
        for r, rule in enumerate(self.rules, start=1):
            self._check_rule(r, rule)

    def _check_rule(self, r: int, rule: FisRule) -> None:
        where = f"fuzzy system {self.name!r}: rule {r}"
        if len(rule.antecedents) != len(self.inputs):
            raise ScenarioError(
                f"{where} has {len(rule.antecedents)} antecedents, not {len(self.inputs)}"
            )
        variables = (*self.inputs, self.output)
        for variable, index in zip(variables, (*rule.antecedents, rule.consequent), strict=True):
            if abs(index) > len(variable.sets):
                raise ScenarioError(
                    f"{where} names set {abs(index)} of {variable.name!r}, which has "
                    f"{len(variable.sets)}"
                )
        if rule.connection not in (1, 2):
            raise ScenarioError(f"{where}: connection must be 1 (AND) or 2 (OR)")
        if not 0.0 <= rule.weight <= 1.0:
            raise ScenarioError(f"{where}: the weight must be 0..1, got {rule.weight:g}")
        if not any(rule.antecedents):
            raise ScenarioError(f"{where} uses no input")

    @property
    def universe(self) -> FloatArray:
        """The sampled output universe: MATLAB's ``linspace`` (low + k (high - low) / (K - 1),
        the last point exactly high) for MATLAB's semantics, numpy's for the piecewise one
        (as the compiled engine samples it). The two differ in the last bits, which can move
        a maximum from one sample to its neighbour."""
        low, high = self.output.range
        if self.semantics == "piecewise":
            return np.linspace(low, high, self.samples)
        k = np.arange(self.samples, dtype=float)
        points = low + (k * (high - low)) / (self.samples - 1)
        points[-1] = high
        return points

    def firing(self, inputs: FloatArray) -> FloatArray:
        """Each rule's weighted firing strength for each row of ``inputs``: (batch, rules).
        Inputs are first clipped to their variables' ranges, as shoal's compiled engine does
        (MATLAB warns about an input out of range)."""
        x = np.atleast_2d(np.asarray(inputs, dtype=float))
        low = np.array([v.range[0] for v in self.inputs])
        high = np.array([v.range[1] for v in self.inputs])
        x = np.clip(x, low, high)
        degrees = [
            np.column_stack([mf(x[:, i]) for mf in variable.sets])
            for i, variable in enumerate(self.inputs)
        ]
        strengths = np.empty((len(x), len(self.rules)))
        for r, rule in enumerate(self.rules):
            parts = [
                degrees[i][:, abs(a) - 1] if a > 0 else 1.0 - degrees[i][:, abs(a) - 1]
                for i, a in enumerate(rule.antecedents)
                if a != 0
            ]
            stacked = np.vstack(parts)
            if rule.connection == 1:
                combined = stacked.min(axis=0) if self.and_method == "min" else stacked.prod(0)
            elif self.or_method == "max":
                combined = stacked.max(axis=0)
            else:  # probor: a + b - ab, folded over the antecedents in order
                combined = stacked[0]
                for part in stacked[1:]:
                    combined = combined + part - combined * part
            strengths[:, r] = rule.weight * combined
        return strengths

    def aggregated(self, inputs: FloatArray) -> FloatArray:
        """The aggregated output membership on :attr:`universe` for each row: (batch, K)."""
        strengths = self.firing(inputs)
        y = self.universe
        sets = np.vstack([mf(y) for mf in self.output.sets])
        used = [r for r, rule in enumerate(self.rules) if rule.consequent != 0]
        curves = np.zeros((len(used), len(y)))
        for row, r in enumerate(used):
            consequent = self.rules[r].consequent
            curve = sets[abs(consequent) - 1]
            curves[row] = curve if consequent > 0 else 1.0 - curve
        # rule by rule in the file's order, as the Toolbox folds them (sums in that order:
        # the maxima of a summed curve depend on it to the last bit)
        total = np.zeros((len(strengths), len(y)))
        for row, r in enumerate(used):
            w = strengths[:, r][:, None]
            implied = np.minimum(w, curves[row]) if self.implication == "min" else w * curves[row]
            if self.aggregation == "max":
                total = np.maximum(total, implied)
            elif self.aggregation == "sum":
                total = total + implied
            else:  # probor
                total = total + implied - total * implied
        return total

    def evaluate(self, inputs: FloatArray) -> FloatArray:
        """The crisp output for each row of ``inputs`` (batch, n_inputs)."""
        x = np.atleast_2d(np.asarray(inputs, dtype=float))
        out = np.empty(len(x))
        universe = self.universe
        for start in range(0, len(x), BATCH):
            curves = self.aggregated(x[start : start + BATCH])
            if self.semantics == "matlab":
                out[start : start + BATCH] = matlab_defuzz(universe, curves, self.defuzzification)
            else:
                out[start : start + BATCH] = [
                    _piecewise(universe, curve, self.defuzzification) for curve in curves
                ]
        return out

    def __call__(self, *values: float) -> float:
        """The crisp output for one input vector."""
        return float(self.evaluate(np.asarray([values], dtype=float))[0])

    def to_mamdani(self) -> MamdaniSystem:
        """The same system on shoal's compiled engine (piecewise-linear defuzzification),
        when it uses only what that engine has: AND rules without NOT, min implication, max
        aggregation, and the shapes trimf, trapmf, gaussmf.

        Raises
        ------
        ScenarioError
            Naming what the compiled engine does not have.
        """
        where = f"fuzzy system {self.name!r}"
        if self.implication != "min" or self.aggregation != "max":
            raise ScenarioError(f"{where}: the compiled engine implies by min, aggregates by max")
        rules = []
        for r, rule in enumerate(self.rules, start=1):
            if rule.connection != 1 or min(rule.antecedents) < 0 or rule.consequent <= 0:
                raise ScenarioError(f"{where}: rule {r} has OR, NOT or no output")
            antecedents = tuple(a - 1 for a in rule.antecedents)  # 0 (any) becomes -1
            rules.append(Rule(antecedents, rule.consequent - 1, rule.weight))
        return MamdaniSystem(
            name=self.name,
            inputs=self.inputs,
            output=self.output,
            rules=tuple(rules),
            and_method="min" if self.and_method == "min" else "prod",
            defuzzification=self.defuzzification,
            resolution=self.samples,
        )

    @classmethod
    def from_mamdani(cls, system: MamdaniSystem, semantics: Semantics = "matlab") -> FisSystem:
        """A compiled-engine system as a ``.fis`` file would hold it."""
        return cls(
            name=system.name,
            inputs=system.inputs,
            output=system.output,
            rules=tuple(
                FisRule(tuple(a + 1 for a in r.antecedents), r.consequent + 1, r.weight)
                for r in system.rules
            ),
            and_method=system.and_method,
            defuzzification=system.defuzzification,
            samples=system.resolution,
            semantics=semantics,
        )


def _piecewise(universe: FloatArray, curve: FloatArray, method: str) -> float:
    """The compiled engine's defuzzification of one curve (piecewise linear)."""
    return float(defuzzify(universe, curve, method))  # type: ignore[arg-type]
