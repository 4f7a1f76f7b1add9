"""Formations on scenarios never seen before: do they finish, and touch nothing?

Run by hand::

    python benchmarks/bench_unseen.py [--instances 5] [--shapes column wedge] [--sizes 2 5 10]
        [--controller fuzzy] [--spurs] [--first-seed 2000] [--dt 0.05] [--digest FILE]

The five kinds of random scenario of ``bench_plan_quality.py`` (open water; a wall with a
narrow gap; a concave U; a field of 30 circles; polygons) and, with ``--spurs``, the formation
issue's two more (``spur``: the start in a bay, targets out and back along one line; ``comb``:
a dead-end bay per target), drawn fresh per seed (seeds 2000 on, not those the examples were
tuned on), with the default fish, controller and safety layer. Prints, per kind, shape and
school size, how many runs completed without a collision, and the collisions, timeouts and
stalls of the rest. ``--digest FILE`` also writes one line per run with a SHA-256 of its whole
record (as ``bench_collisions.py --digest`` does), to show a change left every run as it was.
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
from pathlib import Path

from bench_collisions import record_digest
from bench_plan_quality import KINDS, random_scenario
from shoal import plan
from shoal.metrics import evaluate
from shoal.scenario import FormationSettings, fish_model
from shoal.sim import simulate

#: The formation issue's kinds (``--spurs``): label -> (generator kind, targets).
SPURS = {
    "spur, 1 target": ("spur", 1),
    "spur, 2 targets": ("spur", 2),
    "comb of 4 bays": ("comb", 4),
}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--instances", type=int, default=5)
    parser.add_argument("--shapes", nargs="+", default=["column", "wedge"])
    parser.add_argument("--sizes", nargs="+", type=int, default=[2, 5, 10])
    parser.add_argument("--controller", default="fuzzy")
    parser.add_argument("--dt", type=float, help="the simulation step (default: the scenario's)")
    parser.add_argument("--spurs", action="store_true", help="the spur and comb kinds instead")
    parser.add_argument("--first-seed", type=int, default=2000, help="seed of the first draw")
    parser.add_argument(
        "--steering",
        choices=["barrier", "reactive"],
        default="barrier",
        help="[simulation] steering",
    )
    parser.add_argument("--no-rejoin", action="store_true", help="[simulation] rejoin = false")
    parser.add_argument(
        "--slot-errors",
        action="store_true",
        help="also the median worst slot error RMS (L), guard interventions, median mission time",
    )
    parser.add_argument("--digest", type=Path, help="write a SHA-256 of every run's record here")
    args = parser.parse_args()
    digests: list[str] = []
    extra = " worst slot error | guard | mission |" if args.slot_errors else ""
    print("| kind | shape | fish | clean runs | collisions | timeouts | stalls |" + extra)
    print("|---|---|---|---|---|---|---|" + "---|---|---|" * args.slot_errors)
    for label, (make, n_targets) in (SPURS if args.spurs else KINDS).items():
        scenarios = []
        for seed in range(args.instances):
            scenario = random_scenario(make, n_targets, args.first_seed + seed, seed)
            scenarios.append((scenario, plan(scenario)))
        for shape in args.shapes:
            for n in args.sizes:
                clean = collisions = timeouts = stalls = guarded = 0
                worst, times = [], []
                for scenario, tour in scenarios:
                    variant = dataclasses.replace(
                        scenario,
                        formation=FormationSettings(shape=shape, followers=n - 1),
                        controller=dataclasses.replace(scenario.controller, kind=args.controller),
                        simulation=dataclasses.replace(
                            scenario.simulation,
                            steering=args.steering,
                            rejoin=not args.no_rejoin,
                            dt=args.dt or scenario.simulation.dt,
                        ),
                    )
                    result = simulate(variant, tour)
                    digests.append(f"{label} {scenario.name} {shape} {n} {record_digest(result)}")
                    if args.slot_errors:
                        numbers = evaluate(result, variant)
                        length = fish_model(variant).length
                        worst.append(max(numbers.slot_error_rms, default=0.0) / length)
                        times.append(numbers.mission_time)
                        guarded += result.guarded
                    collisions += len(result.collisions)
                    timeouts += result.status == "timeout"
                    stalls += result.status == "stalled"
                    clean += result.status == "completed" and not result.collisions
                row = (
                    f"| {label} | {shape} | {n} | {clean}/{len(scenarios)} | {collisions} "
                    f"| {timeouts} | {stalls} |"
                )
                if args.slot_errors:
                    row += (
                        f" {statistics.median(worst):.2f} L | {guarded} "
                        f"| {statistics.median(times):.0f} s |"
                    )
                print(row, flush=True)
    if args.digest is not None:
        args.digest.write_text("\n".join(digests) + "\n")


if __name__ == "__main__":
    main()
