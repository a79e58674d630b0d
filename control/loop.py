"""The blind closed loop: plant → (faults) → robot → (faults) → plant, with hooks around it.

:class:`ClosedLoop` steps a :class:`~yoyo.twin.base.Plant` and a :class:`~yoyo.control.robot.Robot`
one control tick at a time, in the shape of dm_control's ``Environment.step``::

    u = robot.act(t)                       # controller + actuator; the observer runs ahead
    u = hook.command(loop, t, u) ...       # faults on the command
    plant.set_hand_force(u); plant.step(n_substeps)
    reading = hook.reading(loop, plant.read()) ...   # faults on what the robot reads
    records = robot.sense(reading)         # detection, pairing, ILO corrections
    hook.event(loop, record) ...; hook.after_step(loop) ...

The control period ``1 / run.control_rate`` must be an integer multiple of the plant's timestep.
:meth:`ClosedLoop.run` returns a :class:`RunResult`, whose :meth:`~RunResult.to_json` is the
``yoyo run`` contract of DESIGN §5. Plants: ``mujoco`` (:class:`~yoyo.twin.mujoco_plant.MujocoPlant`)
or ``analytic`` (:class:`~yoyo.twin.analytic_plant.AnalyticPlant`, which never imports MuJoCo).
"""

from __future__ import annotations

import gc
import math
from collections.abc import Iterable
from dataclasses import dataclass, field

import numpy as np
from threadpoolctl import threadpool_limits

from yoyo.config import Config, ConfigError
from yoyo.control.drift import check_plant, drift_hooks
from yoyo.control.faults import fault_hooks
from yoyo.control.hooks import Hook, Progress, StopRules, StopRun
from yoyo.control.robot import Robot
from yoyo.twin.base import Plant, PlantError, Reading, servo_feedforward

__all__ = ["ClosedLoop", "RunResult", "make_plant", "control_substeps", "run_closed_loop", "summarize",
           "true_yoyo", "TRUTH_KEYS"]


def make_plant(cfg: Config, plant: str = "mujoco") -> Plant:
    """The plant for the closed loop, hand on its force-driven slide: 'mujoco' or 'analytic'."""
    if plant == "analytic":
        from yoyo.twin.analytic_plant import AnalyticPlant

        return AnalyticPlant(cfg)
    if plant == "mujoco":
        from yoyo.twin.mujoco_plant import MujocoPlant

        return MujocoPlant(cfg, hand_mode="force")
    raise ConfigError(f"plant: {plant!r} is not allowed, choose one of mujoco, analytic")


def control_substeps(control_period: float, timestep: float) -> int:
    """Plant steps per control tick; the period must be an integer multiple of the timestep."""
    n = round(control_period / timestep)
    if n < 1 or abs(n * timestep - control_period) > 1e-9 * control_period:
        raise ConfigError(f"run.control_rate: the control period {control_period:.6g} s must be an "
                          f"integer multiple of plant.timestep = {timestep:.6g} s")
    return int(n)


class ClosedLoop:
    """A plant and a robot stepped together (see the module docstring).

    Parameters
    ----------
    plant : Plant
    robot : Robot
    cfg : Config
        ``run.control_rate``, ``run.throw_speed`` and what the default hooks need.
    hooks : iterable of Hook
        Always-on hooks (e.g. faults); :meth:`run` adds its own per run.
    """

    def __init__(self, plant: Plant, robot: Robot, cfg: Config, hooks: Iterable[Hook] = ()):
        self.plant, self.robot, self.cfg = plant, robot, cfg
        self.dt = 1.0 / cfg.run.control_rate
        self.n_substeps = control_substeps(self.dt, plant.timestep)
        self.dt = self.n_substeps * plant.timestep
        self.hooks = hooks
        self.reading: Reading | None = None     # what the robot read last (after faults)
        self.sent = 0.0                         # the force that reached the plant last [N]
        self.calibration: dict | None = None    # the robot's self-calibration, if it made one
        plant.reset(theta_dot=cfg.run.throw_speed)

    @classmethod
    def from_config(cls, cfg: Config, plant: str = "mujoco", hooks: Iterable[Hook] = ()) -> ClosedLoop:
        """Plant and robot from ``cfg``, with the faults ``cfg.faults`` switches on; with
        ``observer.calibration = drop`` the robot first calibrates its yo-yo
        (:func:`yoyo.control.drop_test.self_calibrate`) and believes what it found."""
        p = make_plant(cfg, plant)
        drift = drift_hooks(cfg)
        if drift:
            check_plant(p)                       # before the drop calibration, not after it
        dt = control_substeps(1.0 / cfg.run.control_rate, p.timestep) * p.timestep
        robot_cfg, calibration, e_std = cfg, None, None
        if cfg.observer.calibration == "drop":
            from yoyo.control.drop_test import self_calibrate

            robot_cfg, calibration = self_calibrate(cfg, plant)
            p.set_hand_feedforward(servo_feedforward(robot_cfg))   # the servo holds what it found
            if calibration.get("status") == "accepted":
                e_std = calibration["params"]["e"]["std"]
        loop = cls(p, Robot(robot_cfg, dt, friction_std=e_std), cfg,
                   list(fault_hooks(cfg, dt)) + drift + list(hooks))
        loop.calibration = calibration
        return loop

    @property
    def hooks(self) -> list[Hook]:
        return self._hooks

    @hooks.setter
    def hooks(self, hooks) -> None:
        # per stage, only the hooks that do something there (the base Hook's methods are no-ops)
        self._hooks = list(hooks)
        self._on = {name: [getattr(h, name) for h in self._hooks
                           if getattr(type(h), name) is not getattr(Hook, name)]
                    for name in ("command", "reading", "event", "after_step")}

    def step(self) -> list[dict]:
        """One control tick; returns the bottom events the robot handled in it.

        (Stepping by hand, wrap the loop in ``threadpoolctl.threadpool_limits(1, "blas")`` as
        :meth:`run` does: a multithreaded BLAS makes the observer's 4x4 algebra ~10x slower.)
        """
        plant, on = self.plant, self._on
        t = plant.time
        u = self.robot.act(t)
        for f in on["command"]:
            u = f(self, t, u)
        self.sent = u
        plant.set_hand_force(u)
        plant.step(self.n_substeps)
        r = plant.read()
        for f in on["reading"]:
            r = f(self, r)
        self.reading = r
        records = self.robot.sense(r)
        for rec in records:
            for f in on["event"]:
                f(self, rec)
        for f in on["after_step"]:
            f(self)
        return records

    def run(self, duration: float, hooks: Iterable[Hook] = (), stop_rules: bool = True) -> RunResult:
        """Run ``duration`` s (or until a hook stops it) and return the result.

        ``hooks`` are added for this run after the loop's own; ``stop_rules`` adds
        :class:`~yoyo.control.hooks.StopRules` last. BLAS runs single-threaded meanwhile (the
        loop's linear algebra is 4x4; waking a multithreaded BLAS per call costs more), and the
        objects that exist before the run are frozen out of the garbage collector
        (:func:`gc.freeze`).
        """
        own = list(self.hooks)
        self.hooks = own + list(hooks) + ([StopRules(self.cfg)] if stop_rules else [])
        status, reason = "ok", ""
        # what exists now (the modules, the plant, the robot) is left out of the garbage
        # collector's oldest generation while the loop runs: a full collection of it took 70 ms,
        # one tick in ~60 s that cost 70 control periods (docs/speed.md)
        gc.freeze()
        try:
            with threadpool_limits(limits=1, user_api="blas"):
                for h in self.hooks:
                    h.start(self)
                for _ in range(int(round(duration / self.dt))):
                    self.step()
        except StopRun as stop:
            status, reason = stop.status, stop.reason
        except PlantError as exc:
            status, reason = "plant-error", str(exc)
        finally:
            gc.unfreeze()
            run_hooks, self.hooks = self.hooks, own
            self.robot.close()
        result = RunResult(plant=self.plant.name, duration=duration, status=status, reason=reason,
                           records=list(self.robot.records), truth_bottoms=self.plant.events.bottoms,
                           truth_apexes=self.plant.events.apexes, E_d=self.robot.controller.E_d,
                           t_end=self.plant.time, calibration=self.calibration,
                           truth_yoyo=true_yoyo(self.cfg),
                           online=None if self.robot.online is None else self.robot.online.record)
        for h in run_hooks:
            h.finish(self, result)
        return result


@dataclass
class RunResult:
    """The outcome of a closed-loop run: the robot's event records and the plant's true events.

    ``to_json()`` is the ``yoyo run`` JSON (DESIGN §5): ``status``, ``reason``, ``bottoms``
    (each with the estimate ``theta_dot_est``, ``V``, and the true ``theta_dot`` and
    ``theta_dot_error`` where a true bottom lies within 0.2 s), ``apexes``, event counts,
    ``E_d`` [J], ``t_end`` (when the run stopped) [s], ``truth_yoyo`` (the true yo-yo's
    parameters, ground truth the robot never reads), ``drift`` (with ``drift.*`` on: the true
    drifting parameters over time, :class:`~yoyo.control.drift.Drift`), ``online`` (with
    ``observer.online = window``: the believed e and its 95 % interval at each fit,
    :class:`~yoyo.observer.online.OnlineFriction`) and a ``summary``.
    """

    plant: str
    duration: float
    status: str
    reason: str
    records: list = field(default_factory=list)
    truth_bottoms: list = field(default_factory=list)
    truth_apexes: list = field(default_factory=list)
    E_d: float | None = None
    t_end: float = 0.0
    calibration: dict | None = None
    truth_yoyo: dict | None = None
    drift: dict | None = None
    online: dict | None = None

    def bottoms(self) -> list[dict]:
        """The accepted bottom events, matched to the plant's true bottoms."""
        true = self.truth_bottoms
        true_t = np.array([b["t"] for b in true]) if true else np.zeros(0)
        out = []
        for ev in self.records:
            if ev["status"] in ("rejected", "self-induced"):
                continue
            b = {"t": ev["t_event"], "t_detected": ev["t_detected"], "peak_tension": ev["peak_tension"],
                 "theta_dot_est": ev["theta_dot_est"], "V": ev.get("V"), "alpha": ev.get("alpha"),
                 "E": ev.get("E"), "E_d": ev.get("E_d"), "status": ev["status"],
                 "innovation": ev["innovation"], "theta_dot": None, "t_true": None}
            if true_t.size:
                j = int(np.argmin(np.abs(true_t - ev["t_event"])))
                if abs(true_t[j] - ev["t_event"]) < 0.2:
                    thd = true[j]["theta_dot"]
                    b.update(theta_dot=thd, t_true=true[j]["t"],
                             theta_dot_error=(ev["theta_dot_est"] - thd) / abs(thd))
            out.append(b)
        return out

    def to_json(self) -> dict:
        result = {"plant": self.plant, "duration": self.duration, "status": self.status,
                  "reason": self.reason, "bottoms": self.bottoms(),
                  "apexes": [{"t": a["t"], "climb": a["climb"], "y": a.get("y")}
                             for a in self.truth_apexes],
                  "rejected_events": sum(e["status"] == "rejected" for e in self.records),
                  "self_induced_events": sum(e["status"] == "self-induced" for e in self.records),
                  "true_bottoms": len(self.truth_bottoms), "E_d": self.E_d, "t_end": self.t_end}
        if self.calibration is not None:
            result["calibration"] = self.calibration
        if self.truth_yoyo is not None:
            result["truth_yoyo"] = self.truth_yoyo
        if self.drift is not None:
            result["drift"] = self.drift
        if self.online is not None:
            result["online"] = self.online
        result["summary"] = summarize(result)
        return result


#: The true yo-yo's parameters a run records as ground truth (``truth_yoyo``), SI.
TRUTH_KEYS = ("m", "r", "l_w", "J", "e", "l")


def true_yoyo(cfg: Config) -> dict:
    """The true yo-yo (``yoyo.*``) as the run JSON records it: {name: value} of :data:`TRUTH_KEYS`."""
    return {k: float(getattr(cfg.yoyo, k)) for k in TRUTH_KEYS}


def summarize(result: dict) -> dict:
    """Bounces, climb mean and spread after the 10th bottom, final V, estimation errors."""
    b, a = result["bottoms"], result["apexes"]
    climbs = np.array([x["climb"] for x in a if x["climb"] is not None and np.isfinite(x["climb"])])
    t10 = b[9]["t"] if len(b) >= 10 else math.inf
    late = np.array([x["climb"] for x in a
                     if x["climb"] is not None and np.isfinite(x["climb"]) and x["t"] > t10])
    errs = np.array([abs(x["theta_dot_error"]) for x in b[3:] if x.get("theta_dot_error") is not None])
    return {"bounces": len(b), "climb_mean": float(climbs.mean()) if climbs.size else None,
            "climb_mean_after_10": float(late.mean()) if late.size else None,
            "climb_spread_after_10": float(np.max(np.abs(late / late.mean() - 1))) if late.size else None,
            "final_V": b[-1]["V"] if b else None,
            "max_theta_dot_error_after_3": float(errs.max()) if errs.size else None,
            "mean_theta_dot_error_after_3": float(errs.mean()) if errs.size else None}


def run_closed_loop(cfg: Config, duration: float, plant: str = "mujoco", progress: bool | None = False,
                    logger: Hook | None = None, hooks: Iterable[Hook] = ()) -> dict:
    """Run the gravity-pull blind for ``duration`` s; return the JSON result (DESIGN §5).

    Parameters
    ----------
    cfg : Config
    duration : float
        Simulated time [s].
    plant : {'mujoco', 'analytic'}
    progress : bool or None
        A progress bar on stderr (None: when stderr is a terminal).
    logger : Hook, optional
        E.g. the Rerun recorder (:class:`yoyo.tools.viewer.rerun_logger.RunLogger`).
    hooks : iterable of Hook
        More hooks for this run.
    """
    extra = list(hooks) + ([logger] if logger is not None else [])
    if progress is None or progress:
        extra.append(Progress(duration, enabled=progress))
    return ClosedLoop.from_config(cfg, plant).run(duration, hooks=extra).to_json()
