"""Property tests over generated scenarios (Hypothesis): valid ones plan and run without a crash,
a NaN or a hang, keep their clearance, and end with a named status; mutated documents give one
line and nothing else.

CI runs the default profile (a few hundred documents, some dozens of runs); by hand,
``HYPOTHESIS_PROFILE=thorough SHOAL_MUTATIONS=3000 pytest tests/test_properties.py`` tries 1000
scenarios and 3000 mutated documents.
"""

from __future__ import annotations

import copy
import math
import os
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from shoal import plan
from shoal.errors import InfeasibleMissionError, ScenarioError
from shoal.scenario import leader_clearance, scenario_from_dict
from shoal.sim import simulate

settings.register_profile(
    "ci",
    max_examples=80,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much],
)
settings.register_profile(
    "thorough",
    max_examples=1000,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much],
)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))

STATUSES = {"completed", "timeout", "collision"}


@st.composite
def documents(draw: st.DrawFn) -> dict[str, Any]:
    """A scenario document as TOML would give it: any unit, a world of 5-300 of it, up to six
    circles and polygons, one to six targets, up to five followers in any shape, either
    controller, a short run. Points may fall in obstacles (then the document is invalid)."""
    unit = draw(st.sampled_from(["m", "dm", "cm"]))
    scale = {"m": 1.0, "dm": 10.0, "cm": 100.0}[unit]
    width = draw(st.floats(8.0, 60.0)) * scale
    height = draw(st.floats(8.0, 60.0)) * scale
    inside = st.tuples(st.floats(0.05, 0.95), st.floats(0.05, 0.95)).map(
        lambda p: [p[0] * width, p[1] * height]
    )
    obstacles = []
    for _ in range(draw(st.integers(0, 6))):
        cx, cy = draw(inside)
        size = draw(st.floats(0.2, 2.5)) * scale
        if draw(st.booleans()):
            obstacles.append({"shape": "circle", "center": [cx, cy], "radius": size})
        else:
            obstacles.append(
                {
                    "shape": "polygon",
                    "vertices": [[cx, cy], [cx + size, cy], [cx + 0.5 * size, cy + size]],
                }
            )
    return {
        "seed": draw(st.integers(0, 1000)),
        "world": {"bounds": [0.0, 0.0, width, height], "unit": unit, "obstacles": obstacles},
        "mission": {
            "start": draw(inside),
            "targets": draw(st.lists(inside, min_size=1, max_size=6)),
            "return_to_start": draw(st.booleans()),
        },
        "formation": {
            "shape": draw(st.sampled_from(["column", "line", "wedge", "diamond"])),
            "followers": draw(st.integers(0, 5)),
        },
        "controller": {"kind": draw(st.sampled_from(["fuzzy", "l-psi"]))},
        "simulation": {"max_time": 40.0},
    }


def _valid_or_refused(document: dict[str, Any]) -> Any:
    """The scenario, or None when it is refused in one line naming the source."""
    try:
        return scenario_from_dict(document, source="generated.toml")
    except ScenarioError as error:
        message = str(error)
        assert "\n" not in message and message.startswith("generated.toml: "), message
        return None


@given(documents())
def test_generated_scenarios_plan_and_run_to_a_named_end(document: dict[str, Any]) -> None:
    scenario = _valid_or_refused(document)
    if scenario is None:
        event("refused at load")
        return
    try:
        tour = plan(scenario)
    except InfeasibleMissionError as error:  # a target walled in: said in one line
        assert "\n" not in str(error)
        event("infeasible")
        return
    assert math.isfinite(tour.length) and tour.length >= 0.0
    assert tour.min_clearance >= leader_clearance(scenario) - 1e-9
    try:
        result = simulate(scenario, tour)
    except ScenarioError as error:  # a school with no room at the start, or every target
        message = str(error)  # within the default target radius of the start (not on it)
        assert "\n" not in message
        assert "formation" in message or "take in every target from the start" in message
        event("no room at the start" if "formation" in message else "done at the start")
        return
    event(f"run: {result.status}")
    assert result.status in STATUSES
    assert np.isfinite(result.poses).all() and np.isfinite(result.speeds).all()
    if scenario.simulation.safety and result.status != "collision":
        assert not result.collisions


def _mutations(document: dict[str, Any]) -> list[tuple[list[str], Any]]:
    """Every (path of keys, value) leaf of the document."""
    leaves: list[tuple[list[str], Any]] = []

    def walk(node: Any, path: list[str]) -> None:
        if isinstance(node, dict):
            for key, value in node.items():
                walk(value, [*path, key])
        else:
            leaves.append((path, node))

    walk(document, [])
    return leaves


BAD_VALUES = st.one_of(
    st.just("text"),
    st.just(True),
    st.just([1, 2, 3]),
    st.just({"nested": 1}),
    st.just(-1),
    st.just(0),
    st.just(1e308),
    st.just(-1e308),
    st.just(float("nan")),
    st.just(float("inf")),
    st.integers(-(10**12), 10**12),
)


@settings(max_examples=int(os.environ.get("SHOAL_MUTATIONS", "300")))
@given(documents(), st.data())
def test_mutated_documents_are_refused_in_one_line_or_accepted(
    document: dict[str, Any], data: st.DataObject
) -> None:
    mutated = copy.deepcopy(document)
    path, _ = data.draw(st.sampled_from(_mutations(mutated)))
    node = mutated
    for key in path[:-1]:
        node = node[key]
    if data.draw(st.booleans()):
        node[path[-1]] = data.draw(BAD_VALUES)  # a wrong value
    else:
        node[path[-1] + "x"] = node.pop(path[-1])  # a misspelt key
    scenario = _valid_or_refused(mutated)
    if scenario is not None:  # the mutation happened to be valid: still a sound scenario
        assert scenario.formation.followers >= 0 and scenario.simulation.dt > 0


@pytest.mark.parametrize("followers", [0, 3])
def test_the_generator_makes_valid_scenarios_too(followers: int) -> None:
    """An oracle for the generator itself: a document with no obstacles is valid."""
    document = {
        "world": {"bounds": [0.0, 0.0, 20.0, 20.0]},
        "mission": {"start": [2.0, 2.0], "targets": [[18.0, 18.0]]},
        "formation": {"followers": followers},
        "simulation": {"max_time": 40.0},
    }
    assert _valid_or_refused(document) is not None
