"""Currents: planned leg times against the closed form, time-planned tours against distance-
planned ones in the examples, the colonies on asymmetric costs, and schools in currents.

Run by hand from the repository's root::

    python benchmarks/bench_currents.py closed-form [--instances 10]
    python benchmarks/bench_currents.py examples
    python benchmarks/bench_currents.py asymmetric [--instances 100]
    python benchmarks/bench_currents.py survey [--instances 3]

``closed-form``: open water (the generator's ``open-water`` kind, seeds 5000 on) in a uniform
current of 0.02-0.12 m/s in a random direction, legs priced in time: the largest relative
error of any planned leg time against L / g (g = c . d + sqrt(V^2 - |c x d|^2)), and whether
the time-ordered tour's time equals Held-Karp's on the closed-form times.
``examples``: ``examples/river.toml`` and ``examples/vortex.toml`` planned by distance and by
time, each simulated with both controllers: planned and simulated mission times.
``asymmetric``: random asymmetric instances of 10-13 points (Euclidean distances times a
factor 0.7-1.3 drawn per directed pair, and uniform random costs): the default colony (MMAS
with Or-opt) against Held-Karp.
``survey``: the five generated kinds (seeds 6000 on) in a uniform, a vortex and a shear
current, legs priced in time, column and wedge schools of 2 and 5 fish, both controllers:
statuses, collisions, worst follower's slot error and simulated / planned time.
"""

from __future__ import annotations

import argparse
import itertools
import math
import statistics
import time
from pathlib import Path

import numpy as np

import shoal
from bench_plan_quality import KINDS, random_scenario
from shoal.config import ColonySettings
from shoal.planning import cruise_speed
from shoal.planning.order import exact_order, order_tour
from shoal.scenario import fish_model
from shoal.studies.generate import generate

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def closed_form(instances: int) -> None:
    print("| instance | current (m/s) | legs | max error of a leg time | tour = Held-Karp |")
    print("|---|---|---|---|---|")
    for k in range(instances):
        rng = np.random.default_rng(5000 + k)
        speed, angle = rng.uniform(0.02, 0.12), rng.uniform(-math.pi, math.pi)
        c = np.array([speed * math.cos(angle), speed * math.sin(angle)])
        scenario = generate("open-water", 5000 + k, None).with_changes(
            {"current.kind": "uniform", "current.velocity": c.tolist(), "planner.cost": "time"}
        )
        tour = shoal.plan(scenario)
        v = cruise_speed(scenario)
        points = np.array(scenario.mission.points)
        n = len(points)
        exact = np.zeros((n, n))
        for i, j in itertools.permutations(range(n), 2):
            delta = points[j] - points[i]
            length = math.hypot(*delta)
            d = delta / length
            g = d @ c + math.sqrt(v * v - (c[0] * d[1] - c[1] * d[0]) ** 2)
            exact[i, j] = length / g
        off = ~np.eye(n, dtype=bool)
        error = float(np.max(np.abs(tour.leg_times[off] / exact[off] - 1.0)))
        best = exact_order(exact, closed=True).length
        same = abs(tour.planned_time - best) <= 1e-9 * best
        print(
            f"| open-water {5000 + k} ({n - 1} targets) | {speed:.3f} | {n * (n - 1)} | "
            f"{100 * error:.2e}% | {'yes' if same else 'NO'} |"
        )


def examples() -> None:
    print(
        "| example | cost | controller | order | length | planned time | simulated | "
        "simulated / planned | status |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    for name in ("river", "vortex"):
        base = shoal.load_scenario(EXAMPLES / f"{name}.toml")
        for cost in ("distance", "time"):
            scenario = base.with_changes({"planner.cost": cost})
            tour = shoal.plan(scenario)
            order = "-".join(str(int(i)) for i in tour.order)
            for controller in ("l-psi", "fuzzy"):
                result = shoal.simulate(
                    scenario.with_changes({"controller.kind": controller}), tour
                )
                took = float(result.times[-1])
                print(
                    f"| {name} | {cost} | {controller} | {order} | {tour.length:.1f} m | "
                    f"{tour.planned_time:.1f} s | {took:.1f} s | {took / tour.planned_time:.3f} | "
                    f"{result.status} |"
                )


def asymmetric(instances: int) -> None:
    print("| instances | kind | colony = Held-Karp | below Held-Karp | worst gap | median time |")
    print("|---|---|---|---|---|---|")
    for kind in ("euclidean x 0.7-1.3", "uniform random"):
        rng = np.random.default_rng(7000)
        equal = below = 0
        worst = 0.0
        seconds = []
        order_tour(np.ones((5, 5)) - np.eye(5), "mmas", rng=0)  # compile first
        for k in range(instances):
            n = int(rng.integers(10, 14))
            if kind.startswith("euclidean"):
                points = rng.uniform(0, 100, (n, 2))
                costs = np.hypot(*(points[:, None] - points[None]).transpose(2, 0, 1))
                costs *= rng.uniform(0.7, 1.3, (n, n))
            else:
                costs = rng.uniform(1, 100, (n, n))
            np.fill_diagonal(costs, 0.0)
            exact = exact_order(costs, closed=True).length
            started = time.perf_counter()
            found = order_tour(costs, "mmas", ColonySettings(), rng=k, closed=True).length
            seconds.append(time.perf_counter() - started)
            equal += abs(found - exact) <= 1e-9 * exact
            below += found < exact - 1e-9 * exact
            worst = max(worst, 100 * (found / exact - 1))
        print(
            f"| {instances} (10-13 points) | {kind} | {equal}/{instances} | {below} | "
            f"{worst:.2f}% | {statistics.median(seconds) * 1e3:.1f} ms |"
        )


CURRENTS = {
    "uniform 0.05 m/s": {"current.kind": "uniform", "current.velocity": [0.04, -0.03]},
    "vortex (peak 0.08 m/s)": {
        "current.kind": "vortex",
        "current.center": [10.0, 10.0],
        "current.circulation": 2.36,
        "current.core_radius": 3.0,
    },
    "shear along x (peak 0.08 m/s)": {
        "current.kind": "shear",
        "current.axis": "x",
        "current.speed": 0.08,
        "current.centre_line": 10.0,
        "current.half_width": 10.0,
    },
}


def survey(instances: int, steering: str = "barrier") -> None:
    print(
        "| current | controller | runs | completed | collisions | overpowered | stalled | "
        "worst slot error (median, L) | simulated / planned (median, max) |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    for label, current in CURRENTS.items():
        plans = []
        for make, n_targets in KINDS.values():
            for k in range(instances):
                scenario = random_scenario(make, n_targets, 6000 + k, k).with_changes(
                    {**current, "planner.cost": "time"}
                )
                plans.append((scenario, shoal.plan(scenario)))
        for controller in ("fuzzy", "l-psi"):
            statuses, slot, ratio = [], [], []
            collisions = 0
            for (scenario, tour), shape, n in itertools.product(plans, ("column", "wedge"), (2, 5)):
                variant = scenario.with_changes(
                    {
                        "formation.shape": shape,
                        "formation.followers": n - 1,
                        "controller.kind": controller,
                        "simulation.steering": steering,
                    }
                )
                result = shoal.simulate(variant, tour)
                metrics = shoal.evaluate(result, variant)
                statuses.append(result.status)
                collisions += len(result.collisions)
                slot.append(max(metrics.slot_error_rms) / fish_model(variant).length)
                if result.status == "completed":
                    ratio.append(float(result.times[-1]) / tour.planned_time)
            print(
                f"| {label} | {controller} | {len(statuses)} | {statuses.count('completed')} | "
                f"{collisions} | {statuses.count('overpowered')} | {statuses.count('stalled')} | "
                f"{statistics.median(slot):.2f} | "
                f"{statistics.median(ratio):.3f}, {max(ratio):.3f} |"
            )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("part", choices=["closed-form", "examples", "asymmetric", "survey"])
    parser.add_argument("--instances", type=int, default=None)
    parser.add_argument(
        "--steering",
        choices=["barrier", "reactive"],
        default="barrier",
        help="[simulation] steering (survey)",
    )
    args = parser.parse_args()
    if args.part == "closed-form":
        closed_form(args.instances or 10)
    elif args.part == "examples":
        examples()
    elif args.part == "asymmetric":
        asymmetric(args.instances or 100)
    else:
        survey(args.instances or 3, args.steering)


if __name__ == "__main__":
    main()
