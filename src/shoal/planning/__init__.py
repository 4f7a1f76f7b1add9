"""Planning the leader's path: legs between mission points, then the order of the targets.

The front door is :func:`plan`::

    scenario = shoal.load_scenario("examples/paper_2013.toml")
    tour = shoal.plan(scenario)
    tour.order, tour.length, tour.waypoints

Legs come from ``LEG_METHODS`` (``visibility``, ``grid-aco``, ``grid-astar``), the order from
``ORDER_METHODS`` (``mmas``, ``acs``, ``ant-system``, ``exact``, ``nearest``); the scenario's
``[planner]`` table chooses them.
"""

from __future__ import annotations

import itertools
import math
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..config import EXACT_MAX_POINTS
from ..currents import current_field, path_time
from ..errors import ArgumentError, InfeasibleMissionError, check_argument
from ..geometry import FreeSpace, build_free_space, path_clearance
from ..scenario import Scenario, check_scenario, fish_model, grid_spacing, leader_clearance
from .bounds import tour_lower_bound
from .grid import GridWalk, build_grid, grid_aco_legs, grid_astar_legs
from .legs import Legs, visibility_legs
from .order import ORDER_METHODS, TourOrder, exact_order, is_symmetric, order_tour
from .timelegs import time_legs

__all__ = [
    "LEG_METHODS",
    "ORDER_METHODS",
    "Plan",
    "cruise_speed",
    "find_legs",
    "plan",
    "plan_from_waypoints",
    "planned_time",
    "planner_rng",
    "settled_iteration",
]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

#: Up to this many mission points the exact optimum is computed beside every plan, to report
#: the gap (Held-Karp takes about a millisecond at 12 points).
OPTIMUM_MAX_POINTS = 12


@dataclass(frozen=True)
class LegResult:
    """Legs as a leg method found them, with what the method knows beyond the lengths.

    ``grid_lengths`` are the lengths on the grid before smoothing (grid methods only);
    ``colonies`` each grid leg colony's best walk and history (``grid-aco`` only). With legs
    priced in time (``cost = "time"``), ``legs.lengths`` are the legs' times (s, from row to
    column) and ``lengths`` their polylines' lengths; ``grid_lengths`` the grid paths' times.
    """

    legs: Legs
    grid_lengths: FloatArray | None = None
    colonies: dict[tuple[int, int], GridWalk] = field(default_factory=dict)
    lengths: FloatArray | None = None

    @property
    def leg_lengths(self) -> FloatArray:
        """The length of every leg (its polyline's, for legs priced in time)."""
        return self.legs.lengths if self.lengths is None else self.lengths


def _visibility(
    scenario: Scenario, free: FreeSpace, points: FloatArray, rng: np.random.Generator
) -> LegResult:
    return LegResult(visibility_legs(free, points))


def _grid_astar(
    scenario: Scenario, free: FreeSpace, points: FloatArray, rng: np.random.Generator
) -> LegResult:
    grid = build_grid(free, points, grid_spacing(scenario))
    legs, grid_lengths = grid_astar_legs(grid, free)
    return LegResult(legs, grid_lengths)


def _grid_aco(
    scenario: Scenario, free: FreeSpace, points: FloatArray, rng: np.random.Generator
) -> LegResult:
    grid = build_grid(free, points, grid_spacing(scenario))
    legs, grid_lengths, colonies = grid_aco_legs(grid, free, scenario.planner.grid, rng)
    return LegResult(legs, grid_lengths, colonies)


def _time_grid(scenario: Scenario, free: FreeSpace, points: FloatArray) -> LegResult:
    """Legs priced in time through the scenario's current (:mod:`shoal.planning.timelegs`)."""
    found = time_legs(
        free,
        points,
        grid_spacing(scenario),
        current_field(scenario.current),
        cruise_speed(scenario),
    )
    return LegResult(found.legs, found.grid_times, lengths=found.lengths)


def cruise_speed(scenario: Scenario) -> float:
    """The leader's speed through the water at its cruise gear, units/s."""
    return float(fish_model(scenario).speed_gears[scenario.simulation.leader_gear])


def planned_time(scenario: Scenario, waypoints: FloatArray) -> float:
    """The time (s) the leader takes to swim ``waypoints`` at its cruise speed through the
    scenario's current at t = 0 (:func:`shoal.currents.path_time`)."""
    field = current_field(scenario.current)
    speed = cruise_speed(scenario)
    if field is None:
        return float(np.hypot(*np.diff(waypoints, axis=0).T).sum()) / speed
    return path_time(field, waypoints, speed, 0.5 * grid_spacing(scenario))


#: The leg methods by name, all called as ``method(scenario, free, points, rng)``.
LEG_METHODS: dict[str, Callable[[Scenario, FreeSpace, FloatArray, np.random.Generator], LegResult]]
LEG_METHODS = {"visibility": _visibility, "grid-aco": _grid_aco, "grid-astar": _grid_astar}


@dataclass(frozen=True)
class Plan:
    """The leader's path: the order of the mission points and the polyline that joins them.

    Attributes
    ----------
    order : ndarray of int
        Mission point indices (0 = start, 1..n = targets in file order), from 0; a closed tour
        ends with 0.
    waypoints : (k, 2) ndarray
        The final (smoothed) path from the start through each target (and back).
    visits : ndarray of int
        For each entry of ``order``, the row of ``waypoints`` where that point is reached.
    length : float
        Length of ``waypoints``, in world units.
    min_clearance : float
        Least distance from the path to any obstacle or wall (checked on the exact shapes).
    leg_lengths : (n+1, n+1) ndarray
        Shortest leg length between every pair of mission points found by the leg method (for
        legs priced in time, the length of the fastest leg, from row to column).
    tour : TourOrder
        The order method's result, with the colony's best and mean length per iteration.
    optimum : float or None
        The exact optimum when it was computed: visibility legs + Held-Karp order (a length);
        with legs priced in time, Held-Karp on the same legs' times (s).
    leg_result : LegResult
    seconds : dict
        Wall-clock time of each stage.
    cost : {"distance", "time"}
        What the order minimised: ``length`` or ``planned_time``.
    planned_time : float
        The time (s) the leader needs to swim ``waypoints`` at its cruise speed through the
        water, in the scenario's current at t = 0 (still water: ``length`` / cruise speed).
    leg_times : (n+1, n+1) ndarray or None
        With legs priced in time, each leg's time (s, from row to column).
    lower_bound : float or None
        For missions too large for the exact optimum: a lower bound on the best tour on the
        same legs, in the objective's units (:mod:`shoal.planning.bounds`), named by
        ``bound_name`` ("Held-Karp 1-tree" or "assignment").
    """

    order: IntArray
    waypoints: FloatArray
    visits: IntArray
    length: float
    min_clearance: float
    leg_lengths: FloatArray
    tour: TourOrder
    optimum: float | None
    leg_method: str
    order_method: str
    leg_result: LegResult
    seconds: dict[str, float]
    cost: str = "distance"
    planned_time: float = math.nan
    leg_times: FloatArray | None = None
    lower_bound: float | None = None
    bound_name: str | None = None

    @property
    def bound_gap_percent(self) -> float | None:
        """How far the objective is above ``lower_bound`` at most, in percent (the order's
        true gap to the optimum is no larger)."""
        if self.lower_bound is None or self.lower_bound <= 0.0:
            return None
        return max(0.0, 100.0 * (self.tour.length / self.lower_bound - 1.0))

    @property
    def objective(self) -> float:
        """What the order minimised: ``planned_time`` (cost "time") or ``length``."""
        return self.planned_time if self.cost == "time" else self.length

    @property
    def gap_percent(self) -> float | None:
        """How far the objective is above the exact optimum, in percent (None if not
        computed)."""
        if self.optimum is None:
            return None
        if self.optimum <= 0.0:  # every point in one place: any tour is as short
            return 0.0
        gap = 100.0 * (self.objective / self.optimum - 1.0)
        return 0.0 if abs(gap) < 1e-9 else gap  # the same tour summed in another order

    def walk_history(self) -> tuple[FloatArray, FloatArray] | None:
        """The grid leg colonies' progress along this tour (``grid-aco`` legs only, else None):
        per iteration, the sum over the tour's legs of the colony's mean walk length and of its
        best walk so far, on the grid before smoothing."""
        colonies = self.leg_result.colonies
        if not colonies:
            return None
        mean = np.zeros_like(next(iter(colonies.values())).mean_history)
        best = np.zeros_like(mean)
        for a, b in itertools.pairwise(int(i) for i in self.order):
            walk = colonies[(min(a, b), max(a, b))]
            mean += walk.mean_history
            best += walk.best_history
        return mean, best

    def to_dict(self) -> dict[str, Any]:
        """Plain data for ``plan.json``."""
        gap = self.gap_percent
        return {
            "order": [int(i) for i in self.order],
            "waypoints": self.waypoints.tolist(),
            "visits": [int(i) for i in self.visits],
            "length": float(self.length),
            "min_clearance": float(self.min_clearance),
            "optimum": None if self.optimum is None else float(self.optimum),
            "gap_percent": None if gap is None else float(gap),
            "cost": self.cost,
            "planned_time": _finite(self.planned_time),
            "legs": {
                "method": self.leg_method,
                "lengths": [[_finite(v) for v in row] for row in self.leg_lengths],
                **(
                    {}
                    if self.leg_times is None
                    else {"times": [[_finite(v) for v in row] for row in self.leg_times]}
                ),
            },
            "order_method": self.order_method,
            "lower_bound": None if self.lower_bound is None else float(self.lower_bound),
            "bound_name": self.bound_name,
            "history": {
                "best": self.tour.best_history.tolist(),
                "mean": self.tour.mean_history.tolist(),
                "best_iteration": int(self.tour.best_iteration),
            },
            "seconds": {k: round(v, 6) for k, v in self.seconds.items()},
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> Plan:
        """The plan back from :meth:`to_dict`'s data (``plan.json``, ``result.json``'s plan).

        Everything ``to_dict`` wrote comes back; the legs' own polylines are known only for
        the legs of the tour (the pieces of ``waypoints`` between visits), so ``leg_result``
        gives those and raises ``KeyError`` for any other pair. The grid colonies are not kept.
        """
        order = np.asarray(data["order"], dtype=np.int64)
        waypoints = np.asarray(data["waypoints"], dtype=float).reshape(-1, 2)
        visits = np.asarray(data["visits"], dtype=np.int64)
        lengths = _matrix(data["legs"]["lengths"])
        times = _matrix(data["legs"]["times"]) if "times" in data["legs"] else None
        history = data["history"]
        pieces = {
            (int(a), int(b)): waypoints[start : stop + 1]
            for a, b, start, stop in zip(
                order[:-1], order[1:], visits[:-1], visits[1:], strict=True
            )
        }

        def path(i: int, j: int) -> FloatArray:
            if (i, j) in pieces:
                return pieces[i, j]
            return pieces[j, i][::-1]

        length = float(data["length"])
        planned = data.get("planned_time")
        return cls(
            order=order,
            waypoints=waypoints,
            visits=visits,
            length=length,
            min_clearance=float(data["min_clearance"]),
            leg_lengths=lengths,
            tour=TourOrder(
                order,
                length,
                np.asarray(history["best"], dtype=float),
                np.asarray(history["mean"], dtype=float),
                int(history["best_iteration"]),
            ),
            optimum=None if data["optimum"] is None else float(data["optimum"]),
            leg_method=str(data["legs"]["method"]),
            order_method=str(data["order_method"]),
            leg_result=LegResult(
                Legs(lengths=lengths if times is None else times, path=path),
                lengths=None if times is None else lengths,
            ),
            seconds={str(k): float(v) for k, v in data.get("seconds", {}).items()},
            cost=str(data.get("cost", "distance")),
            planned_time=math.nan if planned is None else float(planned),
            leg_times=times,
            lower_bound=None if data.get("lower_bound") is None else float(data["lower_bound"]),
            bound_name=data.get("bound_name"),
        )


def _matrix(rows: list[list[float | None]]) -> FloatArray:
    return np.array([[np.inf if v is None else v for v in row] for row in rows], dtype=float)


def settled_iteration(best: FloatArray) -> int:
    """The iteration (from 1) where a best-so-far history first reaches its final value."""
    return int(np.argmax(best <= best[-1] + 1e-9)) + 1


def _finite(value: float) -> float | None:
    return float(value) if np.isfinite(value) else None


def planner_rng(scenario: Scenario) -> tuple[np.random.Generator, np.random.Generator]:
    """The planner's two random streams (legs, order) from the scenario's seed."""
    legs_seed, order_seed, _ = np.random.SeedSequence(scenario.seed).spawn(3)
    return np.random.default_rng(legs_seed), np.random.default_rng(order_seed)


def _check_reachable(scenario: Scenario, costs: FloatArray) -> None:
    """Every target reachable from the start (and, for a closed tour, the start from it)."""
    why = f"no collision-free path keeps the clearance {leader_clearance(scenario):g}"
    if scenario.planner.cost == "time":
        why += " and makes headway against the current at the leader's cruise speed"
    if scenario.planner.cost == "time" or scenario.planner.legs != "visibility":
        why += (
            f" on a grid of {grid_spacing(scenario):g} {scenario.world.unit}"
            " (planner.grid.resolution)"
        )
    closed = scenario.mission.return_to_start
    for j in range(1, len(costs)):
        x, y = scenario.mission.points[j]
        where = f"{scenario.source}: mission.targets[{j - 1}]: target {j} ({x:g}, {y:g})"
        if not np.isfinite(costs[0, j]):
            raise InfeasibleMissionError(f"{where} cannot be reached from the start: {why}")
        if closed and not np.isfinite(costs[j, 0]):
            raise InfeasibleMissionError(f"{where}: the start cannot be reached from it: {why}")


def find_legs(
    scenario: Scenario, rng: np.random.Generator | None = None
) -> tuple[FreeSpace, LegResult]:
    """The free water and the legs between every pair of mission points, by the scenario's
    leg method."""
    planner = scenario.planner
    free = build_free_space(
        scenario.world.bounds,
        scenario.world.obstacles,
        leader_clearance(scenario),
        planner.circle_segments,
    )
    points = np.asarray(scenario.mission.points, dtype=float)
    if planner.cost == "time":
        return free, _time_grid(scenario, free, points)
    legs_rng = rng if rng is not None else planner_rng(scenario)[0]
    return free, LEG_METHODS[planner.legs](scenario, free, points, legs_rng)


def plan(scenario: Scenario, rng: np.random.Generator | int | None = None) -> Plan:
    """Plan the shortest collision-free tour of ``scenario``'s mission.

    Parameters
    ----------
    scenario : Scenario
    rng : Generator, int or None
        Source of randomness; by default two streams spawned from ``scenario.seed``, so the same
        scenario gives the same plan bit for bit.

    Raises
    ------
    ScenarioError
        If ``scenario`` (made in code, say by ``dataclasses.replace``) is not valid.
    InfeasibleMissionError
        If a target cannot be reached from the start.
    """
    check_scenario(scenario)
    if rng is not None:
        seed_or_generator = "a seed >= 0 or a Generator"
        check_argument(rng, (int, np.integer, np.random.Generator), "plan: rng", seed_or_generator)
        if isinstance(rng, bool) or (not isinstance(rng, np.random.Generator) and rng < 0):
            raise ArgumentError(f"plan: rng: expected {seed_or_generator}, got {rng!r}")
    if rng is None:
        legs_rng, order_rng = planner_rng(scenario)
    else:
        legs_rng = order_rng = np.random.default_rng(rng)
    seconds: dict[str, float] = {}
    started = time.perf_counter()
    free, leg_result = find_legs(scenario, legs_rng)
    lengths = leg_result.legs.lengths
    seconds["legs"] = time.perf_counter() - started
    _check_reachable(scenario, lengths)

    started = time.perf_counter()
    closed = scenario.mission.return_to_start
    tour = order_tour(lengths, scenario.planner.order, scenario.planner.colony, order_rng, closed)
    seconds["order"] = time.perf_counter() - started

    pieces = [leg_result.legs.path(int(a), int(b)) for a, b in itertools.pairwise(tour.order)]
    waypoints = (
        np.concatenate([pieces[0]] + [p[1:] for p in pieces[1:]])
        if pieces
        else (np.asarray([scenario.mission.start], dtype=float))
    )
    visits = np.concatenate([[0], np.cumsum([len(p) - 1 for p in pieces])]).astype(np.int64)
    length = float(np.hypot(*np.diff(waypoints, axis=0).T).sum())

    started = time.perf_counter()
    optimum = _optimum(scenario, free, leg_result, closed)
    seconds["optimum"] = time.perf_counter() - started
    bound: tuple[float | None, str | None] = (None, None)
    if optimum is None:
        started = time.perf_counter()
        bound = tour_lower_bound(lengths, closed, tour.length, is_symmetric(lengths))
        seconds["bound"] = time.perf_counter() - started
    by_time = scenario.planner.cost == "time"
    return Plan(
        order=tour.order,
        waypoints=waypoints,
        visits=visits,
        length=length,
        min_clearance=path_clearance(waypoints, scenario.world.bounds, scenario.world.obstacles),
        leg_lengths=leg_result.leg_lengths,
        tour=tour,
        optimum=optimum,
        leg_method=scenario.planner.legs,
        order_method=scenario.planner.order,
        leg_result=leg_result,
        seconds=seconds,
        cost=scenario.planner.cost,
        planned_time=planned_time(scenario, waypoints),
        leg_times=lengths if by_time else None,
        lower_bound=bound[0],
        bound_name=bound[1],
    )


def plan_from_waypoints(scenario: Scenario, waypoints: FloatArray) -> Plan:
    """A plan that follows the given polyline, from its first point to its last.

    For tests and for users who bring their own path: no legs are planned and no order is
    sought; the polyline's first point stands for the start and its last for the one target.
    """
    waypoints = np.asarray(waypoints, dtype=float).reshape(-1, 2)
    length = float(np.hypot(*np.diff(waypoints, axis=0).T).sum())
    empty = np.zeros(0)
    order = np.array([0, 1], dtype=np.int64)
    legs = Legs(lengths=np.array([[0.0, length], [length, 0.0]]), path=lambda i, j: waypoints)
    return Plan(
        order=order,
        waypoints=waypoints,
        visits=np.array([0, len(waypoints) - 1], dtype=np.int64),
        length=length,
        min_clearance=path_clearance(waypoints, scenario.world.bounds, scenario.world.obstacles),
        leg_lengths=legs.lengths,
        tour=TourOrder(order, length, empty, empty, 0),
        optimum=None,
        leg_method="given",
        order_method="given",
        leg_result=LegResult(legs),
        seconds={},
        planned_time=planned_time(scenario, waypoints),
    )


def _optimum(scenario: Scenario, free: FreeSpace, legs: LegResult, closed: bool) -> float | None:
    """Visibility legs + Held-Karp order: the exact shortest tour, for small missions."""
    n_points = len(scenario.mission.points)
    if n_points > min(OPTIMUM_MAX_POINTS, EXACT_MAX_POINTS):
        return None
    if scenario.planner.cost == "time":  # Held-Karp on the same legs' times
        return exact_order(legs.legs.lengths, closed).length
    exact_legs = (
        legs.legs
        if scenario.planner.legs == "visibility"
        else visibility_legs(free, np.asarray(scenario.mission.points, dtype=float))
    )
    return exact_order(exact_legs.lengths, closed).length
