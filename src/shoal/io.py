"""Writing the files a user keeps: always atomically, so a crash never leaves half a file."""

from __future__ import annotations

import json
import os
import re
import tempfile
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import IO, Any

from .errors import OutputError

__all__ = ["atomic_path", "prepare_output", "write_json", "write_text"]


@contextmanager
def atomic_path(target: str | os.PathLike[str]) -> Iterator[Path]:
    """Yield a temporary path beside ``target``; rename it onto ``target`` if the block succeeds.

    The temporary file lives in the same folder, so the final ``os.replace`` is atomic on POSIX
    and Windows. If the block raises, the temporary file is removed and ``target`` is untouched.
    """
    target = Path(target)
    target.parent.mkdir(parents=True, exist_ok=True)
    # the temporary name keeps the suffix, for writers that choose the format by it
    handle, name = tempfile.mkstemp(
        prefix=f".{target.stem}.", suffix=f".part{target.suffix}", dir=target.parent
    )
    os.close(handle)
    temporary = Path(name)
    # mkstemp makes the file private; give it the permissions an ordinary new file would get
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(temporary, 0o666 & ~umask)
    try:
        yield temporary
        os.replace(temporary, target)
    finally:
        temporary.unlink(missing_ok=True)


def _write_with(
    target: str | os.PathLike[str], mode: str, writer: Callable[[IO[Any]], object]
) -> None:
    with atomic_path(target) as temporary, open(temporary, mode, encoding="utf-8", newline="") as f:
        writer(f)


def write_text(target: str | os.PathLike[str], text: str) -> None:
    """Write ``text`` to ``target`` atomically (UTF-8)."""
    _write_with(target, "w", lambda f: f.write(text))


def write_json(target: str | os.PathLike[str], data: Any) -> None:
    """Write ``data`` as indented JSON to ``target`` atomically; NaN and infinity are refused."""
    text = json.dumps(data, indent=2, allow_nan=False) + "\n"
    write_text(target, _compact_number_lists(text))


_NUMBER_LIST = re.compile(r"\[\s*((?:-?[0-9.eE+-]+|null)(?:,\s*(?:-?[0-9.eE+-]+|null))*)\s*\]")


def _compact_number_lists(text: str) -> str:
    """Put each innermost list of numbers on one line: ``[x, y]`` rather than four lines."""
    return _NUMBER_LIST.sub(lambda m: "[" + ", ".join(re.split(r",\s*", m.group(1))) + "]", text)


def prepare_output(folder: str | os.PathLike[str], files: tuple[str, ...] = ()) -> Path:
    """Make sure results can be written into ``folder`` before any work is done: create it if
    needed, try writing a file in it, and check that none of ``files`` is there as a folder.

    Raises
    ------
    OutputError
        One line with the path and the reason (it is a file, permission denied, read-only file
        system, ...).
    """
    folder = Path(folder)
    if folder.exists() and not folder.is_dir():
        raise OutputError(f"{folder}: cannot write results there: it is not a folder")
    try:
        folder.mkdir(parents=True, exist_ok=True)
        handle, probe = tempfile.mkstemp(prefix=".shoal-probe.", dir=folder)
        os.close(handle)
        os.unlink(probe)
    except OSError as error:
        reason = error.strerror or type(error).__name__
        raise OutputError(f"{folder}: cannot write results there: {reason}") from None
    for name in files:
        if (folder / name).is_dir():
            raise OutputError(f"{folder / name}: cannot write it: a folder of that name is there")
    return folder
