"""The one-output pole placement against scipy.signal.place_poles: bit for bit, and the cases it
hands to scipy."""

import numpy as np
import pytest
from scipy.signal import place_poles

from yoyo.observer.ilo.placement import place


def _gain_or_error(fn, A, B, poles):
    try:
        return fn(A, B, poles)
    except (ValueError, np.linalg.LinAlgError) as exc:
        return type(exc)


@pytest.mark.parametrize("n, poles", [(2, [0.4, 0.45]), (2, [0.45, 0.4]), (3, [0.4, 0.45, 0.3])])
def test_gain_is_scipys_bit_for_bit(n, poles):
    """Random Φ over six decades of scale, C = e_1 (the observer's timing output): the gain equals
    scipy's exactly (the closed loop amplifies any rounding difference, so nothing less will do),
    and where scipy refuses the pair, so does this."""
    rng = np.random.default_rng(20 + n)
    poles = np.array(poles)
    C = np.eye(1, n)
    for _ in range(500):
        Phi = rng.normal(size=(n, n)) * 10.0 ** rng.uniform(-3, 3, size=(n, n))
        A, B = Phi.T, (C @ Phi).T
        ref = _gain_or_error(lambda *a: place_poles(*a).gain_matrix, A, B, poles)
        got = _gain_or_error(place, A, B, poles)
        if isinstance(ref, type):
            assert got is ref
        else:
            assert np.array_equal(got, ref)


def test_the_observers_own_phi():
    """Φ of the (θ, θ̇) block over a half cycle of TABLE II's yo-yo (its shape: θ advances with
    θ̇, θ̇ nearly kept) and a nearly singular one; on the first the poles are where they were
    asked (eig(A - B K) to 1e-12: round-off of a well-conditioned 2x2)."""
    poles = np.array([0.4, 0.45])
    for Phi in (np.array([[1.02, 0.41], [-0.03, 0.98]]), np.array([[1.0, 1e-9], [0.0, 1.0]])):
        A, B = Phi.T, (np.eye(1, 2) @ Phi).T
        K = place(A, B, poles)
        assert np.array_equal(K, place_poles(A, B, poles).gain_matrix)
    A, B = np.array([[1.02, 0.41], [-0.03, 0.98]]).T, np.array([[1.02], [0.41]])
    assert np.allclose(np.sort(np.linalg.eigvals(A - B @ place(A, B, poles)).real), poles, atol=1e-12)


def test_other_cases_go_to_scipy():
    """Two outputs, a repeated pole, a NaN, a zero B: what scipy does (a gain or its error)."""
    rng = np.random.default_rng(3)
    Phi = rng.normal(size=(2, 2))
    two = (Phi.T, Phi.T, np.array([0.4, 0.45]))
    assert np.array_equal(place(*two), place_poles(*two).gain_matrix)
    with pytest.raises(ValueError):
        place(Phi.T, Phi[:1].T, np.array([0.4, 0.4]))       # repeated more often than rank(B)
    with pytest.raises(ValueError):
        place(np.full((2, 2), np.nan), Phi[:1].T, np.array([0.4, 0.45]))
    with pytest.raises(ValueError):
        place(Phi.T, np.zeros((2, 1)), np.array([0.4, 0.45]))
