"""``yoyo verify-model``: the paper's Fig. 7 with the MuJoCo plant standing in for the real yo-yo.

Runs the plant with the hand fixed, the thick-string analytic model (this paper) and the past
thin-string model (R = r, L = r θ) from the same fully wound rest state, prints the RMS error of
each model's yo-yo height y(t) against the plant, and writes the three curves as CSV and PNG.
"""

from __future__ import annotations

import io
import math
from pathlib import Path

import numpy as np

from yoyo.config import Config
from yoyo.files import check_output_path, write_atomic
from yoyo.tools.cli.args import positive_float

#: longest --duration [s] (three runs recorded at 1 kHz in memory)
MAX_DURATION = 3600.0

HELP = "model verification (paper Fig. 7): plant y(t) against the thick and the past models"


def add_arguments(p) -> None:
    p.add_argument("--duration", type=positive_float("--duration", hi=MAX_DURATION), default=6.0, metavar="S",
                   help="simulated time [s] (default 6)")
    p.add_argument("--out", metavar="PREFIX", default="verify_model",
                   help="write PREFIX.csv and PREFIX.png (default verify_model)")


def verify(cfg: Config, duration: float) -> dict:
    """The three y(t) curves on the plant's 1 ms grid and their RMS errors [m]."""
    from yoyo.tools.cli.cmd_simulate import analytic_trajectory
    from yoyo.twin.open_loop import run_plant

    _, rec = run_plant(cfg, duration)
    s = rec["samples"]
    t = s["t"]
    y_plant = s["y"] - cfg.hand.y0
    curves = {"t": t, "y_plant": y_plant}
    rms = {}
    for name, variant in (("thick", "thick"), ("past", "past")):
        mcfg = cfg.with_overrides({"model.variant": variant})
        _, tr = analytic_trajectory(mcfg, duration)
        y_model = np.interp(t, tr.t, tr.centre[:, 1] - cfg.hand.y0)
        # a model run that stops early (rewound/dead) is compared where it exists
        valid = t <= tr.t[-1] + 1e-12
        curves[f"y_{name}"] = np.where(valid, y_model, np.nan)
        rms[name] = float(math.sqrt(np.mean((y_model[valid] - y_plant[valid]) ** 2)))
    return {"curves": curves, "rms": rms, "plant_status": rec["status"]}


def write_png(path: str, curves: dict, rms: dict, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(9, 4.5), dpi=110)
    t = curves["t"]
    ax.plot(t, curves["y_plant"] * 1e3, "k-", lw=2.0, label="y: MuJoCo plant")
    ax.plot(t, curves["y_thick"] * 1e3, "C0--", lw=1.4,
            label=f"sim_y: thick model (RMS {rms['thick'] * 1e3:.2f} mm)")
    ax.plot(t, curves["y_past"] * 1e3, "C3:", lw=1.4,
            label=f"past_sim_y: past model (RMS {rms['past'] * 1e3:.2f} mm)")
    ax.axhline(0.0, color="0.5", lw=0.8, label="y_t: fingertip")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("height of the yo-yo centre [mm]")
    ax.set_title(title)
    ax.legend(loc="lower right", fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    plt.close(fig)
    write_atomic(path, buf.getvalue())         # whole or not at all, like the CSV


def run(args, cfg: Config) -> dict:
    prefix = Path(args.out)
    for suffix in (".csv", ".png"):
        check_output_path(f"{prefix}{suffix}", "--out")
    res = verify(cfg, args.duration)
    c = res["curves"]
    cols = ("t", "y_plant", "y_thick", "y_past")
    lines = [",".join(cols)] + [",".join(f"{v:.9g}" for v in row)
                               for row in np.column_stack([c[k] for k in cols])]
    csv_path = write_atomic(f"{prefix}.csv", "\n".join(lines) + "\n")
    png_path = f"{prefix}.png"
    write_png(png_path, c, res["rms"], f"Model verification (Fig. 7), plant preset {cfg.plant.preset}")
    print(f"RMS error of y(t) against the plant over {args.duration:g} s:")
    print(f"  thick model {res['rms']['thick'] * 1e3:8.3f} mm")
    print(f"  past model  {res['rms']['past'] * 1e3:8.3f} mm")
    print(f"wrote {csv_path} and {png_path}")
    return {"rms": res["rms"], "plant_status": res["plant_status"], "csv": str(csv_path),
            "png": png_path, "duration": args.duration, "preset": cfg.plant.preset}
