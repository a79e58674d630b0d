"""The analytic model as a plant: θ_s held, the hand on its force-driven slide (no MuJoCo).

For tests and for checking the loop logic without the MuJoCo plant's extra effects: it is the
observer's own model (with the *true* ``yoyo.*`` parameters), stepped by fixed-step RK4 that
never straddles a phase boundary (:func:`yoyo.observer.analytic.trajectory.rk4_advance`).
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from yoyo.config import Config
from yoyo.observer.analytic.dynamics import Phase, YoyoModel
from yoyo.observer.analytic.events import EventRecorder
from yoyo.observer.analytic.trajectory import derivative, rk4_advance, scan_step
from yoyo.twin.base import PlantError, Reading, servo_feedforward
from yoyo.twin.sensor import ForceSensor

__all__ = ["AnalyticPlant"]


class AnalyticPlant:
    """The analytic yo-yo behind the :class:`~yoyo.twin.base.Plant` interface.

    Parameters
    ----------
    cfg : Config
        ``yoyo.*`` (the true yo-yo), ``model.*`` (variant, coupling; θ_s is held), ``hand.*``
        (servo), ``sensor.*``, ``plant.timestep`` (the RK4 step [s]).
    """

    name = "analytic"

    def __init__(self, cfg: Config):
        self.cfg = cfg
        self.model = YoyoModel(cfg.yoyo, replace(cfg.model, theta_s="held"),
                               replace(cfg.hand, mode="force"))
        self.model.feedforward = servo_feedforward(cfg)     # the servo carries the believed weight
        self._dt = cfg.plant.timestep
        self.sensor = ForceSensor(cfg)
        self.reset()

    def reset(self, theta: float = 0.0, theta_dot: float = 0.0) -> None:
        self.t = 0.0
        self._steps = 0
        self.x = self.model.initial_state(theta=theta, theta_dot=theta_dot)
        self.model.u_y = 0.0
        self.k, self._tension = derivative(self.model, self.t, self.x)
        self.events = EventRecorder()
        self.sensor.reset()

    @property
    def time(self) -> float:
        return self.t

    @property
    def timestep(self) -> float:
        return self._dt

    def set_hand_force(self, force: float) -> None:
        self.model.u_y = float(force)
        self.k, self._tension = derivative(self.model, self.t, self.x)

    def set_hand_feedforward(self, weight: float) -> None:
        self.model.feedforward = float(weight)
        self.k, self._tension = derivative(self.model, self.t, self.x)

    def step(self, n: int = 1) -> None:
        model, ev = self.model, self.events
        self._steps += n
        t_end = self._steps * self._dt          # exactly n steps on: a step that lands on a
        while self.t < t_end - 1e-12:           # phase boundary is completed by a second one
            h, x1, k1, ten, switch = rk4_advance(model, self.t, self.x, self.k, min(self._dt, t_end - self.t))
            if switch is not None:
                ev.switch(self.t + h, switch[0], switch[1], model.centre_position(x1)[1])
            else:
                scan_step(model, ev, self.t, self.x, x1, self.k, k1, h)
            if model.spool.phase(x1[0]) == Phase.TRANSITION:
                ev.transition_tension(ten)
            self.t, self.x, self.k, self._tension = self.t + h, x1, k1, ten
        if not math.isfinite(self.x[0] + self.x[4]):
            raise PlantError(f"analytic plant: non-finite state at t = {self.t:.6f} s")

    def read(self) -> Reading:
        return tuple.__new__(Reading, (self.t, self.sensor.update(self.t, self._tension), self.x[3]))

    # -- ground truth ---------------------------------------------------------------------------

    def theta(self) -> float:
        return self.x[0]

    def theta_dot(self) -> float:
        return self.x[4]

    def phase(self) -> Phase:
        return self.model.spool.phase(self.x[0])

    def tension(self) -> float:
        return self._tension

    def hand_position(self) -> float:
        return self.x[3]

    def centre(self) -> np.ndarray:
        cx, cy = self.model.centre_position(self.x)
        return np.array([cx, 0.0, cy])

    def string_points(self) -> tuple[np.ndarray, np.ndarray]:
        x = self.x
        L = self.model.spool.length_radius(x[0])[0]
        hand = np.array([x[2], 0.0, x[3]])
        return hand, hand + np.array([L * math.sin(x[1]), 0.0, -L * math.cos(x[1])])

    def disc_quat(self) -> np.ndarray:
        a = 0.5 * (self.x[0] - self.x[1])            # the rotation θ - θ_s about +y
        return np.array([math.cos(a), 0.0, math.sin(a), 0.0])

    def effects(self) -> dict[str, float]:
        return {}
