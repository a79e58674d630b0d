"""The closed loop as a library: ClosedLoop with hooks, the plants' shared interface, stop rules.

Physics checked elsewhere; here: the loop's joints. The analytic plant runs without MuJoCo, the
control period must be a multiple of the plant step, both plants satisfy the Plant protocol and
record events in one format, and the observer re-synchronises after missed bottoms injected by a
fault hook driven through ``ClosedLoop`` directly.
"""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from yoyo.config import ConfigError, load_config
from yoyo.control.faults import MissedBottoms, SpuriousPulses
from yoyo.control.hooks import Hook, StopRun
from yoyo.control.loop import ClosedLoop, control_substeps
from yoyo.observer.analytic.dynamics import Phase
from yoyo.twin.base import Plant, Reading


def test_analytic_closed_loop_does_not_import_mujoco():
    code = ("import sys\n"
            "from yoyo.config import load_config\n"
            "from yoyo.control.loop import run_closed_loop\n"
            "r = run_closed_loop(load_config(), 1.5, plant='analytic')\n"
            "assert r['bottoms'], 'no bottom in 1.5 s'\n"
            "print('mujoco' in sys.modules)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def test_control_period_must_be_a_multiple_of_the_timestep():
    assert control_substeps(1e-3, 2.5e-4) == 4
    with pytest.raises(ConfigError, match="integer multiple of plant.timestep"):
        control_substeps(1e-3, 3e-4)
    with pytest.raises(ConfigError, match="run.control_rate"):          # caught at load time
        load_config(overrides=["plant.timestep=0.0003"])


@pytest.mark.parametrize("name", ["analytic", "mujoco"])
def test_both_plants_satisfy_the_protocol_and_share_the_event_format(name):
    cfg = load_config()
    loop = ClosedLoop.from_config(cfg, name)
    plant = loop.plant
    assert isinstance(plant, Plant)
    loop.run(2.2)
    ev = plant.events
    assert ev.bottoms and ev.apexes and ev.switches
    assert set(ev.bottoms[0]) == {"t", "theta_dot", "tension", "peak_tension"}
    assert set(ev.apexes[0]) == {"t", "y", "climb", "theta", "side"}
    assert {s["from"] for s in ev.switches} <= {"right", "transition", "left"}
    assert isinstance(plant.phase(), Phase)
    r = plant.read()
    assert isinstance(r, Reading) and r.t == plant.time
    top, end = plant.string_points()
    # the string runs from the hand down to where it leaves the axle: its length is at most l
    # (plus the elastic stretch of the full plant, < 1 mm)
    assert 0.0 < np.linalg.norm(end - top) < cfg.yoyo.l + 1e-3
    assert abs(np.linalg.norm(plant.disc_quat()) - 1.0) < 1e-9


class _Count(Hook):
    def __init__(self):
        self.ticks, self.events, self.started, self.finished = 0, 0, 0, None

    def start(self, loop):
        self.started += 1

    def event(self, loop, record):
        self.events += 1

    def after_step(self, loop):
        self.ticks += 1
        if loop.plant.time >= 1.2 - 1e-9:          # float sums of 0.25 ms steps
            raise StopRun("stopped", "by the hook")

    def finish(self, loop, result):
        self.finished = result.status


def test_hooks_see_every_tick_and_can_stop_the_run():
    h = _Count()
    res = ClosedLoop.from_config(load_config(), "analytic").run(5.0, hooks=[h])
    assert (res.status, res.reason) == ("stopped", "by the hook")
    assert h.started == 1 and h.finished == "stopped"
    assert h.ticks == 1200                                   # 1.2 s at 1 kHz
    assert h.events == len(res.records) >= 1


def test_observer_recovers_after_three_missed_bottoms():
    """The 7th-9th bottoms never reach the sensor (a fault hook on what the robot reads): the next
    real pulse comes ~4 half cycles after the last accepted one. The model ran through the missed
    bottoms by itself and (calibrated) still has its bottom within the gate, so the observer
    counts the gap, takes the measured angle and corrects the model's speed from the drift and
    the timing (a corrected event, not a resync), and its errors are back within the nominal few
    percent."""
    cfg = load_config()
    loop = ClosedLoop.from_config(cfg, "mujoco")
    miss = MissedBottoms(cfg, pattern=lambda k: k in (6, 7, 8))
    res = loop.run(16.0, hooks=[miss]).to_json()
    assert res["status"] == "ok", res["reason"]
    assert len(miss.missed) == 3
    b = res["bottoms"]
    gap = [i for i in range(1, len(b)) if b[i]["t"] - b[i - 1]["t"] > 2.5]
    assert len(gap) == 1, "expected one gap of three missed bottoms"
    after = b[gap[0]:]
    assert after[0]["status"] == "corrected"
    # within the 5 % of a resync from the pulse peak (closed form m(g + r θ̇²), good to ~5 % on
    # the full plant): the correction is no worse than the fallback
    assert abs(after[0]["theta_dot_error"]) < 0.05
    # the sign is right (the 3 missed bottoms did not flip it) and the errors stay at the
    # nominal level of the full plant (max ~1.8 % in 120 s runs uncalibrated) within a few bottoms
    errs = np.abs([x["theta_dot_error"] for x in after[3:] if x.get("theta_dot_error") is not None])
    assert errs.size >= 5 and errs.max() < 0.035
    assert all(x["status"] == "corrected" for x in after[1:])


@pytest.mark.slow
def test_blind_trick_survives_30_percent_missed_bottoms():
    """Issue 11's acceptance for missed bottoms, as `yoyo run --duration 120 --set
    faults.missed_bottoms=0.3` runs it (default config, seed 0, full plant): status ok and
    |θ̇ error| < 3% at every bottom after the 10th, the issue's threshold for faults. One run
    ~60 s. Met again since control.startup=fit is the default (max 2.10%; with integrate 5.96%,
    one bottom after two missed in a row); seeds 1-7 give 1.15-1.92% (docs/robustness.md)."""
    cfg = load_config(overrides=["faults.missed_bottoms=0.3"])
    res = ClosedLoop.from_config(cfg, "mujoco").run(120.0).to_json()
    assert res["status"] == "ok", res["reason"]
    b = res["bottoms"]
    assert res["true_bottoms"] - len(b) > 0.2 * res["true_bottoms"]      # ~30% were missed
    errs = np.abs([x["theta_dot_error"] for x in b[10:] if x.get("theta_dot_error") is not None])
    assert errs.size >= 60 and errs.max() < 0.03


def test_spurious_pulses_mid_cycle_are_rejected_not_resynced():
    """Spurious pulses (faults.spurious_size, faults.spurious_width: 0.3 N, 30 ms) halfway between two bottoms
    of a tracking observer are rejected; the observer keeps correcting every real bottom, within
    the nominal error of the full plant (max ~1-2 % after the 3rd bottom in 120 s runs)."""
    cfg = load_config()
    loop = ClosedLoop.from_config(cfg, "mujoco")
    probe = loop.run(6.0).to_json()["bottoms"]        # the same run (deterministic), to place them
    mids = [0.5 * (probe[k]["t"] + probe[k + 1]["t"]) for k in (3, 5)]
    res = ClosedLoop.from_config(cfg, "mujoco").run(12.0, hooks=[SpuriousPulses(cfg, times=mids)])
    rejected = [r for r in res.records if r["status"] == "rejected"]
    assert len(rejected) == 2
    assert all(min(abs(r["t_event"] - m) for m in mids) < 0.05 for r in rejected)
    out = res.to_json()
    assert out["status"] == "ok"
    b = out["bottoms"]
    assert all(x["status"] == "corrected" for x in b[1:])
    errs = np.abs([x["theta_dot_error"] for x in b[3:]])
    assert errs.size >= 10 and errs.max() < 0.02


def test_stop_rules_dead_yoyo_and_blind_robot():
    """Open loop (no pull) the analytic yo-yo with strong spin friction dies at the bottom: no
    true bottom completes any more and the run ends as lost by run.max_silence; a robot whose
    sensor shows nothing (every bottom missed) ends by run.max_blind while the yo-yo lives."""
    dead = ClosedLoop.from_config(load_config(overrides=[
        "run.control=false", "yoyo.e=0.01", "model.params.e=0.01", "run.max_silence=1.5"]),
        "analytic").run(20.0)
    assert dead.status == "lost" and "died" in dead.reason
    blind = ClosedLoop.from_config(load_config(overrides=[
        "faults.missed_bottoms=1.0", "run.max_blind=2.5"]), "analytic").run(20.0)
    assert blind.status == "lost" and "run.max_blind" in blind.reason
    assert len(blind.truth_bottoms) >= 2                  # the yo-yo itself was still going


def test_self_calibration_replaces_what_the_model_believes():
    """observer.calibration=drop on the analytic plant: the drop is the fit model's own
    dynamics (θ_s held, hand locked), so the identified parameters must come back to the true
    yoyo.* within 4 reported standard deviations, whatever model.params said (J +20%, r -10%)."""
    from yoyo.control.drop_test import self_calibrate

    cfg = load_config(overrides=["model.params.J=7.2e-5", "model.params.r=0.009",
                                 "observer.calibration=drop"])
    calibrated, info = self_calibrate(cfg, "analytic")
    assert set(info["params"]) >= {"m", "r", "l_w", "J", "e"}
    for name, p in info["params"].items():
        truth = getattr(cfg.yoyo, name)
        assert abs(p["value"] - truth) < 4 * p["std"] + 1e-12 * truth, (name, p, truth)
        assert getattr(calibrated.model_params, name) == p["value"]
    loop = ClosedLoop.from_config(cfg, "analytic")
    assert loop.calibration is not None
    assert loop.robot.observer.params.J == pytest.approx(cfg.yoyo.J, rel=0.01)
