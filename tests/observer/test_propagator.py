"""The observer's incremental, compiled propagation against the Python transition_matrix."""

import numpy as np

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
