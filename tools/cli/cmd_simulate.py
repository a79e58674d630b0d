"""``yoyo simulate``: open-loop run, hand held fixed, from fully wound at rest (DESIGN §5)."""

from __future__ import annotations

import os

import numpy as np

from yoyo.config import Config
from yoyo.files import UsageError, check_output_path, write_atomic
from yoyo.tools.cli.args import nonnegative_float, positive_float

#: --method choices: the fixed-step RK4 and the solve_ivp methods
METHODS = ("rk4", "RK45", "RK23", "DOP853", "Radau", "BDF", "LSODA")

#: longest --duration [s] (the run is recorded at 1 kHz in memory)
MAX_DURATION = 3600.0

HELP = "open-loop run (hand held fixed) of the analytic model or the MuJoCo plant"


def add_arguments(p) -> None:
    p.add_argument("--plant", choices=("analytic", "mujoco"), default="analytic",
                   help="which yo-yo to run (default: analytic)")
    p.add_argument("--duration", type=positive_float("--duration", hi=MAX_DURATION), default=6.0,
                   metavar="S", help="simulated time [s] (default 6)")
    p.add_argument("--method", default=None, choices=METHODS,
                   help="analytic integrator: rk4 or a solve_ivp method (default: rk4 with theta_s "
                        "held, Radau with theta_s free)")
    p.add_argument("--csv", metavar="PATH", help="also write the sampled trajectory as CSV")
    g = p.add_argument_group("logs for yoyo identify")
    g.add_argument("--hold", type=nonnegative_float("--hold"), default=0.0, metavar="S",
                   help="the yo-yo hangs fully wound at rest, held, for S s before the release "
                        "(the logs and the JSON times then count from the start of the hold)")
    g.add_argument("--sensor-log", metavar="FILE",
                   help="write the force sensor as the robot sees it (t, force, y_t, u; CSV)")
    g.add_argument("--mocap-log", metavar="FILE",
                   help="write motion capture of the yo-yo centre (t, y, x; CSV)")
    g.add_argument("--mocap-rate", type=positive_float("--mocap-rate", "Hz"), default=60.0,
                   metavar="HZ", help="motion-capture frame rate [Hz] (default 60)")
    g.add_argument("--mocap-noise", type=nonnegative_float("--mocap-noise", "m"), default=0.0,
                   metavar="M", help="motion-capture noise, standard deviation [m] (default 0)")
    from yoyo.tools.viewer.rerun_sink import add_arguments as add_rerun_arguments

    add_rerun_arguments(p)


def analytic_trajectory(cfg: Config, duration: float, method: str | None = None):
    """The analytic model's open-loop run for this config (hand clamped at hand.y0)."""
    from dataclasses import replace

    from yoyo.observer.analytic.dynamics import YoyoModel
    from yoyo.observer.analytic.trajectory import simulate

    model = YoyoModel(cfg.model_params, cfg.model, replace(cfg.hand, mode="fixed"))
    return model, simulate(model, duration, method=method, dt=cfg.model.dt)


def trajectory_csv(tr) -> str:
    """CSV text of a Trajectory: time, state, phase, tension, centre (SI units)."""
    from yoyo.observer.analytic.dynamics import STATE_NAMES

    cols = np.column_stack([tr.t, tr.x, tr.phase, tr.tension, tr.centre])
    header = ",".join(["t"] + list(STATE_NAMES) + ["phase", "tension", "x", "y"])
    lines = [header] + [",".join(f"{v:.10g}" for v in row) for row in cols]
    return "\n".join(lines) + "\n"


def print_summary(result: dict) -> None:
    b, a = result["bottoms"], result["apexes"]
    print(f"{result['plant']} plant, {result['duration']:g} s: status {result['status']}"
          + (f" ({result['reason']})" if result.get("reason") else ""))
    print(f"  {'event':<8}{'t [s]':>10}{'theta_dot [rad/s]':>20}{'peak T [N]':>12}{'climb [m]':>11}")
    for k, ev in enumerate(b):
        print(f"  {'bottom':<8}{ev['t']:>10.4f}{ev['theta_dot']:>20.3f}{ev['peak_tension']:>12.4f}"
              + ("" if k >= len(a) or a[k]["climb"] is None else f"{a[k]['climb']:>11.4f}"))


def _write_logs(args, cfg: Config, t, tension, x, y) -> None:
    from yoyo.tools.logs.run_logs import write_logs

    write_logs(cfg, t, tension, x, y, args.hold, sensor_path=args.sensor_log,
               mocap_path=args.mocap_log, mocap_rate=args.mocap_rate, mocap_noise=args.mocap_noise)


def _shift(result: dict, hold: float) -> None:
    """Event times from the start of the hold (the release at ``hold``)."""
    result["release_time"] = hold
    for key in ("bottoms", "apexes", "switches"):
        for ev in result.get(key, []):
            ev["t"] += hold


def run(args, cfg: Config) -> dict:
    if getattr(args, "render", False):
        raise UsageError("--render: only `yoyo run` records the camera (simulate logs samples)")
    for flag in ("sensor_log", "mocap_log", "csv"):
        if getattr(args, flag):
            check_output_path(getattr(args, flag), f"--{flag.replace('_', '-')}")
    if args.sensor_log and cfg.sensor.rate > 1000.0 and args.plant == "mujoco":
        raise UsageError(f"--sensor-log: sensor.rate {cfg.sensor.rate:g} Hz is above the MuJoCo "
                         "plant's 1 kHz recording rate, allowed <= 1000")
    from yoyo.tools.viewer.rerun_sink import check_rrd_path

    check_rrd_path(args)                       # before the run, not after it
    if args.plant == "mujoco":
        if args.method:
            raise UsageError("--method applies to --plant analytic only")
        from yoyo.tools.viewer.rerun_sink import log_simulate, simulate_csv_path
        from yoyo.twin.open_loop import simulate_plant

        csv_path, scratch = simulate_csv_path(args)
        samples = {}
        result = simulate_plant(cfg, args.duration, csv_path=csv_path, samples_out=samples)
        if args.sensor_log or args.mocap_log:
            _write_logs(args, cfg, samples["t"], samples["tension"], samples["x"], samples["y"])
        try:
            log_simulate(args, cfg, result, csv_path=csv_path)
        finally:
            if scratch:
                os.unlink(csv_path)
    else:
        model, tr = analytic_trajectory(cfg, args.duration, args.method)
        result = {
            "plant": "analytic",
            "duration": args.duration,
            "status": tr.status,
            "reason": tr.reason,
            "bottoms": [{"t": b["t"], "peak_tension": b["peak_tension"], "tension": b["tension"],
                         "theta_dot": b["theta_dot"]} for b in tr.bottoms],
            "apexes": [{"t": a["t"], "climb": a["climb"], "y": a["y"], "side": a["side"]}
                       for a in tr.apexes],
            "switches": tr.switches,
            "config": {"model": cfg.to_dict()["model"], "yoyo": cfg.to_dict()["yoyo"]},
        }
        if args.csv:
            write_atomic(args.csv, trajectory_csv(tr))
        if args.sensor_log or args.mocap_log:
            _write_logs(args, cfg, tr.t, tr.tension, tr.centre[:, 0], tr.centre[:, 1])
        from yoyo.tools.viewer.rerun_sink import log_simulate

        log_simulate(args, cfg, result, model=model, trajectory=tr)
    result["duration"] = args.duration
    if args.hold:
        _shift(result, args.hold)
    print_summary(result)
    if result.get("rrd"):
        print(f"Rerun recording: {result['rrd']}  (open it with: rerun {result['rrd']})")
    # a run that stops early is a result, not an error: exit 0 and say so in the JSON
    return result
