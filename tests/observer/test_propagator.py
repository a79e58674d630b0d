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
