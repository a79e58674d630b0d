"""``yoyo run``: the blind gravity-pull closed loop (DESIGN §5)."""

from __future__ import annotations

from yoyo.config import Config
from yoyo.tools.cli.args import positive_float

#: longest --duration [s] (a day simulated; the run keeps per-tick encoder history)
MAX_DURATION = 86400.0

HELP = "closed-loop gravity-pull, blind (force sensor only), on the MuJoCo plant"


def add_arguments(p) -> None:
    p.add_argument("--duration", type=positive_float("--duration", hi=MAX_DURATION), default=30.0,
                   metavar="S",
                   help="simulated time [s] (default 30)")
    p.add_argument("--plant", choices=("mujoco", "analytic"), default="mujoco",
                   help="the real plant (default mujoco; analytic = the model itself, for checks)")
    p.add_argument("--progress", dest="progress", action="store_true", default=None,
                   help="show a progress bar even when stderr is not a terminal")
    p.add_argument("--no-progress", dest="progress", action="store_false",
                   help="no progress bar (default: shown when stderr is a terminal)")
    p.add_argument("--sensor-log", metavar="FILE",
                   help="write what the robot read and commanded, each tick (t, force, y_t, u; CSV, "
                        "faults included)")
    from yoyo.tools.viewer.rerun_sink import add_arguments as add_rerun_arguments

    add_rerun_arguments(p)


def print_summary(res: dict) -> None:
    s = res["summary"]

    def fmt(v, spec):
        return "n/a" if v is None else format(v, spec)
    print(f"closed loop on the {res['plant']} plant, {res['duration']:g} s: status {res['status']}"
          + (f" ({res['reason']})" if res["reason"] else ""))
    cal = res.get("calibration")
    if cal and cal.get("status", "accepted") == "accepted":
        found = ", ".join(f"{n} {v['value']:.4g}" for n, v in cal["params"].items())
        print(f"  self-calibration (drop test) {cal['variant']} model, {found}, sensor bias "
              f"{cal.get('force_offset', 0.0):.3g} (SI); alpha0 {cal['alpha0']:.4g}")
    elif cal:
        print(f"  self-calibration (drop test) REFUSED: {cal['reason']}; the robot believes its config")
    print(f"  bounces                      {s['bounces']}")
    print(f"  climb mean (all)             {fmt(s['climb_mean'], '.4f')} m")
    print(f"  climb mean after 10th bottom {fmt(s['climb_mean_after_10'], '.4f')} m, "
          f"spread {fmt(s['climb_spread_after_10'], '.1%')}")
    print(f"  final V                      {fmt(s['final_V'], '.3e')} J^2")
    print(f"  |theta_dot est. error| after 3rd event: max {fmt(s['max_theta_dot_error_after_3'], '.2%')}, "
          f"mean {fmt(s['mean_theta_dot_error_after_3'], '.2%')}")
    o = res.get("online")
    if o:
        true_e = f", true e now {res['drift']['e'][-1]:.4g}" if res.get("drift") else ""
        print(f"  on-line e: {sum(o['believed'])} of {len(o['t']) - 1} fits believed, e "
              f"{o['e'][-1]:.4g} (95% {o['e_lo'][-1]:.4g}..{o['e_hi'][-1]:.4g}) N s/rad{true_e}")


def run(args, cfg: Config) -> dict:
    from yoyo.control.loop import run_closed_loop
    from yoyo.tools.viewer.rerun_sink import finish_run, start_run

    hooks = []
    if args.sensor_log:
        from yoyo.files import check_output_path
        from yoyo.tools.logs.run_logs import SensorLogger

        check_output_path(args.sensor_log, "--sensor-log")
        hooks.append(SensorLogger(args.sensor_log))
    logger = start_run(args, cfg, "run")
    res = run_closed_loop(cfg, args.duration, plant=args.plant, progress=args.progress, logger=logger,
                          hooks=hooks)
    print_summary(res)
    finish_run(logger, res)
    res["exit_code"] = 0 if res["status"] == "ok" else 1
    return res
