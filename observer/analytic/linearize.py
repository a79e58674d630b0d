r"""Linearisation of the hybrid model for the ILO (paper §III-B, Eq. 18-21).

The ILO needs :math:`\Phi_k`, the state-transition matrix of the model over the interval between
two bottoms, :math:`\delta x(t_{k+1}) = \Phi_k\, \delta x(t_k)`. The paper builds it from ``n``
partitions of the interval (Eq. 21): on each partition the flow is linearised at its start,
:math:`\tilde A_i^T = e^{A(x_i) \Delta_i}`, and the partition matrices are multiplied. Across a
phase switch (θ crossing θ_b or θ_b + π) the product takes the saltation matrix

.. math::  S = D_R + \frac{(f^+ - D_R f^-)\, \nabla g^T}{\nabla g \cdot f^-},
           \qquad g(x) = \theta - \theta_B,

with :math:`D_R` the Jacobian of the velocity reset at the switch and :math:`f^\mp` the vector
fields just before and after. Everything works on the *reduced* state: the free coordinates of
the model and their rates (e.g. [θ, y_t, θ̇, ẏ_t] for θ_s held and a force-driven hand).

The flow Jacobian :math:`A = \partial f / \partial x` is taken by central differences of the
vector field with the phase pinned; tests check Φ against finite differences of the *flow map*
(whole re-simulations), an independent computation.
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import expm

from yoyo.observer.analytic.dynamics import Phase, YoyoModel
from yoyo.observer.analytic.trajectory import derivative, rk4_advance

__all__ = ["state_indices", "reduce", "expand", "flow_jacobian", "saltation", "transition_matrix",
           "flow_map", "flow_map_jacobian"]


def state_indices(model: YoyoModel) -> list[int]:
    """Indices of the reduced state in the 8-vector: the coordinates free in some phase
    (``model.reduced``), then their rates."""
    return list(model.reduced) + [4 + i for i in model.reduced]


def reduce(model: YoyoModel, x) -> np.ndarray:
    return np.array([x[i] for i in state_indices(model)], dtype=float)


def expand(model: YoyoModel, z, template) -> list[float]:
    """The 8-vector with the reduced components of ``template`` replaced by ``z``."""
    x = list(template)
    for i, v in zip(state_indices(model), z):
        x[i] = float(v)
    return x


def _steps(z: np.ndarray) -> np.ndarray:
    return 1e-6 * np.maximum(1.0, np.abs(z))


def flow_jacobian(model: YoyoModel, t: float, x, phase: Phase | None = None) -> np.ndarray:
    """A = ∂f/∂x of the reduced vector field at (t, x), by central differences, phase pinned."""
    idx = state_indices(model)
    phase = model.spool.phase(x[0]) if phase is None else phase
    z = reduce(model, x)
    h = _steps(z)
    A = np.empty((len(idx), len(idx)))
    for j in range(len(idx)):
        zp, zm = z.copy(), z.copy()
        zp[j] += h[j]
        zm[j] -= h[j]
        fp = derivative(model, t, expand(model, zp, x), phase)[0]
        fm = derivative(model, t, expand(model, zm, x), phase)[0]
        A[:, j] = [(fp[i] - fm[i]) / (2 * h[j]) for i in idx]
    return A


def _at_boundary(x, boundary: float, direction: float) -> list[float]:
    """x with θ just before the boundary (the reset takes it just after)."""
    xb = list(x)
    xb[0] = boundary - direction * 1e-12
    return xb


def saltation(model: YoyoModel, t: float, x_minus, boundary: float, direction: float,
              before: Phase, after: Phase, reset=None, field=None) -> np.ndarray:
    """Saltation matrix S of the switch at θ = ``boundary`` crossed in ``direction`` (±1).

    ``reset(x)`` (the state after the switch from the 8-vector x just before it) and
    ``field(x, phase)`` (dx/dt) are the Python model's by default; the observer's propagator
    passes its compiled model's, which give the same floats (``tests/observer/test_propagator.py``):
    a saltation matrix in ~33 µs instead of ~120 µs."""
    if reset is None:
        def reset(x):
            return model.switch_velocity(t, x, boundary + direction * 1e-12)
    if field is None:
        def field(x, phase):
            return derivative(model, t, x, phase)[0]
    idx = state_indices(model)
    z = reduce(model, x_minus)
    n = len(idx)
    DR = np.eye(n)
    h = _steps(z)
    for j in range(1, n):                # θ (column 0) only moves along the surface normal
        zp, zm = z.copy(), z.copy()
        zp[j] += h[j]
        zm[j] -= h[j]
        rp = reduce(model, reset(_at_boundary(expand(model, zp, x_minus), boundary, direction)))
        rm = reduce(model, reset(_at_boundary(expand(model, zm, x_minus), boundary, direction)))
        DR[:, j] = (rp - rm) / (2 * h[j])
        DR[0, j] = 0.0
    x_plus = reset(_at_boundary(x_minus, boundary, direction))
    f_minus = np.array([field(x_minus, before)[i] for i in idx])
    f_plus = np.array([field(x_plus, after)[i] for i in idx])
    grad = np.zeros(n)
    grad[0] = 1.0
    return DR + np.outer(f_plus - DR @ f_minus, grad) / (grad @ f_minus)


def transition_matrix(model: YoyoModel, x0, t0: float, duration: float, n: int = 20,
                      dt: float = 5e-4) -> tuple[np.ndarray, list[float]]:
    r"""Φ over [t0, t0 + duration] from ``n`` partitions (Eq. 21), with saltation at switches.

    Parameters
    ----------
    model : YoyoModel
        The model (its ``u_y`` is held constant over the interval).
    x0 : sequence of 8 floats
        State at t0.
    duration : float
        Interval length Δt_k [s].
    n : int
        Number of partitions; each partition uses :math:`e^{A(x_i)\Delta_i}` with A at its start.
    dt : float
        RK4 step of the reference trajectory [s].

    Returns
    -------
    (Phi, x_end)
        Φ on the reduced state (see :func:`state_indices`) and the propagated 8-vector.
    """
    idx = state_indices(model)
    Phi = np.eye(len(idx))
    t, x = t0, list(x0)
    k, _ = derivative(model, t, x)
    t_end = t0 + duration
    edges = [t0 + duration * (i + 1) / n for i in range(n)]
    for edge in edges:
        A = flow_jacobian(model, t, x)
        t_piece = t
        while t < edge - 1e-12:
            h, x, k, _, switch = rk4_advance(model, t, x, k, min(dt, edge - t))
            t += h
            if switch is not None:
                before, after, boundary, direction, x_minus = switch
                Phi = expm(A * (t - t_piece)) @ Phi
                Phi = saltation(model, t, x_minus, boundary, direction, before, after) @ Phi
                A = flow_jacobian(model, t, x)
                t_piece = t
        Phi = expm(A * (t - t_piece)) @ Phi
    assert abs(t - t_end) < 1e-9
    return Phi, x


def flow_map(model: YoyoModel, x0, t0: float, duration: float, dt: float = 5e-4) -> list[float]:
    """The state after ``duration`` by the fixed-step hybrid propagation (no recording)."""
    t, x = t0, list(x0)
    k, _ = derivative(model, t, x)
    t_end = t0 + duration
    while t < t_end - 1e-12:
        h, x, k, _, _ = rk4_advance(model, t, x, k, min(dt, t_end - t))
        t += h
    return x


def flow_map_jacobian(model: YoyoModel, x0, t0: float, duration: float, dt: float = 5e-4,
                      eps: float = 1e-6) -> np.ndarray:
    """∂x(t0+T)/∂x(t0) on the reduced state by central differences of whole re-simulations."""
    z = reduce(model, x0)
    n = len(z)
    J = np.empty((n, n))
    for j in range(n):
        h = eps * max(1.0, abs(z[j]))
        zp, zm = z.copy(), z.copy()
        zp[j] += h
        zm[j] -= h
        xp = flow_map(model, expand(model, zp, x0), t0, duration, dt)
        xm = flow_map(model, expand(model, zm, x0), t0, duration, dt)
        J[:, j] = (reduce(model, xp) - reduce(model, xm)) / (2 * h)
    return J

