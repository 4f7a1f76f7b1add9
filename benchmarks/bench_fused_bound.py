"""What a step compiled as one call could save: the stage kernels of one step called from one
compiled function, against the same kernels called one by one and against the stages.

Run by hand::

    python benchmarks/bench_fused_bound.py [--fish 100] [--controller l-psi] [--at 1500]

The diamond school of ``bench_simulation.py`` is stepped to step ``--at``; the next step is then
taken once through its stages with every compiled kernel's arguments recorded (the kernels
called through :class:`~shoal.compiling.FastKernel`, and the l-psi law's through numba's
dispatcher). Three ways of doing that step's work are timed, interleaved, on those same
arguments (the state they point to goes on changing from call to call, as a run's would, so the
figures are those of a step like it, not of the same step): ``fused``, one compiled function
that calls every kernel (only for a step whose kernels are all compiled: the fuzzy controller
computes an ``arctan2`` in numpy between its kernels, so it is left out and its kernels are
called one by one around it); ``kernels one by one``, each kernel's compiled entry point called
from Python in turn; ``stages``, the step as :class:`~shoal.sim.Simulation` takes it. Prints
the median over 7 rounds of the least of 3 x 300 calls.
"""

from __future__ import annotations

import argparse
import statistics
import timeit
from collections.abc import Callable
from typing import Any

import numba
import numpy as np

from bench_simulation import school
from bench_step import watching_kernels
from shoal import compiling
from shoal.planning import plan_from_waypoints
from shoal.sim import Simulation


def _recorded_calls(simulation: Simulation) -> list[tuple[Any, tuple[Any, ...]]]:
    """The kernels the next step calls, with their arguments, in order (that step is taken)."""
    calls: list[tuple[Any, tuple[Any, ...]]] = []

    def record(kernel: Any, args: tuple[Any, ...], call: Callable[[], Any]) -> Any:
        calls.append((kernel, args))
        return call()

    _forget_bindings(simulation)  # bound again within: their calls recorded
    with watching_kernels(record):
        simulation.step()
    _forget_bindings(simulation)  # and again after: the stages' own calls, unrecorded
    return calls


def _forget_bindings(simulation: Simulation) -> None:
    """Every stage's :class:`~shoal.compiling.BoundKernel` binds again at its next call."""
    for stage in simulation.stages:
        for kernel in vars(stage).values():
            if isinstance(kernel, compiling.BoundKernel):
                kernel.forget()


def _fused(kernels: list[Any]) -> Any:
    """A compiled function of one argument tuple per kernel that calls each kernel in turn."""
    arguments = ", ".join(f"a{i}" for i in range(len(kernels)))
    body = "".join(f"    k{i}(*a{i})\n" for i in range(len(kernels)))
    namespace: dict[str, Any] = {f"k{i}": kernel for i, kernel in enumerate(kernels)}
    exec(f"def fused({arguments}):\n{body}    return 0\n", namespace)
    return numba.njit(namespace["fused"])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--fish", type=int, default=100)
    parser.add_argument("--controller", default="l-psi")
    parser.add_argument("--at", type=int, default=1500, help="the step to take")
    args = parser.parse_args()
    scenario = school(args.fish, args.controller)
    simulation = Simulation(scenario, plan_from_waypoints(scenario, np.array([[0, 0], [200, 0]])))
    for _ in range(args.at):
        simulation.step()
    calls = _recorded_calls(simulation)
    ways: dict[str, Any] = {}
    if args.controller == "l-psi":
        fused = _fused([kernel for kernel, _ in calls])
        arguments = [a for _, a in calls]
        fused(*arguments)  # compiles it (its kernels load from the cache)
        types = tuple(fused.typeof_pyval(a) for a in arguments)
        entry = fused.overloads[types].entry_point
        ways["fused"] = lambda: entry(*arguments)
    fast = [(compiling.FastKernel(kernel), a) for kernel, a in calls]
    for kernel, a in fast:
        kernel(*a)
    ways["kernels one by one"] = lambda: [kernel(*a) for kernel, a in fast]

    def stages() -> None:
        step = simulation._begin(simulation._k, None)
        for stage in simulation.stages:
            stage(step)

    ways["stages"] = stages
    times: dict[str, list[float]] = {name: [] for name in ways}
    for _ in range(7):
        for name, way in ways.items():
            times[name].append(min(timeit.repeat(way, number=300, repeat=3)) / 300)
    print(f"| {args.fish} fish, {args.controller}, step {args.at} | per step |")
    print("|---|---|")
    for name, measured in times.items():
        print(f"| {name} | {1e6 * statistics.median(measured):.1f} us |")
    print(f"\nkernels: {', '.join(kernel.py_func.__name__ for kernel, _ in calls)}")


if __name__ == "__main__":
    main()
