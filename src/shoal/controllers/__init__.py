"""Formation controllers: how a follower holds its slot (l_d, psi_d) behind a reference fish.

Every controller is built once (``CONTROLLERS[name](settings, fish, metres_per_unit)``) and then
called on all followers at once with one signature::

    command, memory = controller(observation, memory, dt)

``observation`` holds arrays over the followers; ``memory`` is whatever the controller carries
from one step to the next (the fuzzy controller's previous errors), owned by the simulation
loop so that the controller itself stays a pure function.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass
from typing import NamedTuple, Protocol

import numpy as np
from numpy.typing import NDArray

from ..config import ControllerSettings
from ..errors import ScenarioError
from ..fish import FishParams, wrap_angle

__all__ = [
    "CONTROLLERS",
    "Command",
    "CommandRows",
    "Controller",
    "Observation",
    "relative_state",
    "require_float_arrays",
]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


@dataclass(frozen=True)
class Observation:
    """What every follower knows at one step; each array has one row per follower.

    Attributes
    ----------
    pose : (m, 3)
        Follower x, y, heading.
    reference_pose : (m, 3)
        Pose of each follower's reference (in the simulation: a virtual leader on the leader's
        trail; any fish or point will do).
    reference_speed, reference_turn_rate : (m,)
        v_L and w_L of the reference.
    desired_distance, desired_bearing : (m,)
        l_d and psi_d (radians) of each follower's slot, this step.
    desired_heading : (m,)
        The direction the slot moves in, radians: the leader's trail there (a column), or the
        way the slot moved since the step before (a rigid shape turned by its frame; its
        frame's heading while the slot stands or jumps).

    The engine gives its controller the same ``Observation`` at every step of a run, its
    arrays the step's, which change in place: a controller that keeps one beyond its call
    copies it.
    """

    pose: FloatArray
    reference_pose: FloatArray
    reference_speed: FloatArray
    reference_turn_rate: FloatArray
    desired_distance: FloatArray
    desired_bearing: FloatArray
    desired_heading: FloatArray

    def __post_init__(self) -> None:
        """Refuse arrays of other shapes than the docstring's (the compiled controllers would
        read past their ends): a :class:`~shoal.errors.ScenarioError` naming the field."""
        try:  # arrays, as the engine gives: their shapes compared directly
            m = self.pose.shape[0]
            ok = self.pose.shape == self.reference_pose.shape == (m, 3) and (
                self.reference_speed.shape
                == self.reference_turn_rate.shape
                == self.desired_distance.shape
                == self.desired_bearing.shape
                == self.desired_heading.shape
                == (m,)
            )
        except (AttributeError, IndexError):  # not arrays, or a pose of no dimension
            ok = False
        if not ok:
            _refuse_shapes(self)


def require_float_arrays(observation: Observation, where: str) -> None:
    """Refuse an observation whose arrays a prepared controller could not bind as they are
    (each must be a C-contiguous float64 array, so that the kernels read the very arrays the
    engine changes, not copies): a :class:`~shoal.errors.ScenarioError` naming ``where`` and
    the field."""
    for field in dataclasses.fields(Observation):
        array = getattr(observation, field.name)
        if not (
            isinstance(array, np.ndarray) and array.dtype == _FLOAT and array.flags.c_contiguous
        ):
            raise ScenarioError(
                f"{where}: Observation.{field.name} must be a C-contiguous float64 array to be "
                "prepared for (call the controller instead)"
            )


def _refuse_shapes(observation: Observation) -> None:
    """Raise a :class:`~shoal.errors.ScenarioError` naming the first field of ``observation``
    whose shape is not the docstring's (nothing, for fields that are lists of the right
    shapes)."""
    pose = np.shape(observation.pose)
    if len(pose) != 2 or pose[1] != 3:
        raise ScenarioError(
            f"Observation.pose: expected shape (m, 3), a row per follower, got {pose}"
        )
    m = pose[0]
    for name in (field.name for field in dataclasses.fields(Observation)[1:]):
        wanted = (m, 3) if name == "reference_pose" else (m,)
        shape = np.shape(getattr(observation, name))
        if shape != wanted:
            raise ScenarioError(
                f"Observation.{name}: expected shape {wanted} for the {m} followers of pose, "
                f"got {shape}"
            )


@dataclass(frozen=True)
class Command:
    """What the controllers ask of the followers: (v, w), and gears when they chose gears."""

    speed: FloatArray
    turn_rate: FloatArray
    speed_gear: IntArray | None = None
    direction_gear: IntArray | None = None


class CommandRows(NamedTuple):
    """Arrays over the followers, (m,), that a prepared controller writes its commands into
    (see :class:`Controller`): float (v, w), int64 gears."""

    speed: FloatArray
    turn_rate: FloatArray
    speed_gear: IntArray
    direction_gear: IntArray

    def check(self, m: int, where: str) -> None:
        """Refuse rows that a compiled kernel could not write ``m`` values into (each a
        writeable, C-contiguous array of shape (m,) and its dtype): a
        :class:`~shoal.errors.ScenarioError` naming ``where`` and the array."""
        for name, array in zip(self._fields, self, strict=True):
            dtype = _INTEGER if name.endswith("gear") else _FLOAT
            if not (
                isinstance(array, np.ndarray)
                and array.shape == (m,)
                and array.dtype == dtype
                and array.flags.c_contiguous
                and array.flags.writeable
            ):
                got = (
                    f"{array.dtype} {array.shape}"
                    if isinstance(array, np.ndarray)
                    else type(array).__name__
                )
                raise ScenarioError(
                    f"{where}: rows.{name} must be a writeable, contiguous {dtype} array of "
                    f"shape ({m},), a row per follower, got {got}"
                )


_FLOAT, _INTEGER = np.dtype(np.float64), np.dtype(np.int64)


class Controller(Protocol):
    """A formation controller built for one fish type.

    A controller may also have ``prepare(observation, rows)``, which returns a function
    ``step(memory, dt) -> memory``: at each call, the same commands as
    ``controller(observation, memory, dt)`` for the observation's arrays as they are then,
    written into ``rows`` (:class:`CommandRows`), and the new memory. The engine builds one
    observation a run, whose arrays it changes in place, prepares its controller for it once
    and calls ``step`` at every step: no arrays made, nothing checked again. A controller with
    ``chooses_gears = True`` writes the gears too (the fuzzy controller); one without leaves
    them alone (the l-psi law).

    A controller may also have ``current_feedforward = True``: its commands are then made
    good for a current by the engine (:mod:`shoal.sim.drift`); without it (the fuzzy
    controller) it corrects for the current through its own feedback on the errors, which are
    measured over the ground.
    """

    def initial_memory(self, followers: int) -> FloatArray: ...

    def __call__(
        self, observation: Observation, memory: FloatArray, dt: float
    ) -> tuple[Command, FloatArray]: ...


def relative_state(
    pose: FloatArray, reference_pose: FloatArray, offset: float
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Desai et al.'s (l, psi, gamma) of each follower relative to its reference.

    With the controlled point P_f = (x_f + d cos th_f, y_f + d sin th_f):
    l = |P_f - p_L|, psi = atan2(P_f - p_L) - th_L, gamma = th_L + psi - th_f (both wrapped).
    """
    heading = pose[:, 2]
    px = pose[:, 0] + offset * np.cos(heading) - reference_pose[:, 0]
    py = pose[:, 1] + offset * np.sin(heading) - reference_pose[:, 1]
    distance = np.hypot(px, py)
    bearing = wrap_angle(np.arctan2(py, px) - reference_pose[:, 2])
    gamma = wrap_angle(reference_pose[:, 2] + bearing - heading)
    return distance, bearing, gamma


def _registry() -> dict[str, Callable[[ControllerSettings, FishParams, float], Controller]]:
    from .fuzzy import create_fuzzy_controller
    from .lpsi import create_lpsi_controller

    # the l-psi law works in world units; the fuzzy sets are in cm, hence the unit
    return {
        "l-psi": lambda settings, fish, _metres_per_unit: create_lpsi_controller(settings, fish),
        "fuzzy": create_fuzzy_controller,
    }


#: The controllers by name; each builds a :class:`Controller` for one fish type.
CONTROLLERS: dict[str, Callable[[ControllerSettings, FishParams, float], Controller]] = _registry()
