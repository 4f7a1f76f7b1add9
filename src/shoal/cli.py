"""The ``shoal`` command line: ``validate``, ``plan``, ``run`` and ``paper``.

Errors meant for the user print one line on stderr and set the exit code: 2 for bad input,
1 for a mission that cannot be done, 0 for success.
"""

from __future__ import annotations

import argparse
import gc
import math
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import NoReturn

from .coldstart import COLD_START, cold_start_lock, run_interpreted, start_filling
from .compiling import notify_compiling
from .errors import ShoalError
from .io import prepare_output, write_json
from .metrics import Metrics
from .overrides import parse_settings
from .planning import Plan, cruise_speed, plan, settled_iteration
from .plotting.animation import MAX_FRAMES, check_frames
from .results import FIGURE_FORMATS, MAX_DPI, MIN_DPI, Views
from .scenario import Scenario, check_for_simulation, fish_model, leader_clearance, load_scenario
from .version import __version__

__all__ = ["main", "run"]


def _plural(count: int, word: str) -> str:
    return f"{count} {word}{'' if count == 1 else 's'}"


def describe_scenario(scenario: Scenario) -> str:
    """A one-paragraph summary of a scenario: bounds, obstacles, points, planner."""
    world, mission, planner = scenario.world, scenario.mission, scenario.planner
    unit = world.unit
    xmin, ymin, xmax, ymax = world.bounds
    circles = sum(1 for o in world.obstacles if hasattr(o, "radius"))
    polygons = len(world.obstacles) - circles
    obstacles = _plural(len(world.obstacles), "obstacle")
    if world.obstacles:
        obstacles += f" ({_plural(circles, 'circle')}, {_plural(polygons, 'polygon')})"
    sx, sy = mission.start
    tour = "a closed tour back to the start" if mission.return_to_start else "an open path"
    return (
        f"{scenario.name or 'scenario'} ({scenario.source}): a {xmax - xmin:g} x {ymax - ymin:g} "
        f"{unit} world from ({xmin:g}, {ymin:g}) to ({xmax:g}, {ymax:g}) with {obstacles}; "
        f"start ({sx:g}, {sy:g}) and {_plural(len(mission.targets), 'target')}, {tour}; "
        f"planner: {planner.legs} legs, {planner.order} order, clearance "
        f"{leader_clearance(scenario):g} {unit}; {scenario.formation.followers + 1} fish in "
        f"{scenario.formation.shape} formation, {scenario.controller.kind} controller; "
        f"{_describe_water(scenario)}; seed {scenario.seed}."
    )


def _describe_water(scenario: Scenario) -> str:
    """Still water, or the current and what the legs cost."""
    current = scenario.current
    costs = "legs priced in time" if scenario.planner.cost == "time" else "legs priced in length"
    if current.kind == "none":
        return f"still water, {costs}"
    tide = (
        f" with a tide of {current.tide_amplitude:g} every {current.tide_period:g} s"
        if current.tide_amplitude
        else ""
    )
    return f"a {current.kind} current{tide}, {costs}"


def _load(args: argparse.Namespace) -> Scenario:
    """The scenario file named on the command line, with its ``--set`` changes."""
    return load_scenario(args.scenario, parse_settings(args.set))


def _add_figure_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--format",
        choices=FIGURE_FORMATS,
        default="png",
        help="the figures' file format (default png)",
    )
    parser.add_argument(
        "--dpi",
        type=int,
        default=130,
        help=f"the figures' resolution, {MIN_DPI}..{MAX_DPI} dots per inch (default 130)",
    )


def _add_scenario_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("scenario", type=Path, metavar="SCENARIO", help="a scenario TOML file")
    parser.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="change one setting of the scenario before it is validated, by its dotted key "
        "(repeatable): --set formation.followers=5 --set controller.kind=l-psi; VALUE is "
        "read as TOML (5, 0.3, true, [1, 2]) or else as text",
    )


def _validate(args: argparse.Namespace) -> int:
    scenario = _load(args)
    print(describe_scenario(scenario))
    return 0


def describe_plan(scenario: Scenario, tour: Plan) -> str:
    """A few lines on a plan: order, length, gap to the exact optimum, clearance, time."""
    unit = scenario.world.unit
    order = " -> ".join(str(int(i)) for i in tour.order)
    lines = [
        f"order: {order}   (0 = start, 1..{len(scenario.mission.targets)} = targets in file order)",
        f"length: {tour.length:.4g} {unit}   ({tour.leg_method} legs, {tour.order_method} order"
        + (", legs priced in time)" if tour.cost == "time" else ")"),
    ]
    speed = cruise_speed(scenario)
    water = (
        "still water" if scenario.current.kind == "none" else f"a {scenario.current.kind} current"
    )
    if math.isfinite(tour.planned_time):
        lines.append(
            f"planned time: {tour.planned_time:.4g} s at cruise speed {speed:g} {unit}/s through "
            f"the water, in {water}"
        )
    else:
        lines.append(
            f"planned time: none: somewhere on this path {water} is faster than the leader's "
            f"cruise speed {speed:g} {unit}/s (planner.cost = 'time' plans around it)"
        )
    if tour.optimum is not None and tour.gap_percent is not None and tour.cost == "time":
        lines.append(
            f"exact optimum: {tour.optimum:.4g} s (Held-Karp on these legs' times)   gap "
            f"{tour.gap_percent:.2f}%"
        )
    elif tour.optimum is not None and tour.gap_percent is not None:
        lines.append(f"exact optimum: {tour.optimum:.4g} {unit}   gap {tour.gap_percent:.2f}%")
    elif tour.lower_bound is not None:
        units = "s" if tour.cost == "time" else unit
        lines.append(
            f"exact optimum: not computed (more than 12 mission points); lower bound "
            f"{tour.lower_bound:.6g} {units} ({tour.bound_name}): the tour is at most "
            f"{tour.bound_gap_percent or 0.0:.2f}% above the optimum on these legs"
        )
    else:
        lines.append("exact optimum: not computed (more than 12 mission points)")
    if tour.tour.best_iteration:
        lines.append(
            f"order colony ({tour.order_method}, over the targets): best tour found at iteration "
            f"{tour.tour.best_iteration} of {len(tour.tour.best_history)}"
        )
    walks = tour.walk_history()
    if walks is not None:
        lines.append(
            f"leg colonies ({tour.leg_method}, on the grid): best walks along the tour settled at "
            f"iteration {settled_iteration(walks[1])} of {len(walks[1])}"
        )
    lines.append(
        f"min clearance: {tour.min_clearance:.4g} {unit} (kept at least "
        f"{leader_clearance(scenario):g})"
    )
    lines.append(f"time: {sum(tour.seconds.values()):.3f} s")
    return "\n".join(lines)


def short_time_limit(scenario: Scenario, tour: Plan) -> str | None:
    """A warning where ``[simulation] max_time``, given, is shorter than the plan's time at
    cruise speed (the run would end in a timeout before the mission's end); else None."""
    limit = scenario.simulation.max_time
    if limit is None or not math.isfinite(tour.planned_time) or limit >= tour.planned_time:
        return None
    return (
        f"simulation.max_time = {limit:g} s is shorter than the planned time "
        f"{tour.planned_time:.4g} s: the run will time out before the mission ends (leave "
        "max_time out to have it set from the plan)"
    )


def _views(args: argparse.Namespace, animate: bool = False) -> Views:
    """The pictures asked for on the command line, checked before any work."""
    if not MIN_DPI <= args.dpi <= MAX_DPI:
        raise ShoalError(f"--dpi must be {MIN_DPI}..{MAX_DPI}, got {args.dpi}")
    frames = getattr(args, "frames", None)
    if frames is not None:
        check_frames(frames, "--frames", ShoalError)
    return Views(format=args.format, dpi=args.dpi, animate=animate, frames=frames)


def _plan(args: argparse.Namespace) -> int:
    from .plotting import plot_plan
    from .results import save_figure

    scenario = _load(args)
    views = _views(args)
    picture = f"plan.{views.format}"
    prepare_output(args.out, ("plan.json", picture))
    tour = plan(scenario)
    target = args.out / "plan.json"
    write_json(target, tour.to_dict())
    save_figure(plot_plan(scenario, tour), args.out / picture, dpi=views.dpi)
    print(describe_plan(scenario, tour))
    print(f"wrote {target}, {args.out / picture}")
    return 0


class _Progress:
    """A one-line progress bar on a terminal's stderr; silent when stderr is not a terminal."""

    def __init__(self, label: str) -> None:
        self.label = label
        self.active = sys.stderr.isatty()

    def __call__(self, fraction: float) -> None:
        if self.active:
            filled = int(30 * min(max(fraction, 0.0), 1.0))
            bar = "#" * filled + "-" * (30 - filled)
            print(f"\r{self.label} [{bar}] {100 * fraction:5.1f}%", end="", file=sys.stderr)
            if fraction >= 1.0:
                print(file=sys.stderr)


def describe_run(scenario: Scenario, metrics: Metrics, tour: Plan | None = None) -> str:
    """A few lines on a run: status, time (against the plan's), formation errors,
    clearances, collisions."""
    unit = scenario.world.unit
    lines = [
        f"simulation: {metrics.status} in {metrics.mission_time:.1f} s, "
        f"{scenario.formation.followers + 1} fish ({scenario.formation.shape}, "
        f"{scenario.controller.kind} controller), {metrics.collisions} collisions",
    ]
    if tour is not None and math.isfinite(tour.planned_time) and tour.planned_time > 0:
        over = 100 * (metrics.mission_time / tour.planned_time - 1)
        lines.append(
            f"mission time: simulated {metrics.mission_time:.1f} s, planned time "
            f"{tour.planned_time:.1f} s ({over:+.1f}%)"
        )
    if metrics.slot_error_rms:
        length = fish_model(scenario).length
        open_water = [v for v in metrics.slot_error_rms_open if v is not None]
        in_open = (
            f", {max(open_water) / length:.2f} L with its slot in open water" if open_water else ""
        )
        lines.append(
            f"slot error (RMS, worst follower): {max(metrics.slot_error_rms) / length:.2f} L "
            f"overall{in_open} (L = body length, {length:g} {unit})"
        )
    if metrics.distance_error_rms:
        lines.append(
            f"formation error (RMS, worst follower): distance "
            f"{max(metrics.distance_error_rms):.3g} {unit}, bearing "
            f"{max(metrics.bearing_error_rms):.3g} deg"
        )
    lines.append(
        f"least clearance to obstacles and walls: {metrics.min_obstacle_clearance:.3g} {unit}"
    )
    if metrics.min_fish_separation is not None:
        lines.append(
            f"least distance between fish (centres): {metrics.min_fish_separation:.3g} {unit}"
        )
    return "\n".join(lines)


def _run(args: argparse.Namespace) -> int:
    from .metrics import evaluate
    from .results import run_files, write_run
    from .sim import simulate
    from .sim.ahead import compile_ahead

    scenario = check_for_simulation(_load(args))
    views = _views(args, animate=args.animate)
    out = args.out if args.out is not None else _fresh_folder("shoal-run")
    prepare_output(out, run_files(views))
    ahead = compile_ahead(scenario)
    tour = plan(scenario)
    print(describe_plan(scenario, tour))
    short = short_time_limit(scenario, tour)
    if short:
        print(f"shoal: {short}", file=sys.stderr)
    ahead.finish()
    result = simulate(scenario, tour, progress=_Progress("simulating"))
    metrics = evaluate(result, scenario)
    written = write_run(out, scenario, tour, result, metrics, views)
    print(describe_run(scenario, metrics, tour))
    print("wrote " + ", ".join(str(p) for p in written))
    if result.status != "completed":
        ending = result.ending(scenario.world.unit)
        why = f": {ending}" if ending else ""
        print(f"shoal: the mission ended with status {result.status!r}{why}", file=sys.stderr)
        return 1
    return 0


def _generate(args: argparse.Namespace) -> int:
    from .io import write_text
    from .scenario import scenario_toml
    from .studies.generate import check_request, file_data, generate

    count = check_request(args.kind, args.seed, args.targets)
    if args.out.is_dir():
        raise ShoalError(f"{args.out}: cannot write the scenario there: it is a folder")
    prepare_output(args.out.parent)
    scenario = generate(args.kind, args.seed, count)
    header = (
        f"# generated by shoal {__version__}: shoal generate {args.kind} --seed {args.seed} "
        f"--targets {count}\n"
    )
    write_text(args.out, header + scenario_toml(file_data(scenario)))
    print(describe_scenario(load_scenario(args.out)))
    print(f"wrote {args.out}")
    return 0


def _sweep(args: argparse.Namespace) -> int:
    from .studies.sweep import check_workers, expand_sweep, parse_grid, parse_seeds, run_sweep

    check_workers(args.workers)
    specs = expand_sweep(
        args.sources, parse_grid(args.grid), parse_seeds(args.seeds), parse_settings(args.set)
    )
    prepare_output(args.out, ("summary.parquet", "summary.csv", "summary.png"))
    if (args.out / "runs").exists() and not (args.out / "runs").is_dir():
        raise ShoalError(f"{args.out / 'runs'}: cannot write runs there: it is not a folder")
    bar = _Progress("sweeping")
    started = time.perf_counter()
    table = run_sweep(
        specs,
        args.out,
        scheduler=args.scheduler,
        workers=args.workers,
        figures=args.figures,
        progress=lambda done, total: bar(done / total if total else 1.0),
    )
    reused = int(table["reused"].sum())
    counts = ", ".join(f"{n} {status}" for status, n in table["status"].value_counts().items())
    print(
        f"sweep: {len(table)} runs ({reused} done before, {len(table) - reused} run now) in "
        f"{time.perf_counter() - started:.1f} s: {counts}"
    )
    print(f"wrote {args.out}/summary.parquet, summary.csv, summary.png and runs/")
    failed = table[table["status"] == "failed"]
    if len(failed):
        print(f"shoal: {len(failed)} runs failed; their errors are in summary.csv", file=sys.stderr)
    return 0


def _view(args: argparse.Namespace) -> int:
    from .replay import write_replay
    from .results import load_run

    target = args.out if args.out is not None else args.run / "replay.html"
    if target.is_dir():
        raise ShoalError(f"{target}: cannot write the replay there: it is a folder")
    run = load_run(args.run)
    prepare_output(target.parent)
    write_replay(run, target)
    size = target.stat().st_size / 1e6
    print(f"wrote {target} ({size:.1f} MB): open it in a browser; it needs no network")
    return 0


def _fresh_folder(stem: str) -> Path:
    for k in range(1, 10_000):
        candidate = Path(f"{stem}-{k}")
        if not candidate.exists():
            return candidate
    raise ShoalError(f"no free folder name {stem}-N in the current folder")


def _paper(args: argparse.Namespace) -> int:
    from .paper import run_paper

    check_frames(args.frames, "--frames", ShoalError)  # (the animation is drawn last)
    lock = cold_start_lock()  # (SHOAL_COLD_START checked before the folder is made)
    out = args.out if args.out is not None else _fresh_folder("shoal-paper")
    prepare_output(
        out,
        (
            "report.md",
            "result.json",
            "formation.gif",
            "trajectory.csv",
            "trajectory.parquet",
            "replay.html",
        ),
    )
    if lock is not None:
        return _paper_interpreted(out, args.frames, lock)
    talk = (
        (lambda message: print(f"  {message} ...", file=sys.stderr))
        if sys.stderr.isatty()
        else None
    )
    numbers = run_paper(out, frames=args.frames, progress=talk)
    print((out / "report.md").read_text(encoding="utf-8").split("## Beyond")[0].strip())
    print(
        f"\nwrote {out}/ (report.md, figures, formation.gif, replay.html, result.json, "
        f"trajectory) in {numbers['seconds']:.1f} s"
    )
    return 0 if numbers["fuzzy"]["status"] == "completed" else 1


def _paper_interpreted(out: Path, frames: int, lock: Path) -> int:
    """The first `shoal paper` on an empty cache: the command run again with its kernels as
    Python while a process compiles them for later runs under ``lock``
    (:mod:`shoal.coldstart`)."""
    filler = start_filling(lock)
    print(
        "shoal: numba's cache is empty: this run's kernels run as Python (the same results), "
        "while they compile in the background for later runs (once; "
        f"{COLD_START}=compile to wait for them instead)",
        file=sys.stderr,
        flush=True,
    )
    return run_interpreted(["paper", "--out", str(out), "--frames", str(frames)], filler)


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the ``shoal`` command."""
    parser = argparse.ArgumentParser(
        prog="shoal",
        description=(
            "Plan and simulate missions of robotic fish that swim in formation: an ant colony "
            "finds the shortest collision-free tour through the targets, and followers keep "
            "formation behind the leader."
        ),
    )
    parser.add_argument("--version", action="version", version=f"shoal {__version__}")
    commands = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)

    validate = commands.add_parser(
        "validate",
        help="check a scenario file and summarise it",
        description="Read a scenario file, report the first problem in it or summarise it.",
    )
    _add_scenario_arguments(validate)
    validate.set_defaults(handler=_validate)

    plan = commands.add_parser(
        "plan",
        help="plan the leader's shortest collision-free tour",
        description=(
            "Plan the shortest collision-free tour from the start through every target (and "
            "back), print a summary and write DIR/plan.json."
        ),
    )
    _add_scenario_arguments(plan)
    plan.add_argument(
        "--out",
        type=Path,
        metavar="DIR",
        default=Path("."),
        help="folder for plan.json (default: the current folder)",
    )
    _add_figure_arguments(plan)
    plan.set_defaults(handler=_plan)

    run = commands.add_parser(
        "run",
        help="plan, then simulate the school swimming the mission",
        description="Plan the tour, simulate the formation swimming it, write results and figures.",
    )
    _add_scenario_arguments(run)
    run.add_argument(
        "--out",
        type=Path,
        metavar="DIR",
        default=None,
        help="folder for result.json, trajectory.csv and figures (default: a fresh folder "
        "named shoal-run-N, so that no earlier run is overwritten)",
    )
    _add_figure_arguments(run)
    run.add_argument(
        "--animate",
        action="store_true",
        help="also write formation.gif (and formation.mp4 when ffmpeg or imageio-ffmpeg is "
        "installed): the school swimming the mission",
    )
    run.add_argument(
        "--frames",
        type=int,
        default=None,
        help=f"frames of the animation, 2..{MAX_FRAMES} (default: every step up to 150)",
    )
    run.set_defaults(handler=_run)

    from .studies.generate import KINDS

    generate = commands.add_parser(
        "generate",
        help="write a fresh random scenario of one kind",
        description=(
            "Draw a 20 m x 20 m scenario of one kind (every one valid and reachable) and write "
            "it as a scenario file. Kinds: open-water, narrow-gap (a wall with one gap), u-bay "
            "(a concave bay), circle-field (30 rocks), polygons (10), spur (targets out and "
            "back along one line from a bay), comb (a dead-end bay per target)."
        ),
    )
    generate.add_argument("kind", choices=list(KINDS), metavar="KIND", help=", ".join(KINDS))
    generate.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    generate.add_argument(
        "--targets", type=int, default=None, help="how many targets (default: the kind's)"
    )
    generate.add_argument(
        "--out", type=Path, required=True, metavar="FILE.toml", help="the file to write"
    )
    generate.set_defaults(handler=_generate)

    view = commands.add_parser(
        "view",
        help="write replay.html: a run to watch in a browser",
        description=(
            "Write one self-contained HTML file (script, style and data inside; it works "
            "offline) that replays the run in RUN_DIR: the fish moving with play, pause, speed "
            "and a time slider, trails, each follower's formation errors, gears on hover."
        ),
    )
    view.add_argument("run", type=Path, metavar="RUN_DIR", help="a folder shoal run wrote")
    view.add_argument(
        "--out",
        type=Path,
        default=None,
        metavar="FILE.html",
        help="where to write the page (default: RUN_DIR/replay.html)",
    )
    view.set_defaults(handler=_view)

    sweep = commands.add_parser(
        "sweep",
        help="run a study: many runs over settings, seeds and maps, on Dask",
        description=(
            "Run the product of the sources (scenario files or generator kinds), the seeds and "
            "the --grid values, each run in its own folder DIR/runs/<hash of its scenario>/ "
            "(a run already there is not run again: a killed sweep started again loses no run "
            "and repeats none), on a local Dask cluster or an existing one; write "
            "DIR/summary.parquet, .csv and .png, one row per run."
        ),
    )
    sweep.add_argument(
        "sources",
        nargs="+",
        metavar="SOURCE",
        help="scenario files, or generator kinds (" + ", ".join(KINDS) + ")",
    )
    sweep.add_argument(
        "--grid",
        action="append",
        default=[],
        metavar="KEY=V1,V2,...",
        help="a dotted key and its values to sweep (repeatable; the runs are the product)",
    )
    sweep.add_argument(
        "--seeds",
        default=None,
        metavar="SEEDS",
        help="the scenario seeds, e.g. 0-9 or 1,4,7 (for a generator kind they also draw the "
        "map; default: a file's own seed, a kind's seed 0)",
    )
    sweep.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="a setting changed in every run (repeatable)",
    )
    sweep.add_argument("--out", type=Path, required=True, metavar="DIR", help="the sweep's folder")
    sweep.add_argument(
        "--workers", type=int, default=None, help="worker processes (default: one per core)"
    )
    sweep.add_argument(
        "--scheduler",
        default=None,
        metavar="ADDRESS",
        help="run on an existing Dask cluster, e.g. tcp://10.0.0.5:8786",
    )
    sweep.add_argument("--figures", action="store_true", help="also draw every run's figures")
    sweep.set_defaults(handler=_sweep)

    paper = commands.add_parser(
        "paper",
        help="reproduce the 2013 paper's experiment",
        description="Run the paper's two-fish mission and write its figures and a report.",
    )
    paper.add_argument(
        "--out",
        type=Path,
        metavar="DIR",
        default=None,
        help="output folder (default: a fresh folder named shoal-paper-N)",
    )
    paper.add_argument(
        "--frames", type=int, default=80, help="frames of formation.gif (default 80)"
    )
    paper.set_defaults(handler=_paper)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit code."""
    args = build_parser().parse_args(argv)
    notify_compiling()
    handler: Callable[[argparse.Namespace], int] = args.handler
    try:
        return handler(args)
    except ShoalError as error:
        print(f"shoal: error: {error}", file=sys.stderr)
        return error.exit_code
    except OSError as error:  # a file shoal reads or writes, not caught closer to it
        where = f"{error.filename}: " if error.filename else ""
        print(f"shoal: error: {where}{error.strerror or error}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("shoal: interrupted", file=sys.stderr)
        return 130


def run() -> NoReturn:
    """The ``shoal`` program: :func:`main`, then the process's end without a last sweep of the
    garbage collector over all that the command left (``gc.freeze``; the sweep took 0.3-0.4 s
    after `shoal paper`, measured, and every file is closed by then)."""
    code = main()
    gc.freeze()
    sys.exit(code)
