r"""Bottom-event detector: from the sampled string force at the hand to bottom events.

At the bottom the string tension rises from about :math:`m g J/(J + m R^2)` (~0.47 N with
TABLE II, falling or climbing) to about :math:`m(g + r\dot\theta^2)` (~1.3 N) and back, over the
~80 ms transition (DESIGN §2). The middle of that pulse is the bottom
(:math:`\theta = \theta_b + \pi/2`). :class:`BottomDetector` is causal and streaming: it is fed one
sample at a time and reports an event once the pulse is over.

Per sample (:meth:`BottomDetector.update`, a handful of float operations):

1. **Spike rejection**: a 3-sample running median (``detector.median``). A single-sample
   spike never passes it; on a smooth signal the median is the middle sample, so its output
   is attributed to the middle sample's time (one sample of latency, no timing bias).
2. **Adaptive baseline** :math:`b`: an exponential average with time constant
   ``detector.baseline_tau``, updated only while no pulse is in progress. A sensor bias moves
   the baseline, not the events. An excursion longer than ``detector.max_width`` is not a
   pulse but a baseline step: the baseline is reset to the recent level.
3. **Pulse**: it opens when :math:`f - b` exceeds ``detector.release``, is *confirmed* once it
   has stayed above ``detector.threshold`` for ``detector.min_width`` (short excursions, such as
   the hand servo's ~10 ms transients or a burst of spikes, are discarded), and closes after
   :math:`f - b` has stayed below ``release`` for ``detector.end_hold``.
4. **Refractory**: after an event no pulse may open for ``detector.refractory`` seconds, so
   one pulse never gives two events. A missed pulse needs no special handling.

Event features (computed once, when the pulse closes, from its stored samples):

- ``t``: the estimated bottom time, by ``detector.estimate``: ``centroid`` (default),
  :math:`\int t (f - b)\,dt / \int (f - b)\,dt` over the pulse, or ``peak``, the vertex of a
  least-squares parabola through the top 30 % of the pulse. Both are corrected for the known
  sensor lag (``lag``: transport delay plus the first-order low-pass time constant
  :math:`1/2\pi f_c`; a first-order filter shifts a pulse's centroid by exactly that constant).
  The pulse is nearly symmetric about the bottom; the remaining bias is measured in the tests.
- ``t_detected``: when the event was issued (>= ``t``); ``t_centroid``, ``t_peak``: both
  estimates (lag-corrected).
- ``peak``: the maximum force (parabolic vertex) [N], bias included; ``height``: ``peak``
  minus the baseline [N].
- ``impulse``: :math:`\int (f - b)\,dt` over the pulse [N s]; ``width``: full width at half
  height [s]; ``baseline`` [N].

:func:`detect` runs the same detector over whole arrays (offline).

A force step of the hand itself (a servo release) puts a short spike into the tension, which can
merge with a pulse or be taken for one; the shipped controller (``control.law=shaped``) avoids
such steps by fading its push out from :attr:`BottomDetector.onset` (the measured pulse has risen
above ``threshold``, known in real time before the peak); the robot also subtracts the hand's
own m ÿ_t before detection (:mod:`yoyo.observer.measurement`). docs/controller.md ("The detector")
has the measurements behind these choices.
"""

from __future__ import annotations

import math
from collections.abc import Iterable

from yoyo.config import Config, DetectorConfig

__all__ = ["BottomDetector", "detect", "sensor_lag"]


def sensor_lag(cfg: Config) -> float:
    """The sensor's known lag [s]: ``sensor.delay`` plus the low-pass time constant 1/(2π f_c)."""
    fc = cfg.sensor.lowpass
    return cfg.sensor.delay + (1.0 / (2.0 * math.pi * fc) if fc > 0.0 else 0.0)


class BottomDetector:
    """Causal, streaming bottom-event detector (see the module docstring).

    Parameters
    ----------
    cfg : DetectorConfig
        Thresholds [N], times [s], median and estimate choices (``detector.*``).
    lag : float, optional
        Known sensor lag [s] subtracted from the event times (see :func:`sensor_lag`); applied
        only when ``cfg.compensate_lag`` is true.

    Attributes
    ----------
    baseline : float or None
        Current baseline estimate [N].
    events : list of dict
        Every event issued so far.
    """

    def __init__(self, cfg: DetectorConfig, lag: float = 0.0):
        self.cfg = cfg
        self.lag = lag if cfg.compensate_lag else 0.0
        self._thr = cfg.threshold
        self._rel = cfg.release
        self._median = cfg.median
        self.reset()

    @classmethod
    def from_config(cls, cfg: Config) -> BottomDetector:
        """A detector for ``cfg.detector`` with the sensor's known lag."""
        return cls(cfg.detector, sensor_lag(cfg))

    def reset(self) -> None:
        """Forget everything (baseline, pulse in progress, refractory, events)."""
        self.baseline: float | None = None
        self.events: list[dict] = []
        self._f1 = self._f2 = None       # last two raw samples (median window)
        self._t1 = None                  # time of the last raw sample
        self._ts: list[float] = []       # samples of the pulse in progress
        self._fs: list[float] = []
        self._open = False
        self._above = 0.0                # time spent above threshold in this pulse [s]
        self._below_since: float | None = None
        self._t_open = 0.0
        self._quiet_until = -math.inf    # refractory end
        self._prev_t: float | None = None

    # ------------------------------------------------------------------------------------------

    @property
    def onset(self) -> bool:
        """True while a pulse is open and has been above ``threshold`` (known in real time)."""
        return self._open and self._above > 0.0

    def update(self, t: float, f: float) -> dict | None:
        """Feed one force sample; return an event dict when a pulse has just closed, else None.

        Parameters
        ----------
        t : float
            Sample time [s], increasing.
        f : float
            Measured string force [N].
        """
        if self._median:
            m = self._median3(t, f)
            if m is None:
                return None
            t, v = m
        else:
            v = f
        b = self.baseline
        if b is None:
            self.baseline = v
            self._prev_t = t
            return None
        dt = t - self._prev_t
        self._prev_t = t
        x = v - b
        if not self._open:
            self._between_pulses(t, v, x, dt, b)
            return None
        return self._in_pulse(t, v, x, dt, b)

    def _median3(self, t: float, f: float) -> tuple[float, float] | None:
        """(time of the middle sample [s], median of the last three samples [N]) after taking in
        (t, f); None while fewer than three samples have come."""
        f1, f2 = self._f1, self._f2
        self._f2, self._f1 = f1, f
        t_mid, self._t1 = self._t1, t
        if f2 is None:
            return None
        if f2 > f1:
            f2, f1 = f1, f2
        return t_mid, (f1 if f >= f1 else (f if f > f2 else f2))

    def _between_pulses(self, t: float, v: float, x: float, dt: float, b: float) -> None:
        """No pulse open: open one when ``x = v - b`` exceeds ``release`` after the refractory
        time, else move the baseline towards v (exponential average, time constant
        ``baseline_tau``)."""
        if x > self._rel and t >= self._quiet_until:
            self._open = True
            self._t_open = t
            self._above = dt if x > self._thr else 0.0
            self._below_since = None
            self._ts = [t]
            self._fs = [v]
        else:
            a = dt / self.cfg.baseline_tau
            self.baseline = b + (a if a < 1.0 else 1.0) * x

    def _in_pulse(self, t: float, v: float, x: float, dt: float, b: float) -> dict | None:
        """A pulse is open: store the sample; close the pulse after ``end_hold`` below
        ``release`` (an event if it was above ``threshold`` for ``min_width``), or drop it as a
        baseline step when it lasts longer than ``max_width``."""
        self._ts.append(t)
        self._fs.append(v)
        if x > self._thr:
            self._above += dt
        if x > self._rel:
            self._below_since = None
            if t - self._t_open > self.cfg.max_width:
                # not a pulse: a baseline step. Restart from the recent level.
                n = max(1, len(self._fs) // 4)
                self.baseline = sum(self._fs[-n:]) / n
                self._open = False
            return None
        if self._below_since is None:
            self._below_since = t
        if t - self._below_since < self.cfg.end_hold:
            return None
        self._open = False
        if self._above < self.cfg.min_width:
            return None                  # too short: spike burst or servo transient
        event = self._features(self._ts, self._fs, b, t)
        self._quiet_until = t + self.cfg.refractory
        self.events.append(event)
        return event

    # ------------------------------------------------------------------------------------------

    def _features(self, ts: list[float], fs: list[float], b: float, t_now: float) -> dict:
        n = len(fs)
        area = 0.0
        moment = 0.0
        for i in range(1, n):            # trapezoids over the pulse
            h = ts[i] - ts[i - 1]
            y0, y1 = fs[i - 1] - b, fs[i] - b
            area += 0.5 * h * (y0 + y1)
            moment += 0.5 * h * (ts[i - 1] * y0 + ts[i] * y1)
        t_centroid = moment / area if area > 0.0 else ts[n // 2]
        k = max(range(n), key=fs.__getitem__)
        peak, t_peak = fs[k], ts[k]
        # least-squares parabola through the top of the pulse (samples above b + 0.7 (max - b)):
        # robust to noise where a 3-point vertex on a ~20 ms flat top would wander by ms
        top = b + 0.7 * (fs[k] - b)
        lo, hi = k, k
        while lo > 0 and fs[lo - 1] >= top:
            lo -= 1
        while hi < n - 1 and fs[hi + 1] >= top:
            hi += 1
        lo, hi = max(0, min(lo, k - 1)), min(n - 1, max(hi, k + 1))
        if hi - lo >= 2:
            fit = _parabola(ts[lo:hi + 1], fs[lo:hi + 1], ts[k])
            if fit is not None and ts[lo] <= fit[0] <= ts[hi]:
                t_peak, peak = fit
        half = 0.5 * (peak + b)
        width = _crossing(ts, fs, half, k, -1)
        width = _crossing(ts, fs, half, k, +1) - width
        lag = self.lag
        t_centroid -= lag
        t_peak -= lag
        t_est = t_centroid if self.cfg.estimate == "centroid" else t_peak
        return {"t": t_est, "t_detected": t_now, "t_centroid": t_centroid, "t_peak": t_peak,
                "peak": peak, "height": peak - b, "impulse": area, "width": width, "baseline": b}


def _parabola(ts: list[float], fs: list[float], t0: float) -> tuple[float, float] | None:
    """Vertex (t, f) of the least-squares parabola through (ts, fs); None if not concave."""
    s0 = s1 = s2 = s3 = s4 = y0 = y1 = y2 = 0.0
    for t, f in zip(ts, fs):
        u = t - t0
        u2 = u * u
        s0 += 1.0
        s1 += u
        s2 += u2
        s3 += u2 * u
        s4 += u2 * u2
        y0 += f
        y1 += f * u
        y2 += f * u2
    # normal equations for f = c0 + c1 u + c2 u^2 (Cramer's rule on the symmetric 3x3)
    det = s0 * (s2 * s4 - s3 * s3) - s1 * (s1 * s4 - s3 * s2) + s2 * (s1 * s3 - s2 * s2)
    if det == 0.0:
        return None
    c0 = (y0 * (s2 * s4 - s3 * s3) - s1 * (y1 * s4 - s3 * y2) + s2 * (y1 * s3 - s2 * y2)) / det
    c1 = (s0 * (y1 * s4 - y2 * s3) - y0 * (s1 * s4 - s3 * s2) + s2 * (s1 * y2 - y1 * s2)) / det
    c2 = (s0 * (s2 * y2 - s3 * y1) - s1 * (s1 * y2 - y1 * s2) + y0 * (s1 * s3 - s2 * s2)) / det
    if c2 >= 0.0:
        return None
    u = -c1 / (2.0 * c2)
    return t0 + u, c0 + c1 * u + c2 * u * u


def _crossing(ts: list[float], fs: list[float], level: float, k: int, step: int) -> float:
    """Time at which fs crosses ``level`` walking from index k in direction ``step`` (linear)."""
    i = k
    n = len(fs)
    while 0 <= i + step < n and fs[i + step] >= level:
        i += step
    j = i + step
    if not 0 <= j < n:
        return ts[i]
    y0, y1 = fs[i], fs[j]
    return ts[i] + (ts[j] - ts[i]) * (y0 - level) / (y0 - y1) if y0 != y1 else ts[i]


def detect(t: Iterable[float], f: Iterable[float], cfg: DetectorConfig | None = None,
           lag: float = 0.0) -> list[dict]:
    """Run a :class:`BottomDetector` over whole arrays (offline use).

    Parameters
    ----------
    t, f : array_like
        Sample times [s] and measured forces [N].
    cfg : DetectorConfig, optional
        Default: ``DetectorConfig()``.
    lag : float
        Known sensor lag [s] (see :func:`sensor_lag`).

    Returns
    -------
    list of dict
        The events, in order (see the module docstring for the keys).
    """
    t = [float(v) for v in t]
    f = [float(v) for v in f]
    if len(t) != len(f):
        raise ValueError(f"detect: t and f differ in length ({len(t)} != {len(f)})")
    cfg = cfg or DetectorConfig()
    det = BottomDetector(cfg, lag)
    upd = det.update
    for ti, fi in zip(t, f):
        upd(ti, fi)
    return det.events
