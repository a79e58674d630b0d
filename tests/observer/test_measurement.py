"""The robot's measurement parts (observer/measurement.py), each against a closed form."""

from __future__ import annotations

import math

import numpy as np
import pytest

from yoyo.config import SensorConfig
from yoyo.observer.measurement import (
    HandCompensation,
    PulsePairing,
    SignalPath,
    is_self_induced,
    peak_ratio_speed,
)


def _real(t, detected):
    return {"t": t, "t_detected": detected}


def test_pairing_matches_the_nearest_model_pulse_within_the_window():
    p = PulsePairing(window=0.25)
    p.add_model({"t": 0.80})
    p.add_model({"t": 1.02})
    p.add_real(_real(1.00, 1.05))
    [(ev, m)] = p.due(1.05)
    assert ev["t"] == 1.00 and m["t"] == 1.02          # the nearer of the two
    assert [x["t"] for x in p.model] == [0.80]           # the other is still there
    assert p.due(1.5) == [] and p.model == []            # ... until 2 windows old


def test_pairing_waits_a_window_for_the_model_then_gives_up():
    p = PulsePairing(window=0.25)
    p.add_real(_real(2.00, 2.04))
    assert p.due(2.10) == []                             # the model's pulse may still come
    p.add_model({"t": 2.20})                             # it comes, 0.2 s off: within the window
    [(ev, m)] = p.due(2.21)
    assert m["t"] == 2.20
    p.add_real(_real(3.00, 3.04))
    assert p.due(3.28) == []
    [(ev, m)] = p.due(3.30)                              # 0.26 s after detection: unpaired
    assert ev["t"] == 3.00 and m is None


def test_pairing_does_not_pair_beyond_the_window():
    p = PulsePairing(window=0.1)
    p.add_model({"t": 1.0})
    p.add_real(_real(1.3, 1.33))
    assert p.due(1.35) == []
    [(ev, m)] = p.due(1.45)
    assert m is None


def test_hand_compensation_is_m_times_the_hand_acceleration():
    """y = A sin ωt sampled at dt: the second difference is ÿ at the middle sample, with a
    relative error (ω dt)²/12 (Taylor); no low-pass, no delay, a sample every tick."""
    m, dt, A, w = 0.052, 1e-3, 0.004, 2 * math.pi * 12.0
    comp = HandCompensation(SensorConfig(), m, dt, y0=0.0)
    t = np.arange(1, 400) * dt
    out = np.array([comp.update(ti, A * math.sin(w * ti)) for ti in t])
    exact = -m * A * w * w * np.sin(w * (t[2:] - dt))
    np.testing.assert_allclose(out[2:], exact, rtol=0, atol=m * A * w * w * (w * dt) ** 2 / 12 * 1.01)


def test_signal_path_low_pass_and_delay():
    """Step response of the first-order low-pass: 1 - exp(-2π f_c k/rate) at sample k; the
    delay shifts it by delay x rate samples; the path starts settled on its first sample (a sensor
    on before the log began: a held weight reads as itself, not as a step up from 0)."""
    s = SensorConfig(rate=1000.0, lowpass=20.0, delay=0.005)
    path = SignalPath(s)
    out = [path.update(k * 1e-3, 0.0 if k < 10 else 1.0) for k in range(60)]
    a = 1 - math.exp(-2 * math.pi * 20.0 / 1000.0)
    for k in range(16, 60):
        j = k - 5                                        # 5 samples of delay
        assert out[k] == pytest.approx(1 - (1 - a) ** (j - 9), rel=1e-12)
    assert out[:5] == [0.0] * 5
    held = SignalPath(s)
    first = [held.update(k * 1e-3, 0.51) for k in range(8)]
    assert first == pytest.approx([0.51] * 8, rel=1e-15)


def test_self_induced_gate():
    tb = 10.0
    assert not is_self_induced(tb + 0.5, tb)
    assert is_self_induced(tb - 1.2, tb)
    assert is_self_induced(tb + 0.6, tb, gap=0.5)


def test_peak_ratio_speed_recovers_the_real_speed_whatever_r():
    """Both peaks m(g + r θ̇²): the ratio gives θ̇_real for any r (it cancels)."""
    m, g = 0.052, 9.81
    for r in (0.005, 0.01, 0.02):
        real, model = 31.0, 35.0
        T_real, T_model = m * (g + r * real ** 2), m * (g + r * model ** 2)
        assert peak_ratio_speed(T_real, T_model, model, m, g) == pytest.approx(real, rel=1e-12)
        assert peak_ratio_speed(T_real, T_model, -model, m, g) == pytest.approx(-real, rel=1e-12)
    assert peak_ratio_speed(0.4, 1.0, 30.0, m, g) is None      # below the weight
