"""Scenario files: TOML in, frozen dataclasses out, validated once at the boundary.

A scenario holds the world (walls and obstacles), the mission (start and targets) and the
settings of each stage. Every setting has a documented default, so a file with only ``[world]``
and ``[mission]`` is complete::

    name = "paper-2013"                    # optional
    seed = 7                               # optional, default 0
    [world]
    bounds = [-5.0, -2.0, 20.0, 10.0]      # xmin, ymin, xmax, ymax
    unit = "dm"                            # "m" (default), "dm" or "cm"
    obstacles = [{ shape = "circle", center = [7.0, 3.0], radius = 0.9 }]
    [mission]
    start = [0.0, 0.0]
    targets = [[14.0, 6.0], [18.0, 9.0], [8.0, 4.8]]
    [planner]
    clearance = 0.3

Errors are :class:`~shoal.errors.ScenarioError` with one line naming the file and the dotted key.
"""

from __future__ import annotations

import difflib
import math
import os
import tomllib
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field, fields, is_dataclass, replace
from pathlib import Path
from typing import Any, Literal, NoReturn, cast, get_args

import numpy as np
import shapely
from shapely.geometry import Polygon as ShapelyPolygon
from shapely.validation import explain_validity

from .errors import ScenarioError
from .geometry import Circle, Obstacle, Polygon, inflate_obstacle

__all__ = [
    "ColonySettings",
    "GridSettings",
    "Mission",
    "PlannerSettings",
    "Scenario",
    "World",
    "load_scenario",
    "scenario_from_dict",
    "scenario_to_dict",
]

Point2 = tuple[float, float]
LengthUnit = Literal["m", "dm", "cm"]
LegMethod = Literal["visibility", "grid-aco", "grid-astar"]
OrderMethod = Literal["mmas", "acs", "ant-system", "exact", "nearest"]
LocalSearch = Literal["2-opt", "none"]
GridRule = Literal["bounded", "paper"]

#: Metres per unit of length, for each unit a scenario may use.
METRES_PER_UNIT: dict[str, float] = {"m": 1.0, "dm": 0.1, "cm": 0.01}


@dataclass(frozen=True)
class World:
    """The water: walls at ``bounds`` = (xmin, ymin, xmax, ymax), and obstacles inside.

    All lengths of a scenario are in ``unit``.
    """

    bounds: tuple[float, float, float, float]
    unit: LengthUnit = "m"
    obstacles: tuple[Obstacle, ...] = ()

    @property
    def metres_per_unit(self) -> float:
        """How many metres one unit of length of this world is."""
        return METRES_PER_UNIT[self.unit]


@dataclass(frozen=True)
class Mission:
    """Where the school starts and which targets it must visit, in any order."""

    start: Point2
    targets: tuple[Point2, ...]
    return_to_start: bool = True

    @property
    def points(self) -> tuple[Point2, ...]:
        """The mission points: 0 is the start, 1..n the targets in file order."""
        return (self.start, *self.targets)


@dataclass(frozen=True)
class ColonySettings:
    """The ant colony that orders the targets (``[planner.colony]``).

    Attributes
    ----------
    ants : int or None
        Colony size m; ``None`` (the default) is three ants per mission point, as the paper
        recommends.
    iterations : int
        NC_max, the number of colony iterations (paper: 50).
    pheromone_weight : float
        alpha, the exponent of the pheromone in the transition rule (paper eq. 1: 2).
    heuristic_weight : float
        beta, the exponent of the visibility 1/d_ij (paper eq. 1: 2).
    evaporation_rate : float
        rho in (0, 1], the share of pheromone that evaporates each iteration (paper eq. 2: 0.5).
    deposit : float
        Q, the pheromone an ant lays is Q / L_k (paper eq. 2: 0.5).
    local_search : {"2-opt", "none"}
        Improvement applied to every ant's tour before the pheromone update.
    """

    ants: int | None = None
    iterations: int = 50
    pheromone_weight: float = 2.0
    heuristic_weight: float = 2.0
    evaporation_rate: float = 0.5
    deposit: float = 0.5
    local_search: LocalSearch = "2-opt"


@dataclass(frozen=True)
class GridSettings:
    """The grid ant colony of paper 3.1 that finds each leg (``[planner.grid]``).

    Attributes
    ----------
    resolution : float or None
        Spacing of the grid nodes in world units; ``None`` (the default) is 1/100 of the longer
        side of the world.
    ants, iterations, pheromone_weight, heuristic_weight, evaporation_rate, deposit
        m, NC_max, alpha, beta, rho and Q of the leg colony (defaults: the paper's 12, 50, 2,
        2, 0.5, 0.5).
    rule : {"bounded", "paper"}
        ``"paper"`` is the plain rule of eq. 1-2; ``"bounded"`` (default) adds MAX-MIN pheromone
        bounds, deposits by the best walks only, and shortcuts each walk on the grid.
    """

    resolution: float | None = None
    ants: int = 12
    iterations: int = 50
    pheromone_weight: float = 2.0
    heuristic_weight: float = 2.0
    evaporation_rate: float = 0.5
    deposit: float = 0.5
    rule: GridRule = "bounded"


@dataclass(frozen=True)
class PlannerSettings:
    """How the leader's path is planned (``[planner]``).

    Attributes
    ----------
    clearance : float
        Least distance the path keeps from every obstacle and wall, in world units (default 0).
    legs : {"visibility", "grid-aco", "grid-astar"}
        How each leg between two mission points is found (default ``"visibility"``, exact).
    order : {"mmas", "acs", "ant-system", "exact", "nearest"}
        How the targets are ordered (default ``"mmas"`` with 2-opt).
    circle_segments : int
        Chords per full turn used to approximate circles and rounded corners from outside.
    colony : ColonySettings
    grid : GridSettings
    """

    clearance: float = 0.0
    legs: LegMethod = "visibility"
    order: OrderMethod = "mmas"
    circle_segments: int = 32
    colony: ColonySettings = field(default_factory=ColonySettings)
    grid: GridSettings = field(default_factory=GridSettings)


@dataclass(frozen=True)
class Scenario:
    """A whole mission as read from a scenario file."""

    world: World
    mission: Mission
    planner: PlannerSettings = field(default_factory=PlannerSettings)
    name: str = ""
    seed: int = 0
    source: str = field(default="<dict>", compare=False)


# ---------------------------------------------------------------------------------------------
# Reading


class _Table:
    """A TOML table being read: hands out typed values and remembers which keys were used."""

    def __init__(self, data: Any, where: str, source: str) -> None:
        self.where = where
        self.source = source
        if not isinstance(data, Mapping):
            self.fail(f"expected a table, got {_describe(data)}")
        self.data: Mapping[str, Any] = data
        self.used: set[str] = set()

    def key(self, name: str) -> str:
        return f"{self.where}.{name}" if self.where else name

    def fail(self, message: str, key: str | None = None) -> NoReturn:
        where = self.key(key) if key is not None else (self.where or "scenario")
        raise ScenarioError(f"{self.source}: {where}: {message}")

    def has(self, name: str) -> bool:
        return name in self.data

    def raw(self, name: str) -> Any:
        self.used.add(name)
        if name not in self.data:
            # A required key is often missing because it was misspelt: name the typo instead.
            typo = difflib.get_close_matches(name, [k for k in self.data if k != name], 1, 0.6)
            if typo:
                self.fail(f"unknown key (did you mean {name!r}?)", typo[0])
            self.fail("is required", name)
        return self.data[name]

    def table(self, name: str) -> _Table:
        self.used.add(name)
        return _Table(self.data.get(name, {}), self.key(name), self.source)

    def number(
        self,
        name: str,
        default: float | None = None,
        *,
        minimum: float | None = None,
        above: float | None = None,
        maximum: float | None = None,
    ) -> float:
        if default is not None and name not in self.data:
            self.used.add(name)
            return default
        value = _as_number(self.raw(name), lambda m: self.fail(m, name))
        if minimum is not None and value < minimum:
            self.fail(f"must be >= {minimum:g}, got {value:g}", name)
        if above is not None and value <= above:
            self.fail(f"must be > {above:g}, got {value:g}", name)
        if maximum is not None and value > maximum:
            self.fail(f"must be <= {maximum:g}, got {value:g}", name)
        return value

    def integer(self, name: str, default: int | None = None, *, minimum: int | None = None) -> int:
        if default is not None and name not in self.data:
            self.used.add(name)
            return default
        value = self.raw(name)
        if isinstance(value, bool) or not isinstance(value, int):
            self.fail(f"must be an integer, got {_describe(value)}", name)
        if minimum is not None and value < minimum:
            self.fail(f"must be >= {minimum}, got {value}", name)
        return value

    def optional_integer(self, name: str, *, minimum: int) -> int | None:
        self.used.add(name)
        return self.integer(name, minimum=minimum) if self.has(name) else None

    def optional_number(self, name: str, *, above: float) -> float | None:
        self.used.add(name)
        return self.number(name, above=above) if self.has(name) else None

    def boolean(self, name: str, default: bool) -> bool:
        if name not in self.data:
            self.used.add(name)
            return default
        value = self.raw(name)
        if not isinstance(value, bool):
            self.fail(f"must be true or false, got {_describe(value)}", name)
        return value

    def string(self, name: str, default: str) -> str:
        if name not in self.data:
            self.used.add(name)
            return default
        value = self.raw(name)
        if not isinstance(value, str):
            self.fail(f"must be a string, got {_describe(value)}", name)
        return value

    def choice(self, name: str, options: Iterable[str], default: str) -> str:
        options = tuple(options)
        value = self.string(name, default)
        if value not in options:
            hint = _did_you_mean(value, options)
            listed = ", ".join(repr(o) for o in options)
            self.fail(f"must be one of {listed}, got {value!r}{hint}", name)
        return value

    def point(self, name: str) -> Point2:
        return _as_point(self.raw(name), lambda m: self.fail(m, name))

    def points(self, name: str) -> tuple[Point2, ...]:
        value = self.raw(name)
        if not isinstance(value, list):
            self.fail(f"must be a list of [x, y] points, got {_describe(value)}", name)
        return tuple(
            _as_point(item, lambda m, i=i: self.fail(m, f"{name}[{i}]"))
            for i, item in enumerate(value)
        )

    def finish(self) -> None:
        """Reject the keys nobody asked for, with a suggestion for the likely typo."""
        for name in self.data:
            if name not in self.used:
                unset = [k for k in self.used if k not in self.data]
                hint = _did_you_mean(name, unset or self.used)
                self.fail(f"unknown key{hint}", name)


def _describe(value: Any) -> str:
    if isinstance(value, bool):
        return f"a boolean ({str(value).lower()})"
    if isinstance(value, int | float):
        return f"a number ({value!r})"
    if isinstance(value, str):
        return f"a string ({value!r})"
    if isinstance(value, list):
        return f"a list of {len(value)} items"
    if isinstance(value, Mapping):
        return "a table"
    return type(value).__name__


def _did_you_mean(word: str, options: Iterable[str]) -> str:
    close = difflib.get_close_matches(word, sorted(options), n=1, cutoff=0.6)
    return f" (did you mean {close[0]!r}?)" if close else ""


def _as_number(value: Any, fail: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        fail(f"must be a number, got {_describe(value)}")
    if not math.isfinite(value):
        fail(f"must be finite, got {value!r}")
    return float(value)


def _as_point(value: Any, fail: Any) -> Point2:
    if not isinstance(value, list | tuple) or len(value) != 2:
        fail(f"must be a point [x, y], got {_describe(value)}")
    x, y = (_as_number(v, fail) for v in value)
    return (x, y)


def _read_obstacle(table: _Table) -> Obstacle:
    shape = table.choice("shape", ("circle", "polygon"), default="")
    if shape == "circle":
        center = table.point("center")
        radius = table.number("radius", above=0.0)
        table.finish()
        return Circle(center=center, radius=radius)
    vertices = table.points("vertices")
    if len(vertices) < 3:
        table.fail(f"a polygon needs at least 3 vertices, got {len(vertices)}", "vertices")
    polygon = ShapelyPolygon(vertices)
    if not polygon.is_valid or polygon.area <= 0.0:
        reason = explain_validity(polygon) if not polygon.is_valid else "it has zero area"
        table.fail(f"the polygon is not simple: {reason}", "vertices")
    table.finish()
    return Polygon(vertices=vertices)


def _read_world(table: _Table) -> World:
    bounds_value = table.raw("bounds")
    if not isinstance(bounds_value, list) or len(bounds_value) != 4:
        table.fail(f"must be [xmin, ymin, xmax, ymax], got {_describe(bounds_value)}", "bounds")
    xmin, ymin, xmax, ymax = (
        _as_number(v, lambda m: table.fail(m, "bounds")) for v in bounds_value
    )
    if xmin >= xmax:
        table.fail(f"xmin ({xmin:g}) must be less than xmax ({xmax:g})", "bounds")
    if ymin >= ymax:
        table.fail(f"ymin ({ymin:g}) must be less than ymax ({ymax:g})", "bounds")
    unit = cast(LengthUnit, table.choice("unit", tuple(METRES_PER_UNIT), default="m"))
    obstacles_value = table.data.get("obstacles", [])
    table.used.add("obstacles")
    if not isinstance(obstacles_value, list):
        table.fail(f"must be a list of tables, got {_describe(obstacles_value)}", "obstacles")
    obstacles = tuple(
        _read_obstacle(_Table(item, f"{table.key('obstacles')}[{i}]", table.source))
        for i, item in enumerate(obstacles_value)
    )
    table.finish()
    return World(bounds=(xmin, ymin, xmax, ymax), unit=unit, obstacles=obstacles)


def _read_mission(table: _Table) -> Mission:
    start = table.point("start")
    targets = table.points("targets")
    if not targets:
        table.fail("needs at least one target", "targets")
    mission = Mission(
        start=start,
        targets=targets,
        return_to_start=table.boolean("return_to_start", True),
    )
    table.finish()
    return mission


def _read_colony(table: _Table) -> ColonySettings:
    default = ColonySettings()
    colony = ColonySettings(
        ants=table.optional_integer("ants", minimum=1),
        iterations=table.integer("iterations", default.iterations, minimum=1),
        pheromone_weight=table.number("pheromone_weight", default.pheromone_weight, minimum=0.0),
        heuristic_weight=table.number("heuristic_weight", default.heuristic_weight, minimum=0.0),
        evaporation_rate=table.number(
            "evaporation_rate", default.evaporation_rate, above=0.0, maximum=1.0
        ),
        deposit=table.number("deposit", default.deposit, above=0.0),
        local_search=cast(
            LocalSearch, table.choice("local_search", get_args(LocalSearch), default.local_search)
        ),
    )
    table.finish()
    return colony


def _read_grid(table: _Table) -> GridSettings:
    default = GridSettings()
    grid = GridSettings(
        resolution=table.optional_number("resolution", above=0.0),
        ants=table.integer("ants", default.ants, minimum=1),
        iterations=table.integer("iterations", default.iterations, minimum=1),
        pheromone_weight=table.number("pheromone_weight", default.pheromone_weight, minimum=0.0),
        heuristic_weight=table.number("heuristic_weight", default.heuristic_weight, minimum=0.0),
        evaporation_rate=table.number(
            "evaporation_rate", default.evaporation_rate, above=0.0, maximum=1.0
        ),
        deposit=table.number("deposit", default.deposit, above=0.0),
        rule=cast(GridRule, table.choice("rule", get_args(GridRule), default.rule)),
    )
    table.finish()
    return grid


def _read_planner(table: _Table) -> PlannerSettings:
    default = PlannerSettings()
    planner = PlannerSettings(
        clearance=table.number("clearance", default.clearance, minimum=0.0),
        legs=cast(LegMethod, table.choice("legs", get_args(LegMethod), default.legs)),
        order=cast(OrderMethod, table.choice("order", get_args(OrderMethod), default.order)),
        circle_segments=table.integer("circle_segments", default.circle_segments, minimum=4),
        colony=_read_colony(table.table("colony")),
        grid=_read_grid(table.table("grid")),
    )
    table.finish()
    return planner


def _check_points(scenario: Scenario, table: _Table) -> None:
    """Every mission point must lie in the water, clear of the walls and inflated obstacles."""
    world, mission = scenario.world, scenario.mission
    clearance = scenario.planner.clearance
    xmin, ymin, xmax, ymax = world.bounds
    inflated = [
        inflate_obstacle(o, clearance, scenario.planner.circle_segments) for o in world.obstacles
    ]
    labelled = [("mission.start", "start", mission.start)] + [
        (f"mission.targets[{i}]", f"target {i}", p) for i, p in enumerate(mission.targets)
    ]
    for key, label, (x, y) in labelled:
        here = f"{label} ({x:g}, {y:g})"
        if not (xmin <= x <= xmax and ymin <= y <= ymax):
            raise ScenarioError(
                f"{table.source}: {key}: {here} lies outside the world bounds "
                f"[{xmin:g}, {ymin:g}, {xmax:g}, {ymax:g}]"
            )
        if min(x - xmin, xmax - x, y - ymin, ymax - y) < clearance:
            raise ScenarioError(
                f"{table.source}: {key}: {here} is closer than the clearance {clearance:g} "
                "to a wall"
            )
        inside = shapely.covers(inflated, shapely.points(x, y)) if inflated else []
        for j, hit in enumerate(inside):
            if hit:
                what = f"obstacle inflated by clearance {clearance:g}" if clearance else "obstacle"
                raise ScenarioError(
                    f"{table.source}: {key}: {here} lies inside world.obstacles[{j}] ({what})"
                )


def scenario_from_dict(data: Mapping[str, Any], source: str = "<dict>") -> Scenario:
    """Build and validate a :class:`Scenario` from plain data (as parsed from TOML).

    Raises
    ------
    ScenarioError
        On the first problem found, naming ``source`` and the dotted key.
    """
    root = _Table(data, "", source)
    world = (
        _read_world(root.table("world"))
        if root.has("world")
        else root.fail("the [world] table is required", "world")
    )
    mission = (
        _read_mission(root.table("mission"))
        if root.has("mission")
        else root.fail("the [mission] table is required", "mission")
    )
    scenario = Scenario(
        world=world,
        mission=mission,
        planner=_read_planner(root.table("planner")),
        name=root.string("name", ""),
        seed=root.integer("seed", 0, minimum=0),
        source=source,
    )
    root.finish()
    _check_points(scenario, root)
    return scenario


def load_scenario(path: str | os.PathLike[str]) -> Scenario:
    """Read and validate the scenario file at ``path``.

    Raises
    ------
    ScenarioError
        If the file cannot be read, is not valid TOML (line and column given), or describes an
        invalid scenario.
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as error:
        raise ScenarioError(f"{path}: cannot read the file: {error.strerror}") from None
    except UnicodeDecodeError:
        raise ScenarioError(f"{path}: the file is not UTF-8 text") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as error:
        raise ScenarioError(f"{path}: invalid TOML: {error}") from None
    scenario = scenario_from_dict(data, source=str(path))
    if not scenario.name:
        scenario = replace(scenario, name=path.stem)
    return scenario


# ---------------------------------------------------------------------------------------------
# Writing


def _plain(value: Any) -> Any:
    """Dataclasses, tuples and scalars as TOML-ready dicts and lists (``None`` left out)."""
    if isinstance(value, Circle):
        return {"shape": "circle", "center": list(value.center), "radius": value.radius}
    if isinstance(value, Polygon):
        return {"shape": "polygon", "vertices": [list(v) for v in value.vertices]}
    if is_dataclass(value) and not isinstance(value, type):
        out = {}
        for f in fields(value):
            if f.name == "source":
                continue
            item = getattr(value, f.name)
            if item is not None:
                out[f.name] = _plain(item)
        return out
    if isinstance(value, tuple | list):
        return [_plain(v) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    return value


def scenario_to_dict(scenario: Scenario) -> dict[str, Any]:
    """The scenario as plain data; ``scenario_from_dict`` of it gives the same scenario back."""
    return cast(dict[str, Any], _plain(scenario))
