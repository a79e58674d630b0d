"""A still picture of a recording, drawn with matplotlib from the ``.rrd`` read back by the SDK.

Not a viewer screenshot (no display here): the layout mimics the blueprint, the two yo-yos side
by side on top (the motion plane x-z, with the last second of the centre trace, at one time),
θ̇, the force sensor with the detected bottoms and V below.

    python -m yoyo.tools.viewer.rerun_figure runs/run-….rrd docs/rerun_run.png [--at 6.0]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from yoyo.tools.viewer.rerun_logger import TRACE_SECONDS
from yoyo.tools.viewer.rerun_reader import read_recording, scalar_series


def _pose_at(data, side, t):
    tm, trans = data[f"/{side}/yoyo"]["Transform3D:translation"]
    _, quat = data[f"/{side}/yoyo"]["Transform3D:quaternion"]
    _, strips = data[f"/{side}/string"]["LineStrips3D:strips"]
    i = int(np.clip(np.searchsorted(tm, t), 0, len(tm) - 1))
    centre = np.array([r[0] for r in trans])
    lo = np.searchsorted(tm, tm[i] - TRACE_SECONDS)
    return centre[i], np.array(quat[i][0]), np.array(strips[i][0]), centre[lo:i + 1, [0, 2]]


def draw(path, out, at=None) -> None:
    """Draw the recording at ``path`` into the image ``out``, the 3D panels at time ``at`` [s]
    (default: two thirds into the run)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    data = read_recording(path)
    t_all, _ = scalar_series(data, "/plots/theta/real")
    at = float(t_all[len(t_all) * 2 // 3]) if at is None else at
    fig = plt.figure(figsize=(12, 7.5))
    gs = fig.add_gridspec(3, 3, height_ratios=[1.6, 1, 1])
    for j, (side, col) in enumerate((("real", "#cc1a1a"), ("virtual", "#286ee6"))):
        _draw_side(fig.add_subplot(gs[0, j]), data, side, col, at)
    _draw_events(fig.add_subplot(gs[0, 2]), data, at)
    for k, panel in enumerate(PANELS):
        ax = fig.add_subplot(gs[1 + k // 3, k % 3])
        _draw_series(ax, data, *panel, at)
        if k >= 3:
            ax.set_xlabel("sim_time [s]")
    fig.suptitle(f"{Path(path).name}: read back with rerun.chunk.RrdReader "
                 "(matplotlib re-drawing, not the viewer)", fontsize=9)
    fig.tight_layout()
    fig.savefig(out, dpi=110)


def _draw_side(ax, data, side: str, col: str, at: float) -> None:
    """One yo-yo in the motion plane at time ``at``: centre trace, string, disc with its spin mark."""
    import matplotlib.pyplot as plt
    from matplotlib.patches import Circle

    c, q, strip, trace = _pose_at(data, side, at)
    x, y, z, w = q
    a = np.arctan2(-2 * (x * z - w * y), 1 - 2 * (y * y + z * z))      # spin angle about +y
    ax.plot(trace[:, 0], trace[:, 1], color=col, lw=1, alpha=0.6, label="centre, last 1.5 s")
    ax.plot(strip[:, 0], strip[:, 2], color="0.3", lw=1.2, label="string")
    ax.add_patch(Circle((c[0], c[2]), 0.028, color=col, alpha=0.8))
    ax.plot([c[0], c[0] + 0.026 * np.cos(a)], [c[2], c[2] - 0.026 * np.sin(a)], color="w", lw=2)
    ax.add_patch(plt.Rectangle((strip[0, 0] - 0.03, strip[0, 2] + 0.032), 0.06, 0.008,
                               color="#e6be96"))
    ax.set_aspect("equal")
    ax.set_xlim(-0.08, 0.08)
    ax.set_ylim(-0.14, 0.05)
    ax.set_title(f"{side}/ at t = {at:.2f} s")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("z (up) [m]")
    ax.legend(loc="lower left", fontsize=7)


def _draw_events(ax, data, at: float) -> None:
    """The last six event texts up to time ``at``."""
    texts = data["/events"]["TextLog:text"]
    lines = [s[0] for tt, s in zip(texts[0], texts[1]) if tt <= at][-6:]
    ax.axis("off")
    ax.set_title("events")
    ax.text(0, 1, "\n\n".join(_wrap(s) for s in lines), va="top", fontsize=6, family="monospace")


#: (plot entity, series drawn, y label) of the time-series panels, in display order.
PANELS = (("theta_dot", ["real", "virtual", "events"], "θ̇ [rad/s]"),
          ("force", ["measured", "true", "events"], "force [N]"),
          ("V", ["real", "virtual", "events"], "V [J²]"),
          ("height", ["real_y", "virtual_y", "real_hand"], "y, y_t [m]"),
          ("error", ["theta", "theta_dot"], "virtual − real"),
          ("control", ["u"], "u [N]"))
#: Line colours of the series (matplotlib's cycle for the others).
SERIES_COLORS = {"real": "#cc1a1a", "virtual": "#286ee6", "real_y": "#cc1a1a", "virtual_y": "#286ee6",
                 "measured": "#cc1a1a", "true": "0.5"}


def _draw_series(ax, data, quantity: str, names: list[str], label: str, at: float) -> None:
    """The series ``names`` of ``plots/<quantity>`` (events as markers), a cursor at ``at``."""
    for n in names:
        p = f"/plots/{quantity}/{n}"
        if p not in data:
            continue
        t, v = scalar_series(data, p)
        if n == "events":
            ax.plot(t, v, "D", color="#fab400", ms=4, label=n)
        else:
            ax.plot(t, v, lw=0.8, label=n, color=SERIES_COLORS.get(n))
    ax.axvline(at, color="k", lw=0.6, ls=":")
    ax.set_ylabel(label)
    ax.legend(fontsize=6, loc="upper right")


def _wrap(s: str, width: int = 58) -> str:
    import textwrap

    return "\n".join(textwrap.wrap(s, width))


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("rrd")
    ap.add_argument("png")
    ap.add_argument("--at", type=float, default=None, help="time of the 3D panels [s]")
    a = ap.parse_args(argv)
    draw(a.rrd, a.png, a.at)


if __name__ == "__main__":
    main()
