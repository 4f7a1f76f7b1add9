"""Compiling ahead (shoal.sim.ahead): the kernels compiled are the ones a run calls, and the
helper process writes them into numba's cache."""

from __future__ import annotations

import dataclasses
import json
import os
import subprocess
import sys
import textwrap

import pytest

import shoal
from conftest import EXAMPLES
from shoal.sim import ahead
from shoal.studies.generate import KINDS, generate

# Each scenario: the signatures of every stage kernel after compiling ahead (the helper's stages
# for the leader alone, the others for the school), then after the whole run. Run in a fresh
# process so that no other test has compiled anything for other types.
_SAME_TYPES = """
import json, sys, dataclasses
import shoal
from shoal.sim import ahead, avoid, barrier, contacts, guard, leader, motion, slots, drift
from shoal.controllers import fuzzy, lpsi
KERNELS = {
    "guard": guard.guard, "barrier": barrier.barrier, "reactive": avoid.avoid,
    "contacts": contacts.contacts, "lead": leader.lead, "slots": slots.formation_step,
    "to_gears": motion.to_gears, "advance": motion.advance, "make_good": drift.make_good,
    "lpsi": lpsi._lpsi, "fuzzy_errors": fuzzy._slot_errors, "fuzzy_gears": fuzzy._fuzzy_gears,
}
def signatures():
    return {name: sorted(map(str, k.signatures)) for name, k in KERNELS.items()}
report = {}
for path, changes in json.loads(sys.argv[1]):
    scenario = shoal.load_scenario(path).with_changes(changes)
    ahead.compile_stages(ahead.alone(scenario), only=ahead.HELPER_STAGES)
    ahead.compile_stages(scenario, skip=ahead.HELPER_STAGES)
    before = signatures()
    shoal.simulate(scenario, shoal.plan(scenario))
    report[path + str(changes)] = [before, signatures()]
print(json.dumps(report))
"""


def test_compiling_ahead_compiles_the_kernels_each_run_calls_and_no_others():
    cases = [
        (str(EXAMPLES / "paper_2013.toml"), {}),
        (str(EXAMPLES / "river.toml"), {}),
        (str(EXAMPLES / "vortex.toml"), {"controller.kind": "l-psi"}),
        (str(EXAMPLES / "harbour.toml"), {"simulation.steering": "reactive"}),
    ]
    done = subprocess.run(
        [sys.executable, "-c", _SAME_TYPES, json.dumps(cases)],
        capture_output=True,
        text=True,
        timeout=900,
        check=True,
    )
    report = json.loads(done.stdout.splitlines()[-1])
    assert len(report) == len(cases)
    for case, (before, after) in report.items():
        assert before == after, case  # the run compiled nothing new
        used = [name for name, sigs in after.items() if sigs]
        assert {"guard", "contacts", "lead", "slots", "advance"} <= set(used), case
        fuzzy = {"fuzzy_errors", "fuzzy_gears"}  # the inference is within fuzzy_gears
        assert "lpsi" in used or fuzzy <= set(used), case  # the controller's too
    river = report[str(EXAMPLES / "river.toml") + "{}"][1]
    assert river["make_good"] and river["barrier"]  # a current: the fallback, and the barrier


@pytest.mark.parametrize("kind", sorted(KINDS))
def test_compile_stages_steps_every_generated_kind_and_school(kind):
    scenario = generate(kind, seed=7)
    for followers in (0, 1, 9):
        school = dataclasses.replace(
            scenario, formation=dataclasses.replace(scenario.formation, followers=followers)
        )
        ahead.compile_stages(school)  # raises on any stage that cannot take a first step
    assert ahead.alone(scenario).formation.followers == 0


def test_no_helper_when_switched_off_or_cached(monkeypatch):
    scenario = shoal.load_scenario(EXAMPLES / "paper_2013.toml")
    monkeypatch.setenv("SHOAL_COMPILE_AHEAD", "0")
    assert ahead.compile_ahead(scenario).helper is None
    monkeypatch.delenv("SHOAL_COMPILE_AHEAD")
    monkeypatch.setattr(ahead, "kernels_cached", lambda: True)
    off = ahead.compile_ahead(scenario)
    assert off.helper is None
    off.finish()  # nothing to do, nothing to wait for


_HELPER = """
import sys, shoal
from shoal.sim import ahead
scenario = shoal.load_scenario(sys.argv[1])
job = ahead.compile_ahead(scenario, stages={"gears"})
assert job.helper is not None, "no helper started"
assert job.helper.wait() == 0
"""


def test_the_helper_writes_its_stages_into_numbas_cache(tmp_path):
    if len(os.sched_getaffinity(0)) < 2:
        pytest.skip("the helper process starts only with two cores or more")
    cache = tmp_path / "numba-cache"
    env = {**os.environ, "NUMBA_CACHE_DIR": str(cache)}
    env.pop("SHOAL_COMPILE_AHEAD", None)
    script = textwrap.dedent(_HELPER)
    subprocess.run(
        [sys.executable, "-c", script, str(EXAMPLES / "open_water.toml")],
        env=env,
        check=True,
        timeout=600,
    )
    written = [p.name for p in cache.rglob("*.nbi")]
    assert any(name.startswith("motion.to_gears") for name in written), written
    assert not any(name.startswith("guard.guard") for name in written), written


def test_no_kernel_is_compiled_for_read_only_arrays():
    """A read-only array (a cached one handed out as it is, say) has a type of its own to
    numba: a kernel called with one compiles a second time (measured: the slots' kernels, 3 s
    more on a first run for a school of one follower). After runs of one and of several
    followers, no kernel of shoal has a read-only array among its compiled signatures."""
    import importlib
    import pkgutil

    from numba.core.registry import CPUDispatcher

    for followers in (1, 4):
        scenario = shoal.load_scenario(EXAMPLES / "paper_2013.toml")
        scenario = scenario.with_changes({"formation.followers": followers})
        shoal.simulate(scenario, shoal.plan(scenario))
    compiled = []
    for module in pkgutil.walk_packages(shoal.__path__, "shoal."):
        if module.name.endswith("__main__"):  # (importing it runs the command line)
            continue
        loaded = importlib.import_module(module.name)
        for value in vars(loaded).values():
            if isinstance(value, CPUDispatcher) and value.py_func.__module__ == module.name:
                compiled += [(module.name, value.__name__, str(sig)) for sig in value.signatures]
    assert compiled  # (the runs compiled or loaded kernels)
    assert not [entry for entry in compiled if "readonly" in entry[2]]


_PRUNED = """
import json
from shoal.paper import paper_scenario
from shoal.sim import ahead, guard, rejoin
from shoal.fuzzy import defuzzification
scenario = paper_scenario()
ahead.compile_stages(scenario, only={"guard", "rejoin", "controller"})
kernels = {
    "holding plans": guard._plan_holding, "holding from now": guard._hold_from_now,
    "rejoin steering": rejoin.steer_rejoining, "lost followers": rejoin.find_lost,
    "curve defuzzification": defuzzification.defuzzify_curve, "guard": guard.guard,
}
print(json.dumps({name: len(kernel.signatures) for name, kernel in kernels.items()}))
"""


def test_a_still_water_mission_compiles_no_code_it_never_runs(tmp_path):
    """The paper's mission (still water, maximum-membership defuzzification, no follower lost
    at its first step) compiled on an empty cache, in a fresh process: numba compiles the
    guard and the search for lost followers, and not the moving-water holding plans, the
    steering of rejoining followers (compiled when a follower is first lost) or the curve
    phase of defuzzification: what numba's dispatchers record having compiled."""
    from shoal.paper import paper_scenario

    assert paper_scenario().current.kind == "none"  # still water
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "numba"), SHOAL_COMPILE_AHEAD="0")
    out = subprocess.run(
        [sys.executable, "-c", _PRUNED], env=env, capture_output=True, text=True, check=True
    ).stdout
    compiled = json.loads(out.splitlines()[-1])
    assert compiled == {
        "holding plans": 0,
        "holding from now": 0,
        "rejoin steering": 0,
        "lost followers": 1,
        "curve defuzzification": 0,
        "guard": 1,
    }
