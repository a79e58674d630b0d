"""The robot's drop self-calibration over many yo-yos it was never told about.

``python -m yoyo.tools.identify_sweep N [--seed S] [--workers W] [--json PATH] [key=value ...]``

Draws N true yo-yos from the ``new-yoyo`` campaign's domain (the yo-yos people play; a Latin
hypercube seeded by ``S``), and for each runs exactly what the robot does before it plays
(:func:`yoyo.control.drop_test.self_calibrate`): the MuJoCo drop with the hand locked, the fit
of its own force log, the guard. The robot believes TABLE II beforehand
(``yoyo/configs/believe-table2.yaml``); ``key=value`` overrides apply to every draw (e.g.
``sensor.delay=0.002``). It prints one row per yo-yo (truth, what was identified and its
error, the force residual, accepted or refused and why) and writes them as JSON.

The identification is right when m is within 1% and r and J within 3% of the truth; a drop
the model cannot explain must be refused instead.
"""

from __future__ import annotations

import argparse
import math
import sys
from concurrent.futures import ProcessPoolExecutor
from importlib import resources

import numpy as np
from scipy.stats import qmc

from yoyo.config import ConfigError, load_config
from yoyo.control.drop_test import self_calibrate
from yoyo.files import write_json
from yoyo.tools.campaign.metrics import CALIBRATION_TOLERANCE
from yoyo.tools.campaign.spec import load_spec


def domain() -> dict[str, tuple[float, float, bool]]:
    """{dotted key: (low, high, log-uniform)}: the true yo-yos of the ``new-yoyo`` campaign spec
    (one place for the domain)."""
    spec = load_spec("new-yoyo")
    return {f.key: (f.args[0], f.args[1], f.kind == "loguniform") for f in spec.sampled}

#: what "identified right" means: relative error bounds [-] on m, r and J (the campaigns' own)
TOLERANCE = CALIBRATION_TOLERANCE


def draw(n: int, seed: int) -> list[dict]:
    """``n`` true yo-yos from :func:`domain` ({dotted key: value}), Latin hypercube."""
    dom = domain()
    u = qmc.LatinHypercube(d=len(dom), rng=np.random.default_rng(seed)).random(n)
    out = []
    for row in u:
        yoyo = {}
        for (key, (lo, hi, log)), x in zip(dom.items(), row):
            yoyo[key] = float(math.exp(math.log(lo) + x * math.log(hi / lo)) if log else lo + x * (hi - lo))
        out.append(yoyo)
    return out


def belief_config() -> str:
    """Path of the shipped config that pins the robot's belief to TABLE II."""
    return str(resources.files("yoyo.configs") / "believe-table2.yaml")


def calibrate_one(truth: dict, extra: list[str]) -> dict:
    """One yo-yo: the robot's drop calibration on it; a row of the sweep."""
    cfg = load_config([belief_config()], [f"{k}={v!r}" for k, v in truth.items()] + list(extra))
    row = {"truth": {k.split(".")[1]: v for k, v in truth.items()}}
    try:
        _, info = self_calibrate(cfg)
    except (ConfigError, ValueError, ArithmeticError) as exc:   # recorded, not raised: a finding
        row.update(status="error", reason=" ".join(f"{type(exc).__name__}: {exc}".split()))
        return row
    if "variant" not in info:                                   # no structure could be fitted
        row.update(status=info["status"], reason=info["reason"])
        return row
    row.update(status=info["status"], reason=info["reason"],
               variant=info["variant"], residual_rms=info["residual_rms"]["force"],
               model_error=info["model_error"], pulse_height=info["pulse_height"],
               params={k: v["value"] for k, v in info["params"].items()})
    row["error"] = {k: row["params"][k] / row["truth"][k] - 1.0 for k in TOLERANCE if k in row["params"]}
    row["within"] = all(abs(row["error"].get(k, math.inf)) <= tol for k, tol in TOLERANCE.items())
    return row


def format_row(i: int, row: dict) -> str:
    """One markdown table row."""
    t = row["truth"]
    head = (f"| {i} | {t['m'] * 1e3:.1f} | {t['r'] * 1e3:.2f} | {t['J'] * 1e5:.2f} | "
            f"{t['l'] * 1e3:.0f} | {t['l_w'] * 1e3:.2f} | {t['e'] * 1e4:.1f} |")
    if "variant" not in row:
        return head + f" — | — | — | — | — | {row['status']}: {row['reason']} |"
    e = row["error"]
    errs = " | ".join(f"{100 * e[k]:+.2f}" if k in e else "—" for k in ("m", "r", "J"))
    verdict = ("within" if row["within"] else "OUTSIDE") + f", {row['status']}"
    if row["reason"]:
        verdict += f" ({row['reason']})"
    ratio = row["model_error"] / row["pulse_height"]
    return head + (f" {errs} | {1e3 * row['residual_rms']:.1f} | {100 * ratio:.1f} | "
                   f"{row['variant']}, {verdict} |")


HEADER = ("| # | m [g] | r [mm] | J [1e-5 kg m²] | l [mm] | l_w [mm] | e [1e-4 N s/rad] | "
          "m err % | r err % | J err % | residual [mN] | model error / pulse % | outcome |\n"
          "|---|---|---|---|---|---|---|---|---|---|---|---|---|")


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m yoyo.tools.identify_sweep",
                                description=__doc__.split("\n")[0])
    p.add_argument("n", type=int, help="number of yo-yos drawn")
    p.add_argument("--seed", type=int, default=0, help="seed of the draw")
    p.add_argument("--workers", type=int, default=1, help="processes")
    p.add_argument("--json", help="write the rows here")
    p.add_argument("overrides", nargs="*", metavar="key=value", help="config overrides for every draw")
    args = p.parse_args(argv)
    truths = draw(args.n, args.seed)
    with ProcessPoolExecutor(max_workers=max(1, args.workers)) as pool:
        rows = list(pool.map(calibrate_one, truths, [args.overrides] * len(truths)))
    print(HEADER)
    for i, row in enumerate(rows):
        print(format_row(i, row))
    ok = [r for r in rows if r["status"] == "accepted"]
    print(f"\n{len(rows)} yo-yos: {len(ok)} accepted, {sum(r['within'] for r in ok)} of them within "
          f"tolerance (m 1%, r and J 3%); {sum(r['status'] == 'refused' for r in rows)} refused, "
          f"{sum(r['status'] == 'error' for r in rows)} errors")
    if args.json:
        write_json(args.json, {"seed": args.seed, "overrides": args.overrides, "rows": rows})
    return 0


if __name__ == "__main__":
    sys.exit(main())
