"""Where a simulation step goes: each stage of a step of 100 fish, timed.

Run by hand::

    python benchmarks/bench_simulation.py  # the whole runs
    python benchmarks/bench_step.py [--fish 100] [--controller l-psi] [--repeats 3] [--kernels]

The diamond school of ``bench_simulation.py`` is simulated with every stage of the step wrapped
in a timer (after a warm-up run that compiles the kernels); prints the median time per call of
each stage over the run's steps (the median over the repeats), beside the whole step unwrapped
(the median run's time over its steps; stage by stage, and through the express loop where
the step is one it takes: :mod:`shoal.sim.express`), and what reading the state after a step
costs. A stage's time includes its Python and numba's dispatch. With ``--kernels``, also
each stage's mean time per step inside the compiled kernels it calls (through
:class:`~shoal.compiling.BoundKernel` or :class:`~shoal.compiling.FastKernel`: their
arguments unboxed, the machine code run), and the mean of the stage's own time beside it:
the difference is the Python around the kernels; then the kernel that keeps each step in the
record, after the stages.
"""

from __future__ import annotations

import argparse
import contextlib
import statistics
import time
import timeit
from collections.abc import Callable, Iterator
from typing import Any

import numpy as np

from bench_simulation import school
from shoal import compiling
from shoal.planning import plan_from_waypoints
from shoal.sim import Simulation, Step
from shoal.sim.state import keep_step

#: Time inside kernel calls, per stage (``--kernels``), and the stage being timed.
_IN_KERNELS: dict[str, float] = {}
_NOW: list[str] = [""]


class _Timed:
    """A stage that times the stage it wraps."""

    def __init__(self, stage: Any) -> None:
        self.stage, self.name, self.times = stage, stage.name, []

    def reset(self, setup: Any) -> None:
        reset = getattr(self.stage, "reset", None)
        if reset is not None:
            reset(setup)

    def __call__(self, step: Step) -> None:
        _NOW[0] = self.name
        started = time.perf_counter()
        self.stage(step)
        self.times.append(time.perf_counter() - started)


#: What watches a kernel's call: (kernel, its arguments, the call to make) -> the result.
Watch = Callable[[Any, tuple[Any, ...], Callable[[], Any]], Any]


@contextlib.contextmanager
def watching_kernels(watch: Watch) -> Iterator[None]:
    """Within, every call to a compiled kernel through ``FastKernel``, through a
    ``BoundKernel`` bound within (a simulation made or reset within, or its kernels told to
    ``forget``; the controllers' prepared steps among them), is made as ``watch(kernel, args,
    call)``, ``call()`` making it."""
    fast_call, bound_entry = compiling.FastKernel.__call__, compiling._bound_entry

    def fast(self: compiling.FastKernel, *args: Any) -> Any:
        return watch(self.kernel, args, lambda: fast_call(self, *args))

    def bound(kernel: Any, fixed: tuple[Any, ...], varying: tuple[Any, ...]) -> Any:
        call = bound_entry(kernel, fixed, varying)
        return lambda *given: watch(kernel, (*fixed, *given), lambda: call(*given))

    compiling.FastKernel.__call__ = fast  # type: ignore[method-assign]
    compiling._bound_entry = bound
    try:
        yield
    finally:
        compiling.FastKernel.__call__ = fast_call  # type: ignore[method-assign]
        compiling._bound_entry = bound_entry


#: The row of the kernel that keeps each step in the record, after the stages.
_KEEP = "(the record: keep_step)"


def _timed_kernel(kernel: Any, args: tuple[Any, ...], call: Callable[[], Any]) -> Any:
    """Make ``call``, adding its time to the stage being timed in ``_IN_KERNELS`` (or, for
    the loop's :func:`~shoal.sim.state.keep_step`, to ``_KEEP``)."""
    started = time.perf_counter()
    result = call()
    name = _KEEP if kernel is keep_step else _NOW[0]
    _IN_KERNELS[name] = _IN_KERNELS.get(name, 0.0) + time.perf_counter() - started
    return result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--fish", type=int, default=100)
    parser.add_argument("--controller", default="l-psi")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument(
        "--kernels", action="store_true", help="also the time inside each stage's kernels"
    )
    args = parser.parse_args()
    scenario = school(args.fish, args.controller)
    tour = plan_from_waypoints(scenario, np.array([[0.0, 0.0], [200.0, 0.0]]))
    simulation = Simulation(scenario, tour)
    simulation.run(express=False)  # warm-up: compile the stages
    simulation.reset()
    simulation.run(express=True)  # and the express loop
    whole: dict[bool, list[float]] = {True: [], False: []}
    for _ in range(args.repeats):
        for express in (False, True):
            simulation.reset()
            started = time.perf_counter()
            result = simulation.run(express=express)
            whole[express].append((time.perf_counter() - started) / len(result.times))
    per_stage: dict[str, list[float]] = {}
    for _ in range(args.repeats):
        timed = Simulation(scenario, tour)
        timed.stages = [_Timed(stage) for stage in timed.stages]
        timed.reset()
        timed.run()
        for stage in timed.stages:
            per_stage.setdefault(stage.name, []).append(statistics.median(stage.times))
    print(f"| {args.fish} fish, diamond, {args.controller} | median per call |")
    print("|---|---|")
    for express, label in ((False, "stage by stage"), (True, "express, where it applies")):
        print(f"| whole step, {label} (median of {args.repeats} runs, time / steps) | "
              f"{1e6 * statistics.median(whole[express]):.1f} us |")  # fmt: skip
    for name, times in per_stage.items():
        print(f"| {name} | {1e6 * statistics.median(times):.1f} us |")
    for label, read in _state_reads(simulation).items():
        print(f"| {label} | {1e6 * read:.1f} us |")
    if args.kernels:
        _kernel_table(scenario, tour, args.fish, args.controller)


def _state_reads(simulation: Simulation) -> dict[str, float]:
    """What reading the state after a step costs (``Simulation.step`` returns it), at step
    300 of a fresh run: without its errors, and with them (the least of 5 x 200 reads)."""
    simulation.reset()
    for _ in range(300):
        simulation.step()

    def with_errors() -> None:
        simulation.state.slot_errors  # noqa: B018 (worked out when first read)

    return {
        "the state after a step, its errors not read": min(
            timeit.repeat(lambda: simulation.state, number=200, repeat=5)
        )
        / 200,
        "the state after a step, its errors read": min(
            timeit.repeat(with_errors, number=200, repeat=5)
        )
        / 200,
    }


def _kernel_table(scenario: Any, tour: Any, fish: int, controller: str) -> None:
    """One run with every stage timed and its kernels' calls timed too: per stage, the mean
    per step of its own time and of the time in its kernels."""
    timed = Simulation(scenario, tour)
    timed.stages = [_Timed(stage) for stage in timed.stages]
    timed.reset()
    with watching_kernels(_timed_kernel):
        steps = len(timed.run().times)
    print(f"\n| {fish} fish, {controller}, mean per step | stage | in its kernels | around them |")
    print("|---|---|---|---|")
    total = inside = 0.0
    for stage in timed.stages:
        own, kernels = sum(stage.times) / steps, _IN_KERNELS.get(stage.name, 0.0) / steps
        total, inside = total + own, inside + kernels
        print(f"| {stage.name} | {1e6 * own:.1f} us | {1e6 * kernels:.1f} us | "
              f"{1e6 * (own - kernels):.1f} us |")  # fmt: skip
    print(f"| all stages | {1e6 * total:.1f} us | {1e6 * inside:.1f} us | "
          f"{1e6 * (total - inside):.1f} us |")  # fmt: skip
    print(f"| {_KEEP}, after them | | {1e6 * _IN_KERNELS.get(_KEEP, 0.0) / steps:.1f} us | |")


if __name__ == "__main__":
    main()
