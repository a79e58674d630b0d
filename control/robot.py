r"""The robot: bottom detectors, the ILO, the energy controller and the hand's force actuator.

It sees only what a robot can read (:class:`~yoyo.twin.base.Reading`: time, force sensor, hand
encoder) and its own commands. One control tick of period ``dt`` (``1 / run.control_rate``) is

1. :meth:`Robot.act` at time t: the controller's force from the observer's virtual yo-yo,
   through the actuator's first-order lag (``control.force_tau``), which is what reaches the
   hand; the observer propagates its model to t + dt with that force held;
2. the plant runs to t + dt;
3. :meth:`Robot.sense` with the reading at t + dt: hand compensation, the detectors on the
   measured force and on the model's predicted tension, the pairing of their pulses, the
   self-induced-pulse gate and the ILO's corrections (:mod:`yoyo.observer.measurement`); the
   controller's α is updated at every accepted bottom.

:attr:`Robot.records` holds one dict per bottom event as the robot handled it.
"""

from __future__ import annotations

import math
from bisect import bisect_left

from yoyo.config import Config
from yoyo.control.energy import EnergyController
from yoyo.observer.detector import BottomDetector
from yoyo.observer.ilo.luenberger import THETA, THETA_DOT, Y_T, ImpulsiveLuenbergerObserver
from yoyo.observer.measurement import (
    HandCompensation,
    PulsePairing,
    SignalPath,
    is_self_induced,
    peak_ratio_speed,
)
from yoyo.observer.online import OnlineFriction
from yoyo.twin.base import Reading

__all__ = ["Robot"]

#: encoder history kept to look up the hand height at a past event time [s]
ENCODER_HISTORY = 2.0


class Robot:
    """Detectors + ILO + energy controller + actuator lag (see the module docstring).

    Parameters
    ----------
    cfg : Config
        ``model.*`` (what the observer believes), ``observer.*``, ``detector.*``, ``sensor.*``
        (the known signal path), ``control.*``, ``hand.*``, ``run.control``,
        ``run.throw_speed`` (the robot's own throw: the observer's initial θ̇).
    dt : float
        Control period [s].
    friction_std : float, optional
        The standard deviation of the believed e [N s/rad] (the drop calibration's), where the
        on-line re-identification (``observer.online = window``) starts from; default
        :data:`~yoyo.observer.online.PRIOR` × e.
    """

    def __init__(self, cfg: Config, dt: float, friction_std: float | None = None):
        self.cfg = cfg
        self.dt = dt
        self.detector = BottomDetector.from_config(cfg)
        self.observer = obs = ImpulsiveLuenbergerObserver(cfg)
        x0 = obs.x.copy()
        x0[THETA_DOT] = cfg.run.throw_speed * (1.0 + cfg.observer.initial_speed_error)
        obs.reinitialise(x0)
        self.controller = EnergyController(cfg.control, cfg.model_params, theta_bottom=obs.theta_bottom)
        # the same detector on the observer's predicted tension, through the sensor's known path
        self.model_detector = BottomDetector.from_config(cfg)
        self._model_path = SignalPath(cfg.sensor)
        self.pairing = PulsePairing(cfg.observer.pairing_window)
        m, y0 = cfg.model_params.m, cfg.hand.y0
        self._compensate = cfg.detector.hand_compensation
        self._comp = HandCompensation(cfg.sensor, m, dt, y0)
        self._comp_model = HandCompensation(cfg.sensor, m, dt, float(obs.x[Y_T]))
        self._control_on = cfg.run.control
        self._offset = cfg.observer.force_offset
        tau = cfg.control.force_tau
        self._lag = 1.0 - math.exp(-dt / tau) if tau > 0 else 1.0
        self.command = 0.0                   # the force reaching the hand now [N]
        self._enc_t: list[float] = []
        self._enc_y: list[float] = []
        self.records: list[dict] = []
        self.last_event_t = 0.0              # last accepted bottom [s]
        self.online = None
        if cfg.observer.online == "window":
            self.online = OnlineFriction(cfg, obs.model, dt, cfg.model_params.e, friction_std)

    # -- one tick -------------------------------------------------------------------------------

    def act(self, t: float) -> float:
        """The hand force for [t, t + dt) [N]; the observer propagates to t + dt with it."""
        obs = self.observer
        if self._control_on:
            x = obs.x
            th = x.item(THETA)
            u_cmd = self.controller.force(th, x.item(THETA_DOT), obs.model.spool.phase(th), t,
                                          self.detector.onset)
        else:
            u_cmd = 0.0
        self.command += (u_cmd - self.command) * self._lag       # the actuator's first-order lag
        obs.step(t + self.dt, self.command)
        if self.online is not None:
            self.online.tick(t, self.command)
        return self.command

    def sense(self, reading: Reading) -> list[dict]:
        """Take the reading at the end of a tick; return the bottom events handled now."""
        t, f, y = reading
        if self._offset:
            f = f - self._offset                # the bias the drop calibration found
        obs = self.observer
        self._remember_encoder(t, y)
        predicted = self._model_path.update(t, obs.tension)
        if self._compensate:
            f = f - self._comp.update(t, y)
            predicted -= self._comp_model.update(t, float(obs.x[Y_T]))
        ev = self.detector.update(t, f)
        mev = self.model_detector.update(t, predicted)
        if mev is not None:
            mev["theta"], mev["theta_dot"] = obs.theta_at(mev["t"])
            self.pairing.add_model(mev)
        if ev is not None:
            self.pairing.add_real(ev)
        handled = [self._handle(ev, mev, t) for ev, mev in self.pairing.due(t)]
        self.records.extend(handled)
        return handled

    # -- parts ----------------------------------------------------------------------------------

    def _remember_encoder(self, t: float, y: float) -> None:
        self._enc_t.append(t)
        self._enc_y.append(y)
        n = int(ENCODER_HISTORY / self.dt)
        if len(self._enc_t) > 2 * n:
            del self._enc_t[:n], self._enc_y[:n]

    def encoder_at(self, t: float) -> float:
        """The hand height the encoder read at (or just after) a past time t [s]."""
        j = min(bisect_left(self._enc_t, t), len(self._enc_t) - 1)
        return self._enc_y[j]

    def _handle(self, ev: dict, mev: dict | None, t: float) -> dict:
        """One real pulse (with the model's, if paired): drop it as self-induced, or correct."""
        obs = self.observer
        if mev is not None and is_self_induced(mev["theta"], obs.theta_bottom):
            return {"status": "self-induced", "t_event": ev["t"], "t_detected": t,
                    "model_event_t": mev["t"], "peak_tension": ev.get("peak")}
        th_meas = thd_meas = None
        if mev is not None:
            p = self.cfg.model_params
            th_meas = mev["theta"]
            thd_meas = peak_ratio_speed(ev["peak"], mev["peak"], mev["theta_dot"], p.m, p.g)
        upd = obs.correct(ev["t"], self.encoder_at(ev["t"]), ev.get("peak"), t_detected=t,
                          theta_measured=th_meas, theta_dot_measured=thd_meas)
        rec = upd.as_dict()
        rec.update({"peak_tension": ev.get("peak"), "impulse": ev.get("impulse"),
                    "width": ev.get("width"), "theta_dot_est": upd.theta_dot_after,
                    "paired": mev is not None,
                    "model_event_t": None if mev is None else mev["t"]})
        if upd.status != "rejected":
            single = upd.status == "corrected" and upd.missed == 0
            rec.update(self.controller.on_bottom(ev["t"], upd.theta_dot_after, single))
            self.last_event_t = ev["t"]
            if self.online is not None:
                self._reidentify(ev["t"], single)
        return rec

    def _reidentify(self, t: float, single: bool) -> None:
        """Hand the accepted bottom to the on-line re-identification; believe what it returns."""
        e = self.online.bottom(t, self.observer.corrected_state, single)
        if e is not None:
            self.observer.prop.fast.friction = e      # the virtual yo-yo's, from now on
            self.controller.set_friction(e)

    def close(self) -> None:
        """Stop what runs beside the loop (the on-line fit's worker)."""
        if self.online is not None:
            self.online.close()
