"""The first `shoal paper` on an empty cache: kernels run as Python, compiled in the background.

Oracles: the compiled run (the same files, bit for bit, but for wall-clock seconds), numba's
cache (filled by the background process: a later run compiles nothing) and the lock (one
filling process at a time).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

from shoal import coldstart

fcntl = pytest.importorskip("fcntl", reason="the filling process's lock is POSIX's flock")


def test_a_cold_paper_is_interpreted_unless_switched_off_or_cached(monkeypatch):
    monkeypatch.delenv(coldstart.COLD_START, raising=False)
    monkeypatch.setattr(coldstart, "kernels_cached", lambda: False)
    assert coldstart.cold_start_lock() is not None
    monkeypatch.setenv(coldstart.COLD_START, "compile")
    assert coldstart.cold_start_lock() is None
    monkeypatch.setenv(coldstart.COLD_START, "interpret")
    monkeypatch.setattr(coldstart, "kernels_cached", lambda: True)
    assert coldstart.cold_start_lock() is None


def test_a_misspelt_choice_is_refused_in_one_line_before_any_work(tmp_path):
    environment = dict(os.environ, **{coldstart.COLD_START: "compiled"})
    out = tmp_path / "never"
    done = _paper(out, environment)
    assert done.returncode == 2
    assert done.stderr.strip().splitlines() == [
        "shoal: error: SHOAL_COLD_START must be 'interpret' or 'compile', got 'compiled'"
    ]
    assert not out.exists()


def test_one_filling_process_at_a_time(tmp_path, monkeypatch):
    # the filler's work replaced by a wait: the lock is what is tested
    monkeypatch.setattr(coldstart, "_FILLER", "import time; time.sleep(60)")
    lock = tmp_path / "cache" / "shoal-filling.lock"
    first = coldstart.start_filling(lock)
    assert first is not None and lock.exists()
    try:
        assert coldstart.start_filling(lock) is None  # the first holds the lock
        assert coldstart.start_filling(lock) is None
    finally:
        first.terminate()
        first.wait(timeout=30)
    second = coldstart.start_filling(lock)  # the lock went with the process
    assert second is not None
    second.terminate()
    second.wait(timeout=30)


def _paper(out: Path, environment: dict[str, str]) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "shoal", "paper", "--out", str(out), "--frames", "4"],
        env=environment,
        capture_output=True,
        text=True,
        timeout=600,
    )


def _wait_for_the_filler(cache: Path, timeout: float) -> None:
    locks = list(cache.rglob("shoal-filling.lock"))
    assert len(locks) == 1, locks
    handle = os.open(locks[0], os.O_RDWR)
    deadline = time.monotonic() + timeout
    try:
        while True:
            try:
                fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
                return
            except BlockingIOError:
                assert time.monotonic() < deadline, "the filling process did not end"
                time.sleep(0.5)
    finally:
        os.close(handle)


def _without_seconds(numbers: dict) -> dict:
    numbers = dict(numbers, seconds=None)
    numbers["default_planner"] = dict(numbers["default_planner"], seconds=None)
    return numbers


def test_a_first_paper_runs_as_python_and_leaves_the_cache_filled(tmp_path):
    cache = tmp_path / "numba"
    environment = dict(os.environ, NUMBA_CACHE_DIR=str(cache), MPLCONFIGDIR=str(tmp_path / "mpl"))
    for name in (coldstart.COLD_START, "NUMBA_DISABLE_JIT", "SHOAL_COMPILE_AHEAD"):
        environment.pop(name, None)
    first = _paper(tmp_path / "first", environment)
    assert first.returncode == 0, first.stderr
    assert "this run's kernels run as Python" in first.stderr
    assert "compiling kernels" not in first.stderr  # (it compiled nothing itself)
    _wait_for_the_filler(cache, timeout=900)
    later = _paper(tmp_path / "later", environment)
    assert later.returncode == 0, later.stderr
    # a warm cache: no notice of either kind, nothing compiled
    assert "run as Python" not in later.stderr and "compiling kernels" not in later.stderr
    for name in ("trajectory.parquet", "trajectory.csv", "replay.html", "formation.gif"):
        assert (tmp_path / "first" / name).read_bytes() == (tmp_path / "later" / name).read_bytes()
    numbers = [
        json.loads((tmp_path / run / "numbers.json").read_text()) for run in ("first", "later")
    ]
    assert _without_seconds(numbers[0]) == _without_seconds(numbers[1])
