"""Where a simulation step goes: the compiled kernels of one step of 100 fish, timed one by one.

Run by hand::

    python benchmarks/bench_simulation.py  # the whole runs
    python benchmarks/bench_step.py [--fish 100] [--repeats 300]

The 100-fish diamond school of ``bench_simulation.py`` (l-psi controller) is simulated once with
the step's kernels wrapped to keep a copy of their inputs at mid-run; each kernel is then run
``repeats`` times on copies of that input, and the median per call is printed, beside the
whole step (the median run's time over its steps, unwrapped).
"""

from __future__ import annotations

import argparse
import inspect
import statistics
import time
from collections.abc import Callable
from typing import Any

import numpy as np

import shoal.simulation as simulation
from bench_simulation import school
from shoal.guard import guard
from shoal.planning import plan_from_waypoints
from shoal.safety import avoid


def _copies(args: list[Any]) -> list[Any]:
    return [a.copy() if isinstance(a, np.ndarray) else a for a in args]


def _median_us(call: Callable[[list[Any]], object], args: list[Any], repeats: int) -> float:
    times = []
    for _ in range(repeats):
        fresh = _copies(args)
        started = time.perf_counter()
        call(fresh)
        times.append(time.perf_counter() - started)
    return 1e6 * statistics.median(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--fish", type=int, default=100)
    parser.add_argument("--repeats", type=int, default=300)
    args = parser.parse_args()
    scenario = school(args.fish, "l-psi")
    tour = plan_from_waypoints(scenario, np.array([[0.0, 0.0], [200.0, 0.0]]))
    simulation.simulate(scenario, tour)  # warm-up: compile
    runs = []
    for _ in range(3):
        started = time.perf_counter()
        result = simulation.simulate(scenario, tour)
        runs.append(time.perf_counter() - started)
    whole = 1e6 * statistics.median(runs) / len(result.times)

    captured: dict[str, list[Any]] = {}
    calls = {"n": 0}
    originals = {
        name: getattr(simulation, name) for name in ("_drive", "_formation_step", "contacts")
    }

    def keep(name: str) -> Callable[..., object]:
        def wrapped(*a: Any) -> object:
            if name == "_drive":
                calls["n"] += 1
            if calls["n"] == 1500 and name not in captured:
                captured[name] = _copies(list(a))
            return originals[name](*a)

        return wrapped

    for name in originals:
        setattr(simulation, name, keep(name))
    simulation.simulate(scenario, tour)
    for name, original in originals.items():
        setattr(simulation, name, original)

    # the reactive layer's and the guard's arguments, by name, from those of _drive
    named = dict(
        zip(
            inspect.signature(simulation._drive.py_func).parameters, captured["_drive"], strict=True
        )
    )
    named["axis"] = int(named["axis"][0])
    named["held"] = np.zeros(len(named["pose"]), dtype=bool)
    named["buffer"] = 0.5 * (named["keep"] - named["radius"])
    by_name = {"avoid": avoid, "guard": guard}
    inputs = {
        name: [named[p] for p in inspect.signature(kernel.py_func).parameters]
        for name, kernel in by_name.items()
    }
    rows = [
        ("whole step (median of 3 runs, time / steps)", whole),
        ("_drive: reactive layer, gears, guard, fish model", "_drive", captured["_drive"]),
        ("  reactive layer (safety.avoid)", "avoid", inputs["avoid"]),
        ("  guard (guard.guard)", "guard", inputs["guard"]),
        ("slots (_formation_step)", "_formation_step", captured["_formation_step"]),
        ("collision checks (safety.contacts)", "contacts", captured["contacts"]),
    ]
    kernels = {**originals, **by_name}
    print(f"| {args.fish} fish, diamond, l-psi | median per call |")
    print("|---|---|")
    for label, *call in rows:
        if len(call) == 1:
            micros = call[0]
        else:
            name, inputs_ = call
            micros = _median_us(lambda a, k=kernels[name]: k(*a), inputs_, args.repeats)
        print(f"| {label} | {micros:.1f} us |")


if __name__ == "__main__":
    main()
