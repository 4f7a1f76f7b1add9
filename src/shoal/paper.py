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
import multiprocessing
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .errors import ShoalError
from .io import write_json, write_text
from .metrics import Metrics, evaluate
from .planning import Plan, plan, settled_iteration
from .replay import write_replay
from .results import load_run, result_dict, save_animation, save_figure, write_trajectory
from .scenario import FormationSettings, PlannerSettings, Scenario, scenario_from_dict
from .sim import SimulationResult, simulate
from .sim.ahead import compile_ahead, usable_cores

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
    """The paper's Fig. 11-12: per iteration, the mean closed-tour length of the order colony's
    ants and the best tour so far (eq. 1 moves an ant "from target point i to target point j"),
    lengths along the legs the plan uses."""
    return tour.tour.mean_history, tour.tour.best_history


@dataclass(frozen=True)
class _Run:
    scenario: Scenario
    plan: Plan
    result: SimulationResult
    metrics: Metrics


def _simulate(scenario: Scenario, tour: Plan, progress: Any = None) -> _Run:
    result = simulate(scenario, tour, progress=progress)
    return _Run(scenario, tour, result, evaluate(result, scenario))


def _start_in_background(job: Callable[[], None]) -> Callable[[], None]:
    """Start ``job`` (it writes files and returns nothing) in a forked process where that puts
    a second core to work (fork available, two cores or more, this process running one
    thread), else run it now; returns what waits for it. A job that failed in the other
    process is run again here when waited for, so that its error is raised here."""
    if (
        "fork" not in multiprocessing.get_all_start_methods()
        or usable_cores() < 2
        or threading.active_count() > 1
    ):
        job()
        return lambda: None
    process = multiprocessing.get_context("fork").Process(target=job, daemon=True)
    process.start()

    def wait() -> None:
        process.join()
        if process.exitcode != 0:
            job()

    return wait


def _history_figure(
    values: FloatArray, paper: tuple[float, float], ylabel: str, title: str, unit: str
) -> Any:
    import matplotlib.pyplot as plt

    figure, ax = plt.subplots(figsize=(6.0, 3.8), layout="constrained")
    iterations = np.arange(1, len(values) + 1)
    ax.plot(iterations, values, marker=".", color="#1f77b4", label="shoal")
    ax.axhline(paper[1], color="#d62728", linestyle=":", label=f"paper, end ({paper[1]:g} {unit})")
    if paper[0] != paper[1]:
        ax.plot([1], [paper[0]], "o", color="#d62728", label=f"paper, start ({paper[0]:g} {unit})")
    ax.set_xlabel("iteration")
    ax.set_ylabel(f"{ylabel} ({unit})")
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return figure


def _walks_figure(mean: FloatArray, best: FloatArray, unit: str) -> Any:
    import matplotlib.pyplot as plt

    figure, ax = plt.subplots(figsize=(6.0, 3.8), layout="constrained")
    iterations = np.arange(1, len(mean) + 1)
    ax.plot(iterations, mean, marker=".", color="#ff7f0e", label="mean walk, summed over the legs")
    ax.plot(iterations, best, marker=".", color="#1f77b4", label="best walks so far, summed")
    ax.set_xlabel("iteration")
    ax.set_ylabel(f"length on the grid ({unit})")
    ax.set_title("Supplement: the leg colonies' walks on the grid (before smoothing)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return figure


#: A bearing error beyond this is the follower on the wrong side of its reference.
WRONG_SIDE = np.radians(90.0)


def bearing_episodes(result: SimulationResult, tour: Plan, scenario: Scenario) -> dict[str, Any]:
    """Where the follower's bearing error comes from: its largest value and when, the
    follower's distance from its reference and from its slot then, and each stretch of time
    with |psi - psi_d| > 90 degrees (the follower on the wrong side of its reference), with the
    mission point the leader reached last before it."""
    from .controllers import relative_state
    from .metrics import formation_errors, slot_errors

    _, bearing = formation_errors(result)
    e = bearing[:, 0]
    slot = slot_errors(result)[:, 0]
    k = int(np.argmax(np.abs(e)))
    distance, _, _ = relative_state(
        result.poses[:, 1], result.reference_poses[:, 0], result.fish.control_offset
    )
    wrong = np.abs(e) > WRONG_SIDE
    edges = np.flatnonzero(np.diff(np.r_[0, wrong.astype(int), 0]))
    points = [int(i) for i in tour.order[1:]]

    def last_reached(t0: float) -> tuple[float, int]:
        passed = [
            (float(t), j) for t, j in zip(result.target_times, points, strict=False) if t <= t0
        ]
        return passed[-1] if passed else (0.0, 0)

    episodes = []
    for start, stop in zip(edges[::2], edges[1::2], strict=True):
        t0, t1 = float(result.times[start]), float(result.times[stop - 1])
        last_time, last_point = last_reached(t0)
        episodes.append(
            {"start": t0, "end": t1, "after_point": last_point, "after_time": last_time}
        )
    dt = float(result.times[1] - result.times[0])
    max_after_time, max_after_point = last_reached(float(result.times[k]))
    return {
        "max_deg": float(np.degrees(e[k])),
        "max_time": float(result.times[k]),
        "max_after_time": max_after_time,
        "max_after_point": max_after_point,
        "distance": float(distance[k]),
        "desired_distance": float(result.desired_distance[k, 0]),
        "slot_error": float(slot[k]),
        "slot_error_rms": float(np.sqrt(np.mean(slot**2))),
        "slot_error_max": float(slot.max()),
        "wrong_side_seconds": float(wrong.sum() * dt),
        "rms_deg": float(np.degrees(np.sqrt(np.mean(e**2)))),
        "rms_deg_outside": float(np.degrees(np.sqrt(np.mean(e[~wrong] ** 2)))),
        "episodes": episodes,
        "fish_length": float(result.fish.length),
        "unit": scenario.world.unit,
    }


def _errors_figure(result: SimulationResult, scenario: Scenario, tour: Plan) -> Any:
    """The follower's slot, distance and bearing errors over time (:func:`plot_errors`), with
    the times the leader reached each mission point and, shaded, the stretches where the
    follower was on the wrong side of its reference."""
    from .metrics import formation_errors
    from .plotting import plot_errors

    figure = plot_errors(result, scenario.world.unit)
    axes = figure.axes
    wrong = np.abs(formation_errors(result)[1][:, 0]) > WRONG_SIDE
    for ax in axes:
        ax.fill_between(
            result.times, 0, 1, where=wrong, transform=ax.get_xaxis_transform(),
            color="#d62728", alpha=0.12, linewidth=0,
        )  # fmt: skip
        for t, point in zip(result.target_times, tour.order[1:], strict=False):
            if np.isfinite(t):
                ax.axvline(t, color="black", linewidth=0.6, linestyle=":")
                if ax is axes[0]:
                    name = "start" if point == 0 else f"target {point}"
                    ax.annotate(
                        name,
                        (t, 1.0),
                        xycoords=("data", "axes fraction"),
                        xytext=(2, -10),
                        textcoords="offset points",
                        fontsize=7,
                    )
    axes[0].set_title(
        "The follower's errors (shaded: bearing error beyond 90 deg, the wrong side of its "
        "reference)",
        fontsize=9,
    )
    return figure


def _explain_bearing(b: dict[str, Any]) -> str:
    """The report's paragraph on the bearing error's maximum."""
    if not b["episodes"]:
        return _explain_bearing_near(b)
    unit = b["unit"]
    around = next(
        (e for e in b["episodes"] if e["start"] <= b["max_time"] <= e["end"] + 1e-9), None
    )
    where = (
        f"here round target {around['after_point']}"
        if around and around["after_time"] > 0 and around["after_point"] > 0
        else "here as the school sets off"
    )
    stretches = "; ".join(
        f"{e['start']:.1f}-{e['end']:.1f} s, "
        + (
            f"{e['start'] - e['after_time']:.1f} s after the leader reached "
            + ("the start" if e["after_point"] == 0 else f"target {e['after_point']}")
            if e["after_time"] > 0
            else "while the school lines up"
        )
        for e in b["episodes"]
    )
    return (
        f"The follower's largest bearing error, {b['max_deg']:.0f} deg at t = "
        f"{b['max_time']:.1f} s, is the follower on the wrong side of its reference: where the "
        f"leader turns back on its way ({where}), the reference's heading reverses, "
        f"and the follower, which was behind it, is for a while ahead of it; its bearing from "
        f"the reference's heading is then near 180 deg from the slot's (at a hairpin the "
        f"follower takes the chord, so it reaches the way back before its reference does; "
        f"the error grows as the school nears the turn and wraps through 180 deg there). "
        f"At that moment it is "
        f"{b['distance']:.2f} {unit} from its reference (the slot asks "
        f"{b['desired_distance']:.2f}) and {b['slot_error']:.2f} {unit} "
        f"({b['slot_error'] / b['fish_length']:.1f} body lengths) from its slot. The bearing "
        f"error exceeds 90 deg for {b['wrong_side_seconds']:.1f} s in all ({stretches}); "
        f"outside those stretches its RMS is {b['rms_deg_outside']:.1f} deg instead of "
        f"{b['rms_deg']:.1f}. The slot error, which does not blow up when the follower is near "
        f"its reference, is {b['slot_error_rms']:.2f} {unit} RMS and {b['slot_error_max']:.2f} "
        f"{unit} at most (`follower_errors.png`)."
    )


def _explain_bearing_near(b: dict[str, Any]) -> str:
    """The paragraph on the bearing error's maximum where the follower never gets on the
    wrong side of its reference."""
    unit = b["unit"]
    since = (
        f"{b['max_time'] - b['max_after_time']:.1f} s after the leader reached "
        + ("the start" if b["max_after_point"] == 0 else f"target {b['max_after_point']}")
        if b["max_after_time"] > 0
        else "as the school sets off"
    )
    nearer = "nearer to" if b["distance"] < b["desired_distance"] else "further from"
    return (
        f"The follower's largest bearing error, {b['max_deg']:.0f} deg at t = "
        f"{b['max_time']:.1f} s ({since}), comes with the follower {b['distance']:.2f} {unit} "
        f"from its reference, {nearer} it than the slot asks ({b['desired_distance']:.2f}), "
        f"and {b['slot_error']:.2f} {unit} ({b['slot_error'] / b['fish_length']:.1f} body "
        f"lengths) from its slot. It is never on the wrong side of its reference (the bearing "
        f"error stays within 90 deg; RMS {b['rms_deg']:.1f} deg). The slot error is "
        f"{b['slot_error_rms']:.2f} {unit} RMS and {b['slot_error_max']:.2f} {unit} at most "
        f"(`follower_errors.png`)."
    )


def _settled_mean(n: dict[str, Any]) -> int:
    """The iteration from which the ants' mean tour stays at its last value."""
    mean = np.asarray(n["history"]["mean"])
    moving = np.flatnonzero(np.abs(mean - mean[-1]) > 1e-9)
    return int(moving[-1]) + 2 if moving.size else 1


def _fmt(value: float | None, digits: int = 3) -> str:
    return "n/a" if value is None else f"{value:.{digits}g}"


def run_paper(out: Path, frames: int = 80, progress: Any = None) -> dict[str, Any]:
    """Run the paper's experiment and the comparisons beyond it; write everything into ``out``.

    Returns the numbers of the report.
    """
    from .plotting import animate, plot_gears, plot_trajectories
    from .plotting.animation import check_frames

    check_frames(frames, error=ShoalError)  # the animation is drawn last: checked before the work
    started = time.perf_counter()
    out.mkdir(parents=True, exist_ok=True)
    scenario = paper_scenario()
    unit = scenario.world.unit
    say = progress or (lambda message: None)

    ahead = compile_ahead(scenario)
    say("planning with the paper's ant colonies, and with shoal's default planner")
    paper_plan = plan(scenario)
    default = dataclasses.replace(
        scenario, planner=PlannerSettings(clearance=scenario.planner.clearance)
    )
    default_plan = plan(default)  # (here: while the kernels compile, after an install)
    mean, best = tour_history(paper_plan)
    walks = paper_plan.walk_history()
    assert walks is not None  # the paper's legs are grid-aco
    walk_mean, walk_best = walks
    say("drawing the colonies' figures")  # (also while the kernels compile)
    save_figure(
        _history_figure(
            mean,
            (PAPER_VALUES["mean_first"], PAPER_VALUES["mean_last"]),
            "mean tour length",
            "Fig. 11: mean tour of the Ant System's 12 ants",
            unit,
        ),
        out / "fig11_mean_length.png",
    )
    save_figure(
        _history_figure(
            best,
            (PAPER_VALUES["best_length"], PAPER_VALUES["best_length"]),
            "best tour length",
            "Fig. 12: best tour so far (Ant System)",
            unit,
        ),
        out / "fig12_best_length.png",
    )
    save_figure(_walks_figure(walk_mean, walk_best, unit), out / "supplement_grid_walks.png")
    ahead.finish()
    say("simulating two fish in column formation (fuzzy control)")
    paper_run = _simulate(scenario, paper_plan)

    say(f"animating ({frames} frames) and writing figures")
    animated = _start_in_background(
        lambda: save_animation(
            animate(scenario, paper_plan, paper_run.result, frames=frames), out / "formation.gif"
        )
    )
    save_figure(
        plot_trajectories(
            scenario,
            paper_plan,
            paper_run.result,
            title="Fig. 10: shortest path of the two-fish formation",
        ),
        out / "fig10_trajectory.png",
    )
    save_figure(_errors_figure(paper_run.result, scenario, paper_plan), out / "follower_errors.png")
    for number, which in [(13, "speed"), (14, "direction")]:
        figure = plot_gears(paper_run.result, fish=1, which=which)
        figure.axes[0].set_title(f"Fig. {number}: {which} gear of the follower")
        save_figure(figure, out / f"fig{number}_{which}_gear.png")
    write_trajectory(out, paper_run.result, unit)
    write_json(
        out / "result.json", result_dict(scenario, paper_plan, paper_run.result, paper_run.metrics)
    )
    write_replay(load_run(out), out / "replay.html")

    say("beyond the paper: shoal's default planner, the l-psi controller, five fish")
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

    animated()  # (the animation is written before the report and its time)
    numbers = {
        "paper": PAPER_VALUES,
        "paper_planner": {
            "length": paper_plan.length,
            "tour_mean_first": float(mean[0]),
            "tour_mean_last": float(mean[-1]),
            "tour_best": float(best[-1]),
            "tour_best_iteration": int(paper_plan.tour.best_iteration),
            "grid_best_iteration": settled_iteration(walk_best),
            "grid_best_first": float(walk_best[0]),
            "grid_best_last": float(walk_best[-1]),
            "grid_mean_first": float(walk_mean[0]),
            "grid_mean_last": float(walk_mean[-1]),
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
        "walk_history": {"mean": walk_mean.tolist(), "best": walk_best.tolist()},
        "bearing_episodes": bearing_episodes(paper_run.result, paper_plan, scenario),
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
            "the plan's tour length",
            f"about {p['best_length']:g} {unit}",
            f"{pp['length']:.2f} {unit} (grid legs, smoothed)",
        ),
        (
            "best tour of the Ant System over the targets (Fig. 12)",
            f"about {p['best_length']:g} {unit}, within {p['best_iteration']} iterations",
            f"{pp['tour_best']:.2f} {unit}, found at iteration {pp['tour_best_iteration']}",
        ),
        (
            "mean tour length of its ants, first -> last iteration (Fig. 11)",
            f"{p['mean_first']:g} -> {p['mean_last']:g} {unit}",
            f"{pp['tour_mean_first']:.1f} -> {pp['tour_mean_last']:.1f} {unit}",
        ),
        (
            "leg colonies' walks on the grid, mean first -> last (supplement)",
            "not given",
            f"{pp['grid_mean_first']:.1f} -> {pp['grid_mean_last']:.1f} {unit}; best walks "
            f"settled at iteration {pp['grid_best_iteration']}",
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
        (
            "follower slot error, RMS / max",
            "not given",
            f"{n['bearing_episodes']['slot_error_rms']:.3g} / "
            f"{n['bearing_episodes']['slot_error_max']:.3g} {unit}",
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
`fig13_speed_gear.png`, `fig14_direction_gear.png`, `formation.gif`; beside them
`supplement_grid_walks.png`, `follower_errors.png` and `replay.html` (open it in a browser).

Fig. 11-12 are the Ant System that orders the targets (eq. 1: an ant moves "from target point i
to target point j"), with the paper's 12 ants and 50 iterations, its tours measured along the
legs the plan uses (the grid colonies' legs, smoothed). With three targets there are only three
different closed tours; the ants meet the best at once and their mean settles on it within
{_settled_mean(n)} iterations. The paper's curves start about 20% above their end; shoal's
start {100 * (pp["tour_mean_first"] / pp["tour_mean_last"] - 1):.0f}% above. The grid colonies
that find each leg, where the paper keeps its pheromone on the map's nodes, are a different
colony: their walks (`supplement_grid_walks.png`) are several times the tour and settle later.

## The follower's errors

{_explain_bearing(n["bearing_episodes"])}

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
* The tour through four points has only three distinct orders, which the Ant System settles
  at once; the paper's slower descent (49 -> 41 over about 20 iterations) suggests more
  variety among its ants than three tours allow, or lengths measured on rougher legs.
* The fuzzy controller's error signs follow the reading under which the loop converges (see
  `shoal.controllers.fuzzy`); the followers keep their slots from a virtual leader on the
  leader's trail, which bends the column along the path.

Run in {n["seconds"]:.1f} s.
"""
