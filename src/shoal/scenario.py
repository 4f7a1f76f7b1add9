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
import itertools
import json
import math
import os
import tomllib
from collections.abc import Iterable, Mapping
from dataclasses import fields, is_dataclass, replace
from pathlib import Path
from typing import Any, Literal, NoReturn, cast, get_args

import numpy as np
import shapely
from shapely.geometry import Polygon as ShapelyPolygon
from shapely.validation import explain_validity

from .config import (
    EXACT_MAX_POINTS,
    METRES_PER_UNIT,
    Circle,
    ColonySettings,
    ControllerKind,
    ControllerSettings,
    CurrentKind,
    CurrentSettings,
    DefuzzificationName,
    FishDrive,
    FishSettings,
    FormationSettings,
    FormationShape,
    GridRule,
    GridSettings,
    LegCost,
    LegMethod,
    LengthUnit,
    LocalSearch,
    Mission,
    Obstacle,
    OrderMethod,
    PlannerSettings,
    Point2,
    Polygon,
    Scenario,
    SimulationSettings,
    Slot,
    SteeringLayer,
    World,
)
from .currents import GriddedCurrent, read_current_grid
from .errors import ScenarioError, check_argument
from .fish import FishParams, pku_fish
from .formation import Formation, build_formation, check_formation
from .geometry import inflate_obstacle
from .overrides import apply_changes

__all__ = [
    "ColonySettings",
    "ControllerSettings",
    "FishSettings",
    "FormationSettings",
    "GridSettings",
    "Mission",
    "PlannerSettings",
    "Scenario",
    "SimulationSettings",
    "Slot",
    "World",
    "check_for_simulation",
    "check_scenario",
    "fish_model",
    "fish_params",
    "grid_spacing",
    "leader_clearance",
    "load_scenario",
    "read_scenario_data",
    "record_bytes",
    "safety_margin",
    "scenario_from_dict",
    "scenario_to_dict",
    "scenario_toml",
    "school_formation",
    "with_changes",
]

# Limits on what a scenario may ask for, checked at load before any work: beyond them a run
# would need more memory or time than it can have, or would mean nothing physically.
MAX_CIRCLE_SEGMENTS = 1024
MAX_ANTS = 10_000
MAX_ITERATIONS = 100_000
MAX_ANT_WALKS = 10_000_000  # ants x iterations, for one colony
MAX_GRID_NODES = 4_000_000
MAX_CORNERS = 10_000  # of the inflated obstacles, for visibility legs (time grows as its square)
MAX_FOLLOWERS = 5_000
MAX_FUZZY_RESOLUTION = 10_001
MAX_RECORD_BYTES = 2 * 1024**3  # the simulation's record of a run
RECORD_BYTES_PER_FISH_STEP = 96  # poses, speeds, gears, slots: 12 numbers of 8 bytes
MAX_WORLD_METRES = 100_000.0  # the water's width and height
MAX_COORDINATE_METRES = 1e6  # a corner of the water from the origin (a float's step: 1e-10 m)
MAX_SPEED_METRES = 10.0  # per second: any robotic fish is far slower
MAX_TURN_RATE = 100.0  # rad/s
MAX_TIME = 1e7  # s of simulated time (four months)
MAX_TARGETS = 1_000  # the order colony's work grows as the cube: 37 s measured at 1000
MAX_TIME_COST_TARGETS = 100  # legs priced in time: a grid search per point, about 15 s at 100
MAX_TIDE_AMPLITUDE = 10.0  # beyond 1 the tide reverses the flow; 10 is a nearly pure reversal
MAX_TIME_CONSTANT = 600.0  # s, a fish's lags (the PKU fish's: 1.5 and 0.5 s)
MAX_HORIZON_STEPS = 20_000  # steps of dt in which a fish can stop and turn round (PKU: 107)
MIN_DT = 1e-4  # s; with a lag of MAX_TIME_CONSTANT a step still changes the speed (dt / tau)
MAX_GAIN = 1000.0  # 1/s, the l-psi law's a1 and a2 (the paper's: 1 and 1)
MAX_ANT_WEIGHT = 10.0  # alpha and beta (the paper's 2 and 2): tau^alpha eta^beta stays finite
MAX_DEPOSIT = 1000.0  # Q (the paper's 0.5)
MIN_FISH_SHARE = 1e-7  # a fish's size against the world's diagonal: 14 mm in 100 x 100 km
MIN_EVAPORATION = 1e-3  # rho (the paper's 0.5): MAX-MIN's tau_max = Q / (rho L) stays finite


def safety_margin(scenario: Scenario) -> float:
    """Distance beyond the fish radius that paths and slots keep from obstacles: the file's
    ``simulation.safety_margin``, by default half the fish's radius."""
    margin = scenario.simulation.safety_margin
    return 0.5 * fish_model(scenario).radius if margin is None else margin


def fish_model(scenario: Scenario) -> FishParams:
    """The scenario's fish in world units: the preset with the file's ``[fish]`` values over it."""
    return fish_params(scenario.fish, scenario.world.metres_per_unit)


def school_formation(scenario: Scenario) -> Formation:
    """The followers' slots, in world units and radians."""
    return build_formation(scenario.formation, fish_model(scenario).length)


def grid_spacing(scenario: Scenario) -> float:
    """The grid legs' node spacing: ``planner.grid.resolution``, by default a hundredth of the
    water's larger side, or a twentieth of its smaller side where that is less (water five
    times longer than wide: a river 5 km long and 10 m wide had one row of nodes across)."""
    xmin, ymin, xmax, ymax = scenario.world.bounds
    larger, smaller = max(xmax - xmin, ymax - ymin), min(xmax - xmin, ymax - ymin)
    return scenario.planner.grid.resolution or min(larger / 100.0, smaller / 20.0)


def leader_clearance(scenario: Scenario) -> float:
    """The clearance the leader's path keeps: the planner's, but at least the fish's radius
    plus the safety margin, so that a fish on the path touches nothing."""
    return max(scenario.planner.clearance, fish_model(scenario).radius + safety_margin(scenario))


def fish_params(settings: FishSettings, metres_per_unit: float) -> FishParams:
    """:class:`FishParams` from the ``[fish]`` table over its preset."""
    preset = pku_fish(metres_per_unit)
    speed_gears = settings.speed_gears
    if speed_gears is None:
        top = settings.max_speed if settings.max_speed is not None else preset.max_speed
        speed_gears = tuple(top * g / 15.0 for g in range(16))
    turn_gears = settings.turn_gears
    if turn_gears is None:
        top = settings.max_turn_rate if settings.max_turn_rate is not None else preset.max_turn_rate
        turn_gears = tuple(-top * p / 7.0 for p in range(-7, 8))

    def pick(value: float | None, default: float) -> float:
        return default if value is None else value

    return FishParams(
        length=pick(settings.length, preset.length),
        radius=pick(settings.radius, preset.radius),
        speed_gears=tuple(speed_gears),
        turn_gears=tuple(turn_gears),
        speed_time_constant=pick(settings.speed_time_constant, preset.speed_time_constant),
        turn_time_constant=pick(settings.turn_time_constant, preset.turn_time_constant),
        control_offset=pick(settings.control_offset, preset.control_offset),
        drive=settings.drive,
    )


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

    def integer(
        self,
        name: str,
        default: int | None = None,
        *,
        minimum: int | None = None,
        maximum: int | None = None,
    ) -> int:
        if default is not None and name not in self.data:
            self.used.add(name)
            return default
        value = self.raw(name)
        if isinstance(value, bool) or not isinstance(value, int):
            self.fail(f"must be an integer, got {_describe(value)}", name)
        if minimum is not None and value < minimum:
            self.fail(f"must be >= {minimum}, got {value}", name)
        if maximum is not None and value > maximum:
            self.fail(f"must be <= {maximum:,}, got {value:,}", name)
        return value

    def optional_integer(
        self, name: str, *, minimum: int, maximum: int | None = None
    ) -> int | None:
        self.used.add(name)
        return self.integer(name, minimum=minimum, maximum=maximum) if self.has(name) else None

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

    def optional_numbers(self, name: str, count: int) -> tuple[float, ...] | None:
        self.used.add(name)
        if not self.has(name):
            return None
        value = self.raw(name)
        if not isinstance(value, list) or len(value) != count:
            self.fail(f"must be a list of {count} numbers, got {_describe(value)}", name)
        return tuple(
            _as_number(v, lambda m, i=i: self.fail(m, f"{name}[{i}]")) for i, v in enumerate(value)
        )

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
                hint = _did_you_mean(name, unset) or _did_you_mean(name, self.used)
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
    if not table.has("shape"):
        table.fail("an obstacle needs a shape: 'circle' or 'polygon'", "shape")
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
    largest = MAX_WORLD_METRES / METRES_PER_UNIT[unit]
    if max(xmax - xmin, ymax - ymin) > largest:
        table.fail(
            f"the water is {xmax - xmin:g} x {ymax - ymin:g} {unit}; at most {largest:g} {unit} "
            "either way",
            "bounds",
        )
    furthest = MAX_COORDINATE_METRES / METRES_PER_UNIT[unit]
    if max(abs(xmin), abs(ymin), abs(xmax), abs(ymax)) > furthest:
        table.fail(
            f"a corner is more than {furthest:g} {unit} from the origin (positions that far lose"
            " the precision a fish's step needs): move the map towards (0, 0)",
            "bounds",
        )
    obstacles_value = table.data.get("obstacles", [])
    table.used.add("obstacles")
    if not isinstance(obstacles_value, list):
        table.fail(f"must be a list of tables, got {_describe(obstacles_value)}", "obstacles")
    obstacles = tuple(
        _read_obstacle(_Table(item, f"{table.key('obstacles')}[{i}]", table.source))
        for i, item in enumerate(obstacles_value)
    )
    for i, obstacle in enumerate(obstacles):
        ox0, oy0, ox1, oy1 = _obstacle_box(obstacle)
        if ox1 < xmin or ox0 > xmax or oy1 < ymin or oy0 > ymax:
            table.fail(f"obstacle [{i}] lies wholly outside the world bounds", "obstacles")
        if max(abs(ox0), abs(oy0), abs(ox1), abs(oy1)) > furthest:  # (shapely's buffer
            table.fail(  # overflowed at 1e300)
                f"obstacle [{i}] reaches more than {furthest:g} {unit} from the origin",
                "obstacles",
            )
    table.finish()
    return World(bounds=(xmin, ymin, xmax, ymax), unit=unit, obstacles=obstacles)


def _obstacle_box(obstacle: Obstacle) -> tuple[float, float, float, float]:
    """The obstacle's bounding box (xmin, ymin, xmax, ymax)."""
    if isinstance(obstacle, Circle):
        (x, y), r = obstacle.center, obstacle.radius
        return x - r, y - r, x + r, y + r
    xs, ys = zip(*obstacle.vertices, strict=True)
    return min(xs), min(ys), max(xs), max(ys)


def _read_mission(table: _Table) -> Mission:
    start = table.point("start")
    targets = table.points("targets")
    if not targets:
        table.fail("needs at least one target", "targets")
    if len(targets) > MAX_TARGETS:
        table.fail(
            f"{len(targets):,} targets; at most {MAX_TARGETS:,} (the order takes about a minute "
            "there)",
            "targets",
        )
    mission = Mission(
        start=start,
        targets=targets,
        return_to_start=table.boolean("return_to_start", True),
    )
    table.finish()
    return mission


def _read_ant_parameters(table: _Table, default: ColonySettings | GridSettings) -> dict[str, Any]:
    """The keys both colonies share: NC_max, alpha, beta, rho and Q (paper eq. 1-2)."""
    return {
        "iterations": table.integer(
            "iterations", default.iterations, minimum=1, maximum=MAX_ITERATIONS
        ),
        "pheromone_weight": table.number(
            "pheromone_weight", default.pheromone_weight, minimum=0.0, maximum=MAX_ANT_WEIGHT
        ),
        "heuristic_weight": table.number(
            "heuristic_weight", default.heuristic_weight, minimum=0.0, maximum=MAX_ANT_WEIGHT
        ),
        "evaporation_rate": table.number(
            "evaporation_rate", default.evaporation_rate, minimum=MIN_EVAPORATION, maximum=1.0
        ),
        "deposit": table.number("deposit", default.deposit, above=0.0, maximum=MAX_DEPOSIT),
    }


def _read_colony(table: _Table) -> ColonySettings:
    default = ColonySettings()
    colony = ColonySettings(
        ants=table.optional_integer("ants", minimum=1, maximum=MAX_ANTS),
        local_search=cast(
            LocalSearch, table.choice("local_search", get_args(LocalSearch), default.local_search)
        ),
        **_read_ant_parameters(table, default),
    )
    _check_walks(table, colony.ants, colony.iterations)
    table.finish()
    return colony


def _read_grid(table: _Table) -> GridSettings:
    default = GridSettings()
    grid = GridSettings(
        resolution=table.optional_number("resolution", above=0.0),
        ants=table.integer("ants", default.ants, minimum=1, maximum=MAX_ANTS),
        rule=cast(GridRule, table.choice("rule", get_args(GridRule), default.rule)),
        **_read_ant_parameters(table, default),
    )
    _check_walks(table, grid.ants, grid.iterations)
    table.finish()
    return grid


def _check_walks(table: _Table, ants: int | None, iterations: int) -> None:
    """A colony may send out at most ``MAX_ANT_WALKS`` ants in all."""
    if ants is not None and ants * iterations > MAX_ANT_WALKS:
        table.fail(
            f"{ants:,} ants x {iterations:,} iterations is {ants * iterations:,} ant walks; at "
            f"most {MAX_ANT_WALKS:,}",
            "iterations",
        )


def _read_planner(table: _Table) -> PlannerSettings:
    default = PlannerSettings()
    cost = cast(LegCost, table.choice("cost", get_args(LegCost), default.cost))
    legs = cast(LegMethod, table.choice("legs", get_args(LegMethod), default.legs))
    if cost == "time":
        if table.has("legs") and legs != "grid-astar":
            table.fail(
                f"legs priced in time are searched on a grid: with cost = 'time' legs must be "
                f"'grid-astar', got {legs!r}",
                "legs",
            )
        legs = "grid-astar"
    planner = PlannerSettings(
        clearance=table.number("clearance", default.clearance, minimum=0.0),
        legs=legs,
        order=cast(OrderMethod, table.choice("order", get_args(OrderMethod), default.order)),
        cost=cost,
        circle_segments=table.integer(
            "circle_segments", default.circle_segments, minimum=4, maximum=MAX_CIRCLE_SEGMENTS
        ),
        colony=_read_colony(table.table("colony")),
        grid=_read_grid(table.table("grid")),
    )
    table.finish()
    return planner


def _optional_limited(table: _Table, name: str, maximum: float) -> float | None:
    """An optional number above 0 and at most ``maximum``."""
    table.used.add(name)
    return table.number(name, above=0.0, maximum=maximum) if table.has(name) else None


def _read_fish(table: _Table, metres_per_unit: float) -> FishSettings:
    default, fastest = FishSettings(), MAX_SPEED_METRES / metres_per_unit
    settings = FishSettings(
        preset=cast(Literal["pku"], table.choice("preset", ("pku",), default.preset)),
        length=table.optional_number("length", above=0.0),
        radius=table.optional_number("radius", above=0.0),
        max_speed=_optional_limited(table, "max_speed", fastest),
        max_turn_rate=_optional_limited(table, "max_turn_rate", MAX_TURN_RATE),
        speed_time_constant=_optional_nonnegative(table, "speed_time_constant", MAX_TIME_CONSTANT),
        turn_time_constant=_optional_nonnegative(table, "turn_time_constant", MAX_TIME_CONSTANT),
        control_offset=table.optional_number("control_offset", above=0.0),
        speed_gears=table.optional_numbers("speed_gears", 16),
        turn_gears=table.optional_numbers("turn_gears", 15),
        drive=cast(FishDrive, table.choice("drive", get_args(FishDrive), default.drive)),
    )
    if settings.speed_gears is not None:
        gears = settings.speed_gears
        if gears[0] != 0.0 or any(b < a for a, b in itertools.pairwise(gears)) or gears[-1] <= 0:
            table.fail("must start at 0 and never decrease, up to a positive speed", "speed_gears")
        if gears[-1] > fastest:
            table.fail(f"gear 15 must be at most {fastest:g}, got {gears[-1]:g}", "speed_gears")
        if settings.max_speed is not None:
            table.fail("give either speed_gears or max_speed, not both", "max_speed")
    if settings.turn_gears is not None:
        gears = settings.turn_gears
        if gears[7] != 0.0 or any(b > a for a, b in itertools.pairwise(gears)) or gears[0] <= 0:
            table.fail(
                "must run from a positive (left) rate at gear -7 through 0 at gear 0 to a "
                "negative (right) rate at gear 7, never increasing",
                "turn_gears",
            )
        if max(gears[0], -gears[-1]) > MAX_TURN_RATE:
            table.fail(
                f"must turn at most {MAX_TURN_RATE:g} rad/s either way, got {gears[0]:g} and"
                f" {gears[-1]:g}",
                "turn_gears",
            )
        if settings.max_turn_rate is not None:
            table.fail("give either turn_gears or max_turn_rate, not both", "max_turn_rate")
    table.finish()
    return settings


def _optional_nonnegative(table: _Table, name: str, maximum: float | None = None) -> float | None:
    """An optional number at least 0 (and at most ``maximum``)."""
    table.used.add(name)
    return table.number(name, minimum=0.0, maximum=maximum) if table.has(name) else None


def _read_formation(table: _Table) -> FormationSettings:
    default = FormationSettings()
    shape = cast(FormationShape, table.choice("shape", get_args(FormationShape), default.shape))
    slots: tuple[Slot, ...] = ()
    table.used.add("slots")
    if shape == "custom":
        value = table.data.get("slots")
        if not isinstance(value, list) or not value:
            table.fail("a custom formation needs a list of slots", "slots")
        items = []
        for k, item in enumerate(value):
            slot_table = _Table(item, f"{table.key('slots')}[{k}]", table.source)
            reference = slot_table.integer("reference", 0, minimum=0)
            if reference > k:
                earlier = (
                    f" or an earlier follower (1..{k})"
                    if k > 1
                    else (" or follower 1" if k == 1 else "")
                )
                slot_table.fail(
                    f"follower {k + 1} may follow the leader (0){earlier}, got {reference}",
                    "reference",
                )
            items.append(
                Slot(
                    reference=reference,
                    distance=slot_table.number("distance", above=0.0),
                    bearing=slot_table.number("bearing", minimum=-360.0, maximum=360.0),
                )
            )
            slot_table.finish()
        slots = tuple(items)
    elif table.data.get("slots"):
        table.fail(f'slots are for shape = "custom", not {shape!r}', "slots")
    formation = FormationSettings(
        shape=shape,
        followers=len(slots)
        if shape == "custom"
        else table.integer("followers", default.followers, minimum=0, maximum=MAX_FOLLOWERS),
        spacing=table.optional_number("spacing", above=0.0),
        angle=table.number("angle", default.angle, above=0.0, maximum=90.0),
        slots=slots,
    )
    if shape == "custom" and "followers" in table.data and table.data["followers"] != len(slots):
        table.fail(f"a custom formation has as many followers as slots ({len(slots)})", "followers")
    table.used.add("followers")
    table.finish()
    return formation


def _read_controller(table: _Table) -> ControllerSettings:
    default = ControllerSettings()
    controller = ControllerSettings(
        kind=cast(ControllerKind, table.choice("kind", get_args(ControllerKind), default.kind)),
        distance_gain=table.number(
            "distance_gain", default.distance_gain, above=0.0, maximum=MAX_GAIN
        ),
        bearing_gain=table.number(
            "bearing_gain", default.bearing_gain, above=0.0, maximum=MAX_GAIN
        ),
        defuzzification=cast(
            DefuzzificationName,
            table.choice("defuzzification", get_args(DefuzzificationName), default.defuzzification),
        ),
        resolution=table.integer(
            "resolution", default.resolution, minimum=11, maximum=MAX_FUZZY_RESOLUTION
        ),
        feedforward=table.boolean("feedforward", default.feedforward),
    )
    table.finish()
    return controller


def _read_simulation(table: _Table) -> SimulationSettings:
    default = SimulationSettings()
    simulation = SimulationSettings(
        dt=table.number("dt", default.dt, minimum=MIN_DT, maximum=1.0),
        max_time=_optional_limited(table, "max_time", MAX_TIME),
        leader_gear=table.integer("leader_gear", default.leader_gear, minimum=1),
        lookahead=table.optional_number("lookahead", above=0.0),
        target_radius=table.optional_number("target_radius", above=0.0),
        safety_margin=_optional_nonnegative(table, "safety_margin"),
        stall_time=table.number("stall_time", default.stall_time, minimum=0.0, maximum=MAX_TIME),
        ease_off=table.number("ease_off", default.ease_off, minimum=0.0, maximum=0.9),
        safety=table.boolean("safety", default.safety),
        rejoin=table.boolean("rejoin", default.rejoin),
        narrowing=table.boolean("narrowing", default.narrowing),
        steering=cast(
            SteeringLayer, table.choice("steering", get_args(SteeringLayer), default.steering)
        ),
    )
    if simulation.leader_gear > 15:
        table.fail(f"must be a speed gear 1..15, got {simulation.leader_gear}", "leader_gear")
    table.finish()
    return simulation


#: The keys of each kind of current (beside the tide's, which every kind takes).
CURRENT_KEYS: dict[str, tuple[str, ...]] = {
    "none": (),
    "uniform": ("velocity",),
    "vortex": ("center", "circulation", "core_radius"),
    "shear": ("axis", "speed", "centre_line", "half_width"),
    "grid": ("file",),
}

#: The peak of (1 - exp(-x^2)) / x, at x = 1.1209: a Lamb-Oseen vortex's fastest water is this
#: times Gamma / (2 pi r_c).
LAMB_OSEEN_PEAK = 0.63817


def _read_current(table: _Table, world: World, base: Path) -> CurrentSettings:
    kind = cast(CurrentKind, table.choice("kind", tuple(CURRENT_KEYS), "none"))
    for name in table.data:
        owner = next((k for k, keys in CURRENT_KEYS.items() if name in keys), None)
        if owner is not None and owner != kind:
            takes = ", ".join(CURRENT_KEYS[kind]) or "nothing but the tide's keys"
            table.fail(
                f"belongs to a {owner!r} current, not a {kind!r} one (it takes {takes})", name
            )
    side = max(world.bounds[2] - world.bounds[0], world.bounds[3] - world.bounds[1])
    values: dict[str, Any] = {}
    peak = 0.0
    if kind == "uniform":
        values["velocity"] = table.point("velocity")
        peak = math.hypot(*values["velocity"])
    elif kind == "vortex":
        values["center"] = table.point("center")
        values["circulation"] = table.number("circulation")
        values["core_radius"] = table.number("core_radius", above=0.0, maximum=side)
        peak = LAMB_OSEEN_PEAK * abs(values["circulation"]) / (2 * math.pi * values["core_radius"])
    elif kind == "shear":
        values["axis"] = table.choice("axis", ("x", "y"), "")
        values["speed"] = table.number("speed")
        values["centre_line"] = table.number("centre_line")
        values["half_width"] = table.number("half_width", above=0.0, maximum=side)
        peak = abs(values["speed"])
    elif kind == "grid":
        values["file"], grid = _current_file(table, world, base)
        peak = float(np.hypot(grid.u, grid.v).max())
    amplitude = table.number("tide_amplitude", 0.0, minimum=0.0, maximum=MAX_TIDE_AMPLITUDE)
    period = _optional_limited(table, "tide_period", MAX_TIME)
    if amplitude > 0.0 and period is None:
        table.fail("a tide needs its period (s) as well as its amplitude", "tide_period")
    fastest = MAX_SPEED_METRES / world.metres_per_unit
    if peak * (1.0 + amplitude) > fastest:
        table.fail(
            f"the water reaches {peak * (1.0 + amplitude):g} {world.unit}/s; at most {fastest:g} "
            f"{world.unit}/s" + (f" ({MAX_SPEED_METRES:g} m/s)" if world.unit != "m" else ""),
            "kind",
        )
    table.finish()
    return CurrentSettings(kind=kind, tide_amplitude=amplitude, tide_period=period, **values)


def _current_file(table: _Table, world: World, base: Path) -> tuple[str, GriddedCurrent]:
    """The gridded current's file, resolved against ``base``, and its field, checked to cover
    the water."""
    name = table.string("file", "")
    if not name:
        table.fail("a 'grid' current needs the file it is read from", "file")
    path = (base / name).resolve()
    if path.suffix not in (".npz", ".nc"):
        table.fail(f"{name!r} must be an .npz or a NetCDF .nc file", "file")
    grid = read_current_grid(path, f"{table.source}: {table.key('file')}")
    xmin, ymin, xmax, ymax = world.bounds
    if grid.x[0] > xmin or grid.x[-1] < xmax or grid.y[0] > ymin or grid.y[-1] < ymax:
        table.fail(
            f"{path} covers x {grid.x[0]:g}..{grid.x[-1]:g}, y {grid.y[0]:g}..{grid.y[-1]:g}; "
            f"the water is x {xmin:g}..{xmax:g}, y {ymin:g}..{ymax:g}",
            "file",
        )
    return str(path), grid


def record_bytes(scenario: Scenario, max_time: float) -> int:
    """What the simulation's record of a run of ``max_time`` seconds takes, in bytes."""
    steps = math.ceil(max_time / scenario.simulation.dt) + 1
    return steps * (scenario.formation.followers + 1) * RECORD_BYTES_PER_FISH_STEP


def _corner_estimate(scenario: Scenario) -> int:
    """About how many corners the inflated obstacles have: ``circle_segments`` per circle, and
    per polygon vertex a rounded corner of a quarter of that."""
    segments = scenario.planner.circle_segments
    return sum(
        segments if isinstance(o, Circle) else len(o.vertices) * (segments // 4 + 1)
        for o in scenario.world.obstacles
    )


def _check_costs(scenario: Scenario, root: _Table) -> None:
    """What follows from several tables: a leader that moves, and a grid and a record of the
    run that fit in memory."""
    simulation, planner = scenario.simulation, scenario.planner
    n_points = len(scenario.mission.points)
    if planner.order == "exact" and n_points > EXACT_MAX_POINTS:
        root.fail(
            f"'exact' handles at most {EXACT_MAX_POINTS} mission points, got {n_points}; use "
            "'mmas'",
            "planner.order",
        )
    _check_reach(scenario, root)
    targets = len(scenario.mission.targets)
    if planner.cost == "time" and targets > MAX_TIME_COST_TARGETS:
        root.fail(
            f"legs priced in time are searched from every point: at most "
            f"{MAX_TIME_COST_TARGETS} targets, got {targets:,}",
            "planner.cost",
        )
    cruise = fish_model(scenario).speed_gears[simulation.leader_gear]
    if cruise <= 0.0:
        root.fail(
            f"the leader's gear {simulation.leader_gear} has speed {cruise:g} in fish.speed_gears;"
            " choose a gear with a speed above 0",
            "simulation.leader_gear",
        )
    if planner.legs == "visibility":
        corners = _corner_estimate(scenario)
        if corners > MAX_CORNERS:
            root.fail(
                f"{len(scenario.world.obstacles)} obstacles make about {corners:,} corners to "
                f"plan around; at most {MAX_CORNERS:,} (fewer circle_segments, or legs = "
                "'grid-astar')",
                "planner.legs",
            )
    if planner.legs.startswith("grid"):
        xmin, ymin, xmax, ymax = scenario.world.bounds
        spacing = grid_spacing(scenario)
        nodes = (math.floor((xmax - xmin) / spacing) + 1) * (
            math.floor((ymax - ymin) / spacing) + 1
        )
        if nodes > MAX_GRID_NODES:
            root.fail(
                f"a grid of {spacing:g} {scenario.world.unit} has {nodes:,} nodes on this map; at"
                f" most {MAX_GRID_NODES:,}",
                "planner.grid.resolution",
            )
    if simulation.max_time is not None:
        needed = record_bytes(scenario, simulation.max_time)
        if needed > MAX_RECORD_BYTES:
            root.fail(
                f"{simulation.max_time:g} s in steps of {simulation.dt:g} s with "
                f"{scenario.formation.followers + 1} fish needs {needed / 1024**3:.1f} GiB of "
                f"record; at most {MAX_RECORD_BYTES / 1024**3:g} GiB",
                "simulation.max_time",
            )


def _check_reach(scenario: Scenario, root: _Table) -> None:
    """The leader's target radius and lookahead fit the mission: a radius that takes in two
    mission points would count a target as reached before the leader left the other."""
    simulation, unit = scenario.simulation, scenario.world.unit
    shortest = _closest_mission_points(scenario)
    radius = simulation.target_radius
    if radius is not None and radius >= 0.5 * shortest:
        root.fail(
            f"{radius:g} {unit} takes in two mission points {shortest:g} {unit} apart; it must be"
            f" under half that ({0.5 * shortest:g} {unit})",
            "simulation.target_radius",
        )
    xmin, ymin, xmax, ymax = scenario.world.bounds
    side = max(xmax - xmin, ymax - ymin)
    if simulation.lookahead is not None and simulation.lookahead > side:
        root.fail(
            f"{simulation.lookahead:g} {unit} is more than the water's size ({side:g} {unit})",
            "simulation.lookahead",
        )


def _closest_mission_points(scenario: Scenario) -> float:
    """The shortest distance between two different mission points (the start among them);
    infinite with fewer than two."""
    points = np.array(scenario.mission.points)
    apart = np.hypot(*(points[:, None, :] - points[None, :, :]).transpose(2, 0, 1))
    return float(apart[apart > 0].min()) if (apart > 0).any() else math.inf


def check_for_simulation(scenario: Scenario) -> Scenario:
    """What a run needs beyond :func:`check_scenario`; returns ``scenario`` unchanged.

    Without ``simulation.target_radius`` a target counts as reached within half a fish length
    of it. That radius is not checked at load, since a plan alone never uses it, and is not
    held to the distance between mission points as a given radius is (:func:`_check_reach`):
    generated missions have points closer than the preset fish's length, and run well. It is
    refused only where it takes in every target from the start, so that the run would end
    where it began (a fish of 1e6 m "completed" its mission in 0 s), unless every target is on
    the start, a mission done at its start by any fish. ``Simulation``, ``shoal run`` and a
    sweep's runs call this before any work.

    Raises
    ------
    ScenarioError
        Naming ``fish.length`` and the farthest target's distance.
    """
    if scenario.simulation.target_radius is not None:
        return scenario  # checked at load by _check_reach
    mission, unit = scenario.mission, scenario.world.unit
    farthest = max(math.dist(mission.start, target) for target in mission.targets)
    length = fish_model(scenario).length
    if 0.0 < farthest <= 0.5 * length:
        raise ScenarioError(
            f"{scenario.source}: fish.length: {length:g} {unit} makes the default target radius"
            f" (half a length, {0.5 * length:g} {unit}) take in every target from the start,"
            f" the farthest {farthest:g} {unit} away: the run would end where it began; set"
            " simulation.target_radius, or use a shorter fish"
        )
    return scenario


def _check_lengths(scenario: Scenario, table: _Table) -> None:
    """The lengths a scenario gives, against its water.

    At most the world's diagonal: the planner's clearance, the fish's sizes, the safety
    margin, the formation's spacing and a custom slot's distance (a follower further from its
    neighbour than that has its slot off the map at every step; the slots' lanes and looks
    would be laid along that length; a clearance, a fish or a margin larger than the water
    leaves it no room). At least ``MIN_FISH_SHARE`` of the diagonal: the fish's length, radius
    and control offset, preset or given (the paths and slots are sampled at a fraction of the
    fish's size: a fish of 1e-300 m asked numpy for more samples than it can count).
    """
    xmin, ymin, xmax, ymax = scenario.world.bounds
    diagonal = math.hypot(xmax - xmin, ymax - ymin)
    formation, unit = scenario.formation, scenario.world.unit
    fish, simulation = scenario.fish, scenario.simulation
    lengths = [
        ("planner.clearance", scenario.planner.clearance),
        ("fish.length", fish.length),
        ("fish.radius", fish.radius),
        ("fish.control_offset", fish.control_offset),
        ("simulation.safety_margin", simulation.safety_margin),
        ("formation.spacing", formation.spacing),
    ] + [
        (f"formation.slots[{k}].distance", slot.distance) for k, slot in enumerate(formation.slots)
    ]
    for key, length in lengths:
        if length is not None and length > diagonal:
            table.fail(
                f"must be at most the world's diagonal ({diagonal:g} {unit}), got {length:g}", key
            )
    model, floor = fish_model(scenario), MIN_FISH_SHARE * diagonal
    for name in ("length", "radius", "control_offset"):
        size = getattr(model, name)
        if size < floor:
            given = "" if getattr(fish, name) is not None else " (the preset's)"
            table.fail(
                f"must be at least {floor:g} {unit} (a ten-millionth of the world's diagonal),"
                f" got {size:g}{given}",
                f"fish.{name}",
            )


def _check_horizon(scenario: Scenario, table: _Table) -> None:
    """The time a fish needs to stop and turn round, ``dt + 4 tau_v + pi / w_max + tau_w``
    (the guard's horizon, :func:`shoal.sim.guard.holding_samples`), at most
    ``MAX_HORIZON_STEPS`` steps of ``dt``: the guard plans over each of them, for every fish
    at every step (a max_turn_rate of 1e-9 asked numpy for 234 GiB). Names the key that makes
    it long: ``dt`` when the horizon in seconds is ordinary, else its largest term."""
    fish, dt = fish_model(scenario), scenario.simulation.dt
    turn_key = "fish.turn_gears" if scenario.fish.turn_gears is not None else "fish.max_turn_rate"
    terms = {
        "fish.speed_time_constant": 4.0 * fish.speed_time_constant,
        turn_key: math.pi / fish.max_turn_rate,
        "fish.turn_time_constant": fish.turn_time_constant,
    }
    horizon = dt + sum(terms.values())
    steps = horizon / dt
    if steps > MAX_HORIZON_STEPS:
        ordinary = horizon <= MAX_HORIZON_STEPS * SimulationSettings().dt
        key = "simulation.dt" if ordinary else max(terms, key=lambda name: terms[name])
        table.fail(
            f"a fish needs {horizon:g} s to stop and turn round (dt + 4 tau_v + pi / w_max +"
            f" tau_w), {steps:,.0f} steps of {dt:g} s; at most {MAX_HORIZON_STEPS:,}",
            key,
        )


def _check_points(scenario: Scenario, table: _Table) -> None:
    """Every mission point must lie in the water, clear of the walls and inflated obstacles."""
    world, mission = scenario.world, scenario.mission
    clearance = leader_clearance(scenario)
    xmin, ymin, xmax, ymax = world.bounds
    inflated = [
        inflate_obstacle(o, clearance, scenario.planner.circle_segments) for o in world.obstacles
    ]
    labelled = [("mission.start", "start", mission.start)] + [
        (f"mission.targets[{i}]", f"target {i + 1}", p) for i, p in enumerate(mission.targets)
    ]
    why = ""
    if clearance > scenario.planner.clearance:
        why = (
            f" (the fish radius {fish_model(scenario).radius:g} plus the safety margin "
            f"{safety_margin(scenario):g})"
        )
    for key, label, (x, y) in labelled:
        here = f"{label} ({x:g}, {y:g})"
        if not (xmin <= x <= xmax and ymin <= y <= ymax):
            raise ScenarioError(
                f"{table.source}: {key}: {here} lies outside the world bounds "
                f"[{xmin:g}, {ymin:g}, {xmax:g}, {ymax:g}]"
            )
        if min(x - xmin, xmax - x, y - ymin, ymax - y) < clearance:
            raise ScenarioError(
                f"{table.source}: {key}: {here} is closer than the clearance {clearance:g}{why} "
                "to a wall"
            )
        inside = shapely.covers(inflated, shapely.points(x, y)) if inflated else []
        for j, hit in enumerate(inside):
            if hit:
                what = (
                    f"obstacle inflated by clearance {clearance:g}{why}"
                    if clearance
                    else "obstacle"
                )
                raise ScenarioError(
                    f"{table.source}: {key}: {here} lies inside world.obstacles[{j}] ({what})"
                )


def scenario_from_dict(
    data: Mapping[str, Any], source: str = "<dict>", base: str | os.PathLike[str] = "."
) -> Scenario:
    """Build and validate a :class:`Scenario` from plain data (as parsed from TOML); files it
    names (a gridded current) are found relative to ``base``.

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
        fish=_read_fish(root.table("fish"), world.metres_per_unit),
        formation=_read_formation(root.table("formation")),
        controller=_read_controller(root.table("controller")),
        simulation=_read_simulation(root.table("simulation")),
        current=_read_current(root.table("current"), world, Path(base)),
        name=root.string("name", ""),
        seed=root.integer("seed", 0, minimum=0, maximum=2**63 - 1),
        source=source,
    )
    root.finish()
    _check_costs(scenario, root)
    _check_lengths(scenario, root)
    _check_horizon(scenario, root)
    _check_points(scenario, root)
    check_formation(
        school_formation(scenario), fish_model(scenario).radius, safety_margin(scenario), source
    )
    return scenario


def read_scenario_data(path: str | os.PathLike[str]) -> dict[str, Any]:
    """The plain data of the scenario file at ``path`` (TOML parsed, not yet validated).

    Raises
    ------
    ScenarioError
        If the file cannot be read, is not UTF-8, or is not valid TOML (line and column given).
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8-sig")  # a byte-order mark is not TOML
    except OSError as error:
        raise ScenarioError(f"{path}: cannot read the file: {error.strerror}") from None
    except UnicodeDecodeError:
        raise ScenarioError(f"{path}: the file is not UTF-8 text") from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as error:
        raise ScenarioError(f"{path}: invalid TOML: {error}") from None


def load_scenario(
    path: str | os.PathLike[str], changes: Mapping[str, Any] | None = None
) -> Scenario:
    """Read and validate the scenario file at ``path``, with optional dotted-key ``changes``
    (``{"formation.followers": 5}``, as ``--set`` gives them) written over the file's values
    before validation.

    Raises
    ------
    ScenarioError
        If the file cannot be read, is not valid TOML (line and column given), or describes an
        invalid scenario (with the changes made).
    ArgumentError
        If ``path`` is not a path or ``changes`` not a mapping.
    """
    check_argument(path, (str, os.PathLike), "load_scenario: path", "a path")
    check_argument(changes, (Mapping, type(None)), "load_scenario: changes", "a mapping")
    path = Path(path)
    data = read_scenario_data(path)
    source = str(path)
    if changes:
        source += " (with --set)"
        data = apply_changes(_switched(data, changes), changes, source)
    scenario = scenario_from_dict(data, source=source, base=path.parent)
    if not scenario.name:
        scenario = replace(scenario, name=path.stem)
    return scenario


def with_changes(
    scenario: Scenario, changes: Mapping[str, Any], source: str | None = None
) -> Scenario:
    """A new, validated scenario: ``scenario`` with each dotted key of ``changes`` set, as
    ``Scenario.with_changes`` offers it.

    ``with_changes(s, {"formation.followers": 5, "controller.kind": "l-psi"})``: keys and values
    are checked exactly as in a scenario file, on the scenario's resolved values (every default
    filled in).

    Raises
    ------
    ScenarioError
        One line naming the dotted key, as for a file.
    """
    check_argument(changes, Mapping, "with_changes: changes", "a mapping of dotted keys")
    if source is None:
        mark = " (with changes)"
        source = scenario.source + ("" if scenario.source.endswith(mark) else mark)
    data = _switched(scenario_to_dict(scenario), changes)
    data = apply_changes(data, changes, source)
    return scenario_from_dict(data, source=source)


def _switched(data: dict[str, Any], changes: Mapping[str, Any]) -> dict[str, Any]:
    """``data`` without the keys that ``changes`` make wrong by switching a choice they hang
    on, unless the changes set them too: a current's keys when ``current.kind`` changes
    (``--set current.kind='none'`` on a file with a vortex), the leg method when
    ``planner.cost`` does (time legs are grid legs; back to distance, the default legs)."""
    return _current_kind_switched(_cost_switched(data, changes), changes)


def _cost_switched(data: dict[str, Any], changes: Mapping[str, Any]) -> dict[str, Any]:
    cost = changes.get("planner.cost")
    planner = data.get("planner")
    if not isinstance(cost, str) or not isinstance(planner, Mapping) or "planner.legs" in changes:
        return data
    if planner.get("cost", "distance") == cost:
        return data
    return {**data, "planner": {k: v for k, v in planner.items() if k != "legs"}}


def _current_kind_switched(data: dict[str, Any], changes: Mapping[str, Any]) -> dict[str, Any]:
    kind = changes.get("current.kind")
    current = data.get("current")
    if not isinstance(kind, str) or not isinstance(current, Mapping):
        return data
    if current.get("kind", "none") == kind:
        return data
    keep = set(CURRENT_KEYS.get(kind, ())) | {"kind", "tide_amplitude", "tide_period"}
    kept = {
        key: value for key, value in current.items() if key in keep or f"current.{key}" in changes
    }
    return {**data, "current": kept}


def check_scenario(scenario: Scenario) -> Scenario:
    """Validate a scenario made in code (``dataclasses.replace`` checks nothing) exactly as a
    file is read; returns it unchanged. ``plan`` and ``Simulation`` call it on what they get.

    Raises
    ------
    ScenarioError
        On the first problem, naming the scenario's source and the dotted key.
    ArgumentError
        When ``scenario`` is not a :class:`Scenario` at all.
    """
    check_argument(scenario, Scenario, "scenario")
    scenario_from_dict(scenario_to_dict(scenario), source=scenario.source)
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
    check_argument(scenario, Scenario, "scenario_to_dict: scenario")
    return cast(dict[str, Any], _plain(scenario))


def _toml_value(value: Any) -> str:
    """One TOML value on one line: arrays and tables inline."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int | float):
        if not math.isfinite(value):
            raise ValueError(f"a scenario value is not finite: {value}")
        return repr(value)
    if isinstance(value, str):
        return json.dumps(value)  # JSON's escapes are TOML basic-string escapes
    if isinstance(value, list | tuple):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    if isinstance(value, Mapping):
        return "{ " + ", ".join(f"{k} = {_toml_value(v)}" for k, v in value.items()) + " }"
    raise TypeError(f"cannot write {type(value).__name__} as TOML")


def _toml_table(data: Mapping[str, Any], name: str) -> list[str]:
    lines = [f"[{name}]"] if name else []
    tables = {k: v for k, v in data.items() if isinstance(v, Mapping)}
    for key, value in data.items():
        if key in tables:
            continue
        line = f"{key} = {_toml_value(value)}"
        if len(line) > 100 and isinstance(value, list | tuple):  # an item per line
            line = f"{key} = [\n" + "".join(f"  {_toml_value(v)},\n" for v in value) + "]"
        lines.append(line)
    for key, table in tables.items():
        lines += ["", *_toml_table(table, f"{name}.{key}" if name else key)]
    return lines


def scenario_toml(data: Mapping[str, Any]) -> str:
    """Plain scenario data (``scenario_to_dict``'s, or a file's) as the text of a TOML file:
    top-level keys, then a ``[table]`` per table, points and obstacles inline (an item per
    line where an array is long). ``tomllib.loads`` of it gives ``data`` back."""
    lines = _toml_table(data, "")
    return "\n".join(lines).lstrip("\n") + "\n"
