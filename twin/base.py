r"""What every plant offers: the :class:`Plant` protocol, the robot's :class:`Reading`, and
:class:`PlantError`.

A plant is the "real" yo-yo on the robot's hand slide. It is stepped by the closed loop
(:class:`yoyo.control.loop.ClosedLoop`), gets the controller's hand force, and offers two
kinds of output, kept apart on purpose:

- what a **robot can read** (:meth:`Plant.read`): the force sensor's sample and the hand
  encoder, at the current time — the only input of :class:`yoyo.control.robot.Robot`;
- the **ground truth** a test or a recording may look at: θ, θ̇, phase, tension, hand, centre,
  string, disc orientation, the extra effects (MuJoCo), and the events (:attr:`Plant.events`).

Conventions (the analytic model's, :mod:`yoyo.observer.analytic.dynamics`): θ is the unwinding (spin) angle
relative to the string, 0 fully wound; phases :class:`~yoyo.observer.analytic.dynamics.Phase` (right
θ < θ_b, transition, left θ >= θ_b + π); the bottom is θ = θ_b + π/2. World frame: x
horizontal, y out of the motion plane, z up (MuJoCo's); SI units throughout.

Implementations: :class:`yoyo.twin.analytic_plant.AnalyticPlant` (the model itself, no MuJoCo) and
:class:`yoyo.twin.mujoco_plant.MujocoPlant`.
"""

from __future__ import annotations

from typing import NamedTuple, Protocol, runtime_checkable

import numpy as np

from yoyo.observer.analytic.dynamics import Phase
from yoyo.observer.analytic.events import EventRecorder

__all__ = ["Plant", "PlantError", "Reading", "Phase", "servo_feedforward"]


def servo_feedforward(cfg) -> float:
    """The static weight the hand's holding servo adds, (m + m_t) g of what the robot believes
    (``model.params``; after a drop calibration, the identified m) [N]; 0 without
    ``hand.feedforward``. The robot's hand knows its own slide (m_t) but not the true yo-yo: a
    belief off by Δm lets the hand sag by Δm g / ``hand.kp`` while it holds."""
    p = cfg.model_params
    return (p.m + p.m_t) * p.g if cfg.hand.feedforward else 0.0


class PlantError(RuntimeError):
    """The plant cannot be trusted any more (a MuJoCo warning, a non-finite state); names why."""


class Reading(NamedTuple):
    """What the robot reads at one control tick.

    Attributes
    ----------
    t : float
        Time of the reading [s].
    force : float
        The force sensor's current output [N] (string tension, with the sensor's path, bias and
        noise; faults act on it between the plant and the robot).
    hand_y : float
        Hand height from the encoder [m].
    """

    t: float
    force: float
    hand_y: float


@runtime_checkable
class Plant(Protocol):
    """The interface both plants satisfy (see the module docstring)."""

    #: 'analytic' or 'mujoco'
    name: str
    #: bottoms, apexes and phase switches so far (ground truth)
    events: EventRecorder

    @property
    def time(self) -> float:
        """Simulated time [s]."""

    @property
    def timestep(self) -> float:
        """Integration step [s]; the control period is an integer multiple of it."""

    def reset(self, theta: float = 0.0, theta_dot: float = 0.0) -> None:
        """Start again at t = 0 at unwinding angle θ [rad] spinning at θ̇ [rad/s], string
        vertical, hand at rest at ``hand.y0``; events and the sensor are reset."""

    def set_hand_force(self, force: float) -> None:
        """The controller's vertical force on the hand beyond the holding servo [N], held
        until the next call."""

    def set_hand_feedforward(self, weight: float) -> None:
        """The static weight the holding servo carries [N]: the robot's belief of (m + m_t) g
        (:func:`servo_feedforward`), never the true yo-yo's."""

    def step(self, n: int = 1) -> None:
        """Advance ``n`` timesteps; raise :class:`PlantError` if the plant became untrustworthy."""

    def read(self) -> Reading:
        """The robot's view now: the force sensor's output and the hand encoder."""

    # -- ground truth --------------------------------------------------------------------------

    def theta(self) -> float:
        """Unwinding angle θ [rad]."""

    def theta_dot(self) -> float:
        """Spin rate θ̇ [rad/s]."""

    def phase(self) -> Phase:
        """The phase θ lies in."""

    def tension(self) -> float:
        """True string tension at the hand [N]."""

    def hand_position(self) -> float:
        """True hand height y_t [m]."""

    def centre(self) -> np.ndarray:
        """Yo-yo centre (x, y, z) in the world [m]."""

    def string_points(self) -> tuple[np.ndarray, np.ndarray]:
        """(hand end, point where the string leaves the axle) in the world [m]."""

    def disc_quat(self) -> np.ndarray:
        """Orientation of the yo-yo (w, x, y, z)."""

    def effects(self) -> dict[str, float]:
        """Current values of the effects the analytic model lacks (twist [rad], tilt [rad],
        stretch [m], swing [rad], contacts [-]); empty when the plant has none."""
