"""Changing a scenario by dotted keys, validated exactly as a file is.

``shoal run SCENARIO --set formation.followers=5 --set controller.kind=l-psi`` and
``scenario.with_changes({"formation.followers": 5})`` both go through :func:`apply_changes`:
the changes are written into the scenario's plain data (tables created as needed), and
:mod:`shoal.scenario` reads the whole result as it reads a file, so a change gets the same
one-line error, naming the dotted key, as the same value written in the file. This module
handles plain data only and imports nothing of shoal but its errors.
"""

from __future__ import annotations

import copy
import tomllib
from collections.abc import Iterable, Mapping
from typing import Any

from .errors import ScenarioError

__all__ = ["MAX_CHANGES", "apply_changes", "parse_setting", "parse_settings"]

#: The most changes one command or call may make (each is one ``--set``).
MAX_CHANGES = 1000


def parse_setting(text: str, flag: str = "--set") -> tuple[str, Any]:
    """``"KEY=VALUE"`` -> ``(KEY, value)``; VALUE is read as a TOML value (``5``, ``0.3``,
    ``true``, ``[1, 2]``, ``"text"``), and as a bare string when it is not one (``l-psi``).
    ``flag`` is the option the errors name.

    Raises
    ------
    ScenarioError
        If there is no ``=`` or the key is not a dotted name.
    """
    key, equals, value = text.partition("=")
    key, value = key.strip(), value.strip()
    if not equals or not key:
        raise ScenarioError(f"{flag} {text!r}: expected KEY=VALUE, e.g. formation.followers=3")
    parts = key.split(".")
    if not all(part and (part.replace("_", "").isalnum()) for part in parts):
        raise ScenarioError(f"{flag} {text!r}: {key!r} is not a dotted key like planner.order")
    try:
        parsed = tomllib.loads(f"value = {value}")["value"]
    except tomllib.TOMLDecodeError:
        parsed = value
    return key, parsed


def parse_settings(texts: Iterable[str]) -> dict[str, Any]:
    """Every ``--set KEY=VALUE`` in order (a later one wins over an earlier one for a key)."""
    changes: dict[str, Any] = {}
    for text in texts:
        key, value = parse_setting(text)
        changes[key] = value
    if len(changes) > MAX_CHANGES:
        raise ScenarioError(f"--set: at most {MAX_CHANGES} changes, got {len(changes)}")
    return changes


def apply_changes(
    data: Mapping[str, Any], changes: Mapping[str, Any], source: str = "changes"
) -> dict[str, Any]:
    """A deep copy of the plain scenario ``data`` with each dotted key of ``changes`` set.

    Tables on the way are created when missing. ``data`` is not modified; ``source`` starts
    the error messages (the file and how it was changed).

    Raises
    ------
    ScenarioError
        If a key runs through a value that is not a table (``world.bounds.x``).
    """
    if len(changes) > MAX_CHANGES:
        raise ScenarioError(f"{source}: at most {MAX_CHANGES} changes, got {len(changes)}")
    changed = copy.deepcopy(dict(data))
    for key, value in changes.items():
        if not isinstance(key, str) or not key:
            raise ScenarioError(f"{source}: {key!r}: a change's key must be a dotted name")
        *path, last = key.split(".")
        table: dict[str, Any] = changed
        for depth, part in enumerate(path):
            inner = table.setdefault(part, {})
            if not isinstance(inner, dict):
                where = ".".join(path[: depth + 1])
                raise ScenarioError(f"{source}: {key}: {where} is a value, not a table")
            table = inner
        table[last] = copy.deepcopy(value)
    return changed
