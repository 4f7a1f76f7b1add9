"""The compiled array helpers against numpy (bit for bit), and the compile notice."""

from __future__ import annotations

import collections
import io
import itertools
import math
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numba
import numpy as np
import pytest

import shoal
from shoal.compiling import (
    InnerKernel,
    _c_library_hypot,
    _CompileNotice,
    call_compiled,
    entry_point,
    hypot,
    notify_compiling,
    package_stamp,
)
from shoal.fish import nearest_gear, nearest_in_order, wrap, wrap_angle
from shoal.paper import paper_scenario
from shoal.scenario import fish_model
from shoal.sim.arrays import (
    copy_into,
    copy_rows_into,
    interpolate,
    largest,
    search_left,
    search_right,
    spread,
)


def _breakpoints(rng: np.random.Generator) -> np.ndarray:
    """Sorted breakpoints with repeats, as a trail's arc lengths can have."""
    values = np.sort(np.round(rng.uniform(0.0, 10.0, rng.integers(1, 12)), 1))
    return np.repeat(values, rng.integers(1, 3, values.size))


@numba.njit
def _wrap_all(angles: np.ndarray) -> np.ndarray:
    out = np.empty_like(angles)
    for k in range(angles.size):
        out[k] = wrap(angles[k])
    return out


def test_wrap_is_numpys_modulo_formula_bit_for_bit() -> None:
    # wrap skips the modulo for angles already in range: the same bits as computing it
    rng = np.random.default_rng(5)
    edges = [0.0, -0.0, np.pi, -np.pi, 2 * np.pi, -2 * np.pi, 3 * np.pi, 1e300, -1e300, 5e-324]
    edges += [np.nextafter(a, b) for a in (np.pi, -np.pi) for b in (-4.0, 4.0)]
    edges += [np.inf, -np.inf, np.nan]
    wide, near, tiny = (
        rng.uniform(-20, 20, 200_000),
        rng.uniform(-4, 4, 200_000),
        rng.normal(0, 1e-12, 1000),
    )
    angles = np.concatenate([wide, near, tiny, np.array(edges)])
    with np.errstate(invalid="ignore"):  # inf has no remainder: NaN
        formula = np.pi - np.mod(np.pi - angles, 2.0 * np.pi)
        array_wrap = wrap_angle(angles)
    got = _wrap_all(angles)
    assert np.array_equal(got, formula, equal_nan=True)
    assert np.array_equal(np.signbit(got), np.signbit(formula))
    assert np.array_equal(array_wrap, formula, equal_nan=True)
    inside = np.abs(got[np.isfinite(got)])
    assert inside.max() <= np.pi


def _ordered_tables(rng: np.random.Generator) -> list[np.ndarray]:
    """Tables that never fall: the preset's gears, runs of equal entries, two entries a
    rounding apart, a constant one, and random ones."""
    preset = fish_model(paper_scenario()).speed_table
    tables = [
        preset,
        np.array([0.0, 0.1, 0.1, 0.1, 0.2, 0.3, 0.3]),
        np.array([0.0, 0.3, np.nextafter(0.3, 1.0), 0.6]),
        np.full(5, 0.25),
        np.array([0.0]),
    ]
    tables += [np.sort(rng.choice([0.0, 0.05, 0.1, 0.2], size=16)) for _ in range(20)]
    tables += [np.sort(rng.uniform(-1.0, 1.0, size=int(rng.integers(1, 17)))) for _ in range(20)]
    return tables


def test_nearest_in_order_is_nearest_gears_scan_on_ordered_tables() -> None:
    """Oracle: nearest_gear's scan (the first of the nearest), on tables that never fall and,
    reversed, never rise, at values on, between, beside and beyond their entries, ties
    between neighbours, NaN and infinities."""
    rng = np.random.default_rng(9)
    for table in _ordered_tables(rng):
        middles = 0.5 * (table[1:] + table[:-1])
        values = np.concatenate(
            [
                table,
                middles,
                np.nextafter(table, np.inf),
                np.nextafter(table, -np.inf),
                rng.uniform(table[0] - 1.0, table[-1] + 1.0, size=50),
                [np.nan, np.inf, -np.inf, 0.0, -0.0, 1e300, -1e300],
            ]
        )
        falling = table[::-1].copy()
        for value in values:
            assert call_compiled(nearest_in_order, value, table, True) == call_compiled(
                nearest_gear, value, table
            ), (
                table,
                value,
            )
            assert call_compiled(nearest_in_order, value, falling, False) == call_compiled(
                nearest_gear, value, falling
            ), (
                falling,
                value,
            )


def test_searches_match_numpy() -> None:
    rng = np.random.default_rng(1)
    for _ in range(300):
        arc = _breakpoints(rng)
        for x in [*rng.uniform(-1.0, 11.0, 5), *arc[:3], -np.inf, np.inf]:
            assert call_compiled(search_left, arc, x) == np.searchsorted(arc, x, side="left")
            assert call_compiled(search_right, arc, x) == np.searchsorted(arc, x, side="right")


def test_an_inner_kernel_is_refused_from_python_and_runs_through_call_compiled() -> None:
    """An inner kernel has no machine code for a call from Python: the call (and a request for
    its entry point) raises, naming it and the way to call it, where numba's own dispatcher
    would jump to address zero; :func:`call_compiled` runs the compiled code."""
    arc = np.array([0.0, 1.0, 1.0, 2.5])
    assert isinstance(search_right, InnerKernel)
    with pytest.raises(TypeError, match=r"^shoal\.sim\.arrays\.search_right .*call_compiled"):
        search_right(arc, 1.0)
    with pytest.raises(TypeError, match="search_right"):
        entry_point(search_right, (arc, 1.0))
    assert call_compiled(search_right, arc, 1.0) == 3 == np.searchsorted(arc, 1.0, side="right")
    with pytest.raises(TypeError, match="search_right"):  # and still refused once compiled
        search_right(arc, 1.0)


def test_interpolate_matches_numpy_bit_for_bit() -> None:
    rng = np.random.default_rng(2)
    for _ in range(300):
        xp = _breakpoints(rng)
        fp = rng.normal(size=xp.size)
        for x in [*rng.uniform(-1.0, 11.0, 6), *xp, np.nan]:
            expected = np.interp(x, xp, fp)
            got = interpolate(x, xp, fp)
            assert (np.isnan(expected) and np.isnan(got)) or got == expected, (x, xp, fp)


def test_spread_and_copies() -> None:
    rng = np.random.default_rng(3)
    values = rng.normal(size=(17, 3))
    assert spread(values[:, 1]) == np.ptp(values[:, 1])
    target = np.zeros(3)
    call_compiled(copy_into, target, values[4])
    assert np.array_equal(target, values[4])
    rows = np.zeros((17, 3))
    call_compiled(copy_rows_into, rows, values)
    assert np.array_equal(rows, values)


def test_largest_is_numpys_max() -> None:
    rng = np.random.default_rng(5)
    for size in range(1, 30):
        values = rng.normal(size=size) * 10.0 ** rng.integers(-3, 4)
        assert largest(values) == np.max(values)
        values[rng.integers(size)] = np.nan  # numpy's max is NaN if any value is
        assert np.isnan(largest(values))
    assert largest(np.array([-np.inf, -1e308])) == -1e308
    assert largest(np.zeros(0)) == -np.inf  # (np.max raises on no values)


def test_compile_notice_says_it_once_and_only_for_shoal() -> None:
    stream = io.StringIO()
    notice = _CompileNotice(stream)
    from numba.core import event

    def foreign(x: float) -> float:
        return x + 1.0

    def first(x: float) -> float:
        return x + 2.0

    def second(x: float) -> float:
        return x + 3.0

    first.__module__ = second.__module__ = "shoal.probe"
    event.register("numba:compile", notice)
    try:
        assert numba.njit(foreign)(1.0) == 2.0
        assert stream.getvalue() == ""  # not shoal's
        assert numba.njit(first)(1.0) == 3.0
        assert numba.njit(second)(1.0) == 4.0
    finally:
        event.unregister("numba:compile", notice)
    assert stream.getvalue().count("compiling kernels") == 1


def test_notify_compiling_installs_once() -> None:
    from shoal import compiling

    before = list(compiling._installed)
    notify_compiling(io.StringIO())
    notify_compiling(io.StringIO())
    assert len(compiling._installed) == max(1, len(before))


@pytest.mark.parametrize("n", [1, 2, 5])
def test_interpolate_few_breakpoints(n: int) -> None:
    xp = np.linspace(0.0, 1.0, n)
    fp = np.arange(n, dtype=float) ** 2
    for x in (-0.5, 0.0, 0.3, 1.0, 1.5):
        assert interpolate(x, xp, fp) == np.interp(x, xp, fp)


def test_fast_kernel_gives_the_kernels_results_through_its_entry_point() -> None:
    from shoal.compiling import FastKernel

    @numba.njit
    def scaled_sum(values: np.ndarray, factor: float) -> float:
        return float(values.sum() * factor)

    fast = FastKernel(scaled_sum)
    values = np.arange(5.0)
    assert fast(values, 2.0) == 20.0  # first call: through the dispatcher, then bound
    assert fast._entry is not None
    for factor in (0.5, 3.0, -1.0):  # later calls: the entry point, same types
        assert fast(values, factor) == scaled_sum(values, factor)


def _values_numba_might_type_alike() -> list[object]:
    """Arguments of many kinds, some of which numba types alike and some not."""
    base = np.arange(12.0).reshape(3, 4)
    read_only = base.copy()
    read_only.flags.writeable = False
    misaligned = np.frombuffer(bytes(8 * 5 + 1), dtype=np.uint8)[1:].view(np.float64)
    pair = collections.namedtuple("pair", "a b")
    other = collections.namedtuple("other", "a b")
    return [
        base, base.copy(), base[:, 1:], base.T, base[::2], read_only, misaligned, base[0],
        base.astype(np.float32), base.astype(np.int64), np.zeros((0, 4)), np.zeros((3, 4, 1)),
        np.float64(1.0), np.float32(1.0), np.int64(3), np.bool_(True), 1.0, 2.5, 3, -4, 2**63,
        -(2**63), True, False, None, 1j, (base, 1.0), (base, 2.0), (base, base), (base, base.T),
        (base.copy(), base), (), (1, 2), (1, 2.0), pair(base, 1.0), other(base, 1.0),
        pair(base, 2), ((base, 1.0), None), "text",
    ]  # fmt: skip


def test_type_key_is_the_same_only_where_numba_types_alike() -> None:
    """Oracle: numba's own typing of the arguments (``typeof``): two values whose keys are
    equal are typed alike (the keys may tell apart more than numba does)."""
    from shoal.compiling import type_key

    values = _values_numba_might_type_alike()
    keys = [type_key(v) for v in values]
    types = [numba.typeof(v) for v in values]
    for i, j in itertools.combinations(range(len(values)), 2):
        if keys[i] == keys[j]:
            assert types[i] == types[j], (values[i], values[j])
    assert type_key(values[0]) == type_key(values[1])  # (equal arrays of a kind: one key)
    assert len(set(keys)) >= len(set(types))


def test_an_entry_point_is_found_once_for_arguments_of_one_kind() -> None:
    from shoal import compiling

    @numba.njit
    def total(values: np.ndarray, factor: float) -> float:
        return float(values.sum() * factor)

    first = compiling.entry_point(total, (np.arange(3.0), 1.0))
    assert compiling.entry_point(total, (np.ones(7), 2.0)) is first  # the same kinds: reused
    assert first(np.arange(4.0), 2.0) == 12.0
    other = compiling.entry_point(total, (np.arange(3.0)[::2], 1.0))  # strided: its own code
    assert other is not first and other(np.arange(6.0)[::2], 1.0) == 6.0
    assert len(total.signatures) == 2


@numba.njit
def _scaled_into(out: np.ndarray, values: np.ndarray, factor: float) -> float:
    for k in range(values.size):
        out[k] = values[k] * factor
    return float(out.sum())


class _Owner:
    """What a BoundKernel takes its leading arguments from (a stand-in for a run's step)."""

    def __init__(self, n: int) -> None:
        self.out, self.values = np.zeros(n), np.arange(float(n))


def test_bound_kernel_binds_its_leading_arguments_once_per_owner() -> None:
    from shoal.compiling import BoundKernel

    taken: list[_Owner] = []

    def arguments(owner: _Owner) -> tuple[np.ndarray, np.ndarray]:
        taken.append(owner)
        return owner.out, owner.values

    bound = BoundKernel(_scaled_into, arguments)
    first = _Owner(4)
    for factor in (2.0, 0.5, -3.0):  # the same owner: bound once, the factor given each call
        assert bound(first, factor) == _scaled_into(np.zeros(4), first.values, factor)
        np.testing.assert_array_equal(first.out, first.values * factor)
    assert taken == [first]
    first.values[:] = 7.0  # the bound arrays are the owner's own: changed in place, seen
    assert bound(first, 1.0) == 28.0
    second = _Owner(6)  # a new owner (a new run): bound again, to its arrays
    assert bound(second, 2.0) == 30.0
    np.testing.assert_array_equal(second.out, 2.0 * np.arange(6.0))
    np.testing.assert_array_equal(first.out, 7.0)  # the first owner's arrays left alone
    assert taken == [first, second]
    bound.forget()
    assert bound(second, 1.0) == 15.0 and taken == [first, second, second]


def test_package_stamp_changes_with_any_source_and_only_then(tmp_path: Path) -> None:
    package = tmp_path / "pkg"
    (package / "sub").mkdir(parents=True)
    (package / "a.py").write_text("X = 1\n")
    (package / "sub" / "b.py").write_text("Y = 2\n")
    (package / "notes.txt").write_text("not a source\n")
    first = package_stamp(package)
    assert package_stamp(package) == first  # the same sources, the same stamp
    (package / "notes.txt").write_text("edited\n")
    assert package_stamp(package) == first  # only Python sources count
    stamps = {first}
    (package / "sub" / "b.py").write_text("Y = 3\n")  # an edit in another file
    stamps.add(package_stamp(package))
    (package / "sub" / "c.py").write_text("")  # a file added
    stamps.add(package_stamp(package))
    (package / "sub" / "c.py").rename(package / "sub" / "d.py")  # renamed
    stamps.add(package_stamp(package))
    assert len(stamps) == 4
    (package / ".#a.py").symlink_to(package / "gone")  # an editor's lock: read as nothing
    assert package_stamp(package) in stamps


def test_every_kernel_of_shoal_is_stamped_with_the_whole_package() -> None:
    from shoal.compiling import PACKAGE, _PackageStampedLocator
    from shoal.sim import drift, guard

    for kernel in (guard.guard, drift.make_good):
        locator = kernel._cache._impl.locator
        assert isinstance(locator, _PackageStampedLocator)
        assert locator.get_source_stamp() == package_stamp(PACKAGE)

    @numba.njit(cache=True)
    def outside(x: float) -> float:  # not shoal's: numba's own locator and stamp
        return x

    assert not isinstance(outside._cache._impl.locator, _PackageStampedLocator)


@pytest.mark.skipif(os.environ.get("SHOAL_KERNEL_STAMP") == "file", reason="stamp switched off")
def test_an_edit_to_a_kernel_another_file_calls_is_not_hidden_by_the_cache(tmp_path: Path) -> None:
    # sim/motion.py's to_gears calls fish.py's nearest_in_order, compiled into it: numba's own
    # stamp (motion.py alone) would load the old to_gears after nearest_in_order changed
    source = tmp_path / "src"
    shutil.copytree(
        Path(shoal.__file__).parent, source / "shoal", ignore=shutil.ignore_patterns("__pycache__")
    )
    script = (
        "from shoal.paper import paper_scenario\n"
        "from shoal.scenario import fish_model\n"
        "from shoal.sim.bundles import fish_model as stepped\n"
        "from shoal.sim.motion import to_gears\n"
        "from shoal.sim.state import empty_commands\n"
        "commands = empty_commands(1)\n"
        "commands.v[0] = 0.1\n"
        "to_gears(commands, stepped(fish_model(paper_scenario()), 0.1), False)\n"
        "print(commands.speed_gear[0])\n"
    )
    environment = {**os.environ, "PYTHONPATH": str(source), "NUMBA_CACHE_DIR": str(tmp_path / "c")}

    def run() -> str:
        done = subprocess.run(
            [sys.executable, "-c", script], env=environment, capture_output=True, text=True
        )
        assert done.returncode == 0, done.stderr
        return done.stdout.strip()

    before = int(run())
    assert before == call_compiled(nearest_gear, 0.1, fish_model(paper_scenario()).speed_table)
    fish = source / "shoal" / "fish.py"
    edited = fish.read_text().replace(
        "        return left\n    return low\n", "        return left + 1\n    return low + 1\n"
    )
    assert edited != fish.read_text()
    fish.write_text(edited)
    assert int(run()) == before + 1  # to_gears compiled again, with the edited nearest_in_order


_INTERPRETED_RUN = """
import sys, dataclasses, numpy as np, numba
from shoal import Simulation
from shoal.config import CurrentSettings, FormationSettings
from shoal.paper import paper_scenario
from shoal.planning import plan_from_waypoints
import shoal.sim.guard

CASES = {
    "fuzzy": ("fuzzy", CurrentSettings()),
    "l-psi": ("l-psi", CurrentSettings()),
    "l-psi in a vortex": (
        "l-psi", CurrentSettings(kind="vortex", center=(9.0, 9.0), circulation=0.8, core_radius=2.0)
    ),
}

def record(case):
    kind, current = CASES[case]
    scenario = paper_scenario()
    scenario = dataclasses.replace(
        scenario,
        controller=dataclasses.replace(scenario.controller, kind=kind),
        formation=FormationSettings(shape="wedge", followers=3),
        current=current,
    )
    points = np.asarray(scenario.mission.points, dtype=float)
    sim = Simulation(scenario, plan_from_waypoints(scenario, points[:3]))
    rows = []
    for _ in range(STEPS):
        sim.step()
        state = sim.state
        rows.append(np.concatenate([state.poses.ravel(), state.speeds.ravel(),
                                    state.speed_gears.ravel(), state.direction_gears.ravel()]))
    return np.array(rows)

if __name__ == "__main__":
    assert numba.config.DISABLE_JIT and not hasattr(shoal.sim.guard.guard, "py_func")
    np.savez(sys.argv[1], **{case: record(case) for case in CASES})
"""


def test_a_run_under_numbas_interpreter_steps_as_the_compiled_one(tmp_path: Path) -> None:
    # NUMBA_DISABLE_JIT=1 (numba's switch for stepping through kernels in a debugger) runs the
    # engine's kernels as Python: the same four fish, step for step, as the compiled kernels,
    # in still water and in a current
    source = _INTERPRETED_RUN.replace("STEPS", "300")
    script = tmp_path / "interpreted.py"
    script.write_text(source)
    environment = {**os.environ, "NUMBA_DISABLE_JIT": "1", "SHOAL_COMPILE_AHEAD": "0"}
    done = subprocess.run(
        [sys.executable, str(script), str(tmp_path / "run.npz")],
        env=environment,
        capture_output=True,
        text=True,
    )
    assert done.returncode == 0, done.stderr
    namespace: dict[str, object] = {}
    exec(compile(source, "compiled", "exec"), namespace)
    interpreted = np.load(tmp_path / "run.npz")
    record = namespace["record"]  # the same script's function, here with compiled kernels
    assert callable(record)
    assert sorted(interpreted.files) == ["fuzzy", "l-psi", "l-psi in a vortex"]
    for kind in interpreted.files:
        compiled = np.asarray(record(kind))
        # 4 fish: (x, y, heading), speed, speed gear, direction gear
        assert compiled.shape == interpreted[kind].shape == (300, 4 * (3 + 1 + 1 + 1))
        # the same, bit for bit (kernels call the C library's hypot as Python too, as
        # compiled code does: shoal.compiling.hypot)
        np.testing.assert_array_equal(interpreted[kind], compiled)
        assert np.any(interpreted[kind][-1] != interpreted[kind][0])  # the fish moved
    assert not np.array_equal(interpreted["l-psi in a vortex"], interpreted["l-psi"])  # it drifts


@numba.njit
def _compiled_hypots(x, y):  # pragma: no cover - compiled
    out = np.empty(x.size)
    for i in range(x.size):
        out[i] = hypot(x[i], y[i])
    return out


def test_hypot_as_python_is_the_compiled_one_bit_for_bit():
    rng = np.random.default_rng(7)
    x = rng.normal(size=200_000)
    y = rng.normal(size=x.size) * rng.choice([1e-3, 1.0, 1e3], size=x.size)
    compiled = _compiled_hypots(x, y)
    as_python = np.array([_c_library_hypot(a, b) for a, b in zip(x, y, strict=True)])
    assert np.array_equal(compiled, np.hypot(x, y))  # numba calls the C library's hypot
    assert np.array_equal(as_python, compiled)
    cpython = np.array([math.hypot(a, b) for a, b in zip(x, y, strict=True)])
    assert np.any(cpython != compiled)  # why kernels do not call math.hypot as Python
    np.testing.assert_allclose(cpython, compiled, rtol=3e-16, atol=0.0)  # (an ulp apart)
