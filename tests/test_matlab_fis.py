"""``.fis`` systems evaluated as MATLAB's Fuzzy Logic Toolbox does (issue 11).

The oracle is a second, independent implementation written here from MATLAB's formulas, one
input and one sample at a time in plain Python (``_matlab_evalfis``): it must agree with
``FisSystem`` to 1e-9 on random systems using every shape, AND and OR rules, NOT, weights and
every method, for every defuzzification. Membership shapes and ``defuzz`` are also checked
against values worked out by hand, and the piecewise-linear mode against scikit-fuzzy."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from shoal import ScenarioError
from shoal.controllers.fuzzy import paper_direction_system, paper_speed_system
from shoal.fuzzy import (
    ALL_SHAPES,
    FisRule,
    FisSystem,
    FuzzyVariable,
    MembershipFunction,
    matlab_defuzz,
    read_fis,
    write_fis,
)

# --- membership shapes against hand values ---------------------------------------------------

HAND_VALUES = [  # (shape, parameters, x, degree worked out by hand)
    ("trimf", (0, 5, 10), 5, 1.0),
    ("trimf", (0, 5, 10), 2.5, 0.5),
    ("trimf", (0, 5, 10), 11, 0.0),
    ("trapmf", (0, 2, 4, 8), 1, 0.5),
    ("trapmf", (0, 2, 4, 8), 3, 1.0),
    ("trapmf", (0, 2, 4, 8), 7, 0.25),
    ("gaussmf", (2, 5), 7, math.exp(-0.5)),
    ("gaussmf", (2, 5), 5, 1.0),
    ("gauss2mf", (1, 3, 2, 6), 2, math.exp(-0.5)),  # left flank
    ("gauss2mf", (1, 3, 2, 6), 4.5, 1.0),  # between the centres
    ("gauss2mf", (1, 3, 2, 6), 8, math.exp(-0.5)),  # right flank
    ("gauss2mf", (1, 6, 1, 3), 4.5, math.exp(-1.125) ** 2),  # centres crossed: both flanks
    ("gbellmf", (2, 4, 6), 8, 0.5),  # 1 / (1 + |(x-c)/a|^(2b)) at x = c + a
    ("gbellmf", (2, 4, 6), 6, 1.0),
    ("gbellmf", (2, 1, 6), 10, 0.2),  # |2|^2 = 4: 1/5
    ("sigmf", (2, 4), 4, 0.5),
    ("sigmf", (2, 4), 5, 1 / (1 + math.exp(-2))),
    ("dsigmf", (5, 2, 5, 7), 4.5, abs(1 / (1 + math.exp(-12.5)) - 1 / (1 + math.exp(12.5)))),
    ("psigmf", (2, 3, -5, 8), 3, 0.5 / (1 + math.exp(-25))),
    ("smf", (1, 8), 1, 0.0),
    ("smf", (1, 8), 4.5, 0.5),
    ("smf", (1, 8), 2.75, 0.125),  # 2 (1/4)^2
    ("smf", (1, 8), 6.25, 0.875),  # 1 - 2 (1/4)^2
    ("smf", (1, 8), 9, 1.0),
    ("smf", (5, 5), 5, 1.0),  # a >= b: a step at (a + b)/2
    ("zmf", (1, 8), 2.75, 0.875),
    ("zmf", (1, 8), 4.5, 0.5),
    ("zmf", (1, 8), 9, 0.0),
    ("pimf", (1, 4, 5, 10), 4.5, 1.0),
    ("pimf", (1, 4, 5, 10), 2.5, 0.5),
    ("pimf", (1, 4, 5, 10), 7.5, 0.5),
    ("pimf", (1, 4, 5, 10), 0, 0.0),
]


def test_every_matlab_shape_is_known():
    assert set(ALL_SHAPES) == {
        "trimf", "trapmf", "gaussmf", "gauss2mf", "gbellmf", "sigmf", "dsigmf", "psigmf",
        "zmf", "smf", "pimf",
    }  # fmt: skip


@pytest.mark.parametrize(("shape", "params", "x", "degree"), HAND_VALUES)
def test_membership_shapes_give_the_hand_worked_values(shape, params, x, degree):
    mf = MembershipFunction("s", shape, tuple(float(p) for p in params))
    assert mf(float(x))[0] == pytest.approx(degree, abs=1e-12)


@pytest.mark.parametrize(
    ("shape", "params", "words"),
    [
        ("trimf", (3, 2, 5), "must not decrease"),
        ("gauss2mf", (1, 2, 0, 3), "sigma1 and sigma2"),
        ("gbellmf", (0, 2, 1), "must not be 0"),
        ("sigmf", (1, 2, 3), "takes 2 parameters"),
        ("bellmf", (1, 2, 3), "unknown shape"),
    ],
)
def test_bad_shapes_and_parameters_are_one_line(shape, params, words):
    with pytest.raises(ScenarioError, match=words):
        MembershipFunction("s", shape, params)


# --- defuzz against hand values ----------------------------------------------------------------


def test_defuzz_gives_matlabs_hand_worked_values():
    # MATLAB Answers 368956: x = -1:0.5:1, mf = [0.1 0.8 0.8 0.8 0.1] gives som 0, lom -0.5,
    # mom 0 (som and lom pick the maxima smallest and largest in absolute value)
    x = np.array([-1, -0.5, 0, 0.5, 1.0])
    mf = np.array([[0.1, 0.8, 0.8, 0.8, 0.1]])
    assert matlab_defuzz(x, mf, "som")[0] == 0.0
    assert matlab_defuzz(x, mf, "lom")[0] == -0.5
    assert matlab_defuzz(x, mf, "mom")[0] == 0.0
    three = np.array([0.0, 1.0, 2.0])
    assert matlab_defuzz(three, [[0.0, 1.0, 1.0]], "centroid")[0] == 1.5  # (1 + 2) / 2
    five = np.arange(5.0)
    assert matlab_defuzz(five, [np.ones(5)], "bisector")[0] == 2.0  # 1+1+1 >= 5/2 at x = 2
    assert matlab_defuzz(five, [[0, 0, 0, 0, 4.0]], "bisector")[0] == 4.0
    assert matlab_defuzz(five, [np.zeros(5)], "centroid")[0] == 2.0  # none fired: mid-range
    # the defuzz reference page: x = -10:0.1:10, trapmf [-10 -8 -4 7], centroid -3.2857
    x = np.linspace(-10, 10, 201)
    trap = MembershipFunction("t", "trapmf", (-10.0, -8.0, -4.0, 7.0))(x)
    assert matlab_defuzz(x, [trap], "centroid")[0] == pytest.approx(-3.2857, abs=5e-5)


# --- the independent oracle --------------------------------------------------------------------


def _matlab_mf(shape, p, x):
    """MATLAB's formula of each shape for one x, written out again (the oracle's own)."""

    def sig(a, c):
        return 1.0 / (1.0 + math.exp(-a * (x - c))) if -a * (x - c) < 700 else 0.0

    def s_curve(a, b):
        if a >= b:
            return 1.0 if x >= (a + b) / 2 else 0.0
        if x <= a:
            return 0.0
        if x >= b:
            return 1.0
        if x <= (a + b) / 2:
            return 2 * ((x - a) / (b - a)) ** 2
        return 1 - 2 * ((x - b) / (b - a)) ** 2

    def z_curve(a, b):
        if a >= b:
            return 1.0 if x <= (a + b) / 2 else 0.0
        if x <= a:
            return 1.0
        if x >= b:
            return 0.0
        if x <= (a + b) / 2:
            return 1 - 2 * ((x - a) / (b - a)) ** 2
        return 2 * ((x - b) / (b - a)) ** 2

    if shape == "trimf":
        a, b, c = p
        left = (x - a) / (b - a) if b != a else (1.0 if x >= a else 0.0)
        right = (c - x) / (c - b) if c != b else (1.0 if x <= c else 0.0)
        return max(min(left, right), 0.0)
    if shape == "trapmf":
        a, b, c, d = p
        left = (x - a) / (b - a) if b != a else (1.0 if x >= a else 0.0)
        right = (d - x) / (d - c) if d != c else (1.0 if x <= d else 0.0)
        return max(min(left, 1.0, right), 0.0)
    if shape == "gaussmf":
        return math.exp(-((x - p[1]) ** 2) / (2 * p[0] ** 2))
    if shape == "gauss2mf":
        left = math.exp(-((x - p[1]) ** 2) / (2 * p[0] ** 2)) if x <= p[1] else 1.0
        right = math.exp(-((x - p[3]) ** 2) / (2 * p[2] ** 2)) if x >= p[3] else 1.0
        return left * right
    if shape == "gbellmf":
        return 1.0 / (1.0 + abs((x - p[2]) / p[0]) ** (2 * p[1]))
    if shape == "sigmf":
        return sig(p[0], p[1])
    if shape == "dsigmf":
        return abs(sig(p[0], p[1]) - sig(p[2], p[3]))
    if shape == "psigmf":
        return sig(p[0], p[1]) * sig(p[2], p[3])
    if shape == "smf":
        return s_curve(p[0], p[1])
    if shape == "zmf":
        return z_curve(p[0], p[1])
    return s_curve(p[0], p[1]) * z_curve(p[2], p[3])  # pimf


def _matlab_evalfis(system: FisSystem, values):
    """evalfis, one input vector, loop by loop: fuzzify, combine, weight, imply, aggregate,
    defuzz (defuzz.m's own loops)."""
    values = [
        min(max(v, var.range[0]), var.range[1])
        for v, var in zip(values, system.inputs, strict=True)
    ]
    low, high = system.output.range
    ys = [low + (high - low) * k / (system.samples - 1) for k in range(system.samples)]
    ys[-1] = high
    aggregated = [0.0] * len(ys)
    for rule in system.rules:
        parts = []
        for value, variable, a in zip(values, system.inputs, rule.antecedents, strict=True):
            if a == 0:
                continue
            mf = variable.sets[abs(a) - 1]
            mu = _matlab_mf(mf.shape, mf.params, value)
            parts.append(1.0 - mu if a < 0 else mu)
        if rule.connection == 1:
            strength = min(parts) if system.and_method == "min" else math.prod(parts)
        elif system.or_method == "max":
            strength = max(parts)
        else:
            strength = 0.0
            for part in parts:
                strength = strength + part - strength * part
        strength *= rule.weight
        if rule.consequent == 0:
            continue
        out_mf = system.output.sets[abs(rule.consequent) - 1]
        for k, y in enumerate(ys):
            mu = _matlab_mf(out_mf.shape, out_mf.params, y)
            mu = 1.0 - mu if rule.consequent < 0 else mu
            implied = min(strength, mu) if system.implication == "min" else strength * mu
            if system.aggregation == "max":
                aggregated[k] = max(aggregated[k], implied)
            elif system.aggregation == "sum":
                aggregated[k] += implied
            else:
                aggregated[k] = aggregated[k] + implied - aggregated[k] * implied
    total = sum(aggregated)
    if total == 0:
        return (low + high) / 2
    method = system.defuzzification
    if method == "centroid":
        return sum(m * y for m, y in zip(aggregated, ys, strict=True)) / total
    tie = 1e-12  # "largest" and "half" to a relative 1e-12, as shoal.fuzzy.matlab documents
    if method == "bisector":
        running = 0.0
        for m, y in zip(aggregated, ys, strict=True):
            running += m
            if running >= total / 2 * (1 - tie):
                return y
    peak = max(aggregated)
    maxima = [y for m, y in zip(aggregated, ys, strict=True) if m >= peak * (1 - tie)]
    if method == "mom":
        return sum(maxima) / len(maxima)
    if method == "som":
        return min(maxima, key=abs)  # first of the smallest magnitude
    return max(maxima, key=abs)  # lom: first of the largest magnitude


def _random_set(rng, name, low, high):
    shape = str(rng.choice(list(ALL_SHAPES)))
    span = high - low
    c = rng.uniform(low, high, 4)
    if shape in ("trimf", "trapmf", "pimf"):
        params = tuple(sorted(rng.uniform(low - 0.2 * span, high + 0.2 * span, ALL_SHAPES[shape])))
    elif shape == "gaussmf":
        params = (rng.uniform(0.05, 0.4) * span, c[0])
    elif shape == "gauss2mf":
        params = (rng.uniform(0.05, 0.3) * span, c[0], rng.uniform(0.05, 0.3) * span, c[1])
    elif shape == "gbellmf":
        params = (rng.uniform(0.05, 0.4) * span, rng.uniform(0.5, 4), c[0])
    elif shape == "sigmf":
        params = (rng.uniform(-10, 10) / span, c[0])
    elif shape in ("dsigmf", "psigmf"):
        params = (rng.uniform(1, 10) / span, c[0], rng.uniform(1, 10) / span, c[1])
    else:  # zmf, smf
        params = tuple(sorted(rng.uniform(low, high, 2)))
    return MembershipFunction(name, shape, tuple(float(p) for p in params))


def _random_system(seed: int, **methods) -> FisSystem:
    rng = np.random.default_rng(seed)
    inputs = tuple(
        FuzzyVariable(
            f"in{i}", (-5.0, 5.0), tuple(_random_set(rng, f"s{k}", -5, 5) for k in range(4))
        )
        for i in range(3)
    )
    output = FuzzyVariable(
        "out", (0.0, 10.0), tuple(_random_set(rng, f"o{k}", 0, 10) for k in range(5))
    )
    rules = []
    for _ in range(12):
        antecedents = tuple(int(rng.integers(-4, 5)) for _ in inputs)
        if not any(antecedents):
            antecedents = (1, *antecedents[1:])
        rules.append(
            FisRule(
                antecedents,
                int(rng.choice([-2, -1, 0, 1, 2, 3, 4, 5])),
                float(rng.choice([1.0, rng.uniform(0, 1)])),
                int(rng.integers(1, 3)),
            )
        )
    return FisSystem(
        "random", inputs, output, tuple(rules), samples=int(rng.choice([101, 57])), **methods
    )


METHODS = list(
    itertools.product(("min", "prod"), ("max", "probor"), ("min", "prod"), ("max", "sum", "probor"))
)


@pytest.mark.parametrize("defuzzification", ["centroid", "bisector", "mom", "som", "lom"])
@pytest.mark.parametrize(("and_method", "or_method", "implication", "aggregation"), METHODS)
def test_fis_systems_evaluate_as_matlabs_formulas(
    defuzzification, and_method, or_method, implication, aggregation
):
    methods = {
        "and_method": and_method, "or_method": or_method, "implication": implication,
        "aggregation": aggregation, "defuzzification": defuzzification,
    }  # fmt: skip
    for seed in range(2):
        system = _random_system(seed, **methods)
        inputs = np.random.default_rng(100 + seed).uniform(-6, 6, (40, 3))
        inputs[:4] = np.round(inputs[:4])  # on whole numbers, where sets often meet
        got = system.evaluate(inputs)
        want = [_matlab_evalfis(system, row) for row in inputs]
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-9)


def test_the_piecewise_mode_matches_scikit_fuzzy_and_the_compiled_engine():
    skfuzzy = pytest.importorskip("skfuzzy")
    for build in (paper_speed_system, paper_direction_system):
        for method in ("centroid", "bisector", "mom", "som", "lom"):
            compiled = build(method, 101)
            piecewise = FisSystem.from_mamdani(compiled, "piecewise")
            inputs = np.random.default_rng(5).uniform(-40, 40, (60, 2))
            np.testing.assert_array_equal(piecewise.evaluate(inputs), compiled.evaluate(inputs))
            curves = piecewise.aggregated(inputs)
            universe = piecewise.universe
            for curve, value in zip(curves[:20], piecewise.evaluate(inputs[:20]), strict=True):
                if curve.sum() > 0:
                    assert value == pytest.approx(skfuzzy.defuzz(universe, curve, method), abs=1e-9)


def test_the_paper_controllers_agree_under_both_semantics_for_mean_of_maxima():
    # the paper's controllers use maximum membership: MATLAB's mom and shoal's are one
    inputs = np.random.default_rng(8).uniform(-35, 35, (500, 2))
    for build in (paper_speed_system, paper_direction_system):
        compiled = build("mom", 101)
        matlab = FisSystem.from_mamdani(compiled, "matlab")
        np.testing.assert_allclose(matlab.evaluate(inputs), compiled.evaluate(inputs), atol=1e-12)


def test_centroid_differs_between_the_semantics_by_what_the_issue_measured(tmp_path):
    path = tmp_path / "speed.fis"
    write_fis(paper_speed_system("centroid", 101), path)
    matlab = read_fis(path)  # MATLAB's semantics by default
    piecewise = read_fis(path, semantics="piecewise")
    point = (-30.0, -6.0)
    x, curve = matlab.universe, matlab.aggregated(np.array([point]))[0]
    assert matlab(*point) == pytest.approx((curve * x).sum() / curve.sum(), abs=1e-12)
    assert piecewise(*point) - matlab(*point) == pytest.approx(0.047, abs=0.002)


def test_a_fis_file_with_or_not_weights_and_other_methods_round_trips(tmp_path):
    system = _random_system(
        3, and_method="prod", or_method="probor", implication="prod", aggregation="sum",
        defuzzification="bisector",
    )  # fmt: skip
    path = tmp_path / "random.fis"
    write_fis(system, path)
    text = path.read_text()
    assert "OrMethod='probor'" in text and "AggMethod='sum'" in text and ": 2" in text
    again = read_fis(path, resolution=system.samples)
    assert again == system
    inputs = np.random.default_rng(4).uniform(-5, 5, (30, 3))
    np.testing.assert_array_equal(again.evaluate(inputs), system.evaluate(inputs))


def test_a_fis_file_with_an_unknown_shape_names_the_file_variable_and_shape(tmp_path):
    path = tmp_path / "speed.fis"
    write_fis(paper_speed_system("mom", 101), path)
    path.write_text(path.read_text().replace(":'trapmf',", ":'trapezoid',", 1))
    with pytest.raises(ScenarioError) as caught:
        read_fis(path)
    message = str(caught.value)
    assert message.startswith(f"{path}: [Input1] MF1: variable 'eL': shape 'trapezoid'")
    assert "\n" not in message and "gbellmf" in message
