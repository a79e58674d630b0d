"""The push a yo-yo needs from the robot's hand: may a region of a campaign's domain be excluded?

``python -m yoyo.tools.least_push CAMPAIGN_DIR [--json PATH]``

Issue 19 allows a region to be left out of a campaign only where it cannot be played at all, by a
physical number computed from the yo-yo and the configured hand. The number here is the issue's
own: the hand is held by a PD servo of stiffness k_p (``hand.kp``), so a push F displaces it by
F / k_p, and moving it up through a bottom pulse of height ΔT above the fall level gains at most
~ΔT F / k_p. To make up the loss ΔE of a half cycle the push must then be at least

    F_min = k_p ΔE / ΔT.

ΔE and ΔT are those of the true yo-yo's analytic model (θ_s held, hand fixed: the least loss a
plant can have; the plant's string swing, elasticity and wobble only add to it), thrown at
``run.throw_speed`` from fully wound, between its first and second bottoms (the first bottom has
the most energy a climb back into the hand allows). A yo-yo whose F_min exceeds
``control.max_force`` cannot be kept going by this hand. This is an estimate, not a bound: a hand
that also pulls, or moves while the string is slack, can do more work per newton (at most
2 T_peak F / k_p), so F_min overstates what is forbidden, never understates it.

It prints, for each scenario of the campaign, F_min at the first and second bottom and the
stored outcome, then how many exceed ``control.max_force`` (the campaign's base config).
"""

from __future__ import annotations

import argparse
import json
import sys

import numpy as np

from yoyo.config import Config, load_config
from yoyo.files import write_json
from yoyo.observer.analytic.compiled import FastModel
from yoyo.observer.analytic.dynamics import Phase
from yoyo.tools.campaign.store import Store

__all__ = ["least_push"]

#: the fall level is the model's tension over this window before a bottom [s] (outside the transition)
FALL_WINDOW = (0.3, 0.1)
#: the pulse peak is the model's largest tension within this time of a bottom [s]
PEAK_WINDOW = 0.05


def least_push(cfg: Config, bottoms: int = 2) -> list[dict]:
    """F_min = k_p ΔE / ΔT [N] of the true yo-yo ``cfg.yoyo`` at its first ``bottoms`` bottoms
    (module doc), with ΔE [J], the pulse height ΔT [N] and θ̇ [rad/s] at each."""
    c = cfg.with_overrides({f"model.params.{k}": getattr(cfg.yoyo, k) for k in ("m", "r", "l_w", "J", "e")}
                           | {"model.theta_s": "held", "hand.mode": "fixed"})
    fast = FastModel(c.model_params, c.model, c.hand)
    x0 = fast.initial_state()
    x0[4] = c.run.throw_speed
    tr = fast.simulate(3.0 * (bottoms + 1), x0=x0)
    b = tr.bottoms
    J = c.yoyo.J
    out = []
    for k in range(min(bottoms, len(b) - 1)):
        tb = b[k]["t"]
        fall = ((tr.t > tb - FALL_WINDOW[0]) & (tr.t < tb - FALL_WINDOW[1])
                & (tr.phase != int(Phase.TRANSITION)))
        level = float(np.median(tr.tension[fall]))
        pulse = float(tr.tension[np.abs(tr.t - tb) < PEAK_WINDOW].max()) - level
        dE = 0.5 * J * (b[k]["theta_dot"] ** 2 - b[k + 1]["theta_dot"] ** 2)
        out.append({"F_min": cfg.hand.kp * dE / pulse, "dE": dE, "pulse": pulse,
                    "theta_dot": abs(b[k]["theta_dot"])})
    return out


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m yoyo.tools.least_push", description=__doc__.split("\n")[0])
    p.add_argument("directory", help="a campaign directory (its campaign.sqlite)")
    p.add_argument("--json", help="write the rows here")
    args = p.parse_args(argv)
    try:
        store = Store.open(args.directory)
    except FileNotFoundError:
        print(f"least_push: no campaign in {args.directory} (no campaign.sqlite there; "
              f"`yoyo campaign run NAME --out DIR` makes one)", file=sys.stderr)
        return 2
    with store:
        base = store.meta().get("base", {})
        rows = store.rows()
        plans = {r["id"]: store.scenario(r["id"]) for r in rows}
    cfg0 = load_config(None, [f"{k}={json.dumps(v)}" for k, v in base.items()])
    limit = cfg0.control.max_force
    print(f"{'idx':>4} {'F_min 1st':>9} {'2nd':>6} {'theta_dot':>9}  status")
    out = []
    for r in rows:
        plan = plans[r["id"]]
        cfg = cfg0.with_overrides(plan["overrides"])
        pushes = least_push(cfg)
        out.append({"idx": plan["idx"], "overrides": plan["overrides"], "status": r["status"],
                    "loss_class": r["loss_class"], "pushes": pushes})
        f = [q["F_min"] for q in pushes] + [float("nan")] * 2
        print(f"{plan['idx']:>4} {f[0]:9.2f} {f[1]:6.2f} {pushes[0]['theta_dot'] if pushes else 0:9.1f}  "
              f"{r['status']}{' (' + r['loss_class'] + ')' if r['loss_class'] else ''}")
    over = [o["idx"] for o in out if o["pushes"] and o["pushes"][0]["F_min"] > limit]
    print(f"\n{len(over)} of {len(out)} scenarios need more than control.max_force = {limit:g} N"
          + (f": {over}" if over else ""))
    if args.json:
        write_json(args.json, {"max_force": limit, "rows": out})
    return 0


if __name__ == "__main__":
    sys.exit(main())
