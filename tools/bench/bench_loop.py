"""The closed loop's cost against the plant and against bare ``mj_step`` (DESIGN §5), the robot's
per-tick compute, one event update, and the self-calibration against a run.

Like against like: every loop is built before it is timed (the closed loop's MjSpec compile and
the robot's construction are outside the clock), and all three run the same compiled MuJoCo
model at the same timestep for the same simulated time, interleaved:

- bare: ``mj_step`` ``n_sub`` times per control tick on the plant's own ``MjModel``/``MjData``;
- plant: ``set_hand_force`` + ``step(n_sub)`` + one ``read()`` per tick (phase switching,
  events, the sensor);
- closed loop: the plant and the robot (detectors, observer, controller), hooks, stop rules.

Keys (ratios: > 1 faster than the baseline, 1 the loop costs nothing beside it):

- ``closed_loop_vs_plant`` = plant loop / closed loop; ``closed_loop_vs_bare_mj_step`` = bare /
  closed loop;
- ``event_update_vs_tick``: the median ILO correction (``correct``: rewind, gain, replay) over
  the median closed-loop tick of the same 120 s run;
- ``self_calibration_vs_run``: the drop self-calibration (a 6.5 s MuJoCo drop and its fit) over a
  60 s closed-loop run, both in wall time;
- ``online_tick_p999_vs_off``: the robot's per-tick p99.9 with ``observer.online = window``
  (the fit's worker thread beside the loop) over the same without, two 120 s runs;
- costs ``tick_p999_us``, ``tick_max_us`` (and ``online_tick_p999_us``, ``online_tick_max_us``):
  the p99.9 and the maximum of the robot's own compute
  per tick (``act`` + ``sense``, the plant excluded) over the 120 s run [µs];
  ``closed_loop_tick``, ``plant_loop_tick``, ``bare_mj_step_tick``, ``observer_event_update``,
  ``self_calibration`` [s].
"""

from __future__ import annotations

import time

import numpy as np

from yoyo.config import Config

__all__ = ["bench_closed_loop", "robot_tick_times"]

DURATION = 5.0              # s, the interleaved loops
TICK_RUN = 120.0            # s, the run whose every robot tick is timed
CALIBRATION_RUN = 60.0      # s, the run the self-calibration is compared with


def robot_tick_times(cfg: Config, duration: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Run the closed loop ``duration`` s (built before the clock) and time each piece.

    Returns
    -------
    (robot, tick, updates) : ndarray [s]
        The robot's compute per tick (``act`` + ``sense``), the whole closed-loop tick
        (``ClosedLoop.step``), and each ILO correction.
    """
    from yoyo.control.loop import ClosedLoop

    loop = ClosedLoop.from_config(cfg, "mujoco")
    robot, obs = loop.robot, loop.robot.observer
    clock = time.perf_counter
    act, sense, correct, step = robot.act, robot.sense, obs.correct, loop.step
    spent: list[float] = []
    ticks: list[float] = []
    updates: list[float] = []

    def timed_act(t):
        t0 = clock()
        u = act(t)
        spent.append(clock() - t0)
        return u

    def timed_sense(reading):
        t0 = clock()
        out = sense(reading)
        spent[-1] += clock() - t0
        return out

    def timed_correct(*args, **kwargs):
        t0 = clock()
        out = correct(*args, **kwargs)
        updates.append(clock() - t0)
        return out

    def timed_step():
        t0 = clock()
        out = step()
        ticks.append(clock() - t0)
        return out

    robot.act, robot.sense, obs.correct, loop.step = timed_act, timed_sense, timed_correct, timed_step
    loop.run(duration)
    return np.array(spent), np.array(ticks), np.array(updates)


def bench_closed_loop(cfg: Config, repeat: int = 3) -> dict:
    import mujoco

    from yoyo.control.drop_test import self_calibrate
    from yoyo.control.loop import ClosedLoop, control_substeps, make_plant
    from yoyo.tools.bench.registry import best_of

    # the loop's per-tick cost: the self-calibration is a one-off before a run, timed on its own
    cal_cfg = cfg
    cfg = cfg.with_overrides({"observer.calibration": "none"})
    plant = make_plant(cfg, "mujoco")
    m, d = plant.model, plant.data
    n_sub = control_substeps(1.0 / cfg.run.control_rate, plant.timestep)
    n_ticks = int(round(DURATION * cfg.run.control_rate))

    def bare_loop():
        plant.reset(theta_dot=cfg.run.throw_speed)
        for _ in range(n_ticks * n_sub):
            mujoco.mj_step(m, d)

    def plant_loop():
        plant.reset(theta_dot=cfg.run.throw_speed)
        for _ in range(n_ticks):
            plant.set_hand_force(0.0)
            plant.step(n_sub)
            plant.read()

    t_bare = t_plant = t_loop = float("inf")
    for _ in range(max(repeat, 5)):                    # interleaved: a slow spell hits all three
        loop = ClosedLoop.from_config(cfg, "mujoco")   # built outside the clock
        t_bare = min(t_bare, best_of(bare_loop, 1)[0])
        t_plant = min(t_plant, best_of(plant_loop, 1)[0])
        t_loop = min(t_loop, best_of(lambda loop=loop: loop.run(DURATION), 1)[0])

    spent, ticks, updates = robot_tick_times(cfg, TICK_RUN)
    spent_online = robot_tick_times(cfg.with_overrides({"observer.online": "window"}), TICK_RUN)[0]
    tick = float(np.median(ticks))
    run = ClosedLoop.from_config(cfg, "mujoco")
    t_run, _ = best_of(lambda: run.run(CALIBRATION_RUN), 1)
    t_cal, _ = best_of(lambda: self_calibrate(cal_cfg.with_overrides({"observer.calibration": "drop"})), 1)
    ratios = {"closed_loop_vs_plant": t_plant / t_loop, "closed_loop_vs_bare_mj_step": t_bare / t_loop,
              "event_update_vs_tick": float(np.median(updates)) / tick if updates.size else float("nan"),
              "self_calibration_vs_run": t_cal / t_run,
              "online_tick_p999_vs_off": float(np.quantile(spent_online, 0.999) / np.quantile(spent, 0.999))}
    costs = {"closed_loop_tick": t_loop / n_ticks, "plant_loop_tick": t_plant / n_ticks,
             "bare_mj_step_tick": t_bare / n_ticks,
             "observer_event_update": float(np.median(updates)) if updates.size else float("nan"),
             "tick_p999_us": float(np.quantile(spent, 0.999)) * 1e6, "tick_max_us": float(spent.max()) * 1e6,
             "online_tick_p999_us": float(np.quantile(spent_online, 0.999)) * 1e6,
             "online_tick_max_us": float(spent_online.max()) * 1e6, "self_calibration": t_cal}
    details = {"tick_run_s": TICK_RUN, "event_updates": int(updates.size),
               "robot_tick_median_us": float(np.median(spent)) * 1e6}
    return {"ratios": ratios, "costs": costs, "details": details}
