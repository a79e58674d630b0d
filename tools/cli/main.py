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
import sys

from yoyo.config import ConfigError, load_config, one_line
from yoyo.files import UsageError, check_output_path, write_json
from yoyo.tools.cli.args import Parser, add_common

#: subcommand -> module (imported only when that subcommand runs)
SUBCOMMANDS = {
    "run": "yoyo.tools.cli.cmd_run",
    "simulate": "yoyo.tools.cli.cmd_simulate",
    "bench": "yoyo.tools.cli.cmd_bench",
    "config": "yoyo.tools.cli.cmd_config",
    "verify-model": "yoyo.tools.cli.cmd_verify",
    "identify": "yoyo.tools.cli.cmd_identify",
    "campaign": "yoyo.tools.cli.cmd_campaign",
    "soak": "yoyo.tools.cli.cmd_soak",
    "calibrate": "yoyo.tools.cli.cmd_calibrate",
}


def build_parser() -> argparse.ArgumentParser:
    parser = Parser(prog="yoyo", description="Digital twin of a robotic yo-yo (gravity-pull).")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=Parser)
    for name, modname in SUBCOMMANDS.items():
        mod = importlib.import_module(modname)
        p = sub.add_parser(name, help=mod.HELP.replace("%", "%%"), description=mod.HELP)
        add_common(p)
        mod.add_arguments(p)
    return parser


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
