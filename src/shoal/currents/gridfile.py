"""Reading a gridded current from a file: ``.npz`` (numpy) or NetCDF ``.nc`` (xarray)."""

from __future__ import annotations

import functools
import os
import zipfile
from pathlib import Path

import numpy as np

from ..errors import ScenarioError
from .fields import GriddedCurrent

__all__ = ["MAX_CURRENT_NODES", "read_current_grid"]

#: The most nodes a gridded current may have (four arrays of 8 bytes each: 128 MB).
MAX_CURRENT_NODES = 4_000_000


def read_current_grid(path: str | os.PathLike[str], where: str) -> GriddedCurrent:
    """The gridded current in the file at ``path``, checked.

    ``.npz``: arrays ``x`` (nx,), ``y`` (ny,), ``u`` and ``v`` (ny, nx). ``.nc``: variables
    ``u`` and ``v`` on the dimensions ``(y, x)``, read with xarray (any engine it has: scipy
    reads NetCDF 3). Coordinates must increase; every value must be finite.

    Raises
    ------
    ScenarioError
        One line naming ``where`` (the dotted key) and the file.
    """
    file = Path(path)
    try:
        stat = file.stat()
    except OSError as error:
        raise ScenarioError(f"{where}: cannot read {file}: {error.strerror}") from None
    return _read_cached(str(file.resolve()), stat.st_mtime_ns, stat.st_size, where)


@functools.lru_cache(maxsize=8)
def _read_cached(path: str, mtime_ns: int, size: int, where: str) -> GriddedCurrent:
    arrays = _read_nc(path, where) if path.endswith(".nc") else _read_npz(path, where)
    x, y, u, v = (np.asarray(arrays[k], dtype=float) for k in ("x", "y", "u", "v"))
    _check(x, y, u, v, f"{where}: {path}")
    return GriddedCurrent(x=x, y=y, u=u, v=v, source=path)


def _read_npz(path: str, where: str) -> dict[str, np.ndarray]:
    if not zipfile.is_zipfile(path):
        raise ScenarioError(f"{where}: {path} is not an .npz archive (numpy.savez writes one)")
    try:
        with np.load(path, allow_pickle=False) as data:
            missing = [k for k in ("x", "y", "u", "v") if k not in data.files]
            if missing:
                raise ScenarioError(
                    f"{where}: {path} has no array {missing[0]!r} (it needs x, y, u, v; it has "
                    f"{', '.join(data.files) or 'none'})"
                )
            x, y = data["x"], data["y"]
            _check_size(x, y, f"{where}: {path}")  # before the big arrays are read
            return {"x": x, "y": y, "u": data["u"], "v": data["v"]}
    except ScenarioError:
        raise
    except (OSError, ValueError) as error:
        raise ScenarioError(f"{where}: {path} is not a readable .npz file: {error}") from None


def _check_size(x: np.ndarray, y: np.ndarray, where: str) -> None:
    if x.size * y.size > MAX_CURRENT_NODES:
        raise ScenarioError(
            f"{where}: {x.size} x {y.size} nodes; at most {MAX_CURRENT_NODES:,} in all"
        )


def _read_nc(path: str, where: str) -> dict[str, np.ndarray]:
    try:
        import xarray
    except ImportError:
        raise ScenarioError(
            f"{where}: reading NetCDF ({path}) needs xarray: pip install 'shoal[currents]'"
        ) from None
    try:
        with xarray.open_dataset(path) as data:
            missing = [k for k in ("u", "v") if k not in data.variables]
            if missing:
                raise ScenarioError(f"{where}: {path} has no variable {missing[0]!r}")
            u = data["u"].transpose("y", "x")
            v = data["v"].transpose("y", "x")
            _check_size(u["x"].values, u["y"].values, f"{where}: {path}")  # before reading them
            return {"x": u["x"].values, "y": u["y"].values, "u": u.values, "v": v.values}
    except ScenarioError:
        raise
    except (OSError, ValueError, KeyError) as error:
        message = str(error).splitlines()[0] if str(error) else type(error).__name__
        raise ScenarioError(f"{where}: {path} is not a readable NetCDF file: {message}") from None


def _check(x: np.ndarray, y: np.ndarray, u: np.ndarray, v: np.ndarray, where: str) -> None:
    if x.ndim != 1 or y.ndim != 1 or len(x) < 2 or len(y) < 2:
        raise ScenarioError(f"{where}: x and y must be 1-D with at least 2 nodes each")
    _check_size(x, y, where)
    for name, values in (("u", u), ("v", v)):
        if values.shape != (len(y), len(x)):
            raise ScenarioError(
                f"{where}: {name} has shape {values.shape}; it must be (len(y), len(x)) = "
                f"({len(y)}, {len(x)})"
            )
        bad = int((~np.isfinite(values)).sum())
        if bad:
            raise ScenarioError(
                f"{where}: {name} has {bad} values that are not finite (fill land with 0)"
            )
    for name, values in (("x", x), ("y", y)):
        if not np.all(np.isfinite(values)) or not np.all(np.diff(values) > 0):
            raise ScenarioError(f"{where}: {name} must be finite and strictly increasing")
