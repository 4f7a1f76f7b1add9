"""The first `shoal paper` after an install: its time on empty caches, for one source or two.

Run by hand::

    python benchmarks/bench_first_run.py [--runs 3] [--before SRC] [--timeline | --warm]
        [--one-process] [--compile]

Each run is ``python -m shoal paper`` in a new process with everything a fresh install lacks:
an empty numba cache (``NUMBA_CACHE_DIR``), a new matplotlib configuration directory
(``MPLCONFIGDIR``, so its font list is built again) and no byte code for shoal's own modules
(its ``.pyc`` files are removed; an editable install has none). The figure is the
run's wall time, imports included, as a user waits for it, and the CPU time of all its
processes (user and system: on two cores, a first run is bound by it).

With ``--before SRC`` (the ``src`` folder of another checkout, e.g. from ``git archive``), the
runs alternate between that source and this one, so that both see the same host. With
``--timeline``, each run also logs when each kernel's compile began and ended in each process
(a numba event listener, through ``sitecustomize``): the table gives when the helper's last
compile ended, and when the run's own process ended the compiles it began before that (then
it waits for the helper, if that is still compiling), and the seconds spent inside compiles,
summed over the processes (the work of compiling, however the two cores shared it). With
``--warm``, the runs are the ones after the first instead: each source keeps its own numba
cache and matplotlib directory through the benchmark, filled by one run that is not timed.
``--one-process`` runs without the helper (``SHOAL_COMPILE_AHEAD=0``): everything compiles in
the run's own process, one function after another, which shows the work of compiling with
less of the host's noise than two processes sharing two cores.

On an empty cache, `shoal paper` runs its kernels as Python while a process it leaves behind
fills numba's cache (:mod:`shoal.coldstart`). The benchmark adopts that process (Linux's
``PR_SET_CHILD_SUBREAPER``: orphans become its children), waits for it and counts its CPU:
``cache filled`` is when the last of the run's processes ended. ``--compile`` runs the first
run as it was before (``SHOAL_COLD_START=compile``: compiled in the foreground, with the
helper).
"""

from __future__ import annotations

import argparse
import ctypes
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE_SOURCE = Path(__file__).resolve().parent.parent / "src"

_LISTENER = """
import os, time
from numba.core import event

_start = float(os.environ["FIRST_RUN_T0"])
_began = [0.0]
_depth = [0]

class _Spans(event.Listener):
    # each outermost compile, as it ends, appended to the file of the process compiling (a
    # forked helper ends without running atexit hooks: it writes as it goes too)
    def on_start(self, ev):
        if not _depth[0]:
            _began[0] = time.time() - _start
        _depth[0] += 1

    def on_end(self, ev):
        _depth[0] -= 1
        if not _depth[0]:
            path = os.path.join(os.environ["FIRST_RUN_LOG"], f"{os.getpid()}.txt")
            with open(path, "a") as out:
                out.write(f"{_began[0]} {time.time() - _start}\\n")

event.register("numba:compile", _Spans())
"""


def _adopt_orphans() -> bool:
    """Make this process the one the run's orphans (the cache's filling process) are handed to,
    so that it can wait for them and count their CPU; False where the system cannot."""
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        return bool(libc.prctl(36, 1, 0, 0, 0) == 0)  # PR_SET_CHILD_SUBREAPER
    except (OSError, AttributeError):
        return False


def _wait_for_descendants() -> None:
    """Reap every process handed to this one until none is left."""
    while True:
        try:
            os.waitpid(-1, 0)
        except ChildProcessError:
            return


def _clear_byte_code(source: Path) -> None:
    """Remove shoal's byte code (only: the numba cache files beside it are the user's, and
    each run has its own ``NUMBA_CACHE_DIR``)."""
    for compiled in (source / "shoal").rglob("*.pyc"):
        compiled.unlink(missing_ok=True)


def first_run(
    source: Path,
    timeline: bool,
    caches: Path | None = None,
    one_process: bool = False,
    compile_first: bool = False,
) -> dict[str, float]:
    """One `shoal paper` from ``source`` on empty caches, or on those in ``caches`` (a folder
    kept from run to run), without the helper process if ``one_process``, compiled in the
    foreground if ``compile_first``: its wall time (s), when the last of its processes ended,
    and with ``timeline`` when the last compile ended in this process and in the helper, and
    the seconds inside compiles in all processes."""
    _clear_byte_code(source)
    with tempfile.TemporaryDirectory(prefix="shoal-first-run-") as scratch:
        folder = Path(scratch)
        paths = [str(source)]
        kept = caches if caches is not None else folder
        env = dict(os.environ, NUMBA_CACHE_DIR=str(kept / "numba"))
        env["MPLCONFIGDIR"] = str(kept / "matplotlib")
        if one_process:
            env["SHOAL_COMPILE_AHEAD"] = "0"
        if one_process or compile_first:
            env["SHOAL_COLD_START"] = "compile"
        if timeline:
            hook = folder / "hook"
            hook.mkdir()
            (hook / "sitecustomize.py").write_text(_LISTENER)
            (folder / "log").mkdir()
            paths.append(str(hook))
            env["FIRST_RUN_LOG"] = str(folder / "log")
        env["PYTHONPATH"] = os.pathsep.join(paths)
        env["FIRST_RUN_T0"] = repr(time.time())
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        cpu_before = before.ru_utime + before.ru_stime
        started = time.perf_counter()
        run = subprocess.Popen(
            [sys.executable, "-m", "shoal", "paper", "--out", str(folder / "out")],
            env=env,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        if run.wait() != 0:
            raise SystemExit(f"shoal paper from {source} failed")
        wall = time.perf_counter() - started
        _wait_for_descendants()
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        times = {
            "wall": wall,
            "cache filled": time.perf_counter() - started,
            "CPU": after.ru_utime + after.ru_stime - cpu_before,
        }
        if timeline:  # the run's own process's compiles, and those of any other (the helper)
            spans = {
                p.stem: [tuple(map(float, line.split())) for line in p.read_text().splitlines()]
                for p in (folder / "log").iterdir()
            }
            times["compiling"] = sum(end - start for rows in spans.values() for start, end in rows)
            cold_start = (source / "shoal" / "coldstart.py").exists() and not compile_first
            if one_process or cold_start:  # (no helper: nothing to wait for)
                return times
            own = spans.pop(str(run.pid), [])
            helper = max((end for rows in spans.values() for _, end in rows), default=0.0)
            times["helper's compiles ended"] = helper
            times["this process's first compiles ended"] = max(
                (end for start, end in own if start <= helper), default=0.0
            )
        return times


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=3)
    parser.add_argument("--before", type=Path, help="another source folder, run alternately")
    parser.add_argument("--timeline", action="store_true")
    parser.add_argument("--warm", action="store_true", help="time the runs after the first")
    parser.add_argument("--one-process", action="store_true", help="no helper process")
    parser.add_argument(
        "--compile", action="store_true", help="compile in the foreground (as before cold starts)"
    )
    args = parser.parse_args()
    if not _adopt_orphans():
        print("cannot adopt orphans here: 'cache filled' and CPU miss the filler", file=sys.stderr)
    if args.warm and args.timeline:
        parser.error("--warm runs compile nothing: no timeline")
    sources = {"this source": HERE_SOURCE}
    if args.before is not None:
        sources = {"before": args.before.resolve(), **sources}
    rows: dict[str, list[dict[str, float]]] = {name: [] for name in sources}
    with tempfile.TemporaryDirectory(prefix="shoal-warm-") as kept:
        caches = {name: Path(kept) / str(k) for k, name in enumerate(sources)}
        if args.warm:  # one untimed run each fills its caches
            for name, source in sources.items():
                first_run(source, False, caches[name])
        for _ in range(args.runs):
            for name, source in sources.items():
                rows[name].append(
                    first_run(
                        source,
                        args.timeline,
                        caches[name] if args.warm else None,
                        args.one_process,
                        args.compile,
                    )
                )
                print(name, rows[name][-1], file=sys.stderr, flush=True)
    print("| source | " + " | ".join(rows[next(iter(rows))][0]) + " |")
    print("|---" * (1 + len(rows[next(iter(rows))][0])) + "|")
    for name, runs in rows.items():
        cells = []
        for key in runs[0]:
            values = [run[key] for run in runs if key in run]
            listed = ", ".join(f"{v:.1f}" for v in values)
            cells.append(f"{statistics.median(values):.1f} s ({listed})")
        print(f"| {name} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
