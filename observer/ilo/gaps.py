r"""The impulsive Luenberger observer across gaps: missed bottoms and re-synchronisations.

:class:`GapTracker` keeps the record of the bottoms the observer accepted (when, the spin's
direction and speed after each, the last single half cycles, the model's drift per half cycle)
and answers, at the next event, what that record and the virtual yo-yo's own flow say:

- **how many half cycles passed** since the last accepted bottom: the time since it over the
  half cycle (the median of the last ``observer.half_cycles_kept`` single intervals; before one
  was measured, the model's own, from its bottoms in the tick history), which gives the count of
  missed bottoms and the parity of the spin's direction (the force does not show the direction);
- **the model's speed after missed bottoms**: its own |θ̇|, corrected by the drift the missed
  corrections would have removed (``observer.drift_weight``, ``observer.drift_clip``) and from
  the timing of the event through the model's own sensitivity of its half cycle to its speed
  (:meth:`GapTracker.half_cycle_sensitivity`, a Kalman weight with ``observer.gap_speed_prior``
  against ``observer.gap_timing_noise``), then put to the vote of the pulse peak and the last
  bottom (:meth:`GapTracker.voted_speed`, ``observer.outvote_margin``);
- **the speed to re-synchronise with** (:meth:`GapTracker.resync_speed`, ``observer.peak_trust``)
  and the direction the alternation of bottoms predicts.

Φ over several half cycles is not used: through the phase switches of two or more bottoms it
swings too much from event to event for a gain (see :mod:`yoyo.observer.ilo.luenberger`).
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np

from yoyo.config import ObserverConfig, YoyoParams
from yoyo.observer.analytic.dynamics import STATE_NAMES, YoyoModel
from yoyo.observer.analytic.propagator import Propagator

__all__ = ["GapTracker", "peak_speed"]

#: Positions in the model's 8-vector state (:data:`~yoyo.observer.analytic.dynamics.STATE_NAMES`).
THETA, THETA_DOT, THETA_S_DOT = (STATE_NAMES.index(name) for name in ("theta", "theta_dot", "theta_s_dot"))


def peak_speed(params: YoyoParams, peak_tension: float | None) -> float | None:
    """|θ̇| [rad/s] from a pulse peak [N] by T = m (g + r θ̇²) (None without a usable peak)."""
    p = params
    if peak_tension is not None and peak_tension / p.m - p.g > 0.0:
        return math.sqrt((peak_tension / p.m - p.g) / p.r)
    return None


class GapTracker:
    """The observer's record of its accepted bottoms, and what it makes of a gap since the last.

    Parameters
    ----------
    cfg : ObserverConfig
        ``observer.*`` (the gap keys, ``partitions``).
    model : YoyoModel
        The observer's model (θ_s held, the hand force-driven).
    prop : Propagator
        The observer's propagator: its state is the virtual yo-yo's, its ``partition`` the
        current Eq. (21) piece [s].
    history : deque
        The observer's tick history (oldest first), ticks with ``t`` [s], ``x`` (8-vector) and
        ``seg`` (the accepted corrections before the tick).
    t0 : float
        Start time [s] (the reference of the count before the first accepted bottom).

    Attributes
    ----------
    last_event_t : float or None
        Time of the last accepted bottom [s].
    last_direction : float
        Sign of θ̇ after it (0 before one).
    last_speed : float or None
        |θ̇| after it [rad/s].
    intervals : deque of float
        The last intervals between consecutive accepted bottoms with none missed [s].
    drift : float
        Mean relative |θ̇| correction at a bottom one half cycle after the last [-].
    """

    def __init__(self, cfg: ObserverConfig, model: YoyoModel, prop: Propagator, history: deque,
                 t0: float):
        self.cfg = cfg
        self.model = model
        self.prop = prop
        self.history = history
        self.partitions = cfg.partitions
        self.theta_bottom = model.spool.theta_bottom
        self.t0 = t0
        self.last_event_t: float | None = None
        self.last_direction = 0.0
        self.last_speed: float | None = None
        self.intervals: deque[float] = deque(maxlen=cfg.half_cycles_kept)
        self.drift = 0.0

    def record(self, t_event: float, theta_dot_before: float, theta_dot_after: float,
               single: bool, interval: float) -> None:
        """Record an accepted bottom at t_event [s] with θ̇ [rad/s] before and after its
        correction; ``single``: it came one half cycle after the last, ``interval`` [s] later,
        and was corrected (its interval and its correction then update the half cycle and the
        drift)."""
        if single:
            self.intervals.append(interval)
            if abs(theta_dot_before) > 0.0:
                c = abs(theta_dot_after) / abs(theta_dot_before) - 1.0
                clip = self.cfg.drift_clip
                self.drift += self.cfg.drift_weight * (min(max(c, -clip), clip) - self.drift)
        self.last_event_t = t_event
        self.last_speed = abs(theta_dot_after)
        self.last_direction = math.copysign(1.0, theta_dot_after)

    # -- counting the half cycles -----------------------------------------------------------------

    @property
    def half_cycle(self) -> float | None:
        """The half cycle [s]: the median of the last ``observer.half_cycles_kept`` intervals
        between consecutive accepted bottoms (None before one was measured). A median, so that
        one odd interval (a spurious pulse taken for a bottom) does not set the count of the next
        gap."""
        if not self.intervals:
            return None
        # np.median's value (the middle one, or the two middle ones' sum over 2) without its
        # array overhead (~50 µs, twice per correction)
        s = sorted(self.intervals)
        h = len(s) // 2
        return float(s[h]) if len(s) % 2 else float((s[h - 1] + s[h]) / 2)

    def margin(self) -> float:
        """A quarter of the expected half cycle [s]: model bottoms closer than this to an event
        belong to that event."""
        return 0.25 * self.prop.partition * self.partitions

    def model_bottoms(self, t_from: float, t_to: float) -> list[float]:
        """Times [s] in (t_from, t_to) at which the virtual yo-yo passed its own bottom, from the
        tick history (oldest first; only as far back as the history reaches).

        Only the model's own flow counts: two ticks with a correction between them (a jump of
        the state, e.g. a re-synchronisation from a quarter turn off onto the bottom) are not a
        crossing."""
        tb = self.theta_bottom
        out = []
        nxt = None
        for k in reversed(self.history):
            if nxt is not None and nxt.seg == k.seg and nxt.t < t_to:
                a, b = k.x[THETA] - tb, nxt.x[THETA] - tb
                if a * b < 0.0 or (b == 0.0 and a != 0.0):
                    tc = k.t + (nxt.t - k.t) * a / (a - b)
                    if t_from < tc < t_to:
                        out.append(tc)
            if k.t <= t_from:
                break
            nxt = k
        out.reverse()
        return out

    def model_half_cycle(self, t_event: float) -> float | None:
        """The virtual yo-yo's own last half cycle before t_event [s], from its bottoms since the
        last accepted event (None without two of them: no bottom was missed)."""
        t_from = -math.inf if self.last_event_t is None else self.last_event_t
        own = self.model_bottoms(t_from, t_event - self.margin())
        return own[-1] - own[-2] if len(own) >= 2 else None

    def half_cycles_since(self, t_event: float) -> int:
        """Half cycles since the last accepted bottom (or the start): the time since it over the
        half cycle (:attr:`half_cycle`), or, before one was measured, over the virtual yo-yo's
        own last half cycle; failing both, by the virtual yo-yo's own bottoms in between
        (at least 2 if it passed one, else 1).

        The ratio is robust to a model that drifted (its half cycle ±20% still rounds right
        over two half cycles), where counting the model's own bottoms is not: a model 20% too
        slow climbs less and passes two bottoms while the yo-yo passes one."""
        if self.last_event_t is not None:
            hc = self.half_cycle or self.model_half_cycle(t_event)
            if hc:
                return max(1, round((t_event - self.last_event_t) / hc))
        ref = self.t0 if self.last_event_t is None else self.last_event_t
        m = self.margin()
        return 1 + len(self.model_bottoms(ref + m, t_event - m))

    def direction_after(self, half_cycles: int, theta_dot: float) -> float:
        """The sign of θ̇ at a bottom ``half_cycles`` after the last accepted one: bottoms
        alternate in direction, so it flips once per half cycle (counted by
        :meth:`half_cycles_since`, so that missed bottoms are counted in); the model's own sign
        (of ``theta_dot``) when there was no bottom yet.

        The force at the hand does not show the spin's direction (both directions give the same
        pulse): after a long gap this count is a guess."""
        if not self.last_direction or self.last_event_t is None:
            return math.copysign(1.0, theta_dot)
        return self.last_direction * (-1.0) ** half_cycles

    # -- the speed after a gap --------------------------------------------------------------------

    def gap_speed(self, theta_dot: float, innovation: float, half_cycles: int, missed: int,
                  peak_tension: float | None) -> float:
        """θ̇ [rad/s] at a bottom after ``missed`` missed bottoms (``half_cycles`` since the last
        accepted one) where the model, which ran through them by itself, has its bottom within
        the gate (θ ``innovation`` [rad]): the model's own ``theta_dot``, with the drift the
        missed corrections would have removed and the speed error its timing shows
        (:meth:`gap_speed_error`), put to the vote of the pulse peak [N] and the last bottom
        (:meth:`voted_speed`); the model's sign."""
        own = abs(theta_dot) * (1.0 + missed * self.drift)
        own *= 1.0 - self.gap_speed_error(innovation, theta_dot, half_cycles, own)
        return math.copysign(self.voted_speed(own, peak_tension), theta_dot)

    def gap_speed_error(self, innovation: float, theta_dot: float, n: int, speed: float) -> float:
        """The model's relative |θ̇| error [-] after a gap of n half cycles in which its bottom
        came late = innovation / θ̇ s after the real one (negative: early), if the error was the
        same over the whole gap: late / (n S), S = dT/d ln|θ̇| the model's own sensitivity of its
        half cycle to its speed (:meth:`half_cycle_sensitivity` at ``speed``), shrunk by the
        Kalman weight (n S σ_e)² / ((n S σ_e)² + σ_τ²) against the timing noise
        σ_τ = ``observer.gap_timing_noise`` and the prior σ_e = ``observer.gap_speed_prior``.
        A faster yo-yo climbs higher: late means too fast."""
        if theta_dot == 0.0:
            return 0.0
        late = innovation / theta_dot
        S = self.half_cycle_sensitivity(speed)
        if not S or S <= 0.0:
            return 0.0
        a = (n * S * self.cfg.gap_speed_prior) ** 2
        return late / (n * S) * a / (a + self.cfg.gap_timing_noise ** 2)

    def half_cycle_sensitivity(self, speed: float, rel: float = 0.01) -> float | None:
        """dT/d ln|θ̇| [s]: how much longer the virtual yo-yo's half cycle (bottom to bottom,
        the hand held, no pull) gets per unit relative increase of its |θ̇| at the bottom, by a
        forward difference (step ``rel``) of two free half cycles of the compiled model from the
        current state, starting at |θ̇| = ``speed`` [rad/s] (None if either does not reach its
        next bottom within 3 s)."""
        times = []
        direction = 1.0 if self.prop.x[THETA_DOT] >= 0.0 else -1.0
        for v in (speed, speed * (1.0 + rel)):
            x = np.array(self.prop.x, dtype=float)
            x[THETA] = self.theta_bottom + direction * 1e-6
            x[THETA_DOT] = direction * v
            x[THETA_S_DOT] = 0.0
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

    def voted_speed(self, theta_dot: float, peak_tension: float | None) -> float:
        """|θ̇| [rad/s] at a bottom the observer does not correct from its timing: the model's
        own |θ̇|, unless both the pulse peak's closed-form speed (:func:`peak_speed`) and |θ̇|
        after the last accepted bottom are more than ``observer.outvote_margin`` away from it on
        the same side; then the median of the three (the one of those two nearer the model).

        Each opinion fails alone, and differently: the model drifts over a gap (within ~3%
        after three missed bottoms, far off once it has lost the phase), the peak is good to
        ~5% but a string snapping taut or the hand's own lift makes it 10-60% off, and the last
        speed lags the real one by the change over the gap (±2% per half cycle in the steady
        trick, ~7% in the first bottoms' decay to E_d)."""
        v = abs(float(theta_dot))
        peak, last = peak_speed(self.model.params, peak_tension), self.last_speed
        if peak is None or not last:
            return v
        a, b = peak / v - 1.0, last / v - 1.0
        if a * b > 0.0 and min(abs(a), abs(b)) > self.cfg.outvote_margin:
            return sorted((v, peak, last))[1]
        return v

    # -- re-synchronisation -----------------------------------------------------------------------

    def resync_theta_dot(self, theta_dot: float, innovation: float, half_cycles: int,
                         peak_tension: float | None) -> float:
        """θ̇ [rad/s] to re-synchronise with ``half_cycles`` after the last accepted bottom: the
        sign the alternation of bottoms predicts (:meth:`direction_after`), the magnitude of
        :meth:`resync_speed`."""
        direction = self.direction_after(half_cycles, theta_dot)
        return direction * self.resync_speed(innovation, theta_dot, peak_tension)

    def resync_speed(self, innovation: float, theta_dot: float, peak_tension: float | None) -> float:
        """|θ̇| [rad/s] to re-synchronise with: the pulse peak's closed-form speed
        (:func:`peak_speed`) if it is within ``observer.peak_trust`` of the speed at the last
        accepted bottom (the spin cannot change more than that over a few half cycles; a peak
        further off is a string snapping taut or the hand's own lift); else the model's own,
        its |θ̇| within half a turn of its bottom (|innovation| <= π), further off (when it may
        be near an apex with |θ̇| ~ 0) the speed its energy gives (:meth:`bottom_speed`).

        A model a quarter turn or more off has lost the phase, and after several missed bottoms
        its speed, like the last bottom's, is stale (four missed bottoms in a row: the model
        at 19 rad/s, the last bottom's 31, the yo-yo's 26.5, the peak's 27.0)."""
        peak, last = peak_speed(self.model.params, peak_tension), self.last_speed
        if peak is not None and (not last or abs(peak / last - 1.0) <= self.cfg.peak_trust):
            return peak
        return abs(float(theta_dot)) if abs(innovation) <= math.pi else self.bottom_speed()

    def bottom_speed(self) -> float:
        """|θ̇| [rad/s] the virtual yo-yo would have at its bottom with its current mechanical
        energy (the hand as it is). A re-synchronisation moves the model to the bottom with this
        speed: the model may be anywhere in its cycle (near an apex, |θ̇| ~ 0) when it is found
        to be a quarter turn or more off, and its energy is what it still knows about the spin.
        """
        x = list(self.prop.x)
        E = self.model.energy(x)
        xb = list(x)
        xb[THETA], xb[THETA_DOT], xb[THETA_S_DOT] = self.theta_bottom, 0.0, 0.0
        e0 = self.model.energy(xb)
        xb[THETA_DOT] = 1.0
        e_plus = self.model.energy(xb)
        xb[THETA_DOT] = -1.0
        e_minus = self.model.energy(xb)
        b, a = 0.5 * (e_plus + e_minus) - e0, 0.5 * (e_plus - e_minus)   # E(w) = e0 + a w + b w²
        if b <= 0.0 or E <= e0:
            return abs(float(x[THETA_DOT]))
        return (-a + math.sqrt(a * a + 4.0 * b * (E - e0))) / (2.0 * b)     # the root w > 0
