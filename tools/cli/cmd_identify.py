"""``yoyo identify``: the yo-yo's parameters, with uncertainty, from mocap and/or force logs.

The fit and its rules are in :mod:`yoyo.observer.identify`; the file formats in
:mod:`yoyo.tools.logs.csv_logs`. Writes ``--json PATH`` (the contract below), and with ``--out
PREFIX`` a config overlay ``PREFIX.yaml`` (``model.params.*`` of the identified parameters, for
``yoyo run --config PREFIX.yaml``) and a figure ``PREFIX.png``.

JSON: ``params`` {name: {value, std, ci95: [lo, hi], rel_std, identifiable, flag, unit,
initial, ci95_method}}, ``fixed`` {name: value}, ``correlation`` {order, matrix},
``residual_rms`` {channel: rms}, ``noise_sigma`` {channel: σ of the residuals},
``sensor_sigma`` {channel: σ from third differences}, ``misfit`` {channel: their ratio},
``excluded`` {channel: [t_from, t_to]}, ``stages`` (the continuation), ``n_samples`` {channel: n},
``identifiable`` {name: bool}, ``release`` {t0, source, hold}, ``profile``, ``optimizer``,
``loss``, ``model_evaluations``, ``message``, ``files``. SI units throughout.
"""

from __future__ import annotations

import io
import math
import sys

import numpy as np

from yoyo.config import Config
from yoyo.files import UsageError, write_atomic

HELP = "identify the yo-yo's parameters (with 95% intervals) from a mocap and/or force-sensor CSV"

#: Residual noise / the sensor's own (third differences) beyond this: the model does not
#: explain the data (the table says so; with 100 samples or more, for the third differences of
#: a shorter record carry the motion's own third derivative).
MISFIT_WARN = 1.5
#: A pair correlated beyond this gets its profile likelihood checked (``--profile auto``).
PROFILE_CORRELATION = 0.95
#: The profile interval replaces the Wald one when an edge differs by more than this fraction
#: of the Wald half-width.
PROFILE_CHANGE = 0.1
#: The option of each argument of :func:`yoyo.observer.identify.fit` (its errors name the
#: argument, the one-line message the option).
FLAGS = {"names": "--fit", "loss": "--loss", "optimizer": "--optimizer"}


def add_arguments(p) -> None:
    p.add_argument("--mocap", metavar="FILE", help="motion-capture CSV: t, y [, x, y_t] (SI units)")
    p.add_argument("--force", metavar="FILE", help="robot force log CSV: t, force [, y_t, u] (SI units)")
    p.add_argument("--fit", metavar="NAMES",
                   help="comma-separated parameters to fit, of m, r, l, l_w, J, e, t0, f_s, zeta_s "
                        "(default: what the data identify: r,l_w,J,e; with --force also m, t0 after "
                        "a hold, and the string mode f_s,zeta_s if the force rings after the release)")
    p.add_argument("--release-time", type=float, metavar="S",
                   help="release time [s] (default: the first sample, or detected from the force)")
    p.add_argument("--loss", default="linear", choices=("linear", "soft_l1", "huber", "cauchy", "arctan"),
                   help="robust loss on the whitened residuals (default linear)")
    p.add_argument("--optimizer", default="scipy", choices=("scipy", "mujoco"),
                   help="scipy.optimize.least_squares (default) or mujoco.minimize.least_squares")
    p.add_argument("--profile", default="auto", metavar="auto|none|NAMES",
                   help="profile likelihood for these parameters (auto: flagged ones and pairs "
                        f"correlated beyond {PROFILE_CORRELATION})")
    p.add_argument("--out", metavar="PREFIX", help="write PREFIX.yaml (config overlay) and PREFIX.png")


def _channels(args):
    from yoyo.observer.identify import Channel, check_hand_fixed
    from yoyo.tools.logs.csv_logs import LogError, read_force_log, read_mocap_log

    channels, force = [], None
    try:
        if args.mocap:
            d = read_mocap_log(args.mocap)
            check_hand_fixed(d.get("y_t"), f"--mocap {args.mocap}")
            channels.append(Channel("y", d["t"], d["y"]))
            if "x" in d:
                channels.append(Channel("x", d["t"], d["x"]))
        if args.force:
            force = read_force_log(args.force)
            check_hand_fixed(force.get("y_t"), f"--force {args.force}")
            if "u" in force and "y_t" not in force and np.max(np.abs(force["u"])) > 0.0:
                umax = float(np.max(np.abs(force["u"])))
                raise ValueError(f"--force {args.force}: column u is nonzero (max {umax:.3g} N) and "
                                 f"there is no y_t to show the hand stayed still; identify models "
                                 f"a fixed hand only")
            channels.append(Channel("force", force["t"], force["force"]))
    except (LogError, ValueError) as exc:
        raise UsageError(str(exc)) from None
    return channels, force


def _release(args, channels, force):
    from yoyo.observer.identify import RELEASE_GUARD, detect_release

    t_first = min(float(c.t[0]) for c in channels)
    t_last = max(float(c.t[-1]) for c in channels)
    if args.release_time is not None:
        t0 = float(args.release_time)
        if not math.isfinite(t0) or not t_first - 1.0 <= t0 < t_last - 0.5:
            raise UsageError(f"--release-time {args.release_time!r}: must lie within the data, at "
                             f"least 0.5 s before its end ({t_first:g} .. {t_last - 0.5:g} s)")
        hold = force is not None and int(np.count_nonzero(force["t"] < t0 - RELEASE_GUARD)) >= 3
        return t0, "given", hold
    if force is not None:
        t0, hold = detect_release(force["t"], force["force"])
        return t0, ("detected from the force" if hold else "first sample (no hold in the force)"), hold
    return t_first, "first sample", False


def _message(exc) -> str:
    """An :class:`~yoyo.observer.identify.IdentifyError`'s message, naming the option."""
    return f"{FLAGS.get(exc.argument, exc.argument)}: {exc.reason}"


def _names(args, problem):
    from yoyo.observer.identify import IdentifyError, check_names, identifiable_default

    if not args.fit:
        return identifiable_default(problem)
    names = [n.strip() for n in args.fit.split(",") if n.strip()]
    try:
        check_names(problem, names)
    except IdentifyError as exc:
        raise UsageError(_message(exc)) from None
    if len(set(names)) != len(names) or not names:
        raise UsageError(f"--fit {args.fit!r}: give each parameter once, comma-separated")
    return names


def _profiles(args, problem, res) -> dict:
    from yoyo.observer.identify import profile_interval

    if args.profile == "none":
        return {}
    if args.profile == "auto":
        todo = [n for n in res.names if not res.identifiable[n]]
        C = np.nan_to_num(res.correlation)
        for i, a in enumerate(res.names):
            for j in range(i + 1, len(res.names)):
                if abs(C[i, j]) >= PROFILE_CORRELATION:
                    todo += [a, res.names[j]]
    else:
        todo = [n.strip() for n in args.profile.split(",") if n.strip()]
        for n in todo:
            if n not in res.names:
                raise UsageError(f"--profile: {n!r} is not fitted (fitted: {', '.join(res.names)}; "
                                 f"or auto, none)")
    out = {}
    for n in dict.fromkeys(todo):
        k = res.names.index(n)
        if not math.isfinite(res.std[k]) or res.std[k] == 0.0:
            continue
        prof = profile_interval(problem, res, n)
        lo, hi = prof["ci95"]
        wlo, whi = res.ci95[k]
        hw = 0.5 * (whi - wlo)
        changed = lo is not None and hi is not None and (abs(lo - wlo) > PROFILE_CHANGE * hw
                                                         or abs(hi - whi) > PROFILE_CHANGE * hw)
        prof["wald_ci95"] = [float(wlo), float(whi)]
        prof["changes_answer"] = bool(changed)
        if changed:
            res.ci95[k] = [lo, hi]
            res.ci95_method[n] = "profile"
        out[n] = prof
    return out


def _fmt(v: float) -> str:
    return f"{v:.6g}"


def print_table(res, release) -> None:
    from yoyo.observer.identify import UNITS

    print(f"identified from {', '.join(f'{k} ({n} samples)' for k, n in res.n_samples.items())}; "
          f"release t0 = {release['t0']:.6g} s ({release['source']})")
    print(f"  {'param':<6}{'value':>13}{'± 95%':>12}{'rel. std':>10}  {'unit':<8} flag")
    for k, n in enumerate(res.names):
        hw = 0.5 * (res.ci95[k][1] - res.ci95[k][0])
        if res.identifiable[n]:
            rel = "" if n == "t0" else f"{res.std[k] / abs(res.value[k]):.3%}"
            print(f"  {n:<6}{_fmt(res.value[k]):>13}{_fmt(hw):>12}{rel:>10}  {UNITS[n]:<8} "
                  + ("profile CI" if res.ci95_method.get(n) == "profile" else ""))
        else:
            print(f"  {n:<6}{'—':>13}{'—':>12}{'':>10}  {UNITS[n]:<8} NOT DETERMINED: {res.flags[n]}")
    fixed = ", ".join(f"{k} {_fmt(v)}" for k, v in res.fixed.items() if k != "t0")
    print(f"  fixed (config): {fixed}")
    for c, r in res.residual_rms.items():
        print(f"  residual RMS {c}: {r:.3g} (noise sigma {res.sigma[c]:.3g}) "
              + ("m" if c != "force" else "N"))
    for c, span in res.excluded.items():
        print(f"  left out: {c} {span[0]:.4g} .. {span[1]:.4g} s (the string ringing after the release)")
    bad = {c: q for c, q in res.misfit().items() if q > MISFIT_WARN and res.n_samples[c] >= 100}
    if bad:
        print("  note: the model does not explain the data to the sensor's noise (residual sigma / "
              "sensor noise: " + ", ".join(f"{c} {q:.2f}" for c, q in bad.items()) + "): these are "
              "the effective parameters of the analytic model, and the intervals treat the misfit "
              "as white noise")


def overlay_yaml(res, sources: str) -> str:
    """The config overlay: ``model.params`` of the identified physical parameters."""
    import yaml

    from yoyo.observer.identify import PHYSICAL

    params = {n: float(v) for n, v in zip(res.names, res.value) if n in PHYSICAL and res.identifiable[n]}
    head = (f"# yoyo identify: parameters identified from {sources}\n"
            "# A partial config over TABLE II: `yoyo run --config THIS.yaml` (the observer's model "
            "believes these)\n")
    return head + yaml.safe_dump({"model": {"params": params}}, sort_keys=False)


def figure_png(problem, res, initial_pred, fitted_pred) -> bytes:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = len(problem.channels)
    fig, axes = plt.subplots(2, n, figsize=(7 * n, 6), squeeze=False, sharex="col",
                             gridspec_kw={"height_ratios": [2.5, 1]})
    for j, (c, p0, p1) in enumerate(zip(problem.channels, initial_pred, fitted_pred)):
        ax, axr = axes[0, j], axes[1, j]
        ax.plot(c.t, c.value, ".", ms=2, color="0.4", label="data")
        ax.plot(c.t, p0, "-", lw=0.8, color="tab:orange", label="initial model")
        ax.plot(c.t, p1, "-", lw=0.8, color="tab:blue", label="fitted model")
        ax.set_ylabel(f"{c.name} [{c.unit}]")
        ax.legend(loc="best", fontsize=8)
        ax.set_title(f"{c.name}: residual RMS {res.residual_rms[c.name]:.3g} {c.unit}")
        r = (c.value - p1)
        axr.plot(c.t[c.use], r[c.use], ".", ms=2, color="tab:blue")
        axr.axhline(0.0, color="k", lw=0.5)
        axr.set_ylabel(f"residual [{c.unit}]")
        axr.set_xlabel("t [s]")
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    plt.close(fig)
    return buf.getvalue()


def _params(res) -> dict:
    """The JSON's ``params``: per fitted parameter its estimate, interval, flag, unit, guess."""
    from yoyo.observer.identify import UNITS

    params = {}
    for k, n in enumerate(res.names):
        v, s = float(res.value[k]), float(res.std[k])
        params[n] = {"value": v, "std": s, "ci95": [float(res.ci95[k][0]), float(res.ci95[k][1])],
                     "rel_std": None if n == "t0" else s / abs(v), "identifiable": res.identifiable[n],
                     "flag": res.flags[n], "unit": UNITS[n], "initial": float(res.initial[n]),
                     "initial_from": res.initial_notes[n], "ci95_method": res.ci95_method[n]}
    return params


def _result(res, verdict, release: dict, profiles: dict, cfg: Config) -> dict:
    """The JSON of a fit: the verdict, the parameters and everything behind them."""
    return {
        "identified": verdict.accepted,
        "reason": verdict.reason,
        "model_error": verdict.model_error,
        "pulse_height": verdict.pulse_height,
        "params": _params(res),
        "fixed": {k: float(v) for k, v in res.fixed.items()},
        "correlation": {"order": list(res.names), "matrix": np.nan_to_num(res.correlation).tolist()},
        "residual_rms": res.residual_rms,
        "noise_sigma": res.sigma,
        "sensor_sigma": res.sensor_sigma,
        "misfit": res.misfit(),
        "excluded": res.excluded,
        "stages": res.stages,
        "n_samples": res.n_samples,
        "identifiable": dict(res.identifiable),
        "release": release,
        "profile": profiles,
        "model": {"theta_s": "held", "hand": "fixed", "variant": cfg.model.variant,
                  "dt": cfg.model.dt},
        "optimizer": res.optimizer,
        "loss": res.loss,
        "model_evaluations": res.nfev,
        "message": res.message,
        "files": {},
    }


def _refused(reason: str, result: dict | None = None) -> dict:
    """``result`` (default: a fit that could not be made) refused: one line on stderr, exit
    code 1."""
    print(f"yoyo identify: refused: {reason}", file=sys.stderr)
    result = {"identified": False, "reason": reason, "params": {}, "files": {}} if result is None else result
    result["exit_code"] = 1
    return result


def run(args, cfg: Config) -> dict:
    from yoyo.observer.identify import IdentifyError, Problem, assess, fit, predict

    if not args.mocap and not args.force:
        raise UsageError("give --mocap FILE and/or --force FILE (CSV with a header row, SI units)")
    if args.out:
        from pathlib import Path

        parent = Path(args.out).parent
        if str(parent) and not parent.is_dir():
            raise UsageError(f"--out {args.out}: directory {parent} does not exist")
    channels, force = _channels(args)
    t0, source, hold = _release(args, channels, force)
    problem = Problem(channels, cfg.model_params, cfg.model, cfg.hand, t0=t0, hold=hold,
                      lowpass=cfg.sensor.lowpass)
    names = _names(args, problem)
    try:
        res = fit(problem, names, loss=args.loss, optimizer=args.optimizer)
    except IdentifyError as exc:
        raise UsageError(_message(exc)) from None
    except (ValueError, ArithmeticError, np.linalg.LinAlgError) as exc:   # the numerics, not the input
        return _refused(f"the fit failed ({' '.join(f'{type(exc).__name__}: {exc}'.split())})")
    verdict = assess(res, res.problem)
    problem = res.problem                      # as fitted: the samples left out, the string mode held
    release = {"t0": float(res.values().get("t0", t0)), "source": source, "hold": hold}
    profiles = _profiles(args, problem, res)
    print_table(res, release)
    result = _result(res, verdict, release, profiles, cfg)
    if not verdict.accepted:                   # no overlay: a refused fit is not a yo-yo to believe
        return _refused(verdict.reason, result)
    if args.out:
        sources = " and ".join(x for x in (args.mocap, args.force) if x)
        text = overlay_yaml(res, sources)
        png = figure_png(problem, res, predict(problem, res.initial), predict(problem, res.values()))
        yml = write_atomic(f"{args.out}.yaml", text)
        pic = write_atomic(f"{args.out}.png", png)
        result["files"] = {"yaml": str(yml), "png": str(pic)}
        print(f"wrote {yml} (config overlay: yoyo run --config {yml}) and {pic}")
    return result
