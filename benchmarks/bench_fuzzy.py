"""The fuzzy engine: the paper's speed controller per call and per input in a batch.

Run by hand (scikit-fuzzy's control API needs networkx, in the ``bench`` extra)::

    python benchmarks/bench_fuzzy.py [--repeats 7]

Times are medians over ``--repeats`` rounds, each timing many calls; numba compilation is
excluded by a warm-up. The batch of 100,000 runs on every core; the batch of 99 (what the fuzzy
controller infers at each step of a 100-fish school) on one. The last shoal row is the fuzzy
formation controller's whole call (errors, both systems, gears) on step 300 of the 100-fish
diamond of ``bench_simulation.py``, per call. scikit-fuzzy's control API runs
the same rules and sets on the same output universe, in the same process, as the reference
point.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from shoal.controllers.fuzzy import paper_speed_system


def per_call(function, inputs, rounds: int) -> float:
    times = []
    for _ in range(rounds):
        started = time.perf_counter()
        for e, de in inputs:
            function(e, de)
        times.append((time.perf_counter() - started) / len(inputs))
    return statistics.median(times)


def skfuzzy_controller(system):
    import skfuzzy as fuzz
    from skfuzzy import control as ctrl

    universes = [np.linspace(*v.range, 1201) for v in system.inputs]
    inputs = [ctrl.Antecedent(u, v.name) for u, v in zip(universes, system.inputs, strict=True)]
    output = ctrl.Consequent(system.universe, system.output.name, defuzzify_method="mom")
    for antecedent, variable, universe in zip(inputs, system.inputs, universes, strict=True):
        for mf in variable.sets:
            shape = fuzz.trimf if mf.shape == "trimf" else fuzz.trapmf
            antecedent[mf.name] = shape(universe, list(mf.params))
    for mf in system.output.sets:
        output[mf.name] = fuzz.trimf(system.universe, list(mf.params))
    rules = [
        ctrl.Rule(
            inputs[0][system.inputs[0].sets[r.antecedents[0]].name]
            & inputs[1][system.inputs[1].sets[r.antecedents[1]].name],
            output[system.output.sets[r.consequent].name],
        )
        for r in system.rules
    ]
    simulation = ctrl.ControlSystemSimulation(ctrl.ControlSystem(rules))

    def evaluate(e: float, de: float) -> float:
        simulation.input[system.inputs[0].name] = e
        simulation.input[system.inputs[1].name] = de
        simulation.compute()
        return float(simulation.output[system.output.name])

    return evaluate


def _step(args: argparse.Namespace) -> float:
    """The fuzzy formation controller's call on step 300 of the 100-fish diamond, seconds."""
    from bench_simulation import school
    from shoal.planning import plan_from_waypoints
    from shoal.sim import Simulation

    scenario = school(100, "fuzzy")
    simulation = Simulation(scenario, plan_from_waypoints(scenario, np.array([[0, 0], [200, 0]])))
    for _ in range(300):
        simulation.step()
    control = next(s for s in simulation.stages if s.name == "controller")
    step = simulation._begin(simulation._k, None)  # the next step, up to its slots
    for stage in simulation.stages[:3]:  # contacts, leader, slots
        stage(step)
    observation = control.observation(step)
    controller, memory = control.controller, control.memory
    times = []
    for _ in range(args.repeats):
        started = time.perf_counter()
        for _ in range(1000):
            controller(observation, memory, simulation.setup.dt)
        times.append((time.perf_counter() - started) / 1000)
    return statistics.median(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=7)
    args = parser.parse_args()
    system = paper_speed_system("mom", resolution=101)
    rng = np.random.default_rng(0)
    inputs = np.column_stack([rng.uniform(-30, 30, 2000), rng.uniform(-6, 6, 2000)])
    system(0.0, 0.0)  # warm-up: numba compiles (or loads its cache)
    table = system.query_table(121)

    rows = []
    shoal_call = per_call(system, inputs, args.repeats)
    rows.append(("shoal MamdaniSystem, one call", shoal_call))
    rows.append(("shoal query table (121 x 121), one call", per_call(table, inputs, args.repeats)))
    batch = np.column_stack([rng.uniform(-30, 30, 100_000), rng.uniform(-6, 6, 100_000)])
    times = []
    for _ in range(args.repeats):
        started = time.perf_counter()
        system.evaluate(batch)
        times.append((time.perf_counter() - started) / len(batch))
    rows.append(("shoal MamdaniSystem, batch of 100,000, per input", statistics.median(times)))
    step = batch[:99].copy()  # a step of a 100-fish school: one serial batch
    out = np.empty(len(step))
    times = []
    for _ in range(args.repeats):
        started = time.perf_counter()
        for _ in range(1000):
            system.evaluate_into(step, out)
        times.append((time.perf_counter() - started) / (1000 * len(step)))
    rows.append(
        ("shoal MamdaniSystem, batch of 99 (one step), per input", statistics.median(times))
    )
    rows.append(("shoal fuzzy formation controller, one step of 99 followers", _step(args)))
    try:
        reference = skfuzzy_controller(system)
        rows.append(
            (
                "scikit-fuzzy 0.5 control API, one call",
                per_call(reference, inputs[:200], max(3, args.repeats // 2)),
            )
        )
    except ImportError:
        pass
    print("| engine | median time | ratio to shoal's call |")
    print("|---|---|---|")
    for label, seconds in rows:
        print(f"| {label} | {seconds * 1e6:.3g} us | {seconds / shoal_call:.3g} |")


if __name__ == "__main__":
    main()
