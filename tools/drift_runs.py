"""The yo-yo changing while it plays: the single runs of docs/robustness.md ("A twin that stays
in sync").

``python -m yoyo.tools.drift_runs [--duration S] [--workers W] [--json PATH]``

Each scenario drifts the *true* yo-yo (``drift.*``) on the default config (full MuJoCo plant, drop
self-calibration) and runs ``yoyo run --duration 300 --no-rerun`` twice: with the on-line
re-identification (``observer.online=window``), without (``off``), and with the ILO's own
friction state instead (``friction-state``: ``observer.estimate_friction``). Per run: the status, the
largest |θ̇ error| after the 10th bottom and after ``RECOVERY`` s past a step, the largest climb
spread over any 60 s window after the 10th bottom, the mean |θ innovation| of the corrections
over the last half of the run, and, with ``window``, the believed e against the *effective* e:
the e a drop calibration finds on the plant as it is at that moment (:func:`effective_friction`,
interpolated between drop fits on a grid of true e), with the share of updates whose 95 %
interval holds it, and the fits' CPU over the run's.

Met: for a ramp, ok with |θ̇ error| < 2 % at every bottom after the 10th and every 60 s climb
spread within ±4 %; for a step, ok with |θ̇ error| < 2 % from ``RECOVERY`` s after the step.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from concurrent.futures import ProcessPoolExecutor

import numpy as np

from yoyo.config import load_config
from yoyo.control.drift import drifted
from yoyo.control.loop import run_closed_loop
from yoyo.files import write_json

__all__ = ["SCENARIOS", "MODES", "MAX_ERROR", "MAX_SPREAD", "RECOVERY", "run_one", "criteria",
           "effective_friction", "tracking"]

#: name -> the drift overrides (the issue's scenarios)
SCENARIOS = {
    "friction ramp x2 / 300 s": "drift.friction_rate=0.2",
    "coulomb x4 at 60 s": "drift.coulomb_step=3.0 drift.coulomb_step_time=60",
    "string +3% / 300 s": "drift.string_rate=0.006",
}
MAX_ERROR = 0.02       # |θ̇ error| [-]
MAX_SPREAD = 0.04      # climb spread over a 60 s window [-]
RECOVERY = 30.0        # after a step, the error must be back under MAX_ERROR within this [s]
WINDOW = 60.0          # the climb spread's window [s]


def criteria(res: dict, step_time: float | None = None) -> dict:
    """The figures of one run (module docstring)."""
    b = res["bottoms"]
    late = b[10:]
    errs = [abs(x["theta_dot_error"]) for x in late if x.get("theta_dot_error") is not None]
    after = [abs(x["theta_dot_error"]) for x in late if x.get("theta_dot_error") is not None
             and (step_time is None or x["t"] > step_time + RECOVERY)]
    t10 = b[9]["t"] if len(b) >= 10 else math.inf
    climbs = [(a["t"], a["climb"]) for a in res["apexes"]
              if a["t"] > t10 and a["climb"] is not None and np.isfinite(a["climb"])]
    spread = 0.0
    for k in range(int(res["t_end"] // WINDOW) + 1):
        c = np.array([v for t, v in climbs if k * WINDOW <= t < (k + 1) * WINDOW])
        if c.size >= 3:
            spread = max(spread, float(np.max(np.abs(c / c.mean() - 1.0))))
    half = res["t_end"] / 2
    innov = [abs(x["innovation"][0]) for x in b if x["t"] > half and x["status"] == "corrected"]
    worst = max(errs) if errs else None
    worst_after = max(after) if after else None
    if step_time is None:          # a ramp: every bottom after the 10th, and the climb spread
        met = res["status"] == "ok" and worst is not None and worst < MAX_ERROR and spread <= MAX_SPREAD
    else:                          # a step: back under MAX_ERROR within RECOVERY, and not lost
        met = res["status"] == "ok" and worst_after is not None and worst_after < MAX_ERROR
    return {"status": res["status"], "max_error": worst, "max_error_after_recovery": worst_after,
            "max_window_spread": spread, "mean_abs_theta_innovation_late": float(np.mean(innov))
            if innov else None, "met": met}


def effective_friction(overrides: str, e_true: list[float]) -> list[float]:
    """The e a drop calibration finds on the default plant with ``yoyo.e`` = each of ``e_true``
    (and ``overrides``, e.g. a stepped ``plant.coulomb_friction``)."""
    from yoyo.control.drop_test import self_calibrate

    out = []
    for e in e_true:
        cfg = load_config(overrides=overrides.split() + [f"yoyo.e={e}"])
        _, info = self_calibrate(cfg, "mujoco")
        out.append(info["params"]["e"]["value"] if info.get("status") == "accepted" else math.nan)
    return out


def tracking(res: dict, effective) -> dict:
    """The believed e at each accepted update against ``effective(t)``, the effective e of the
    plant as it is at t: the share of updates whose 95 % interval holds it, the largest relative
    error, the fits' CPU."""
    o = res["online"]
    inside, errs = [], []
    for t, e, lo, hi, ok in zip(o["t"], o["e"], o["e_lo"], o["e_hi"], o["believed"]):
        if not ok:
            continue
        eff = effective(t)
        inside.append(lo <= eff <= hi)
        errs.append(abs(e / eff - 1.0))
    return {"updates": len(o["t"]) - 1, "believed": int(sum(o["believed"])),
            "inside_95": float(np.mean(inside)) if inside else None,
            "max_rel_error": max(errs) if errs else None, "fit_cpu_s": float(sum(o["fit_cpu"])),
            "final_e": o["e"][-1]}


def _effective(cfg, duration: float):
    """effective(t): the drop calibration's e on the plant as it is at t (interpolated in the
    true e between drop fits at 4 values over the run's range; the stepped Coulomb friction
    after its step), and the grids it was built from."""
    e_true = [drifted(cfg, t)["e"] for t in (0.0, duration)]
    lo, hi = min(e_true), max(e_true)
    grid = list(np.linspace(lo, hi, 4)) if hi > lo else [lo, lo * 1.0001]
    before = effective_friction("", grid)
    d = cfg.drift
    if not d.coulomb_step:
        return (lambda t: float(np.interp(drifted(cfg, t)["e"], grid, before))), [grid, before]
    stepped = f"plant.coulomb_friction={cfg.plant.coulomb_friction * (1 + d.coulomb_step)}"
    after = effective_friction(stepped, grid)

    def effective(t):
        return float(np.interp(drifted(cfg, t)["e"], grid, before if t < d.coulomb_step_time else after))
    return effective, [grid, before, after]


#: how the robot believes e: re-identified on line, the drop's throughout, or the ILO's own
#: friction state (``observer.estimate_friction``, the older on-line estimate)
MODES = {"window": ["observer.online=window"], "off": ["observer.online=off"],
         "friction-state": ["observer.online=off", "observer.estimate_friction=true"]}


def run_one(name: str, online: str, duration: float) -> dict:
    over = SCENARIOS[name].split() + MODES[online]
    cfg = load_config(overrides=over)
    cpu0 = time.process_time()
    res = run_closed_loop(cfg, duration)
    cpu = time.process_time() - cpu0
    step = cfg.drift.coulomb_step_time if cfg.drift.coulomb_step else None
    row = {"scenario": name, "online": online, "run_cpu_s": cpu, **criteria(res, step)}
    if online == "window":
        effective, grids = _effective(cfg, duration)
        row.update(tracking(res, effective))
        row["fit_cpu_share"] = row["fit_cpu_s"] / max(cpu - row["fit_cpu_s"], 1e-9)
        row["effective_e_grid"] = grids
    return row


def _pct(v) -> str:
    return "n/a" if v is None else f"{100 * v:.2f}%"


def format_row(r: dict) -> str:
    """One markdown row of :data:`HEADER`."""
    track = (f" | {_pct(r.get('inside_95'))} | {_pct(r.get('max_rel_error'))} | "
             f"{_pct(r.get('fit_cpu_share'))}") if r["online"] == "window" else " | | | "
    innov = r["mean_abs_theta_innovation_late"]
    return (f"| {r['scenario']} | {r['online']} | {r['status']} | {_pct(r['max_error'])} | "
            f"{_pct(r['max_error_after_recovery'])} | {_pct(r['max_window_spread'])} | "
            f"{'n/a' if innov is None else f'{innov:.4f}'}{track} | {'yes' if r['met'] else 'no'} |")


HEADER = ("| scenario | online | status | max θ̇ err after 10th | same, after recovery | "
          "max 60 s climb spread | mean abs θ innovation, last half [rad] | effective e in 95% | "
          "max e error vs effective | fit CPU / loop CPU | met |\n"
          "|---|---|---|---|---|---|---|---|---|---|---|")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m yoyo.tools.drift_runs", description=__doc__.split("\n")[0])
    ap.add_argument("--duration", type=float, default=300.0, help="simulated time per run [s]")
    ap.add_argument("--workers", type=int, default=2, help="processes")
    ap.add_argument("--json", default=None, help="write the rows here")
    ap.add_argument("--scenario", action="append", choices=list(SCENARIOS), help="only these")
    ap.add_argument("--mode", action="append", choices=list(MODES), help="only these")
    a = ap.parse_args(argv)
    jobs = [(n, o) for n in a.scenario or SCENARIOS for o in a.mode or MODES]
    with ProcessPoolExecutor(min(a.workers, len(jobs))) as pool:
        rows = list(pool.map(run_one, *zip(*jobs), [a.duration] * len(jobs)))
    print(HEADER)
    for r in rows:
        print(format_row(r))
    if a.json:
        write_json(a.json, rows)
    return 0


if __name__ == "__main__":
    sys.exit(main())
