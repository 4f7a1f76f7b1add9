"""Compiling a run's kernels ahead, part of them in a second process, for the first run after an
install.

numba compiles each kernel the first time it runs and caches it on disk; on a fresh install
that is most of the first run's time, and it is done on one core. :func:`compile_ahead` starts
a helper process that compiles about half of them (the guard, the safety layer, the contact
checks and the leader's steering: :data:`HELPER_STAGES`) into numba's cache while this process
goes on (planning, say);
:meth:`KernelsAhead.finish` then compiles the other stages here and waits for the helper, so
that the run that follows loads every kernel from the cache. Each stage is compiled by one
step of a throwaway :class:`~shoal.sim.Simulation` whose step is only the stages named, for the
scenario's own types (its fish model, controller, current): the kernels compiled are the ones
the run calls.

Nothing here changes a result: the helper writes numba's cache as a run would, and a kernel the
cache does not hold when it is called is compiled in this process as before. The helper is
started only where it can help: on a machine with two cores or more, when the cache does not
already hold the guard's kernel, with numba's JIT on (not ``NUMBA_DISABLE_JIT=1``), and unless
``SHOAL_COMPILE_AHEAD=0``.
"""

from __future__ import annotations

import dataclasses
import os
import pickle
import subprocess
import sys
from collections.abc import Collection
from pathlib import Path
from typing import IO, Any, cast

import numpy as np

from ..compiling import jit_is_off
from ..config import FormationSettings
from ..planning import plan_from_waypoints
from ..scenario import Scenario, check_scenario
from .loop import Simulation

__all__ = [
    "HELPER_STAGES",
    "KernelsAhead",
    "cache_folder",
    "compile_ahead",
    "compile_stages",
    "kernels_cached",
    "usable_cores",
]

HELPER_STAGES = frozenset({"guard", "barrier", "reactive", "fallback", "contacts", "leader"})
"""The stages whose kernels the helper process compiles: the guard, the safety layer, the
contact checks and the leader's steering, which need no followers (about half of the compile
time of a two-fish run: the share that made the first `shoal paper` the shortest, measured
against the guard and the safety layer alone, against the contact checks without the leader's
steering, and against the formation controller instead of both; earlier, against the rejoin
stage and against a second helper); this process compiles the others."""

_WORKER = "from shoal.sim.ahead import serve; serve()"


def compile_stages(
    scenario: Scenario, only: Collection[str] | None = None, skip: Collection[str] = ()
) -> None:
    """Compile, in this process, the kernels of the stages named in ``only`` (all when None)
    and not in ``skip``, for ``scenario``: one step of a run along a straight path from the
    start to the first target, with only those stages in the step. What the step computes is
    thrown away."""
    points = np.asarray(scenario.mission.points, dtype=float)  # Simulation checks the rest
    ahead = points[1] if len(points) > 1 else points[0] + (1.0, 0.0)
    sim = Simulation(scenario, plan_from_waypoints(scenario, np.vstack([points[0], ahead])))
    sim.stages = [s for s in sim.stages if (only is None or s.name in only) and s.name not in skip]
    sim.step()


def alone(scenario: Scenario) -> Scenario:
    """``scenario`` with its leader alone: the same kernels' types (they do not depend on the
    school's size), without the slots' work that setting up a school compiles (the helper
    would compile it twice: this process needs it anyway)."""
    return dataclasses.replace(scenario, formation=FormationSettings(followers=0))


def serve(source: IO[bytes] | None = None) -> None:
    """The helper process: read a pickled (scenario, stage names) from stdin and compile."""
    stream = source if source is not None else sys.stdin.buffer
    scenario, names = pickle.load(stream)
    compile_stages(scenario, names)


def usable_cores() -> int:
    """The cores this process may run on."""
    affinity = getattr(os, "sched_getaffinity", None)
    return len(affinity(0)) if affinity is not None else (os.cpu_count() or 1)


def _guard_cache() -> Any:
    """numba's disk cache of the guard's kernel, the largest: it stands for all of them."""
    from . import guard

    return cast(Any, guard.guard)._cache


def kernels_cached() -> bool:
    """Whether numba's cache already holds the guard's kernel for this source (then the rest
    is cached too, as far as a guess goes: a helper would only load what is there)."""
    try:
        index = _guard_cache()._cache_file._load_index()
    except Exception:  # a numba whose cache is laid out otherwise: start the helper
        return False
    return bool(index)


def cache_folder() -> Path | None:
    """The folder of numba's cache files for the guard's kernel (None where numba keeps its
    cache otherwise than this module knows)."""
    try:
        return Path(_guard_cache()._cache_path)
    except (AttributeError, TypeError):
        return None


@dataclasses.dataclass
class KernelsAhead:
    """A helper process compiling ``stages`` for ``scenario`` (or none: then :meth:`finish`
    compiles nothing and a run compiles as it goes)."""

    scenario: Scenario
    stages: frozenset[str]
    helper: subprocess.Popen[bytes] | None

    def finish(self) -> None:
        """Compile the other stages here, then wait for the helper (if it stopped short, a
        run compiles what it left)."""
        if self.helper is None:
            return
        compile_stages(self.scenario, skip=self.stages)
        self.helper.wait()
        self.helper = None


def compile_ahead(scenario: Scenario, stages: Collection[str] = HELPER_STAGES) -> KernelsAhead:
    """Start compiling the kernels of ``stages`` for ``scenario`` in a helper process, where
    that can help (see the module); call :meth:`KernelsAhead.finish` before the run."""
    checked = check_scenario(scenario)
    names = frozenset(stages)
    wanted = os.environ.get("SHOAL_COMPILE_AHEAD", "1") != "0"
    if not wanted or jit_is_off() or usable_cores() < 2 or kernels_cached():
        return KernelsAhead(checked, names, None)
    try:
        payload = pickle.dumps((alone(checked), names))
    except (pickle.PicklingError, TypeError, AttributeError):  # e.g. a current given as code
        return KernelsAhead(checked, names, None)
    helper = subprocess.Popen(
        [sys.executable, "-c", _WORKER],
        stdin=subprocess.PIPE,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    assert helper.stdin is not None
    try:
        with helper.stdin:
            helper.stdin.write(payload)
    except BrokenPipeError:  # the helper is gone: the run compiles everything itself
        pass
    return KernelsAhead(checked, names, helper)
