"""The robot's self-calibration (``observer.calibration = drop``, control/drop_test.py).

Independent truth: on the analytic plant the drop is simulated by the observer's own model with
the config's yo-yo (TABLE II), so the fit must find TABLE II within its reported intervals,
whatever the observer's model believed beforehand; on the MuJoCo plant (an exact thick-string
spool) the thick model must leave the smaller residual.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from yoyo.config import load_config
from yoyo.control.drop_test import MODEL_VARIANTS, self_calibrate


def test_the_drop_finds_table_ii_whatever_the_model_believed():
    truth = load_config().yoyo
    for belief in ([], ["model.params.r=0.011", "model.params.J=4.8e-5", "model.params.e=0.000845"]):
        cfg, info = self_calibrate(load_config(overrides=belief), plant="analytic")
        assert set(info["params"]) == {"m", "r", "l_w", "J", "e"}, belief
        for name, p in info["params"].items():
            # 4 std: a 99.99% band for one parameter, ~99.9% for all five (Gaussian errors)
            assert abs(p["value"] - getattr(truth, name)) <= 4.0 * p["std"], (belief, name, p)
            assert getattr(cfg.model_params, name) == p["value"]
        assert cfg.model.variant == info["variant"] == "thick"


def test_a_wrong_model_structure_is_replaced_by_the_one_the_drop_prefers():
    """The MuJoCo plant winds a thick string (its spool is exact, DESIGN §2); a robot that believes
    the thin-string ('past') model fits the drop worse than twice the sensor noise, so it fits
    both structures and plays with the one that leaves the smaller residual, the thick one —
    unless told to keep its configured structure. (The analytic plant cannot show this: it is
    the observer's model itself, structure included.)"""
    cfg, info = self_calibrate(load_config(overrides=["model.variant=past"]))
    rms = info["residual_rms_by_variant"]
    assert set(rms) == set(MODEL_VARIANTS)
    assert rms["past"] > 2.0 * cfg.sensor.noise
    assert rms["thick"] < rms["past"]
    assert info["variant"] == cfg.model.variant == "thick"
    kept, info = self_calibrate(load_config(overrides=["model.variant=past",
                                                       "observer.calibration_model=config"]))
    assert kept.model.variant == info["variant"] == "past"
    assert set(info["residual_rms_by_variant"]) == {"past"}


def test_the_covariance_jacobian_does_not_step_below_a_lower_bound():
    """A fit that ends on a lower bound (l_w or e at 0: seen in the sensor-faults campaign, where
    the thick model's r_s = hypot(r, sqrt(l l_w / π)) then raised a math domain error) gets a
    forward difference there; elsewhere the difference stays central (exact for a quadratic)."""
    from yoyo.observer.identify.intervals import jacobian

    def fun(z):
        return np.array([math.sqrt(z[0]) + z[1] ** 2])       # not defined for z[0] < 0

    z = np.array([0.0, 3.0])
    J = jacobian(fun, z, step=1e-6, lo=np.array([0.0, -10.0]))
    assert J[0, 0] == pytest.approx(1.0 / math.sqrt(1e-6))    # (sqrt(h) - 0) / h
    assert J[0, 1] == pytest.approx(6.0, rel=1e-9)
    with pytest.raises(ValueError):
        jacobian(fun, z, step=1e-6)                          # central: sqrt(-h)


def test_the_hand_servo_carries_the_weight_the_robot_believes_not_the_true_one():
    """No truth leaks into the robot (issue 19): the holding servo's feedforward is (m + m_t) g of
    the belief (model.params), and after a drop calibration of the identified m. The yo-yo here
    weighs 65 g while the robot is told 52 g; the drop (analytic plant: the observer's own model,
    so the fit is exact) finds 65 g."""
    from yoyo.control.loop import ClosedLoop
    from yoyo.twin.analytic_plant import AnalyticPlant
    from yoyo.twin.mujoco_plant import MujocoPlant

    cfg = load_config(overrides=["yoyo.m=0.065", "model.params.m=0.052", "observer.calibration=none"])
    g, m_t = cfg.yoyo.g, cfg.yoyo.m_t
    mj = MujocoPlant(cfg, hand_mode="force")
    mj.set_hand_force(0.0)
    assert mj.data.ctrl[mj.model.actuator("hand_force").id] == pytest.approx((0.052 + m_t) * g, rel=1e-12)
    assert AnalyticPlant(cfg).model.feedforward == pytest.approx((0.052 + m_t) * g, rel=1e-12)
    loop = ClosedLoop.from_config(cfg.with_overrides({"observer.calibration": "drop"}), plant="analytic")
    m_found = loop.calibration["params"]["m"]["value"]
    assert m_found == pytest.approx(0.065, rel=1e-3)
    assert loop.plant.model.feedforward == pytest.approx((m_found + m_t) * g, rel=1e-12)


def test_the_weight_rule_reads_the_mass_off_the_hold():
    """The guard's weight rule against the statics of the hold: on a drop log of TABLE II's
    yo-yo (analytic plant, 5 mN noise over 0.5 s of hold: the level to ~0.3 mN), the true m
    carries the held weight to well within WEIGHT_TOLERANCE, and an m 2% off is 2% off."""
    from yoyo.control.drop_test import drop_log
    from yoyo.observer.identify import WEIGHT_TOLERANCE, Channel, Problem, detect_release, weight_mismatch

    cfg = load_config()
    log = drop_log(cfg, plant="analytic")
    t0, hold = detect_release(log["t"], log["force"])
    problem = Problem([Channel("force", log["t"], log["force"])], cfg.model_params, cfg.model, cfg.hand,
                      t0=t0, hold=hold)
    m = cfg.yoyo.m
    assert abs(weight_mismatch({"m": m}, problem, t0)) < 0.1 * WEIGHT_TOLERANCE
    assert weight_mismatch({"m": 1.02 * m}, problem, t0) == pytest.approx(0.02, abs=0.001)


def test_the_drops_lean_recording_is_the_same_run():
    """The self-calibration records only time and tension (``run_plant(tension_only=True)``): the
    same samples, bit for bit, as the full recording of the same drop."""
    from yoyo.twin.open_loop import run_plant

    cfg = load_config(None, [])
    _, full = run_plant(cfg, 1.5, hand_mode="fixed")
    _, lean = run_plant(cfg, 1.5, hand_mode="fixed", tension_only=True)
    assert set(lean["samples"]) == {"t", "tension"}
    for k in ("t", "tension"):
        assert np.array_equal(lean["samples"][k], full["samples"][k])
    assert (lean["status"], lean["reason"]) == (full["status"], full["reason"])
