"""The scenario's schema: frozen dataclasses, one per table of a scenario file, and nothing else.

Every field has its documented default. This module imports no other part of shoal: the domain
modules (fish, formation, planning, controllers, simulation) read their settings from it, and
:mod:`shoal.scenario` reads, validates and writes scenario files into it.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, Literal

__all__ = [
    "EXACT_MAX_POINTS",
    "METRES_PER_UNIT",
    "Circle",
    "ColonySettings",
    "ControllerSettings",
    "CurrentSettings",
    "FishSettings",
    "FormationSettings",
    "GridSettings",
    "Mission",
    "Obstacle",
    "PlannerSettings",
    "Polygon",
    "Scenario",
    "SimulationSettings",
    "Slot",
    "World",
]

Point2 = tuple[float, float]
LengthUnit = Literal["m", "dm", "cm"]
LegMethod = Literal["visibility", "grid-aco", "grid-astar"]
OrderMethod = Literal["mmas", "acs", "ant-system", "exact", "nearest"]
LocalSearch = Literal["auto", "2-opt", "2-opt+or-opt", "or-opt", "none"]
GridRule = Literal["bounded", "paper"]
FishDrive = Literal["gears", "continuous"]
FormationShape = Literal["column", "line", "wedge", "diamond", "custom"]
ControllerKind = Literal["fuzzy", "l-psi"]
DefuzzificationName = Literal["mom", "centroid", "bisector", "som", "lom"]
LegCost = Literal["distance", "time"]
SteeringLayer = Literal["barrier", "reactive"]
CurrentKind = Literal["none", "uniform", "vortex", "shear", "grid"]
FlowAxis = Literal["x", "y"]

#: The most mission points (start and targets) the exact order (Held-Karp) takes.
EXACT_MAX_POINTS = 16

#: Metres per unit of length, for each unit a scenario may use.
METRES_PER_UNIT: dict[str, float] = {"m": 1.0, "dm": 0.1, "cm": 0.01}


@dataclass(frozen=True)
class Circle:
    """A round obstacle: ``center`` (x, y) and ``radius`` in world units."""

    center: Point2
    radius: float


@dataclass(frozen=True)
class Polygon:
    """A polygonal obstacle: a simple polygon given by its vertices (x, y), in either order."""

    vertices: tuple[Point2, ...]


Obstacle = Circle | Polygon


@dataclass(frozen=True)
class World:
    """The water: walls at ``bounds`` = (xmin, ymin, xmax, ymax), and obstacles inside.

    All lengths of a scenario are in ``unit``. The water is at most 100 km either way; its
    corners, and the obstacles, at most 1000 km from the origin.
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
        recommends; with 2-opt and Or-opt (``"auto"`` beyond 12 points, or
        ``"2-opt+or-opt"``) one ant per four points, at least 12, which find the optimum of
        TSPLIB's 51-100 city instances in every seed several times sooner.
    iterations : int
        NC_max, the number of colony iterations (paper: 50).
    pheromone_weight : float
        alpha, the exponent of the pheromone in the transition rule (paper eq. 1: 2); 0..10.
    heuristic_weight : float
        beta, the exponent of the visibility 1/d_ij (paper eq. 1: 2); 0..10.
    evaporation_rate : float
        rho in [0.001, 1], the share of pheromone that evaporates each iteration (paper eq. 2:
        0.5).
    deposit : float
        Q, the pheromone an ant lays is Q / L_k (paper eq. 2: 0.5); at most 1000.
    local_search : {"auto", "2-opt", "2-opt+or-opt", "or-opt", "none"}
        Improvement applied to every ant's tour before the pheromone update. ``"auto"``
        (default): 2-opt up to 12 points, 2-opt then Or-opt beyond. On asymmetric costs (legs
        priced in time) every choice but "none" is Or-opt (2-opt reverses stretches).
    """

    ants: int | None = None
    iterations: int = 50
    pheromone_weight: float = 2.0
    heuristic_weight: float = 2.0
    evaporation_rate: float = 0.5
    deposit: float = 0.5
    local_search: LocalSearch = "auto"


@dataclass(frozen=True)
class GridSettings:
    """The grid ant colony of paper 3.1 that finds each leg (``[planner.grid]``).

    Attributes
    ----------
    resolution : float or None
        Spacing of the grid nodes in world units; ``None`` (the default) is 1/100 of the longer
        side of the world, or 1/20 of the shorter where that is less (water more than five
        times longer than wide).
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
    cost : {"distance", "time"}
        What a leg costs: its length (default), or the time the leader takes to swim it at its
        cruise speed through the scenario's current (legs on a 16-neighbour grid, asymmetric:
        ``legs`` must then be ``"grid-astar"``, which is what it becomes if left out).
    circle_segments : int
        Chords per full turn used to approximate circles and rounded corners from outside.
    colony : ColonySettings
    grid : GridSettings
    """

    clearance: float = 0.0
    legs: LegMethod = "visibility"
    order: OrderMethod = "mmas"
    cost: LegCost = "distance"
    circle_segments: int = 32
    colony: ColonySettings = field(default_factory=ColonySettings)
    grid: GridSettings = field(default_factory=GridSettings)


@dataclass(frozen=True)
class FishSettings:
    """The robotic fish (``[fish]``); every length in world units, unset keys from the preset.

    Attributes
    ----------
    preset : {"pku"}
        A PKU-class fish (:func:`shoal.fish.pku_fish`): 0.4 m long, top speed 0.3 m/s, yaw rate
        0.75 rad/s at full rudder, lags 1.5 s and 0.5 s, collision radius 0.1 m, controlled
        point 0.1 m ahead; converted to the world's unit.
    length, radius, max_speed, control_offset : float, optional
        Body length, collision disc radius, speed of gear 15 (at most 10 m/s), Desai's offset d;
        the lengths at most the world's diagonal.
    max_turn_rate : float, optional
        Yaw rate at direction gear +-7, rad/s.
    speed_time_constant, turn_time_constant : float, optional
        First-order lags of speed and yaw rate, 0..600 s.
    speed_gears : list of 16 floats, optional
        Speed of each speed gear 0..15 (gear 0 = 0, gear 15 at most 10 m/s); default linear up
        to ``max_speed``.
    turn_gears : list of 15 floats, optional
        Yaw rate of each direction gear -7..7 (negative gears turn left, i.e. positive rate;
        at most 100 rad/s either way); default linear up to ``max_turn_rate``.
    drive : {"gears", "continuous"}
        ``"gears"`` (default) quantises every command to the gears, as on the real fish.
    """

    preset: Literal["pku"] = "pku"
    length: float | None = None
    radius: float | None = None
    max_speed: float | None = None
    max_turn_rate: float | None = None
    speed_time_constant: float | None = None
    turn_time_constant: float | None = None
    control_offset: float | None = None
    speed_gears: tuple[float, ...] | None = None
    turn_gears: tuple[float, ...] | None = None
    drive: FishDrive = "gears"


@dataclass(frozen=True)
class Slot:
    """A follower's place: ``distance`` l_d and ``bearing`` psi_d (degrees; 180 = straight
    behind, positive counter-clockwise, i.e. to the reference's left) from fish ``reference``
    (0 = the leader, k = follower k)."""

    reference: int
    distance: float
    bearing: float


@dataclass(frozen=True)
class FormationSettings:
    """The school's formation (``[formation]``).

    Attributes
    ----------
    shape : {"column", "line", "wedge", "diamond", "custom"}
        ``column`` (the paper's): each follower behind the one before; ``line``: abreast of the
        leader, alternating right and left; ``wedge``: a V behind the leader; ``diamond``: a
        diamond lattice behind the leader; ``custom``: the ``slots`` given.
    followers : int
        Number of followers (the school is followers + 1 fish); default 1. Ignored for custom.
    spacing : float, optional
        l_d between neighbours, in world units; default 1.5 body lengths; at most the world's
        diagonal (so is a custom slot's ``distance``).
    angle : float
        Half-angle of the wedge, degrees from straight behind (default 35).
    slots : list of {reference, distance, bearing}
        The followers' slots for ``custom``.
    """

    shape: FormationShape = "column"
    followers: int = 1
    spacing: float | None = None
    angle: float = 35.0
    slots: tuple[Slot, ...] = ()


@dataclass(frozen=True)
class ControllerSettings:
    """How followers keep their slots (``[controller]``).

    Attributes
    ----------
    kind : {"fuzzy", "l-psi"}
        The paper's two Mamdani controllers (default), or Desai's separation-bearing law.
    distance_gain, bearing_gain : float
        a1 and a2 of the l-psi law (1/s, at most 1000), default 0.5 and 0.5.
    defuzzification : {"mom", "centroid", "bisector", "som", "lom"}
        Of the fuzzy controller; the paper's maximum membership is ``"mom"`` (default).
    resolution : int
        Samples of the fuzzy output universes (default 101, as MATLAB evaluates).
    feedforward : bool
        The fuzzy controller's speed feed-forward (default true): its speed gear is moved by as
        many gears as the follower's slot runs faster or slower than the middle gear ME, down
        to a stop; false: the paper's rules alone (gears 1..15). See
        :mod:`shoal.controllers.fuzzy`.
    """

    kind: ControllerKind = "fuzzy"
    distance_gain: float = 0.5
    bearing_gain: float = 0.5
    defuzzification: DefuzzificationName = "mom"
    resolution: int = 101
    feedforward: bool = True


@dataclass(frozen=True)
class SimulationSettings:
    """The simulation (``[simulation]``).

    Attributes
    ----------
    dt : float
        Fixed time step, 0.0001..1 s (default 0.1).
    max_time : float, optional
        Give up (status ``timeout``) after this many seconds; default three times the time the
        leader needs for the plan at its cruise gear, plus a minute.
    leader_gear : int
        The leader's cruise speed gear (default 8, the fuzzy speed controller's middle set).
    lookahead : float, optional
        The leader's pure-pursuit look-ahead distance; default one body length.
    target_radius : float, optional
        The leader counts a target as visited within this distance; default half a body length.
    safety_margin : float, optional
        Extra distance on top of the fish radius that the path keeps from obstacles and walls,
        and that the followers' slots keep when the safety layer squeezes them; default half
        the fish radius; at most the world's diagonal.
    ease_off : float
        Formation feedback (default 0, off): the leader slows by up to this share of its speed
        (at most 0.9) while its furthest-behind follower lags its slot, easing from half a body
        length behind to the whole share at two body lengths.
    stall_time : float
        The watchdog (s, default 300): a run whose leader has not moved one body length further
        along its path for this long ends with status ``"stalled"``, naming the fish in its way
        (0 switches the watchdog off).
    safety : bool
        The safety layer (default true): followers' slots that fall too close to obstacles or
        walls are squeezed towards the leader's trail, a reactive layer turns and slows fish
        about to come too close to anything, and the guard (:mod:`shoal.sim.guard`) sends no
        command after which a fish could not brake to a stop clear of everything. Off, every
        fish swims exactly as its controller says, and may collide.
    rejoin : bool
        Followers that have lost their slot rejoin it (default true): one more than 1.5 body
        lengths from its slot, no nearer to it for 5 s, and held there by the safety layers or
        with an obstacle between them, swims at top speed straight for its slot while it is in
        view, else by the shortest way round the obstacles back to the leader's path and along
        it, until its slot is near and in view (:mod:`shoal.sim.rejoin`). Off, every follower
        is driven by its controller alone.
    narrowing : bool
        A wide school narrows ahead of cluttered water (default true, with ``safety``): once a
        second it looks along the leader's path as far as it swims while it narrows, and takes
        the widest of its shape, 3/4, 1/2 and 1/4 of the way from single file, and single file
        whose slots all keep clear of everything there; it narrows to that at once and widens
        once three looks in a row have found a wider one clear, its slots moving no faster than
        half the fish's spare speed, top less cruise (:func:`shoal.sim.slots.narrowing`). Off, only
        each slot that falls too close to something is squeezed, on its own. A column is not
        narrowed.
    steering : {"barrier", "reactive"}
        The safety layer in front of the guard (with ``safety``): ``"barrier"`` (default) moves
        each command as little as keeps every distance, by control barrier functions
        (:mod:`shoal.sim.barrier`); ``"reactive"`` turns and slows a fish about to come too
        close by rules (:mod:`shoal.sim.avoid`), shoal's layer before 0.4.
    """

    dt: float = 0.1
    max_time: float | None = None
    leader_gear: int = 8
    lookahead: float | None = None
    target_radius: float | None = None
    safety_margin: float | None = None
    stall_time: float = 300.0
    ease_off: float = 0.0
    safety: bool = True
    rejoin: bool = True
    narrowing: bool = True
    steering: SteeringLayer = "barrier"


@dataclass(frozen=True)
class CurrentSettings:
    """The water's own motion (``[current]``); velocities in world units per second.

    Only the keys of the chosen ``kind`` are given (the others stay ``None``).

    Attributes
    ----------
    kind : {"none", "uniform", "vortex", "shear", "grid"}
        ``"none"`` (default): still water.
    velocity : (vx, vy)
        ``uniform``: the same everywhere.
    center, circulation, core_radius
        ``vortex``: a Lamb-Oseen vortex (:class:`shoal.currents.Vortex`); circulation in
        units^2/s, positive counter-clockwise.
    axis, speed, centre_line, half_width
        ``shear``: a river along ``axis`` ("x" or "y") with a parabolic profile of peak
        ``speed`` (signed) on the line ``centre_line`` across it, still beyond ``half_width``.
    file : str
        ``grid``: an ``.npz`` (arrays ``x``, ``y``, ``u``, ``v``) or NetCDF ``.nc`` file
        (variables ``u``, ``v`` on coordinates ``y``, ``x``; needs the ``currents`` extra),
        bilinear between nodes; relative to the scenario file. It must cover the water.
    tide_amplitude, tide_period : float
        A tidal cycle scaling the whole field by ``1 + a sin(2 pi t / T)`` (default a = 0).
    """

    kind: CurrentKind = "none"
    velocity: Point2 | None = None
    center: Point2 | None = None
    circulation: float | None = None
    core_radius: float | None = None
    axis: FlowAxis | None = None
    speed: float | None = None
    centre_line: float | None = None
    half_width: float | None = None
    file: str | None = None
    tide_amplitude: float = 0.0
    tide_period: float | None = None


@dataclass(frozen=True)
class Scenario:
    """A whole mission as read from a scenario file."""

    world: World
    mission: Mission
    planner: PlannerSettings = field(default_factory=PlannerSettings)
    fish: FishSettings = field(default_factory=FishSettings)
    formation: FormationSettings = field(default_factory=FormationSettings)
    controller: ControllerSettings = field(default_factory=ControllerSettings)
    simulation: SimulationSettings = field(default_factory=SimulationSettings)
    current: CurrentSettings = field(default_factory=CurrentSettings)
    name: str = ""
    seed: int = 0
    source: str = field(default="<dict>", compare=False)

    def with_changes(self, changes: Mapping[str, Any]) -> Scenario:
        """A new scenario with each dotted key of ``changes`` set, validated exactly as a
        scenario file is: ``scenario.with_changes({"formation.followers": 5})``.

        Raises :class:`~shoal.errors.ScenarioError` naming the dotted key. (The reading lives
        in :func:`shoal.scenario.with_changes`; it is imported here when called, so that the
        schema itself imports nothing of shoal.)
        """
        from .scenario import with_changes

        return with_changes(self, changes)
