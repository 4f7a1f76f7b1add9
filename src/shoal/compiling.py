"""shoal's compiled kernels: their disk cache kept fresh, a notice while they compile, and a
faster way to call them.

shoal's kernels are compiled by numba the first time they run and cached on disk
(``cache=True``): later runs load them in a fraction of a second. The first run after an
install, or after shoal's source changed, spends some seconds compiling in silence; the command
line installs :func:`notify_compiling` so that a user knows why.

numba checks a cached kernel against its own source file only, while a kernel also holds, compiled
into it, the kernels it calls and the constants it reads from other files: after an edit of
``sim/guard.py``, a kernel of ``sim/drift.py`` that calls the guard's law would load from the
cache with the old law in it. :func:`stamp_with_package_sources` makes every kernel of shoal
stand for the whole package instead: any change to any of shoal's sources compiles them all
again, once.

A kernel's helper that only compiled code calls is an :func:`inner_kernel`: numba compiles it
without the entry points Python and C would call it by, which is less to compile.

Kernels run as Python (numba's JIT off, ``NUMBA_DISABLE_JIT=1``) compute what the compiled
kernels compute, bit for bit, as long as both call the same C library: :data:`hypot` is the
one function of theirs whose Python twin is CPython's own.
"""

from __future__ import annotations

import functools
import hashlib
import math
import os
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any, TextIO, TypeVar, cast

import numba
import numpy as np
from numba import typeof
from numba.core import caching, event
from numba.core.registry import CPUDispatcher

__all__ = [
    "BoundKernel",
    "FastKernel",
    "InnerKernel",
    "call_compiled",
    "entry_point",
    "hypot",
    "inner_kernel",
    "jit_is_off",
    "notify_compiling",
    "package_stamp",
    "stamp_with_package_sources",
    "type_key",
]

PACKAGE = Path(__file__).resolve().parent


def package_stamp(package: Path = PACKAGE) -> str:
    """A SHA-256 of every Python source under ``package``: each file's path within it and its
    bytes, in sorted order (the stamp changes whenever any source is edited, added, removed or
    renamed)."""
    digest = hashlib.sha256()
    for path in sorted(package.rglob("*.py")):
        try:
            source = path.read_bytes()
        except OSError:  # not a file one can read (an editor's lock, say): not a source
            continue
        digest.update(path.relative_to(package).as_posix().encode())
        digest.update(b"\0")
        digest.update(source)
        digest.update(b"\0")
    return digest.hexdigest()


@functools.lru_cache(maxsize=1)
def _stamp() -> str:
    return package_stamp()


# numba's base class of cache locators (``_CacheLocator`` since numba 0.49)
_LOCATOR_BASE: Any = getattr(caching, "_CacheLocator", object)


class _PackageStampedLocator(_LOCATOR_BASE):  # type: ignore[misc]
    """numba's own cache locator for a function of shoal (the same directory, the same file
    names), whose source stamp is :func:`package_stamp`: a cache written by other sources of
    shoal is stale, and numba compiles the kernel again and writes it anew."""

    def __init__(self, inner: Any) -> None:
        self._inner = inner

    def ensure_cache_path(self) -> None:
        self._inner.ensure_cache_path()

    def get_cache_path(self) -> str:
        return str(self._inner.get_cache_path())

    def get_source_stamp(self) -> str:
        return _stamp()

    def get_disambiguator(self) -> str:
        return str(self._inner.get_disambiguator())

    @classmethod
    def from_function(cls, py_func: Any, py_file: str) -> _PackageStampedLocator | None:
        try:
            Path(py_file).resolve().relative_to(PACKAGE)
        except (OSError, ValueError):  # not shoal's: numba's locators as they are
            return None
        for other in _numba_locators():
            if other is not cls:
                inner = other.from_function(py_func, py_file)
                if inner is not None:
                    return cls(inner)
        return None


def _numba_locators() -> list[Any]:
    """numba's list of cache locator classes, tried in order (empty for a numba that keeps
    them elsewhere: the cache is then numba's as it is)."""
    impl = getattr(caching, "CacheImpl", None) or getattr(caching, "_CacheImpl", None)
    locators = getattr(impl, "_locator_classes", None)
    return locators if isinstance(locators, list) else []


def stamp_with_package_sources() -> None:
    """From now on, stamp the disk cache of every kernel of shoal with :func:`package_stamp`
    (see the module); kernels defined before are left as they are, and calling it again does
    nothing. It runs when this module is imported, which ``shoal/__init__`` does first.
    ``SHOAL_KERNEL_STAMP=file`` leaves numba's own stamp (the kernel's file alone)."""
    locators = _numba_locators()
    if os.environ.get("SHOAL_KERNEL_STAMP") == "file" or _PackageStampedLocator in locators:
        return
    locators.insert(0, _PackageStampedLocator)


stamp_with_package_sources()  # on import: ``shoal/__init__`` imports this module first


class _CompileNotice(event.Listener):
    """Prints one line when numba first compiles a function of shoal (cache loads are not
    compiles, so a warm cache prints nothing)."""

    def __init__(self, stream: TextIO) -> None:
        self.stream = stream
        self.told = False

    def on_start(self, ev: event.Event) -> None:
        dispatcher: Any = ev.data["dispatcher"]
        module = getattr(dispatcher.py_func, "__module__", "") or ""
        if not self.told and module.startswith("shoal."):
            self.told = True
            print(
                "shoal: compiling kernels (once: they are cached for later runs) ...",
                file=self.stream,
                flush=True,
            )

    def on_end(self, ev: event.Event) -> None:
        pass


_installed: list[_CompileNotice] = []


def notify_compiling(stream: TextIO | None = None) -> None:
    """From now on, print one line on ``stream`` (stderr) when kernels start to compile.
    Calling it again does nothing."""
    if not _installed:
        notice = _CompileNotice(stream if stream is not None else sys.stderr)
        event.register("numba:compile", notice)  # type: ignore[no-untyped-call]
        _installed.append(notice)


class FastKernel:
    """A compiled kernel called through the machine code numba made for its first call's types.

    At every call numba's dispatcher works out the type of every argument before it runs the
    kernel: for a NamedTuple of arrays about 0.3 us per array, 10 us for the guard's eight
    bundles, more than some kernels take to run. A stage calls its kernel with arguments of the
    same types at every step (the arrays of one run, whose dtypes and layouts never change), so
    its first call finds the compiled entry point for those types (:func:`entry_point`, which
    compiles or loads it) and every call goes there directly. It does not check the types
    again: give
    each caller whose argument types are fixed its own ``FastKernel``. Layouts count as types:
    a column slice such as ``a[:, 2:]`` of an (m, 4) array is contiguous for m = 1 and strided
    for m > 1, so a kernel first called with it for one follower would read the wrong memory
    for more (measured: a fuzzy school of 5 after one of 2, in one process); pass whole arrays
    or slices of rows, which stay contiguous.
    """

    def __init__(self, kernel: Any) -> None:
        self.kernel = kernel
        self._entry: Any = None

    def __call__(self, *args: Any) -> Any:
        if self._entry is None:
            self._entry = entry_point(self.kernel, args)
        return self._entry(*args)


def _bound_entry(kernel: Any, fixed: tuple[Any, ...], varying: tuple[Any, ...]) -> Any:
    """The machine code of ``kernel`` for the types of ``fixed`` then ``varying`` (loaded from
    the cache or compiled, not run), with ``fixed`` bound as its leading arguments."""
    return functools.partial(entry_point(kernel, (*fixed, *varying)), *fixed)


#: The machine code found for each kernel and :func:`type_key` of its arguments
_ENTRY_POINTS: dict[tuple[Any, tuple[object, ...]], Any] = {}


_Function = TypeVar("_Function", bound=Callable[..., Any])


class InnerKernel(CPUDispatcher):
    """numba's dispatcher for an :func:`inner_kernel`: compiled kernels call it as numba's own
    dispatcher lets them; a call from Python is refused, for there is no machine code to call
    from Python (numba's would jump to address zero)."""

    def add_overload(self, cres: Any) -> None:
        """Keep the compiled result for compiled callers only (numba's own also enters it in
        the table its calls from Python look in)."""
        self.overloads[tuple(cres.signature.args)] = cres

    def _compile_for_args(self, *args: Any, **kws: Any) -> Any:
        """Where numba's dispatcher goes for a call from Python that its table does not hold
        (here: every such call)."""
        self.refuse()

    def refuse(self) -> None:
        """Raise the :class:`TypeError` of a call from Python."""
        raise TypeError(
            f"{self.py_func.__module__}.{self.py_func.__qualname__} is called by shoal's "
            "compiled kernels only: call it from Python with "
            "shoal.compiling.call_compiled(kernel, *args)"
        )


def inner_kernel(function: _Function) -> _Function:
    """Decorate a kernel that only other compiled kernels call, never Python: numba compiles it
    (and caches it on disk, as ``numba.njit(cache=True)``) without the Python wrapper, which
    unboxes every argument of a call from Python, or the C callback. A first `shoal paper`
    compiles some 3 s less for it (docs/benchmarks.md, session 26); what the kernels compute
    is the same, bit for bit. Called from Python it raises :class:`TypeError`. With numba's JIT off
    (``NUMBA_DISABLE_JIT=1``) it is the Python function, as every kernel then is."""
    options: dict[str, Any] = {"no_cpython_wrapper": True, "no_cfunc_wrapper": True}
    compiled = numba.njit(cache=True, **options)(function)
    if isinstance(compiled, CPUDispatcher):  # (not the Python function: the JIT is on)
        # numba builds the dispatcher, its options and its cache; the subclass adds no state,
        # only how a call from Python is taken
        compiled.__class__ = InnerKernel
    return cast(_Function, compiled)


def jit_is_off() -> bool:
    """Whether numba's JIT is switched off (``NUMBA_DISABLE_JIT=1``): then every kernel is its
    Python function and nothing compiles."""
    return bool(getattr(numba.config, "DISABLE_JIT", False))


def _c_library_hypot(x: float, y: float) -> float:
    """sqrt(x^2 + y^2) by the C library's ``hypot``, which numpy calls (and compiled code)."""
    return float(np.hypot(x, y))


hypot: Callable[[float, float], float] = _c_library_hypot if jit_is_off() else math.hypot
"""The length sqrt(x^2 + y^2), for kernels: ``math.hypot`` where numba compiles them (its
compiled ``math.hypot`` calls the C library's ``hypot``) and the C library's where they run as
Python. CPython's ``math.hypot`` is its own, correctly rounded: it differs from the C library's
in the last bit for some 0.2% of inputs (measured over 2 million), and a run of kernels as
Python with it parts from the compiled run by an ulp here and there."""


@numba.njit
def _trampoline(kernel: Any, *args: Any) -> Any:  # pragma: no cover - compiled
    return kernel(*args)


def call_compiled(kernel: Any, *args: Any) -> Any:
    """``kernel(*args)`` run as compiled code, for an :func:`inner_kernel` (or any kernel) called
    from Python, in a test or a notebook: through a compiled call that numba compiles once for
    each kernel and argument types (not cached on disk). With numba's JIT off, the Python
    function is called."""
    if _is_python(kernel):
        return kernel(*args)
    return _trampoline(kernel, *args)


def _is_python(kernel: Any) -> bool:
    """Whether ``kernel`` is its Python function (numba's JIT is off), not a dispatcher."""
    return getattr(kernel, "compile", None) is None


def entry_point(kernel: Any, args: tuple[Any, ...]) -> Any:
    """The machine code of the numba ``kernel`` for the types of ``args`` (loaded from the cache
    or compiled, not run). Found once for each :func:`type_key` of ``args``: numba's own
    typing of the arguments, 0.3 us an array, is done only the first time (a run's kernels
    take some 220 arrays: 3-5 ms a run). With numba's JIT switched off
    (``NUMBA_DISABLE_JIT=1``, numba's way to step through a kernel in a debugger), a kernel is
    its Python function, and that is what is returned."""
    if _is_python(kernel):
        return kernel
    if isinstance(kernel, InnerKernel):  # no machine code for a call from Python
        kernel.refuse()
    key = (kernel, tuple(type_key(a) for a in args))
    found = _ENTRY_POINTS.get(key)
    if found is None:
        found = kernel.compile(tuple(kernel.typeof_pyval(a) for a in args))
        _ENTRY_POINTS[key] = found
    return found


def type_key(value: Any) -> object:
    """A key that is the same for two values only where numba types them alike (it may tell
    apart values that numba types alike, never the other way): for an array its class, dtype,
    dimensions, layout, alignment and whether it is writeable; for a tuple (a NamedTuple too)
    its class and its items' keys; for a float, bool, None or numpy scalar its class; for an
    int its class and whether it fits in int64 (numba types a larger one uint64); for anything
    else numba's own type of it."""
    kind = type(value)
    if kind is np.ndarray or isinstance(value, np.ndarray):
        flags = value.flags
        return (kind, value.dtype, value.ndim, flags.c_contiguous, flags.f_contiguous,
                flags.aligned, flags.writeable)  # fmt: skip
    if isinstance(value, tuple):
        return (kind, *(type_key(item) for item in value))
    if kind is int:
        return (int, -(2**63) <= value < 2**63)
    if kind in _PLAIN_SCALARS or isinstance(value, np.generic):
        return kind
    try:
        return cast(object, typeof(value))  # type: ignore[no-untyped-call]
    except ValueError:  # (numba cannot type it: the kernel's compile says so)
        return (kind, "untyped")


#: Python scalars that numba types by their class alone
_PLAIN_SCALARS = frozenset({float, bool, complex, type(None)})


class BoundKernel:
    """A compiled kernel that is called many times with the same leading arguments.

    A stage calls its kernel at every step with the same arrays (those of the run's
    :class:`~shoal.sim.state.Step`, which the step's stages write in place, and the stage's own
    bundles) and, after them, a few numbers that change (the leader's progress, say).
    ``BoundKernel(kernel, fixed)`` takes the leading arguments once per ``owner`` (the step;
    after a reset, a new one), ``fixed(owner)``, and binds them with :func:`functools.partial`
    to the machine code compiled for their types and those of the first call's other
    arguments. A call ``bound(owner, *varying)`` then costs only the unboxing of the
    arguments: no argument tuple built in Python, no attribute looked up, no type checked.

    As with :class:`FastKernel`, the types are not checked again: ``varying`` must keep its
    types (a float stays a float), and ``fixed(owner)`` must give the same objects for as long
    as the owner lives (a stage that replaces one of its bundles must start a new owner).
    """

    def __init__(self, kernel: Any, fixed: Any) -> None:
        self.kernel = kernel
        self.fixed = fixed
        self._owner: Any = None
        self._call: Any = None

    def forget(self) -> None:
        """Take the leading arguments again at the next call, whatever its owner (after a stage
        replaced one of the bundles it gives)."""
        self._owner = self._call = None

    def __call__(self, owner: Any, *varying: Any) -> Any:
        if owner is not self._owner:
            self._call = _bound_entry(self.kernel, tuple(self.fixed(owner)), varying)
            self._owner = owner
        return self._call(*varying)
