"""Calibration of `yoyo identify` (issue 10 acceptance): do the reported uncertainties hold?

Synthetic data from the analytic model with known parameters that are not TABLE II's, plus
white noise, for 20 noise seeds:

- motion capture: 6 s at 60 fps, 0.5 mm noise on y, release at the first sample, m and l known
  (DESIGN §9's case); fitted r, l_w, J, e;
- force log: 8 s at 1 kHz, 5 mN noise, the first 0.5 s held at rest (the release falls between
  two samples and is detected from the force); fitted m, r, l_w, J, e and the release time.

The data are generated with a 0.1 ms step while the fit's model steps at model.dt = 0.5 ms, so
the fit does not see its own discretisation. Each fit starts from TABLE II and its closed-form
first guesses, not from the truth.

Criteria (the issue's): every parameter's 95% interval covers the truth in >= 17 of 20 seeds;
the mean reported std is within ±35% of the spread (sample standard deviation) of the
estimates across the seeds (the spread of 20 samples is itself uncertain by ~16%: 1/sqrt(2*19));
the mean estimate is within one spread of the truth (no bias beyond the spread).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from yoyo.config import load_config
from yoyo.observer import identify as idf
from yoyo.observer.analytic.compiled import simulate_fast
from yoyo.observer.analytic.dynamics import YoyoModel

#: The yo-yo the data come from (every identified parameter off TABLE II by 5-10%).
TRUTH = {"m": 0.055, "r": 0.0105, "l_w": 0.0011, "J": 6.4e-5, "e": 0.0007}
SEEDS = range(20)
HOLD = 0.5               # s held at rest before the release (force log)
SAMPLE_OFFSET = 3e-4     # s: the 1 kHz clock is not aligned with the release
TRUTH_DT = 1e-4          # s: step of the data-generating run (the fit uses model.dt = 5e-4)


def _cfg():
    return load_config(None, ["model.theta_s=held"])


def _truth_run(duration):
    cfg = _cfg()
    p = replace(cfg.model_params, **TRUTH)
    return simulate_fast(YoyoModel(p, cfg.model, cfg.hand), duration, dt=TRUTH_DT), p


def _mocap_fits():
    cfg = _cfg()
    tr, p = _truth_run(6.05)
    t = np.arange(360) / 60.0
    y_true = np.interp(t, tr.t, tr.centre[:, 1] - tr.x[:, 3])
    base = replace(cfg.model_params, m=TRUTH["m"])      # m known (it cancels from y anyway)
    out = []
    for seed in SEEDS:
        y = y_true + 5e-4 * np.random.default_rng(seed).standard_normal(t.size)
        prob = idf.Problem([idf.Channel("y", t, y)], base, cfg.model, cfg.hand, t0=0.0)
        out.append(idf.fit(prob))
    return out, {k: TRUTH[k] for k in ("r", "l_w", "J", "e")}


def _force_fits():
    cfg = _cfg()
    tr, p = _truth_run(8.0 - HOLD + 0.01)
    t = np.arange(8000) / 1000.0 + SAMPLE_OFFSET
    tau = t - HOLD
    f_true = np.interp(tau, tr.t, tr.tension)
    f_true[tau < 0.0] = p.m * p.g
    out = []
    for seed in SEEDS:
        f = f_true + 5e-3 * np.random.default_rng(1000 + seed).standard_normal(t.size)
        t0, hold = idf.detect_release(t, f)
        assert hold and abs(t0 - HOLD) <= 1e-3
        prob = idf.Problem([idf.Channel("force", t, f)], cfg.model_params, cfg.model, cfg.hand,
                           t0=t0, hold=hold)
        out.append(idf.fit(prob))
    return out, dict(TRUTH, t0=HOLD)


@pytest.fixture(scope="module", params=["mocap", "force"])
def fits(request):
    res, truth = _mocap_fits() if request.param == "mocap" else _force_fits()
    names = res[0].names
    assert sorted(names) == sorted(truth)
    est = np.array([r.value for r in res])
    std = np.array([r.std for r in res])
    tv = np.array([truth[n] for n in names])
    spread = est.std(axis=0, ddof=1)
    print(f"\n{request.param}: {'name':>5} {'truth':>11} {'mean':>11} {'spread':>10} {'mean std':>10}"
          f" {'std/spread':>10} {'covered':>8} {'bias/spread':>11} {'rel std':>8}")
    for k, n in enumerate(names):
        cov = int(np.sum(np.abs(est[:, k] - tv[k]) <= idf.Z95 * std[:, k]))
        rel = std[:, k].mean() / abs(tv[k]) if n != "t0" else float("nan")
        print(f"{'':>7}{n:>5} {tv[k]:>11.5g} {est[:, k].mean():>11.5g} {spread[k]:>10.3g} "
              f"{std[:, k].mean():>10.3g} {std[:, k].mean() / spread[k]:>10.2f} {cov:>5}/20 "
              f"{(est[:, k].mean() - tv[k]) / spread[k]:>11.2f} {rel:>8.3%}")
    return request.param, names, est, std, tv, spread, res


def test_intervals_cover_the_truth(fits):
    kind, names, est, std, tv, spread, _ = fits
    covered = np.sum(np.abs(est - tv) <= idf.Z95 * std, axis=0)
    for n, c in zip(names, covered):
        assert c >= 17, f"{kind} {n}: 95% interval covers the truth in {c}/20 seeds"


def test_reported_std_matches_the_spread(fits):
    kind, names, est, std, tv, spread, _ = fits
    ratio = std.mean(axis=0) / spread
    for n, q in zip(names, ratio):
        assert 0.65 <= q <= 1.35, f"{kind} {n}: mean reported std / spread across seeds = {q:.2f}"


def test_no_bias_beyond_the_spread(fits):
    kind, names, est, std, tv, spread, _ = fits
    bias = est.mean(axis=0) - tv
    for n, b, s in zip(names, bias, spread):
        assert abs(b) <= s, f"{kind} {n}: bias {b:.3g} beyond the spread {s:.3g}"


def test_every_parameter_is_identified_and_noise_is_recovered(fits):
    kind, names, est, std, tv, spread, res = fits
    channel, sigma = ("y", 5e-4) if kind == "mocap" else ("force", 5e-3)
    for r in res:
        assert all(r.identifiable.values()), r.flags
        # the residual-based noise estimate of one seed is within ~3/sqrt(n) of the truth
        # (n = 360 or 8000 samples); 15% / 5% leave room for that
        assert abs(r.sigma[channel] / sigma - 1.0) < (0.15 if kind == "mocap" else 0.05)
