"""Energy controller (paper §IV): gating, Eq. (23)/(24), the α law of Eq. (25), a smoke run."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from yoyo.config import ControlConfig, YoyoParams, load_config
from yoyo.control.energy import FIT_MIN, EnergyController
from yoyo.observer.analytic.dynamics import Phase, YoyoModel
from yoyo.observer.analytic.trajectory import rk4_advance

P = YoyoParams()                       # TABLE II
#: the paper's law and gains (§IV, §V-B); the shipped defaults are the shaped law (see below)
PAPER = dict(law="paper", direction="pull", xi="V", pid_form="incremental", E_d_ratio=1.0,
             alpha0=30.0, kp=30.0, ki=0.1, kd=5.0)


def paper_cfg(**kw):
    return ControlConfig(**{**PAPER, **kw})
RIGHT, TRANSITION, LEFT = Phase.RIGHT, Phase.TRANSITION, Phase.LEFT


def eq23(thd, p=P):
    """Eq. (23) bracket written out from the paper: (m + m_t)/m e θ̇ - l_w m_t θ̇² / 2π."""
    return (p.m + p.m_t) / p.m * p.e * thd - p.l_w * p.m_t * thd ** 2 / (2 * math.pi)


def eq24(thd, p=P):
    """Eq. (24) bracket: -(m + m_t)/m e θ̇ - l_w m_t θ̇² / 2π."""
    return -(p.m + p.m_t) / p.m * p.e * thd - p.l_w * p.m_t * thd ** 2 / (2 * math.pi)


def armed(E_d=0.05, **kw):
    """A controller with a known E_d (0.05 J: θ̇_d = sqrt(2 E_d / J) = 40.8 rad/s)."""
    return EnergyController(paper_cfg(E_d=E_d, **kw), P)


# ----------------------------------------------------------------------------------------------
# the force law


def test_force_zero_before_first_bottom_when_E_d_unset():
    c = EnergyController(paper_cfg(), P)
    assert c.E_d is None
    assert c.force(1.0, 20.0, RIGHT) == 0.0
    out = c.on_bottom(0.5, 39.0)
    assert c.E_d == pytest.approx(0.5 * P.J * 39.0 ** 2) and out["V"] == 0.0
    assert c.force(1.0, 20.0, RIGHT) > 0.0


@pytest.mark.parametrize("phase,thd", [
    (RIGHT, -20.0),          # right climb (after the transition backwards)
    (LEFT, 20.0),            # left climb
    (TRANSITION, 30.0), (TRANSITION, -30.0),
    (RIGHT, 0.0), (LEFT, 0.0),   # apex
])
def test_force_zero_in_climbs_transition_and_apex(phase, thd):
    assert armed().force(5.0, thd, phase) == 0.0


def test_force_zero_when_energy_reached():
    c = armed()
    thd_d = math.sqrt(2 * 0.05 / P.J)
    assert c.force(5.0, thd_d * 0.999, RIGHT) > 0.0
    assert c.force(5.0, thd_d * 1.0001, RIGHT) == 0.0
    assert c.force(5.0, -thd_d * 1.0001, LEFT) == 0.0
    assert c.force(5.0, 60.0, RIGHT) == 0.0


@pytest.mark.parametrize("thd", [5.0, 20.0, 38.0])
def test_force_is_alpha_times_eq23_eq24(thd):
    c = armed(alpha0=30.0)
    assert c.alpha == 30.0
    right = c.force(3.0, thd, RIGHT)
    left = c.force(20.0, -thd, LEFT)
    assert right == pytest.approx(30.0 * eq23(thd), rel=1e-12)
    assert left == pytest.approx(30.0 * eq24(-thd), rel=1e-12)
    # both falls pull upwards (+y), with the same magnitude: ~30 * 0.00065 * θ̇ N
    assert right > 0.0 and left > 0.0
    assert right == pytest.approx(left, rel=1e-12)
    assert right == pytest.approx(30 * 0.00065 * 1.001 * thd, rel=2e-3)   # l_w term is ~1e-4
    # the bracket the law runs (both laws, every branch) is Eq. (23) in a right fall, Eq. (24) in a left
    assert c.fall_bracket(thd) == pytest.approx(eq23(thd), rel=1e-12)
    assert c.fall_bracket(-thd) == pytest.approx(eq24(-thd), rel=1e-12)
    push = armed(alpha0=30.0, direction="push")
    assert push.force(3.0, thd, RIGHT) == pytest.approx(-right, rel=1e-12)


def test_force_bounded():
    c = armed(alpha0=1000.0, max_force=5.0)
    assert 1000 * eq23(38.0) > 5.0
    assert c.force(3.0, 38.0, RIGHT) == 5.0
    assert armed(alpha0=1000.0, max_force=5.0, direction="push").force(3.0, -38.0, LEFT) == -5.0


# ----------------------------------------------------------------------------------------------
# Eq. (25) on a scripted ξ sequence, with a yo-yo of J = 2 so that E = θ̇² and E_d = 1:
# θ̇ = (sqrt(0.5), 0, 1) at t = (1, 2, 4) gives ξ = V = ½(E - 1)² = (0.125, 0.5, 0).
# Gains α0 = 2, Kp = 1, Ki = 0.5, Kd = 0.25, ξ* = 0. By hand:
#   k=1: Δξ=0.125, Σ=0.125, derivative 0 (no Δξ_0)   -> term 0.125 + 0.0625            = 0.1875
#   k=2: Δξ=0.5,   Σ=0.625, (0.5-0.125)/1 = 0.375    -> term 0.5 + 0.09375 + 0.3125    = 0.90625
#   k=3: Δξ=0,     Σ=0.625, (0-0.5)/2 = -0.25        -> term 0 - 0.0625 + 0.3125       = 0.25
# incremental (outer sum as printed): α = 2.1875, 3.09375, 3.34375
# positional (no outer sum):          α = 2.1875, 2.90625, 2.25

J2 = replace(P, J=2.0)
SCRIPT = [(1.0, math.sqrt(0.5)), (2.0, 0.0), (4.0, 1.0)]


@pytest.mark.parametrize("form,expected", [
    ("incremental", [2.1875, 3.09375, 3.34375]),
    ("positional", [2.1875, 2.90625, 2.25]),
])
def test_alpha_law_scripted(form, expected):
    c = EnergyController(paper_cfg(alpha0=2.0, kp=1.0, ki=0.5, kd=0.25, E_d=1.0, pid_form=form), J2)
    got = [c.on_bottom(t, thd) for t, thd in SCRIPT]
    assert [g["V"] for g in got] == pytest.approx([0.125, 0.5, 0.0], abs=1e-15)
    assert [g["alpha"] for g in got] == pytest.approx(expected, abs=1e-12)
    assert c.alpha == pytest.approx(expected[-1])


def test_alpha_clamped_at_one_on_output_only():
    # Kd alone: ξ = 0.5, 0, 0.5 at t = 1, 2, 3 -> increments 0, -5, +5.
    # Raw α: 1, -4, 1; the clamp gives 1, 1, 1 and does not wind the sum (third stays 1, not 6).
    c = EnergyController(paper_cfg(alpha0=1.0, kp=0.0, ki=0.0, kd=10.0, E_d=1.0), J2)
    alphas = [c.on_bottom(t, thd)["alpha"] for t, thd in [(1.0, 0.0), (2.0, 1.0), (3.0, 0.0)]]
    assert alphas == [1.0, 1.0, 1.0]
    assert EnergyController(paper_cfg(alpha0=0.0), P).alpha == 1.0


def test_paper_gains_barely_move_alpha_in_si_units():
    # the documented observation: V is in J², ~1e-5 for a 10 % energy deficit at 0.047 J
    c = EnergyController(paper_cfg(), P)           # α0=30, Kp=30, Ki=0.1, Kd=5
    c.on_bottom(0.5, 39.5)
    out = c.on_bottom(1.45, 39.5 * math.sqrt(0.9))
    assert out["V"] == pytest.approx(0.5 * (0.1 * 0.5 * P.J * 39.5 ** 2) ** 2, rel=1e-9)
    assert 30.0 < out["alpha"] < 30.01


# ----------------------------------------------------------------------------------------------
# smoke: the controller on the analytic model, fed the TRUE state every 1 ms


def run_true_state(cfg, ctrl, duration, tick=1e-3):
    """Analytic model, hand in force mode, ``model.u_y = ctrl.force(true state)`` per tick.

    RK4 over each tick, re-stepped onto phase boundaries (as simulate does) so no step mixes
    phases. Bottoms (θ = θ_b + π/2) and apexes (θ̇ = 0) by linear interpolation in the step.
    """
    model = YoyoModel(cfg.model_params, cfg.model, replace(cfg.hand, mode="force"))
    sp = model.spool
    x = model.initial_state()
    t = 0.0
    bottoms, apexes, samples = [], [], []
    status = "ok"
    for _ in range(int(round(duration / tick))):
        model.u_y = ctrl.force(x[0], x[4], sp.phase(x[0])) if ctrl is not None else 0.0
        t_end = t + tick
        while t < t_end - 1e-12:
            h = t_end - t
            k = model.deriv(t, x)
            h, x1, _, _, _ = rk4_advance(model, t, x, k, h)     # lands on phase boundaries
            tb = sp.theta_bottom
            if (x[0] < tb) != (x1[0] < tb):
                s = (tb - x[0]) / (x1[0] - x[0])
                bottoms.append((t + s * h, x[4] + s * (x1[4] - x[4])))
                if ctrl is not None:
                    ctrl.on_bottom(*bottoms[-1])
            if (x[4] > 0.0) != (x1[4] > 0.0) and x[4] != 0.0:
                apexes.append((t + h, model.centre_position(x1)[1], sp.phase(x1[0])))
            t, x = t + h, x1
        samples.append((t, model.accelerations(t, x)[1]))
        if x[0] <= 0.0 or x[0] >= sp.theta_end:
            status = "rewound"
            break
        if apexes and apexes[-1][2] == TRANSITION:
            status = "dead"
            break
    return {"bottoms": np.array(bottoms), "apexes": apexes, "samples": np.array(samples),
            "status": status}


# Retuned for the servo-held hand (see control/energy.py, "Direction on a servo-held hand"):
# push, a softer holding servo so that the release at the transition is slow enough to overlap
# the high-tension part of the pulse, alpha0 large enough for the release gain to beat the
# spin friction (~7 % of E per half cycle), and E_d below the first bottom's energy so that an
# overshoot does not wind the yo-yo into the hand.
SMOKE = ["model.theta_s=held", "hand.kp=200", "hand.kd=5", "control.direction=push",
         "control.alpha0=100", "control.E_d=0.04", "control.law=paper", "control.xi=V",
         "control.pid_form=incremental", "control.kp=30", "control.ki=0.1", "control.kd=5"]


@pytest.mark.slow
def test_smoke_sustains_where_open_loop_decays():
    cfg = load_config(overrides=SMOKE)
    T = 30.0
    open_loop = run_true_state(cfg, None, T)
    closed = run_true_state(cfg, EnergyController(cfg.control, cfg.model_params), T)
    assert closed["status"] == "ok"
    w_open = np.abs(open_loop["bottoms"][:, 1])
    w = np.abs(closed["bottoms"][:, 1])
    # open loop: spin friction takes ~3.5 % of θ̇ per half cycle (and the soft servo's damping
    # more): it has lost more than half of θ̇ at its last bottom, or died at the bottom
    assert open_loop["status"] in ("ok", "dead")
    assert w_open[-1] < 0.5 * w_open[0]
    # closed loop: every bottom after the 3rd within 3 % of the mean, and no decay
    tail = w[3:]
    assert len(w) >= 28                         # ~0.95 s per half cycle, for all of the 30 s
    assert np.all(np.abs(tail / tail.mean() - 1.0) < 0.03)
    assert tail[-5:].mean() > 0.97 * tail[:5].mean()


# ----------------------------------------------------------------------------------------------
# the shaped law (the shipped default): push, smooth release, signed energy-deficit PI

THB = EnergyController(ControlConfig(), P).theta_bottom         # the virtual bottom angle


def shaped(**kw):
    return EnergyController(ControlConfig(**{"E_d": 0.05, **kw}), P)


def test_shaped_push_during_fall_zero_in_climb_and_apex():
    c = shaped(release_trigger="model")
    f = c.force(THB - 5.0, 30.0, RIGHT)
    assert f == pytest.approx(-c.alpha * eq23(30.0), rel=1e-12)        # downwards
    assert c.force(THB + 5.0, -30.0, LEFT) == pytest.approx(f, rel=1e-12)
    assert c.force(THB - 5.0, -30.0, RIGHT) == 0.0                     # right climb
    assert c.force(THB + 5.0, 30.0, LEFT) == 0.0                       # left climb
    assert c.force(THB - 5.0, 0.0, RIGHT) == 0.0                       # apex
    assert c.force(THB + 0.01, 30.0, TRANSITION) == 0.0                # just past the bottom


def test_shaped_model_release_is_a_smooth_fade_to_the_bottom():
    c = shaped(release_trigger="model", release_width=2.0)
    full = c.force(THB - 2.0, 30.0, RIGHT)
    d = np.linspace(2.0, 0.0, 41)
    f = np.array([c.force(THB - x, 30.0, RIGHT) for x in d])
    assert f[0] == pytest.approx(full) and f[-1] == 0.0
    assert np.all(np.diff(np.abs(f)) <= 1e-15)                         # monotone fade
    assert f[20] == pytest.approx(0.5 * full, rel=1e-9)                # raised cosine


def test_shaped_sensor_release_starts_at_the_pulse_onset_and_rearms():
    c = shaped(release_trigger="sensor", release_width=3.0, release_time=0.04)
    full = c.force(THB - 2.5, 30.0, RIGHT, t=1.0, onset=False)
    assert full < 0.0
    # an onset outside the armed window is ignored
    assert c.force(THB - 4.0, 30.0, RIGHT, t=1.0, onset=True) < 0.0
    f0 = c.force(THB - 2.5, 30.0, RIGHT, t=1.00, onset=True)            # the pulse begins
    assert f0 == pytest.approx(full)
    assert c.force(THB - 2.0, 30.0, RIGHT, t=1.02, onset=True) == pytest.approx(0.5 * full)
    assert c.force(THB - 1.0, 30.0, RIGHT, t=1.05, onset=False) == 0.0
    assert c.force(THB - 1.0, 30.0, RIGHT, t=1.10, onset=False) == 0.0  # stays released
    assert c.force(THB + 5.0, -30.0, LEFT, t=2.0) < 0.0                 # the next fall re-arms


def test_shaped_sensor_release_falls_back_to_the_model():
    c = shaped(release_trigger="sensor", release_time=0.04)
    assert c.force(THB - 2.0, 30.0, RIGHT, t=1.0) < 0.0
    f = c.force(THB - 0.5 * math.pi + 1e-6, 30.0, RIGHT, t=1.0)       # no onset seen
    assert f < 0.0
    assert c.force(THB - 0.1, 30.0, RIGHT, t=1.05) == 0.0


def test_deficit_pi_signed_and_E_d_ratio():
    c = EnergyController(ControlConfig(E_d_ratio=0.8, alpha0=100.0, kp=10.0, ki=1.0, kd=0.0), P)
    out = c.on_bottom(0.5, 40.0)
    E1 = 0.5 * P.J * 40.0 ** 2
    assert c.E_d == pytest.approx(0.8 * E1)
    xi1 = (0.8 * E1 - E1) / (0.8 * E1)                  # -0.25: above target
    assert out["xi"] == pytest.approx(xi1)
    assert c.alpha == pytest.approx(100.0 + 10.0 * xi1 + 1.0 * xi1)
    thd_low = math.sqrt(2 * 0.7 * E1 / P.J)             # below target: alpha rises
    a_before = c.alpha
    c.on_bottom(1.5, thd_low)
    assert c.alpha > a_before


def test_deficit_pi_antiwindup_at_alpha_one():
    c = EnergyController(ControlConfig(E_d=0.04, alpha0=1.0, kp=0.0, ki=100.0, kd=0.0), P)
    for k in range(5):                                   # far above the target: clamped at 1
        c.on_bottom(0.5 + k, 45.0)
    assert c.alpha == 1.0
    c.on_bottom(6.0, math.sqrt(2 * 0.04 * 0.99 / P.J))   # 1 % below: alpha leaves the clamp
    assert c.alpha == pytest.approx(1.0 + 100.0 * 0.01, rel=1e-6)


def test_deficit_is_clipped_at_the_limit_before_the_pi():
    """control.deficit_limit: a deficit above it acts on α as the limit itself (the PI's
    proportional and integral terms both see the clipped value); below it, and for any excess
    (a negative deficit), the law is unchanged."""
    def alpha_after(thd, limit):
        c = EnergyController(ControlConfig(E_d=0.04, alpha0=100.0, kp=300.0, ki=100.0, kd=0.0,
                                           deficit_limit=limit), P)
        out = c.on_bottom(0.5, thd)
        return c.alpha, out["xi"]

    def speed(deficit):                                  # θ̇ with E = (1 - deficit) E_d
        return math.sqrt(2 * 0.04 * (1.0 - deficit) / P.J)

    a, xi = alpha_after(speed(0.3), 0.1)
    assert xi == pytest.approx(0.1)
    assert a == pytest.approx(100.0 + (300.0 + 100.0) * 0.1)
    assert alpha_after(speed(0.3), 10.0)[0] == pytest.approx(100.0 + 400.0 * 0.3)
    for deficit in (0.05, -0.2):                         # under the limit, and above the target
        assert alpha_after(speed(deficit), 0.1)[0] == pytest.approx(alpha_after(speed(deficit), 10.0)[0])


def test_shaped_energy_gate_fades_out_once_E_reaches_E_d():
    """The paper's condition (push only while E < E_d), with the shaped law's smooth fade:
    E_d = 0.02 J is reached at θ̇ = sqrt(2 E_d / J) = 25.8 rad/s."""
    c = shaped(E_d=0.02, release_trigger="sensor", release_time=0.04)
    assert c.force(THB - 6.0, 20.0, RIGHT, t=1.00) < 0.0             # E = 0.012 J < E_d
    f0 = c.force(THB - 5.0, 30.0, RIGHT, t=1.01)                      # E = 0.027 J: fade starts
    assert f0 == pytest.approx(-c.alpha * eq23(30.0), rel=1e-12)
    assert c.force(THB - 4.5, 31.0, RIGHT, t=1.03) == pytest.approx(0.5 * f0)
    assert c.force(THB - 4.0, 32.0, RIGHT, t=1.06) == 0.0
    no_gate = shaped(E_d=0.02, release_trigger="sensor", energy_gate=False)
    assert no_gate.force(THB - 5.0, 30.0, RIGHT, t=1.01) < 0.0
    assert no_gate.force(THB - 4.0, 32.0, RIGHT, t=1.06) < 0.0


def test_startup_fit_sets_alpha_to_the_balance_the_decay_implies():
    """control.startup=fit: bottoms of a decay made by hand from E_k - E_k-1 = w α_k-1 -
    c E_k-1 with known w and c (α_k-1 the controller's own); at the first bottom at or below
    E_d, α is c E_d / w, the balance of that law at E_d; a decay of fewer than FIT_MIN half
    cycles leaves the PI as it is (integrate)."""
    def decay(startup, w, c_loss, E0):
        ctl = EnergyController(ControlConfig(E_d=0.04, alpha0=100.0, kp=300.0, ki=100.0, kd=0.0,
                                             startup=startup), P)
        E, t = E0, 0.5
        while True:
            out = ctl.on_bottom(t, math.sqrt(2.0 * E / P.J))
            if E <= 0.04:
                return ctl, out
            E = E + w * ctl.alpha - c_loss * E
            t += 1.0

    slow = dict(w=2e-5, c_loss=0.05, E0=0.07)
    ctl, out = decay("fit", **slow)
    assert len(ctl.history) > FIT_MIN                    # the decay gave the fit its half cycles
    assert ctl.alpha == pytest.approx(0.05 * 0.04 / 2e-5, rel=1e-9)
    assert out["alpha_fitted"] == pytest.approx(ctl.alpha, rel=1e-12)
    plain, _ = decay("integrate", **slow)
    assert abs(plain.alpha - ctl.alpha) > 1.0            # the integral alone lands elsewhere
    fast = dict(w=2e-5, c_loss=0.3, E0=0.06)             # a decay of fewer half cycles
    ctl, out = decay("fit", **fast)
    plain, _ = decay("integrate", **fast)
    assert len(ctl.history) <= FIT_MIN and "alpha_fitted" not in out
    assert ctl.alpha == plain.alpha


def test_startup_fit_leaves_out_the_pairs_across_a_missed_bottom():
    """A bottom reported not ``single`` (one or more missed before it) ends a pair of two half
    cycles, two pushes' work and two half cycles' losses: the fit leaves that pair out and
    still finds c E_d / w exactly from the others, where taking it as one half cycle would not."""
    w, c_loss, E_d = 2e-5, 0.05, 0.04

    def decay(missed_is_reported):
        ctl = EnergyController(ControlConfig(E_d=E_d, alpha0=100.0, kp=300.0, ki=100.0, kd=0.0,
                                             startup="fit"), P)
        E, t, single, k = 0.07, 0.5, True, 0
        while True:
            out = ctl.on_bottom(t, math.sqrt(2.0 * E / P.J), single or not missed_is_reported)
            if E <= E_d:
                return ctl, out
            E, t, single, k = E + w * ctl.alpha - c_loss * E, t + 1.0, True, k + 1
            if k == 3:                          # the 4th bottom is missed: two half cycles
                E, t, single = E + w * ctl.alpha - c_loss * E, t + 1.0, False

    ctl, out = decay(missed_is_reported=True)
    assert sum(not h["single"] for h in ctl.history) == 1
    assert len(ctl.history) - 1 >= FIT_MIN              # enough half cycles without that pair
    assert ctl.alpha == pytest.approx(c_loss * E_d / w, rel=1e-9)
    blind, _ = decay(missed_is_reported=False)          # the same bottoms, the pair taken as one
    assert abs(blind.alpha - c_loss * E_d / w) > 1.0
