"""The errors shoal raises for its users' mistakes and for missions that cannot be done.

Every message is one line that says what is wrong and where (file, dotted key, item), so the
command line can print it as it is, without a traceback.
"""

from __future__ import annotations

from typing import Any

__all__ = [
    "ArgumentError",
    "InfeasibleMissionError",
    "OutputError",
    "ScenarioError",
    "ShoalError",
    "check_argument",
]


class ShoalError(Exception):
    """Base class of the errors meant for the user; ``exit_code`` is what the CLI returns."""

    exit_code = 2


class ScenarioError(ShoalError, ValueError):
    """A scenario file or value is malformed: bad TOML, unknown key, wrong type or value."""

    exit_code = 2


class InfeasibleMissionError(ShoalError):
    """The scenario is well formed but the mission cannot be done (a target no path reaches)."""

    exit_code = 1


class OutputError(ShoalError, OSError):
    """Results cannot be written where they were asked for (not a folder, no permission, a
    read-only or full file system)."""

    exit_code = 2


class ArgumentError(ShoalError, TypeError):
    """A function of the Python API was given the wrong kind of object (a plan where the
    scenario goes, say)."""

    exit_code = 2


def check_argument(
    value: Any, expected: type | tuple[type, ...], where: str, what: str | None = None
) -> None:
    """Raise :class:`ArgumentError` unless ``value`` is an ``expected`` (a type or a tuple of
    them); ``where`` names the function and the argument (``"evaluate: result"``), ``what`` the
    kind expected in words (by default the type's name)."""
    if not isinstance(value, expected):
        if what is None:
            names = expected if isinstance(expected, tuple) else (expected,)
            what = "a " + " or ".join(t.__name__ for t in names)
        raise ArgumentError(f"{where}: expected {what}, got {type(value).__name__}")
