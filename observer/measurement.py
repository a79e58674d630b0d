r"""From the robot's force sensor and encoder to what the ILO is corrected with.

The same bottom detector runs on two signals: the measured force and the observer's own
predicted tension passed through the sensor's known path (:class:`SignalPath`).
Each real pulse is paired with the model's pulse for the same bottom, and the real yo-yo is
taken to be where the model was at its own pulse: detector biases (pulse asymmetry, sensor lag,
the hand's own force steps) then cancel between measurement and prediction
(:meth:`yoyo.observer.ilo.luenberger.ImpulsiveLuenbergerObserver.correct`). The parts, each on its own:

- :class:`HandCompensation`: the string force contains m ÿ_t, the hand's own acceleration; the
  robot knows it from its encoder (or, for the predicted signal, from the model's hand) and takes
  it out before detection, so the hand's own motion makes no pulse.
- :class:`PulsePairing`: real and model pulses matched within ``observer.pairing_window``.
- :func:`is_self_induced`: a paired pulse that the model saw away from its own bottom was made by
  the hand (a release), not by the yo-yo, and carries no information.
- :func:`peak_ratio_speed`: θ̇ from the ratio of the real and predicted pulse peaks, through the
  closed form of the mid-transition tension m(g + r θ̇²).
"""

from __future__ import annotations

import math

from yoyo.config import SensorConfig

__all__ = ["SignalPath", "HandCompensation", "PulsePairing", "is_self_induced", "peak_ratio_speed",
           "SELF_INDUCED_GAP"]

#: |θ̂ − θ_b − π/2| at the model's own pulse beyond which a paired pulse is self-induced [rad]
SELF_INDUCED_GAP = 1.0


class SignalPath:
    """Sampling at ``sensor.rate`` (zero-order hold), a first-order low-pass (``sensor.lowpass``
    Hz; 0: off) and a transport delay (``sensor.delay`` s). The path starts settled on its first
    sample, as a sensor that was on before the log began (the filter holds it, the delay line is
    full of it): a delay line of zeros would read as a step from 0 to the held weight.

    Parameters
    ----------
    sensor_cfg : SensorConfig
    """

    def __init__(self, sensor_cfg: SensorConfig):
        self.period = 1.0 / sensor_cfg.rate
        self.lowpass = sensor_cfg.lowpass
        self.delay_samples = int(round(sensor_cfg.delay * sensor_cfg.rate))
        self._a = 1.0 - math.exp(-2.0 * math.pi * self.lowpass * self.period) if self.lowpass else 1.0
        self._plain = not self.lowpass and not self.delay_samples     # sampling only
        self.reset()

    def reset(self) -> None:
        self._next = 0.0
        self._buffer: list[float] = []
        self._filtered: float | None = None
        self.output = 0.0

    def due(self, t: float) -> bool:
        """Whether a sample is due at time t [s] (and, if so, schedule the next one)."""
        if t + 1e-12 < self._next:
            return False
        self._next = (math.floor(t / self.period + 1e-9) + 1) * self.period
        return True

    def push(self, raw: float) -> float:
        """Take one sample: low-pass, delay; returns (and holds) the output."""
        if self.lowpass > 0.0:
            if self._filtered is None:
                self._filtered = raw
            self._filtered += self._a * (raw - self._filtered)
            raw = self._filtered
        if self.delay_samples:
            buf = self._buffer
            if not buf:
                buf.extend([raw] * self.delay_samples)
            buf.append(raw)
            if len(buf) > self.delay_samples + 1:
                del buf[0]
            raw = buf[0] if len(buf) > self.delay_samples else 0.0
        self.output = raw
        return raw

    def update(self, t: float, value: float) -> float:
        """Sample ``value`` if a sample is due at t; return the held output."""
        if t + 1e-12 < self._next:
            return self.output
        self._next = (math.floor(t / self.period + 1e-9) + 1) * self.period
        if self._plain:
            self.output = value
            return value
        return self.push(value)


class HandCompensation:
    r"""The force a mass m feels from its hand's acceleration, :math:`m\ddot y_t`, through the
    sensor's known path.

    :math:`\ddot y_t` is the second difference of the hand heights given at the control period
    ``dt``; subtract :meth:`update`'s value from the force before detection.

    Parameters
    ----------
    sensor_cfg : SensorConfig
        The sensor's sampling, low-pass and delay (applied to the compensation too).
    mass : float
        The yo-yo's mass as the robot believes it [kg].
    dt : float
        Control period [s].
    y0 : float
        Initial hand height [m] (the hand starts at rest).
    """

    def __init__(self, sensor_cfg: SensorConfig, mass: float, dt: float, y0: float):
        self.path = SignalPath(sensor_cfg)
        self.mass = mass
        self.dt2 = dt * dt
        self._y = (y0, y0, y0)

    def update(self, t: float, y: float) -> float:
        """Hand height y [m] at time t [s] -> m ÿ_t as the sensor would report it [N]."""
        self._y = y_ = (self._y[1], self._y[2], y)
        return self.path.update(t, self.mass * (y_[2] - 2 * y_[1] + y_[0]) / self.dt2)


class PulsePairing:
    """Pairs each real pulse with the model's own pulse for the same bottom.

    A real event is ready once a model event lies within ``window`` s of it (then the two are
    paired), or once ``window`` s have passed since it was detected with none (then it is used
    unpaired). Model events that no real event can claim any more (older than 2 ``window``) are
    dropped.

    Parameters
    ----------
    window : float
        ``observer.pairing_window`` [s].
    """

    def __init__(self, window: float):
        self.window = window
        self.real: list[dict] = []
        self.model: list[dict] = []

    def add_real(self, event: dict) -> None:
        """A detector event on the measured force (needs ``t`` and ``t_detected``)."""
        self.real.append(event)

    def add_model(self, event: dict) -> None:
        """A detector event on the predicted tension (needs ``t``)."""
        self.model.append(event)

    def due(self, t: float) -> list[tuple[dict, dict | None]]:
        """The (real event, its model event or None) pairs ready at time t [s], oldest first."""
        if not self.real:
            if self.model and t - self.model[0]["t"] >= 2 * self.window:
                self.model[:] = [m for m in self.model if t - m["t"] < 2 * self.window]
            return []
        ready = []
        for ev in list(self.real):
            match = min(self.model, key=lambda m: abs(m["t"] - ev["t"]), default=None)
            if match is not None and abs(match["t"] - ev["t"]) <= self.window:
                self.model.remove(match)
            elif t - ev["t_detected"] < self.window:
                continue                               # the model's pulse may still come
            else:
                match = None
            self.real.remove(ev)
            ready.append((ev, match))
        self.model[:] = [m for m in self.model if t - m["t"] < 2 * self.window]
        return ready


def is_self_induced(model_theta: float, theta_bottom: float, gap: float = SELF_INDUCED_GAP) -> bool:
    """Whether the model's pulse, seen at unwinding angle ``model_theta`` [rad], lies more than
    ``gap`` [rad] from its bottom ``theta_bottom``: then the hand made it, not the yo-yo."""
    return abs(model_theta - theta_bottom) > gap


def peak_ratio_speed(real_peak: float, model_peak: float, model_theta_dot: float,
                     mass: float, g: float) -> float | None:
    r"""θ̇ of the real yo-yo from its pulse peak relative to the model's [rad/s].

    With both peaks :math:`T = m(g + r\dot\theta^2)`,
    :math:`\dot\theta = \dot\theta_{model}\sqrt{(T/m - g)/(T_{model}/m - g)}` (r cancels).
    None when either peak is not above the weight.
    """
    num, den = real_peak / mass - g, model_peak / mass - g
    if num > 0.0 and den > 0.0:
        return model_theta_dot * math.sqrt(num / den)
    return None
