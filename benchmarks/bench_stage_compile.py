"""What each stage of the paper's mission costs numba to compile, on an empty cache.

Run by hand::

    python benchmarks/bench_stage_compile.py [--stages guard rejoin controller] [--repeats 3]
        [--before SRC]

Each measurement is a new process with an empty numba cache (``NUMBA_CACHE_DIR``): it sets up
the paper's scenario and compiles the slots' kernels (setting up a school needs them), then
times one step of the stage named alone (:func:`shoal.sim.ahead.compile_stages`): the seconds
spent in numba's compiles, the kernels the stage calls included. With ``--before SRC`` (the
``src`` folder of another checkout) the processes alternate between that source and this one,
so that both see the same host; the table gives medians and each measurement.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

HERE_SOURCE = Path(__file__).resolve().parent.parent / "src"

_MEASURE = """
import sys, time
from numba.core import event
from shoal.paper import paper_scenario
from shoal.sim.ahead import compile_stages

spent, depth, began = [0.0], [0], [0.0]

class Spans(event.Listener):
    def on_start(self, ev):
        if not depth[0]:
            began[0] = time.perf_counter()
        depth[0] += 1

    def on_end(self, ev):
        depth[0] -= 1
        if not depth[0]:
            spent[0] += time.perf_counter() - began[0]

event.register("numba:compile", Spans())
scenario = paper_scenario()
compile_stages(scenario, {"slots"})
spent[0] = 0.0
compile_stages(scenario, {sys.argv[1]})
print(spent[0])
"""


def compile_seconds(source: Path, stage: str) -> float:
    """Seconds of compiling for one step of ``stage`` alone, from ``source``, on an empty
    cache, in a new process."""
    with tempfile.TemporaryDirectory(prefix="shoal-stage-compile-") as scratch:
        env = dict(os.environ, NUMBA_CACHE_DIR=scratch, PYTHONPATH=str(source))
        env["SHOAL_COMPILE_AHEAD"] = "0"
        out = subprocess.run(
            [sys.executable, "-c", _MEASURE, stage],
            env=env,
            check=True,
            capture_output=True,
            text=True,
        ).stdout
    return float(out.split()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--stages", nargs="+", default=["guard", "rejoin", "controller"])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--before", type=Path, help="another source folder, run alternately")
    args = parser.parse_args()
    sources = {"this source": HERE_SOURCE}
    if args.before is not None:
        sources = {"before": args.before.resolve(), **sources}
    seconds: dict[tuple[str, str], list[float]] = {}
    for _ in range(args.repeats):
        for stage in args.stages:
            for name, source in sources.items():
                value = compile_seconds(source, stage)
                seconds.setdefault((stage, name), []).append(value)
                print(stage, name, f"{value:.2f} s", file=sys.stderr, flush=True)
    print("| stage | " + " | ".join(sources) + " |")
    print("|---" * (1 + len(sources)) + "|")
    for stage in args.stages:
        cells = []
        for name in sources:
            values = seconds[(stage, name)]
            listed = ", ".join(f"{v:.2f}" for v in values)
            cells.append(f"{statistics.median(values):.2f} s ({listed})")
        print(f"| {stage} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
