"""The ``yoyo`` command: one console entry point, one module per subcommand.

Every subcommand takes ``--config FILE.yaml`` (default: the shipped TABLE II config), repeatable
``--set dotted.key=value`` and ``--json PATH``. Bad input gives one line on stderr naming what was
wrong and what is allowed, exit code 2, no traceback; nothing half-written is left behind
(outputs are written to a temporary file and renamed into place).

A subcommand module defines ``HELP`` (one line), ``add_arguments(parser)`` and
``run(args, cfg) -> dict`` (the JSON result; the return code is ``result.get("exit_code", 0)``).
"""

from __future__ import annotations

import argparse
import importlib
import json
import math
import os
import stat
import sys
import tempfile
from pathlib import Path

from yoyo.config import ConfigError, load_config, one_line

#: subcommand -> module (imported only when that subcommand runs)
SUBCOMMANDS = {
    "run": "yoyo.tools.cmd_run",
    "simulate": "yoyo.tools.cmd_simulate",
    "bench": "yoyo.tools.bench",
    "config": "yoyo.tools.cmd_config",
    "verify-model": "yoyo.tools.cmd_verify",
    "identify": "yoyo.tools.cmd_identify",
    "campaign": "yoyo.tools.campaign.cli",
    "soak": "yoyo.tools.cmd_soak",
    "calibrate": "yoyo.tools.cmd_calibrate",
}


class UsageError(ValueError):
    """Bad command-line input (one-line message); exit code 2."""


class _Parser(argparse.ArgumentParser):
    def error(self, message: str):  # one line, exit 2 (argparse prints usage + error)
        raise UsageError(f"{self.prog}: {message}")


def _common(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--config", metavar="FILE.yaml", action="append", default=None,
                        help="config file (default: TABLE II); repeatable: files merge in order, "
                             "a later one winning")
    parser.add_argument("--set", dest="overrides", action="append", default=[],
                        metavar="dotted.key=value", help="override one config key (repeatable)")
    parser.add_argument("--json", metavar="PATH", help="write the machine-readable result here")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="yoyo", description="Digital twin of a robotic yo-yo (gravity-pull).")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for name, modname in SUBCOMMANDS.items():
        mod = importlib.import_module(modname)
        p = sub.add_parser(name, help=mod.HELP, description=mod.HELP)
        _common(p)
        mod.add_arguments(p)
    return parser


def positive_float(name: str, unit: str = "s", hi: float | None = None):
    """argparse type: a finite float > 0 [unit] (and <= ``hi``), with a one-line error naming
    the flag."""
    return _float_arg(name, unit, True, hi)


def nonnegative_float(name: str, unit: str = "s", hi: float | None = None):
    """argparse type: a finite float >= 0 [unit] (and <= ``hi``), with a one-line error naming
    the flag."""
    return _float_arg(name, unit, False, hi)


def _float_arg(name: str, unit: str, lo_open: bool, hi: float | None):
    def conv(text: str) -> float:
        try:
            v = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name} must be a number [{unit}], got {text!r}") from None
        if not math.isfinite(v) or v < 0 or (lo_open and v == 0) or (hi is not None and v > hi):
            allowed = f"{'(' if lo_open else '['}0, {'inf)' if hi is None else f'{hi:g}]'}"
            raise argparse.ArgumentTypeError(f"{name} must be in {allowed} [{unit}], got {text!r}")
        return v
    return conv


def int_range(name: str, lo: int, hi: int):
    """argparse type: an integer in [lo, hi], with a one-line error naming the flag."""
    def conv(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name} must be an integer, got {text!r}") from None
        if not lo <= v <= hi:
            raise argparse.ArgumentTypeError(f"{name} must be in {lo}..{hi}, got {text!r}")
        return v
    return conv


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


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
        if args.command is None:
            parser.print_help()
            return 2
        if args.json:
            check_output_path(args.json, "--json")
        cfg = load_config(args.config, args.overrides)
        mod = importlib.import_module(SUBCOMMANDS[args.command])
        result = mod.run(args, cfg)
        if args.json:
            write_json(args.json, result)
        return int(result.get("exit_code", 0))
    except (ConfigError, UsageError) as exc:
        print(f"yoyo: error: {one_line(str(exc))}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("yoyo: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
