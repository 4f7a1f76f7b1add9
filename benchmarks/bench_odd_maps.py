"""Maps that ``shoal generate`` never makes, drawn at random: do the runs end well, touch nothing?

Run by hand::

    python benchmarks/bench_odd_maps.py [--draws 60] [--first-seed 0] [--timeout 600]
        [--schools 0 1 2 5 9 16 30]

Each draw (its own seed) takes one of eight kinds of map, written as a scenario file's text and
loaded as a user's would be (:func:`shoal.load_scenario`):

- ``maze``: a grid of cells 2.5-4 m wide with thin walls (polygons 0.1-0.3 m thick) and one
  gap in most of them;
- ``channel``: a long narrow water (60-150 m by 5-9 m) with rocks on both banks;
- ``gravel``: 60-150 small rocks (radius 0.05-0.25 m);
- ``stars``: 4-10 spiky concave polygons (5-9 points, inner radius a third of the outer);
- ``hugging``: rocks with each target placed just beyond the planner's clearance of one;
- ``tiny``: a water 3-6 m across with one rock;
- ``overlapping``: 6-14 rotated rectangles, drawn to overlap one another and the walls;
- ``far``: a water 400-1000 m across, a few large rocks, targets far apart.

The rest is drawn as ``bench_random_draws.py`` does: the school (``--schools`` followers), the
shape, the controller, the safety layer's steering; one draw in four a uniform current up to
0.05 m/s; one in five a continuously driven fish. A draw whose scenario or plan is refused
with a one-line :class:`~shoal.ShoalError` (a target no fish can reach, say) is counted as
refused and its message shown; anything else that is raised counts as a crash.

Prints per kind the runs, those that completed without touching anything, the contacts, the
stalls, the timeouts, the crashes and values that are not finite; then one line per draw that
did not end cleanly.
"""

from __future__ import annotations

import argparse
import collections
import math
import signal
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from bench_random_draws import _alarm, outcome
from shoal import load_scenario

KINDS = ["maze", "channel", "gravel", "stars", "hugging", "tiny", "overlapping", "far"]
SHAPES = ["column", "line", "wedge", "diamond"]
SCHOOLS = [0, 1, 2, 5, 9, 16, 30]


def _polygon(points: Any) -> str:
    inner = ", ".join(f"[{x:.3f}, {y:.3f}]" for x, y in points)
    return f'{{ shape = "polygon", vertices = [{inner}] }}'


def _circle(x: float, y: float, r: float) -> str:
    return f'{{ shape = "circle", center = [{x:.3f}, {y:.3f}], radius = {r:.3f} }}'


def _box(cx: float, cy: float, w: float, h: float, angle: float = 0.0) -> list[tuple[float, float]]:
    c, s = math.cos(angle), math.sin(angle)
    corners = [(-w / 2, -h / 2), (w / 2, -h / 2), (w / 2, h / 2), (-w / 2, h / 2)]
    return [(cx + c * x - s * y, cy + s * x + c * y) for x, y in corners]


def _free_points(
    rng: np.random.Generator,
    bounds: tuple[float, ...],
    rocks: list[tuple[float, float, float]],
    count: int,
    margin: float,
) -> list[tuple[float, float]]:
    """``count`` points inside ``bounds`` at least ``margin`` from the walls and the rocks."""
    points: list[tuple[float, float]] = []
    for _ in range(2000):
        if len(points) == count:
            break
        x = rng.uniform(bounds[0] + margin, bounds[2] - margin)
        y = rng.uniform(bounds[1] + margin, bounds[3] - margin)
        if all(math.hypot(x - cx, y - cy) > r + margin for cx, cy, r in rocks):
            points.append((x, y))
    return points


def _maze(rng: np.random.Generator) -> Any:
    """A grid of cells 2.5-4 m wide, thin walls with one gap in most of them."""
    obstacles: list[str] = []
    cell, cells = rng.uniform(2.5, 4.0), int(rng.integers(3, 6))
    size = cell * cells
    bounds = (0.0, 0.0, size, size)
    thick = rng.uniform(0.1, 0.3)
    for a in range(1, cells):
        for b in range(cells):
            if rng.random() < 0.75:  # a wall with a gap in it, else open
                gap = rng.uniform(0.3, 0.7) * cell
                low, high = b * cell, (b + 1) * cell
                mid = rng.uniform(low + gap / 2, high - gap / 2)
                for y0, y1 in ((low, mid - gap / 2), (mid + gap / 2, high)):
                    if y1 - y0 > 0.05:
                        horizontal = rng.random() < 0.5
                        box = (
                            _box((y0 + y1) / 2, a * cell, y1 - y0, thick)
                            if horizontal
                            else _box(a * cell, (y0 + y1) / 2, thick, y1 - y0)
                        )
                        obstacles.append(_polygon(box))
    start = (0.5 * cell, 0.5 * cell)
    targets = [
        ((int(rng.integers(0, cells)) + 0.5) * cell, (int(rng.integers(0, cells)) + 0.5) * cell)
        for _ in range(int(rng.integers(1, 5)))
    ]
    return bounds, obstacles, start, targets


def _channel(rng: np.random.Generator) -> Any:
    """A water 60-150 m long and 5-9 m wide, rocks on both banks."""
    length, width = rng.uniform(60, 150), rng.uniform(5, 9)
    bounds = (0.0, 0.0, length, width)
    rocks = []
    for _ in range(int(rng.integers(5, 20))):
        r = rng.uniform(0.3, 1.0)
        x = rng.uniform(5, length - 5)
        y = r * 0.5 if rng.random() < 0.5 else width - r * 0.5
        rocks.append((x, y, r))
    obstacles = [_circle(*rock) for rock in rocks]
    start = (2.0, width / 2)
    targets = _free_points(rng, bounds, rocks, int(rng.integers(1, 5)), 1.0)
    return bounds, obstacles, start, targets


def _gravel(rng: np.random.Generator) -> Any:
    """60-150 small rocks."""
    size = rng.uniform(15, 30)
    bounds = (0.0, 0.0, size, size)
    rocks = [
        (rng.uniform(0, size), rng.uniform(0, size), rng.uniform(0.05, 0.25))
        for _ in range(int(rng.integers(60, 150)))
    ]
    rocks = [r for r in rocks if math.hypot(r[0] - 1.5, r[1] - 1.5) > r[2] + 1.0]
    obstacles = [_circle(*rock) for rock in rocks]
    targets = _free_points(rng, bounds, rocks, int(rng.integers(1, 6)), 0.6)
    return bounds, obstacles, (1.5, 1.5), targets


def _stars(rng: np.random.Generator) -> Any:
    """4-10 spiky concave polygons."""
    obstacles: list[str] = []
    size = rng.uniform(20, 35)
    bounds = (0.0, 0.0, size, size)
    rocks = []
    for _ in range(int(rng.integers(4, 11))):
        cx, cy, outer = rng.uniform(4, size - 2), rng.uniform(4, size - 2), rng.uniform(1, 3)
        points, spin = int(rng.integers(5, 10)), rng.uniform(0, math.pi)
        star = [
            (
                cx + (outer if k % 2 == 0 else outer / 3) * math.cos(spin + math.pi * k / points),
                cy + (outer if k % 2 == 0 else outer / 3) * math.sin(spin + math.pi * k / points),
            )
            for k in range(2 * points)
        ]
        obstacles.append(_polygon(star))
        rocks.append((cx, cy, outer))
    targets = _free_points(rng, bounds, rocks, int(rng.integers(1, 6)), 0.8)
    return bounds, obstacles, (1.5, 1.5), targets


def _hugging(rng: np.random.Generator) -> Any:
    """Rocks, each with a target just beyond the planner's clearance of it."""
    size = rng.uniform(15, 25)
    bounds = (0.0, 0.0, size, size)
    rocks = _free_points(rng, bounds, [(2, 2, 2.5)], int(rng.integers(2, 6)), 2.5)
    rocks_r = [(x, y, rng.uniform(0.5, 1.5)) for x, y in rocks]
    obstacles = [_circle(*rock) for rock in rocks_r]
    targets = []
    for x, y, r in rocks_r:  # just beyond the planner's clearance (0.4, set below)
        a = rng.uniform(0, 2 * math.pi)
        d = r + 0.4 + rng.uniform(0.01, 0.1)
        targets.append((x + d * math.cos(a), y + d * math.sin(a)))
    return bounds, obstacles, (1.5, 1.5), targets


def _tiny(rng: np.random.Generator) -> Any:
    """A water 3-6 m across with one rock."""
    size = rng.uniform(3, 6)
    bounds = (0.0, 0.0, size, size)
    rock = (size / 2, size / 2, rng.uniform(0.1, 0.4))
    targets = _free_points(rng, bounds, [rock], int(rng.integers(1, 4)), 0.5)
    return bounds, [_circle(*rock)], (0.5, 0.5), targets


def _overlapping(rng: np.random.Generator) -> Any:
    """6-14 rotated boxes overlapping one another and the walls."""
    obstacles: list[str] = []
    size = rng.uniform(20, 30)
    bounds = (0.0, 0.0, size, size)
    rocks = []
    for _ in range(int(rng.integers(6, 15))):
        cx, cy = rng.uniform(0, size), rng.uniform(0, size)
        w, h, a = rng.uniform(0.5, 5), rng.uniform(0.3, 2), rng.uniform(0, math.pi)
        if math.hypot(cx - 1.5, cy - 1.5) < 3 + max(w, h):
            continue
        obstacles.append(_polygon(_box(cx, cy, w, h, a)))
        rocks.append((cx, cy, 0.5 * math.hypot(w, h)))
    targets = _free_points(rng, bounds, rocks, int(rng.integers(1, 6)), 0.6)
    return bounds, obstacles, (1.5, 1.5), targets


def _far(rng: np.random.Generator) -> Any:
    """A water 400-1000 m across, a few large rocks, targets far apart."""
    size = rng.uniform(400, 1000)
    bounds = (0.0, 0.0, size, size)
    rocks = [
        (rng.uniform(0.2, 0.8) * size, rng.uniform(0.2, 0.8) * size, rng.uniform(5, 40))
        for _ in range(int(rng.integers(1, 5)))
    ]
    obstacles = [_circle(*rock) for rock in rocks]
    targets = _free_points(rng, bounds, rocks, int(rng.integers(1, 4)), 5.0)
    return bounds, obstacles, (10.0, 10.0), targets


#: Each kind's map: (bounds, obstacles as scenario text, start, targets)
MAPS = {
    "maze": _maze,
    "channel": _channel,
    "gravel": _gravel,
    "stars": _stars,
    "hugging": _hugging,
    "tiny": _tiny,
    "overlapping": _overlapping,
    "far": _far,
}


def scenario_text(seed: int, schools: list[int]) -> tuple[str, str]:
    """The kind and the scenario file of draw ``seed``."""
    rng = np.random.default_rng(seed)
    kind = KINDS[seed % len(KINDS)]
    bounds, obstacles, start, targets = MAPS[kind](rng)
    followers = int(rng.choice(schools))
    shape = str(rng.choice(SHAPES))
    controller = str(rng.choice(["fuzzy", "l-psi"]))
    steering = str(rng.choice(["barrier", "reactive"]))
    lines = [
        f'name = "odd-{kind}-{seed}"',
        "[world]",
        f"bounds = [{', '.join(f'{b:.3f}' for b in bounds)}]",
        "obstacles = [",
        *[f"  {o}," for o in obstacles],
        "]",
        "[mission]",
        f"start = [{start[0]:.3f}, {start[1]:.3f}]",
        "targets = [" + ", ".join(f"[{x:.3f}, {y:.3f}]" for x, y in targets) + "]",
        "[planner]",
        "clearance = 0.4",
        "[formation]",
        f'shape = "{shape}"',
        f"followers = {followers}",
        "[controller]",
        f'kind = "{controller}"',
        "[simulation]",
        f'steering = "{steering}"',
    ]
    if rng.random() < 0.2:
        lines += ["[fish]", 'drive = "continuous"']
    if rng.random() < 0.25:
        angle, speed = rng.uniform(0, 2 * math.pi), rng.uniform(0, 0.05)
        lines += [
            "[current]",
            'kind = "uniform"',
            f"velocity = [{speed * math.cos(angle):.4f}, {speed * math.sin(angle):.4f}]",
        ]
    return kind, "\n".join(lines) + "\n"


def run_draw(seed: int, timeout: int, schools: list[int], folder: Path) -> dict[str, Any]:
    """Draw ``seed``, loaded, planned and simulated: what became of it."""
    kind, text = scenario_text(seed, schools)
    path = folder / f"odd_{seed}.toml"
    path.write_text(text)
    row: dict[str, Any] = {"seed": seed, "kind": kind, "file": path}
    started = time.perf_counter()
    ran = outcome(lambda: load_scenario(path), timeout, refused="refused")
    return row | ran | {"seconds": time.perf_counter() - started}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--draws", type=int, default=60)
    parser.add_argument("--first-seed", type=int, default=0)
    parser.add_argument("--timeout", type=int, default=600, help="s of wall clock for one run")
    parser.add_argument("--schools", type=int, nargs="+", default=SCHOOLS)
    parser.add_argument("--keep", type=Path, help="keep the scenario files in this folder")
    args = parser.parse_args()
    signal.signal(signal.SIGALRM, _alarm)
    with tempfile.TemporaryDirectory() as scratch:
        folder = args.keep or Path(scratch)
        folder.mkdir(parents=True, exist_ok=True)
        rows = []
        for s in range(args.first_seed, args.first_seed + args.draws):
            rows.append(run_draw(s, args.timeout, args.schools, folder))
            print(f"  draw {s}: {rows[-1]['kind']} {rows[-1]['status']} "
                  f"{rows[-1]['seconds']:.1f} s", flush=True)  # fmt: skip
    print("| kind | runs | clean | touched | stalled | timeouts | crashes | not finite | refused |")
    print("|---|---|---|---|---|---|---|---|---|")
    for kind in KINDS:
        mine = [r for r in rows if r["kind"] == kind]
        ran = [r for r in mine if r["status"] != "refused"]
        count = collections.Counter(r["status"] for r in ran)
        clean = sum(r["status"] == "completed" and r.get("contacts") == 0 for r in ran)
        print(
            f"| {kind} | {len(ran)} | {clean} | {sum(r.get('contacts', 0) > 0 for r in ran)} | "
            f"{count['stalled']} | {count['timeout (wall clock)'] + count['timeout']} | "
            f"{count['crash']} | {sum(not r.get('finite', True) for r in ran)} | "
            f"{len(mine) - len(ran)} |"
        )
    for r in rows:
        bad = r["status"] not in ("completed",) or not r.get("finite", True)
        if bad or r.get("contacts", 0):
            what = [r["status"]] + ([f"{r['contacts']} contacts"] if r.get("contacts") else [])
            if "why" in r:
                what.append(r["why"])
            print(f"- draw {r['seed']} ({r['kind']}): {', '.join(what)}")


if __name__ == "__main__":
    main()
