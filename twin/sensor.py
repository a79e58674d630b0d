"""The force sensor at the robot's hand, shared by every plant (no MuJoCo here).

Its deterministic part (sampling, low-pass, delay) is :class:`~yoyo.observer.measurement.SignalPath`,
which the robot knows and also applies to its own predicted tension; :class:`ForceSensor` adds
the bias and the seeded white noise. Units: s, Hz, N.
"""

from __future__ import annotations

import math

import numpy as np

from yoyo.config import Config
from yoyo.observer.measurement import SignalPath

__all__ = ["ForceSensor"]


class ForceSensor:
    """The string tension as the hand's force sensor reports it [N].

    The true tension goes through the :class:`SignalPath`, then gets a constant bias of
    ``sensor.bias`` N and white noise of standard deviation ``sensor.noise`` N from a
    :class:`numpy.random.Generator` seeded with ``sensor.seed`` (or ``run.seed``).

    Parameters
    ----------
    cfg : Config
        ``sensor.*`` and ``run.seed``.
    """

    def __init__(self, cfg: Config):
        s = cfg.sensor
        self.path = SignalPath(s)
        self.period = self.path.period
        self.noise = s.noise
        self.bias = s.bias
        self._seed = s.seed if s.seed is not None else cfg.run.seed
        self.reset()

    def reset(self) -> None:
        self.rng = np.random.default_rng(self._seed)
        self._noise_block: list[float] = []      # drawn 4096 at a time (same numbers, less overhead)
        self._noise_i = 0
        self.path.reset()
        self.value = 0.0
        self.t_sample = -math.inf

    def update(self, t: float, tension: float) -> float:
        """Take a sample of the true ``tension`` [N] if one is due at t [s]; return the held
        output [N]."""
        path = self.path
        if not path.due(t):
            return self.value
        delayed = path.push(tension)
        if self.noise > 0.0:
            if self._noise_i >= len(self._noise_block):
                self._noise_block = self.rng.normal(0.0, self.noise, 4096).tolist()
                self._noise_i = 0
            noise = self._noise_block[self._noise_i]
            self._noise_i += 1
        else:
            noise = 0.0
        self.value = delayed + self.bias + noise
        self.t_sample = t
        return self.value


def force_log(cfg: Config, t, tension, hold: float = 0.0) -> dict[str, np.ndarray]:
    """The sensor's samples over a run sampled at (t, tension), after ``hold`` s held at rest.

    Parameters
    ----------
    cfg : Config
        ``sensor.*``, ``run.seed``, ``yoyo.m``, ``yoyo.g``, ``hand.y0``.
    t, tension : array_like
        Times [s] from the release and the true string tension [N] at them (any spacing; the
        sensor's samples are interpolated linearly from them).
    hold : float
        Seconds held before the release [s].

    Returns
    -------
    dict
        ``t`` [s] (sample times, the release at ``hold``), ``force`` [N], ``y_t`` [m], ``u`` [N].
    """
    t = np.asarray(t, dtype=float)
    tension = np.asarray(tension, dtype=float)
    period = 1.0 / cfg.sensor.rate
    n = int(np.floor((hold + t[-1]) / period + 1e-9))
    ts = np.arange(1, n + 1) * period
    weight = cfg.yoyo.m * cfg.yoyo.g
    true = np.where(ts < hold, weight, np.interp(ts - hold, t, tension))
    sensor = ForceSensor(cfg)
    force = np.array([sensor.update(tk, v) for tk, v in zip(ts, true)])
    return {"t": ts, "force": force, "y_t": np.full(n, cfg.hand.y0), "u": np.zeros(n)}
