"""The robot on yo-yos and sensors it was never told about: the single runs of docs/robustness.md.

``python -m yoyo.tools.truth_runs [--duration S] [--workers W] [--json PATH] [--case KEY=VALUE ...]``

Each case changes the *truth* (``yoyo.*``, ``sensor.*``) while the robot believes TABLE II
(``yoyo/configs/believe-table2.yaml``), and runs ``yoyo run --duration 120 --no-rerun`` on the
full MuJoCo plant with the default drop self-calibration. A case meets the criteria when the run
is ok, |θ̇ error| < 2% at every bottom after the 10th (a bottom without an estimate counts
against it) and the climb spread after the 10th bottom is within ±4%. It prints one markdown row
per case (with what the calibration believed) and writes the rows as JSON.
"""

from __future__ import annotations

import argparse
import sys
from concurrent.futures import ProcessPoolExecutor

from yoyo.config import load_config
from yoyo.control.loop import run_closed_loop
from yoyo.files import write_json
from yoyo.tools.identify_sweep import belief_config

__all__ = ["CASES", "MAX_ERROR", "MAX_SPREAD", "run_case", "criteria", "format_row"]

#: The cases (space-separated ``key=value`` overrides of the truth); "" is the nominal yo-yo.
CASES = ("yoyo.m=0.045", "yoyo.m=0.06", "yoyo.m=0.065", "yoyo.m=0.07", "yoyo.r=0.008", "yoyo.r=0.012",
         "yoyo.J=4e-5", "yoyo.J=9e-5", "yoyo.l=0.12", "sensor.delay=0.001", "sensor.delay=0.002",
         "sensor.delay=0.005", "sensor.bias=0.2", "sensor.bias=-0.2", "sensor.lowpass=50 sensor.delay=0.003",
         "")
MAX_ERROR = 0.02       # |θ̇ error| at every bottom after the 10th [-]
MAX_SPREAD = 0.04      # climb spread after the 10th bottom [-]


def criteria(result: dict) -> dict:
    """``max_error`` after the 10th bottom, ``missing`` (bottoms after it without an estimate),
    ``spread``, ``met``; and, reported beside the criteria, ``energy_level``: the median of the
    controller's E / E_d - 1 over the bottoms after the 10th (a controller that settles away from
    its target, e.g. on its proportional term alone, climbs steadily and meets the spread)."""
    late = result["bottoms"][10:]
    errs = [abs(b["theta_dot_error"]) for b in late if b.get("theta_dot_error") is not None]
    missing = len(late) - len(errs)
    spread = result["summary"]["climb_spread_after_10"]
    worst = max(errs) if errs else None
    met = (result["status"] == "ok" and worst is not None and worst < MAX_ERROR and missing == 0
           and spread is not None and spread <= MAX_SPREAD)
    levels = sorted(b["E"] / b["E_d"] - 1.0 for b in late if b.get("E") is not None and b.get("E_d"))
    level = levels[len(levels) // 2] if levels else None
    return {"max_error": worst, "missing": missing, "spread": spread, "met": met, "energy_level": level}


def run_case(case: str, duration: float) -> dict:
    """One case: the closed-loop run and its row."""
    cfg = load_config([belief_config()], case.split())
    res = run_closed_loop(cfg, duration)
    cal = res.get("calibration") or {}
    return {"case": case, "status": res["status"], "reason": res["reason"],
            "bounces": res["summary"]["bounces"], **criteria(res),
            "calibration": {"status": cal.get("status"), "reason": cal.get("reason"),
                            "params": {k: v["value"] for k, v in cal.get("params", {}).items()},
                            "force_offset": cal.get("force_offset")}}


def _pct(v) -> str:
    return "—" if v is None else f"{100 * v:.2f}%"


def format_row(row: dict) -> str:
    """One markdown table row."""
    cal, p = row["calibration"], row["calibration"]["params"]
    if cal["status"] == "accepted":
        believed = (f"accepted (m {1e3 * p['m']:.2f} g, r {1e3 * p['r']:.2f} mm, J {p['J']:.3g}, "
                    f"b {cal['force_offset']:.3f} N)")
    else:
        believed = f"{cal['status']} ({cal['reason']})"
    return (f"| `{row['case'] or '(none)'}` | {row['status']} | {row['bounces']} | "
            f"{_pct(row['max_error'])} | {row['missing']} | {_pct(row['spread'])} | "
            f"{_pct(row.get('energy_level'))} | {'MET' if row['met'] else 'NOT MET'} | {believed} |")


HEADER = ("| set | status | bounces | max θ̇ error after 10th | no est. | spread after 10th | E / E_d - 1 "
          "after 10th | criteria | calibration |\n|---|---|---|---|---|---|---|---|---|")


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m yoyo.tools.truth_runs", description=__doc__.split("\n")[0])
    p.add_argument("--duration", type=float, default=120.0, help="simulated time per case [s]")
    p.add_argument("--workers", type=int, default=1, help="processes")
    p.add_argument("--json", help="write the rows here")
    p.add_argument("--case", action="append", metavar="'KEY=VALUE ...'",
                   help="run this case instead of the shipped list (repeatable)")
    args = p.parse_args(argv)
    cases = args.case or list(CASES)
    with ProcessPoolExecutor(max_workers=max(1, args.workers)) as pool:
        rows = list(pool.map(run_case, cases, [args.duration] * len(cases)))
    print(HEADER)
    for row in rows:
        print(format_row(row))
    print(f"\n{sum(r['met'] for r in rows)} of {len(rows)} cases meet the criteria")
    if args.json:
        write_json(args.json, {"duration": args.duration, "rows": rows})
    return 0


if __name__ == "__main__":
    sys.exit(main())
