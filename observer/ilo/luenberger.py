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
placement of :math:`(\Phi_k^T, (C\Phi_k)^T)` with :func:`scipy.signal.place_poles`), and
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
  of :meth:`ImpulsiveLuenbergerObserver.resync_speed`, and the sign the alternation of bottoms
  predicts (counting the half cycles since the last accepted bottom, so that missed bottoms do
  not flip it); Φ restarts.
- **A lone far pulse.** When the last bottom was corrected (the model tracks) and a pulse comes
  a quarter turn or more from the model's bottom before the next bottom is due, it is rejected
  as not a bottom (a knock on the string), up to :data:`SPURIOUS_DOUBT` in a row; the next one
  re-synchronises.
- **Missed bottoms.** The model runs on through its own bottoms. The half cycles since the last
  accepted bottom are the time since it over the half cycle (the median of the last
  :data:`HALF_CYCLES_KEPT` single intervals; before one was measured, the model's own), which
  gives the count of missed bottoms and the parity of the spin's direction (the force does not
  show the direction). Φ over several half cycles is not used: through the phase switches of
  two or more bottoms it swings too much from event to event for a gain. Instead the event sets
  θ̂ to the measured angle and corrects the model's |θ̇| twice: by the corrections the missed
  bottoms would have made on average (the drift, :data:`DRIFT_WEIGHT`), and from the timing,
  through the model's own sensitivity of its half cycle to its speed
  (:meth:`ImpulsiveLuenbergerObserver.half_cycle_sensitivity`, a Kalman weight against the
  detector's timing noise). A model that has lost the trick is then caught by
  :meth:`ImpulsiveLuenbergerObserver.voted_speed` (the pulse peak and the last bottom's speed
  both far from it).

  On the full plant, 30% of bottoms missed, this keeps |θ̇ error| after the 10th bottom within
  2.7% on seeds 0-7 (``README.md``, "Robustness of the blind trick").
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field, replace

import numpy as np
from scipy.signal import place_poles

from yoyo.config import Config
from yoyo.observer.analytic.dynamics import Phase, YoyoModel
from yoyo.observer.analytic.linearize import state_indices
from yoyo.observer.analytic.propagator import Propagator

__all__ = ["ImpulsiveLuenbergerObserver", "ObserverUpdate", "observer_gain", "SPEED_PLAUSIBLE",
           "SPURIOUS_DOUBT"]

#: A model whose |θ̇| at a bottom is below this fraction of the speed the pulse peak gives
#: (m (g + r θ̇²)) is implausible and re-synchronised: the peak speed's own error on the full
#: plant is a few percent, so only a model far off (e.g. one left sitting near its bottom, where
#: the θ innovation is small whatever the speed) trips it.
SPEED_PLAUSIBLE = 0.5

#: The model's |θ̇| at a bottom after missed bottoms (or a re-synchronisation) is overruled only
#: when the pulse peak's speed and the last bottom's both differ from it by more than this, on
#: the same side (:meth:`ImpulsiveLuenbergerObserver.voted_speed`).
SPEED_OUTVOTED = 0.08

#: The model's drift per half cycle (how much the plant's |θ̇| outruns the model's over one half
#: cycle, on average) is the running mean, with this weight, of the relative |θ̇| corrections
#: at bottoms one half cycle apart, each clipped to ±DRIFT_CLIP; after a gap of n half cycles the
#: model's |θ̇| is corrected by (n - 1) x the drift, the corrections the missed bottoms would
#: have made on average.
DRIFT_WEIGHT = 0.2
DRIFT_CLIP = 0.02

#: After a gap the model's speed is corrected from its timing with these (see
#: ``ImpulsiveLuenbergerObserver._gap_speed_error``): the spread of a bottom's detected time
#: on the full plant, ~0.1 rad of innovation at ~31 rad/s [s], and the spread of the model's
#: own relative |θ̇| error after a gap of one or two missed bottoms [-] (both measured in the
#: 30% missed-bottom runs).
GAP_TIMING_NOISE = 0.003
GAP_SPEED_PRIOR = 0.015

#: At a re-synchronisation the pulse peak's speed is believed if it is within this fraction of
#: the speed at the last accepted bottom (:meth:`ImpulsiveLuenbergerObserver.resync_speed`).
PEAK_TRUST = 0.3

#: The half cycle is the median of this many of the last single-half-cycle intervals.
HALF_CYCLES_KEPT = 5

#: How many pulses in a row, each a quarter turn or more from the bottom of a model that tracked
#: the last one, are rejected as not bottoms before the next one re-synchronises the model.
SPURIOUS_DOUBT = 2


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
    res = place_poles(Phi.T, (C @ Phi).T, np.asarray(poles, dtype=float))
    return res.gain_matrix.T


@dataclass
class ObserverUpdate:
    """One bottom event as the observer handled it."""

    k: int
    t_event: float
    t_detected: float
    status: str                        # 'corrected' | 'resync' | 'rejected'
    innovation: list = field(default_factory=list)
    gain: list = field(default_factory=list)
    eigenvalues: list = field(default_factory=list)
    theta_dot_before: float = math.nan
    theta_dot_after: float = math.nan
    interval: float = math.nan
    friction: float = math.nan          # the estimated spin friction e [N s/rad], if estimated
    missed: int = 0                     # bottoms missed since the last accepted one (counted)

    def as_dict(self) -> dict:
        return {k: v for k, v in self.__dict__.items()}


@dataclass(slots=True)
class _Tick:
    t: float
    x: np.ndarray
    u: float
    Phi: np.ndarray
    A: np.ndarray
    t_piece: float
    t_edge: float
    seg: int            # the accepted corrections before this tick: the flow is continuous within one


class ImpulsiveLuenbergerObserver:
    """The ILO: a virtual yo-yo propagated tick by tick and corrected at bottom events.

    Parameters
    ----------
    cfg : Config
        ``model.*`` and ``model.params.*`` (what the observer believes), ``observer.*``
        (poles, partitions, measurement), ``hand.*`` (rest height).
    x0 : sequence of 8 floats, optional
        Initial virtual state (default: fully wound, at rest, hand at ``hand.y0``).
    t0 : float
        Initial time [s].
    expected_interval : float
        First guess of the time between bottoms [s] (then the last measured interval).
    gate : float, optional
        θ innovation beyond which an event is implausible [rad] (default ``observer.gate``).
    history : float
        Ticks kept for the late-detection replay and the missed-bottom correction, in units of
        2000 ticks (3.0: 6 s at 1 kHz; it must reach back over the bottoms missed in a row: the
        model's own bottoms in the gap give its half cycle before one was measured).
    hand : HandConfig, optional
        The robot's hand as the closed loop runs it (default ``cfg.hand``).
    """

    def __init__(self, cfg: Config, x0=None, t0: float = 0.0, expected_interval: float = 0.5,
                 gate: float | None = None, history: float = 3.0, hand=None):
        mcfg = replace(cfg.model, theta_s="held")
        # the model's hand runs the robot's own holding servo on the model's hand; the input u
        # given per tick is the controller's pull beyond holding (the robot knows both)
        hand = replace(cfg.hand if hand is None else hand, mode="force")
        self.model = YoyoModel(cfg.model_params, mcfg, hand)
        self.params = cfg.model_params
        self.idx = state_indices(self.model)           # [θ, y_t, θ̇, ẏ_t] in the 8-vector
        self.impulse = cfg.observer.measurement == "timing+impulse"
        # the error that matters is the yo-yo's (θ, θ̇): the hand modes are the robot's own
        # servo loop, stable and measured (encoder), so the gain is placed on the (θ, θ̇) block
        # of Φ (reduced indices 0 and 2) and y_t is reset to the encoder at each event.
        self.block = [0, 2]
        self.C = np.array([[1.0, 0.0], [0.0, 1.0]]) if self.impulse else np.array([[1.0, 0.0]])
        self.poles = list(cfg.observer.poles)
        # optional third state: ρ = e / e_0, the spin friction the model uses relative to what it
        # believes (observer.estimate_friction): a constant of the flow, corrected at events
        self.estimate_friction = cfg.observer.estimate_friction and self.model.params.e > 0.0
        if self.estimate_friction:
            n = len(state_indices(self.model))
            self.block = [0, 2, n]
            self.C = np.hstack([self.C, np.zeros((self.C.shape[0], 1))])
            self.poles = self.poles + [cfg.observer.friction_pole]
        self.partitions = cfg.observer.partitions
        self.gate = cfg.observer.gate if gate is None else gate
        self.theta_bottom = self.model.spool.theta_bottom
        x0 = self.model.initial_state() if x0 is None else x0
        self.prop = Propagator(self.model, expected_interval / self.partitions, x0, t0,
                               dt=cfg.model.dt, friction_state=self.estimate_friction)
        self.history: deque[_Tick] = deque(maxlen=max(4, int(history * 2000)))
        self.updates: list[ObserverUpdate] = []
        self._last_event_t: float | None = None
        self._last_direction = 0.0
        # the last intervals between consecutive accepted bottoms with no bottom missed [s]
        self._intervals: deque[float] = deque(maxlen=HALF_CYCLES_KEPT)
        self._last_speed: float | None = None      # |θ̇| after the last accepted bottom [rad/s]
        self._drift = 0.0       # mean relative |θ̇| correction at a bottom after one half cycle [-]
        self._tracking = False          # the last accepted bottom was corrected, not resynced
        self._t0 = t0
        self._doubted = 0               # far pulses rejected in a row since the last bottom
        self._seg = 0                   # accepted corrections so far (the history's segments)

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
        # Φ and A are replaced, never modified in place, by the propagator: references suffice
        self.history.append(_Tick(p.t, p.x.copy(), u, p.Phi, p.A, p.t_piece, p.t_edge, self._seg))
        p.u = u

    def step(self, t_next: float, u: float) -> None:
        """Advance the virtual yo-yo to ``t_next`` with the pull ``u`` [N] held."""
        self._apply(u)
        self.prop.advance(t_next)

    def reinitialise(self, x) -> None:
        """Set the virtual state (e.g. the initial guess) and restart Φ."""
        self.prop.x[:] = x
        self.prop.restart()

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
        p.Phi, p.A = tick.Phi, tick.A
        p.t_piece, p.t_edge = tick.t_piece, tick.t_edge
        if t_event > p.t:
            p.advance(t_event)
        return later

    def theta_at(self, t: float) -> tuple[float, float]:
        """(θ̂, θ̂̇) of the virtual yo-yo at a recent past time t, from the tick history."""
        ticks = self.history
        if not ticks or t >= self.t:
            return self.x[0], self.x[4]
        prev = None
        for tick in reversed(ticks):
            if tick.t <= t:
                nxt = prev if prev is not None else _Tick(self.t, self.x, 0.0, None, None, 0.0, 0.0,
                                                          self._seg)
                w = (t - tick.t) / (nxt.t - tick.t) if nxt.t > tick.t else 0.0
                return (tick.x[0] + w * (nxt.x[0] - tick.x[0]), tick.x[4] + w * (nxt.x[4] - tick.x[4]))
            prev = tick
        return ticks[0].x[0], ticks[0].x[4]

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
        interval = t_event - self._last_event_t if self._last_event_t is not None else math.nan
        z = np.array([self.x[i] for i in self.idx] + ([self.rho] if self.estimate_friction else []))
        zb = z[self.block]
        y = self._output(zb, theta_measured, peak_tension, theta_dot_measured)
        innov = y - self.C @ zb
        upd = ObserverUpdate(k=len(self.updates), t_event=t_event, t_detected=t_detected,
                             status="corrected", innovation=innov.tolist(), theta_dot_before=zb[1],
                             interval=interval)
        z[self.block] = self._corrected_block(upd, zb, innov, peak_tension)
        z[1] = y_t                                   # hand height from the encoder
        if upd.status != "rejected":
            self._accept(upd, z)
        upd.theta_dot_after = float(self.x[4])
        self.updates.append(upd)
        for tick in replay:                  # the ticks since t_event, with their inputs
            self.prop.advance(tick.t)
            self._apply(tick.u)
        self.prop.advance(t_now)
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

    def _corrected_block(self, upd: ObserverUpdate, zb: np.ndarray, innov: np.ndarray,
                         peak_tension: float | None) -> np.ndarray:
        """The gated correction of the (θ, θ̇[, ρ]) block: Eq. (10), a re-synchronisation, or
        none (``upd.status`` says which)."""
        t_event = upd.t_event
        expected = self._half_cycle or self.prop.partition * self.partitions
        if self._last_event_t is not None and t_event - self._last_event_t < 0.5 * expected:
            # less than half a half cycle after the last bottom: a double pulse, not a bottom
            upd.status = "rejected"
            return zb
        peak_speed = self.peak_speed(peak_tension)
        implausible = peak_speed is not None and abs(zb[1]) < SPEED_PLAUSIBLE * peak_speed
        far = abs(innov[0]) > self.gate
        half_cycles = self._half_cycles_since(t_event)
        upd.missed = half_cycles - 1 if self._last_event_t is not None else 0
        if far or half_cycles > 1 or implausible:
            # a quarter turn off, bottoms missed since the last one (the linearisation over the
            # interval does not hold), or a model far too slow for the pulse it should make (it
            # sits near its bottom, where a small θ innovation says nothing): re-synchronise
            # (unless it is a lone pulse that a tracking model says is not a bottom)
            if far and half_cycles == 1 and self._tracking and self._doubted < SPURIOUS_DOUBT:
                # the last bottom was corrected and this pulse comes before the next one is due,
                # a quarter turn or more away from where the model has its bottom: a pulse that
                # is not a bottom (a knock on the string), unless the next ones say so too
                self._doubted += 1
                upd.status = "rejected"
                return zb
            if half_cycles > 1 and not (far or implausible):
                # bottoms were missed but the model, which ran through them by itself, has its
                # bottom within the gate: take the measured bottom angle; the model's speed,
                # with the drift the missed corrections would have removed and the speed error
                # its timing shows; and let the pulse peak and the last bottom outvote it. (A
                # gain placed with Φ over the last half cycle or over the whole gap gave errors
                # of 5-60% after a gap, where the model alone is within ~3%.)
                own = abs(zb[1]) * (1.0 + upd.missed * self._drift)
                own *= 1.0 - self._gap_speed_error(innov[0], zb[1], half_cycles, own)
                speed = math.copysign(self.voted_speed(own, peak_tension), zb[1])
                return np.array([zb[0] + innov[0], speed] + list(zb[2:]))
            upd.status = "resync"
            direction = self._direction_after(half_cycles, zb[1])
            return np.array([self.theta_bottom, direction * self.resync_speed(innov[0], zb[1], peak_tension)]
                            + list(zb[2:]))
        gain = self._gain(self.Phi)
        if gain is None:
            # Φ over a very short interval is nearly I and the pair is not (numerically)
            # observable: such an event (a double pulse) carries no usable information
            upd.status = "rejected"
            return zb
        upd.gain, upd.eigenvalues = gain[0].tolist(), gain[1]
        return zb + gain[0] @ innov

    def _gap_speed_error(self, innovation: float, theta_dot: float, n: int, speed: float) -> float:
        """The model's relative |θ̇| error [-] after a gap of n half cycles in which its bottom
        came late = innovation / θ̇ s after the real one (negative: early), if the error was the same over
        the whole gap: late / (n S), S = dT/d ln|θ̇| the model's own sensitivity of its half
        cycle to its speed (:meth:`half_cycle_sensitivity`), shrunk by the Kalman weight
        (n S σ_e)² / ((n S σ_e)² + σ_τ²) against the timing noise σ_τ = :data:`GAP_TIMING_NOISE`
        and the prior σ_e = :data:`GAP_SPEED_PRIOR`. A faster yo-yo climbs higher: late means
        too fast."""
        if theta_dot == 0.0:
            return 0.0
        late = innovation / theta_dot
        S = self.half_cycle_sensitivity(speed)
        if not S or S <= 0.0:
            return 0.0
        a = (n * S * GAP_SPEED_PRIOR) ** 2
        return late / (n * S) * a / (a + GAP_TIMING_NOISE ** 2)

    def half_cycle_sensitivity(self, speed: float, rel: float = 0.01) -> float | None:
        """dT/d ln|θ̇| [s]: how much longer the virtual yo-yo's half cycle (bottom to bottom,
        the hand held, no pull) gets per unit relative increase of its |θ̇| at the bottom, by a
        forward difference of two free half cycles of the compiled model from the current
        state (None if either does not reach its next bottom within 3 s)."""
        times = []
        direction = 1.0 if self.x[4] >= 0.0 else -1.0
        for v in (speed, speed * (1.0 + rel)):
            x = np.array(self.x, dtype=float)
            x[0] = self.theta_bottom + direction * 1e-6
            x[4] = direction * v
            x[5] = 0.0
            t_b = None
            for ev in self.prop.fast.advance(x, 0.0, 3.0, 0.0):
                if ev.kind == "bottom":
                    t_b = ev.t
                    break
                if ev.kind == "stop":
                    break
            if t_b is None:
                return None
            times.append(t_b)
        return (times[1] - times[0]) / rel

    @property
    def _half_cycle(self) -> float | None:
        """The half cycle [s]: the median of the last :data:`HALF_CYCLES_KEPT` intervals between
        consecutive accepted bottoms (None before one was measured). A median, so that one odd
        interval (a spurious pulse taken for a bottom) does not set the count of the next gap."""
        return float(np.median(self._intervals)) if self._intervals else None

    def _margin(self) -> float:
        """A quarter of the expected half cycle [s]: model bottoms closer than this to an event
        belong to that event."""
        return 0.25 * self.prop.partition * self.partitions

    def _model_bottoms(self, t_from: float, t_to: float) -> list[float]:
        """Times [s] in (t_from, t_to) at which the virtual yo-yo passed its own bottom, from the
        tick history (oldest first; the history reaches back ``history`` x 2 s).

        Only the model's own flow counts: two ticks with a correction between them (a jump of
        the state, e.g. a re-synchronisation from a quarter turn off onto the bottom) are not a
        crossing."""
        tb = self.theta_bottom
        out = []
        nxt = None
        for k in reversed(self.history):
            if nxt is not None and nxt.seg == k.seg and nxt.t < t_to:
                a, b = k.x[0] - tb, nxt.x[0] - tb
                if a * b < 0.0 or (b == 0.0 and a != 0.0):
                    tc = k.t + (nxt.t - k.t) * a / (a - b)
                    if t_from < tc < t_to:
                        out.append(tc)
            if k.t <= t_from:
                break
            nxt = k
        out.reverse()
        return out

    def _gain(self, Phi: np.ndarray) -> tuple[np.ndarray, list] | None:
        """The gain of Eq. (10) placed for Φ (the reduced state's transition matrix) and the
        eigenvalues it gives, or None where the pair is not (numerically) observable."""
        Phi_b = Phi[np.ix_(self.block, self.block)]
        try:
            L = observer_gain(Phi_b, self.C, self.poles)
        except (ValueError, np.linalg.LinAlgError):
            return None
        eig = sorted(np.linalg.eigvals(Phi_b - L @ self.C @ Phi_b).tolist(),
                     key=lambda v: (abs(v), np.angle(v)))
        return L, eig

    def _accept(self, upd: ObserverUpdate, z: np.ndarray) -> None:
        """Write the corrected reduced state z into the virtual yo-yo and restart Φ."""
        for i, v in zip(self.idx, z):
            self.x[i] = float(v)
        if self.estimate_friction:
            self.prop.fast.friction = min(max(float(z[-1]), 0.0), 20.0) * self.model.params.e
            upd.friction = self.prop.fast.friction
        # the corrected state may sit on the other side of a phase boundary: fine, the phase is
        # a function of θ alone
        if self._last_event_t is not None and upd.status == "corrected" and upd.missed == 0:
            # an interval of one half cycle (none missed, by the count of _half_cycles_since)
            self._intervals.append(upd.interval)
            if abs(upd.theta_dot_before) > 0.0:
                c = abs(float(self.x[4])) / abs(upd.theta_dot_before) - 1.0
                self._drift += DRIFT_WEIGHT * (min(max(c, -DRIFT_CLIP), DRIFT_CLIP) - self._drift)
            # Eq. (21)'s pieces: the last interval over n (the paper's Δt_{k-1}/n)
            self.prop.partition = max(upd.interval, 0.05) / self.partitions
        self._last_event_t = upd.t_event
        self._last_speed = abs(float(self.x[4]))
        self._last_direction = math.copysign(1.0, self.x[4])
        self._tracking = upd.status == "corrected"
        self._doubted = 0
        self._seg += 1
        self.prop.restart()

    def _direction_after(self, half_cycles: int, theta_dot: float) -> float:
        """The sign of θ̇ at a bottom ``half_cycles`` after the last accepted one: bottoms
        alternate in direction, so it flips once per half cycle (counted by
        :meth:`_half_cycles_since`, so that missed bottoms are counted in); the model's own sign
        when there was no bottom yet.

        The force at the hand does not show the spin's direction (both directions give the same
        pulse): after a long gap this count is a guess."""
        if not self._last_direction or self._last_event_t is None:
            return math.copysign(1.0, theta_dot)
        return self._last_direction * (-1.0) ** half_cycles

    def _half_cycles_since(self, t_event: float) -> int:
        """Half cycles since the last accepted bottom (or the start): the time since it over the
        half cycle (:attr:`_half_cycle`), or, before one was measured, over the virtual yo-yo's
        own last half cycle; failing both, by the virtual yo-yo's own bottoms in between
        (at least 2 if it passed one, else 1).

        The ratio is robust to a model that drifted (its half cycle ±20% still rounds right
        over two half cycles), where counting the model's own bottoms is not: a model 20% too
        slow climbs less and passes two bottoms while the yo-yo passes one."""
        if self._last_event_t is not None:
            hc = self._half_cycle or self._model_half_cycle(t_event)
            if hc:
                return max(1, round((t_event - self._last_event_t) / hc))
        ref = self._t0 if self._last_event_t is None else self._last_event_t
        m = self._margin()
        return 1 + len(self._model_bottoms(ref + m, t_event - m))

    def _model_half_cycle(self, t_event: float) -> float | None:
        """The virtual yo-yo's own last half cycle before t_event [s], from its bottoms since the
        last accepted event (None without two of them: no bottom was missed)."""
        t_from = -math.inf if self._last_event_t is None else self._last_event_t
        own = self._model_bottoms(t_from, t_event - self._margin())
        return own[-1] - own[-2] if len(own) >= 2 else None

    def resync_speed(self, innovation: float, theta_dot: float, peak_tension: float | None) -> float:
        """|θ̇| [rad/s] to re-synchronise with: the pulse peak's closed-form speed
        (:meth:`peak_speed`) if it is within :data:`PEAK_TRUST` of the speed at the last
        accepted bottom (the spin cannot change more than that over a few half cycles; a peak
        further off is a string snapping taut or the hand's own lift); else the model's own,
        its |θ̇| within half a turn of its bottom (|innovation| <= π), further off (when it may
        be near an apex with |θ̇| ~ 0) the speed its energy gives (:meth:`bottom_speed`).

        A model a quarter turn or more off has lost the phase, and after several missed bottoms
        its speed, like the last bottom's, is stale (four missed bottoms in a row: the model
        at 19 rad/s, the last bottom's 31, the yo-yo's 26.5, the peak's 27.0)."""
        peak, last = self.peak_speed(peak_tension), self._last_speed
        if peak is not None and (not last or abs(peak / last - 1.0) <= PEAK_TRUST):
            return peak
        return abs(float(theta_dot)) if abs(innovation) <= math.pi else self.bottom_speed()

    def voted_speed(self, theta_dot: float, peak_tension: float | None) -> float:
        """|θ̇| [rad/s] at a bottom the observer does not correct from its timing: the model's
        own |θ̇|, unless both the pulse peak's closed-form speed (:meth:`peak_speed`) and |θ̇|
        after the last accepted bottom are more than :data:`SPEED_OUTVOTED` away from it on the
        same side; then the median of the three (the one of those two nearer the model).

        Each opinion fails alone, and differently: the model drifts over a gap (within ~3%
        after three missed bottoms, far off once it has lost the phase), the peak is good to
        ~5% but a string snapping taut or the hand's own lift makes it 10-60% off, and the last
        speed lags the real one by the change over the gap (±2% per half cycle in the steady
        trick, ~7% in the first bottoms' decay to E_d)."""
        v = abs(float(theta_dot))
        peak, last = self.peak_speed(peak_tension), self._last_speed
        if peak is None or not last:
            return v
        a, b = peak / v - 1.0, last / v - 1.0
        if a * b > 0.0 and min(abs(a), abs(b)) > SPEED_OUTVOTED:
            return sorted((v, peak, last))[1]
        return v

    def peak_speed(self, peak_tension: float | None) -> float | None:
        """|θ̇| [rad/s] from a pulse peak by T = m (g + r θ̇²) (None without a usable peak)."""
        p = self.params
        if peak_tension is not None and peak_tension / p.m - p.g > 0.0:
            return math.sqrt((peak_tension / p.m - p.g) / p.r)
        return None

    def bottom_speed(self) -> float:
        """|θ̇| [rad/s] the virtual yo-yo would have at its bottom with its current mechanical
        energy (the hand as it is). A re-synchronisation moves the model to the bottom with this
        speed: the model may be anywhere in its cycle (near an apex, |θ̇| ~ 0) when it is found
        to be a quarter turn or more off, and its energy is what it still knows about the spin.
        """
        x = list(self.x)
        E = self.model.energy(x)
        xb = list(x)
        xb[0], xb[4], xb[5] = self.theta_bottom, 0.0, 0.0
        e0 = self.model.energy(xb)
        xb[4] = 1.0
        e_plus = self.model.energy(xb)
        xb[4] = -1.0
        e_minus = self.model.energy(xb)
        b, a = 0.5 * (e_plus + e_minus) - e0, 0.5 * (e_plus - e_minus)   # E(w) = e0 + a w + b w²
        if b <= 0.0 or E <= e0:
            return abs(float(x[4]))
        return (-a + math.sqrt(a * a + 4.0 * b * (E - e0))) / (2.0 * b)     # the root w > 0

    # -- the virtual yo-yo ------------------------------------------------------------------------

    @property
    def theta(self) -> float:
        return float(self.prop.x[0])

    @property
    def theta_dot(self) -> float:
        return float(self.prop.x[4])

    @property
    def phase(self) -> Phase:
        return self.model.spool.phase(self.x[0])

    @property
    def rho(self) -> float:
        """The spin friction the model uses, relative to ``model.params.e`` (1 unless
        ``observer.estimate_friction``)."""
        e = self.model.params.e
        return self.prop.fast.friction / e if e > 0.0 else 1.0

    @property
    def hand_height(self) -> float:
        return float(self.prop.x[3])

    def centre(self) -> tuple[float, float]:
        """Virtual yo-yo centre (x, y) [m]."""
        return self.model.centre_position(self.x)

    def spin_energy(self) -> float:
        """E = J θ̇_v² / 2 [J] (paper §IV)."""
        return self.model.spin_energy(self.x)
