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


def test_lone_far_pulses_are_rejected_while_the_model_tracks():
    """After a corrected bottom, a pulse mid-climb (well before the next bottom is due, a quarter
    turn or more from the model's bottom) is not a bottom: it is rejected and leaves the virtual
    yo-yo as it was, up to SPURIOUS_DOUBT in a row; the next one re-synchronises (a model that is
    really lost must still be found)."""
    from yoyo.observer.ilo import SPURIOUS_DOUBT

    cfg = load_config(overrides=["model.theta_s=held", "hand.mode=force"])
    obs = ImpulsiveLuenbergerObserver(cfg, expected_interval=0.95)
    twin = ImpulsiveLuenbergerObserver(cfg, expected_interval=0.95)     # sees no pulse
    t = 0.0

    def step_to(t_end):
        nonlocal t
        while t < t_end - 1e-12:
            t = round(t + 1e-3, 9)
            obs.step(t, 0.0)
            twin.step(t, 0.0)

    while obs.theta < obs.theta_bottom:                # the model's own first bottom
        step_to(t + 1e-3)
    assert obs.correct(t, 0.0).status == "corrected"
    assert twin.correct(t, 0.0).status == "corrected"
    step_to(t + 0.6 * 0.95)                            # well up the climb, before the next bottom
    for _ in range(SPURIOUS_DOUBT):
        upd = obs.correct(t, 0.0)
        assert upd.status == "rejected" and abs(upd.innovation[0]) > obs.gate
        step_to(t + 0.02)
    # the rejected pulses changed nothing (the correction rewinds and replays the same ticks)
    np.testing.assert_allclose(obs.x, twin.x, rtol=1e-9, atol=1e-12)
    assert obs.correct(t, 0.0).status == "resync"
    assert obs.theta == pytest.approx(obs.theta_bottom, abs=1e-9)
