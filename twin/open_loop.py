"""``yoyo simulate --plant mujoco``: open-loop run of the MuJoCo plant, hand clamped (DESIGN §5).

Same JSON contract as the analytic plant (bottoms: mid-transition time from the plant's own
phase, peak tension, θ̇; apexes: time, climb), plus the effects the analytic model lacks:
twist angle, wobble (tilt), slack intervals of the elastic string, contact count.
"""

from __future__ import annotations

import math
from dataclasses import asdict

import numpy as np

from yoyo.config import Config
from yoyo.twin.base import PlantError
from yoyo.twin.mujoco_plant import MujocoPlant

__all__ = ["simulate_plant", "run_plant"]

#: recording interval [s] (the plant steps at plant.timestep inside)
RECORD_DT = 1e-3

CSV_COLUMNS = ("t", "theta", "theta_dot", "phase", "L", "tension", "x", "y", "z", "swing",
               "twist", "tilt", "stretch", "ncon", "energy")


def run_plant(cfg: Config, duration: float, hand_mode: str = "fixed", tension_only: bool = False
              ) -> tuple[MujocoPlant, dict]:
    """Run the plant open loop; return it and the recorded samples (numpy arrays, SI).

    ``tension_only``: record only ``t`` and ``tension`` (the drop self-calibration's log: the same
    run, ~20 µs less per recorded millisecond)."""
    plant = MujocoPlant(cfg, hand_mode)
    n_sub = max(1, int(round(RECORD_DT / plant.timestep)))
    n_rec = int(math.ceil(duration / (n_sub * plant.timestep) - 1e-9))
    columns = ("t", "tension") if tension_only else CSV_COLUMNS
    rows = np.empty((n_rec + 1, len(columns)))
    status, reason = "ok", ""

    def record(i):
        if tension_only:
            rows[i] = (plant.time, plant.tension())
            return
        c = plant.centre()
        rows[i] = (plant.time, plant.theta(), plant.theta_dot(), plant.phase(), plant.unwound_length(),
                   plant.tension(), c[0], c[2], c[1], plant.swing_angle(), plant.twist_angle(),
                   plant.tilt_angle(), plant.stretch(), plant.contact_count(), plant.energy())

    record(0)
    i = 0
    th_end = plant.spool.theta_end
    # with hand contact the discs hit the pad before the string is wound past 0: only a yo-yo
    # that went well through (contact off) counts as rewound
    margin = 0.5 if plant.enabled.contact else 0.0
    try:
        for i in range(1, n_rec + 1):
            plant.step(n_sub)
            record(i)
            th = plant.theta()
            if (th <= -margin and plant.theta_dot() <= 0.0) or (th >= th_end + margin
                                                                 and plant.theta_dot() >= 0.0):
                status, reason = "rewound", "the string wound up fully: the yo-yo reached the hand"
                break
    except PlantError as exc:
        status, reason = "warning", str(exc)
        i -= 1
    rows = rows[: i + 1]
    return plant, {"status": status, "reason": reason,
                   "samples": {k: rows[:, j] for j, k in enumerate(columns)}}


def _intervals(t: np.ndarray, mask: np.ndarray) -> list[list[float]]:
    out = []
    start = None
    for ti, on in zip(t, mask):
        if on and start is None:
            start = ti
        elif not on and start is not None:
            out.append([float(start), float(ti)])
            start = None
    if start is not None:
        out.append([float(start), float(t[-1])])
    return out


def effects_summary(plant: MujocoPlant, s: dict) -> dict:
    """The effects the analytic model lacks, from the recorded samples."""
    t = s["t"]
    slack = s["stretch"] < 0.0 if plant.enabled.elastic else np.zeros_like(t, dtype=bool)
    ten = s["tension"]
    return {
        "enabled": asdict(plant.enabled),
        "twist_angle_max": float(np.max(np.abs(s["twist"]))) if t.size else 0.0,
        "tilt_angle_max": float(np.max(np.abs(s["tilt"]))) if t.size else 0.0,
        "swing_angle_max": float(np.max(np.abs(s["swing"]))) if t.size else 0.0,
        "out_of_plane_max": float(np.max(np.abs(s["z"]))) if t.size else 0.0,
        "stretch_max": float(np.max(s["stretch"])) if t.size else 0.0,
        "slack_intervals": _intervals(t, slack),
        "slack_time": float(np.sum(slack) * RECORD_DT),
        "contact_samples": int(np.sum(s["ncon"] > 0)),
        "contact_max": int(np.max(s["ncon"])) if t.size else 0,
        "min_tension_taut": float(np.min(ten[~slack])) if np.any(~slack) else None,
    }


def simulate_plant(cfg: Config, duration: float, csv_path=None, samples_out: dict | None = None) -> dict:
    """Open-loop run of the MuJoCo plant (hand clamped at hand.y0) in the DESIGN §5 JSON contract.

    ``samples_out``, if given, receives the recorded samples (:data:`CSV_COLUMNS`, SI; ``y`` is
    the centre's height, ``z`` out of the plane)."""
    plant, rec = run_plant(cfg, duration)
    plant.events.finish()
    s = rec["samples"]
    if samples_out is not None:
        samples_out.update(s)
    result = {
        "plant": "mujoco",
        "duration": duration,
        "status": rec["status"],
        "reason": rec["reason"],
        "bottoms": [{"t": b["t"], "peak_tension": b["peak_tension"], "tension": b["tension"],
                     "theta_dot": b["theta_dot"]} for b in plant.events.bottoms],
        "apexes": [{"t": a["t"], "climb": a["climb"], "y": a["y"], "side": a["side"]}
                   for a in plant.events.apexes],
        "switches": plant.events.switches,
        "effects": effects_summary(plant, s),
        "energy": {"initial": float(s["energy"][0]), "final": float(s["energy"][-1])},
        "config": {"plant": asdict(cfg.plant), "yoyo": asdict(cfg.yoyo)},
    }
    if csv_path:
        from yoyo.files import write_atomic

        cols = np.column_stack([s[k] for k in CSV_COLUMNS])
        lines = [",".join(CSV_COLUMNS)] + [",".join(f"{v:.10g}" for v in row) for row in cols]
        write_atomic(csv_path, "\n".join(lines) + "\n")
    return result
