"""Bottom-event detector: synthetic pulses with known truth, and the analytic model's tension."""

from __future__ import annotations

import math

import numpy as np
import pytest

from yoyo.config import ConfigError, DetectorConfig, load_config
from yoyo.observer.detector import BottomDetector, detect, sensor_lag

RATE = 1000.0          # sensor.rate default [Hz]
NOISE = 0.005          # sensor.noise default [N]
BASE = 0.47            # fall/climb tension ~ m g J / (J + m R^2) with TABLE II [N]
HEIGHT = 0.8           # ~ m r theta_dot^2 at 40 rad/s [N]
WIDTH = 0.08           # transition ~ pi / theta_dot [s]


def pulse_train(centres, *, duration=None, height=HEIGHT, width=WIDTH, base=BASE, noise=NOISE,
                seed=0, t0=0.0):
    """Raised-cosine (Hann) pulses of full width ``width`` on a constant baseline, sampled at RATE.

    A Hann pulse is symmetric: its centroid and its peak are both exactly at its centre, its
    area is height * width / 2 and its full width at half height is width / 2.
    """
    duration = duration or (max(centres) + 0.5)
    t = t0 + np.arange(int(duration * RATE)) / RATE
    f = np.full_like(t, base)
    for c in centres:
        u = (t - c) / width
        inside = np.abs(u) < 0.5
        f[inside] += height * 0.5 * (1.0 + np.cos(2.0 * math.pi * u[inside]))
    rng = np.random.default_rng(seed)
    return t, f + rng.normal(0.0, noise, t.size)


# bottoms every ~0.95 s, not on the sample grid, irregular
CENTRES = [0.5173 + 0.95 * k + 0.013 * math.sin(k) for k in range(12)]

# Tolerance for the time of a symmetric pulse. White noise sigma moves the centroid by about
# sigma dt sqrt(sum (t_i - t_c)^2) / area = 0.005 * 1e-3 * sqrt(70 * 0.02^2) / 0.032 ~ 0.03 ms;
# an extra or missing sample at the pulse's edge (|f - b| ~ release = 0.03 N, 40 ms out) moves it
# by ~0.03 * 1e-3 * 0.04 / 0.032 ~ 0.04 ms. 0.3 ms is several times both together.
T_TOL = 3e-4


def match(events, truth, tol):
    """Each truth matched by exactly one event within tol; returns the errors [s]."""
    te = np.array([e["t"] for e in events])
    assert len(te) == len(truth), (len(te), len(truth))
    err = te - np.asarray(truth)
    assert np.all(np.abs(err) < tol), err
    return err


def test_clean_pulses_timing_and_features():
    t, f = pulse_train(CENTRES)
    events = detect(t, f)
    err = match(events, CENTRES, T_TOL)
    assert abs(err.mean()) < 1e-4
    for e in events:
        assert e["t_detected"] >= e["t"]
        # features against the Hann pulse's closed forms
        assert e["height"] == pytest.approx(HEIGHT, abs=0.01)           # ~2 noise sigma
        assert e["peak"] == pytest.approx(BASE + HEIGHT, abs=0.01)
        assert e["impulse"] == pytest.approx(HEIGHT * WIDTH / 2, rel=0.03)  # area below release
        assert e["width"] == pytest.approx(WIDTH / 2, abs=2e-3)            # 1 ms samples, noise
        assert e["baseline"] == pytest.approx(BASE, abs=0.005)


def test_peak_estimate_is_also_unbiased():
    t, f = pulse_train(CENTRES)
    events = detect(t, f, DetectorConfig(estimate="peak"))
    # the parabola through the top 30 % (~25 samples) averages the noise down to ~0.1 ms
    match(events, CENTRES, 1e-3)
    for e in events:
        assert e["t"] == e["t_peak"]


def test_single_sample_and_short_spikes_are_rejected():
    t, f = pulse_train(CENTRES, seed=1)
    rng = np.random.default_rng(2)
    f = f.copy()
    spikes = rng.integers(0, t.size, 60)
    f[spikes] += rng.choice([-2.0, 2.0], spikes.size)          # larger than any pulse
    for c in CENTRES:                  # and one inside every pulse, 20 ms off its centre:
        f[int(round((c + 0.02) * RATE))] += 2.0   # unfiltered, it would move the centroid ~1 ms
    # bursts of 2 samples (pass the median) and an 8 ms servo-like transient between pulses
    for c in CENTRES[:-1]:
        i = int((c + 0.4) * RATE)
        f[i:i + 2] += 1.5
        j = int((c + 0.6) * RATE)
        f[j:j + 8] += 0.6
    events = detect(t, f)
    match(events, CENTRES, T_TOL)
    with pytest.raises(AssertionError):     # the median is what makes this pass
        match(detect(t, f, DetectorConfig(median=False)), CENTRES, T_TOL)


def test_missed_pulse_and_never_twice():
    missing = CENTRES[:5] + CENTRES[6:]
    t, f = pulse_train(missing, duration=CENTRES[-1] + 0.5)
    # a pulse with a dip in its middle (two humps 30 ms apart) must still give one event
    dip = 7
    u = (t - CENTRES[dip]) / 0.01
    f = f - 0.5 * np.exp(-0.5 * u * u)
    events = detect(t, f)
    match(events, missing, 2e-3)      # the dip is symmetric: centroid unmoved, but keep slack
    assert len(events) == len(missing)


@pytest.mark.parametrize("bias", [0.3, -0.2])
def test_sensor_bias_does_not_matter(bias):
    t, f = pulse_train(CENTRES)
    events = detect(t, f + bias)
    match(events, CENTRES, T_TOL)
    assert events[-1]["baseline"] == pytest.approx(BASE + bias, abs=0.005)
    assert events[-1]["height"] == pytest.approx(HEIGHT, abs=0.01)


def test_baseline_step_is_absorbed():
    t, f = pulse_train(CENTRES)
    f = f + np.where(t > CENTRES[3] + 0.3, 0.25, 0.0)     # the bias jumps by 0.25 N
    events = detect(t, f)
    # no event for the step; every pulse after it is found once the baseline has reset
    match(events, CENTRES, T_TOL)


def _lowpass(f, fc):
    """Discrete first-order low-pass y_n = (1 - a) x_n + a y_{n-1}, a = exp(-2 pi fc dt)."""
    a = math.exp(-2.0 * math.pi * fc / RATE)
    y = np.empty_like(f)
    acc = f[0]
    for i, v in enumerate(f):
        acc = (1.0 - a) * v + a * acc
        y[i] = acc
    return y, a


def test_lowpass_lag_is_compensated():
    fc = 30.0
    t, f = pulse_train(CENTRES)
    y, a = _lowpass(f, fc)
    # the discrete filter's impulse response (1 - a) a^k has its centroid at a / (1 - a) samples
    shift = a / (1.0 - a) / RATE
    raw = detect(t, y, DetectorConfig(compensate_lag=False))
    err = match(raw, CENTRES, shift + 2e-3)
    assert err.mean() == pytest.approx(shift, abs=T_TOL)
    cfg = load_config(overrides=[f"sensor.lowpass={fc}"])
    lag = sensor_lag(cfg)
    assert lag == pytest.approx(1.0 / (2.0 * math.pi * fc))
    comp = detect(t, y, cfg.detector, lag=lag)
    # 1 / (2 pi fc) = 5.31 ms vs the discrete a / (1 - a) dt = 4.82 ms: dt / 2 apart
    err = match(comp, CENTRES, 0.5 / RATE + T_TOL)


def test_streaming_equals_batch_and_reports_once():
    t, f = pulse_train(CENTRES[:4], seed=5)
    det = BottomDetector(DetectorConfig())
    out = [det.update(ti, fi) for ti, fi in zip(t.tolist(), f.tolist())]
    fired = [(i, e) for i, e in enumerate(out) if e is not None]
    assert [e["t"] for _, e in fired] == [e["t"] for e in detect(t, f)]
    for i, e in fired:
        assert e["t_detected"] == pytest.approx(t[i - 1])  # median: the middle sample's time


def test_analytic_model_tension():
    """Detected times against the model's mid-transition times (theta = theta_b + pi/2)."""
    from yoyo.tools.cli.cmd_simulate import analytic_trajectory

    cfg = load_config(overrides=["model.theta_s=held"])
    _, tr = analytic_trajectory(cfg, 12.0)
    t = np.arange(0.0, tr.t[-1], 1.0 / RATE)
    f = np.interp(t, tr.t, tr.tension) + np.random.default_rng(3).normal(0.0, NOISE, t.size)
    events = detect(t, f, cfg.detector)
    truth = [b["t"] for b in tr.bottoms]
    # The tension pulse is not exactly symmetric about the bottom (theta_dot changes by ~1 %
    # across the transition, and the fall and climb baselines differ by ~5 mN): measured
    # centroid error up to ~0.7 ms clean at theta_dot ~ 13 rad/s, < 0.3 ms above 27 rad/s,
    # plus ~0.4 ms noise scatter; 1.5 ms is the tolerance.
    err = match(events, truth, 1.5e-3)
    assert abs(err.mean()) < 5e-4
    for e, b in zip(events, tr.bottoms):
        # peak ~ m (g + r theta_dot^2): the model's own peak within ~2 noise sigma
        assert e["peak"] == pytest.approx(b["peak_tension"], abs=0.012)


def test_config_keys_are_checked():
    with pytest.raises(ConfigError, match=r"detector\.release"):
        load_config(overrides=["detector.release=0.5"])
    with pytest.raises(ConfigError, match=r"detector\.estimate"):
        load_config(overrides=["detector.estimate=median"])
    with pytest.raises(ConfigError, match=r"detector\.threshold"):
        load_config(overrides=["detector.threshold=-1"])
