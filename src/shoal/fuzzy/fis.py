"""MATLAB Fuzzy Logic Toolbox ``.fis`` files, read and written."""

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
from .membership import SHAPES, FuzzyVariable, MembershipFunction, ShapeName
from .system import AndMethod, MamdaniSystem, Rule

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
        if shape not in SHAPES:
            raise ScenarioError(
                f"{where} {key}: shape {shape!r} is not supported (supported: {', '.join(SHAPES)})"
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


def _fis_rule(line: str, source: str) -> Rule:
    """One line of [Rules]: 'a b ..., c (weight) : 1' (AND rules, no negation)."""
    where = f"{source}: [Rules]"
    match = re.fullmatch(r"([-\d\s]+),\s*(-?\d+)\s*\(([^)]*)\)\s*:\s*(\d)", line)
    if not match:
        raise ScenarioError(f"{where}: cannot read {line!r}")
    antecedents, consequent, weight_text, connective = match.groups()
    if connective != "1":
        raise ScenarioError(f"{where}: only AND rules (': 1') are supported: {line!r}")
    numbers = [int(v) for v in antecedents.split()]
    if any(v < 0 for v in numbers) or int(consequent) <= 0:
        raise ScenarioError(f"{where}: negated sets are not supported: {line!r}")
    weight = _finite(weight_text, f"{where} weight of {line!r}")
    if not 0.0 <= weight <= 1.0:
        raise ScenarioError(f"{where}: a rule's weight is 0..1, got {weight:g} in {line!r}")
    return Rule(tuple(v - 1 for v in numbers), int(consequent) - 1, weight)


def read_fis(path: str | os.PathLike[str], resolution: int = 101) -> MamdaniSystem:
    """Read a Mamdani system with one output from a MATLAB ``.fis`` file.

    Raises
    ------
    ScenarioError
        One line naming the file and the section: the file cannot be read, is malformed, or
        uses what this engine does not support (Sugeno systems, several outputs, OR rules,
        other implication or aggregation methods).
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
    for key, allowed in [("ImpMethod", "min"), ("AggMethod", "max"), ("OrMethod", "max")]:
        if _unquote(system.get(key, allowed)) != allowed:
            raise ScenarioError(f"{where} {key}: only '{allowed}' is supported")
    defuzz = _DEFUZZ_FROM_FIS.get(_unquote(system.get("DefuzzMethod", "centroid")))
    if defuzz is None:
        raise ScenarioError(f"{where} DefuzzMethod: not supported")
    n_inputs = _integer(system.get("NumInputs", "0"), f"{where} NumInputs", 1, _MAX_INPUTS)
    inputs = tuple(
        _fis_variable(sections.get(f"Input{i + 1}", []), source, f"Input{i + 1}")
        for i in range(n_inputs)
    )
    output = _fis_variable(sections.get("Output1", []), source, "Output1")
    rules = tuple(_fis_rule(line, source) for line in sections.get("Rules", []))
    return _checked(
        source,
        MamdaniSystem,
        name=_unquote(system.get("Name", Path(path).stem)),
        inputs=inputs,
        output=output,
        rules=rules,
        and_method=cast(AndMethod, _unquote(system.get("AndMethod", "min"))),
        defuzzification=cast(Defuzzification, defuzz),
        resolution=resolution,
    )
