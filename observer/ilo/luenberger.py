r"""The impulsive Luenberger observer (paper §III, Eq. 10-21).

State and output (Eq. 11). The observer runs the analytic model with θ_s held (the paper's
Eq. 22 case) and the hand force-driven, so :math:`x = [\theta, y_t, \dot\theta, \dot y_t] \in
\mathbb{R}^4` and the input :math:`u \in \mathbb{R}` is the controller's pull on the hand beyond
the holding servo; the model's hand runs the same servo law as the robot's (both known to the
robot), so the virtual hand is as stable as the real one. At a bottom event the outputs are
θ and y_t (Eq. 11: y in R^2): the real yo-yo is at θ = θ_b + π/2 at the measured event time
(that is what "bottom" means, so the *timing* is the measurement), and y_t comes from the hand
encoder. The gain is placed on the (θ, θ̇) block of Φ_k; y_t is reset to the encoder.
``observer.measurement = 'timing+impulse'`` adds θ̇ from the pulse peak,
:math:`|\dot\theta| = \sqrt{(T_{peak}/m - g)/r}` (the closed form of the mid-transition tension).

Between events (Eq. 13) the model is propagated feed-forward, one control tick at a time, with
the known input (zero-order hold); Φ_k of the interval since the last correction is accumulated
on the way (Eq. 21: ``observer.partitions`` pieces of length Δt_{k-1}/n, each
:math:`e^{A(x_i)\Delta}`, with a saltation matrix at every phase switch; see
:mod:`yoyo.observer.analytic.linearize`). At an event (Eq. 10) the gain :math:`L_{k+1}` places the
eigenvalues of :math:`\Phi_k - L_{k+1} C \Phi_k` at ``observer.poles`` (by duality, pole
placement of :math:`(\Phi_k^T, (C\Phi_k)^T)` with :func:`scipy.signal.place_poles`, or its steps
for one output in :mod:`yoyo.observer.ilo.placement`), and
:math:`\hat x^+ = \hat x^- + L_{k+1}(y - C\hat x^-)`.

What the paper leaves open, decided here:

- **Late detection.** The detector reports a pulse only after it has seen it (tens of ms after
  the bottom). The observer keeps a short history of its ticks, corrects at the *measured*
  bottom time t_k, and replays the ticks since then with the inputs that were applied.
- **Model early or late.** θ is continuous through the phases, so the innovation
  θ_b + π/2 − θ̂(t_k) is meaningful on either side of the model's own bottom (negative when the
  model is late, positive when early); nothing else is needed while |innovation| < ``gate``.
- **Gating / re-synchronisation.** A pulse less than half a half cycle after the last accepted
  bottom is a double pulse (a string snapping taut after a slack) and is rejected. If
  |θ innovation| > ``observer.gate`` (default π/2: the model is more than a quarter turn off,
  outside the transition) the phase machine is *re-synchronised*: θ̂ = θ_b + π/2, with the speed
  of :meth:`GapTracker.resync_speed <yoyo.observer.ilo.gaps.GapTracker.resync_speed>`, and the
  sign the alternation of bottoms predicts (counting the half cycles since the last accepted
  bottom, so that missed bottoms do not flip it); Φ restarts.
- **A lone far pulse.** When the last bottom was corrected (the model tracks) and a pulse comes
  a quarter turn or more from the model's bottom before the next bottom is due, it is rejected
  as not a bottom (a knock on the string), up to ``observer.spurious_rejects`` in a row; the
  next one re-synchronises.
- **Missed bottoms.** The model runs on through its own bottoms; the half cycles since the last
  accepted bottom give the count of missed bottoms. Φ over several half cycles is not used:
  through the phase switches of two or more bottoms it swings too much from event to event for
  a gain. Instead the event sets θ̂ to the measured angle and corrects the model's |θ̇| from
  the drift, the timing and the vote of the pulse peak and the last bottom
  (:mod:`yoyo.observer.ilo.gaps`).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field, replace
from typing import NamedTuple

import numpy as np

from yoyo.config import Config
from yoyo.observer.analytic.dynamics import STATE_NAMES, Phase, YoyoModel, propagated
from yoyo.observer.analytic.linearize import state_indices
from yoyo.observer.analytic.propagator import Deferred, Propagator
from yoyo.observer.ilo.gaps import GapTracker, peak_speed
from yoyo.observer.ilo.placement import place

__all__ = ["ImpulsiveLuenbergerObserver", "ObserverUpdate", "observer_gain", "THETA", "Y_T",
           "THETA_DOT"]

#: Positions in the model's 8-vector state (:data:`~yoyo.observer.analytic.dynamics.STATE_NAMES`).
THETA, Y_T, THETA_DOT = (STATE_NAMES.index(name) for name in ("theta", "y_t", "theta_dot"))


def observer_gain(Phi: np.ndarray, C: np.ndarray, poles) -> np.ndarray:
    """L with eig(Φ - L C Φ) = poles (duality: place the poles of (Φᵀ, (CΦ)ᵀ)).

    Parameters
    ----------
    Phi : (n, n) array
        Transition matrix of the error over the interval.
    C : (p, n) array
        Output matrix.
    poles : sequence of n floats
        Desired eigenvalues, inside the unit circle; a value may repeat at most p times.

    Returns
    -------
    L : (n, p) array
    """
    return place(Phi.T, (C @ Phi).T, np.asarray(poles, dtype=float)).T


@dataclass
class ObserverUpdate:
    """One bottom event as the observer handled it."""

    k: int
    t_event: float
    t_detected: float
    status: str                        # 'corrected' | 'resync' | 'rejected'
    innovation: list = field(default_factory=list)
    gain: list = field(default_factory=list)
    #: Φ - L C Φ on the block with the placed gain (None if none was placed); see :meth:`eigenvalues`
    closed_loop: np.ndarray | None = None
    theta_dot_before: float = math.nan
    theta_dot_after: float = math.nan
    interval: float = math.nan
    friction: float = math.nan          # the estimated spin friction e [N s/rad], if estimated
    missed: int = 0                     # bottoms missed since the last accepted one (counted)

    def as_dict(self) -> dict:
        return {k: v for k, v in self.__dict__.items()}

    def eigenvalues(self) -> list:
        """eig(Φ - L C Φ) of the placed gain, by modulus then angle ([] if none was placed).
        Computed when asked, not on the tick of the correction (they should be the poles)."""
        if self.closed_loop is None:
            return []
        return sorted(np.linalg.eigvals(self.closed_loop).tolist(), key=lambda v: (abs(v), np.angle(v)))


@dataclass
class EventDecision:
    """What the gate decided for one event's (θ, θ̇[, ρ]) block."""

    status: str                         # 'corrected' | 'resync' | 'rejected'
    block: np.ndarray                   # the block after the event (the predicted one if rejected)
    missed: int = 0                     # bottoms missed since the last accepted one (counted)
    gain: list = field(default_factory=list)           # L of Eq. (10), if placed
    closed_loop: np.ndarray | None = None               # Φ - L C Φ, if placed
    doubted: bool = False               # rejected as a lone far pulse (not a bottom)


class _Tick(NamedTuple):
    """One control tick of the history (made with ``_new_tuple``, never changed)."""

    t: float
    x: np.ndarray
    u: float
    Phi: Deferred
    A: Deferred
    t_piece: float
    t_edge: float
    seg: int            # the accepted corrections before this tick: the flow is continuous within one


#: ``_Tick(...)`` as ``_new_tuple(_Tick, (...))``: without the NamedTuple's own ``__new__`` (a
#: Python function), for the one record per tick and the ~70 of a correction's replay (issue 20)
_new_tuple = tuple.__new__


class ImpulsiveLuenbergerObserver:
    """The ILO: a virtual yo-yo propagated tick by tick and corrected at bottom events.

    Parameters
    ----------
    cfg : Config
        ``model.*`` and ``model.params.*`` (what the observer believes), ``observer.*``
        (poles, partitions, measurement, the gap keys), ``hand.*`` (rest height),
        ``run.control_rate`` (the rate of :meth:`step`).
    x0 : sequence of 8 floats, optional
        Initial virtual state (default: fully wound, at rest, hand at ``hand.y0``).
    t0 : float
        Initial time [s].
    gate : float, optional
        θ innovation beyond which an event is implausible [rad] (default ``observer.gate``).
    history : float
        Time of ticks kept for the late-detection replay and the missed-bottom correction [s]
        (``history x run.control_rate`` ticks; it must reach back over the bottoms missed in a
        row: the model's own bottoms in the gap give its half cycle before one was measured).
    hand : HandConfig, optional
        The robot's hand as the closed loop runs it (default ``cfg.hand``).
    """

    def __init__(self, cfg: Config, x0=None, t0: float = 0.0, gate: float | None = None,
                 history: float = 6.0, hand=None):
        mcfg = propagated(cfg.model)
        # the model's hand runs the robot's own holding servo on the model's hand; the input u
        # given per tick is the controller's pull beyond holding (the robot knows both)
        hand = replace(cfg.hand if hand is None else hand, mode="force")
        self.model = YoyoModel(cfg.model_params, mcfg, hand)
        self.params = cfg.model_params
        self.idx = state_indices(self.model)           # [θ, y_t, θ̇, ẏ_t] in the 8-vector
        self.impulse = cfg.observer.measurement == "timing+impulse"
        # the error that matters is the yo-yo's (θ, θ̇): the hand modes are the robot's own
        # servo loop, stable and measured (encoder), so the gain is placed on the (θ, θ̇) block
        # of Φ and y_t is reset to the encoder at each event.
        self.block = [self.idx.index(THETA), self.idx.index(THETA_DOT)]
        self.hand_slot = self.idx.index(Y_T)            # y_t in the reduced state
        self.C = np.array([[1.0, 0.0], [0.0, 1.0]]) if self.impulse else np.array([[1.0, 0.0]])
        self.poles = list(cfg.observer.poles)
        # optional third state: ρ = e / e_0, the spin friction the model uses relative to what it
        # believes (observer.estimate_friction): a constant of the flow, corrected at events
        self.estimate_friction = cfg.observer.estimate_friction and self.model.params.e > 0.0
        if self.estimate_friction:
            self.block = self.block + [len(self.idx)]
            self.C = np.hstack([self.C, np.zeros((self.C.shape[0], 1))])
            self.poles = self.poles + [cfg.observer.friction_pole]
        self.partitions = cfg.observer.partitions
        self.gate = cfg.observer.gate if gate is None else gate
        self.plausible_speed = cfg.observer.plausible_speed
        self.spurious_rejects = cfg.observer.spurious_rejects
        self.theta_bottom = self.model.spool.theta_bottom
        x0 = self.model.initial_state() if x0 is None else x0
        self.prop = Propagator(self.model, cfg.observer.initial_interval / self.partitions, x0, t0,
                               dt=cfg.model.dt, friction_state=self.estimate_friction)
        self.history: deque[_Tick] = deque(maxlen=max(4, int(history * cfg.run.control_rate)))
        self.gaps = GapTracker(cfg.observer, self.model, self.prop, self.history, t0)
        self.updates: list[ObserverUpdate] = []
        self._tracking = False          # the last accepted bottom was corrected, not resynced
        self._doubted = 0               # far pulses rejected in a row since the last bottom
        self._seg = 0                   # accepted corrections so far (the history's segments)
        # gains placed ahead, while the virtual yo-yo is near its bottom, for the Φ a correction
        # there will use: keyed by that Φ block's bytes, so a hit is the same function of the
        # same numbers (bit-identical), only computed on an earlier tick (issue 20)
        self._gains: dict[bytes, tuple | None] = {}
        self._ahead_node: Deferred | None = None
        # a correction places a gain only within the gate of the bottom (else it resyncs): place
        # ahead for the Φ current while |θ - θ_bottom| is within the gate and half a radian
        self._near_bottom = self.gate + 0.5
        #: the virtual state the last accepted correction set, at its event time
        self.corrected_state: np.ndarray | None = None

    # -- propagation (observer.propagator: compiled model, incremental Φ) -----------------------

    @property
    def t(self) -> float:
        return self.prop.t

    @property
    def x(self) -> np.ndarray:
        """The virtual state (8-vector, model.STATE_NAMES); writable in place."""
        return self.prop.x

    @property
    def Phi(self) -> np.ndarray:
        """Φ of the interval since the last correction, reduced state (Eq. 21)."""
        return self.prop.Phi

    @property
    def tension(self) -> float:
        """Predicted string tension at the hand [N]."""
        return self.prop.tension()

    def _apply(self, u: float) -> None:
        """Record the current tick and hold input u from now on."""
        p = self.prop
        self._record(p.t, p.x.copy(), u)

    def _record(self, t: float, x: np.ndarray, u: float) -> None:
        """Record the tick at (t, x) (x kept as it is) and hold u from now on; the replay's
        ticks come here directly (:meth:`Propagator.advance_ticks`)."""
        p = self.prop
        # Φ and A are replaced, never modified in place, by the propagator: references suffice
        self.history.append(_new_tuple(_Tick, (t, x, u, p.Phi_node, p.A_node, p.t_piece, p.t_edge,
                                               self._seg)))
        p.u = u

    def step(self, t_next: float, u: float) -> None:
        """Advance the virtual yo-yo to ``t_next`` with the pull ``u`` [N] held; compute one of
        Φ's deferred factors (:meth:`Propagator.drain`)."""
        self._apply(u)
        p = self.prop
        p.advance(t_next)
        p.drain()
        node = p.Phi_node
        if node is not self._ahead_node and node.value is not None \
                and abs(p.x.item(THETA) - self.theta_bottom) < self._near_bottom:
            self._ahead_node = node              # at most one gain per tick, as drain does
            self._gain(node.value)

    def reinitialise(self, x) -> None:
        """Set the virtual state (e.g. the initial guess) and restart Φ."""
        self.prop.x[:] = x
        self._restart()

    def _restart(self) -> None:
        """Φ = I from now; the gains placed for the last interval's Φ go (they stay right, a gain
        being a function of Φ alone, but are not asked for again: this bounds them)."""
        self.prop.restart()
        self._gains.clear()

    # -- correction -----------------------------------------------------------------------------

    def _rewind_to(self, t_event: float) -> list[_Tick]:
        """Restore the state at t_event from the history; return the ticks to replay after it."""
        h = self.history
        later: list[_Tick] = []
        while len(h) > 1 and h[-1].t > t_event:
            later.append(h.pop())
        later.reverse()
        tick = h.pop()
        p = self.prop
        p.t, p.x[:], p.u = tick.t, tick.x, tick.u
        p.restore(tick.Phi, tick.A)
        p.t_piece, p.t_edge = tick.t_piece, tick.t_edge
        if t_event > p.t:
            p.advance(t_event)
        return later

    def theta_at(self, t: float) -> tuple[float, float]:
        """(θ̂, θ̂̇) of the virtual yo-yo at a recent past time t, from the tick history."""
        ticks = self.history
        if not ticks or t >= self.t:
            return self.x[THETA], self.x[THETA_DOT]
        prev = None
        for tick in reversed(ticks):
            if tick.t <= t:
                nxt = prev if prev is not None else _Tick(self.t, self.x, 0.0, None, None, 0.0, 0.0,
                                                          self._seg)
                w = (t - tick.t) / (nxt.t - tick.t) if nxt.t > tick.t else 0.0
                return (tick.x[THETA] + w * (nxt.x[THETA] - tick.x[THETA]),
                        tick.x[THETA_DOT] + w * (nxt.x[THETA_DOT] - tick.x[THETA_DOT]))
            prev = tick
        return ticks[0].x[THETA], ticks[0].x[THETA_DOT]

    def correct(self, t_event: float, y_t: float, peak_tension: float | None = None,
                t_detected: float | None = None, theta_measured: float | None = None,
                theta_dot_measured: float | None = None) -> ObserverUpdate:
        """Apply the impulsive correction for a bottom measured at ``t_event``.

        Parameters
        ----------
        t_event : float
            Measured bottom time [s] (<= the current time).
        y_t : float
            Hand height from the encoder at t_event [m].
        peak_tension : float, optional
            Pulse peak [N] (used with ``timing+impulse``).
        t_detected : float, optional
            When the detector fired [s] (default: now).
        theta_measured : float, optional
            The angle the real yo-yo had at t_event [rad]. Default θ_b + π/2 (the bottom). The
            closed loop passes θ̂ at the time the *same detector* finds in the observer's own
            predicted tension: detector biases (pulse asymmetry, sensor lag, the hand's own
            force steps) then cancel between measurement and prediction.
        theta_dot_measured : float, optional
            θ̇ from the pulse (``timing+impulse``); default from ``peak_tension`` by the closed
            form m (g + r θ̇²).
        """
        t_now = self.t
        t_detected = t_now if t_detected is None else t_detected
        t_event = min(t_event, t_now)
        replay = self._rewind_to(t_event)
        last = self.gaps.last_event_t
        interval = t_event - last if last is not None else math.nan
        z = np.array([self.x[i] for i in self.idx] + ([self.rho] if self.estimate_friction else []))
        zb = z[self.block]
        y = self._output(zb, theta_measured, peak_tension, theta_dot_measured)
        innov = y - self.C @ zb
        decision = self._decide(t_event, zb, innov, peak_tension)
        if decision.doubted:
            self._doubted += 1
        upd = ObserverUpdate(k=len(self.updates), t_event=t_event, t_detected=t_detected,
                             status=decision.status, innovation=innov.tolist(), gain=decision.gain,
                             closed_loop=decision.closed_loop, theta_dot_before=zb[1],
                             interval=interval, missed=decision.missed)
        z[self.block] = decision.block
        z[self.hand_slot] = y_t                      # hand height from the encoder
        if upd.status != "rejected":
            self._accept(upd, z)
            self.corrected_state = self.x.copy()
        upd.theta_dot_after = float(self.x[THETA_DOT])
        self.updates.append(upd)
        # the ticks since t_event, with their inputs (one compiled call for their RK4 steps)
        self.prop.advance_ticks([tick.t for tick in replay] + [t_now],
                                [self.prop.u] + [tick.u for tick in replay], self._record)
        return upd

    def _output(self, zb: np.ndarray, theta_measured: float | None, peak_tension: float | None,
                theta_dot_measured: float | None) -> np.ndarray:
        """The measured output y of Eq. (11): θ at the event, and θ̇ with ``timing+impulse``."""
        y = [self.theta_bottom if theta_measured is None else theta_measured]
        if self.impulse:
            p = self.params
            if theta_dot_measured is not None:
                mag = abs(theta_dot_measured)
            elif peak_tension:
                mag = math.sqrt(max(peak_tension / p.m - p.g, 0.0) / p.r)
            else:
                mag = abs(zb[1])
            y.append(math.copysign(mag, zb[1]))
        return np.array(y)

    def _decide(self, t_event: float, zb: np.ndarray, innov: np.ndarray,
                peak_tension: float | None) -> EventDecision:
        """The gated correction of the block zb = (θ, θ̇[, ρ]) for an event at t_event [s] with
        the innovation ``innov`` (y - C zb): Eq. (10), a re-synchronisation, or none."""
        gaps = self.gaps
        last = gaps.last_event_t
        expected = gaps.half_cycle or self.prop.partition * self.partitions
        if last is not None and t_event - last < 0.5 * expected:
            # less than half a half cycle after the last bottom: a double pulse, not a bottom
            return EventDecision("rejected", zb)
        peak = peak_speed(self.params, peak_tension)
        implausible = peak is not None and abs(zb[1]) < self.plausible_speed * peak
        far = abs(innov[0]) > self.gate
        half_cycles = gaps.half_cycles_since(t_event)
        missed = half_cycles - 1 if last is not None else 0
        if far or half_cycles > 1 or implausible:
            # a quarter turn off, bottoms missed since the last one (the linearisation over the
            # interval does not hold), or a model far too slow for the pulse it should make (it
            # sits near its bottom, where a small θ innovation says nothing): re-synchronise
            # (unless it is a lone pulse that a tracking model says is not a bottom)
            if far and half_cycles == 1 and self._tracking and self._doubted < self.spurious_rejects:
                # the last bottom was corrected and this pulse comes before the next one is due,
                # a quarter turn or more away from where the model has its bottom: a pulse that
                # is not a bottom (a knock on the string), unless the next ones say so too
                return EventDecision("rejected", zb, missed, doubted=True)
            if half_cycles > 1 and not (far or implausible):
                # bottoms were missed but the model, which ran through them by itself, has its
                # bottom within the gate: take the measured bottom angle and the model's speed as
                # the gap corrects it. (A gain placed with Φ over the last half cycle or over the
                # whole gap gave errors of 5-60% after a gap, where the model alone is within ~3%.)
                speed = gaps.gap_speed(zb[1], innov[0], half_cycles, missed, peak_tension)
                return EventDecision("corrected", np.array([zb[0] + innov[0], speed] + list(zb[2:])),
                                     missed)
            theta_dot = gaps.resync_theta_dot(zb[1], innov[0], half_cycles, peak_tension)
            return EventDecision("resync", np.array([self.theta_bottom, theta_dot] + list(zb[2:])),
                                 missed)
        gain = self._gain(self.Phi)
        if gain is None:
            # Φ over a very short interval is nearly I and the pair is not (numerically)
            # observable: such an event (a double pulse) carries no usable information
            return EventDecision("rejected", zb, missed)
        L, closed = gain
        return EventDecision("corrected", zb + L @ innov, missed, L.tolist(), closed)

    def _gain(self, Phi: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
        """The gain of Eq. (10) placed for Φ (the reduced state's transition matrix) and
        Φ - L C Φ on the block, or None where the pair is not (numerically) observable."""
        Phi_b = Phi[np.ix_(self.block, self.block)]
        key = Phi_b.tobytes()
        if key in self._gains:
            return self._gains[key]
        try:
            L = observer_gain(Phi_b, self.C, self.poles)
            out = (L, Phi_b - L @ self.C @ Phi_b)
        except (ValueError, np.linalg.LinAlgError):
            out = None
        self._gains[key] = out
        return out

    def _accept(self, upd: ObserverUpdate, z: np.ndarray) -> None:
        """Write the corrected reduced state z into the virtual yo-yo, record the bottom and
        restart Φ."""
        for i, v in zip(self.idx, z):
            self.x[i] = float(v)
        if self.estimate_friction:
            self.prop.fast.friction = min(max(float(z[-1]), 0.0), 20.0) * self.model.params.e
            upd.friction = self.prop.fast.friction
        # the corrected state may sit on the other side of a phase boundary: fine, the phase is
        # a function of θ alone. A corrected bottom one half cycle after the last (none missed,
        # by the count of the half cycles since) measured the half cycle:
        single = (self.gaps.last_event_t is not None and upd.status == "corrected"
                  and upd.missed == 0)
        if single:
            # Eq. (21)'s pieces: the last interval over n (the paper's Δt_{k-1}/n)
            self.prop.partition = max(upd.interval, 0.05) / self.partitions
        self.gaps.record(upd.t_event, upd.theta_dot_before, float(self.x[THETA_DOT]), single,
                         upd.interval)
        self._tracking = upd.status == "corrected"
        self._doubted = 0
        self._seg += 1
        self._restart()

    # -- the gap handling, as the tests and tools see it ------------------------------------------

    def half_cycle_sensitivity(self, speed: float, rel: float = 0.01) -> float | None:
        """dT/d ln|θ̇| [s] of the virtual yo-yo's free half cycle at |θ̇| = speed [rad/s], by a
        forward difference of step ``rel``
        (:meth:`~yoyo.observer.ilo.gaps.GapTracker.half_cycle_sensitivity`)."""
        return self.gaps.half_cycle_sensitivity(speed, rel)

    def voted_speed(self, theta_dot: float, peak_tension: float | None) -> float:
        """|θ̇| [rad/s] at a bottom after a gap, the model's ``theta_dot`` put to the vote of the
        pulse peak [N] and the last bottom (:meth:`~yoyo.observer.ilo.gaps.GapTracker.voted_speed`)."""
        return self.gaps.voted_speed(theta_dot, peak_tension)

    # -- the virtual yo-yo ------------------------------------------------------------------------

    @property
    def theta(self) -> float:
        return float(self.prop.x[THETA])

    @property
    def theta_dot(self) -> float:
        return float(self.prop.x[THETA_DOT])

    @property
    def phase(self) -> Phase:
        return self.model.spool.phase(self.x[THETA])

    @property
    def rho(self) -> float:
        """The spin friction the model uses, relative to ``model.params.e`` (1 unless
        ``observer.estimate_friction``)."""
        e = self.model.params.e
        return self.prop.fast.friction / e if e > 0.0 else 1.0
