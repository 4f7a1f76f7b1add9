"""Shared helpers: scenario text builders and a way to run the real command line."""

from __future__ import annotations

import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
EXAMPLES = REPO / "examples"

MINIMAL = """
[world]
bounds = [0.0, 0.0, 10.0, 10.0]
obstacles = [{ shape = "circle", center = [5.0, 5.0], radius = 1.0 }]
[mission]
start = [1.0, 1.0]
targets = [[9.0, 9.0], [1.0, 9.0]]
"""


def run_cli(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess[str]:
    """Run ``python -m shoal ARGS`` the way a user would, capturing its output."""
    return subprocess.run(
        [sys.executable, "-m", "shoal", *args],
        capture_output=True,
        text=True,
        cwd=cwd,
        timeout=600,
    )


@pytest.fixture
def write_scenario(tmp_path: Path):
    """Write TOML text (dedented) to a file in a temporary folder and return its path."""

    def write(text: str, name: str = "scenario.toml") -> Path:
        path = tmp_path / name
        path.write_text(textwrap.dedent(text), encoding="utf-8")
        return path

    return write
