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
import sys
import tempfile
from pathlib import Path

from yoyo.config import ConfigError, load_config

#: subcommand -> module (imported only when that subcommand runs)
SUBCOMMANDS = {
    "run": "yoyo.tools.cmd_run",
    "simulate": "yoyo.tools.cmd_simulate",
    "bench": "yoyo.tools.bench",
    "config": "yoyo.tools.cmd_config",
    "verify-model": "yoyo.tools.cmd_verify",
    "identify": "yoyo.tools.cmd_identify",
    "campaign": "yoyo.tools.campaign.cli",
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


def positive_float(name: str, unit: str = "s"):
    """argparse type: a finite float > 0 [unit], with a one-line error naming the flag."""
    return _float_arg(name, unit, lambda v: v > 0, "> 0")


def nonnegative_float(name: str, unit: str = "s"):
    """argparse type: a finite float >= 0 [unit], with a one-line error naming the flag."""
    return _float_arg(name, unit, lambda v: v >= 0, ">= 0")


def _float_arg(name: str, unit: str, ok, allowed: str):
    def conv(text: str) -> float:
        try:
            v = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name} must be a number [{unit}], got {text!r}") from None
        if not math.isfinite(v) or not ok(v):
            raise argparse.ArgumentTypeError(f"{name} must be {allowed} [{unit}], got {text!r}")
        return v
    return conv


def check_output_path(flag: str, path: str | os.PathLike) -> None:
    """Raise UsageError (one line) unless ``path`` can be written: its directory exists, and it
    is not itself a directory. Call before the work that produces the file starts."""
    path = Path(path)
    parent = path.parent if str(path.parent) else Path(".")
    if not parent.is_dir():
        raise UsageError(f"{flag} {path}: directory {parent} does not exist")
    if path.is_dir():
        raise UsageError(f"{flag} {path}: is a directory, expected a file path")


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


def write_atomic(path: str | os.PathLike, text: str | bytes) -> Path:
    """Write a file so that it either appears whole or not at all."""
    path = Path(path)
    parent = path.parent if str(path.parent) else Path(".")
    if not parent.is_dir():
        raise UsageError(f"{path}: directory {parent} does not exist")
    mode = "wb" if isinstance(text, bytes) else "w"
    fd, tmp = tempfile.mkstemp(dir=parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, mode) as fh:
            fh.write(text)
        os.replace(tmp, path)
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
            parent = Path(args.json).parent
            if str(parent) and not parent.is_dir():
                raise UsageError(f"--json {args.json}: directory {parent} does not exist")
        cfg = load_config(args.config, args.overrides)
        mod = importlib.import_module(SUBCOMMANDS[args.command])
        result = mod.run(args, cfg)
        if args.json:
            write_json(args.json, result)
        return int(result.get("exit_code", 0))
    except (ConfigError, UsageError) as exc:
        print(f"yoyo: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("yoyo: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
