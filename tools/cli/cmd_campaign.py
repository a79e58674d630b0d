"""``yoyo campaign``: run, watch, export, report and replay stress campaigns.

- ``yoyo campaign run SPEC --out DIR [--workers N] [--ray [ADDRESS]]``: run what is missing of
  the campaign (SPEC: a shipped name such as ``smoke``, ``mismatch``, or a path);
- ``yoyo campaign status DIR``: total, done, failed, pending;
- ``yoyo campaign export DIR --csv PATH``: one row per scenario, factor columns by dotted key;
- ``yoyo campaign report DIR --out REPORT_DIR [--only KEY=VALUE]``: ``report.md`` and PNG plots
  (of one value of a grid factor, with ``--only``);
- ``yoyo campaign replay DIR SCENARIO_ID [--rrd PATH]``: re-run one scenario with a Rerun
  recording and check its metrics against the stored row;
- ``yoyo campaign compare DIR_A DIR_B [--only KEY=VALUE]``: two runs of one spec (two robots on
  the same draws and seeds), scenario by scenario: McNemar's exact test on the discordant pairs.

Every one takes ``--json PATH``. ``--config`` / ``--set`` apply to ``run`` only: they give the
config the spec's ``base`` applies to (part of every scenario's id).
"""

from __future__ import annotations

import argparse
import csv
import io
import math
from pathlib import Path

from yoyo.config import Config

HELP = ("stress campaigns: many closed-loop runs over mismatch and faults "
        "(run/status/export/report/replay/compare)")

_ACTIONS = ("run", "status", "export", "report", "replay", "compare")


def _common(p) -> None:
    # the `yoyo` parser's --config/--set/--json, also accepted after the action; SUPPRESS keeps
    # a value given before the action (argparse copies a sub-parser's defaults over it)
    S = argparse.SUPPRESS
    p.add_argument("--config", metavar="FILE.yaml", default=S,
                   help="(run only) config file the spec's base applies to (default: TABLE II)")
    p.add_argument("--set", dest="overrides", action="append", default=S,
                   metavar="dotted.key=value", help="(run only) override one config key (repeatable)")
    p.add_argument("--json", metavar="PATH", default=S, help="write the machine-readable result here")


def _workers(text: str) -> int:
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"--workers must be an integer >= 1, got {text!r}") from None
    if n < 1:
        raise argparse.ArgumentTypeError(f"--workers must be >= 1, got {text!r}")
    return n


def add_arguments(p) -> None:
    from yoyo.tools.cli.args import Parser

    sub = p.add_subparsers(dest="campaign_command", metavar="ACTION", parser_class=Parser)
    r = sub.add_parser("run", help="run what is missing of a campaign",
                       description="Run every scenario of SPEC that DIR does not hold yet.")
    r.add_argument("spec", metavar="SPEC", help="a shipped spec's name (smoke, mismatch, "
                   "sensor-faults) or a path to a spec .yaml")
    r.add_argument("--out", required=True, metavar="DIR", help="campaign directory (created)")
    r.add_argument("--workers", type=_workers, default=None, metavar="N",
                   help="parallel workers (default: one per core; with --ray local: its CPUs)")
    r.add_argument("--ray", nargs="?", const="", default=None, metavar="ADDRESS",
                   help="run on Ray (pip install 'yoyo-twin[ray]'): the cluster at ADDRESS; "
                        "'local': a new private local instance; no ADDRESS: as ray.init() finds "
                        "it (RAY_ADDRESS, the latest `ray start` cluster here, else local)")
    r.add_argument("--retry-failed", action="store_true", help="also re-run scenarios stored as failed")
    r.add_argument("--no-progress", action="store_true", help="no progress bar")
    s = sub.add_parser("status", help="how much of a campaign is done")
    s.add_argument("dir", metavar="DIR")
    e = sub.add_parser("export", help="the campaign table as CSV")
    e.add_argument("dir", metavar="DIR")
    e.add_argument("--csv", required=True, metavar="PATH", help="CSV file to write")
    rep = sub.add_parser("report", help="report.md and PNG plots of a campaign")
    rep.add_argument("dir", metavar="DIR")
    rep.add_argument("--out", required=True, metavar="REPORT_DIR", help="report directory (created)")
    rep.add_argument("--worst", type=_workers, default=10, metavar="N",
                     help="worst scenarios listed (default 10)")
    rep.add_argument("--only", action="append", default=[], metavar="KEY=VALUE",
                     help="only the scenarios with this value of a grid factor, e.g. "
                          "observer.calibration=none (repeatable)")
    rp = sub.add_parser("replay", help="re-run one scenario with a Rerun recording")
    rp.add_argument("dir", metavar="DIR")
    rp.add_argument("scenario_id", metavar="SCENARIO_ID")
    from yoyo.tools.viewer.rerun_sink import add_arguments as add_rerun_arguments

    add_rerun_arguments(rp)
    cmp = sub.add_parser("compare", help="two runs of one spec, scenario by scenario (McNemar)",
                         description="Pair the scenarios of two runs of one spec (the same draws and "
                                     "seeds, other bases or code) and test the difference.")
    cmp.add_argument("dir", metavar="DIR_A")
    cmp.add_argument("dir_b", metavar="DIR_B")
    cmp.add_argument("--only", action="append", default=[], metavar="KEY=VALUE",
                     help="only the scenarios with this value of a grid factor (repeatable)")
    for q in (r, s, e, rep, rp, cmp):
        _common(q)


def _usage(msg: str):
    from yoyo.files import UsageError

    return UsageError(msg)


def _open(directory: str):
    from yoyo.tools.campaign.store import Store

    if not Store.exists(directory):
        raise _usage(f"{directory}: not a campaign directory (no campaign.sqlite)")
    return Store.open(directory)


def run(args, cfg: Config) -> dict:
    action = getattr(args, "campaign_command", None)
    if action is None:
        raise _usage(f"yoyo campaign: choose an action: {', '.join(_ACTIONS)}")
    if action != "run" and (args.config or args.overrides):
        raise _usage(f"yoyo campaign {action}: --config/--set apply to `yoyo campaign run` only")
    return {"run": _run, "status": _status, "export": _export, "report": _report,
            "replay": _replay, "compare": _compare}[action](args)


# ----------------------------------------------------------------------------------------------


def _run(args) -> dict:
    from yoyo.tools.campaign.engine import CampaignError, RunOptions, run_campaign
    from yoyo.tools.campaign.spec import base_config, load_spec

    spec = load_spec(args.spec)
    base = base_config(spec, args.config, args.overrides)
    out = Path(args.out)
    if str(out.parent) and not out.parent.is_dir():
        raise _usage(f"--out {out}: directory {out.parent} does not exist")
    opts = RunOptions(workers=args.workers, ray=args.ray, retry_failed=args.retry_failed,
                      progress=not args.no_progress)
    try:
        res = run_campaign(spec, base, out, opts)
    except CampaignError as exc:
        raise _usage(str(exc)) from None
    c = res["counts"]
    by = ", ".join(f"{k} {v}" for k, v in c["by_status"].items())
    rate = res["sim_s_per_wall_s_per_core"]
    if res["ran"]:
        print(f"campaign {spec.name}: {c['total']} scenarios; ran {res['ran']} now in "
              f"{res['wall_s']:.1f} s ({res['engine']}, {res['workers']} worker(s), "
              f"{rate:.1f} simulated s per wall s per core)")
    else:
        print(f"campaign {spec.name}: {c['total']} scenarios; nothing left to run")
    print(f"  done {c['done']}, failed {c['failed']}, pending {c['pending']}  ({by or 'nothing stored'})")
    print(f"  results: {out / 'campaign.sqlite'}")
    res["exit_code"] = 1 if c["failed"] or c["pending"] else 0
    return res


def _status(args) -> dict:
    with _open(args.dir) as store:
        c = store.counts()
        meta = store.meta()
    print(f"campaign {meta['name']} in {args.dir}: total {c['total']}, done {c['done']}, "
          f"failed {c['failed']}, pending {c['pending']}")
    for k, v in c["by_status"].items():
        print(f"  {k:<12} {v}")
    return {**c, "name": meta["name"], "directory": args.dir, "code_version": meta["code_version"]}


def _cell(v) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return ""
    return repr(v) if isinstance(v, float) else str(v)


def _export(args) -> dict:
    from yoyo.files import write_atomic

    with _open(args.dir) as store:
        rows = store.rows()
    if not rows:
        raise _usage(f"{args.dir}: the campaign has no scenarios")
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    cols = list(rows[0])
    w.writerow(cols)
    for row in rows:
        w.writerow([_cell(row[c]) for c in cols])
    write_atomic(args.csv, buf.getvalue())
    print(f"{len(rows)} scenarios -> {args.csv}")
    return {"csv": args.csv, "rows": len(rows), "columns": cols}


def _report(args) -> dict:
    from yoyo.tools.campaign.report import write_report
    from yoyo.tools.campaign.store import SelectionError

    out = Path(args.out)
    if str(out.parent) and not out.parent.is_dir():
        raise _usage(f"--out {out}: directory {out.parent} does not exist")
    only = _only(args.only)
    with _open(args.dir) as store:
        try:
            return write_report(store, out, worst=args.worst, only=only)
        except SelectionError as exc:
            raise _usage(str(exc)) from None


def _only(items: list[str]) -> dict[str, str]:
    """``--only KEY=VALUE`` items as {key: value}."""
    only = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key or not value:
            raise _usage(f"--only {item}: expected KEY=VALUE, e.g. observer.calibration=none")
        only[key.strip()] = value.strip()
    return only


def _replay(args) -> dict:
    from yoyo.tools.campaign.replay import replay

    with _open(args.dir) as store:
        res = replay(store, args.scenario_id, args)
    return res


def _compare(args) -> dict:
    from yoyo.tools.campaign.compare import CompareError, compare, summary_lines
    from yoyo.tools.campaign.store import SelectionError

    only = _only(args.only)
    with _open(args.dir) as a, _open(args.dir_b) as b:
        try:
            res = compare(a, b, only)
        except (CompareError, SelectionError) as exc:
            raise _usage(f"yoyo campaign compare {args.dir} {args.dir_b}: {exc}") from None
    for line in summary_lines(res):
        print(line)
    return {**res, "A": args.dir, "B": args.dir_b}
