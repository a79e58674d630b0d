"""Files written whole or not at all, and the one error they raise (the config layer's utility).

:func:`write_atomic` writes to a temporary file in the target's directory and renames it into
place, so that an output appears whole or not at all; :func:`check_output_path` checks before
any work that an output can be written; :func:`write_json` writes a result dict as JSON (numpy
scalars as numbers, non-finite floats as ``null``).
"""

from __future__ import annotations

import json
import math
import os
import stat
import tempfile
from pathlib import Path


class UsageError(ValueError):
    """Bad command-line input (one-line message); exit code 2."""


def _jsonable(obj):
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if hasattr(obj, "item") and callable(obj.item):       # numpy scalars
        return obj.item()
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


def check_output_path(path: str | os.PathLike, flag: str = "", regular: bool = False) -> Path:
    """Check before any work that an output can be written at ``path``; return it.

    The parent must be an existing directory in which a file can be created, and ``path`` must
    not be a directory. An existing non-regular file (``/dev/null``, ``/dev/full``, a FIFO) is
    written in place; with ``regular=True`` (outputs streamed by another library) it is refused.

    Raises
    ------
    UsageError
        One line naming the flag and the path.
    """
    what = f"{flag} {path}".strip()
    if "\x00" in str(path):
        raise UsageError(f"{what}: a path cannot contain a NUL character")
    path = Path(path)
    if not str(path) or path.name in ("", ".", ".."):
        raise UsageError(f"{what}: expected a file path")
    try:
        os.stat(path)
    except (FileNotFoundError, NotADirectoryError):
        pass                                   # (a file used as a directory: said below)
    except OSError as exc:                     # a name too long, a symlink loop...
        raise UsageError(f"{what}: {exc.strerror or exc}") from None
    if path.is_dir():
        raise UsageError(f"{what}: is a directory, expected a file path")
    if path.exists() and not path.is_file():
        if regular:
            raise UsageError(f"{what}: not a regular file, expected a file path")
        return path
    parent = path.parent
    if not parent.exists():
        raise UsageError(f"{what}: directory {parent} does not exist")
    if not parent.is_dir():
        raise UsageError(f"{what}: {parent} is not a directory")
    try:
        fd, tmp = tempfile.mkstemp(dir=parent, prefix=f".{path.name[:64]}.", suffix=".probe")
    except OSError as exc:
        raise UsageError(f"{what}: cannot create a file in {parent} ({exc.strerror or exc})") from None
    os.close(fd)
    os.unlink(tmp)
    return path


def _file_mode(target: Path) -> int:
    """The permission bits for ``target``: its own if it exists, else 0666 less the umask."""
    try:
        return stat.S_IMODE(os.stat(target).st_mode)
    except OSError:
        umask = os.umask(0)
        os.umask(umask)
        return 0o666 & ~umask


def write_atomic(path: str | os.PathLike, text: str | bytes) -> Path:
    """Write a file so that it either appears whole or not at all.

    A regular file is written to a temporary file in the same directory and renamed into place
    (through a symbolic link, the link's target is replaced); an existing non-regular file
    (``/dev/null``, ``/dev/full``) is written in place. Any failure is a one-line
    :class:`UsageError`.
    """
    path = Path(path)
    check_output_path(path)
    data = text.encode("utf-8") if isinstance(text, str) else text
    if path.exists() and not path.is_file():
        try:
            with open(path, "wb") as fh:
                fh.write(data)
        except OSError as exc:
            raise UsageError(f"{path}: cannot write ({exc.strerror or exc})") from None
        return path
    target = Path(os.path.realpath(path))
    try:
        fd, tmp = tempfile.mkstemp(dir=target.parent, prefix=f".{target.name[:64]}.", suffix=".tmp")
    except OSError as exc:
        raise UsageError(f"{path}: cannot write ({exc.strerror or exc})") from None
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
        os.chmod(tmp, _file_mode(target))       # mkstemp makes 0600; a new file follows the umask
        os.replace(tmp, target)
    except OSError as exc:
        Path(tmp).unlink(missing_ok=True)
        raise UsageError(f"{path}: cannot write ({exc.strerror or exc})") from None
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def write_json(path, result: dict) -> Path:
    return write_atomic(path, json.dumps(_jsonable(result), indent=1, allow_nan=False) + "\n")
