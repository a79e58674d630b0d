"""`yoyo identify` on the MuJoCo plant's logs (issue 10, item 5) and its robust-fit parts.

- The analytic-equivalent plant with the swing held is the analytic model the fit uses, built
  independently (MuJoCo joint equalities): the fit of its force log must recover TABLE II.
- The full plant (elastic string, swing, Coulomb friction, ...) is not that model: the fit must
  still converge to a fit that explains the log (the single-horizon fit of an early version
  landed in a wrong minimum, r -62%, J -31%, residual 22x the noise).
- The string filter against the closed-form step response of a second-order system; the
  ringing and pulse detectors on signals whose answers are known.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from yoyo.config import load_config
from yoyo.observer import identify as idf

HOLD = 0.5        # s held at rest before the release
DURATION = 8.0    # s of plant motion after the release


def _plant_force_log(overrides):
    from yoyo.twin.open_loop import simulate_plant
    from yoyo.twin.sensor import force_log

    cfg = load_config(None, overrides)
    samples = {}
    simulate_plant(cfg, DURATION, samples_out=samples)
    log = force_log(cfg, samples["t"], samples["tension"], hold=HOLD)
    t0, hold = idf.detect_release(log["t"], log["force"])
    assert hold
    base = load_config(None, [])
    prob = idf.Problem([idf.Channel("force", log["t"], log["force"])], base.model_params,
                       base.model, base.hand, t0=t0, hold=hold)
    return prob, base.model_params


@pytest.mark.slow
def test_analytic_equivalent_plant_gives_table2():
    prob, table2 = _plant_force_log(["plant.preset=analytic-equivalent", "plant.swing=held"])
    assert idf.identifiable_default(prob) == ["m", "r", "l_w", "J", "e", "t0"]  # no ringing
    res = idf.fit(prob)
    v, s = res.values(), dict(zip(res.names, res.std))
    for n in ("m", "r", "l_w", "J", "e"):
        # 99% per parameter: five at once then all cover with ~95% probability (Bonferroni)
        z = (v[n] - getattr(table2, n)) / s[n]
        assert abs(z) <= 2.576, f"{n}: {v[n]:.6g} is {z:.2f} std from TABLE II {getattr(table2, n):.6g}"
    # the plant's spool equalities are soft (solref time constant plant.equality_timeconst =
    # 0.5 ms), so its release lags the ideal one by a fraction of that
    assert abs(v["t0"] - HOLD) < 5e-4
    # the model explains this log to the sensor's white noise (sensor.noise 5 mN)
    assert res.misfit()["force"] < 1.1
    assert abs(res.sigma["force"] / 5e-3 - 1.0) < 0.05


@pytest.mark.slow
def test_full_plant_converges_to_its_effective_parameters():
    prob, table2 = _plant_force_log([])
    assert "f_s" in idf.identifiable_default(prob)      # the elastic string rings after release
    res = idf.fit(prob)
    v = res.values()
    assert res.stages, "the continuation ran"
    # what the plant's extra effects can explain: the model's misfit (mass offset, swing in
    # the transition) is a few sensor noise levels; the wrong minimum was at 22
    assert res.misfit()["force"] < 3.0
    # the effects each shift the geometry and inertia by at most ~2% (docs/identify.md); the
    # wrong minimum was 30-60% away
    for n in ("r", "J"):
        assert abs(v[n] / getattr(table2, n) - 1.0) < 0.03, (n, v[n])
    assert abs(v["m"] / table2.m - 1.0) < 0.005     # the weight while held
    # the plant dissipates more than spin friction alone (swing friction, Coulomb friction)
    assert v["e"] > table2.e
    # the string mode: k = plant.string_stiffness 2000 N/m on the yo-yo's effective mass along
    # the string, between m J / (J + m r_s^2) and m
    f_lo = math.sqrt(2000.0 / table2.m) / (2 * math.pi)
    f_hi = f_lo * math.sqrt(1.0 + table2.m * table2.r_s ** 2 / table2.J)
    assert f_lo < v["f_s"] < f_hi


def test_string_filter_step_response():
    dt, f, zeta = 5e-4, 30.0, 0.05
    T = np.concatenate([np.ones(200), np.zeros(4000)])    # a unit step down at t = 0.1 s
    out = idf.string_filter(T, dt, f, zeta)
    assert out[0] == pytest.approx(1.0) and abs(out[150] - 1.0) < 1e-12   # starts at rest
    # undershoot of a second-order system: exp(-zeta pi / sqrt(1 - zeta^2))
    wd = 2 * math.pi * f * math.sqrt(1 - zeta ** 2)
    assert -out.min() == pytest.approx(math.exp(-zeta * math.pi / math.sqrt(1 - zeta ** 2)), rel=0.01)
    # first minimum half a damped period after the step (bilinear warping ~(w dt)^2/12 = 7e-4)
    t_min = (np.argmin(out) - 200) * dt
    assert t_min == pytest.approx(math.pi / wd, abs=dt)


def test_string_mode_guess_and_ringing_end():
    rng = np.random.default_rng(3)
    t = np.arange(1, 3001) * 1e-3
    t0, f, zeta, sigma = 0.5, 32.0, 0.05, 5e-3
    tau = t - t0
    level = 0.46
    w = 2 * math.pi * f
    ring = -level * np.exp(-zeta * w * tau) * np.cos(w * math.sqrt(1 - zeta ** 2) * tau)
    v = np.where(tau < 0, 0.51, level + ring) + sigma * rng.standard_normal(t.size)
    c = idf.Channel("force", t, v)
    fg, zg = idf.string_mode_guess(c, t0)
    assert fg == pytest.approx(f, rel=0.02)
    assert zg == pytest.approx(zeta, rel=0.2)
    # ringing ends when the RMS sqrt(A^2/2 + sigma^2) < 3 sigma: amplitude A = 4 sigma; a window
    # (50 ms) later at most
    t_end = idf.ringing_end(c, t0, sigma)
    expect = t0 + math.log(level / (4 * sigma)) / (zeta * w)
    assert expect - idf.RING_WINDOW - 0.02 < t_end < expect + idf.RING_WINDOW
    # white noise alone: nothing to leave out, no mode
    quiet = idf.Channel("force", t, np.where(tau < 0, 0.51, level) + sigma * rng.standard_normal(t.size))
    assert idf.ringing_end(quiet, t0, sigma) == pytest.approx(t0 + idf.RELEASE_GUARD)
    assert idf.string_mode_guess(quiet, t0) is None


def test_pulse_detector_finds_the_model_bottoms():
    from dataclasses import replace

    from yoyo.observer.analytic.compiled import simulate_fast
    from yoyo.observer.analytic.dynamics import YoyoModel

    cfg = load_config(None, ["model.theta_s=held"])
    tr = simulate_fast(YoyoModel(cfg.model_params, cfg.model, replace(cfg.hand, mode="fixed")), 6.0)
    t = np.arange(1, 6000) * 1e-3
    f = np.interp(t, tr.t, tr.tension) + 5e-3 * np.random.default_rng(0).standard_normal(t.size)
    c = idf.Channel("force", t, f)
    found = idf.bottoms_force(c, 0.01, float(np.median(f[10:100])), 5e-3)
    truth = np.array([b["t"] for b in tr.bottoms])
    assert found.size == truth.size
    # the tension peaks at the middle of the transition (DESIGN §2) to within the 1 kHz sampling
    # and the noise on a flat top
    assert np.max(np.abs(found - truth)) < 3e-3


def test_the_string_modes_bilinear_transform_is_scipys_bit_for_bit():
    """bilinear_mode (the drop fit's string filter design, without numpy Polynomials) equals
    scipy.signal.bilinear exactly on 3000 random modes: f_s 1-300 Hz, ζ_s 0 (a fifth of them) to
    2, steps 0.1-2 ms and the model's 0.25, 0.5, 1 ms."""
    from scipy import signal

    from yoyo.observer.identify.problem import bilinear_mode

    rng = np.random.default_rng(7)
    for _ in range(3000):
        w = 2.0 * math.pi * math.exp(rng.uniform(0.0, math.log(300.0)))
        zeta = 0.0 if rng.random() < 0.2 else rng.uniform(0.0, 2.0)
        dt = float(rng.choice([2.5e-4, 5e-4, 1e-3, rng.uniform(1e-4, 2e-3)]))
        b, a = signal.bilinear([w * w], [1.0, 2.0 * zeta * w, w * w], fs=1.0 / dt)
        b2, a2 = bilinear_mode(w * w, 2.0 * zeta * w, 1.0 / dt)
        assert np.array_equal(b, b2) and np.array_equal(a, a2)
