"""Reproducing Shan, Ji & Gao (2013) end to end, then going past it (``shoal paper``).

The paper's experiment (section 5, Fig. 10-14): two fish in column formation leave (0, 0),
visit (14, 6), (18, 9) and (8, 4.8) and come back, in a tank of x in [-5, 20], y in [-2, 10]
(dm). Its planner: ants with pheromone on the nodes of the map and the Ant System (alpha = 2,
beta = 2, Q = 0.5, rho = 0.5, m = 12, NC_max = 50); its controller: the two Mamdani systems with
maximum-membership defuzzification. The paper gives no obstacles; shoal's scenario places four
that the legs must go around (``examples/paper_2013.toml``, the same file as the built-in one).
"""

from __future__ import annotations

import dataclasses
import importlib.resources
import itertools
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .io import write_json, write_text
from .metrics import Metrics, evaluate
from .planning import Plan, plan
from .replay import write_replay
from .results import load_run, result_dict, save_animation, save_figure, write_trajectory
from .scenario import FormationSettings, PlannerSettings, Scenario, scenario_from_dict
from .sim import SimulationResult, simulate

__all__ = ["PAPER_VALUES", "paper_scenario", "run_paper", "tour_history"]

FloatArray = NDArray[np.float64]

#: What the paper reports (read off Fig. 11-12 and section 5).
PAPER_VALUES = {
    "best_length": 41.0,  # dm, Fig. 12 (41.0-41.25)
    "best_iteration": 20,  # "after 20 iterations"
    "mean_first": 49.0,  # dm, Fig. 11
    "mean_last": 41.0,
    "collisions": 0,
}


def paper_scenario() -> Scenario:
    """The built-in scenario of the paper's experiment (shipped as examples/paper_2013.toml)."""
    import tomllib

    text = importlib.resources.files("shoal").joinpath("data/paper_2013.toml").read_text("utf-8")
    return scenario_from_dict(tomllib.loads(text), source="paper_2013.toml")


def tour_history(tour: Plan) -> tuple[FloatArray, FloatArray]:
    """The mean and best tour length per iteration, as in the paper's Fig. 11-12.

    With pheromone on the map's nodes (``grid-aco`` legs) the ants' walks are what improves
    from one iteration to the next: the tour length of an iteration is the sum, along the final
    tour, of the leg colonies' mean walk length (Fig. 11) and best walk so far (Fig. 12), on the
    grid before smoothing. Otherwise it is the order colony's own history.
    """
    colonies = tour.leg_result.colonies
    if not colonies:
        return tour.tour.mean_history, tour.tour.best_history
    mean = np.zeros_like(next(iter(colonies.values())).mean_history)
    best = np.zeros_like(mean)
    for a, b in itertools.pairwise(int(i) for i in tour.order):
        walk = colonies[(min(a, b), max(a, b))]
        mean += walk.mean_history
        best += walk.best_history
    return mean, best


@dataclass(frozen=True)
class _Run:
    scenario: Scenario
    plan: Plan
    result: SimulationResult
    metrics: Metrics


def _simulate(scenario: Scenario, tour: Plan, progress: Any = None) -> _Run:
    result = simulate(scenario, tour, progress=progress)
    return _Run(scenario, tour, result, evaluate(result, scenario))


def _history_figure(
    values: FloatArray, paper: tuple[float, float], ylabel: str, title: str, unit: str
) -> Any:
    import matplotlib.pyplot as plt

    figure, ax = plt.subplots(figsize=(6.0, 3.8), layout="constrained")
    iterations = np.arange(1, len(values) + 1)
    ax.plot(iterations, values, marker=".", color="#1f77b4", label="shoal")
    ax.axhline(paper[1], color="#d62728", linestyle=":", label=f"paper, end ({paper[1]:g} {unit})")
    ax.set_xlabel("iteration")
    ax.set_ylabel(f"{ylabel} ({unit})")
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return figure


def _fmt(value: float | None, digits: int = 3) -> str:
    return "n/a" if value is None else f"{value:.{digits}g}"


def run_paper(out: Path, frames: int = 80, progress: Any = None) -> dict[str, Any]:
    """Run the paper's experiment and the comparisons beyond it; write everything into ``out``.

    Returns the numbers of the report.
    """
    from .plotting import animate, plot_gears, plot_trajectories

    started = time.perf_counter()
    out.mkdir(parents=True, exist_ok=True)
    scenario = paper_scenario()
    unit = scenario.world.unit
    say = progress or (lambda message: None)

    say("planning with the paper's ant colonies")
    paper_plan = plan(scenario)
    say("simulating two fish in column formation (fuzzy control)")
    paper_run = _simulate(scenario, paper_plan)
    mean, best = tour_history(paper_plan)

    say("writing figures")
    save_figure(
        plot_trajectories(
            scenario,
            paper_plan,
            paper_run.result,
            title="Fig. 10: shortest path of the two-fish formation",
        ),
        out / "fig10_trajectory.png",
    )
    save_figure(
        _history_figure(
            mean,
            (PAPER_VALUES["mean_first"], PAPER_VALUES["mean_last"]),
            "mean tour length",
            "Fig. 11: mean tour length of the colony",
            unit,
        ),
        out / "fig11_mean_length.png",
    )
    save_figure(
        _history_figure(
            best,
            (PAPER_VALUES["best_length"], PAPER_VALUES["best_length"]),
            "best tour length",
            "Fig. 12: best tour length so far",
            unit,
        ),
        out / "fig12_best_length.png",
    )
    for number, which in [(13, "speed"), (14, "direction")]:
        figure = plot_gears(paper_run.result, fish=1, which=which)
        figure.axes[0].set_title(f"Fig. {number}: {which} gear of the follower")
        save_figure(figure, out / f"fig{number}_{which}_gear.png")
    say(f"animating ({frames} frames)")
    save_animation(
        animate(scenario, paper_plan, paper_run.result, frames=frames), out / "formation.gif"
    )
    write_trajectory(out, paper_run.result, unit)
    write_json(
        out / "result.json", result_dict(scenario, paper_plan, paper_run.result, paper_run.metrics)
    )
    write_replay(load_run(out), out / "replay.html")

    say("beyond the paper: shoal's default planner, the l-psi controller, five fish")
    default = dataclasses.replace(
        scenario, planner=PlannerSettings(clearance=scenario.planner.clearance)
    )
    default_plan = plan(default)
    lpsi = dataclasses.replace(
        scenario, controller=dataclasses.replace(scenario.controller, kind="l-psi")
    )
    lpsi_run = _simulate(lpsi, paper_plan)
    wedge = dataclasses.replace(default, formation=FormationSettings(shape="wedge", followers=4))
    wedge_run = _simulate(wedge, default_plan)
    save_figure(
        plot_trajectories(
            wedge,
            default_plan,
            wedge_run.result,
            title="Beyond the paper: five fish in a wedge, shoal's planner",
        ),
        out / "wedge_trajectory.png",
    )

    numbers = {
        "paper": PAPER_VALUES,
        "paper_planner": {
            "length": paper_plan.length,
            "best_iteration": int(np.argmax(best <= best[-1] + 1e-9) + 1),
            "grid_best_first": float(best[0]),
            "grid_best_last": float(best[-1]),
            "grid_mean_first": float(mean[0]),
            "grid_mean_last": float(mean[-1]),
            "optimum": paper_plan.optimum,
            "gap_percent": paper_plan.gap_percent,
        },
        "default_planner": {
            "length": default_plan.length,
            "gap_percent": default_plan.gap_percent,
            "seconds": sum(default_plan.seconds.values()),
        },
        "fuzzy": paper_run.metrics.to_dict(),
        "l_psi": lpsi_run.metrics.to_dict(),
        "wedge": wedge_run.metrics.to_dict(),
        "history": {"mean": mean.tolist(), "best": best.tolist()},
        "seconds": time.perf_counter() - started,
    }
    write_json(out / "numbers.json", numbers)
    write_text(out / "report.md", _report(scenario, numbers))
    return numbers


def _report(scenario: Scenario, n: dict[str, Any]) -> str:
    unit = scenario.world.unit
    p, pp, dp = n["paper"], n["paper_planner"], n["default_planner"]
    fz, lp, wd = n["fuzzy"], n["l_psi"], n["wedge"]
    rows = [
        (
            "best tour length",
            f"about {p['best_length']:g} {unit}",
            f"{pp['length']:.2f} {unit} (after smoothing)",
        ),
        (
            "iteration of the best",
            f"within {p['best_iteration']}",
            f"{pp['best_iteration']} (grid walks)",
        ),
        (
            "mean tour length, first -> last iteration",
            f"{p['mean_first']:g} -> {p['mean_last']:g} {unit}",
            f"{pp['grid_mean_first']:.1f} -> {pp['grid_mean_last']:.1f} {unit} (grid walks)",
        ),
        (
            "exact optimum (visibility legs + Held-Karp)",
            "not given",
            f"{_fmt(pp['optimum'], 4)} {unit}; "
            f"the paper's planner is {_fmt(pp['gap_percent'])}% above",
        ),
        (
            "follower distance error, RMS / max",
            "not given",
            f"{fz['distance_error_rms'][0]:.3g} / {fz['distance_error_max'][0]:.3g} {unit}",
        ),
        (
            "follower bearing error, RMS / max",
            "not given",
            f"{fz['bearing_error_rms'][0]:.3g} / {fz['bearing_error_max'][0]:.3g} deg",
        ),
        ("collisions", str(p["collisions"]), str(fz["collisions"])),
        (
            "mission time",
            "about 350 s (Fig. 13-14)",
            f"{fz['mission_time']:.0f} s ({fz['status']})",
        ),
    ]
    table = "\n".join(f"| {a} | {b} | {c} |" for a, b, c in rows)
    runs = [
        ("paper planner, fuzzy (MOM)", pp["length"], pp["gap_percent"], fz),
        ("paper planner, l-psi", pp["length"], pp["gap_percent"], lp),
        (
            "shoal's planner (visibility + MMAS), five fish in a wedge, fuzzy",
            dp["length"],
            dp["gap_percent"],
            wd,
        ),
    ]
    beyond = "\n".join(
        f"| {label} | {length:.2f} {unit} | {_fmt(gap)}% | "
        f"{max(m['distance_error_rms']):.3g} {unit} | {max(m['bearing_error_rms']):.3g} deg | "
        f"{m['collisions']} |"
        for label, length, gap, m in runs
    )
    return f"""# Reproducing Shan, Ji & Gao (2013) with shoal

Scenario: `{scenario.source}` ({scenario.name}); lengths in {unit}. Two fish in column
formation, the paper's fuzzy controller with maximum-membership defuzzification, the paper's
planner (ants with pheromone on the map's nodes, then the Ant System: alpha = 2, beta = 2,
Q = 0.5, rho = 0.5, m = 12, NC_max = 50).

| quantity | paper | shoal |
|---|---|---|
{table}

Figures: `fig10_trajectory.png`, `fig11_mean_length.png`, `fig12_best_length.png`,
`fig13_speed_gear.png`, `fig14_direction_gear.png`, `formation.gif`.

## Beyond the paper

| run | tour length | gap to optimum | distance error RMS | bearing error RMS | collisions |
|---|---|---|---|---|---|
{beyond}

shoal's default planner finds the exact optimum's length ({dp["length"]:.2f} {unit}) in
{dp["seconds"]:.2f} s. Gear jumps of two or more (maximum-membership chatter) of the fuzzy
follower: {fz["gear_jumps"][1]}; of the l-psi follower: {lp["gear_jumps"][1]}.

## What differs from the paper, and why

* The paper gives no obstacles; these four are placed so that the legs must go around them.
* The paper's Fig. 10 is in dm, in a 2.5 m x 1.2 m tank whose second target is 1 dm from a
  wall; a full-size 0.4 m fish cannot reach it, so the fish is the PKU model at a quarter size
  (1 dm long, 0.75 dm/s top speed). The paper's 350 s mission time does not fit dm and cm/s
  speeds together; shoal's is what its fish take.
* Fig. 11-12 here are the ants' walks on the grid (summed along the tour, before line-of-sight
  smoothing), which is where the paper keeps its pheromone; the tour through four points has
  only three distinct orders, which the Ant System settles at once.
* The fuzzy controller's error signs follow the reading under which the loop converges (see
  `shoal.controllers.fuzzy`); the followers keep their slots from a virtual leader on the
  leader's trail, which bends the column along the path.

Run in {n["seconds"]:.1f} s.
"""
