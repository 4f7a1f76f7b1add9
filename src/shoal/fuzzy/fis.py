"""MATLAB Fuzzy Logic Toolbox ``.fis`` files, read and written.

:func:`read_fis` reads what MATLAB's files hold (Mamdani systems with one output; every
membership shape of :data:`~shoal.fuzzy.membership.ALL_SHAPES`; AND and OR rules, NOT, rule
weights; the AND, OR, implication and aggregation methods named in the file) into a
:class:`~shoal.fuzzy.matlab.FisSystem` that evaluates as MATLAB does by default. Anything else
is refused with one line naming the file, the section and what is not supported.
"""

from __future__ import annotations

import math
import os
import re
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar, cast

from ..errors import ScenarioError
from ..io import write_text
from .defuzzification import Defuzzification
from .matlab import (
    AGGREGATION_METHODS,
    AND_METHODS,
    IMPLICATION_METHODS,
    OR_METHODS,
    FisRule,
    FisSystem,
    Semantics,
)
from .membership import ALL_SHAPES, FuzzyVariable, MembershipFunction, ShapeName
from .system import MamdaniSystem

__all__ = ["read_fis", "write_fis"]

T = TypeVar("T")

_DEFUZZ_FROM_FIS = {
    "centroid": "centroid",
    "bisector": "bisector",
    "mom": "mom",
    "som": "som",
    "lom": "lom",
}


def _format_number(value: float) -> str:
    """The shortest text that reads back as ``value`` exactly ("-60", "0.3", "1e-05")."""
    short = f"{value:.15g}"
    return short if float(short) == value else repr(float(value))


def write_fis(system: FisSystem | MamdaniSystem, path: str | os.PathLike[str]) -> None:
    """Write ``system`` as a MATLAB Fuzzy Logic Toolbox ``.fis`` file (atomically)."""
    fis = system if isinstance(system, FisSystem) else FisSystem.from_mamdani(system)
    lines = [
        "[System]",
        f"Name='{fis.name}'",
        "Type='mamdani'",
        "Version=2.0",
        f"NumInputs={len(fis.inputs)}",
        "NumOutputs=1",
        f"NumRules={len(fis.rules)}",
        f"AndMethod='{fis.and_method}'",
        f"OrMethod='{fis.or_method}'",
        f"ImpMethod='{fis.implication}'",
        f"AggMethod='{fis.aggregation}'",
        f"DefuzzMethod='{fis.defuzzification}'",
        "",
    ]
    for title, variable in [(f"Input{i + 1}", v) for i, v in enumerate(fis.inputs)] + [
        ("Output1", fis.output)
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
    for rule in fis.rules:
        antecedents = " ".join(str(a) for a in rule.antecedents)
        weight = _format_number(rule.weight)
        lines.append(f"{antecedents}, {rule.consequent} ({weight}) : {rule.connection}")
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


_MAX_INPUTS = 16
_MAX_SETS = 64


def _integer(value: str, where: str, low: int, high: int) -> int:
    """``value`` as an integer in ``low..high``; ``where`` names it in the error."""
    try:
        number = int(value.strip())
    except ValueError:
        raise ScenarioError(f"{where}: must be an integer, got {value!r}") from None
    if not low <= number <= high:
        raise ScenarioError(f"{where}: must be {low}..{high}, got {number}")
    return number


def _finite(value: str, where: str) -> float:
    """``value`` as a finite number; ``where`` names it in the error."""
    try:
        number = float(value)
    except ValueError:
        raise ScenarioError(f"{where}: not a number: {value!r}") from None
    if not math.isfinite(number):
        raise ScenarioError(f"{where}: must be finite, got {value!r}")
    return number


def _fis_variable(lines: list[str], source: str, title: str) -> FuzzyVariable:
    data = _fis_fields(lines)
    where = f"{source}: [{title}]"
    for key in ("Range", "NumMFs"):
        if key not in data:
            raise ScenarioError(f"{where} lacks {key}")
    bounds = data["Range"].strip("[]").replace(",", " ").split()
    if len(bounds) != 2:
        raise ScenarioError(f"{where} Range: must be [low high], got {data['Range']!r}")
    low, high = (_finite(v, f"{where} Range") for v in bounds)
    sets = []
    for s in range(_integer(data["NumMFs"], f"{where} NumMFs", 1, _MAX_SETS)):
        key = f"MF{s + 1}"
        if key not in data:
            raise ScenarioError(f"{where} lacks {key}")
        match = re.fullmatch(r"'([^']*)'\s*:\s*'(\w+)'\s*,\s*\[([^\]]*)\]", data[key])
        if not match:
            raise ScenarioError(f"{where} {key}: cannot read {data[key]!r}")
        name, shape, numbers = match.groups()
        if shape not in ALL_SHAPES:
            variable = _unquote(data.get("Name", title))
            raise ScenarioError(
                f"{where} {key}: variable {variable!r}: shape {shape!r} is not supported "
                f"(supported: {', '.join(ALL_SHAPES)})"
            )
        params = tuple(_finite(v, f"{where} {key}") for v in numbers.replace(",", " ").split())
        sets.append(_checked(where, MembershipFunction, name, cast(ShapeName, shape), params))
    return _checked(
        where, FuzzyVariable, _unquote(data.get("Name", title)), (low, high), tuple(sets)
    )


def _checked(where: str, build: Callable[..., T], *args: Any, **kwargs: Any) -> T:
    """``build(*args, **kwargs)``, its one-line error prefixed with ``where`` (the file and the
    section)."""
    try:
        return build(*args, **kwargs)
    except ScenarioError as error:
        raise ScenarioError(f"{where}: {error}") from None


def _fis_rule(line: str, source: str) -> FisRule:
    """One line of [Rules]: 'a b ..., c (weight) : connection', indices 1-based, negative for
    NOT, 0 for any; connection 1 (AND) or 2 (OR)."""
    where = f"{source}: [Rules]"
    match = re.fullmatch(r"([-\d\s]+),\s*(-?\d+)\s*\(([^)]*)\)\s*:\s*(\d+)", line)
    if not match:
        raise ScenarioError(f"{where}: cannot read {line!r}")
    antecedents, consequent, weight_text, connective = match.groups()
    if connective not in ("1", "2"):
        raise ScenarioError(f"{where}: connection must be 1 (AND) or 2 (OR) in {line!r}")
    weight = _finite(weight_text, f"{where} weight of {line!r}")
    if not 0.0 <= weight <= 1.0:
        raise ScenarioError(f"{where}: a rule's weight is 0..1, got {weight:g} in {line!r}")
    numbers = tuple(int(v) for v in antecedents.split())
    return FisRule(numbers, int(consequent), weight, int(connective))


def _method(
    system: dict[str, str], key: str, default: str, allowed: tuple[str, ...], where: str
) -> str:
    value = _unquote(system.get(key, default))
    if value not in allowed:
        raise ScenarioError(
            f"{where} {key}: {value!r} is not supported (supported: {', '.join(allowed)})"
        )
    return value


def read_fis(
    path: str | os.PathLike[str], resolution: int = 101, semantics: Semantics = "matlab"
) -> FisSystem:
    """Read a Mamdani system with one output from a MATLAB ``.fis`` file.

    Parameters
    ----------
    resolution : int
        Points of the sampled output universe (MATLAB's default 101).
    semantics : {"matlab", "piecewise"}
        Defuzzify as MATLAB's ``defuzz`` does (default), or piecewise linearly as scikit-fuzzy
        and shoal's compiled engine do (see :mod:`shoal.fuzzy.matlab`).

    Raises
    ------
    ScenarioError
        One line naming the file and the section: the file cannot be read, is malformed, or
        uses what is not supported (Sugeno systems, several outputs, other methods or shapes).
    """
    source = str(path)
    try:
        text = Path(path).read_text(encoding="utf-8-sig")
    except OSError as error:
        raise ScenarioError(f"{source}: cannot read the file: {error.strerror}") from None
    except UnicodeDecodeError:
        raise ScenarioError(f"{source}: the file is not UTF-8 text") from None
    sections = _fis_sections(text, source)
    system = _fis_fields(sections.get("System", []))
    where = f"{source}: [System]"
    kind = _unquote(system.get("Type", "mamdani")).lower()
    if kind != "mamdani":
        raise ScenarioError(f"{where} Type: only 'mamdani' systems are supported")
    if _integer(system.get("NumOutputs", "1"), f"{where} NumOutputs", 1, 1) != 1:
        raise ScenarioError(f"{where} NumOutputs: only one output is supported")
    methods = {
        "and_method": _method(system, "AndMethod", "min", AND_METHODS, where),
        "or_method": _method(system, "OrMethod", "max", OR_METHODS, where),
        "implication": _method(system, "ImpMethod", "min", IMPLICATION_METHODS, where),
        "aggregation": _method(system, "AggMethod", "max", AGGREGATION_METHODS, where),
    }
    defuzz = _DEFUZZ_FROM_FIS.get(_unquote(system.get("DefuzzMethod", "centroid")))
    if defuzz is None:
        raise ScenarioError(
            f"{where} DefuzzMethod: not supported (supported: {', '.join(_DEFUZZ_FROM_FIS)})"
        )
    n_inputs = _integer(system.get("NumInputs", "0"), f"{where} NumInputs", 1, _MAX_INPUTS)
    inputs = tuple(
        _fis_variable(sections.get(f"Input{i + 1}", []), source, f"Input{i + 1}")
        for i in range(n_inputs)
    )
    output = _fis_variable(sections.get("Output1", []), source, "Output1")
    rules = tuple(_fis_rule(line, source) for line in sections.get("Rules", []))
    return _checked(
        source,
        FisSystem,
        name=_unquote(system.get("Name", Path(path).stem)),
        inputs=inputs,
        output=output,
        rules=rules,
        defuzzification=cast(Defuzzification, defuzz),
        samples=resolution,
        semantics=semantics,
        **methods,
    )
