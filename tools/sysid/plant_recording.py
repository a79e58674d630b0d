"""The recording a plant calibration fits: its channels, their noise levels, the release.

Read from the CSV logs of ``yoyo identify`` (:mod:`yoyo.tools.logs.csv_logs`): ``force`` (the
hand's sensor [N]) and ``y``, ``x`` (mocap, relative to the fingertip [m]). Each channel
carries its noise level σ_c, estimated from the data's own third differences
(:func:`yoyo.observer.identify.noise_from_differences`), by which its residual is divided. The
release time is given, detected from a held force, or guessed from the mocap.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from yoyo.observer.identify import Channel, check_hand_fixed, detect_release, noise_from_differences

__all__ = ["MIN_SPAN", "CalibrationError", "WeightedChannel", "Recording", "recording_from_logs"]

#: Fewest seconds of data after the release (the first bottom comes ~0.9 s after it).
MIN_SPAN = 1.0


class CalibrationError(ValueError):
    """Bad calibration input (one-line message: what was wrong and what is allowed).

    Parameters
    ----------
    message : str
        The message; when it is about one argument, it begins with that argument's name.
    argument : str, optional
        That argument (``'keys'``, ``'force'``, ``'mocap'``, ``'release_time'``,
        ``'optimizer'``), so that a front end can name its own option instead.
    """

    def __init__(self, message: str, argument: str | None = None):
        super().__init__(message)
        self.argument = argument


@dataclass
class WeightedChannel(Channel):
    """A measured channel (:class:`yoyo.observer.identify.Channel`) with the noise level its
    residual is divided by.

    Attributes
    ----------
    sigma : float
        Noise level σ_c [the channel's unit].
    """

    sigma: float = math.nan


@dataclass
class Recording:
    """What ``yoyo calibrate`` fits: the channels and the release time guess.

    Attributes
    ----------
    channels : list of WeightedChannel
    t0 : float
        Release time (guess) [s].
    t0_source : str
        Where it came from.
    fit_t0 : bool
        Whether the calibration fits it.
    files : dict
        ``mocap``, ``force``: the logs read (None if not given).
    """

    channels: list[WeightedChannel]
    t0: float
    t0_source: str
    fit_t0: bool
    files: dict = field(default_factory=dict)

    def channel(self, name: str) -> WeightedChannel | None:
        """The channel called ``name``, or None."""
        return next((c for c in self.channels if c.name == name), None)

    @property
    def t_end(self) -> float:
        """Time of the last sample of any channel [s]."""
        return max(float(c.t[-1]) for c in self.channels)


def recording_from_logs(mocap=None, force=None, release_time: float | None = None) -> Recording:
    """Read the CSV logs (:mod:`yoyo.tools.logs.csv_logs` formats) into a :class:`Recording`.

    Parameters
    ----------
    mocap, force : path, optional
        The logs (at least one).
    release_time : float, optional
        The release [s], not fitted (default: detected, and fitted).

    Raises
    ------
    CalibrationError
        No log, an unreadable or malformed file, a moving or pushed hand, a release outside the
        data, a log too short after the release.
    """
    if not mocap and not force:
        raise CalibrationError("no recording: give a mocap and/or a force log (CSV with a header "
                               "row, SI units)")
    channels, f = [], None
    if force:
        f = _read_log(force, "force")
        channels.append(WeightedChannel("force", f["t"], f["force"],
                                        sigma=noise_from_differences(f["force"])))
    if mocap:
        d = _read_log(mocap, "mocap")
        channels.append(WeightedChannel("y", d["t"], d["y"], sigma=noise_from_differences(d["y"])))
        if "x" in d:
            channels.append(WeightedChannel("x", d["t"], d["x"], sigma=noise_from_differences(d["x"])))
    for c in channels:
        if not math.isfinite(c.sigma) or c.sigma <= 0.0:
            # a noise-free (synthetic) channel: weight it by a floor well below any sensor's
            c.sigma = 1e-6 * max(float(np.ptp(c.value)), 1e-12)
    t0, source, fit_t0 = _release(channels, f, release_time)
    t_last = max(float(c.t[-1]) for c in channels)
    if t_last - t0 < MIN_SPAN:
        raise CalibrationError(f"the log is too short: {t_last - t0:.3g} s after the release at "
                               f"{t0:.4g} s, need at least {MIN_SPAN:g} s (the first bottom comes "
                               f"~0.9 s after the release)")
    return Recording(channels, float(t0), source, fit_t0, {"mocap": mocap, "force": force})


def _read_log(path, argument: str) -> dict:
    """One log (``argument`` 'force' or 'mocap'), checked: hand fixed, and for the force no
    commanded hand force."""
    from yoyo.tools.logs.csv_logs import LogError, read_force_log, read_mocap_log

    try:
        log = read_force_log(path) if argument == "force" else read_mocap_log(path)
    except LogError as exc:
        raise CalibrationError(str(exc)) from None
    try:
        check_hand_fixed(log.get("y_t"), f"{argument} {path}")
    except ValueError as exc:
        raise CalibrationError(str(exc), argument) from None
    if argument == "force" and "u" in log and np.max(np.abs(log["u"])) > 0.0:
        raise CalibrationError(f"force {path}: column u (the commanded hand force) is nonzero "
                               f"(max {float(np.max(np.abs(log['u']))):.3g} N); calibrate replays a "
                               f"drop from a clamped hand only (allowed: u = 0)", argument)
    return log


def _release(channels: list[WeightedChannel], force_log: dict | None,
             release_time: float | None) -> tuple[float, str, bool]:
    """The release time [s], where it came from, and whether it is to be fitted."""
    t_first = min(float(c.t[0]) for c in channels)
    t_last = max(float(c.t[-1]) for c in channels)
    if release_time is not None:
        t0 = float(release_time)
        if not math.isfinite(t0) or not t_first - 1.0 <= t0 <= t_last - MIN_SPAN:
            raise CalibrationError(f"release_time {release_time!r}: must lie within the data and "
                                   f"at least {MIN_SPAN:g} s before its end ({t_first:g} .. "
                                   f"{t_last - MIN_SPAN:g} s)", "release_time")
        return t0, "given", False
    if force_log is not None:
        t0, hold = detect_release(force_log["t"], force_log["force"])
        return t0, ("detected from the force" if hold else "first sample (no hold)"), True
    return _release_from_mocap(channels[-2] if len(channels) > 1 else channels[0]), \
        "detected from the mocap", True


def _release_from_mocap(c: WeightedChannel) -> float:
    """Release guess from y(t): the frame before y leaves the rest level by 5 σ, less the time
    a fall from rest at 0.1 g (the tension takes ~90% of the weight) needs to drop 5 σ."""
    y0 = float(np.median(c.value[: max(3, min(10, c.value.size // 20))]))
    away = np.flatnonzero(c.value < y0 - 5.0 * c.sigma)
    if away.size == 0 or away[0] < 3:
        return float(c.t[0])
    return max(float(c.t[0]), float(c.t[away[0]]) - math.sqrt(2.0 * 5.0 * c.sigma / 0.981))
