"""The first `shoal paper` after an install: its kernels run as Python while they compile.

numba compiles shoal's kernels the first time they run, some 31 s of one core for the paper's
three runs (measured: ``benchmarks/bench_first_run.py --one-process --timeline``), against
about a second each of those runs takes with its kernels run as Python, numba's own mode for
stepping through a kernel in a debugger (``NUMBA_DISABLE_JIT=1``). So on an empty cache
`shoal paper` does both at once: :func:`run_interpreted` runs the command again in a process
with numba's JIT off, which writes the same report, numbers and figures (the kernels are the
same code), while :func:`start_filling` starts a process, at a low priority and in a process
group of its own (a Ctrl-C at the terminal is for the run), that runs the paper once compiled
into a throwaway folder and so leaves numba's cache holding every kernel the paper calls; the
runs after it load them.

Only `shoal paper` does this: its missions are fixed and small (two and five fish). A
mission a user writes may be large enough that its kernels as Python would take longer than
compiling them, and ``shoal run`` compiles as before. ``SHOAL_COLD_START=compile`` switches
this off (the first `shoal paper` then compiles in the foreground, with a helper process,
:mod:`shoal.sim.ahead`).

One filling process at a time: it holds an exclusive lock on a file beside the cache
(:func:`cache_lock`; released by the system when the process ends, however it ends) and a
cold run that finds the lock held starts no other.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
from collections.abc import Sequence
from pathlib import Path

from .compiling import jit_is_off
from .errors import ShoalError
from .sim.ahead import cache_folder, kernels_cached

__all__ = [
    "COLD_START",
    "cache_lock",
    "cold_start_lock",
    "fill_cache",
    "run_interpreted",
    "start_filling",
]

COLD_START = "SHOAL_COLD_START"
"""The environment variable that chooses what a first `shoal paper` on an empty cache does:
``interpret`` (the default: see the module) or ``compile`` (compile in the foreground)."""

_LOCK_NAME = "shoal-filling.lock"
_FILLER = "from shoal.coldstart import fill_cache; fill_cache()"


def cold_start_lock() -> Path | None:
    """The lock file to fill numba's cache under if this `shoal paper` should run its kernels
    as Python: on a POSIX system, numba's JIT on, the cache cold, the cache's folder known, and
    not switched off (``SHOAL_COLD_START=compile``); else None (the run compiles as it goes).

    Raises
    ------
    ShoalError
        ``SHOAL_COLD_START`` is neither ``interpret`` nor ``compile``.
    """
    choice = os.environ.get(COLD_START, "interpret")
    if choice not in ("interpret", "compile"):
        raise ShoalError(f"{COLD_START} must be 'interpret' or 'compile', got {choice!r}")
    if os.name != "posix" or choice == "compile":
        return None  # (the filling process's lock and process group are POSIX's)
    if jit_is_off() or kernels_cached():  # (JIT off: this is the run as Python already)
        return None
    return cache_lock()


def cache_lock() -> Path | None:
    """The lock file of the process filling numba's cache, beside the cache's files (None
    where numba keeps its cache otherwise than :func:`shoal.sim.ahead.cache_folder` knows)."""
    folder = cache_folder()
    return None if folder is None else folder / _LOCK_NAME


def start_filling(lock: Path) -> subprocess.Popen[bytes] | None:
    """Start the process that fills numba's cache (:func:`fill_cache`), unless one holds
    ``lock``; returns it (None: one was running already, or it could not be started)."""
    import fcntl  # (POSIX: cold_start_lock)

    try:
        lock.parent.mkdir(parents=True, exist_ok=True)
        handle = os.open(lock, os.O_CREAT | os.O_RDWR, 0o644)
    except OSError:
        return None
    try:
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:  # a filler is at work
            return None
        environment = dict(os.environ, **{COLD_START: "compile", "SHOAL_COMPILE_AHEAD": "0"})
        environment.pop("NUMBA_DISABLE_JIT", None)
        # the lock's descriptor passes to the filler, which holds the lock until it ends
        return subprocess.Popen(
            [sys.executable, "-c", _FILLER],
            env=environment,
            stdin=subprocess.DEVNULL,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
            pass_fds=(handle,),
            # its own process group (a Ctrl-C at the terminal is not for it) in this session:
            # a new session would be a scheduling group of its own, beside which its low
            # priority counts for nothing (Linux's autogroups; measured: the first run 26 s,
            # not 14, with another program busy on one of two cores)
            process_group=0,
        )
    except OSError:
        return None
    finally:
        os.close(handle)


def fill_cache() -> None:
    """The filling process: run the paper compiled, at a low priority, into a folder that is
    then removed; what stays is numba's cache."""
    from .paper import run_paper

    if hasattr(os, "nice"):
        os.nice(10)
    with tempfile.TemporaryDirectory(prefix="shoal-filling-") as scratch:
        run_paper(Path(scratch), frames=2)


def run_interpreted(command: Sequence[str], filler: subprocess.Popen[bytes] | None) -> int:
    """Run ``shoal COMMAND`` in a process with numba's JIT off, its output this process's;
    returns its exit code. Interrupted, it stops ``filler`` too (the child, in the same
    session, was interrupted with this process and says so itself)."""
    environment = dict(os.environ, NUMBA_DISABLE_JIT="1")
    child = subprocess.Popen([sys.executable, "-m", "shoal", *command], env=environment)
    try:
        return child.wait()
    except KeyboardInterrupt:
        if filler is not None:
            filler.terminate()
        return child.wait()
