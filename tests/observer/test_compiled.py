"""The compiled propagator (observer/analytic/compiled.py) against the Python model and an
independent reference.

Tolerances:

- Against the Python ``'rk4'`` path with the same step: fast.py performs the same IEEE-754 double
  operations in the same order (no fastmath, no FMA contraction), so the only admissible
  difference is a last-ulp difference of a libm sin/cos between CPython and LLVM. One ulp
  (1.1e-16 relative) entering each of ~10⁴ steps, amplified O(10²) by the flow over a few
  bounces, stays below 1e-10 relative; we allow that (in practice the results are identical).
- Against DOP853 at rtol 1e-13 (a different, adaptive, 8th-order integrator: independent of the
  fixed-step code): issue 2 item 7 asks for <= 1e-6 s in the bottom times; measured 7e-12 s
  (hand fixed) and 4e-9 s (hand force-driven) at the default 0.5 ms step.

No test looks at wall time.
"""

import math

import numpy as np
import pytest

from yoyo.config import load_config
from yoyo.observer.analytic.compiled import FastModel, simulate_fast
from yoyo.observer.analytic.dynamics import Phase, YoyoModel
from yoyo.observer.analytic.trajectory import simulate

ROUNDOFF = dict(rtol=1e-10, atol=1e-12)      # see the module doc
BOTTOM_TOL = 1e-6                            # s, issue 2 item 7


def models(*overrides):
    cfg = load_config(overrides=["model.theta_s=held", *overrides])
    return cfg, YoyoModel(cfg.model_params, cfg.model, cfg.hand), FastModel(cfg.model_params, cfg.model,
                                                                            cfg.hand)


def assert_same_events(fast_list, py_list, keys):
    assert len(fast_list) == len(py_list)
    for a, b in zip(fast_list, py_list):
        for k in keys:
            if isinstance(b[k], float):
                assert a[k] == pytest.approx(b[k], rel=1e-10, abs=1e-12), k
            else:
                assert a[k] == b[k], k


@pytest.mark.parametrize("overrides", [
    [],
    ["hand.mode=force"],
    ["model.variant=past"],
    ["model.left_length=paper"],
    ["model.switch=continuous", "hand.mode=force"],
    ["model.coupling=paper", "hand.mode=force"],
    ["model.theta_s=transition"],
    ["model.theta_s=transition", "hand.mode=force"],
    ["model.theta_s=transition", "yoyo.m=0.0731", "yoyo.r=0.0123", "yoyo.J=4.06e-5", "yoyo.l=0.128"],
])
def test_whole_run_equals_python_rk4(overrides):
    """Every sample, event and the status of simulate(method='rk4') with the same step, for each
    physics option that matters with θ_s held."""
    _, ym, fm = models(*overrides)
    dt, T = 2e-3, 3.2                        # three bottoms, an apex each side, all switches
    py = simulate(ym, T, method="rk4", dt=dt)
    tr = simulate_fast(fm, T, dt=dt)
    assert tr.x.shape == py.x.shape
    np.testing.assert_allclose(tr.t, py.t, **ROUNDOFF)
    np.testing.assert_allclose(tr.x, py.x, **ROUNDOFF)
    np.testing.assert_allclose(tr.tension, py.tension, **ROUNDOFF)
    np.testing.assert_allclose(tr.centre, py.centre, **ROUNDOFF)
    assert np.array_equal(tr.phase, py.phase)
    assert len(py.bottoms) >= 3 and len(py.apexes) >= 2
    assert_same_events(tr.bottoms, py.bottoms, ("t", "theta_dot", "tension", "peak_tension"))
    assert_same_events(tr.apexes, py.apexes, ("t", "y", "climb", "theta", "side"))
    assert_same_events(tr.switches, py.switches, ("t", "from", "to"))
    assert (tr.status, tr.reason) == (py.status, py.reason)


@pytest.mark.parametrize("overrides", [[], ["hand.mode=force"], ["model.theta_s=transition"]])
def test_tension_only_run_is_the_full_runs_tension_and_events(overrides):
    """simulate_fast(tension_only=True), the drop fit's force model, samples the same times and
    tensions bit for bit as the full recording, and has every event and the status."""
    _, _, fm = models(*overrides)
    full, light = simulate_fast(fm, 3.2, dt=2e-3), simulate_fast(fm, 3.2, dt=2e-3, tension_only=True)
    assert light.x is None and light.centre is None and light.phase is None
    assert np.array_equal(light.t, full.t) and np.array_equal(light.tension, full.tension)
    assert len(full.bottoms) >= 3
    for kind in ("bottoms", "apexes", "switches"):
        assert getattr(light, kind) == getattr(full, kind)
    assert (light.status, light.reason) == (full.status, full.reason)


def test_coupling_is_irrelevant_with_theta_s_held():
    """exact vs paper spin coupling differ only through θ̇_s, which is 0 with θ_s held."""
    _, _, exact = models()
    _, _, paper = models("model.coupling=paper")
    a, b = exact.simulate(2.0, dt=2e-3), paper.simulate(2.0, dt=2e-3)
    np.testing.assert_array_equal(a.x, b.x)


def test_deriv_and_tension_equal_the_python_model():
    """dx/dt and the string tension in each phase (pinned and by θ), both hand modes."""
    for mode in ("fixed", "force"):
        _, ym, fm = models(f"hand.mode={mode}")
        s = ym.spool
        for th in (0.3, s.theta_b - 1e-3, s.theta_b + 0.4, s.theta_bottom, s.theta_left + 2.0):
            x = [th, 0.0, 0.0, 2e-3, 35.0, 0.0, 0.0, -0.01]
            u = 0.2
            ym.u_y = u
            for phase in (None, Phase.RIGHT, Phase.TRANSITION, Phase.LEFT):
                np.testing.assert_allclose(fm.deriv(x, u, phase), ym.deriv(0.0, x, phase), **ROUNDOFF)
            assert fm.tension(x, u) == pytest.approx(ym.accelerations(0.0, x)[1], rel=1e-12)


@pytest.mark.parametrize("mode", ["fixed", "force"])
def test_swing_at_the_bottom_equals_the_python_model(mode):
    """theta_s = transition: dx/dt with the string angle swinging in the transition (θ_s, θ̇_s
    not 0), and the exit's reset, which keeps the kinetic energy (the swing's included)."""
    _, ym, fm = models("model.theta_s=transition", f"hand.mode={mode}")
    s = ym.spool
    ym.u_y = 0.2
    for th in (s.theta_b + 0.4, s.theta_bottom, s.theta_left - 0.3):
        x = [th, 0.03, 0.0, 2e-3, 60.0, 1.5, 0.0, -0.01]
        np.testing.assert_allclose(fm.deriv(x, 0.2, None), ym.deriv(0.0, x), **ROUNDOFF)
        assert ym.deriv(0.0, x)[5] != 0.0                     # θ_s accelerates in the transition
    x_out = [s.theta_b + 0.4, 0.0, 0.0, 2e-3, 60.0, 0.0, 0.0, -0.01]
    assert ym.deriv(0.0, [0.3] + x_out[1:])[5] == 0.0         # ... and is held in the fall
    xb = [s.theta_left - 1e-12, 0.04, 0.0, 2e-3, 60.0, -1.2, 0.0, -0.01]
    xa = ym.switch_velocity(0.0, xb, s.theta_left + 1e-12)
    assert xa[1] == xa[5] == 0.0
    assert ym.kinetic_energy(xa) == pytest.approx(ym.kinetic_energy(xb), rel=1e-12)


def test_force_hand_zero_order_hold_ticks_equal_python():
    """The observer's use: 1 kHz ticks, a different control pull held over each tick, across the
    first switch, bottom and switch. Python reference: simulate() tick by tick with model.u_y."""
    cfg, ym, fm = models("hand.mode=force")
    dt, tick, n = cfg.model.dt, 1e-3, 700
    u_seq = [-0.3 * math.sin(2 * math.pi * 3.0 * i * tick) for i in range(n)]
    x_py, ev_py = list(ym.initial_state()), []
    x_fast, ev_fast = fm.initial_state(), []
    t = 0.0
    for u in u_seq:
        ym.u_y = u
        tr = simulate(ym, tick, x0=x_py, t0=t, method="rk4", dt=dt)
        x_py = list(tr.x[-1])
        ev_py += [("switch", s["t"]) for s in tr.switches] + [("bottom", b["t"]) for b in tr.bottoms]
        ev_fast += [(e.kind, e.t) for e in fm.advance(x_fast, t, t + tick, u, dt)]
        np.testing.assert_allclose(x_fast, x_py, **ROUNDOFF)
        t += tick
    assert x_fast[3] != cfg.hand.y0                      # the hand did move
    kinds = [k for k, _ in sorted(ev_py, key=lambda e: e[1])]
    assert kinds == ["switch", "bottom", "switch"]
    ev_py.sort(key=lambda e: e[1])
    assert [k for k, _ in ev_fast] == kinds
    assert [t for _, t in ev_fast] == pytest.approx([t for _, t in ev_py], rel=1e-12)
    # one compiled call over the same ticks gives the same numbers
    x_zoh, ev = fm.propagate_zoh(fm.initial_state(), 0.0, tick, u_seq, dt)
    x_tick = fm.initial_state()
    for i, u in enumerate(u_seq):
        fm.advance(x_tick, i * tick, (i + 1) * tick, u, dt)
    np.testing.assert_array_equal(x_zoh, x_tick)
    assert [e.kind for e in ev] == ["switch", "bottom", "switch"]


@pytest.mark.slow
@pytest.mark.parametrize("mode", ["fixed", "force"])
def test_bottoms_against_dop853_over_ten_bounces(mode):
    """Issue 2 item 7: bottom times within 1e-6 s of DOP853 (rtol 1e-13) at the default step;
    the force hand is propagated as the observer does it, in 1 kHz ticks."""
    cfg, ym, fm = models(f"hand.mode={mode}")
    T = 10.3
    ref = simulate(ym, T, method="DOP853", rtol=1e-13, atol=1e-14)
    assert len(ref.bottoms) >= 10
    if mode == "fixed":
        bottoms = [b["t"] for b in simulate_fast(fm, T).bottoms]
    else:
        n = round(T / 1e-3)
        _, ev = fm.propagate_zoh(fm.initial_state(), 0.0, 1e-3, np.zeros(n))
        bottoms = [e.t for e in ev if e.kind == "bottom"]
    assert len(bottoms) == len(ref.bottoms)
    err = max(abs(a - b["t"]) for a, b in zip(bottoms[:10], ref.bottoms[:10]))
    assert err < BOTTOM_TOL


def test_stop_events_match_python():
    """A yo-yo thrown upwards rewinds fully; a strongly damped one dies at the bottom."""
    _, ym, fm = models()
    x0 = [1.0, 0.0, 0.0, 0.0, -60.0, 0.0, 0.0, 0.0]
    py, tr = simulate(ym, 1.0, x0=x0, method="rk4", dt=1e-3), simulate_fast(fm, 1.0, x0=x0, dt=1e-3)
    assert py.status == tr.status == "rewound" and py.reason == tr.reason
    assert tr.t[-1] == pytest.approx(py.t[-1], rel=1e-12)
    x, ev = fm.propagate(x0, 0.0, 1.0, 1e-3)
    assert ev[-1].kind == "stop" and ev[-1].data["status"] == "rewound"
    assert ev[-1].t == pytest.approx(py.t[-1], rel=1e-12)
    np.testing.assert_allclose(x, py.x[-1], **ROUNDOFF)

    _, ym, fm = models("yoyo.e=0.02")
    py, tr = simulate(ym, 6.0, method="rk4", dt=1e-3), simulate_fast(fm, 6.0, dt=1e-3)
    assert py.status == tr.status == "dead"
    assert tr.t[-1] == pytest.approx(py.t[-1], rel=1e-12)


def test_event_buffer_is_drained_over_long_calls():
    """A call spanning many events (more than the per-tick buffer holds) loses none."""
    _, _, fm = models()
    x, ev = fm.propagate(fm.initial_state(), 0.0, 12.0)
    ref = fm.simulate(12.0)
    assert len([e for e in ev if e.kind == "switch"]) == len(ref.switches) > 16
    assert [e.t for e in ev if e.kind == "bottom"] == pytest.approx([b["t"] for b in ref.bottoms])
    # the last state agrees with the whole-run propagation (same steps: no tick restarts here)
    np.testing.assert_allclose(x, ref.x[-1], **ROUNDOFF)


def test_bad_configuration_and_state_are_rejected():
    cfg = load_config()
    with pytest.raises(ValueError, match="model.theta_s"):
        FastModel(cfg.model_params, cfg.model, cfg.hand)
    _, _, fm = models()
    with pytest.raises(TypeError, match="float64 numpy array"):
        fm.advance([0.0] * 8, 0.0, 1e-3)
    with pytest.raises(ValueError, match="8-vector"):
        fm.propagate([0.0] * 4, 0.0, 1e-3)
