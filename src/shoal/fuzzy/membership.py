"""Fuzzy sets and linguistic variables: triangular, trapezoidal and Gaussian membership
functions (MATLAB's ``trimf``, ``trapmf``, ``gaussmf``), and the compiled kernel that evaluates
them."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numba
import numpy as np
from numpy.typing import NDArray

from ..errors import ScenarioError

__all__ = ["SHAPES", "FuzzyVariable", "MembershipFunction", "ShapeName", "membership"]

FloatArray = NDArray[np.float64]
ShapeName = Literal["trimf", "trapmf", "gaussmf"]

#: The kernel's code for each shape.
SHAPES: dict[str, int] = {"trimf": 0, "trapmf": 1, "gaussmf": 2}
_PARAMETER_COUNT = {"trimf": 3, "trapmf": 4, "gaussmf": 2}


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
    """A named fuzzy set: ``trimf`` [a b c], ``trapmf`` [a b c d] or ``gaussmf`` [sigma mean]."""

    name: str
    shape: ShapeName
    params: tuple[float, ...]

    def __post_init__(self) -> None:
        if self.shape not in SHAPES:
            raise ScenarioError(f"membership function {self.name!r}: unknown shape {self.shape!r}")
        if len(self.params) != _PARAMETER_COUNT[self.shape]:
            raise ScenarioError(
                f"membership function {self.name!r}: {self.shape} takes "
                f"{_PARAMETER_COUNT[self.shape]} parameters, got {len(self.params)}"
            )
        if not all(math.isfinite(p) for p in self.params):
            raise ScenarioError(
                f"membership function {self.name!r}: parameters must be finite, got "
                f"{list(self.params)}"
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
        kind = SHAPES[self.shape]
        return np.array([membership(kind, p, float(v)) for v in values.ravel()]).reshape(
            values.shape
        )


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
