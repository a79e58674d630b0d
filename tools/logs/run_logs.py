"""The robot's force log and a motion-capture log of a run, in the formats ``yoyo identify`` reads.

- :func:`force_log`: the string tension as the hand's sensor reports it (``sensor.*``: rate,
  path, bias, noise) at ``sensor.rate``, with an optional hold first: the yo-yo hangs fully wound
  at rest, held by the hand, for ``hold`` s, and the sensor reads its weight m g; the release is
  at t = ``hold``.
- :func:`mocap_log`: the centre of the yo-yo relative to the fingertip (``y`` up, 0 fully wound;
  ``x`` sideways) at a chosen frame rate, with white noise of a chosen standard deviation.
- :class:`SensorLogger`: a closed-loop hook that records what the robot reads (after faults) and
  commands, tick by tick, for ``yoyo run --sensor-log``.

Units: s, Hz, N, m. Both logs use generators seeded from ``run.seed``; the files are written by
:mod:`yoyo.tools.logs.csv_logs` (atomic, read back bit for bit).
"""

from __future__ import annotations

import numpy as np

from yoyo.config import Config
from yoyo.control.hooks import Hook
from yoyo.tools.logs.csv_logs import write_force_log, write_mocap_log
from yoyo.twin.sensor import force_log

__all__ = ["force_log", "mocap_log", "SensorLogger"]

#: stream of the mocap noise in the run's seed sequence (the sensor noise uses run.seed itself)
_MOCAP_STREAM = 1


def mocap_log(cfg: Config, t, x, y, rate: float, noise: float, hold: float = 0.0
              ) -> dict[str, np.ndarray]:
    """Motion capture of the centre at ``rate`` Hz with ``noise`` m of white noise.

    Parameters
    ----------
    t, x, y : array_like
        Times [s] from the release and the centre in the world (x sideways, y up) [m].
    rate : float
        Frame rate [Hz].
    noise : float
        Standard deviation of the white noise on each coordinate [m].
    hold : float
        Seconds held fully wound at rest before the release [s].

    Returns
    -------
    dict
        ``t`` [s], ``y`` [m] (up, relative to the fingertip, 0 fully wound), ``x`` [m].
    """
    t = np.asarray(t, dtype=float)
    n = int(np.floor((hold + t[-1]) * rate + 1e-9)) + 1
    tf = np.arange(n) / rate
    tr = np.clip(tf - hold, t[0], t[-1])             # held: the state at the release
    rng = np.random.default_rng([cfg.run.seed, _MOCAP_STREAM])
    ym = np.interp(tr, t, np.asarray(y, dtype=float)) - cfg.hand.y0 + rng.normal(0.0, noise, n)
    xm = np.interp(tr, t, np.asarray(x, dtype=float)) - cfg.hand.x0 + rng.normal(0.0, noise, n)
    return {"t": tf, "y": ym, "x": xm}


def write_logs(cfg: Config, t, tension, x, y, hold: float, sensor_path=None, mocap_path=None,
               mocap_rate: float = 60.0, mocap_noise: float = 0.0) -> None:
    """Write the sensor and/or mocap logs of an open-loop run (paths None: not written)."""
    if sensor_path:
        write_force_log(sensor_path, **force_log(cfg, t, tension, hold))
    if mocap_path:
        write_mocap_log(mocap_path, **mocap_log(cfg, t, x, y, mocap_rate, mocap_noise, hold))


class SensorLogger(Hook):
    """Records each tick what the robot reads (after faults) and the force it commands."""

    def __init__(self, path):
        self.path = path
        self.rows: list[tuple[float, float, float, float]] = []

    def after_step(self, loop) -> None:
        r = loop.reading
        self.rows.append((r.t, r.force, r.hand_y, loop.robot.command))

    def finish(self, loop, result) -> None:
        if self.rows:
            t, f, y, u = (np.array(c) for c in zip(*self.rows))
            write_force_log(self.path, t, f, y_t=y, u=u)
