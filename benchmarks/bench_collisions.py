"""Collision survey: every example, formation shape, school size and controller.

Run by hand::

    python benchmarks/bench_collisions.py [--shapes column wedge line diamond] [--sizes 2 5 10]
        [--dt 0.05] [--digest FILE]

Prints one Markdown row per example and shape: for each school size and controller, the
number of collisions in the run (0 means the mission completed without touching anything;
``t`` marks a timeout); then, per column, the clean runs, the commands the guard replaced
(over all fish and steps), the median mission time and the median of each run's worst
follower distance error (RMS, in body lengths L); and the least gaps over all runs.

``--digest FILE`` also writes one line per run with a SHA-256 of its whole record (times,
poses, speeds, gears, slots, status, collisions): a refactor that changes nothing leaves the
file identical, bit for bit.
"""

from __future__ import annotations

import argparse
import dataclasses
import hashlib
import statistics
from pathlib import Path

import shoal
from shoal.metrics import evaluate
from shoal.sim import SimulationResult, simulate
from shoal.sim.state import RECORD_FIELDS

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--shapes", nargs="+", default=["column", "wedge", "line", "diamond"])
    parser.add_argument("--sizes", nargs="+", type=int, default=[2, 5, 10])
    parser.add_argument("--dt", type=float, help="the simulation step (default: each example's)")
    parser.add_argument("--digest", type=Path, help="write a SHA-256 of every run's record here")
    parser.add_argument("--ease-off", type=float, default=0.0, help="[simulation] ease_off")
    parser.add_argument(
        "--steering",
        choices=["barrier", "reactive"],
        default="barrier",
        help="[simulation] steering",
    )
    parser.add_argument(
        "--slot-errors", action="store_true", help="also the median worst slot error RMS row"
    )
    args = parser.parse_args()
    digests: list[str] = []
    columns = [f"{n} fish {kind}" for n in args.sizes for kind in ("fuzzy", "l-psi")]
    print("| example | shape | " + " | ".join(columns) + " |")
    print("|---|---|" + "---|" * len(columns))
    totals = dict.fromkeys(columns, 0)
    guarded = dict.fromkeys(columns, 0)
    times: dict[str, list[float]] = {c: [] for c in columns}
    errors: dict[str, list[float]] = {c: [] for c in columns}
    slots: dict[str, list[float]] = {c: [] for c in columns}
    least_clearance, least_separation = float("inf"), float("inf")
    runs = 0
    for path in sorted(EXAMPLES.glob("*.toml")):
        scenario = shoal.load_scenario(path)
        tour = shoal.plan(scenario)
        for shape in args.shapes:
            cells = []
            runs += 1
            for n in args.sizes:
                for kind in ("fuzzy", "l-psi"):
                    variant = dataclasses.replace(
                        scenario,
                        formation=dataclasses.replace(
                            scenario.formation, shape=shape, followers=n - 1
                        ),
                        controller=dataclasses.replace(scenario.controller, kind=kind),
                        simulation=dataclasses.replace(
                            scenario.simulation,
                            dt=args.dt or scenario.simulation.dt,
                            ease_off=args.ease_off,
                            steering=args.steering,
                        ),
                    )
                    result = simulate(variant, tour)
                    digests.append(f"{scenario.name} {shape} {n} {kind} {record_digest(result)}")
                    count = len(result.collisions)
                    column = f"{n} fish {kind}"
                    totals[column] += count == 0 and result.status == "completed"
                    metrics = evaluate(result, variant)
                    guarded[column] += metrics.guard_interventions
                    times[column].append(metrics.mission_time)
                    worst = max(metrics.distance_error_rms, default=0.0)
                    errors[column].append(worst / result.fish.length)
                    slots[column].append(
                        max(metrics.slot_error_rms, default=0.0) / result.fish.length
                    )
                    # in fish radii: disc to obstacle, and between discs
                    radius = result.fish.radius
                    least_clearance = min(least_clearance, metrics.min_obstacle_clearance / radius)
                    if metrics.min_fish_separation is not None:
                        gap = metrics.min_fish_separation / radius - 2.0
                        least_separation = min(least_separation, gap)
                    cells.append(f"{count}{' t' if result.status == 'timeout' else ''}")
            print(f"| {scenario.name} | {shape} | " + " | ".join(cells) + " |", flush=True)
    print("| clean runs | | " + " | ".join(f"{totals[c]}/{runs}" for c in columns) + " |")
    print("| guard interventions | | " + " | ".join(str(guarded[c]) for c in columns) + " |")
    print(
        "| median mission time | | "
        + " | ".join(f"{statistics.median(times[c]):.0f} s" for c in columns)
        + " |"
    )
    print(
        "| median worst distance error RMS | | "
        + " | ".join(f"{statistics.median(errors[c]):.2f} L" for c in columns)
        + " |"
    )
    if args.slot_errors:
        print(
            "| median worst slot error RMS | | "
            + " | ".join(f"{statistics.median(slots[c]):.2f} L" for c in columns)
            + " |"
        )
    print(
        f"\nLeast gap over all runs, in fish radii: disc to obstacle or wall "
        f"{least_clearance:.3f}, disc to disc {least_separation:.3f}."
    )
    if args.digest is not None:
        args.digest.write_text("\n".join(digests) + "\n")


def record_digest(result: SimulationResult) -> str:
    """A SHA-256 of everything a run recorded."""
    record = hashlib.sha256()
    for name in RECORD_FIELDS:
        record.update(getattr(result, name).tobytes())
    record.update(repr((result.status, result.collisions, result.guarded)).encode())
    return record.hexdigest()


if __name__ == "__main__":
    main()
