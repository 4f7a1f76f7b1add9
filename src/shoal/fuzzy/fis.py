"""MATLAB Fuzzy Logic Toolbox ``.fis`` files, read and written."""

from __future__ import annotations

import os
import re
from pathlib import Path
from typing import cast

from ..errors import ScenarioError
from ..io import write_text
from .defuzzification import Defuzzification
from .membership import SHAPES, FuzzyVariable, MembershipFunction, ShapeName
from .system import AndMethod, MamdaniSystem, Rule

__all__ = ["read_fis", "write_fis"]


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
            if shape not in SHAPES:
                raise ScenarioError(
                    f"{source}: [{title}] MF{s + 1}: shape {shape!r} is not supported "
                    f"(supported: {', '.join(SHAPES)})"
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
