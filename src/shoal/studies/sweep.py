"""Sweeps: the same mission over a grid of settings, seeds and maps, run on Dask.

A sweep is the product of its sources (scenario files or generator kinds), its seeds and its
grid (``{"formation.followers": [1, 2, 4], "controller.kind": ["fuzzy", "l-psi"]}``). Each
point of the product is resolved into a validated scenario first, so that a bad key or value
stops the sweep before any run, with the file's one-line error. Each run then writes its own
folder ``DIR/runs/<key>/``, where the key is a hash of the resolved scenario: a run whose
``result.json`` (or ``failure.json``) is there is not run again, so a sweep killed at any
moment and started again loses no run and runs none twice. A run that fails (an unreachable
target, an error) is a row with its one-line error, not a crashed sweep.

The runs go to a ``dask.distributed`` cluster: by default a ``LocalCluster`` with one worker
process per core, or an existing scheduler by its address. ``DIR/summary.parquet`` and
``DIR/summary.csv`` hold one row per run (its source, seed and grid values, status and
metrics); ``DIR/summary.png`` draws each metric against each swept parameter.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import os
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ..errors import ScenarioError, ShoalError
from ..io import write_json
from ..scenario import (
    Scenario,
    check_for_simulation,
    load_scenario,
    scenario_from_dict,
    scenario_to_dict,
)
from .generate import KINDS, check_request, generate

if TYPE_CHECKING:
    import pandas as pd

__all__ = [
    "MAX_RUNS",
    "MAX_WORKERS",
    "RunSpec",
    "check_workers",
    "expand_sweep",
    "parse_grid",
    "parse_seeds",
    "run_key",
    "run_one",
    "run_sweep",
    "summary_figure",
]

#: The most runs one sweep may hold (the product of sources, seeds and grid values).
MAX_RUNS = 100_000
#: The most worker processes a local cluster may start.
MAX_WORKERS = 256
#: The plan's numbers each row of the summary carries.
PLAN_COLUMNS = ("plan_length", "gap_percent", "planned_time")
#: The run's metrics each row carries (the worst follower's, for per-follower ones).
RUN_METRICS = (
    "mission_time",
    "collisions",
    "slot_error_rms",
    "slot_error_rms_open",
    "min_obstacle_clearance",
    "min_fish_separation",
    "distance_error_rms",
    "bearing_error_rms",
    "distance_error_max",
    "bearing_error_max",
    "settling_time",
    "guard_interventions",
)
SUMMARY_METRICS = PLAN_COLUMNS + RUN_METRICS


@dataclass(frozen=True)
class RunSpec:
    """One run of a sweep: where it came from and the resolved scenario it runs.

    Attributes
    ----------
    key : str
        The run's name: a hash of ``scenario`` (the folder under ``DIR/runs/``).
    source : str
        The scenario file or ``generate:KIND``.
    seed : int
    values : dict
        The grid's value for each swept dotted key.
    scenario : dict
        The resolved scenario, as plain data.
    """

    key: str
    source: str
    seed: int
    values: dict[str, Any]
    scenario: dict[str, Any]


def run_key(scenario: Mapping[str, Any]) -> str:
    """The first 16 hex digits of the SHA-256 of the resolved scenario's canonical JSON."""
    text = json.dumps(scenario, sort_keys=True, separators=(",", ":"), allow_nan=False)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def _split_top_level(text: str) -> list[str]:
    """Split at the commas that are not inside brackets, braces or quotes."""
    items, depth, quote, start = [], 0, "", 0
    for i, char in enumerate(text):
        if quote:
            quote = "" if char == quote else quote
        elif char in "\"'":
            quote = char
        elif char in "[{":
            depth += 1
        elif char in "]}":
            depth -= 1
        elif char == "," and depth == 0:
            items.append(text[start:i])
            start = i + 1
    return [*items, text[start:]]


def parse_grid(texts: Iterable[str]) -> dict[str, list[Any]]:
    """Every ``--grid KEY=V1,V2,...`` as ``{KEY: [v1, v2, ...]}``; each value read as TOML or
    else as text (``--grid mission.start=[1,1],[2,2]`` gives two points).

    Raises
    ------
    ScenarioError
        One line for a grid with no ``=``, no values, or a key given twice.
    """
    from ..overrides import parse_setting

    grid: dict[str, list[Any]] = {}
    for text in texts:
        key, equals, values = text.partition("=")
        key = key.strip()
        if not equals or not key or not values.strip():
            raise ScenarioError(f"--grid {text!r}: expected KEY=V1,V2,..., e.g. seed=1,2,3")
        if key in grid:
            raise ScenarioError(f"--grid {key}: given twice; put all its values in one --grid")
        items = [item.strip() for item in _split_top_level(values)]
        if any(not item for item in items):
            raise ScenarioError(f"--grid {text!r}: an empty value between commas")
        grid[key] = [parse_setting(f"{key}={item}", "--grid")[1] for item in items]
    return grid


def parse_seeds(text: str | None) -> list[int] | None:
    """``"0-9"`` (inclusive), ``"1,5,7"`` or a mix (``"0-3,10"``) as a list; None stays None.

    Raises
    ------
    ScenarioError
        One line for anything but non-negative integers and ranges, or more than
        :data:`MAX_RUNS` seeds.
    """
    if text is None:
        return None
    seeds: list[int] = []
    for part in text.split(","):
        low, dash, high = part.strip().partition("-")
        try:
            first, last = int(low), int(high if dash else low)
        except ValueError:
            raise ScenarioError(f"--seeds {text!r}: expected seeds like 0-9 or 1,5,7") from None
        if first < 0 or last < first:
            raise ScenarioError(
                f"--seeds {text!r}: {part.strip()!r} is not a range A-B, 0 <= A <= B"
            )
        if last - first + 1 + len(seeds) > MAX_RUNS:
            raise ScenarioError(f"--seeds {text!r}: at most {MAX_RUNS:,} seeds")
        seeds += range(first, last + 1)
    return seeds


def _base_scenario(source: str, seed: int | None, changes: Mapping[str, Any]) -> Scenario:
    """A source's scenario for one seed, with the sweep's fixed changes (``--set``)."""
    if Path(source).is_file():
        with_seed = {**changes, **({} if seed is None else {"seed": seed})}
        return load_scenario(source, with_seed)
    if source in KINDS:
        count = check_request(source, seed or 0, None)
        scenario = generate(source, seed or 0, count)
        return scenario.with_changes(changes) if changes else scenario
    kinds = ", ".join(KINDS)
    raise ScenarioError(f"sweep: {source}: neither a scenario file nor a generator kind ({kinds})")


def expand_sweep(
    sources: Sequence[str],
    grid: Mapping[str, Sequence[Any]],
    seeds: Sequence[int] | None = None,
    changes: Mapping[str, Any] | None = None,
) -> list[RunSpec]:
    """Every run of the sweep, each resolved and validated, before any is run.

    ``seeds`` set each scenario's ``seed`` (for a generator kind, it also draws the map); without
    them a file keeps its own seed and a kind is drawn with seed 0. Points of the product that
    resolve to the same scenario are one run.

    Raises
    ------
    ScenarioError
        The first invalid point, one line naming the source and the dotted key; or more than
        :data:`MAX_RUNS` runs.
    """
    if not sources:
        raise ScenarioError("sweep: no scenario file or generator kind to sweep")
    combos = list(itertools.product(*grid.values())) if grid else [()]
    seed_list: list[int | None] = list(seeds) if seeds else [None]
    count = len(sources) * len(seed_list) * len(combos)
    if count > MAX_RUNS:
        raise ScenarioError(f"sweep: {count:,} runs; at most {MAX_RUNS:,}")
    specs: dict[str, RunSpec] = {}
    for source in sources:
        for seed in seed_list:
            base = _base_scenario(source, seed, changes or {})
            for combo in combos:
                values = dict(zip(grid, combo, strict=True))
                scenario = base.with_changes(values) if values else base
                data = scenario_to_dict(scenario)
                key = run_key(data)
                label = source if Path(source).is_file() else f"generate:{source}"
                specs.setdefault(key, RunSpec(key, label, scenario.seed, values, data))
    return list(specs.values())


def check_workers(workers: int | None) -> None:
    """Refuse a number of local worker processes outside 1..:data:`MAX_WORKERS` (one line)."""
    if workers is not None and not 1 <= workers <= MAX_WORKERS:
        raise ShoalError(f"--workers must be 1..{MAX_WORKERS}, got {workers}")


def _finished(folder: Path) -> Path | None:
    """The file that marks the run in ``folder`` done (``result.json``, else
    ``failure.json``), or None."""
    for name in ("result.json", "failure.json"):
        if (folder / name).exists():
            return folder / name
    return None


def _one_line(error: BaseException) -> str:
    """An error as one line: a shoal error's own words, anything else with its type."""
    text = str(error).splitlines()[0] if str(error) else ""
    if isinstance(error, ShoalError):
        return text or type(error).__name__
    return f"{type(error).__name__}: {text}" if text else type(error).__name__


def _worst(values: list[Any]) -> float:
    finite = [float(v) for v in values if v is not None]
    return max(finite) if finite else math.nan


def _row(spec: RunSpec, status: str, reused: bool, seconds: float) -> dict[str, Any]:
    return {
        "run": spec.key,
        "source": spec.source,
        "seed": spec.seed,
        **spec.values,
        "status": status,
        "error": "",
        "reused": reused,
        "seconds": seconds,
    }


def _result_row(
    spec: RunSpec, result: Mapping[str, Any], reused: bool, seconds: float
) -> dict[str, Any]:
    metrics = result["simulation"]["metrics"]
    row = _row(spec, str(result["simulation"]["status"]), reused, seconds)
    row["plan_length"] = float(result["plan"]["length"])
    gap = result["plan"]["gap_percent"]
    row["gap_percent"] = math.nan if gap is None else float(gap)
    planned = result["plan"].get("planned_time")
    row["planned_time"] = math.nan if planned is None else float(planned)
    for name in RUN_METRICS:
        value = metrics.get(name)
        row[name] = (
            _worst(value)
            if isinstance(value, list)
            else (math.nan if value is None else float(value))
        )
    return row


def _failure_row(spec: RunSpec, failure: Mapping[str, Any], reused: bool) -> dict[str, Any]:
    row = _row(spec, "failed", reused, float(failure.get("seconds", math.nan)))
    row["error"] = str(failure["error"])
    return row


def run_one(spec: RunSpec, runs: str, figures: bool = False) -> dict[str, Any]:
    """Run one point of a sweep into ``runs/<key>/`` unless it is there already; its row.

    The run's files are written atomically and ``result.json`` last; a failure writes
    ``failure.json`` with its one-line error instead. Either marks the run as done.
    """
    from ..metrics import evaluate
    from ..planning import plan
    from ..results import Views, write_run
    from ..sim import simulate

    folder = Path(runs) / spec.key
    done = _finished(folder)
    if done is not None:
        data = json.loads(done.read_text(encoding="utf-8"))
        if done.name == "result.json":
            return _result_row(spec, data, True, math.nan)
        return _failure_row(spec, data, True)
    started = time.perf_counter()
    try:
        scenario = scenario_from_dict(spec.scenario, source=f"{spec.source} [{spec.key}]")
        tour = plan(check_for_simulation(scenario))
        result = simulate(scenario, tour)
        metrics = evaluate(result, scenario)
        write_run(folder, scenario, tour, result, metrics, Views(figures=figures))
    except Exception as error:  # a failed run is a row, not a crashed sweep
        failure = {"error": _one_line(error), "seconds": time.perf_counter() - started}
        write_json(folder / "failure.json", failure)
        return _failure_row(spec, failure, False)
    data = json.loads((folder / "result.json").read_text(encoding="utf-8"))
    return _result_row(spec, data, False, time.perf_counter() - started)


def _client(scheduler: str | None, workers: int | None) -> Any:
    try:
        from distributed import Client, LocalCluster
    except ImportError:
        raise ShoalError(
            "shoal sweep runs on Dask: install it with pip install 'shoal[studies]'"
        ) from None
    if scheduler is not None:
        try:
            return Client(scheduler, timeout="10s")  # type: ignore[no-untyped-call]
        except OSError as error:
            raise ShoalError(f"--scheduler {scheduler}: cannot connect: {error}") from None
    import logging

    cluster = LocalCluster(  # type: ignore[no-untyped-call]
        n_workers=workers or os.cpu_count() or 1,
        threads_per_worker=1,
        processes=True,
        dashboard_address=":0",  # any free port: two sweeps (or test workers) at once
        silence_logs=logging.ERROR,
    )
    return Client(cluster)  # type: ignore[no-untyped-call]


def run_sweep(
    specs: Sequence[RunSpec],
    out: str | os.PathLike[str],
    scheduler: str | None = None,
    workers: int | None = None,
    figures: bool = False,
    progress: Callable[[int, int], None] | None = None,
) -> pd.DataFrame:
    """Run every spec not yet done into ``out/runs/`` on Dask; write and return the summary.

    Parameters
    ----------
    specs : sequence of RunSpec
        From :func:`expand_sweep`.
    out : path
        The sweep's folder: ``runs/``, ``summary.parquet``, ``summary.csv``, ``summary.png``.
    scheduler : str, optional
        The address of a running Dask scheduler; default a ``LocalCluster``.
    workers : int, optional
        Worker processes of the local cluster (default one per core).
    figures : bool
        Also draw each run's figures (slower).
    progress : callable, optional
        Called as ``progress(done, total)`` as runs finish.
    """
    check_workers(workers)
    out = Path(out)
    runs = out / "runs"
    runs.mkdir(parents=True, exist_ok=True)
    rows: dict[str, dict[str, Any]] = {}
    todo = []
    for spec in specs:  # what is on disk already needs no cluster
        if _finished(runs / spec.key) is not None:
            rows[spec.key] = run_one(spec, str(runs))
        else:
            todo.append(spec)
    if progress:
        progress(len(rows), len(specs))
    if todo:
        rows.update(
            _run_on_dask(
                todo, str(runs), scheduler, workers, figures, progress, len(rows), len(specs)
            )
        )
    ordered = [rows[spec.key] for spec in specs]
    return write_summary(out, ordered, list({k for s in specs for k in s.values}))


def _run_on_dask(
    todo: list[RunSpec],
    runs: str,
    scheduler: str | None,
    workers: int | None,
    figures: bool,
    progress: Callable[[int, int], None] | None,
    done: int,
    total: int,
) -> dict[str, dict[str, Any]]:
    from distributed import as_completed

    rows: dict[str, dict[str, Any]] = {}
    with _client(scheduler, workers) as client:
        futures = {
            client.submit(
                run_one, spec, runs, figures, key=f"shoal-run-{spec.key}", pure=False
            ): spec
            for spec in todo
        }
        for future in as_completed(futures):  # type: ignore[no-untyped-call]
            spec = futures[future]
            try:
                rows[spec.key] = future.result()
            except Exception as error:  # the worker died under the run, more than Dask retries
                row = _row(spec, "failed", False, math.nan)
                row["error"] = _one_line(error)
                rows[spec.key] = row
            done += 1
            if progress:
                progress(done, total)
        if not scheduler:
            client.cluster.close()
    return rows


def write_summary(out: Path, rows: list[dict[str, Any]], swept: Sequence[str]) -> pd.DataFrame:
    """``out/summary.parquet``, ``out/summary.csv`` and ``out/summary.png`` from the rows (one
    per run), atomically; returns the table."""
    import pandas as pd

    from ..io import atomic_path
    from ..results import save_figure

    table = pd.DataFrame(rows)
    for name in SUMMARY_METRICS:
        if name not in table:
            table[name] = math.nan
    first = ["run", "source", "seed", *sorted(swept), "status", "error", "reused", "seconds"]
    table = table[first + [c for c in table.columns if c not in first]]
    with atomic_path(out / "summary.parquet") as temporary:
        table.to_parquet(temporary, index=False)
    with atomic_path(out / "summary.csv") as temporary:
        table.to_csv(temporary, index=False, lineterminator="\n")
    parameters = [name for name in ["source", "seed", *sorted(swept)] if table[name].nunique() > 1]
    save_figure(summary_figure(table, parameters), out / "summary.png")
    return table


#: The metrics the summary figure draws, with their axis labels.
FIGURE_METRICS = {
    "slot_error_rms": "slot error RMS,\nworst follower",
    "mission_time": "mission time (s)",
    "distance_error_rms": "distance error RMS,\nworst follower",
    "bearing_error_rms": "bearing error RMS,\nworst follower (deg)",
    "min_obstacle_clearance": "least clearance",
    "guard_interventions": "guard interventions",
}


def summary_figure(table: pd.DataFrame, parameters: Sequence[str]) -> Any:
    """Each metric (rows) against each swept parameter (columns): every run a dot, the mean
    per value a line; categories in the order they first appear. Failed runs are left out."""
    import matplotlib.pyplot as plt
    import numpy as np

    done = table[table["status"] != "failed"]
    columns = list(parameters) or ["run"]
    figure, axes = plt.subplots(
        len(FIGURE_METRICS),
        len(columns),
        figsize=(3.2 * len(columns) + 0.8, 2.0 * len(FIGURE_METRICS) + 0.6),
        squeeze=False,
        constrained_layout=True,
    )
    for j, parameter in enumerate(columns):
        values = list(dict.fromkeys(done[parameter].astype(str)))
        position = {value: k for k, value in enumerate(values)}
        x = done[parameter].astype(str).map(position).to_numpy(dtype=float)
        for i, (metric, label) in enumerate(FIGURE_METRICS.items()):
            ax = axes[i, j]
            y = done[metric].to_numpy(dtype=float)
            ax.plot(x, y, "o", alpha=0.5, markersize=4)
            means = [
                np.nanmean(y[x == k]) if np.isfinite(y[x == k]).any() else np.nan
                for k in range(len(values))
            ]
            ax.plot(range(len(values)), means, "-", color="black", linewidth=1)
            ax.set_xticks(range(len(values)), values, rotation=30 if len(values) > 4 else 0)
            if j == 0:
                ax.set_ylabel(label)
            if i == len(FIGURE_METRICS) - 1:
                ax.set_xlabel(parameter)
    failed = int((table["status"] == "failed").sum())
    figure.suptitle(
        f"sweep: {len(table)} runs" + (f" ({failed} failed, not drawn)" if failed else "")
    )
    return figure
