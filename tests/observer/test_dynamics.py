"""The analytic model against independent physics (issue 2, item 6).

Tolerances: RK4 at dt = 0.5 ms has a global error ~1e-11 s in event times (measured against
DOP853 at rtol 1e-13); energy tests allow 1e-6 relative as the issue asks, which is far above
that integration error, so a failure means a modelling error, not round-off.
"""

import math
import random

import numpy as np
import pytest

from yoyo.config import load_config
from yoyo.observer.analytic.dynamics import Phase, Spool, YoyoModel
from yoyo.observer.analytic.trajectory import simulate


def make(*overrides):
    cfg = load_config(overrides=list(overrides))
    return cfg, YoyoModel(cfg.model_params, cfg.model, cfg.hand)


@pytest.mark.parametrize("variant", ["thick", "past"])
def test_energy_conserved_without_friction_theta_s_held(variant):
    cfg, m = make("yoyo.e=0", "yoyo.c=0", "model.theta_s=held", f"model.variant={variant}")
    tr = simulate(m, 11.5, method="rk4", dt=5e-4)
    assert tr.status == "ok" and len(tr.bottoms) >= 10
    E = np.array([m.energy(x) for x in tr.x])
    scale = cfg.yoyo.m * cfg.yoyo.g * cfg.yoyo.l          # the energy exchanged per fall
    assert np.max(np.abs(E - E[0])) / scale < 1e-6


def test_energy_conserved_without_friction_theta_s_free():
    """θ_s free, exact coupling: 4 bounces with the stiff-safe integrator."""
    cfg, m = make("yoyo.e=0", "yoyo.c=0")
    x0 = m.initial_state(theta=2.0)        # partly unwound: from full wind it would rewind fully
    tr = simulate(m, 4.0, x0=x0, method="DOP853", rtol=1e-11, atol=1e-13)
    assert tr.status == "ok" and len(tr.bottoms) >= 4
    E = np.array([m.energy(x) for x in tr.x])
    scale = cfg.yoyo.m * cfg.yoyo.g * cfg.yoyo.l
    assert np.max(np.abs(E - E[0])) / scale < 1e-6
    assert np.ptp(tr.x[:, 1]) > 1e-3                       # the string really swings


def test_continuous_switch_loses_energy_at_switches():
    """The 'continuous' option keeps v across the kink: the energy then jumps at each switch
    by about m (l_w/2π)² θ̇² / 2 (DESIGN §2), which the default 'smooth' reset avoids."""
    cfg, m = make("yoyo.e=0", "yoyo.c=0", "model.theta_s=held", "model.switch=continuous")
    tr = simulate(m, 1.0, method="rk4", dt=5e-4)
    E = np.array([m.energy(x) for x in tr.x])
    thd = tr.bottoms[0]["theta_dot"]
    jump = 0.5 * cfg.yoyo.m * (cfg.yoyo.l_w / (2 * math.pi)) ** 2 * thd ** 2
    assert np.max(np.abs(E - E[0])) == pytest.approx(jump, rel=0.2)


def test_eq22_is_the_right_phase_special_case():
    """Eq. (22): θ_s ≡ 0, x_t fixed, y_t driven by the total hand force F_y (g cancels)."""
    cfg, m = make("model.theta_s=held", "hand.mode=force", "hand.kp=0", "hand.kd=0",
                  "hand.feedforward=false")
    p = cfg.yoyo
    rng = random.Random(1)
    for _ in range(20):
        th = rng.uniform(0.1, p.theta_b - 0.1)
        thd = rng.uniform(-50, 50)
        F = rng.uniform(-1, 2)
        m.u_y = F
        x = [th, 0.0, 0.0, rng.uniform(-0.1, 0.1), thd, 0.0, 0.0, rng.uniform(-1, 1)]
        a, _ = m.accelerations(0.0, x)
        R = p.r_s - p.l_w * th / (2 * math.pi)
        num = R * (p.m * F - (p.m + p.m_t) * p.e * thd + p.l_w * p.m * p.m_t * thd ** 2 / (2 * math.pi))
        den = (p.J * (p.m + p.m_t) + p.l_w ** 2 * p.m / (4 * math.pi ** 2) * (p.m + p.m_t)
               + p.m * p.m_t * R ** 2)
        assert a[0] == pytest.approx(num / den, rel=1e-10)


def test_eq22_g_cancels():
    cfg = load_config(overrides=["model.theta_s=held", "hand.mode=force", "hand.kp=0", "hand.kd=0",
                                 "hand.feedforward=false"])
    x = [3.0, 0.0, 0.0, 0.0, 20.0, 0.0, 0.0, 0.0]
    out = []
    for g in (9.81, 1.62):
        cfg2 = cfg.with_overrides({"yoyo.g": g})
        m = YoyoModel(cfg2.model_params, cfg2.model, cfg2.hand)
        m.u_y = 0.3
        out.append(m.accelerations(0.0, x)[0][0])
    assert out[0] == pytest.approx(out[1], rel=1e-12)


@pytest.mark.parametrize("variant", ["thick", "past"])
def test_mid_transition_tension_closed_form(variant):
    """θ_s held, hand fixed: at θ = θ_b + π/2 the centre is straight below the string end and
    circles it at radius r, so the string carries m (g + r θ̇²) exactly."""
    cfg, m = make("model.theta_s=held", f"model.variant={variant}")
    tr = simulate(m, 6.0, method="rk4", dt=5e-4)
    p = cfg.yoyo
    assert len(tr.bottoms) >= 6
    for b in tr.bottoms:
        assert b["tension"] == pytest.approx(p.m * (p.g + p.r * b["theta_dot"] ** 2), rel=1e-9)
        # the sampled peak of the pulse is within one sample of the mid-transition value
        assert b["peak_tension"] >= b["tension"] * (1 - 1e-9)
    # DESIGN §2: the first pulse is ~2.6-2.8 m g with TABLE II
    assert 2.3 < tr.bottoms[0]["tension"] / (p.m * p.g) < 3.0


def test_past_is_thick_limit_of_thin_string():
    """thick -> past as l_w -> 0: the difference in bottom times shrinks linearly with l_w."""
    def bottoms(*ov):
        _, m = make("model.theta_s=held", *ov)
        return np.array([b["t"] for b in simulate(m, 4.0, method="rk4", dt=5e-4).bottoms[:4]])
    past = bottoms("model.variant=past")
    d = [np.max(np.abs(bottoms(f"yoyo.l_w={lw}") - past)) for lw in (1e-5, 1e-6)]
    # r_s - r ~ l l_w / (2 pi r): a relative radius change of ~1.5e-4 per 1e-6 m of l_w,
    # over ~3 s of bottoms; the 1 mm TABLE II string shifts them by ~0.1 s
    assert d[1] < 5e-4
    assert 5 < d[0] / d[1] < 20


@pytest.mark.parametrize("left, rolls", [("mirror", True), ("paper", False)])
def test_left_length_rolling_without_slip(left, rolls):
    """Rolling without slip on the left needs dL/dθ_l = -R(θ_l) (DESIGN §2)."""
    cfg = load_config()
    s = Spool.from_params(cfg.yoyo, "thick", left)
    h = 1e-6
    worst = 0.0
    for tl in np.linspace(0.5, cfg.yoyo.theta_b - 0.5, 9):
        th = s.theta_left + tl
        Lp = s.length_radius(th + h)[0]
        Lm = s.length_radius(th - h)[0]
        R = s.length_radius(th)[1]
        worst = max(worst, abs((Lp - Lm) / (2 * h) + R) / R)
    if rolls:
        assert worst < 1e-8
    else:
        assert worst > 0.05
    # the mirror form rewinds fully (L = 0) exactly at θ_l = θ_b, where R = r_s
    if rolls:
        assert s.length_radius(s.theta_left + cfg.yoyo.theta_b)[0] == pytest.approx(0.0, abs=1e-12)
        assert s.theta_end == pytest.approx(s.theta_left + cfg.yoyo.theta_b, rel=1e-12)


def test_paper_left_length_lengthens_left_half_cycles():
    """DESIGN §2: the printed left length lengthens left-side half-cycles by ~15%."""
    def left_span(left):
        _, m = make("model.theta_s=held", f"model.left_length={left}")
        tr = simulate(m, 2.0, method="rk4", dt=5e-4)
        return tr.bottoms[1]["t"] - tr.bottoms[0]["t"]
    ratio = left_span("paper") / left_span("mirror")
    assert 1.05 < ratio < 1.3


def test_positions_continuous_at_switches():
    cfg = load_config()
    s = Spool.from_params(cfg.yoyo)
    for b in (s.theta_b, s.theta_left):
        for ths in (0.0, 0.3, -0.2):
            lo = s.centre(b, ths, Phase(s.phase(b - 1e-9)))[0][:2]
            hi = s.centre(b, ths, Phase(s.phase(b + 1e-9)))[0][:2]
            assert lo == pytest.approx(hi, abs=1e-12)


def test_phase_sequence_and_events():
    _, m = make("model.theta_s=held")
    tr = simulate(m, 4.0, method="rk4", dt=5e-4)
    seq = [(s["from"], s["to"]) for s in tr.switches[:4]]
    assert seq == [("right", "transition"), ("transition", "left"), ("left", "transition"),
                   ("transition", "right")]
    # bottoms alternate in direction; apexes alternate left, right
    assert [b["theta_dot"] > 0 for b in tr.bottoms[:4]] == [True, False, True, False]
    assert [a["side"] for a in tr.apexes[:2]] == ["left", "right"]
    # half cycles of ~0.95 s (DESIGN §2)
    assert 0.85 < tr.bottoms[1]["t"] - tr.bottoms[0]["t"] < 1.05


def test_dies_or_rewinds_cleanly():
    _, m = make("model.theta_s=held", "yoyo.e=0.01")      # heavy friction: dies at the bottom
    tr = simulate(m, 20.0, method="rk4", dt=5e-4)
    assert tr.status == "dead" and "bottom" in tr.reason
    _, m = make("model.theta_s=held", "yoyo.e=0")          # no friction, started spinning: rewinds
    tr = simulate(m, 3.0, x0=[0.5, 0, 0, 0, 20.0, 0, 0, 0], method="rk4", dt=5e-4)
    assert tr.status == "rewound"


def test_rk4_agrees_with_tight_reference():
    _, m = make("model.theta_s=held")
    ref = simulate(m, 5.0, method="DOP853", rtol=1e-13, atol=1e-14)
    tr = simulate(m, 5.0, method="rk4", dt=1e-3)
    dt_err = max(abs(a["t"] - b["t"]) for a, b in zip(tr.bottoms, ref.bottoms))
    assert dt_err < 1e-6
