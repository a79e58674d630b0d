"""The observer's incremental, compiled propagation against the Python transition_matrix."""

import numpy as np
import pytest

from yoyo.config import load_config
from yoyo.observer.analytic.dynamics import YoyoModel
from yoyo.observer.analytic.linearize import flow_map, reduce, transition_matrix
from yoyo.observer.analytic.propagator import Propagator


def test_phi_and_state_match_the_python_transition_matrix():
    """Same partitions, same switches: Φ and the state agree with linearize.transition_matrix
    (Python model, whole interval) over a 1 s interval with two phase switches. The tolerance
    is the finite-difference Jacobians' (relative step 1e-6): 1e-5 of Φ's largest entry."""
    cfg = load_config(overrides=["model.theta_s=held", "hand.mode=force"])
    m = YoyoModel(cfg.model_params, cfg.model, cfg.hand)
    x0 = flow_map(m, m.initial_state(), 0.0, 0.3, dt=5e-4)
    n, T = 40, 1.0
    Phi_ref, x_ref = transition_matrix(m, x0, 0.3, T, n=n, dt=5e-4)
    prop = Propagator(m, partition=T / n, x0=x0, t0=0.3)
    t = 0.3
    switches = 0
    for _ in range(1000):                       # 1 ms ticks
        t = round(t + 1e-3, 12)
        switches += sum(ev.kind == "switch" for ev in prop.advance(t))
    assert switches == 2
    assert np.allclose(reduce(m, prop.x), reduce(m, x_ref), rtol=0, atol=1e-9)
    assert np.abs(prop.Phi - Phi_ref).max() < 1e-5 * np.abs(Phi_ref).max()


class _OnTheSpot(Propagator):
    """Every factor of Φ computed the moment the propagation reaches it (the code before the
    deferral did this)."""

    def _defer(self, fn, *args):
        node = super()._defer(fn, *args)
        node.get()
        return node


def _run(prop, t0, ticks, drain, u=0.05):
    t = t0
    prop.u = u
    for _ in range(ticks):
        t = round(t + 1e-3, 12)
        prop.advance(t)
        if drain:
            prop.drain()
    return t


def test_deferred_phi_is_bit_identical_to_phi_computed_on_the_spot():
    """Φ's factors computed one per tick (the observer's drain), all at the end, or each when
    reached give the same bits, over 1 s with two phase switches and a held pull; and a rewind
    (restore) to a mid-interval tick followed by the same ticks again gives them too."""
    cfg = load_config(overrides=["model.theta_s=held", "hand.mode=force"])
    m = YoyoModel(cfg.model_params, cfg.model, cfg.hand)
    x0 = flow_map(m, m.initial_state(), 0.0, 0.3, dt=5e-4)
    runs = {}
    for name, cls, drain in (("spot", _OnTheSpot, False), ("drained", Propagator, True),
                             ("at the end", Propagator, False)):
        prop = cls(m, partition=0.025, x0=x0, t0=0.3)
        _run(prop, 0.3, 1000, drain)
        runs[name] = (prop.Phi.copy(), prop.x.copy())
    assert all(np.array_equal(Phi, runs["spot"][0]) and np.array_equal(x, runs["spot"][1])
               for Phi, x in runs.values())

    prop = Propagator(m, partition=0.025, x0=x0, t0=0.3)
    t_mid = _run(prop, 0.3, 430, drain=True)
    saved = (prop.t, prop.x.copy(), prop.u, prop.Phi_node, prop.A_node, prop.t_piece, prop.t_edge)
    _run(prop, t_mid, 200, drain=False)                  # ticks that the rewind throws away
    prop.t, prop.x[:], prop.u = saved[0], saved[1], saved[2]
    prop.restore(saved[3], saved[4])
    prop.t_piece, prop.t_edge = saved[5], saved[6]
    _run(prop, t_mid, 570, drain=True)
    assert np.array_equal(prop.Phi, runs["spot"][0]) and np.array_equal(prop.x, runs["spot"][1])


def test_a_long_chain_of_deferred_factors_is_computed_without_recursion():
    """20 s without a correction and without draining (5 ms pieces: ~4000 deferred factors, more
    than Python's recursion limit allows as nested calls): Φ is computed, and equals the one
    drained tick by tick."""
    cfg = load_config(overrides=["model.theta_s=held", "hand.mode=force"])
    m = YoyoModel(cfg.model_params, cfg.model, cfg.hand)
    x0 = flow_map(m, m.initial_state(), 0.0, 0.3, dt=5e-4)
    lazy, drained = (Propagator(m, partition=0.005, x0=x0, t0=0.3) for _ in range(2))
    _run(lazy, 0.3, 20000, drain=False)
    _run(drained, 0.3, 20000, drain=True)
    assert len(lazy._pending) > 2000
    assert np.array_equal(lazy.Phi, drained.Phi)


def _one_by_one(prop, t_ends, us, seen):
    prop.u = us[0]
    for i, t in enumerate(t_ends):
        prop.advance(t)
        if i + 1 < len(t_ends):
            seen.append((prop.t, prop.x.copy(), prop.Phi_node, prop.t_piece, prop.t_edge))
            prop.u = us[i + 1]


def _in_one_call(prop, t_ends, us, seen):
    def on_tick(t, x, u):
        seen.append((t, x.copy(), prop.Phi_node, prop.t_piece, prop.t_edge))
        prop.u = u

    prop.u = us[0]
    prop.advance_ticks(t_ends, us, on_tick)


@pytest.mark.parametrize("theta_s", ["held", "transition"])
@pytest.mark.parametrize("start", ["fall", "rewinds"])
def test_the_replay_in_one_call_is_bit_identical_to_tick_by_tick(theta_s, start):
    """advance_ticks (the ILO's replay: one compiled call) against advance one tick at a time:
    the same state, time, Φ (bits), piece edges and per-tick records, over 0.6 s from an
    off-grid time (a rewind lands at the event time) with a pull that changes every tick,
    through two phase switches and the piece edges; and, where the yo-yo winds up fully on the
    way (a 'stop': the compiled call gives up), through the one-by-one fallback."""
    cfg = load_config(overrides=[f"model.theta_s={theta_s}", "hand.mode=force"])
    m = YoyoModel(cfg.model_params, cfg.model, cfg.hand)
    t0 = 0.3000137
    x0 = flow_map(m, m.initial_state(), 0.0, t0, dt=5e-4)
    if start == "rewinds":                       # climbing the last half turn: wound up in ~15 ms
        x0 = np.array(x0)
        x0[0], x0[4] = 0.5, -30.0
    t_ends = [round(0.301 + 1e-3 * k, 12) for k in range(600)]
    us = [0.3 * np.sin(0.05 * k) for k in range(600)]
    probe = Propagator(m, partition=0.023, x0=x0, t0=t0)
    stops = probe.fast.replay_unchecked(probe.x.copy(), t0, np.array(t_ends), np.array(us), probe.t_edge,
                                        0.023, probe.fast.dt) is None
    assert stops == (start == "rewinds")          # the case takes the path it is meant to test
    out = {}
    for name, fn in (("one by one", _one_by_one), ("one call", _in_one_call)):
        prop = Propagator(m, partition=0.023, x0=x0, t0=t0)
        seen: list = []
        fn(prop, t_ends, us, seen)
        out[name] = (prop, seen)
    (a, sa), (b, sb) = out["one by one"], out["one call"]
    assert a.t == b.t and np.array_equal(a.x, b.x) and np.array_equal(a.Phi, b.Phi)
    assert (a.t_piece, a.t_edge) == (b.t_piece, b.t_edge)
    assert len(sa) == len(sb) == 599
    for ra, rb in zip(sa, sb):
        assert ra[0] == rb[0] and np.array_equal(ra[1], rb[1]) and ra[3:] == rb[3:]
        assert np.array_equal(ra[2].get(), rb[2].get())


@pytest.mark.parametrize("overrides", [
    ["model.theta_s=held", "hand.mode=force"],
    ["model.theta_s=held", "hand.mode=fixed", "model.switch=continuous"],
    ["model.theta_s=transition", "hand.mode=force"],
])
def test_the_saltation_on_the_compiled_model_is_the_python_models(overrides):
    """The propagator's saltation matrices (the compiled model's reset and vector field, the
    Python model's friction) equal :func:`linearize.saltation` on the Python model, float for
    float, at every switch of a 3 s propagation, and at perturbed states beside them (the
    finite-difference columns' inputs are the reset's at other velocities)."""
    from yoyo.observer.analytic.linearize import saltation

    cfg = load_config(overrides=overrides)
    m = YoyoModel(cfg.model_params, cfg.model, cfg.hand)
    x0 = flow_map(m, m.initial_state(), 0.0, 0.3, dt=5e-4)
    prop = Propagator(m, partition=0.05, x0=x0, t0=0.3)
    prop.u = 0.3
    prop.fast.friction = 1.3 * m.params.e          # an on-line estimate: S keeps the model's own
    calls = []
    real = prop._saltation_times

    def spy(t, x_plus, boundary, direction, before, after, u, Phi):
        calls.append((t, list(x_plus), boundary, direction, before, after, u))
        return real(t, x_plus, boundary, direction, before, after, u, Phi)

    prop._saltation_times = spy
    t = 0.3
    for _ in range(3000):
        t = round(t + 1e-3, 12)
        prop.advance(t)
        prop.drain()
    assert np.all(np.isfinite(prop.Phi))            # every deferred factor computed
    assert len(calls) >= 4
    rng = np.random.default_rng(1)
    for t, x_plus, boundary, direction, before, after, u in calls:
        for scale in (0.0, 1e-4):
            x = np.array(x_plus)
            x[4:] *= 1.0 + scale * rng.standard_normal(4)
            m.u_y = u
            x_back = list(x)
            x_back[0] = boundary + direction * 1e-12
            x_minus = m.switch_velocity(t, x_back, boundary - direction * 1e-12)
            S_py = saltation(m, t, x_minus, boundary, direction, before, after)
            S_fast = real(t, list(x), boundary, direction, before, after, u, np.eye(len(S_py)))
            assert np.array_equal(S_py, S_fast)
    assert prop.fast.friction == 1.3 * m.params.e   # restored


def _jacobian_loop(prop, x, phase):
    """The central differences one deriv call at a time (the Python form the kernel replaced)."""
    idx, n = prop.idx, prop.idx.size
    A = np.empty((n, n))
    for j, i in enumerate(idx):
        h = 1e-6 * max(1.0, abs(x[i]))
        xp, xm = x.copy(), x.copy()
        xp[i] += h
        xm[i] -= h
        fp = prop.fast.deriv(xp, prop.u, phase)
        fm = prop.fast.deriv(xm, prop.u, phase)
        A[:n, j] = (fp[idx] - fm[idx]) / (2 * h)
    return A


@pytest.mark.parametrize("overrides", [["model.theta_s=held", "hand.mode=force"],
                                       ["model.theta_s=held", "hand.mode=fixed"],
                                       ["hand.mode=force", "model.theta_s=transition"]])
def test_the_compiled_jacobian_is_the_loop_over_the_vector_field(overrides):
    """Propagator.jacobian (one compiled call) against the loop over FastModel.deriv it replaced:
    the same bits, at states along 1.5 s of the yo-yo (the fall, the transition, the climb)
    with a pull held, in each phase they are in."""
    cfg = load_config(overrides=overrides)
    m = YoyoModel(cfg.model_params, cfg.model, cfg.hand)
    prop = Propagator(m, partition=0.01, x0=m.initial_state())
    prop.u = 0.37
    phases = set()
    for k in range(60):
        prop.advance(0.025 * (k + 1))
        x = prop.x.copy()
        phase = m.spool.phase(x[0])
        phases.add(phase)
        assert np.array_equal(prop.jacobian(x), _jacobian_loop(prop, x, phase))
    assert len(phases) == 3                      # every phase was met
