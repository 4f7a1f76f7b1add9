"""Studies: many runs at once. Scenario generators (:mod:`~shoal.studies.generate`) and
sweeps over settings, seeds and scenarios on Dask (:mod:`~shoal.studies.sweep`; Dask itself is
imported only when a sweep runs)."""

from __future__ import annotations

from .generate import KINDS, generate
from .sweep import RunSpec, expand_sweep, parse_grid, parse_seeds, run_sweep

__all__ = ["KINDS", "RunSpec", "expand_sweep", "generate", "parse_grid", "parse_seeds", "run_sweep"]
