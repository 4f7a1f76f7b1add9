"""The examples in moving water at three steps: every shape, school size and controller.

Run by hand::

    python benchmarks/bench_current_examples.py [--dt 0.05 0.1 0.2] [--steering barrier]

For each example with a current (``river``, ``vortex``) and each step ``dt``: the runs (4
shapes x 2, 5, 10 fish x 2 controllers), those that completed without touching anything, the
contacts, the stalls, the commands the guard replaced, the median mission time and the median
of each run's worst follower slot error (RMS, in body lengths L).
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
from pathlib import Path

import shoal
from shoal.metrics import evaluate
from shoal.sim import simulate

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--dt", nargs="+", type=float, default=[0.05, 0.1, 0.2])
    parser.add_argument("--steering", choices=["barrier", "reactive"], default="barrier")
    args = parser.parse_args()
    print(
        "| example | dt | runs | clean | contacts | stalls | guard interventions "
        "| median mission | median worst slot error |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    for name in ("river", "vortex"):
        scenario = shoal.load_scenario(EXAMPLES / f"{name}.toml")
        tour = shoal.plan(scenario)
        for dt in args.dt:
            row = _survey(scenario, tour, dt, args.steering)
            print(f"| {name} | {dt} | " + " | ".join(row) + " |", flush=True)


def _survey(scenario: shoal.Scenario, tour: shoal.Plan, dt: float, steering: str) -> list[str]:
    runs = clean = contacts = stalls = guarded = 0
    times: list[float] = []
    slots: list[float] = []
    for shape in ("column", "wedge", "line", "diamond"):
        for n in (2, 5, 10):
            for kind in ("fuzzy", "l-psi"):
                variant = dataclasses.replace(
                    scenario,
                    formation=dataclasses.replace(scenario.formation, shape=shape, followers=n - 1),
                    controller=dataclasses.replace(scenario.controller, kind=kind),
                    simulation=dataclasses.replace(scenario.simulation, dt=dt, steering=steering),
                )
                result = simulate(variant, tour)
                metrics = evaluate(result, variant)
                runs += 1
                clean += not result.collisions and result.status == "completed"
                contacts += len(result.collisions)
                stalls += result.status == "stalled"
                guarded += metrics.guard_interventions
                times.append(metrics.mission_time)
                slots.append(max(metrics.slot_error_rms, default=0.0) / result.fish.length)
    return [
        str(runs),
        str(clean),
        str(contacts),
        str(stalls),
        str(guarded),
        f"{statistics.median(times):.1f} s",
        f"{statistics.median(slots):.2f} L",
    ]


if __name__ == "__main__":
    main()
