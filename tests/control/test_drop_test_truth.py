"""The drop self-calibration on yo-yos and sensors the robot was never told about (issue 19).

Independent truth: the MuJoCo plant is the real yo-yo, the config's ``yoyo.*`` / ``sensor.*`` its
truth, and the robot believes TABLE II (``yoyo/configs/believe-table2.yaml``). Each case is a
whole drop test (6.5 s simulated, a fit: ~10 s here), so each kind is tested on one case; the
other cases of the same kind are in the table of docs/robustness.md (m 60-70 g, delay 1-2 ms,
bias -0.2 N).

Tolerances: m within 1%, r and J within 3% of the truth (the issue's; the analytic model's own
structural error on TABLE II's yo-yo against this plant is r -2.0%, J -1.9%, m +0.005%,
docs/identify.md); a sensor bias within 10 mN (the plant's own model error moves it by ~5 mN).
"""

from __future__ import annotations

import math
from importlib import resources

import numpy as np
import pytest

from yoyo.config import load_config
from yoyo.control.drop_test import self_calibrate
from yoyo.observer.identify import Channel, Problem, sensor_lowpass
from yoyo.observer.measurement import SignalPath

BELIEF = str(resources.files("yoyo.configs") / "believe-table2.yaml")
TOL = {"m": 0.01, "r": 0.03, "J": 0.03}

pytestmark = pytest.mark.slow


def calibrate(*overrides):
    cfg = load_config([BELIEF], list(overrides))
    return cfg, *self_calibrate(cfg)


def assert_identified(cfg, info, tol=TOL):
    assert info["status"] == "accepted", info["reason"]
    for name, rel in tol.items():
        got, truth = info["params"][name]["value"], getattr(cfg.yoyo, name)
        assert abs(got / truth - 1.0) <= rel, (name, got, truth)


@pytest.mark.parametrize("mass", [0.065])
def test_a_heavy_yoyo_is_identified(mass):
    """Before: r and l_w went to their bounds (m = 65 g) or the fit raised (60 g). A heavy
    yo-yo's string mode rings longer (less damped) and it falls faster; the ringing end ran past
    the first bottom, whose pulse was then left out (guess.ringing_end)."""
    cfg, believed, info = calibrate(f"yoyo.m={mass}")
    assert_identified(cfg, info)
    assert believed.model_params.m == info["params"]["m"]["value"]


@pytest.mark.parametrize("path", [["sensor.delay=0.005"], ["sensor.lowpass=50", "sensor.delay=0.003"]])
def test_a_slow_sensor_path_does_not_change_the_yoyo_found(path):
    """Before: a 2 ms delay gave J 2.6 x the truth (the delay line's zeros read as a step up to
    the weight, so no hold was detected); the low-pass is now in the fit's forward model."""
    cfg, _, info = calibrate(*path)
    assert_identified(cfg, info)


@pytest.mark.parametrize("bias", [0.2])
def test_a_sensor_bias_is_found_not_taken_for_mass(bias):
    """Before: +0.2 N gave m = 72 g (+39%). The held level is m g + b; the bias the mass implies
    is fitted when the fit without one leaves a large model error."""
    cfg, believed, info = calibrate(f"sensor.bias={bias}")
    assert_identified(cfg, info)
    assert abs(info["force_offset"] - bias) <= 0.01
    assert believed.observer.force_offset == info["force_offset"]


def test_a_drop_the_model_cannot_explain_is_refused_and_the_robot_believes_its_config():
    """A heavy, fast yo-yo with a wide spool (#31 of the sweep in docs/identify.md): the analytic
    model leaves a model error of ~30% of the pulse height (its string snaps at every bottom)."""
    cfg, believed, info = calibrate("yoyo.m=0.0747", "yoyo.r=0.01233", "yoyo.J=5.18e-5",
                                    "yoyo.l=0.13", "yoyo.l_w=0.00068", "yoyo.e=0.00146")
    assert info["status"] == "refused"
    assert "model error" in info["reason"] or "bound" in info["reason"]
    assert believed == cfg


def test_sensor_lowpass_is_the_sensors_own_recursion():
    """The fit's model of the sensor's low-pass (scipy lfilter) against the sensor itself
    (SignalPath's sample-by-sample recursion), on a pulse train; exact to rounding."""
    rate, f_c = 500.0, 50.0
    t = np.arange(1, 2001) / rate
    x = 0.5 + 0.8 * np.exp(-((t % 0.9) - 0.45) ** 2 / 0.001)
    path = SignalPath(load_config(overrides=[f"sensor.rate={rate}", f"sensor.lowpass={f_c}"]).sensor)
    want = np.array([path.update(tk, v) for tk, v in zip(t, x)])
    got = sensor_lowpass(x, t, f_c)
    assert np.max(np.abs(got - want)) < 1e-12


def test_a_held_level_makes_the_bias_the_one_the_mass_implies():
    cfg = load_config()
    c = Channel("force", np.arange(10) * 1e-3, np.full(10, 0.6))
    p = Problem([c], cfg.model_params, cfg.model, cfg.hand, t0=0.005, hold=True, held_level=0.7)
    from yoyo.observer.identify import bias
    assert bias(p, 0.05) == pytest.approx(0.7 - 0.05 * cfg.yoyo.g, rel=1e-15)
    assert math.isclose(bias(Problem([c], cfg.model_params, cfg.model, cfg.hand, t0=0.0), 0.05), 0.0)
