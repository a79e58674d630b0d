"""The impulsive Luenberger observer (paper §III)."""

import numpy as np
import pytest

from yoyo.config import load_config
from yoyo.observer.ilo import ImpulsiveLuenbergerObserver, observer_gain
from yoyo.observer.linearize import flow_map, transition_matrix
from yoyo.observer.model import YoyoModel


def test_gain_places_the_eigenvalues():
    """eig(Φ - L C Φ) equals the requested poles (sorted, compared) on a real Φ_k."""
    cfg = load_config(overrides=["model.theta_s=held", "hand.mode=force"])
    m = YoyoModel(cfg.model_params, cfg.model, cfg.hand)
    x0 = flow_map(m, m.initial_state(), 0.0, 0.5)
    Phi, _ = transition_matrix(m, x0, 0.5, 0.95, n=20)
    block = Phi[np.ix_([0, 2], [0, 2])]            # (θ, θ̇)
    for C, poles in ((np.array([[1.0, 0.0]]), [0.3, 0.35]), (np.eye(2), [0.2, 0.25])):
        L = observer_gain(block, C, poles)
        eig = np.sort_complex(np.linalg.eigvals(block - L @ C @ block))
        assert np.allclose(eig, np.sort_complex(np.array(poles, dtype=complex)), atol=1e-8)


def test_far_event_resyncs():
    cfg = load_config(overrides=["model.theta_s=held", "hand.mode=force"])
    obs = ImpulsiveLuenbergerObserver(cfg, expected_interval=0.95)
    t = 0.0
    for _ in range(200):                              # 0.2 s into the first fall: far from bottom
        t = round(t + 1e-3, 9)
        obs.step(t, 0.0)
    upd = obs.correct(t - 0.01, 0.0)
    assert upd.status == "resync"                     # no previous event: re-synchronise
    assert obs.theta == pytest.approx(obs.theta_bottom, abs=0.5)
    upd = obs.correct(t, 0.0)                         # 10 ms later: a second pulse is spurious
    assert upd.status in ("rejected", "corrected")
    assert upd.status == "corrected" or obs.theta == pytest.approx(obs.theta_bottom, abs=0.5)
