"""The command line's shared argument parsing: a parser whose errors are one line, exit 2, and
argparse types that name the flag, the allowed range and the unit in their error."""

from __future__ import annotations

import argparse
import math

from yoyo.files import UsageError


class Parser(argparse.ArgumentParser):
    def error(self, message: str):  # one line, exit 2 (argparse prints usage + error)
        raise UsageError(f"{self.prog}: {message}")


def add_common(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--config", metavar="FILE.yaml", action="append", default=None,
                        help="config file (default: TABLE II); repeatable: files merge in order, "
                             "a later one winning")
    parser.add_argument("--set", dest="overrides", action="append", default=[],
                        metavar="dotted.key=value", help="override one config key (repeatable)")
    parser.add_argument("--json", metavar="PATH", help="write the machine-readable result here")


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
