"""The events of a yo-yo run (bottoms, apexes, phase switches), one recorder for every plant.

Both plants (:mod:`yoyo.twin.analytic_plant`, :mod:`yoyo.twin.mujoco_plant`) and the offline simulation
(:mod:`yoyo.observer.analytic.trajectory`) report through :class:`EventRecorder`, so ``yoyo simulate
--json`` has the same records whichever plant ran:

- **bottom** ``{t, theta_dot, tension, peak_tension}``: the middle of the transition
  (θ = θ_b + π/2) [s, rad/s, N, N]; ``peak_tension`` is the largest string tension seen over the
  whole transition, so a bottom is complete only when the transition ends.
- **apex** ``{t, y, climb, theta, side}``: θ̇ = 0 [s, m, m, rad]; ``climb`` is the rise of the
  centre from the end of the preceding transition (None before the first one), ``side`` the
  phase name.
- **switch** ``{t, from, to}``: a phase boundary crossed [s], phases by name.
"""

from __future__ import annotations

import math

from yoyo.observer.analytic.dynamics import Phase

__all__ = ["EventRecorder"]


class EventRecorder:
    """Collects the bottoms, apexes and switches of one run (see the module docstring)."""

    def __init__(self) -> None:
        self.bottoms: list[dict] = []
        self.apexes: list[dict] = []
        self.switches: list[dict] = []
        self._peak = -math.inf           # running max tension in the current transition [N]
        self._pending: dict | None = None
        self._y_exit: float | None = None   # centre height at the end of the last transition [m]

    def transition_tension(self, tension: float) -> None:
        """A tension sample taken inside the transition [N] (feeds ``peak_tension``)."""
        if tension > self._peak:
            self._peak = tension

    def bottom(self, t: float, theta_dot: float, tension: float) -> None:
        """The mid-transition angle was crossed at t [s] with θ̇ [rad/s] and tension [N]."""
        self._pending = {"t": t, "theta_dot": theta_dot, "tension": tension}

    def switch(self, t: float, before: Phase, after: Phase, y_centre: float) -> None:
        """A phase boundary was crossed at t [s]; ``y_centre`` is the centre's height then [m]."""
        self.switches.append({"t": t, "from": Phase(before).name.lower(),
                              "to": Phase(after).name.lower()})
        if before == Phase.TRANSITION:
            self._complete_bottom()
            self._y_exit = y_centre
        if after == Phase.TRANSITION:
            self._peak = -math.inf

    def apex(self, t: float, y_centre: float, theta: float, phase: Phase) -> None:
        """θ̇ went through zero at t [s] with the centre at height ``y_centre`` [m]."""
        climb = y_centre - self._y_exit if self._y_exit is not None else None
        self.apexes.append({"t": t, "y": y_centre, "climb": climb, "theta": theta,
                            "side": Phase(phase).name.lower()})

    def finish(self) -> None:
        """The run ended: a bottom passed in a transition that has not ended yet counts."""
        self._complete_bottom()

    def _complete_bottom(self) -> None:
        if self._pending is not None:
            self._pending["peak_tension"] = max(self._peak, self._pending["tension"])
            self.bottoms.append(self._pending)
            self._pending = None

    @property
    def last_apex_side(self) -> str | None:
        return self.apexes[-1]["side"] if self.apexes else None
