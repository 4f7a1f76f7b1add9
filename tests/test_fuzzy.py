"""The fuzzy engine: membership functions and defuzzifiers by hand, scikit-fuzzy as an oracle,
.fis files, query tables, and the paper's controller as printed."""

from __future__ import annotations

import math

import numpy as np
import pytest
import skfuzzy

from shoal.controllers.fuzzy import paper_direction_system, paper_speed_system
from shoal.errors import ScenarioError
from shoal.fuzzy import (
    FuzzyVariable,
    MamdaniSystem,
    MembershipFunction,
    Rule,
    defuzzify,
    read_fis,
    write_fis,
)


def test_membership_functions_match_hand_values():
    tri = MembershipFunction("t", "trimf", (-1.0, 0.0, 2.0))
    np.testing.assert_allclose(tri([-2, -1, -0.5, 0, 1, 2, 3]), [0, 0, 0.5, 1, 0.5, 0, 0])
    shoulder = MembershipFunction("s", "trapmf", (-30.0, -30.0, -20.0, -10.0))
    np.testing.assert_allclose(shoulder([-30, -25, -20, -15, -10, 0]), [1, 1, 1, 0.5, 0, 0])
    gauss = MembershipFunction("g", "gaussmf", (2.0, 1.0))
    np.testing.assert_allclose(gauss([1.0, 3.0, -1.0]), [1, math.exp(-0.5), math.exp(-0.5)])


def test_defuzzifiers_match_hand_computed_values():
    x = np.linspace(0.0, 4.0, 401)
    # a symmetric triangle on [1, 3]: centroid, bisector and maxima all at 2
    triangle = np.clip(1 - np.abs(x - 2.0), 0, None)
    for method in ["centroid", "bisector", "mom", "som", "lom"]:
        assert defuzzify(x, triangle, method) == pytest.approx(2.0, abs=1e-9)
    # a trapezoid with feet at 0.5 and 3.5 and slopes 2, clipped at 0.5: plateau [0.75, 3.25]
    plateau = np.minimum(0.5, np.clip(np.minimum((x - 0.5) / 0.5, (3.5 - x) / 0.5), 0, None))
    assert defuzzify(x, plateau, "mom") == pytest.approx(2.0, abs=1e-9)
    assert defuzzify(x, plateau, "som") == pytest.approx(0.75, abs=1e-9)
    assert defuzzify(x, plateau, "lom") == pytest.approx(3.25, abs=1e-9)
    # a ramp y = x / 4 on [0, 4]: centroid 8/3, bisector where x^2 / 8 = 1, x = sqrt(8)
    ramp = x / 4.0
    assert defuzzify(x, ramp, "centroid") == pytest.approx(8.0 / 3.0, abs=1e-9)
    assert defuzzify(x, ramp, "bisector") == pytest.approx(math.sqrt(8.0), abs=1e-9)


def _skfuzzy_output(system: MamdaniSystem, values, method: str) -> float:
    """The same Mamdani inference written with scikit-fuzzy's own functions."""
    universe = system.universe
    degrees = []
    for value, variable in zip(values, system.inputs, strict=True):
        v = min(max(value, variable.range[0]), variable.range[1])
        grid = np.linspace(*variable.range, 1201)
        degrees.append(
            [skfuzzy.interp_membership(grid, _skfuzzy_mf(grid, mf), v) for mf in variable.sets]
        )
    aggregated = np.zeros_like(universe)
    for rule in system.rules:
        strength = min(degrees[i][a] for i, a in enumerate(rule.antecedents))
        curve = _skfuzzy_mf(universe, system.output.sets[rule.consequent])
        aggregated = np.fmax(aggregated, np.fmin(strength, curve))
    return float(skfuzzy.defuzz(universe, aggregated, method))


def _skfuzzy_mf(x, mf):
    if mf.shape == "trimf":
        return skfuzzy.trimf(x, list(mf.params))
    if mf.shape == "trapmf":
        return skfuzzy.trapmf(x, list(mf.params))
    return skfuzzy.gaussmf(x, mf.params[1], mf.params[0])


@pytest.mark.parametrize("method", ["centroid", "mom"])
@pytest.mark.parametrize("build", [paper_speed_system, paper_direction_system])
def test_agrees_with_scikit_fuzzy_on_random_inputs(build, method):
    system = build(method, resolution=141)
    rng = np.random.default_rng(0 if method == "mom" else 1)
    low = np.array([v.range[0] for v in system.inputs]) * 1.1
    high = np.array([v.range[1] for v in system.inputs]) * 1.1
    inputs = rng.uniform(low, high, size=(250, 2))
    ours = system.evaluate(inputs)
    theirs = np.array([_skfuzzy_output(system, row, method) for row in inputs])
    np.testing.assert_allclose(ours, theirs, atol=1e-6)


def test_paper_rule_tables_as_printed():
    speed = paper_speed_system()
    names = [
        [speed.output.sets[r.consequent].name for r in speed.rules[5 * i : 5 * i + 5]]
        for i in range(5)
    ]
    assert names[0] == ["VS", "VS", "LS", "LS", "LS"]
    assert names[4] == ["LF", "LF", "LF", "VF", "VF"]
    direction = paper_direction_system()
    names = [
        [direction.output.sets[r.consequent].name for r in direction.rules[5 * i : 5 * i + 5]]
        for i in range(5)
    ]
    assert names[2] == ["LS", "LS", "ME", "RS", "RS"]
    # at zero error and zero change both controllers sit in the middle set
    assert speed(0.0, 0.0) == pytest.approx(8.0)
    assert direction(0.0, 0.0) == pytest.approx(0.0)
    # full error: the fastest gear and a hard right turn
    assert speed(30.0, 6.0) == pytest.approx(15.0)
    # a hard right turn: the mean of the samples of the RB plateau [4, 7]
    samples = direction.universe
    assert direction(60.0, 15.0) == pytest.approx(samples[samples >= 4.0 - 1e-12].mean())


def test_mom_jumps_where_centroid_is_smooth():
    mom = paper_speed_system("mom")
    centroid = paper_speed_system("centroid")
    e = np.linspace(-12, 12, 2401)
    inputs = np.stack([e, np.zeros_like(e)], axis=1)
    jump_mom = np.max(np.abs(np.diff(mom.evaluate(inputs))))
    jump_centroid = np.max(np.abs(np.diff(centroid.evaluate(inputs))))
    assert jump_mom >= 1.0  # a tiny change of input moves the output by a gear or more
    assert jump_centroid < 0.1


def test_fis_round_trip(tmp_path):
    system = paper_direction_system("centroid", resolution=101)
    path = tmp_path / "direction.fis"
    write_fis(system, path)
    text = path.read_text()
    assert (
        "[System]" in text
        and "NumRules=25" in text
        and "MF1='NB':'trapmf',[-60 -60 -15 -5]" in text
    )
    again = read_fis(path, resolution=101, semantics="piecewise").to_mamdani()
    assert again == system
    inputs = np.random.default_rng(2).uniform(-70, 70, size=(50, 2))
    np.testing.assert_array_equal(again.evaluate(inputs), system.evaluate(inputs))


def test_fis_with_unsupported_parts_is_refused(tmp_path):
    from shoal import ScenarioError

    path = tmp_path / "s.fis"
    path.write_text("[System]\nName='s'\nType='sugeno'\nNumInputs=1\nNumOutputs=1\n")
    with pytest.raises(ScenarioError, match="only 'mamdani'"):
        read_fis(path)


def test_query_table_equals_the_system_at_its_nodes():
    system = paper_speed_system("mom")
    table = system.query_table(13)
    axes = table.axes
    grid = np.array([(a, b) for a in axes[0] for b in axes[1]])
    np.testing.assert_array_equal(table.evaluate(grid), system.evaluate(grid))


def test_user_system_with_product_and_gaussians():
    x = FuzzyVariable(
        "x",
        (-1.0, 1.0),
        (
            MembershipFunction("lo", "gaussmf", (0.4, -1.0)),
            MembershipFunction("hi", "gaussmf", (0.4, 1.0)),
        ),
    )
    y = FuzzyVariable(
        "y",
        (0.0, 10.0),
        (
            MembershipFunction("small", "trimf", (0.0, 0.0, 10.0)),
            MembershipFunction("big", "trimf", (0.0, 10.0, 10.0)),
        ),
    )
    system = MamdaniSystem(
        "mine",
        (x, x),
        y,
        (Rule((0, -1), 0), Rule((1, 1), 1)),
        and_method="prod",
        defuzzification="lom",
        resolution=101,
    )
    # x = -1: only "small" fires fully -> largest of maxima of the small triangle is 0
    assert system(-1.0, 0.3) == pytest.approx(0.0)
    # both x high: "big" fires at exp(0)^2 = 1 -> its maximum at 10
    assert system(1.0, 1.0) == pytest.approx(10.0)


def _reference_inference(system, x):
    """Mamdani inference by the definition, in numpy over the whole sampled universe
    (:meth:`MamdaniSystem.aggregated`, then the defuzzifier on the whole curve): what the
    compiled shortcuts (rule groups, supports, the peak) must agree with."""
    return np.array(
        [
            defuzzify(system.universe, system.aggregated(row), system.defuzzification)
            for row in np.atleast_2d(x)
        ]
    )


@pytest.mark.parametrize("method", ["mom", "som", "lom", "centroid", "bisector"])
@pytest.mark.parametrize("and_method", ["min", "prod"])
def test_compiled_inference_equals_the_definition(method, and_method):
    """Gaussian, trapezoid and triangle sets, an 'any' antecedent, weights, a set too narrow to
    be sampled, inputs outside the ranges: the batch kernel gives the definition's value."""
    wide = FuzzyVariable(
        "x",
        (-1.0, 1.0),
        (
            MembershipFunction("a", "gaussmf", (0.3, -0.5)),
            MembershipFunction("b", "gaussmf", (0.2, 0.4)),
            MembershipFunction("c", "trapmf", (-1.0, -0.2, 0.1, 0.3)),
        ),
    )
    output = FuzzyVariable(
        "y",
        (0.0, 10.0),
        (
            MembershipFunction("lo", "trimf", (0.0, 2.0, 5.0)),
            MembershipFunction("mid", "gaussmf", (1.0, 5.0)),
            MembershipFunction("hi", "trapmf", (6.0, 8.0, 10.0, 10.0)),
            MembershipFunction("narrow", "trimf", (3.01, 3.02, 3.03)),
        ),
    )
    rules = (
        Rule((0, 1), 0),
        Rule((1, -1), 1, 0.5),
        Rule((2, 0), 2),
        Rule((0, 2), 3),
        Rule((-1, 2), 1, 0.7),
    )
    system = MamdaniSystem("test", (wide, wide), output, rules, and_method, method, 51)
    x = np.random.default_rng(11).uniform(-1.3, 1.3, (400, 2))
    np.testing.assert_allclose(system.evaluate(x), _reference_inference(system, x), atol=1e-12)


@pytest.mark.parametrize("method", ["mom", "centroid"])
def test_paper_systems_equal_the_definition(method):
    for system in (paper_speed_system(method, 101), paper_direction_system(method, 101)):
        low = np.array([v.range[0] for v in system.inputs])
        high = np.array([v.range[1] for v in system.inputs])
        x = low + (high - low) * np.random.default_rng(3).uniform(-0.1, 1.1, (300, 2))
        x[:40] = np.round(x[:40])  # on the sets' corners
        np.testing.assert_allclose(system.evaluate(x), _reference_inference(system, x), atol=1e-12)


@pytest.mark.parametrize("method", ["mom", "som", "lom"])
def test_maxima_by_runs_equal_the_scan_bit_for_bit(method):
    """The maxima found as runs of rising-then-falling output sets (bisection) against the scan
    of every sample the kernel keeps for other sets (``crests`` -1): the same bits, on the
    paper's systems at three resolutions and on inputs at the sets' corners and ties."""
    from shoal.fuzzy.inference import infer

    for make in (paper_speed_system, paper_direction_system):
        for resolution in (37, 101, 1001):
            system = make(method, resolution)
            tables = system.tables()
            crests = tables[13]
            assert np.all(crests >= 0)  # triangles: every set rises, then falls
            scan = (*tables[:13], np.full_like(crests, -1), *tables[14:])
            low = np.array([v.range[0] for v in system.inputs])
            high = np.array([v.range[1] for v in system.inputs])
            x = low + (high - low) * np.random.default_rng(5).uniform(-0.1, 1.1, (3000, 2))
            x[:300] = np.round(x[:300])
            x[300:400] = 0.0
            by_runs, by_scan = np.empty(len(x)), np.empty(len(x))
            infer(x, tables, by_runs)
            infer(x, scan, by_scan)
            assert by_runs.tobytes() == by_scan.tobytes()


def test_crests_only_for_sets_that_rise_then_fall():
    from shoal.fuzzy.system import _crests

    curves = np.array(
        [
            [0.0, 0.5, 1.0, 0.5, 0.0],  # a triangle: its top
            [0.0, 1.0, 1.0, 1.0, 0.0],  # a plateau: its first top
            [1.0, 0.5, 0.0, 0.0, 0.0],  # falling only
            [0.5, 1.0, 0.2, 0.9, 0.0],  # two humps: none
        ]
    )
    assert _crests(curves).tolist() == [2, 1, 0, -1]


def _paper_fis(tmp_path):
    path = tmp_path / "speed.fis"
    write_fis(paper_speed_system("centroid", 101), path)
    return path.read_text()


BAD_FIS = [
    pytest.param(
        lambda t: t.replace("NumInputs=2", "NumInputs=two"),
        "[System] NumInputs",
        id="num-inputs-word",
    ),
    pytest.param(
        lambda t: t.replace("NumInputs=2", "NumInputs=0"), "[System] NumInputs", id="no-inputs"
    ),
    pytest.param(
        lambda t: t.replace("(1) : 1", "(1.2.3) : 1", 1), "[Rules] weight", id="weight-two-dots"
    ),
    pytest.param(lambda t: t.replace("(1) : 1", "(-0.5) : 1", 1), "[Rules]", id="weight-negative"),
    pytest.param(
        lambda t: t.replace("(1) : 1", "(1e400) : 1", 1), "[Rules] weight", id="weight-infinite"
    ),
    pytest.param(
        lambda t: t.replace("(1) : 1", "(1) : 3", 1), "[Rules]: connection", id="connection-3"
    ),
    pytest.param(
        lambda t: t.replace("ImpMethod='min'", "ImpMethod='lukasiewicz'"),
        "[System] ImpMethod",
        id="implication-unknown",
    ),
    pytest.param(
        lambda t: t.replace("Range=[1 15]", "Range=[-inf inf]"),
        "[Output1] Range",
        id="range-infinite",
    ),
    pytest.param(
        lambda t: t.replace("Range=[1 15]", "Range=[15]"), "[Output1] Range", id="range-one-number"
    ),
    pytest.param(
        lambda t: t.replace("Range=[1 15]", "Range=[15 1]"), "[Output1]", id="range-decreasing"
    ),
    pytest.param(
        lambda t: t.replace(":'trimf',[1 1 4.5]", ":'trimf',[nan 1 4.5]"),
        "[Output1] MF1",
        id="nan-parameter",
    ),
    pytest.param(
        lambda t: t.replace(":'trimf',[1 1 4.5]", ":'trimf',[1 4.5]"),
        "[Output1]",
        id="too-few-parameters",
    ),
    pytest.param(
        lambda t: t.replace(":'trimf',[1 1 4.5]", ":'bellmf',[1 1 4.5]"),
        "[Output1] MF1",
        id="unknown-shape",
    ),
    pytest.param(
        lambda t: t.replace("NumMFs=5", "NumMFs=6", 1), "[Input1] lacks MF6", id="missing-set"
    ),
    pytest.param(
        lambda t: t.replace("NumMFs=5", "NumMFs=many", 1), "[Input1] NumMFs", id="num-sets-word"
    ),
    pytest.param(lambda t: "junk\n" + t, "line 1", id="text-before-sections"),
]


@pytest.mark.parametrize(("mutate", "where"), BAD_FIS)
def test_malformed_fis_files_give_one_line_naming_the_file_and_section_once(
    tmp_path, mutate, where
):
    path = tmp_path / "bad.fis"
    text = mutate(_paper_fis(tmp_path))
    path.write_text(text)
    with pytest.raises(ScenarioError) as caught:
        read_fis(path)
    message = str(caught.value)
    assert "\n" not in message and message.startswith(f"{path}: "), message
    assert message.count(str(path)) == 1 and where in message, message


def test_a_fis_file_that_is_not_utf8_is_one_line(tmp_path):
    path = tmp_path / "latin.fis"
    path.write_bytes(_paper_fis(tmp_path).replace("speed", "vitesse\xe9").encode("latin-1"))
    with pytest.raises(ScenarioError, match=r"latin\.fis: the file is not UTF-8 text"):
        read_fis(path)


def test_a_fis_file_with_a_byte_order_mark_reads(tmp_path):
    path = tmp_path / "bom.fis"
    path.write_text("\ufeff" + _paper_fis(tmp_path), encoding="utf-8")
    system = read_fis(path, semantics="piecewise")
    assert (
        system.evaluate([[0.0, 0.0]])[0]
        == paper_speed_system("centroid", 101).evaluate([[0.0, 0.0]])[0]
    )
