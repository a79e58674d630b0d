"""The figure of docs/robustness.md ("A twin that stays in sync"): the spin friction doubling
over 300 s, what the robot believes with and without on-line re-identification, and its θ̇ error.

    yoyo run --duration 300 --no-rerun --set drift.friction_rate=0.2 --set observer.online=window \
        --json on.json
    yoyo run --duration 300 --no-rerun --set drift.friction_rate=0.2 --json off.json
    python -m yoyo.tools.drift_runs --scenario "friction ramp x2 / 300 s" --mode window --json rows.json
    python docs/drift_figure.py on.json off.json rows.json docs/drift_tracking.png

``rows.json`` gives the effective e (the drop fits on the plant at 4 true e of the ramp).
"""

from __future__ import annotations

import json
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def main(on_path: str, off_path: str, rows_path: str, out: str) -> None:
    on, off = (json.load(open(p)) for p in (on_path, off_path))
    row = next(r for r in json.load(open(rows_path)) if r["online"] == "window"
               and r["scenario"].startswith("friction ramp"))
    grid, eff = row["effective_e_grid"][:2]
    d, o = on["drift"], on["online"]
    fig, (ax, bx) = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    t = np.array(d["t"])
    ax.plot(t, d["e"], color="0.4", label="true yoyo.e (drift)")
    ax.plot(t, np.interp(d["e"], grid, eff), color="k", lw=2,
            label="effective e (drop fit on the plant then)")
    ax.step(o["t"], o["e"], where="post", color="tab:blue", label="believed, observer.online=window")
    ax.fill_between(o["t"], o["e_lo"], o["e_hi"], step="post", color="tab:blue", alpha=0.25,
                    label="its 95% interval")
    e_off = off["calibration"]["params"]["e"]["value"]
    ax.axhline(e_off, color="tab:red", ls="--", label="believed, off (the drop's)")
    ax.set_ylabel("spin friction e [N s/rad]")
    ax.legend(fontsize=8, loc="upper left")
    for res, col, name in ((on, "tab:blue", "window"), (off, "tab:red", "off")):
        b = [x for x in res["bottoms"][10:] if x.get("theta_dot_error") is not None]
        bx.plot([x["t"] for x in b], [100 * abs(x["theta_dot_error"]) for x in b], ".", ms=3,
                color=col, label=name)
    bx.axhline(2.0, color="0.5", ls=":", label="2% criterion")
    bx.set_ylabel("|θ̇ error| at bottoms [%]")
    bx.set_xlabel("t [s]")
    bx.legend(fontsize=8, loc="upper left")
    fig.suptitle("drift.friction_rate=0.2: e doubles over 300 s (full MuJoCo plant, seed 0)")
    fig.tight_layout()
    fig.savefig(out, dpi=110)


if __name__ == "__main__":
    main(*sys.argv[1:5])
