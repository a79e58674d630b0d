"""The per-scenario metrics of a campaign: one function of the closed-loop result dict.

:func:`scenario_metrics` is the only place a stored number is computed, so a scenario re-run by
``yoyo campaign replay`` gives the identical row. Every value is a Python ``int``, ``float``,
``str`` or ``None`` (SQLite and JSON types).
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["METRIC_COLUMNS", "N_SKIP_ERROR", "CALIBRATION_TOLERANCE", "OBSERVER_LOST_ERROR", "LOSS_CLASSES",
           "scenario_metrics", "calibration_error", "loss_class"]

#: Bottoms skipped before the θ̇ error statistics (the observer's transient), as in
#: :func:`yoyo.control.loop.summarize` ("after the 3rd event").
N_SKIP_ERROR = 3

#: A drop calibration is right when each of these parameters is within its relative tolerance of
#: the true yo-yo (the identification issue's: m 1%, r and J 3%); ``calibration_error`` is the
#: largest |believed / true - 1| / tolerance (> 1: wrong).
CALIBRATION_TOLERANCE = {"m": 0.01, "r": 0.03, "J": 0.03}
#: A lost run whose observer had |θ̇ error| above this at any of its last :data:`LAST_BOTTOMS`
#: matched bottoms lost the yo-yo in the observer (2.5x the 2% the single runs are held to);
#: below it, the observer knew the yo-yo and the controller lost it.
OBSERVER_LOST_ERROR = 0.05
LAST_BOTTOMS = 5
#: Why a run that is not ok ended, in the order the rules are tried (:func:`loss_class`).
LOSS_CLASSES = ("plant", "calibration refused", "calibration wrong", "observer lost", "controller")

#: (column, SQL type, description with unit) of every metric, in table order.
METRIC_COLUMNS: tuple[tuple[str, str, str], ...] = (
    ("status", "TEXT", "ok | lost | plant-error (closed loop), failed (the scenario raised)"),
    ("reason", "TEXT", "why the run ended early, or the one-line error of a failed scenario"),
    ("bounces", "INTEGER", "bottoms the robot detected and used"),
    ("t_loss", "REAL", "not ok: when the run stopped (the result's t_end; without one, the last "
                       "bottom the robot detected, 0 if none) [s]; null when ok"),
    ("climb_mean_after_10", "REAL", "mean climb of the apexes after the 10th bottom [m]"),
    ("climb_spread_after_10", "REAL", "max |climb / mean - 1| after the 10th bottom [-]"),
    ("theta_dot_error_max", "REAL", "max |relative θ̇ estimation error| at the bottoms after the 3rd [-]"),
    ("theta_dot_error_mean", "REAL", "mean |relative θ̇ error| after the 3rd bottom [-]"),
    ("theta_dot_error_rms", "REAL", "rms relative θ̇ error after the 3rd bottom [-]"),
    ("theta_dot_error_bias", "REAL", "mean relative θ̇ error along the true spin direction, "
                                     "(est - true) sign(true) / |true|, after the 3rd bottom "
                                     "(> 0: speed overestimated) [-]"),
    ("rejected_events", "INTEGER", "bottom events the observer's gate rejected"),
    ("self_induced_events", "INTEGER", "pulses the robot attributed to its own hand"),
    ("final_V", "REAL", "V at the last used bottom [J^2, or - with control.xi=deficit]"),
    ("calibration_status", "TEXT", "the drop self-calibration: accepted | refused | none (not made)"),
    ("calibration_error", "REAL", "max over m, r, J of |believed / true - 1| / tolerance (m 1%, r and J "
                                  "3%) of an accepted calibration (> 1: wrong) [-]"),
    ("loss_class", "TEXT", "not ok: " + " | ".join(LOSS_CLASSES) + "; null when ok"),
    ("true_e_final", "REAL", "the true spin friction at the end (drift.* moves it) [N s/rad]"),
    ("believed_e_final", "REAL", "the spin friction the robot believed at the end: the on-line "
                                 "re-identification's last value, else the calibration's (null "
                                 "without either) [N s/rad]"),
)


def _float(v) -> float | None:
    if v is None:
        return None
    v = float(v)
    return v if math.isfinite(v) else None


def scenario_metrics(result: dict) -> dict:
    """The campaign metrics of one closed-loop run.

    Parameters
    ----------
    result : dict
        What :func:`yoyo.control.loop.run_closed_loop` returns (``status``, ``reason``,
        ``bottoms``, ``rejected_events``, ``self_induced_events``, ``summary``).

    Returns
    -------
    dict
        One value per :data:`METRIC_COLUMNS` name (``wall_time`` is the caller's). The θ̇ errors
        are the bottoms' ``theta_dot_error`` ((estimate - true) / |true|) from the 4th bottom
        on, where the plant's own bottom was matched (None when there is none); the bias is
        their mean along the true direction of spin (which alternates from bottom to bottom).
    """
    s = result["summary"]
    bottoms = result["bottoms"]
    used = [b for b in bottoms[N_SKIP_ERROR:] if b.get("theta_dot_error") is not None]
    err = np.array([b["theta_dot_error"] for b in used], dtype=float)
    # θ̇ changes sign from bottom to bottom: the bias is taken along the true direction of
    # spin, (est - true) sign(true) / |true| (> 0: the observer overestimates the speed)
    along = err * np.array([math.copysign(1.0, b["theta_dot"]) for b in used], dtype=float)
    ok = result["status"] == "ok"
    return {
        "status": str(result["status"]),
        "reason": str(result.get("reason") or ""),
        "bounces": int(s["bounces"]),
        "t_loss": None if ok else float(result.get("t_end", bottoms[-1]["t"] if bottoms else 0.0)),
        "climb_mean_after_10": _float(s.get("climb_mean_after_10")),
        "climb_spread_after_10": _float(s.get("climb_spread_after_10")),
        "theta_dot_error_max": _float(np.max(np.abs(err))) if err.size else None,
        "theta_dot_error_mean": _float(np.mean(np.abs(err))) if err.size else None,
        "theta_dot_error_rms": _float(np.sqrt(np.mean(err * err))) if err.size else None,
        "theta_dot_error_bias": _float(np.mean(along)) if err.size else None,
        "rejected_events": int(result.get("rejected_events", 0)),
        "self_induced_events": int(result.get("self_induced_events", 0)),
        "final_V": _float(s.get("final_V")),
        "calibration_status": str((result.get("calibration") or {}).get("status", "none")),
        "calibration_error": _float(calibration_error(result)),
        "loss_class": None if ok else loss_class(result),
        **_friction(result),
    }


def _friction(result: dict) -> dict:
    """``true_e_final`` and ``believed_e_final`` (None where the result does not say)."""
    drift, truth = result.get("drift"), result.get("truth_yoyo") or {}
    true_e = drift["e"][-1] if drift else truth.get("e")
    online, cal = result.get("online"), (result.get("calibration") or {})
    if online:
        believed = online["e"][-1]
    elif cal.get("status") == "accepted":
        believed = cal["params"]["e"]["value"]
    else:
        believed = None
    return {"true_e_final": _float(true_e), "believed_e_final": _float(believed)}


def calibration_error(result: dict) -> float | None:
    """The accepted calibration's largest relative error against the run's true yo-yo, in units
    of :data:`CALIBRATION_TOLERANCE` (None without an accepted calibration or a recorded truth)."""
    cal, truth = result.get("calibration") or {}, result.get("truth_yoyo")
    if cal.get("status") != "accepted" or not truth:
        return None
    found = cal.get("params", {})
    errs = [abs(found[n]["value"] / truth[n] - 1.0) / tol for n, tol in CALIBRATION_TOLERANCE.items()
            if n in found and truth.get(n)]
    return max(errs) if errs else None


def loss_class(result: dict) -> str:
    """Why a run that is not ok ended: the first of :data:`LOSS_CLASSES` whose rule holds —
    the plant raised; the calibration was refused; it was accepted but wrong
    (:func:`calibration_error` > 1); the observer's |θ̇ error| exceeded
    :data:`OBSERVER_LOST_ERROR` at one of its last matched bottoms (or none was matched); else
    the controller (the observer knew the yo-yo and the trick was lost all the same)."""
    if result["status"] == "plant-error":
        return "plant"
    cal = result.get("calibration") or {}
    if cal.get("status") == "refused":
        return "calibration refused"
    err = calibration_error(result)
    if err is not None and err > 1.0:
        return "calibration wrong"
    last = [abs(b["theta_dot_error"]) for b in result["bottoms"] if b.get("theta_dot_error") is not None]
    if not last or max(last[-LAST_BOTTOMS:]) > OBSERVER_LOST_ERROR:
        return "observer lost"
    return "controller"
