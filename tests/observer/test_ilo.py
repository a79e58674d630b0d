"""The impulsive Luenberger observer (paper §III)."""

import numpy as np
import pytest

from yoyo.config import load_config
from yoyo.observer.analytic.dynamics import YoyoModel
from yoyo.observer.analytic.linearize import flow_map, transition_matrix
from yoyo.observer.ilo.luenberger import ImpulsiveLuenbergerObserver, observer_gain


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
    cfg = load_config(overrides=["model.theta_s=held", "hand.mode=force", "observer.initial_interval=0.95"])
    obs = ImpulsiveLuenbergerObserver(cfg)
    t = 0.0
    for _ in range(200):                              # 0.2 s into the first fall: far from bottom
        t = round(t + 1e-3, 9)
        obs.step(t, 0.0)
    upd = obs.correct(t - 0.01, 0.0)
    assert upd.status == "resync"                     # no previous event: re-synchronise
    assert obs.theta == pytest.approx(obs.theta_bottom, abs=0.5)
    upd = obs.correct(t, 0.0)                         # 10 ms later: a double pulse, not a bottom
    assert upd.status == "rejected"
    assert obs.theta == pytest.approx(obs.theta_bottom, abs=0.5)


def test_lone_far_pulses_are_rejected_while_the_model_tracks():
    """After a corrected bottom, a pulse mid-climb (well before the next bottom is due, a quarter
    turn or more from the model's bottom) is not a bottom: it is rejected and leaves the virtual
    yo-yo as it was, up to observer.spurious_rejects in a row; the next one re-synchronises (a
    model that is really lost must still be found)."""
    cfg = load_config(overrides=["model.theta_s=held", "hand.mode=force", "observer.initial_interval=0.95"])
    obs = ImpulsiveLuenbergerObserver(cfg)
    twin = ImpulsiveLuenbergerObserver(cfg)                            # sees no pulse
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
    for _ in range(cfg.observer.spurious_rejects):
        upd = obs.correct(t, 0.0)
        assert upd.status == "rejected" and abs(upd.innovation[0]) > obs.gate
        step_to(t + 0.02)
    # the rejected pulses changed nothing (the correction rewinds and replays the same ticks)
    np.testing.assert_allclose(obs.x, twin.x, rtol=1e-9, atol=1e-12)
    assert obs.correct(t, 0.0).status == "resync"
    assert obs.theta == pytest.approx(obs.theta_bottom, abs=1e-9)


def _run_to_own_bottom(obs, t):
    """Step the virtual yo-yo (no pull) until it passes its own bottom; return the time."""
    while obs.theta < obs.theta_bottom:
        t = round(t + 1e-3, 9)
        obs.step(t, 0.0)
    return t


def test_model_bottoms_skip_the_jump_of_a_correction():
    """A re-synchronisation moves the virtual yo-yo from a quarter turn before its bottom onto
    it: the state jumps across θ_b + π/2 between two ticks, which is not the model passing its
    bottom. Counting such a jump made the observer's half cycle half the real one (and every
    bottom after it a 'gap'); only the model's own flow counts."""
    cfg = load_config(overrides=["model.theta_s=held", "hand.mode=force", "observer.initial_interval=0.95"])
    obs = ImpulsiveLuenbergerObserver(cfg)
    t = 0.0
    for _ in range(300):                              # 0.3 s into the first fall
        t = round(t + 1e-3, 9)
        obs.step(t, 0.0)
    assert obs.theta < obs.theta_bottom - 2.0
    t_jump = t
    assert obs.correct(t_jump, 0.0).status == "resync"
    for _ in range(50):
        t = round(t + 1e-3, 9)
        obs.step(t, 0.0)
    assert obs.theta > obs.theta_bottom               # on the far side of the bottom now
    assert obs.gaps.model_bottoms(0.0, t) == []
    # its own next bottom, after the climb from there, does count
    t_end = t + 1.5
    while t < t_end:
        t = round(t + 1e-3, 9)
        obs.step(t, 0.0)
    own = obs.gaps.model_bottoms(t_jump + 0.1, t)
    assert len(own) >= 1 and all(tc > t_jump + 0.1 for tc in own)


def test_half_cycle_sensitivity_matches_an_independent_integration():
    """dT/d ln|θ̇| of the virtual yo-yo's free half cycle (the compiled RK4 propagator) equals the
    same forward difference of two DOP853 runs of the Python model (rtol 1e-10): the event times
    of the two integrators agree to ~1e-8 s, against ΔT ~5 ms for 1% of speed, so 1e-4 relative.
    And it is physical: a faster yo-yo climbs higher (S > 0), and less than the half cycle itself
    (part of it, the turn round the axle, gets shorter with speed)."""
    from yoyo.observer.analytic.trajectory import simulate

    cfg = load_config(overrides=["model.theta_s=held", "hand.mode=force", "observer.initial_interval=0.95"])
    obs = ImpulsiveLuenbergerObserver(cfg)
    _run_to_own_bottom(obs, 0.0)
    speed = abs(obs.theta_dot)
    S = obs.half_cycle_sensitivity(speed)

    def half_cycle(v):
        x = list(obs.x)
        x[0], x[4], x[5] = obs.theta_bottom + 1e-6, v, 0.0
        traj = simulate(obs.model, 3.0, x0=x, method="DOP853", rtol=1e-10, atol=1e-12)
        return traj.bottoms[0]["t"]

    T0, T1 = half_cycle(speed), half_cycle(speed * 1.01)
    assert S == pytest.approx((T1 - T0) / 0.01, rel=1e-4)
    assert 0.0 < S < T0


def test_voted_speed_overrules_the_model_only_when_both_others_disagree():
    """The model's |θ̇| stands unless the pulse peak's speed and the last bottom's are both more
    than observer.outvote_margin from it on the same side; then the median of the three is taken."""
    cfg = load_config(overrides=["model.theta_s=held", "hand.mode=force"])
    obs = ImpulsiveLuenbergerObserver(cfg)
    p = cfg.model_params

    def peak(v):                                      # the pulse peak of speed v: m (g + r v²)
        return p.m * (p.g + p.r * v * v)

    assert obs.voted_speed(24.0, peak(30.0)) == pytest.approx(24.0)   # no last bottom yet
    obs.gaps.last_speed = 29.5
    assert obs.voted_speed(30.0, peak(30.9)) == pytest.approx(30.0)   # all agree
    assert obs.voted_speed(30.0, peak(60.0)) == pytest.approx(30.0)   # a snap: the peak alone
    assert obs.voted_speed(24.0, peak(20.0)) == pytest.approx(24.0)   # the two disagree in sign
    assert obs.voted_speed(24.0, peak(30.0)) == pytest.approx(29.5)   # both say faster: median
    edge = 29.5 / (1.0 + 0.999 * cfg.observer.outvote_margin)     # just inside the margin
    assert obs.voted_speed(edge, peak(30.0)) == pytest.approx(edge)


def test_half_cycle_is_numpys_median_bit_for_bit():
    """The gap tracker's half cycle (a median without numpy's array overhead) equals np.median
    exactly, for odd and even counts of kept intervals."""
    cfg = load_config(overrides=["observer.half_cycles_kept=7"])
    gaps = ImpulsiveLuenbergerObserver(cfg).gaps
    rng = np.random.default_rng(3)
    for _ in range(300):
        gaps.intervals.clear()
        for v in rng.uniform(0.3, 1.2, size=rng.integers(1, 8)):
            gaps.intervals.append(float(v))
        assert gaps.half_cycle == float(np.median(gaps.intervals))


def test_a_gain_placed_ahead_is_the_gain_placed_at_the_correction():
    """The observer places gains ahead, on the ticks near its bottom, for the Φ a correction there
    will use (keyed by Φ's bytes): the correction at the bottom then finds its gain placed, and
    it is bit for bit the gain placed for that Φ on the spot."""
    cfg = load_config(overrides=["model.theta_s=held", "hand.mode=force", "observer.initial_interval=0.95"])
    obs = ImpulsiveLuenbergerObserver(cfg)
    t = 0.0
    while not obs.gaps.model_bottoms(0.0, t):        # propagate past the model's first bottom
        t = round(t + 1e-3, 9)
        obs.step(t, 0.0)
    for _ in range(40):                              # the pulse is detected ~40 ms later
        t = round(t + 1e-3, 9)
        obs.step(t, 0.0)
    placed = dict(obs._gains)
    assert placed                                    # gains were placed ahead near the bottom
    t_event = obs.gaps.model_bottoms(0.0, t)[0] + 0.004      # the real bottom, 4 ms after the model's
    replay = obs._rewind_to(t_event)
    Phi_b = obs.Phi[np.ix_(obs.block, obs.block)]
    key = Phi_b.tobytes()
    assert key in placed                             # the correction's Φ had its gain placed ahead
    L = observer_gain(Phi_b, obs.C, obs.poles)
    assert np.array_equal(placed[key][0], L)
    assert np.array_equal(placed[key][1], Phi_b - L @ obs.C @ Phi_b)
    assert len(replay) > 30
