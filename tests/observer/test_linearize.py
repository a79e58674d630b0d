"""Φ (Eq. 21) against finite differences of the flow map (whole re-simulations)."""

import numpy as np
import pytest

from yoyo.config import load_config
from yoyo.observer.analytic.dynamics import YoyoModel
from yoyo.observer.analytic.linearize import (
    flow_jacobian,
    flow_map,
    flow_map_jacobian,
    reduce,
    transition_matrix,
)


@pytest.fixture(scope="module")
def model():
    cfg = load_config(overrides=["model.theta_s=held", "hand.mode=force"])
    return YoyoModel(cfg.model_params, cfg.model, cfg.hand)


def test_flow_jacobian_against_step_differences(model):
    """A by central differences of f, checked on the flow over one tiny step: x(h) ≈ x + h f,
    so (x(h; x0 + δ) - x(h; x0)) / δ ≈ I + h A to O(h²)."""
    x0 = flow_map(model, model.initial_state(), 0.0, 0.2)
    A = flow_jacobian(model, 0.2, x0)
    h = 1e-5
    J = flow_map_jacobian(model, x0, 0.2, h, dt=h)
    assert np.allclose((J - np.eye(4)) / h, A, rtol=1e-3, atol=1e-2 * np.abs(A).max())


def test_phi_converges_to_flow_map_jacobian_across_switches(model):
    """Over 1 s from mid-fall the interval contains two phase switches (saltation matrices).
    The partitioned product is first order in the partition length: quadrupling n must cut
    the error at least in half (measured: by 4x), and at n = 1600 it must be within 0.5% of the
    largest entry (measured 0.15% with the default hand servo, 300 N/m)."""
    x0 = flow_map(model, model.initial_state(), 0.0, 0.3)
    J = flow_map_jacobian(model, x0, 0.3, 1.0)
    errs = []
    for n in (400, 1600):
        Phi, x_end = transition_matrix(model, x0, 0.3, 1.0, n=n)
        errs.append(np.abs(Phi - J).max() / np.abs(J).max())
    assert errs[1] < 5e-3
    assert errs[1] < 0.5 * errs[0]
    assert np.allclose(reduce(model, x_end), reduce(model, flow_map(model, x0, 0.3, 1.0)))
    # a Φ without the saltation correction would be wrong by more than that
    assert np.abs(J[0, 0]) > 0.5
