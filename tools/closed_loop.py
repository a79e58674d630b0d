"""The blind closed loop: plant → force sensor → detector → ILO → energy controller → hand.

The controller never sees the yo-yo: per control tick (``run.control_rate``) the robot reads
its hand encoder and the force sensor, feeds the detector, propagates the observer with the
total force it commanded on its hand over the last tick (holding servo + pull), corrects the
observer at each detected bottom, and sets the next pull from the observer's virtual state.

Plants: ``mujoco`` (:class:`yoyo.twin.plant.Plant`, the real one) or ``analytic`` (the model
itself as a plant, θ_s held: for tests and for checking the loop logic without MuJoCo effects).
"""

from __future__ import annotations

import math
import sys
from bisect import bisect_left
from dataclasses import replace

import numpy as np
from threadpoolctl import threadpool_limits

from yoyo.config import Config
from yoyo.control.energy import EnergyController
from yoyo.observer.detector import BottomDetector
from yoyo.observer.ilo import ImpulsiveLuenbergerObserver
from yoyo.observer.model import YoyoModel
from yoyo.observer.simulate import _accel, _Recorder, _scan_step, rk4_advance
from yoyo.twin.plant import SignalPath

__all__ = ["AnalyticPlant", "make_plant", "run_closed_loop"]


class AnalyticPlant:
    """The analytic model (θ_s held, hand on the force-driven slide) behind the plant interface."""

    def __init__(self, cfg: Config, timestep: float = 2.5e-4):
        self.cfg = cfg
        self.model = YoyoModel(cfg.yoyo, replace(cfg.model, theta_s="held"),
                               replace(cfg.hand, mode="force"))
        self._dt = timestep
        from yoyo.twin.plant import Sensor

        self.sensor = Sensor(self, cfg)
        self.reset()

    def reset(self, theta_dot: float = 0.0, theta: float = 0.0) -> None:
        self.t = 0.0
        self.x = self.model.initial_state(theta=theta, theta_dot=theta_dot)
        self.k, self._tension = _accel(self.model, self.t, self.x)
        self.rec = _Recorder(self.model)
        self.model.u_y = 0.0
        self.sensor.reset()

    @property
    def time(self) -> float:
        return self.t

    @property
    def timestep(self) -> float:
        return self._dt

    def set_hand_force(self, force: float) -> None:
        self.model.u_y = float(force)
        self.k, self._tension = _accel(self.model, self.t, self.x)

    def step(self, n: int = 1) -> None:
        for _ in range(n):
            h, x1, k1, ten, switch = rk4_advance(self.model, self.t, self.x, self.k, self._dt)
            if switch is not None:
                self.rec.switch(self.t + h, x1, switch[0], switch[1])
            else:
                _scan_step(self.model, self.rec, self.t, self.x, x1, self.k, k1, h)
            if self.model.spool.phase(x1[0]) == 1:
                self.rec._peak = max(self.rec._peak, ten)
            self.t, self.x, self.k, self._tension = self.t + h, x1, k1, ten

    def theta(self) -> float:
        return self.x[0]

    def theta_dot(self) -> float:
        return self.x[4]

    def phase(self) -> int:
        return int(self.model.spool.phase(self.x[0]))

    def tension(self) -> float:
        return self._tension

    def hand_position(self) -> float:
        return self.x[3]

    def hand_velocity(self) -> float:
        return self.x[7]

    def centre(self) -> np.ndarray:
        cx, cy = self.model.centre_position(self.x)
        return np.array([cx, 0.0, cy])

    @property
    def bottoms(self) -> list[dict]:
        return self.rec.bottoms

    @property
    def apexes(self) -> list[dict]:
        return self.rec.apexes


def make_plant(cfg: Config, plant: str = "mujoco"):
    """The plant for the closed loop, hand on its force-driven slide."""
    if plant == "analytic":
        return AnalyticPlant(cfg, timestep=cfg.plant.timestep)
    from yoyo.twin.plant import Plant

    return Plant.from_config(cfg, hand_mode="force")


def _progress(frac: float, width: int = 30) -> None:
    n = int(frac * width)
    sys.stderr.write(f"\r  [{'#' * n}{'.' * (width - n)}] {100 * frac:5.1f}%")
    sys.stderr.flush()


def run_closed_loop(cfg: Config, duration: float, plant: str = "mujoco", progress: bool = False,
                    logger=None) -> dict:
    """Run the gravity-pull blind for ``duration`` s; return the JSON result (DESIGN §5).

    ``logger``, if given, gets ``tick(t, plant, observer, f_meas, u)`` every control tick and
    ``event(update_dict)`` at every bottom event (the Rerun recorder implements both).

    BLAS runs single-threaded here: the loop's linear algebra is 4x4 (expm, pole placement),
    and a multithreaded OpenBLAS waking its threads for each call made the closed loop 2x
    slower on these 2-core machines (measured with ``yoyo bench``: closed_loop_vs_plant 0.36
    multithreaded, 0.68 with one thread).
    """
    with threadpool_limits(limits=1, user_api="blas"):
        return _run_closed_loop(cfg, duration, plant, progress, logger)


def _run_closed_loop(cfg: Config, duration: float, plant: str, progress: bool, logger) -> dict:
    plant_obj = make_plant(cfg, plant)
    throw = cfg.run.throw_speed
    plant_obj.reset(theta_dot=throw)
    dt_c = 1.0 / cfg.run.control_rate
    n_sub = max(1, int(round(dt_c / plant_obj.timestep)))
    dt_c = n_sub * plant_obj.timestep
    sensor = plant_obj.sensor
    detector = BottomDetector.from_config(cfg)
    obs = ImpulsiveLuenbergerObserver(cfg)
    x0 = obs.x.copy()
    x0[4] = throw * (1.0 + cfg.observer.initial_speed_error)
    obs.reinitialise(x0)
    ctrl = EnergyController(cfg.control, cfg.model_params, theta_bottom=obs.theta_bottom)
    # hand encoder history, to read y_t at a (past) event time; the last ENCODER_HISTORY s at least
    enc_t: list[float] = []
    enc_y: list[float] = []
    enc_keep = max(1, int(ENCODER_HISTORY / dt_c))
    events: list[dict] = []
    status, reason = "ok", ""
    n_ticks = int(round(duration / dt_c))
    u = 0.0
    last_event_t = 0.0
    # The same detector runs on the observer's predicted tension, passed through the sensor's
    # known low-pass and delay: a real event is paired with the model's own event for the same
    # pulse, and the real yo-yo is taken to be where the model was at its event (see
    # ImpulsiveLuenbergerObserver.correct). Unpaired real events fall back to θ_b + π/2.
    model_det = BottomDetector.from_config(cfg)
    model_path = SignalPath(cfg.sensor)
    pending_real: list[dict] = []
    model_events: list[dict] = []
    window = cfg.observer.pairing_window
    report_every = max(1, n_ticks // 100)
    compensate = cfg.detector.hand_compensation
    comp_path, comp_model_path = SignalPath(cfg.sensor), SignalPath(cfg.sensor)
    m_yoyo = cfg.model_params.m
    dt_c2 = dt_c * dt_c
    y0 = plant_obj.hand_position()
    y_hist = (y0, y0, y0)
    v_hist = (float(obs.x[3]),) * 3
    control_on = cfg.run.control
    tau = cfg.control.force_tau
    lag = 1.0 - math.exp(-dt_c / tau) if tau > 0 else 1.0
    for i in range(n_ticks):
        t = plant_obj.time
        u_cmd = ctrl.force(obs.theta, obs.theta_dot, int(obs.phase), t, detector.onset) \
            if control_on else 0.0
        u += (u_cmd - u) * lag                 # the actuator's first-order lag
        plant_obj.set_hand_force(u)
        obs.step(t + dt_c, u)
        try:
            plant_obj.step(n_sub)
        except RuntimeError as exc:            # a MuJoCo warning: the plant is not trustworthy
            status, reason = "plant-error", str(exc)
            break
        t = plant_obj.time
        enc_t.append(t)
        enc_y.append(plant_obj.hand_position())
        if len(enc_t) >= 2 * enc_keep:          # only the recent past is read: bounded memory
            del enc_t[:enc_keep], enc_y[:enc_keep]
        f = sensor.update()
        y_hist = (y_hist[1], y_hist[2], enc_y[-1])
        v_hist = (v_hist[1], v_hist[2], float(obs.x[3]))
        if compensate:
            # the string force m (g + ÿ_centre) contains m ÿ_t: the hand's own motion (the
            # push and its release). The robot knows it from its encoder; taking it out of
            # both signals leaves the yo-yo's pulse for the detectors.
            f_det = f - comp_path.update(t, m_yoyo * (y_hist[2] - 2 * y_hist[1] + y_hist[0]) / dt_c2)
            t_det = model_path.update(t, obs.tension) \
                - comp_model_path.update(t, m_yoyo * (v_hist[2] - 2 * v_hist[1] + v_hist[0]) / dt_c2)
        else:
            f_det, t_det = f, model_path.update(t, obs.tension)
        ev = detector.update(t, f_det)
        if logger is not None:
            logger.tick(t, plant_obj, obs, f, u)
        mev = model_det.update(t, t_det)
        if mev is not None:
            mev["theta"], mev["theta_dot"] = obs.theta_at(mev["t"])
            model_events.append(mev)
        if ev is not None:
            pending_real.append(ev)
        for ev in _due(pending_real, model_events, t, window):
            mev = ev.pop("_model", None)
            if mev is not None and abs(mev["theta"] - obs.theta_bottom) > SELF_INDUCED_GAP:
                # the model saw the same pulse away from its bottom: the hand's own force step
                # (a release) made it, not the yo-yo; it carries no information
                events.append({"status": "self-induced", "t_event": ev["t"], "t_detected": t,
                               "model_event_t": mev["t"], "peak_tension": ev.get("peak")})
                continue
            j = min(bisect_left(enc_t, ev["t"]), len(enc_t) - 1)
            th_meas = thd_meas = None
            if mev is not None:
                th_meas = mev["theta"]
                p = cfg.model_params
                num, den = ev["peak"] / p.m - p.g, mev["peak"] / p.m - p.g
                if num > 0 and den > 0:
                    thd_meas = mev["theta_dot"] * math.sqrt(num / den)
            upd = obs.correct(ev["t"], enc_y[j], ev.get("peak"), t_detected=t,
                              theta_measured=th_meas, theta_dot_measured=thd_meas)
            rec = upd.as_dict()
            rec.update({"peak_tension": ev.get("peak"), "impulse": ev.get("impulse"),
                        "width": ev.get("width"), "theta_dot_est": upd.theta_dot_after,
                        "paired": mev is not None,
                        "model_event_t": None if mev is None else mev["t"]})
            if upd.status != "rejected":
                rec.update(ctrl.on_bottom(ev["t"], upd.theta_dot_after))
                last_event_t = ev["t"]
            events.append(rec)
            if logger is not None:
                logger.event(rec)
        if plant_obj.phase() == 0 and plant_obj.theta() <= 0.0:
            status, reason = "lost", "the yo-yo wound up fully on the right and hit the hand"
            break
        if t - last_event_t > 3.0 and t > 3.0:
            status, reason = "lost", "no bottom for 3 s: the yo-yo died or the detector lost it"
            break
        if progress and i % report_every == 0:
            _progress(i / n_ticks)
    if progress:
        _progress(1.0)
        sys.stderr.write("\n")
    return _result(cfg, duration, plant, plant_obj, events, status, reason, ctrl)


#: hand-encoder history kept for reading y_t at an event time [s] (events are used within
#: observer.pairing_window <= 1 s of detection, and detected within detector.max_width <= 10 s)
ENCODER_HISTORY = 30.0

#: |θ̂ - θ_b - π/2| at the model's own pulse beyond which a paired pulse is self-induced [rad]
SELF_INDUCED_GAP = 1.0


def _due(pending: list[dict], model_events: list[dict], t: float, window: float) -> list[dict]:
    """Real events ready to be used now: paired with a model event, or unpaired for too long."""
    ready = []
    for ev in list(pending):
        match = min(model_events, key=lambda m: abs(m["t"] - ev["t"]), default=None)
        if match is not None and abs(match["t"] - ev["t"]) <= window:
            model_events.remove(match)
            ev["_model"] = match
        elif t - ev["t_detected"] < window:
            continue                               # the model's pulse may still come
        pending.remove(ev)
        ready.append(ev)
    # model events that no real event can claim any more
    model_events[:] = [m for m in model_events if t - m["t"] < 2 * window]
    return ready


def _result(cfg, duration, plant_name, plant, events, status, reason, ctrl) -> dict:
    true = plant.bottoms
    true_t = np.array([b["t"] for b in true]) if true else np.zeros(0)
    bottoms = []
    for ev in events:
        if ev["status"] in ("rejected", "self-induced"):
            continue
        b = {"t": ev["t_event"], "t_detected": ev["t_detected"], "peak_tension": ev["peak_tension"],
             "theta_dot_est": ev["theta_dot_est"], "V": ev.get("V"), "alpha": ev.get("alpha"),
             "E": ev.get("E"), "E_d": ev.get("E_d"), "status": ev["status"],
             "innovation": ev["innovation"], "theta_dot": None, "t_true": None}
        if true_t.size:
            j = int(np.argmin(np.abs(true_t - ev["t_event"])))
            if abs(true_t[j] - ev["t_event"]) < 0.2:
                b["theta_dot"] = true[j]["theta_dot"]
                b["t_true"] = true[j]["t"]
                thd = true[j]["theta_dot"]
                b["theta_dot_error"] = (ev["theta_dot_est"] - thd) / abs(thd)
        bottoms.append(b)
    apexes = [{"t": a["t"], "climb": a["climb"], "y": a.get("y")} for a in plant.apexes]
    result = {"plant": plant_name, "duration": duration, "status": status, "reason": reason,
              "bottoms": bottoms, "apexes": apexes,
              "rejected_events": sum(e["status"] == "rejected" for e in events),
              "self_induced_events": sum(e["status"] == "self-induced" for e in events),
              "true_bottoms": len(true), "E_d": ctrl.E_d}
    result["summary"] = summarize(result)
    return result


def summarize(result: dict) -> dict:
    """Bounces, climb mean and spread after the 10th bottom, final V, estimation errors."""
    b, a = result["bottoms"], result["apexes"]
    climbs = np.array([x["climb"] for x in a if x["climb"] is not None and np.isfinite(x["climb"])])
    t10 = b[9]["t"] if len(b) >= 10 else math.inf
    late = np.array([x["climb"] for x in a
                     if x["climb"] is not None and np.isfinite(x["climb"]) and x["t"] > t10])
    errs = np.array([abs(x["theta_dot_error"]) for x in b[3:] if x.get("theta_dot_error") is not None])
    out = {"bounces": len(b), "climb_mean": float(climbs.mean()) if climbs.size else None,
           "climb_mean_after_10": float(late.mean()) if late.size else None,
           "climb_spread_after_10": float(np.max(np.abs(late / late.mean() - 1))) if late.size else None,
           "final_V": b[-1]["V"] if b else None,
           "max_theta_dot_error_after_3": float(errs.max()) if errs.size else None,
           "mean_theta_dot_error_after_3": float(errs.mean()) if errs.size else None}
    return out
