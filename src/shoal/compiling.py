"""A notice, once per process, when shoal's compiled kernels are being compiled.

shoal's kernels are compiled by numba the first time they run and cached on disk
(``cache=True``): later runs load them in a fraction of a second. The first run after an
install, or after shoal's source changed, spends some seconds compiling in silence; the command
line installs :func:`notify_compiling` so that a user knows why.
"""

from __future__ import annotations

import sys
from typing import Any, TextIO

from numba.core import event

__all__ = ["FastKernel", "notify_compiling"]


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
    after the first call, which compiles or loads the kernel through the dispatcher, this calls
    the compiled entry point for those types directly. It does not check the types again: give
    each caller whose argument types are fixed its own ``FastKernel``.
    """

    def __init__(self, kernel: Any) -> None:
        self.kernel = kernel
        self._entry: Any = None

    def __call__(self, *args: Any) -> Any:
        if self._entry is not None:
            return self._entry(*args)
        result = self.kernel(*args)
        types = tuple(self.kernel.typeof_pyval(a) for a in args)
        compiled = self.kernel.overloads.get(types)
        if compiled is not None:  # else (a numba without this) keep to the dispatcher
            self._entry = compiled.entry_point
        return result
