r"""The observer's feed-forward propagation with Φ accumulation, on the compiled model.

Between two bottom events the ILO propagates its virtual yo-yo one control tick at a time with
the known input held (Eq. 13) and builds Φ_k of the interval on the way (Eq. 21): pieces of
length ``partition`` each contribute :math:`e^{A(x_i)\Delta_i}` with A the Jacobian of the flow
at the piece's start, and every phase switch inside contributes its saltation matrix
(:func:`yoyo.observer.analytic.linearize.saltation`). This is :func:`~yoyo.observer.analytic.linearize.
transition_matrix` done incrementally, with the state advanced by :class:`~yoyo.observer.analytic.compiled.
FastModel` (numba; ~1 µs per tick instead of ~150 µs for the Python model) and the Jacobian by
central differences of its compiled vector field. The Python model is kept for the (rare)
saltation matrices. ``tests/test_propagator.py`` checks Φ and the state against the Python
:func:`~yoyo.observer.analytic.linearize.transition_matrix`.
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import expm

from yoyo.observer.analytic.compiled import FastModel
from yoyo.observer.analytic.dynamics import Phase, YoyoModel
from yoyo.observer.analytic.linearize import saltation, state_indices

__all__ = ["Propagator"]


class Propagator:
    """Virtual state ``x`` (8-vector, numpy), time ``t``, input ``u`` and the running Φ.

    ``x`` is advanced in place; ``Phi`` and ``A`` are only ever replaced by new arrays (the
    observer's tick history keeps references to them).

    Parameters
    ----------
    model : YoyoModel
        θ_s held, hand fixed or force-driven (what :class:`FastModel` supports).
    partition : float
        Length of the Eq. (21) pieces [s].
    dt : float, optional
        Largest RK4 step [s] (default ``model`` config's ``dt``, 0.5 ms).
    """

    def __init__(self, model: YoyoModel, partition: float, x0, t0: float = 0.0,
                 dt: float = 5e-4, friction_state: bool = False):
        self.model = model
        self.fast = FastModel.from_model(model, dt)
        self.idx = np.array(state_indices(model))
        # optionally Φ also carries ρ = e / e_0, the spin friction relative to the model's
        # (a constant of the flow: its row is [0 ... 0 1]); see ImpulsiveLuenbergerObserver
        self.friction_state = friction_state
        self.e0 = model.params.e
        self.partition = partition
        self.x = np.array(x0, dtype=float)
        self.t = float(t0)
        self.u = 0.0
        self.restart()

    # -- Φ ----------------------------------------------------------------------------------------

    def jacobian(self, x: np.ndarray, phase: Phase | None = None) -> np.ndarray:
        """A = ∂f/∂x of the reduced vector field at x (central differences, phase pinned)."""
        idx = self.idx
        phase = self.model.spool.phase(x[0]) if phase is None else phase
        n = idx.size
        A = np.zeros((n + 1, n + 1)) if self.friction_state else np.empty((n, n))
        if self.friction_state and self.e0 > 0.0:
            e = self.fast.friction
            h = 1e-3 * self.e0
            self.fast.friction = e + h
            fp = self.fast.deriv(x, self.u, phase)
            self.fast.friction = e - h
            fm = self.fast.deriv(x, self.u, phase)
            self.fast.friction = e
            A[:n, n] = (fp[idx] - fm[idx]) / (2 * h) * self.e0       # per unit of ρ
        for j, i in enumerate(idx):
            h = 1e-6 * max(1.0, abs(x[i]))
            xp, xm = x.copy(), x.copy()
            xp[i] += h
            xm[i] -= h
            fp = self.fast.deriv(xp, self.u, phase)
            fm = self.fast.deriv(xm, self.u, phase)
            A[:n, j] = (fp[idx] - fm[idx]) / (2 * h)
        return A

    def restart(self) -> None:
        """Φ = I from now (after a correction)."""
        self.Phi = np.eye(self.idx.size + (1 if self.friction_state else 0))
        self.A = self.jacobian(self.x)
        self.t_piece = self.t
        self.t_edge = self.t + self.partition

    def _close_piece(self, t: float) -> None:
        if t > self.t_piece:
            self.Phi = expm(self.A * (t - self.t_piece)) @ self.Phi
        self.t_piece = t

    # -- propagation ------------------------------------------------------------------------------

    def advance(self, t_next: float) -> list:
        """Propagate to ``t_next`` with ``u`` held; returns the FastModel events on the way."""
        out = []
        while self.t < t_next - 1e-12:
            t_stop = min(t_next, self.t_edge)
            events = self.fast.advance(self.x, self.t, t_stop, self.u)
            for ev in events:
                if ev.kind == "switch":
                    self._switch(ev)
                elif ev.kind == "stop":
                    if ev.data["status"] == "rewound":
                        # wound up fully: the virtual yo-yo hits the hand and stops (no bounce)
                        self.x[0] = min(max(self.x[0], 0.0), self.model.spool.theta_end)
                        self.x[4] = 0.0
                    self.t = ev.t
                    break
            out.extend(events)
            if events and events[-1].kind == "stop":
                continue
            self.t = t_stop
            if self.t >= self.t_edge - 1e-12:
                self._close_piece(self.t)
                self.A = self.jacobian(self.x)
                self.t_edge = self.t + self.partition
        return out

    def _switch(self, ev) -> None:
        """Close the piece at the switch, apply its saltation matrix, linearise anew."""
        spool = self.model.spool
        before, after = ev.data["before"], ev.data["after"]
        boundary = spool.theta_b if Phase.RIGHT in (before, after) else spool.theta_left
        direction = 1.0 if int(after) > int(before) else -1.0
        # the state just before the reset: the reset is undone by resetting back across
        x_plus = list(ev.x)
        x_back = list(x_plus)
        x_back[0] = boundary + direction * 1e-12
        x_minus = self.model.switch_velocity(ev.t, x_back, boundary - direction * 1e-12)
        self.model.u_y = self.u
        self._close_piece(ev.t)
        S = saltation(self.model, ev.t, x_minus, boundary, direction, before, after)
        if self.friction_state:          # the reset does not depend on e: S_aug = diag(S, 1)
            S = np.block([[S, np.zeros((S.shape[0], 1))], [np.zeros((1, S.shape[0])), np.ones((1, 1))]])
        self.Phi = S @ self.Phi
        self.A = self.jacobian(np.array(x_plus))

    def tension(self) -> float:
        """Predicted string tension at the current state [N]."""
        return self.fast.tension(self.x, self.u)
