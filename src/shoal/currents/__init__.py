"""Currents: water that moves, for planning legs priced in time and for fish that drift.

* :mod:`~shoal.currents.fields`: the fields (uniform, Lamb-Oseen vortex, river shear, gridded
  from a file) and a tidal scaling, each ``field(xy, t) -> (n, 2)``;
* :mod:`~shoal.currents.travel`: ground speed along a course, the crab heading that holds it,
  and the time to swim a segment or a path;
* :mod:`~shoal.currents.gridfile`: reading a gridded field (``.npz`` or NetCDF).

:func:`current_field` builds a scenario's field from its ``[current]`` table.
"""

from __future__ import annotations

from ..config import CurrentSettings
from .fields import CurrentField, GriddedCurrent, ShearCurrent, Tide, UniformCurrent, Vortex
from .gridfile import MAX_CURRENT_NODES, read_current_grid
from .travel import crab_heading, ground_speed, path_time, segment_times

__all__ = [
    "MAX_CURRENT_NODES",
    "CurrentField",
    "GriddedCurrent",
    "ShearCurrent",
    "Tide",
    "UniformCurrent",
    "Vortex",
    "crab_heading",
    "current_field",
    "ground_speed",
    "path_time",
    "read_current_grid",
    "segment_times",
]


def current_field(settings: CurrentSettings) -> CurrentField | None:
    """The field the ``[current]`` settings describe, or None for still water."""
    field = _steady_field(settings)
    if field is None or settings.tide_amplitude == 0.0 or settings.tide_period is None:
        return field
    return Tide(field, settings.tide_amplitude, settings.tide_period)


def _steady_field(s: CurrentSettings) -> CurrentField | None:
    """The field without its tide (the reader fills every key of the chosen kind)."""
    if s.kind == "uniform" and s.velocity is not None:
        return UniformCurrent(s.velocity)
    if s.kind == "vortex" and s.center and s.circulation is not None and s.core_radius:
        return Vortex(s.center, s.circulation, s.core_radius)
    if (
        s.kind == "shear"
        and s.axis
        and s.speed is not None
        and s.centre_line is not None
        and s.half_width
    ):
        return ShearCurrent(s.axis, s.speed, s.centre_line, s.half_width)
    if s.kind == "grid" and s.file is not None:
        return read_current_grid(s.file, "current.file")
    return None
