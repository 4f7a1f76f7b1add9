"""Bad input, drawn at random: is every value refused in one line, or run without harm?

Run by hand::

    python benchmarks/bench_bad_input.py [--cases 400] [--first-seed 0] [--steps 200]
        [--timeout 120] [--spoils 1] [--scale]

Each case (its own seed) takes one of the examples, or a scenario of ``shoal generate``, and
spoils one thing in its data (up to ``--spoils`` things), as a user's file or ``--set`` could:
a key of any table of the schema, whether the scenario sets it or not, given a value of the
wrong kind or at an edge (0, -1, 1e-300, 1e-9, 1e6, 1e9, +-1e300, NaN, infinity, 2**63, true,
"", a list, a table, a list of NaN), a key taken out, or a key the schema does not know. The
scenario is then read; a scenario that is accepted is planned and stepped ``--steps`` steps.
With ``--scale``, each change multiplies one number the scenario gives (a coordinate, a
radius, a gain, a gear...) by 10^U(-3, 3) instead: values a user could mean, far from the
usual, most of them accepted and run.

A case ends well when it is refused with a :class:`~shoal.ShoalError` whose message is one
line naming a key (``refused``), or when it plans and steps with finite poses and no warning
(``ran``). Anything else is printed: another exception (``crash``), a refusal of more than one
line or naming no key (``vague``), a run past ``--timeout`` seconds (``hang``), a state that
is not finite (``not finite``), a case that warned on the way (``warned``, whether refused or
run: numpy's or shapely's overflow, a value let in whose limit is missing or checked late).
"""

from __future__ import annotations

import argparse
import collections
import dataclasses
import math
import signal
import time
import typing
import warnings
from pathlib import Path
from typing import Any

import numpy as np

from shoal import Scenario, ShoalError, Simulation, plan
from shoal.scenario import read_scenario_data, scenario_from_dict, scenario_to_dict
from shoal.studies.generate import generate

EXAMPLES = sorted((Path(__file__).parent.parent / "examples").glob("*.toml"))
KINDS = ["open-water", "narrow-gap", "u-bay", "circle-field", "polygons", "spur", "comb"]
EDGES: list[Any] = [
    0,
    -1,
    1e-300,
    1e300,
    -1e300,
    1e-9,
    1e6,
    1e9,
    math.nan,
    math.inf,
    -math.inf,
    2**63,
    True,
    "",
    "x",
    [],
    [1.0],
    [math.nan, math.nan],
    [[1.0, 2.0]],
    {},
    {"a": 1},
]


class _Timeout(Exception):
    pass


def _alarm(*_: Any) -> None:
    raise _Timeout


def schema_keys() -> list[str]:
    """Every dotted key of the scenario schema's tables (from the config dataclasses)."""
    keys: list[str] = []

    def walk(cls: type, prefix: str) -> None:
        hints = typing.get_type_hints(cls)
        for field in dataclasses.fields(cls):
            if field.name == "source":
                continue
            inner = hints[field.name]
            nested = [t for t in typing.get_args(inner) or (inner,) if dataclasses.is_dataclass(t)]
            if nested and nested[0].__name__ not in ("Circle", "Polygon", "Slot"):
                walk(nested[0], f"{prefix}{field.name}.")
            else:
                keys.append(f"{prefix}{field.name}")

    walk(Scenario, "")
    return keys


def base_data(seed: int, rng: np.random.Generator) -> tuple[str, dict[str, Any]]:
    """An example's data, or a generated scenario's, by ``seed``."""
    if seed % 2 == 0:
        path = EXAMPLES[int(rng.integers(len(EXAMPLES)))]
        return path.name, read_scenario_data(path)
    kind = KINDS[int(rng.integers(len(KINDS)))]
    return kind, scenario_to_dict(generate(kind, seed=seed, targets=int(rng.integers(2, 5))))


def spoil(data: dict[str, Any], keys: list[str], rng: np.random.Generator) -> str:
    """One thing in ``data`` spoilt in place; what was done."""
    how = rng.random()
    key = keys[int(rng.integers(len(keys)))]
    *tables, name = key.split(".")
    table = data
    for part in tables:
        table = table.setdefault(part, {}) if isinstance(table.get(part, {}), dict) else {}
    if how < 0.1:
        if name in table:
            del table[name]
            return f"{key} taken out"
        table[name + "_typo"] = 1
        return f"{key}_typo added"
    value = EDGES[int(rng.integers(len(EDGES)))]
    old = table.get(name)
    if isinstance(old, list) and old and all(isinstance(item, dict) for item in old):
        index = int(rng.integers(len(old)))  # an obstacle or a slot: one of its fields
        item = dict(old[index])
        field = sorted(item)[int(rng.integers(len(item)))]
        item[field] = value
        table[name] = [*old[:index], item, *old[index + 1 :]]
        return f"{key}[{index}].{field} = {value!r}"
    if isinstance(old, list) and old and rng.random() < 0.5:  # spoil one element of a list
        index = int(rng.integers(len(old)))
        old = list(old)
        old[index] = value
        table[name] = old
        return f"{key}[{index}] = {value!r}"
    table[name] = value
    return f"{key} = {value!r}"


def _numbers(data: Any, path: tuple[Any, ...] = ()) -> list[tuple[Any, ...]]:
    """The paths (keys and list indices) of every number in ``data``."""
    if isinstance(data, dict):
        return [p for key, value in data.items() for p in _numbers(value, (*path, key))]
    if isinstance(data, list):
        return [p for k, value in enumerate(data) for p in _numbers(value, (*path, k))]
    is_number = isinstance(data, int | float) and not isinstance(data, bool)
    return [path] if is_number else []


def scale(data: dict[str, Any], rng: np.random.Generator) -> str:
    """One number of ``data`` (one the scenario gives) scaled by 10^U(-3, 3) in place, an
    integer rounded: a value a user could mean, far from the usual; what was done."""
    paths = _numbers(data)
    path = paths[int(rng.integers(len(paths)))]
    holder = data
    for part in path[:-1]:
        holder = holder[part]
    old = holder[path[-1]]
    new = old * 10.0 ** rng.uniform(-3.0, 3.0)
    holder[path[-1]] = round(new) if isinstance(old, int) else float(new)
    where = ".".join(str(part) for part in path)
    return f"{where} = {holder[path[-1]]!r} (was {old!r})"


def run_case(
    seed: int, keys: list[str], steps: int, timeout: int, most: int, scaled: bool
) -> dict[str, Any]:
    """Case ``seed`` (1..``most`` things spoilt, or scaled): what became of it."""
    rng = np.random.default_rng(seed)
    base, data = base_data(seed, rng)
    change = (lambda: scale(data, rng)) if scaled else (lambda: spoil(data, keys, rng))
    what = "; ".join(change() for _ in range(int(rng.integers(1, most + 1))))
    row: dict[str, Any] = {"seed": seed, "base": base, "spoilt": what}
    signal.signal(signal.SIGALRM, _alarm)
    signal.alarm(timeout)
    started = time.perf_counter()
    caught = warnings.catch_warnings(record=True)
    heard = caught.__enter__()
    warnings.simplefilter("always")
    try:
        scenario = scenario_from_dict(data, source=f"case {seed}")
        simulation = Simulation(scenario, plan(scenario))
        for _ in range(steps):
            state = simulation.step()
            if state.status != "running":
                break
        finite = bool(np.all(np.isfinite(simulation.state.poses)))
        row["outcome"] = "ran" if finite else "not finite"
    except ShoalError as error:
        message = str(error)
        named = ": " in message and "\n" not in message
        row["outcome"] = "refused" if named else "vague"
        row["message"] = message
    except _Timeout:
        row["outcome"] = "hang"
    except Exception as error:  # what the benchmark looks for
        row["outcome"] = "crash"
        row["message"] = f"{type(error).__name__}: {error}"
    finally:
        signal.alarm(0)
        caught.__exit__(None, None, None)
    if heard and row["outcome"] in ("ran", "refused"):  # an overflow on the way: a limit
        row["outcome"] = "warned"  # is missing (or checked too late)
        row["message"] = f"{heard[0].category.__name__}: {heard[0].message}" + (
            f" (then: {row['message']})" if "message" in row else ""
        )
    row["seconds"] = time.perf_counter() - started
    return row


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", type=int, default=400)
    parser.add_argument("--first-seed", type=int, default=0)
    parser.add_argument("--steps", type=int, default=200)
    parser.add_argument("--timeout", type=int, default=120)
    parser.add_argument("--spoils", type=int, default=1, help="at most this many a case")
    parser.add_argument("--scale", action="store_true", help="scale numbers instead")
    args = parser.parse_args()
    keys = schema_keys()
    rows = [
        run_case(seed, keys, args.steps, args.timeout, args.spoils, args.scale)
        for seed in range(args.first_seed, args.first_seed + args.cases)
    ]
    counts = collections.Counter(row["outcome"] for row in rows)
    slowest = max(rows, key=lambda row: row["seconds"])
    print(
        f"{len(rows)} cases over {len(keys)} keys: "
        + ", ".join(
            f"{counts[name]} {name}"
            for name in ("refused", "ran", "warned", "vague", "crash", "hang", "not finite")
        )
    )
    print(f"slowest: case {slowest['seed']}, {slowest['seconds']:.1f} s ({slowest['spoilt']})")
    for row in rows:
        if row["outcome"] not in ("refused", "ran"):
            print(
                f"{row['outcome']}: case {row['seed']} ({row['base']}; {row['spoilt']}):"
                f" {row.get('message', '')}"
            )


if __name__ == "__main__":
    main()
