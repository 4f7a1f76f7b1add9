"""Random draws of everything a user can set at once: do the runs end well, and touch nothing?

Run by hand::

    python benchmarks/bench_random_draws.py [--draws 300] [--first-seed 2000] [--still]
        [--timeout 600] [--schools 0 1 2 3 5 8 13 21 30] [--digest FILE]

Each draw (its own seed) takes one of the generator's seven kinds (``shoal generate``: open
water, a wall with a narrow gap, a U bay, 30 circles, 10 polygons, a spur, a comb) with 1-6
targets, and draws the rest of what ``bench_unseen.py`` keeps fixed: a school of 0, 1, 2, 3,
5, 8, 13, 21 or 30 followers (or of ``--schools``); the shape (column, line, wedge, diamond);
the controller (fuzzy, l-psi); the safety layer's steering (barrier, reactive); three times in
ten a spacing of 0.3-3 m; and, unless ``--still``, in one draw of four a uniform current of
up to 0.06 m/s in a random direction and in another a vortex anywhere on the map (circulation
-1..1 m^2/s, core 0.5-4 m). A draw the generator or the scenario's checks refuse (a kind's
target count) is counted as refused, with its one-line message.

Prints per current (none, uniform, vortex) the runs, those that completed without touching
anything, the contacts, the stalls, the timeouts, the runs that raised anything but a
:class:`~shoal.ShoalError`, the runs with a value that is not finite, and the slowest run; then
one line per draw that did not complete cleanly, with what it drew. ``--digest FILE`` also
writes one line per run with a SHA-256 of its whole record (as ``bench_collisions.py``'s), to
show that a change of the engine changed no run, currents included.
"""

from __future__ import annotations

import argparse
import collections
import signal
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from bench_collisions import record_digest
from shoal import Scenario, ShoalError, evaluate, plan, simulate
from shoal.studies.generate import generate

KINDS = ["open-water", "narrow-gap", "u-bay", "circle-field", "polygons", "spur", "comb"]
SHAPES = ["column", "line", "wedge", "diamond"]
SCHOOLS = [0, 1, 2, 3, 5, 8, 13, 21, 30]


class _Timeout(Exception):
    pass


def _alarm(*_: Any) -> None:
    raise _Timeout


def draw(seed: int, still: bool, schools: list[int]) -> tuple[str, int, dict[str, Any]]:
    """The kind, the target count and the dotted-key changes of draw ``seed``."""
    rng = np.random.default_rng(seed)
    kind = KINDS[seed % len(KINDS)]
    changes: dict[str, Any] = {
        "formation.followers": int(rng.choice(schools)),
        "formation.shape": str(rng.choice(SHAPES)),
        "controller.kind": str(rng.choice(["fuzzy", "l-psi"])),
        "simulation.steering": str(rng.choice(["barrier", "reactive"])),
    }
    current = int(rng.integers(0, 4))  # drawn with --still too: the same draws, in still water
    current = 0 if still else current
    if current == 1:
        angle, speed = rng.uniform(0.0, 2.0 * np.pi), rng.uniform(0.0, 0.06)
        changes["current.kind"] = "uniform"
        changes["current.velocity"] = [float(speed * np.cos(angle)), float(speed * np.sin(angle))]
    elif current == 2:
        changes["current.kind"] = "vortex"
        changes["current.center"] = [float(rng.uniform(0, 20)), float(rng.uniform(0, 20))]
        changes["current.circulation"] = float(rng.uniform(-1.0, 1.0))
        changes["current.core_radius"] = float(rng.uniform(0.5, 4.0))
    if rng.random() < 0.3:
        changes["formation.spacing"] = float(rng.uniform(0.3, 3.0))
    return kind, int(rng.integers(1, 7)), changes


def run_draw(seed: int, still: bool, timeout: int, schools: list[int]) -> dict[str, Any]:
    """Draw ``seed``, planned and simulated: what became of it."""
    kind, targets, changes = draw(seed, still, schools)
    row: dict[str, Any] = {"seed": seed, "kind": kind, "targets": targets, "changes": changes}
    row["current"] = changes.get("current.kind", "none")
    started = time.perf_counter()
    try:
        scenario = generate(kind, seed=seed, targets=targets).with_changes(changes)
    except ShoalError as error:
        return row | {"status": "refused", "why": str(error)}
    return row | outcome(lambda: scenario, timeout) | {"seconds": time.perf_counter() - started}


def outcome(
    scenario: Callable[[], Scenario], timeout: int, refused: str = "error"
) -> dict[str, Any]:
    """What became of the run of ``scenario()`` (made, planned, simulated and evaluated within
    ``timeout`` s of wall clock; needs ``signal.SIGALRM`` set to :func:`_alarm`): its status,
    contacts, whether its numbers are finite and its record's digest; ``refused`` (with its
    message) for a :class:`~shoal.ShoalError`, ``"crash"`` for anything else raised."""
    signal.alarm(timeout)
    try:
        made = scenario()
        result = simulate(made, plan(made))
        metrics = evaluate(result, made)
        numbers = [v for v in vars(metrics).values() if isinstance(v, float)]
        finite = bool(np.all(np.isfinite(result.poses))) and all(
            np.isfinite(v) or np.isnan(v) for v in numbers
        )
        return {
            "status": result.status,
            "contacts": len(result.collisions),
            "finite": finite,
            "digest": record_digest(result),
        }
    except _Timeout:
        return {"status": "timeout (wall clock)"}
    except ShoalError as error:
        return {"status": refused, "why": str(error)}
    except Exception as error:  # what the benchmark is looking for: anything that is no ShoalError
        return {"status": "crash", "why": f"{type(error).__name__}: {error}"}
    finally:
        signal.alarm(0)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--draws", type=int, default=300)
    parser.add_argument("--first-seed", type=int, default=2000)
    parser.add_argument("--still", action="store_true", help="no currents")
    parser.add_argument("--timeout", type=int, default=600, help="s of wall clock for one run")
    parser.add_argument(
        "--schools", type=int, nargs="+", default=SCHOOLS, help="followers to draw from"
    )
    parser.add_argument("--digest", type=Path, help="write a SHA-256 of every run's record here")
    args = parser.parse_args()
    signal.signal(signal.SIGALRM, _alarm)
    rows = [
        run_draw(s, args.still, args.timeout, args.schools)
        for s in range(args.first_seed, args.first_seed + args.draws)
    ]
    if args.digest is not None:
        lines = [f"{r['seed']} {r['digest']}" for r in rows if "digest" in r]
        args.digest.write_text("\n".join(lines) + "\n")
    print(
        "| current | runs | clean | touched | stalled | timeouts | crashes | not finite | slowest |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    for current in ["none", "uniform", "vortex"]:
        ran = [r for r in rows if r["current"] == current and r["status"] != "refused"]
        if not ran:
            continue
        count = collections.Counter(r["status"] for r in ran)
        clean = sum(r["status"] == "completed" and r.get("contacts") == 0 for r in ran)
        touched = sum(r.get("contacts", 0) > 0 for r in ran)
        print(
            f"| {current} | {len(ran)} | {clean} | {touched} | {count['stalled']} | "
            f"{count['timeout (wall clock)'] + count['timeout']} | {count['crash']} | "
            f"{sum(not r.get('finite', True) for r in ran)} | "
            f"{max(r['seconds'] for r in ran):.1f} s |"
        )
    refused = [r for r in rows if r["status"] == "refused"]
    print(
        f"\n{len(refused)} draws refused (the kind's target count), e.g. {refused[0]['why']!r}"
        if refused
        else ""
    )
    for r in rows:
        bad = r["status"] not in ("completed", "refused") or not r.get("finite", True)
        if bad or r.get("contacts", 0):
            what = [r["status"]]
            if r.get("contacts"):
                what.append(f"{r['contacts']} contacts")
            if "why" in r:
                what.append(r["why"])
            print(
                f"- draw {r['seed']} ({r['kind']}, {r['targets']} targets): "
                f"{', '.join(what)}; {r['changes']}"
            )


if __name__ == "__main__":
    main()
