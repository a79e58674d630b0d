"""Closed-loop speed relative to the plant loop alone (DESIGN §5 key ``closed_loop_vs_plant``).

Both loops run the same MuJoCo plant (force-driven hand) at the same timestep for the same
simulated time, side by side in one process: the plant loop is ``set_hand_force`` +
``step(n)`` + one sensor read per control tick; the closed loop adds the detector, the
observer (propagation, Φ accumulation, the model's own detector) and the controller.
``closed_loop_vs_plant`` = plant-loop time / closed-loop time (1: the loop costs nothing).
The cost of one event update (``ImpulsiveLuenbergerObserver.correct``) is timed on its own.
"""

from __future__ import annotations

from yoyo.config import Config

__all__ = ["bench_closed_loop"]

DURATION = 5.0


def bench_closed_loop(cfg: Config, repeat: int = 3) -> dict:
    from yoyo.control.loop import ClosedLoop, control_substeps, make_plant
    from yoyo.observer.ilo.luenberger import ImpulsiveLuenbergerObserver
    from yoyo.tools.bench.registry import best_interleaved, best_of

    # the loop's per-tick cost: the self-calibration is a one-off before a run (a 6.5 s drop
    # and a fit), timed on its own below
    cal_cfg = cfg
    cfg = cfg.with_overrides({"observer.calibration": "none"})
    plant = make_plant(cfg, "mujoco")
    n_sub = control_substeps(1.0 / cfg.run.control_rate, plant.timestep)
    n_ticks = int(round(DURATION * cfg.run.control_rate))

    def plant_loop():
        plant.reset(theta_dot=cfg.run.throw_speed)
        for _ in range(n_ticks):
            plant.set_hand_force(0.0)
            plant.step(n_sub)
            plant.read()

    def closed_loop():
        ClosedLoop.from_config(cfg, "mujoco").run(DURATION)

    t_plant, t_loop = best_interleaved(plant_loop, closed_loop, max(repeat, 5))

    # one event update: the observer 0.95 s into a run, corrected at a bottom 50 ms ago
    obs = ImpulsiveLuenbergerObserver(cfg)
    t = 0.0
    for _ in range(545):
        t = round(t + 1e-3, 9)
        obs.step(t, 0.0)
    t_upd, _ = best_of(lambda: obs.correct(t - 0.05, 0.0), 1)
    costs = {"closed_loop_tick": t_loop / n_ticks, "plant_loop_tick": t_plant / n_ticks,
             "observer_event_update": t_upd}
    if cal_cfg.observer.calibration == "drop":
        from yoyo.control.drop_test import self_calibrate

        t_cal, _ = best_of(lambda: self_calibrate(cal_cfg), 1)
        costs["self_calibration"] = t_cal
    return {"ratios": {"closed_loop_vs_plant": t_plant / t_loop}, "costs": costs}
