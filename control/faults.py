"""Fault injection between the plant and the robot: the ``faults.*`` config section.

Each fault is a :class:`~yoyo.control.hooks.Hook` of the closed loop that changes what the
robot reads (:meth:`reading`) or what reaches the plant from the robot (:meth:`command`). Each
has its own random generator, seeded from ``run.seed`` and the fault's name, so one fault's
draws do not depend on which other faults are on. Units: s, Hz, N.

Reading faults, in the order they act on each sample: timestamp jitter, missed bottoms,
spurious pulses, spikes, bias drift, saturation, sample drop. Command faults: command delay,
hand kicks.
"""

from __future__ import annotations

import math
import zlib
from collections import deque

import numpy as np

from yoyo.config import Config
from yoyo.control.hooks import Hook
from yoyo.observer.analytic.dynamics import Phase
from yoyo.twin.base import Reading

__all__ = ["fault_hooks", "TimestampJitter", "MissedBottoms", "SpuriousPulses", "Spikes",
           "BiasDrift", "Saturation", "SampleDrop", "CommandDelay", "HandKicks"]


def _rng(cfg: Config, name: str) -> np.random.Generator:
    """A generator for one fault: seeded by (run.seed, a stable hash of the fault's name)."""
    return np.random.default_rng([cfg.run.seed, zlib.crc32(name.encode())])


class TimestampJitter(Hook):
    """Each sample is taken ``sigma`` s (normal) off its time stamp: the force the robot reads is
    the signal at t + δ, interpolated from the last two readings (δ clipped to ±2 periods)."""

    def __init__(self, cfg: Config):
        self.sigma = cfg.faults.timestamp_jitter
        self.rng = _rng(cfg, "timestamp_jitter")
        self._prev: Reading | None = None

    def reading(self, loop, r: Reading) -> Reading:
        prev, self._prev = self._prev, r
        if prev is None or r.t <= prev.t:
            return r
        h = r.t - prev.t
        d = min(max(self.rng.normal(0.0, self.sigma), -2.0 * h), 2.0 * h)
        return r._replace(force=r.force + d * (r.force - prev.force) / h)


class MissedBottoms(Hook):
    """With probability ``p`` a bottom pulse never reaches the sensor: from the start of the
    transition (ground truth) until ``tail`` s after its end the robot reads the baseline: the
    mean of the readings of the ``window`` s before it, plus m ÿ_t (the yo-yo's true mass times
    the hand's acceleration from the encoder, which the string force always carries), plus the
    sensor's white noise.

    ``pattern``, if given, replaces the random draw: the k-th bottom is missed when
    ``pattern(k)`` is true (k counts bottoms from 0), for tests and scripted scenarios.
    """

    def __init__(self, cfg: Config, pattern=None, tail: float = 0.03, window: float = 0.05):
        self.p = cfg.faults.missed_bottoms
        self.noise = cfg.sensor.noise
        self.mass = cfg.yoyo.m
        self._y: tuple = ()
        self.rng = _rng(cfg, "missed_bottoms")
        self.pattern = pattern
        self.tail = tail
        self._recent: deque[float] = deque(maxlen=max(2, int(round(window * cfg.sensor.rate))))
        self._k = 0
        self._in = False
        self._miss = False
        self._end: float | None = None
        self._level = 0.0
        self.missed: list[float] = []        # start times of the pulses hidden [s]

    def reading(self, loop, r: Reading) -> Reading:
        self._y = (*self._y[-2:], (r.t, r.hand_y))
        inside = loop.plant.phase() == Phase.TRANSITION
        if inside and not self._in:                 # a transition begins: draw for this pulse
            self._in, self._end = True, None
            self._miss = (self.pattern(self._k) if self.pattern is not None
                          else bool(self.rng.random() < self.p))
            self._k += 1
            self._level = sum(self._recent) / len(self._recent) if self._recent else r.force
            if self._miss:
                self.missed.append(r.t)
        elif self._in and not inside and self._end is None:
            self._end = r.t + self.tail
        if self._in and self._end is not None and r.t > self._end:
            self._in = False
        if self._in and self._miss:
            f = self._level + (self.rng.normal(0.0, self.noise) if self.noise else 0.0)
            if len(self._y) == 3:
                (t0, y0), (t1, y1), (t2, y2) = self._y
                f += self.mass * (y2 - 2.0 * y1 + y0) / ((t2 - t1) * (t1 - t0))
            return r._replace(force=f)
        self._recent.append(r.force)
        return r


class SpuriousPulses(Hook):
    """Pulse-shaped bumps (raised cosine, ``faults.spurious_width`` s wide, ``faults.spurious_size``
    N high) arriving as a Poisson process at ``faults.spurious_pulses`` Hz.

    ``times``, if given, replaces the Poisson process: the pulses start at these times [s],
    for tests and scripted scenarios.
    """

    def __init__(self, cfg: Config, times=None):
        f = cfg.faults
        self.rate, self.size, self.width = f.spurious_pulses, f.spurious_size, f.spurious_width
        self.rng = _rng(cfg, "spurious_pulses")
        self._next: float | None = None
        self._scripted = sorted(times) if times is not None else None
        self.starts: list[float] = []

    def reading(self, loop, r: Reading) -> Reading:
        if self._scripted is not None:
            while self._scripted and r.t >= self._scripted[0]:
                self.starts.append(self._scripted.pop(0))
        else:
            if self._next is None:
                self._next = r.t + self.rng.exponential(1.0 / self.rate)
            while r.t >= self._next:
                self.starts.append(self._next)
                self._next += self.rng.exponential(1.0 / self.rate)
        add = 0.0
        for t0 in self.starts[-4:]:
            s = (r.t - t0) / self.width
            if 0.0 <= s <= 1.0:
                add += self.size * 0.5 * (1.0 - math.cos(2.0 * math.pi * s))
        return r._replace(force=r.force + add) if add else r


class Spikes(Hook):
    """Single-sample spikes of ±``faults.spike_size`` N at ``faults.spikes`` Hz (Bernoulli per
    sample)."""

    def __init__(self, cfg: Config):
        self.rate, self.size = cfg.faults.spikes, cfg.faults.spike_size
        self.rng = _rng(cfg, "spikes")
        self._t: float | None = None
        self.times: list[float] = []

    def reading(self, loop, r: Reading) -> Reading:
        h = r.t - self._t if self._t is not None else 0.0
        self._t = r.t
        u, sign = self.rng.random(2)
        if u < self.rate * h:
            self.times.append(r.t)
            return r._replace(force=r.force + (self.size if sign < 0.5 else -self.size))
        return r


class BiasDrift(Hook):
    """A random-walk bias, ``faults.bias_drift`` N/√s: b += σ √Δt N(0, 1) per reading."""

    def __init__(self, cfg: Config):
        self.sigma = cfg.faults.bias_drift
        self.rng = _rng(cfg, "bias_drift")
        self.bias = 0.0
        self._t: float | None = None

    def reading(self, loop, r: Reading) -> Reading:
        if self._t is not None and r.t > self._t:
            self.bias += self.sigma * math.sqrt(r.t - self._t) * self.rng.normal()
        self._t = r.t
        return r._replace(force=r.force + self.bias)


class Saturation(Hook):
    """The sensor clips at ±``faults.saturation`` N."""

    def __init__(self, cfg: Config):
        self.limit = cfg.faults.saturation

    def reading(self, loop, r: Reading) -> Reading:
        f = min(max(r.force, -self.limit), self.limit)
        return r._replace(force=f) if f != r.force else r


class SampleDrop(Hook):
    """With probability ``faults.sample_drop`` a sample is lost: the robot reads the last one."""

    def __init__(self, cfg: Config):
        self.p = cfg.faults.sample_drop
        self.rng = _rng(cfg, "sample_drop")
        self._last: float | None = None
        self.dropped = 0

    def reading(self, loop, r: Reading) -> Reading:
        if self._last is not None and self.rng.random() < self.p:
            self.dropped += 1
            return r._replace(force=self._last)
        self._last = r.force
        return r


class CommandDelay(Hook):
    """The hand gets the command ``faults.command_delay`` s late (whole control ticks; 0 before)."""

    def __init__(self, cfg: Config, dt: float):
        self.n = int(round(cfg.faults.command_delay / dt))
        self._queue: deque[float] = deque([0.0] * self.n)

    def command(self, loop, t: float, u: float) -> float:
        self._queue.append(u)
        return self._queue.popleft()


class HandKicks(Hook):
    """At each time of ``faults.hand_kick`` the hand is pushed down with a constant force of
    ``kick_impulse / kick_duration`` N for ``kick_duration`` s, on top of the robot's command (the
    robot does not know)."""

    def __init__(self, cfg: Config):
        f = cfg.faults
        self.times, self.duration = f.hand_kick, f.kick_duration
        self.force = f.kick_impulse / f.kick_duration

    def command(self, loop, t: float, u: float) -> float:
        for tk in self.times:
            if tk <= t + 1e-12 < tk + self.duration:
                return u - self.force
        return u


def fault_hooks(cfg: Config, dt: float) -> list[Hook]:
    """The faults ``cfg.faults`` switches on, in the order they act; ``dt`` is the control period."""
    f = cfg.faults
    hooks: list[Hook] = []
    if f.timestamp_jitter > 0.0:
        hooks.append(TimestampJitter(cfg))
    if f.missed_bottoms > 0.0:
        hooks.append(MissedBottoms(cfg))
    if f.spurious_pulses > 0.0 and f.spurious_size > 0.0:
        hooks.append(SpuriousPulses(cfg))
    if f.spikes > 0.0 and f.spike_size > 0.0:
        hooks.append(Spikes(cfg))
    if f.bias_drift > 0.0:
        hooks.append(BiasDrift(cfg))
    if f.saturation > 0.0:
        hooks.append(Saturation(cfg))
    if f.sample_drop > 0.0:
        hooks.append(SampleDrop(cfg))
    if f.command_delay > 0.0:
        hooks.append(CommandDelay(cfg, dt))
    if f.hand_kick and f.kick_impulse > 0.0:
        hooks.append(HandKicks(cfg))
    return hooks
