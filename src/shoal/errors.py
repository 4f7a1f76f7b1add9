"""The errors shoal raises for its users' mistakes and for missions that cannot be done.

Every message is one line that says what is wrong and where (file, dotted key, item), so the
command line can print it as it is, without a traceback.
"""

from __future__ import annotations

__all__ = ["InfeasibleMissionError", "OutputError", "ScenarioError", "ShoalError"]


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
