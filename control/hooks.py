"""Hooks of the closed loop (:class:`yoyo.control.loop.ClosedLoop`): the interface, the stop
rules and the progress bar.

A hook sees every tick of the loop at fixed points, in the order the hooks were given:

- ``start(loop)`` once, before the first tick;
- ``command(loop, t, u) -> u`` on the robot's hand force [N] before it reaches the plant;
- ``reading(loop, reading) -> reading`` on what the plant offers before the robot sees it;
- ``event(loop, record)`` for each bottom event the robot handled in this tick;
- ``after_step(loop)`` at the end of every tick; raise :class:`StopRun` to end the run;
- ``finish(loop, result)`` once, with the :class:`~yoyo.control.loop.RunResult`.

Faults (:mod:`yoyo.control.faults`) use ``command`` and ``reading``; the Rerun recorder
(:class:`yoyo.tools.viewer.rerun_logger.RunLogger`) ``after_step`` and ``event``; the stop rules and the
progress bar ``after_step``.
"""

from __future__ import annotations

import sys

from yoyo.config import Config
from yoyo.observer.analytic.dynamics import Phase

__all__ = ["Hook", "StopRun", "StopRules", "Progress"]


class StopRun(Exception):
    """Raised by a hook to end the run with a status (e.g. 'lost') and a one-line reason."""

    def __init__(self, status: str, reason: str):
        super().__init__(reason)
        self.status, self.reason = status, reason


class Hook:
    """A hook that does nothing; subclass it and override what you need."""

    def start(self, loop) -> None:
        pass

    def command(self, loop, t: float, u: float) -> float:
        return u

    def reading(self, loop, reading):
        return reading

    def event(self, loop, record: dict) -> None:
        pass

    def after_step(self, loop) -> None:
        pass

    def finish(self, loop, result) -> None:
        pass


class StopRules(Hook):
    """The trick is lost when the yo-yo winds up fully on the right (it hit the hand), when it
    has passed no bottom for ``run.max_silence`` s (it died; both ground truth), or when the robot
    has accepted no bottom for ``run.max_blind`` s (it lost the yo-yo)."""

    def __init__(self, cfg: Config):
        self.max_silence = cfg.run.max_silence
        self.max_blind = cfg.run.max_blind

    def after_step(self, loop) -> None:
        plant = loop.plant
        if plant.theta() <= 0.0 and plant.phase() == Phase.RIGHT:
            raise StopRun("lost", "the yo-yo wound up fully on the right and hit the hand")
        t = plant.time
        if t > self.max_silence:
            bottoms = plant.events.bottoms
            last = bottoms[-1]["t"] if bottoms else 0.0
            if t - last > self.max_silence:
                raise StopRun("lost", f"the yo-yo passed no bottom for {self.max_silence:g} s "
                                      "(run.max_silence): it died")
        if t > self.max_blind and t - loop.robot.last_event_t > self.max_blind:
            raise StopRun("lost", f"the robot accepted no bottom for {self.max_blind:g} s "
                                  "(run.max_blind): it lost the yo-yo")


class Progress(Hook):
    """A tqdm progress bar over the simulated time (rate, elapsed, ETA) on stderr.

    Parameters
    ----------
    duration : float
        Simulated time of the run [s].
    enabled : bool or None
        None: only when stderr is a terminal.
    """

    def __init__(self, duration: float, enabled: bool | None = None):
        self.duration = duration
        self.enabled = sys.stderr.isatty() if enabled is None else enabled
        self.bar = None
        self._shown = 0.0

    def start(self, loop) -> None:
        if self.enabled:
            from tqdm import tqdm

            self.bar = tqdm(total=round(self.duration, 3), unit="sim s", file=sys.stderr,
                            dynamic_ncols=True, leave=True,
                            bar_format="{l_bar}{bar}| {n:.1f}/{total:.1f} sim s "
                                       "[{elapsed}<{remaining}, {rate_fmt}]")

    def after_step(self, loop) -> None:
        if self.bar is not None:
            t = loop.plant.time
            if t - self._shown >= 0.01 * self.duration:
                self.bar.update(t - self._shown)
                self._shown = t

    def finish(self, loop, result) -> None:
        if self.bar is not None:
            self.bar.update(max(0.0, loop.plant.time - self._shown))
            self.bar.close()
            self.bar = None
