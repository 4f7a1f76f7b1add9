"""Where a run's time goes, compiled kernels included: a perf map of numba's functions.

Run by hand (Linux, with ``perf``)::

    perf record -F 4000 -o perf.data python benchmarks/profile_kernels.py [--fish 100]
        [--controller l-psi] [--runs 12]
    perf report -i perf.data --no-children --sort dso,sym

``perf`` names compiled code through ``/tmp/perf-PID.map``, which numba does not write. This
compiles every kernel afresh (into an empty ``NUMBA_CACHE_DIR`` of its own: only a kernel
compiled in this process carries its LLVM module), runs the diamond school of
``bench_simulation.py`` once, writes the map (each function's start from its library, its size
up to the next function's start), and then runs the school ``--runs`` times: the samples of
those runs are the profile (the compiling before them shows as LLVM's and the interpreter's).
"""

from __future__ import annotations

import os
import sys
import tempfile

os.environ["NUMBA_CACHE_DIR"] = tempfile.mkdtemp(prefix="shoal-profile-")  # before numba loads

import argparse
import gc
from typing import Any

import numba
import numpy as np

from bench_simulation import school
from shoal.planning import plan_from_waypoints
from shoal.sim import simulate


def _compiled_functions() -> list[tuple[int, str]]:
    """(start address, symbol) of every function numba compiled in this process."""
    found: set[tuple[int, str]] = set()
    libraries: set[int] = set()
    for dispatcher in gc.get_objects():
        if not isinstance(dispatcher, numba.core.registry.CPUDispatcher):
            continue
        for compiled in dispatcher.overloads.values():
            library: Any = compiled.library
            module = getattr(library, "_final_module", None)
            if module is None or id(library) in libraries:
                continue
            libraries.add(id(library))
            for function in module.functions:
                if not function.is_declaration:
                    address = library.get_pointer_to_function(function.name)
                    if address:
                        found.add((address, function.name))
    return sorted(found)


def write_perf_map(path: str) -> int:
    """Write ``perf``'s map of the compiled functions to ``path``; how many it names."""
    functions = _compiled_functions()
    ends = [start for start, _ in functions[1:]] + [functions[-1][0] + 4096] if functions else []
    with open(path, "w") as out:
        for (start, name), end in zip(functions, ends, strict=True):
            out.write(f"{start:x} {end - start:x} {name}\n")
    return len(functions)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--fish", type=int, default=100)
    parser.add_argument("--controller", default="l-psi")
    parser.add_argument("--runs", type=int, default=12)
    args = parser.parse_args()
    scenario = school(args.fish, args.controller)
    tour = plan_from_waypoints(scenario, np.array([[0.0, 0.0], [200.0, 0.0]]))
    simulate(scenario, tour)  # compiles every kernel the run calls
    path = f"/tmp/perf-{os.getpid()}.map"
    print(f"{write_perf_map(path)} compiled functions named in {path}", file=sys.stderr)
    for _ in range(args.runs):
        simulate(scenario, tour)


if __name__ == "__main__":
    main()
