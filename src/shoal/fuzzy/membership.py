"""Fuzzy sets and linguistic variables: MATLAB's membership functions (``trimf``, ``trapmf``,
``gaussmf``, ``gauss2mf``, ``gbellmf``, ``sigmf``, ``dsigmf``, ``psigmf``, ``zmf``, ``smf``,
``pimf``, with MATLAB's parameter orders), and the compiled kernel that evaluates the first
three (the shapes of the fast :class:`~shoal.fuzzy.system.MamdaniSystem`).

References
----------
MathWorks, Fuzzy Logic Toolbox, "Membership Functions" and the reference page of each shape.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numba
import numpy as np
from numpy.typing import NDArray

from ..errors import ScenarioError

__all__ = [
    "ALL_SHAPES",
    "SHAPES",
    "FuzzyVariable",
    "MembershipFunction",
    "ShapeName",
    "membership",
    "membership_values",
]

FloatArray = NDArray[np.float64]
ShapeName = Literal[
    "trimf", "trapmf", "gaussmf", "gauss2mf", "gbellmf", "sigmf", "dsigmf", "psigmf", "zmf",
    "smf", "pimf",
]  # fmt: skip

#: The compiled kernel's code for each shape it evaluates.
SHAPES: dict[str, int] = {"trimf": 0, "trapmf": 1, "gaussmf": 2}
#: Every shape and how many parameters it takes (MATLAB's order).
ALL_SHAPES: dict[str, int] = {
    "trimf": 3,  # [a b c]
    "trapmf": 4,  # [a b c d]
    "gaussmf": 2,  # [sigma c]
    "gauss2mf": 4,  # [sigma1 c1 sigma2 c2]
    "gbellmf": 3,  # [a b c]
    "sigmf": 2,  # [a c]
    "dsigmf": 4,  # [a1 c1 a2 c2]
    "psigmf": 4,  # [a1 c1 a2 c2]
    "zmf": 2,  # [a b]
    "smf": 2,  # [a b]
    "pimf": 4,  # [a b c d]
}


@numba.njit(cache=True, inline="always")
def membership(kind: int, p: FloatArray, x: float) -> float:  # pragma: no cover - compiled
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
    """A named fuzzy set of one of :data:`ALL_SHAPES`, with MATLAB's parameters: ``trimf``
    [a b c], ``trapmf`` [a b c d], ``gaussmf`` [sigma c], ``gauss2mf`` [sigma1 c1 sigma2 c2],
    ``gbellmf`` [a b c], ``sigmf`` [a c], ``dsigmf`` and ``psigmf`` [a1 c1 a2 c2], ``zmf`` and
    ``smf`` [a b], ``pimf`` [a b c d]."""

    name: str
    shape: ShapeName
    params: tuple[float, ...]

    def __post_init__(self) -> None:
        if self.shape not in ALL_SHAPES:
            raise ScenarioError(f"membership function {self.name!r}: unknown shape {self.shape!r}")
        if len(self.params) != ALL_SHAPES[self.shape]:
            raise ScenarioError(
                f"membership function {self.name!r}: {self.shape} takes "
                f"{ALL_SHAPES[self.shape]} parameters, got {len(self.params)}"
            )
        if not all(math.isfinite(p) for p in self.params):
            raise ScenarioError(
                f"membership function {self.name!r}: parameters must be finite, got "
                f"{list(self.params)}"
            )
        problem = _parameter_problem(self.shape, self.params)
        if problem:
            raise ScenarioError(f"membership function {self.name!r}: {self.shape} {problem}")

    def __call__(self, x: FloatArray | float) -> FloatArray:
        """Membership degree of each value of ``x`` (the compiled kernel's values for the
        kernel's shapes, bit for bit)."""
        values = np.atleast_1d(np.asarray(x, dtype=float))
        p = np.asarray(self.params, dtype=float)
        if self.shape not in SHAPES:
            return membership_values(self.shape, p, values)
        kind = SHAPES[self.shape]
        return np.array([membership(kind, p, float(v)) for v in values.ravel()]).reshape(
            values.shape
        )


def _parameter_problem(shape: str, params: tuple[float, ...]) -> str:
    """What is wrong with a shape's parameters, or ''."""
    if shape in ("trimf", "trapmf", "pimf") and list(params) != sorted(params):
        return f"parameters must not decrease, got {list(params)}"
    if shape == "gaussmf" and params[0] <= 0:
        return "sigma must be > 0"
    if shape == "gauss2mf" and (params[0] <= 0 or params[2] <= 0):
        return "sigma1 and sigma2 must be > 0"
    if shape == "gbellmf" and params[0] == 0:
        return "a (the half width) must not be 0"
    return ""


def _s_curve(x: FloatArray, a: float, b: float) -> FloatArray:
    """MATLAB's ``smf``: 0 below a, 1 above b, two joined parabolas between; a step at the
    middle when a >= b."""
    if a >= b:
        return (x >= (a + b) / 2).astype(float)
    middle = (a + b) / 2
    rise = 2 * ((x - a) / (b - a)) ** 2
    fall = 1 - 2 * ((x - b) / (b - a)) ** 2
    return np.where(x <= a, 0.0, np.where(x <= middle, rise, np.where(x <= b, fall, 1.0)))


def _z_curve(x: FloatArray, a: float, b: float) -> FloatArray:
    """MATLAB's ``zmf``: 1 below a, 0 above b (the mirror of :func:`_s_curve`)."""
    if a >= b:
        return (x <= (a + b) / 2).astype(float)
    middle = (a + b) / 2
    fall = 1 - 2 * ((x - a) / (b - a)) ** 2
    rise = 2 * ((x - b) / (b - a)) ** 2
    return np.where(x <= a, 1.0, np.where(x <= middle, fall, np.where(x <= b, rise, 0.0)))


def _sigmoid(x: FloatArray, a: float, c: float) -> FloatArray:
    """MATLAB's ``sigmf``: 1 / (1 + exp(-a (x - c)))."""
    with np.errstate(over="ignore"):
        return np.asarray(1.0 / (1.0 + np.exp(-a * (x - c))), dtype=float)


def _gauss(x: FloatArray, sigma: float, c: float) -> FloatArray:
    return np.asarray(np.exp(-((x - c) ** 2) / (2 * sigma**2)), dtype=float)


def membership_values(shape: str, p: FloatArray, x: FloatArray) -> FloatArray:
    """The degrees of ``x`` in a set of ``shape`` with parameters ``p``, by MATLAB's formula
    for that shape (numpy, any array shape)."""
    x = np.asarray(x, dtype=float)
    if shape == "trimf":
        a, b, c = p
        left = np.where(b > a, (x - a) / (b - a if b > a else 1.0), 1.0)
        right = np.where(c > b, (c - x) / (c - b if c > b else 1.0), 1.0)
        inside = (x >= a) & (x <= c)
        return np.where(inside, np.where(x < b, left, np.where(x > b, right, 1.0)), 0.0)
    if shape == "trapmf":
        a, b, c, d = p
        left = np.where(b > a, (x - a) / (b - a if b > a else 1.0), 1.0)
        right = np.where(d > c, (d - x) / (d - c if d > c else 1.0), 1.0)
        inside = (x >= a) & (x <= d)
        return np.where(inside, np.where(x < b, left, np.where(x > c, right, 1.0)), 0.0)
    if shape == "gaussmf":
        return _gauss(x, p[0], p[1])
    if shape == "gauss2mf":
        left = np.where(x <= p[1], _gauss(x, p[0], p[1]), 1.0)
        right = np.where(x >= p[3], _gauss(x, p[2], p[3]), 1.0)
        return np.asarray(left * right, dtype=float)
    if shape == "gbellmf":
        a, b, c = p
        return np.asarray(1.0 / (1.0 + np.abs((x - c) / a) ** (2 * b)), dtype=float)
    if shape == "sigmf":
        return _sigmoid(x, p[0], p[1])
    if shape == "dsigmf":
        return np.abs(_sigmoid(x, p[0], p[1]) - _sigmoid(x, p[2], p[3]))
    if shape == "psigmf":
        return _sigmoid(x, p[0], p[1]) * _sigmoid(x, p[2], p[3])
    if shape == "smf":
        return _s_curve(x, p[0], p[1])
    if shape == "zmf":
        return _z_curve(x, p[0], p[1])
    if shape == "pimf":
        return _s_curve(x, p[0], p[1]) * _z_curve(x, p[2], p[3])
    raise ValueError(f"unknown shape {shape!r}")


@dataclass(frozen=True)
class FuzzyVariable:
    """A linguistic variable: a name, its universe ``range`` = (low, high), and its sets."""

    name: str
    range: tuple[float, float]
    sets: tuple[MembershipFunction, ...]

    def __post_init__(self) -> None:
        low, high = self.range
        if not (math.isfinite(low) and math.isfinite(high) and low < high):
            raise ScenarioError(
                f"fuzzy variable {self.name!r}: range must be finite and increase, got "
                f"[{low:g}, {high:g}]"
            )
        names = [s.name for s in self.sets]
        if len(set(names)) != len(names):
            raise ScenarioError(f"fuzzy variable {self.name!r}: set names repeat: {names}")

    def index(self, set_name: str) -> int:
        """Position of the set called ``set_name``."""
        for i, s in enumerate(self.sets):
            if s.name == set_name:
                return i
        raise ScenarioError(f"fuzzy variable {self.name!r} has no set {set_name!r}")
