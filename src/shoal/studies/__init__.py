"""Studies: many runs at once. Scenario generators (:mod:`~shoal.studies.generate`) and
sweeps over settings, seeds and scenarios on Dask (:mod:`~shoal.studies.sweep`)."""

from __future__ import annotations

from .generate import KINDS, generate

__all__ = ["KINDS", "generate"]
