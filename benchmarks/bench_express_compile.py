"""How long numba takes to compile the express loop, once, for each controller.

Run by hand::

    python benchmarks/bench_express_compile.py [--controllers l-psi fuzzy] [--fish 100]

For each controller, a new process with an empty numba cache (``NUMBA_CACHE_DIR`` in a
temporary folder) runs the diamond school of ``bench_simulation.py`` stage by stage once, so
that every stage's kernel is compiled, then express twice (:mod:`shoal.sim.express`). The
first express run compiles the loop (numba optimises its callees again inside it); the second
loads it from memory. The compile time is the first less the second.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

_TIMED = """
import json, sys, time
import numpy as np
from bench_simulation import school
from shoal.planning import plan_from_waypoints
from shoal.sim import Simulation
scenario = school(int(sys.argv[2]), sys.argv[1])
tour = plan_from_waypoints(scenario, np.array([[0.0, 0.0], [200.0, 0.0]]))
times = {}
for name, express in (("staged", False), ("first express", True), ("second express", True)):
    simulation = Simulation(scenario, tour)
    started = time.perf_counter()
    simulation.run(express=express)
    times[name] = time.perf_counter() - started
print(json.dumps(times))
"""


def timed(controller: str, fish: int) -> dict[str, float]:
    """The three runs' times for ``controller``, in a new process on an empty cache."""
    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache, SHOAL_COMPILE_AHEAD="0")
        done = subprocess.run(
            [sys.executable, "-c", _TIMED, controller, str(fish)],
            capture_output=True,
            text=True,
            check=True,
            env=env,
            cwd=Path(__file__).resolve().parent,
        )
    times: dict[str, float] = json.loads(done.stdout.strip().splitlines()[-1])
    return times


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--controllers", nargs="+", default=["l-psi", "fuzzy"])
    parser.add_argument("--fish", type=int, default=100)
    args = parser.parse_args()
    print("| controller | stage by stage, first run | express, first run | express, second | "
          "compiling the loop |")  # fmt: skip
    print("|---|---|---|---|---|")
    for controller in args.controllers:
        t = timed(controller, args.fish)
        compiling = t["first express"] - t["second express"]
        print(
            f"| {controller} | {t['staged']:.1f} s | {t['first express']:.1f} s | "
            f"{t['second express']:.2f} s | {compiling:.1f} s |",
            flush=True,
        )


if __name__ == "__main__":
    main()
