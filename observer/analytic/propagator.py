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

Φ's factors are **deferred** (:class:`Deferred`): a piece's Jacobian, its ``expm`` and a switch's
saltation matrix are recorded with the inputs they need when the propagation reaches them, and
computed later, at most one per call of :meth:`Propagator.drain` (the observer drains once per
tick), or when :attr:`Propagator.Phi` is read. The same functions run on the same inputs and the
product keeps its order, so Φ is bit-identical to computing it on the spot; what moves is when
the work is done. An ILO correction replays ~70 ticks through a piece edge or two and often a
phase switch: before, that work (~2 ms, mostly the Python saltation matrix) fell on the tick of
the correction; now it is spread over the ticks after it (issue 20).
"""

from __future__ import annotations

from collections import deque

import numpy as np
from scipy.linalg import expm

from yoyo.observer.analytic import compiled_kernels as kn
from yoyo.observer.analytic.compiled import FastModel
from yoyo.observer.analytic.dynamics import Phase, YoyoModel
from yoyo.observer.analytic.linearize import saltation, state_indices

__all__ = ["Propagator", "Deferred"]


class Deferred:
    """A matrix computed when first asked for (:meth:`get`), from ``fn(*args)``; arguments that are
    themselves :class:`Deferred` are asked for first. Memoised: computed once, then its inputs are
    dropped."""

    __slots__ = ("fn", "args", "value")

    def __init__(self, fn, *args):
        self.fn, self.args, self.value = fn, args, None

    @classmethod
    def of(cls, value: np.ndarray) -> Deferred:
        """One that is already computed."""
        out = cls(None)
        out.value = value
        return out

    def get(self) -> np.ndarray:
        # iteratively, oldest first: a long gap without a correction chains hundreds of pieces
        stack = [self]
        while stack:
            node = stack[-1]
            if node.value is not None:
                stack.pop()
                continue
            waiting = [a for a in node.args if type(a) is Deferred and a.value is None]
            if waiting:
                stack.extend(waiting)
                continue
            stack.pop()
            node.value = node.fn(*[a.value if type(a) is Deferred else a for a in node.args])
            node.fn = node.args = None
        return self.value


def _expm_times(A: np.ndarray, duration: float, Phi: np.ndarray) -> np.ndarray:
    """A piece's factor times Φ so far: e^{A Δ} Φ."""
    return expm(A * duration) @ Phi


class Propagator:
    """Virtual state ``x`` (8-vector, numpy), time ``t``, input ``u`` and the running Φ.

    ``x`` is advanced in place. Φ and A are held as :class:`Deferred` (``Phi_node``,
    ``A_node``), only ever replaced by new ones (the observer's tick history keeps references to
    them); :attr:`Phi` and :attr:`A` compute them if they are not yet.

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
        self._pending: deque[Deferred] = deque()     # Φ's factors not yet computed, oldest first
        self.restart()

    # -- Φ ----------------------------------------------------------------------------------------

    @property
    def Phi(self) -> np.ndarray:
        """Φ of the interval since the last restart, up to the last closed piece (reduced state)."""
        return self.Phi_node.get()

    @property
    def A(self) -> np.ndarray:
        """The Jacobian of the open piece."""
        return self.A_node.get()

    def _defer(self, fn, *args) -> Deferred:
        node = Deferred(fn, *args)
        self._pending.append(node)
        return node

    def drain(self) -> None:
        """Compute the oldest deferred factor of Φ that is still pending (at most one)."""
        pending = self._pending
        while pending:
            node = pending.popleft()
            if node.value is None:
                node.get()
                return

    def restore(self, Phi_node: Deferred, A_node: Deferred) -> None:
        """Φ and A as a history tick kept them (a rewind); what was pending after it is dropped."""
        self.Phi_node, self.A_node = Phi_node, A_node
        self._pending.clear()
        self._pending.extend(n for n in (Phi_node, A_node) if n.value is None)

    def _defer_jacobian(self, x: np.ndarray) -> Deferred:
        return self._defer(self._jacobian_of, x.copy(), self.u, self.fast.friction)

    def _jacobian_of(self, x: np.ndarray, u: float, friction: float) -> np.ndarray:
        """:meth:`jacobian` with the input and the friction the propagation had when it got there."""
        u_now, e_now = self.u, self.fast.friction
        self.u, self.fast.friction = u, friction
        try:
            return self.jacobian(x)
        finally:
            self.u, self.fast.friction = u_now, e_now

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
        # the state columns in one compiled call: ~8x fewer Python calls than a loop over deriv,
        # the same floats (tests/observer/test_propagator.py)
        kn.jacobian(self.fast.P, np.ascontiguousarray(x, dtype=float), int(phase), float(self.u), idx, A)
        return A

    def restart(self) -> None:
        """Φ = I from now (after a correction)."""
        self.Phi_node = Deferred.of(np.eye(self.idx.size + (1 if self.friction_state else 0)))
        self.A_node = self._defer_jacobian(self.x)
        self.t_piece = self.t
        self.t_edge = self.t + self.partition

    def _close_piece(self, t: float) -> None:
        if t > self.t_piece:
            self.Phi_node = self._defer(_expm_times, self.A_node, t - self.t_piece, self.Phi_node)
        self.t_piece = t

    # -- propagation ------------------------------------------------------------------------------

    def advance(self, t_next: float) -> list:
        """Propagate to ``t_next`` with ``u`` held; returns the FastModel events on the way."""
        out = []
        advance, x, dt = self.fast.advance_unchecked, self.x, self.fast.dt
        while self.t < t_next - 1e-12:
            t_stop = min(t_next, self.t_edge)
            events = advance(x, self.t, t_stop, self.u, dt)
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
                self._next_piece(self.t, self.x)
        return out

    def _next_piece(self, t: float, x: np.ndarray) -> None:
        """A piece edge reached at (t, x): close the piece, linearise at x, set the next edge."""
        self._close_piece(t)
        self.A_node = self._defer_jacobian(x)
        self.t_edge = t + self.partition

    def advance_ticks(self, t_ends: list[float], us: list[float], on_tick) -> None:
        """:meth:`advance` to ``t_ends[i]`` with ``u = us[i]`` for each i in turn; after each but
        the last, ``on_tick(t, x, us[i + 1])`` with the time and state reached (x an array the
        caller may keep, not to be written), which must hold that next input (set :attr:`u`).
        The same values, factors and order as those calls one by one
        (``tests/observer/test_propagator.py``), with the RK4 steps of all of them in one
        compiled call: the ILO's replay of the ~70 ticks since a late-detected bottom (issue 20)."""
        fast = self.fast
        log = fast.replay_unchecked(self.x.copy(), self.t, np.array(t_ends), np.array(us),
                                    self.t_edge, self.partition, fast.dt)
        last = len(t_ends) - 1
        if log is None:                        # a stop on the way (rare): one call at a time
            for i, t in enumerate(t_ends):
                self.advance(t)
                if i < last:
                    on_tick(self.t, self.x.copy(), us[i + 1])
            return
        i = 0
        xs = log[:, 4:]
        times = log[:, 1].tolist()
        for j, kind in enumerate(log[:, 0].tolist()):
            if kind == kn.EV_TICK:
                if i < last:
                    on_tick(times[j], xs[j], us[i + 1])
                i += 1
            elif kind == kn.EV_EDGE:
                self.t = times[j]
                self._next_piece(self.t, xs[j])
            elif kind == kn.EV_SWITCH:
                self._switch(fast.event(log[j]))
        self.t = float(log[-1, 1])
        self.x[:] = log[-1, 4:]

    def _switch(self, ev) -> None:
        """Close the piece at the switch, take its saltation matrix, linearise anew."""
        spool = self.model.spool
        before, after = ev.data["before"], ev.data["after"]
        boundary = spool.theta_b if Phase.RIGHT in (before, after) else spool.theta_left
        direction = 1.0 if int(after) > int(before) else -1.0
        # the Python model holds the input of the last switch, as it did when S was made here
        # (the deferred S sets and restores its own); other users of the model see the same
        self.model.u_y = self.u
        self._close_piece(ev.t)
        self.Phi_node = self._defer(self._saltation_times, ev.t, list(ev.x), boundary, direction, before,
                                    after, self.u, self.Phi_node)
        self.A_node = self._defer_jacobian(np.array(ev.x))

    def _saltation_times(self, t: float, x_plus: list, boundary: float, direction: float, before: Phase,
                         after: Phase, u: float, Phi: np.ndarray) -> np.ndarray:
        """S Φ for the switch at (t, x⁺) crossed with the input u held.

        On the compiled model, with the Python model's own friction (the one S was always made
        with: an on-line estimate changes only the compiled model's), which gives the floats of
        the Python model's reset and vector field (~33 µs a switch instead of ~120 µs)."""
        fast = self.fast
        e_now, fast.friction = fast.friction, self.e0
        try:
            # the state just before the reset: the reset is undone by resetting back across
            x_back = list(x_plus)
            x_back[0] = boundary + direction * 1e-12
            x_minus = fast.switch_velocity(x_back, boundary - direction * 1e-12).tolist()
            S = saltation(self.model, t, x_minus, boundary, direction, before, after,
                          reset=lambda x: fast.switch_velocity(x, boundary + direction * 1e-12).tolist(),
                          field=lambda x, phase: fast.deriv(x, u, phase).tolist())
        finally:
            fast.friction = e_now
        if self.friction_state:          # the reset does not depend on e: S_aug = diag(S, 1)
            S = np.block([[S, np.zeros((S.shape[0], 1))], [np.zeros((1, S.shape[0])), np.ones((1, 1))]])
        return S @ Phi

    def tension(self) -> float:
        """Predicted string tension at the current state [N]."""
        return self.fast.tension_unchecked(self.x, self.u)
