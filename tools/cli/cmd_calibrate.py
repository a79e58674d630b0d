"""``yoyo calibrate``: fit the MuJoCo plant's ``yoyo.*`` / ``plant.*`` keys to a recording.

The fit is :mod:`yoyo.tools.sysid.plant_sysid` (through ``mujoco.sysid``); the log formats are those of
``yoyo identify`` (:mod:`yoyo.tools.logs.csv_logs`). ``--out DIR`` writes ``DIR/plant.yaml`` (a
partial config of the identified keys for ``yoyo run --config``), ``DIR/report.html`` (the
sysid report, no videos; with ``DIR/plotly.min.js`` beside it so that it renders offline) and
``DIR/fit.png`` (data against the plant before and after, and the residuals).

JSON: ``params`` {key: {value, std, ci95: [lo, hi], rel_std, identifiable, flag, unit, initial,
ci95_method, wald {std, ci95}, note}}, ``correlation`` {order, matrix} (of the Wald covariance),
``residual_rms`` {before, after: {channel: rms}}, ``noise_sigma`` {channel: σ used as its
weight}, ``chi2_per_dof``, ``identifiability`` {singular_values, sensitivity, rel_std_alone},
``identifiable`` {key: bool}, ``release`` {t0, source, fitted}, ``n_samples``, ``optimizer``,
``bootstrap``, ``model_evaluations``, ``message``, ``files``.
SI units; factors and relative standard deviations are dimensionless.
"""

from __future__ import annotations

import io
import math
import os
import shutil
import tempfile
from pathlib import Path

import numpy as np

from yoyo.config import Config
from yoyo.files import UsageError, check_output_path, write_atomic
from yoyo.tools.cli.args import int_range

HELP = "calibrate the MuJoCo plant (yoyo.*, plant.* keys) to a mocap and/or force recording (mujoco.sysid)"

#: ``--bootstrap`` default (docs/calibrate.md: the Monte Carlo of the intervals).
DEFAULT_BOOTSTRAP = 6
#: ``--fit`` default: the effects a drop pins down (docs/calibrate.md, identifiability table).
DEFAULT_FIT = ("plant.string_stiffness", "plant.string_damping", "plant.coulomb_friction",
               "plant.mass_offset")


def add_arguments(p) -> None:
    p.add_argument("--mocap", metavar="FILE", help="motion-capture CSV: t, y [, x, y_t] (SI units)")
    p.add_argument("--force", metavar="FILE", help="robot force log CSV: t, force [, y_t, u] (SI units)")
    p.add_argument("--fit", metavar="KEYS", default=",".join(DEFAULT_FIT),
                   help="comma-separated yoyo.* / plant.* keys to fit (default: "
                        f"{','.join(DEFAULT_FIT)})")
    p.add_argument("--release-time", type=float, metavar="S",
                   help="release time [s] (default: detected from the force or the mocap, then fitted)")
    p.add_argument("--optimizer", default="scipy", choices=("scipy", "mujoco"),
                   help="mujoco.sysid backend: scipy least_squares (default) or mujoco.minimize")
    p.add_argument("--max-iter", type=int_range("--max-iter", 0, 1000), default=30, metavar="N",
                   help="optimizer iterations (default 30; 0: only evaluate and analyse the "
                        "starting plant, e.g. its RMS error on another recording)")
    p.add_argument("--bootstrap", type=int_range("--bootstrap", 0, 200), default=DEFAULT_BOOTSTRAP,
                   metavar="N", help="parametric-bootstrap refits for the intervals (default "
                   f"{DEFAULT_BOOTSTRAP}; 0: the Wald intervals of mujoco.sysid alone, which are too "
                   "narrow along correlated pairs: docs/calibrate.md); seeded by run.seed")
    p.add_argument("--out", metavar="DIR",
                   help="write DIR/plant.yaml, DIR/report.html (+ plotly.min.js) and DIR/fit.png")


#: The option of each argument a calibration error names (its one-line message names the option).
FLAGS = {"keys": "--fit", "mocap": "--mocap", "force": "--force", "release_time": "--release-time",
         "optimizer": "--optimizer"}


def _message(exc) -> str:
    """A :class:`~yoyo.tools.sysid.plant_recording.CalibrationError`'s message, with the option
    in place of the argument it names."""
    text, arg = str(exc), exc.argument
    if arg in FLAGS and text.startswith(arg):
        return FLAGS[arg] + text[len(arg):]
    return text


def _keys(text: str) -> list[str]:
    return [k.strip() for k in text.split(",") if k.strip()]


def _check_out(out: str) -> Path:
    d = Path(out)
    if "\x00" in out or not out:
        raise UsageError(f"--out {out!r}: expected a directory path")
    if d.exists() and not d.is_dir():
        raise UsageError(f"--out {out}: exists and is not a directory")
    parent = d.parent if not d.exists() else d
    if not parent.is_dir():
        raise UsageError(f"--out {out}: directory {parent} does not exist")
    check_output_path(parent / "plant.yaml", "--out")          # writable (probe file)
    return d


def print_table(cal) -> None:
    from yoyo.tools.sysid.plant_keys import KEY_UNITS

    print(f"calibrated the MuJoCo plant from {', '.join(cal.sigma)}; release t0 = "
          f"{cal.release['t0']:.6g} s ({cal.release['source']}"
          f"{', fitted' if cal.release['fitted'] else ''})")
    print(f"  {'key':<26}{'start':>12}{'value':>13}{'± 95%':>12}{'rel. std':>10}  {'unit':<10} flag")
    for n in cal.keys:
        lo, hi = cal.ci95[n]
        hw = None if lo is None else 0.5 * (hi - lo)
        rel = "" if cal.rel_std[n] is None else f"{cal.rel_std[n]:.3%}"
        flag = "" if cal.identifiable[n] else f"NOT IDENTIFIABLE: {cal.flags[n]}"
        print(f"  {n:<26}{cal.initial[n]:>12.6g}{cal.value[n]:>13.6g}"
              f"{('—' if hw is None else f'{hw:.4g}'):>12}{rel:>10}  {KEY_UNITS[n]:<10} {flag}")
    for n, note in cal.notes.items():
        print(f"  note: {n} {note}")
    for c in cal.sigma:
        unit = "N" if c == "force" else "m"
        print(f"  RMS {c:<6} before {cal.rms_before[c]:.4g} {unit}, after {cal.rms_after[c]:.4g} {unit}"
              f" (noise sigma {cal.sigma[c]:.3g} {unit})")
    print(f"  whitened residual variance {cal.chi2_per_dof:.3f} (1: the plant explains the data to "
          f"the noise); {cal.nfev} plant runs")


def overlay_yaml(cal, sources: str) -> str:
    """The partial config: the identified keys' values, by section."""
    import yaml

    data: dict = {}
    for n in cal.keys:
        if n == "t0" or not cal.identifiable[n]:
            continue
        section, _, name = n.partition(".")
        data.setdefault(section, {})[name] = float(cal.value[n])
    left = [n for n in cal.keys if n != "t0" and not cal.identifiable[n]]
    head = (f"# yoyo calibrate: MuJoCo plant keys identified from {sources}\n"
            "# A partial config over TABLE II: `yoyo run --config THIS.yaml` runs this yo-yo\n")
    if left:
        head += f"# not identifiable from the recording, left at their config value: {', '.join(left)}\n"
    return head + (yaml.safe_dump(data, sort_keys=False) if data else "{}\n")


def figure_png(rec, cal) -> bytes:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = len(rec.channels)
    fig, axes = plt.subplots(2, n, figsize=(6.5 * n, 6), squeeze=False, sharex="col",
                             gridspec_kw={"height_ratios": [2.5, 1]})
    for j, c in enumerate(rec.channels):
        p0, p1 = cal.predictions["before"][j], cal.predictions["after"][j]
        ax, axr = axes[0, j], axes[1, j]
        ax.plot(c.t, c.value, ".", ms=1.5, color="0.45", label="data")
        ax.plot(c.t, p0, "-", lw=0.8, color="tab:orange", label="plant before")
        ax.plot(c.t, p1, "-", lw=0.8, color="tab:blue", label="plant after")
        ax.set_ylabel(f"{c.name} [{c.unit}]")
        ax.set_title(f"{c.name}: RMS {cal.rms_before[c.name]:.3g} -> {cal.rms_after[c.name]:.3g} {c.unit}")
        ax.legend(loc="best", fontsize=8)
        axr.plot(c.t, c.value - p0, ".", ms=1, color="tab:orange", label="before")
        axr.plot(c.t, c.value - p1, ".", ms=1, color="tab:blue", label="after")
        axr.axhline(0.0, color="k", lw=0.5)
        axr.set_ylabel(f"data - plant [{c.unit}]")
        axr.set_xlabel("t [s]")
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=100)
    plt.close(fig)
    return buf.getvalue()


def report_files(rb) -> dict[str, bytes]:
    """The sysid report's HTML, made to render offline: plotly.js (the installed plotly's own
    copy) beside it instead of the CDN (the layout's Google font then falls back to a local one)."""
    import plotly.offline as po

    html = rb.build()
    cdn = f'<script src="https://cdn.plot.ly/plotly-{po.get_plotlyjs_version()}.min.js"></script>'
    html = html.replace(cdn, '<script src="plotly.min.js"></script>')
    return {"report.html": html.encode("utf-8"), "plotly.min.js": po.get_plotlyjs().encode("utf-8")}


def _write_dir(out: Path, files: dict[str, bytes]) -> dict[str, str]:
    """Write the files into ``out`` whole or not at all: into a fresh temporary directory beside
    it, renamed into place when ``out`` does not exist; else file by file atomically."""
    if not out.exists():
        tmp = Path(tempfile.mkdtemp(dir=out.parent if str(out.parent) else ".", prefix=f".{out.name}."))
        try:
            for name, data in files.items():
                (tmp / name).write_bytes(data)
            os.chmod(tmp, 0o777 & ~_umask())
            os.replace(tmp, out)
        except OSError as exc:
            shutil.rmtree(tmp, ignore_errors=True)
            raise UsageError(f"--out {out}: cannot write ({exc.strerror or exc})") from None
        except BaseException:
            shutil.rmtree(tmp, ignore_errors=True)
            raise
    else:
        for name, data in files.items():
            write_atomic(out / name, data)
    return {name: str(out / name) for name in files}


def _umask() -> int:
    m = os.umask(0)
    os.umask(m)
    return m


def run(args, cfg: Config) -> dict:
    from yoyo.tools.sysid.plant_keys import KEY_UNITS, check_keys
    from yoyo.tools.sysid.plant_recording import CalibrationError, recording_from_logs
    from yoyo.tools.sysid.plant_sysid import calibrate

    out = _check_out(args.out) if args.out else None
    if not args.mocap and not args.force:
        raise UsageError("give --mocap FILE and/or --force FILE (CSV with a header row, SI units)")
    try:
        rec = recording_from_logs(args.mocap, args.force, args.release_time)
        keys = _keys(args.fit)
        check_keys(cfg, keys, rec)
        cal = calibrate(cfg, rec, keys, optimizer=args.optimizer, max_iter=args.max_iter,
                        report=out is not None,
                        t0=None if args.release_time is None else float(args.release_time),
                        bootstrap=args.bootstrap, seed=cfg.run.seed)
    except CalibrationError as exc:
        raise UsageError(_message(exc)) from None
    print_table(cal)
    params = {}
    for n in cal.keys:
        lo, hi = cal.ci95[n]
        params[n] = {"value": cal.value[n], "std": cal.std[n], "ci95": [lo, hi],
                     "rel_std": cal.rel_std[n], "identifiable": cal.identifiable[n],
                     "flag": cal.flags[n], "unit": KEY_UNITS[n], "initial": cal.initial[n],
                     "ci95_method": cal.extras["ci95_method"], "wald": cal.extras["wald"][n],
                     "note": cal.notes.get(n, "")}
    result = {
        "params": params,
        "correlation": {"order": list(cal.keys), "matrix": np.asarray(cal.correlation).tolist()},
        "residual_rms": {"before": cal.rms_before, "after": cal.rms_after},
        "noise_sigma": cal.sigma,
        "chi2_per_dof": cal.chi2_per_dof,
        "identifiability": {"singular_values": cal.singular_values, "sensitivity": cal.sensitivity,
                            "rel_std_alone": cal.extras["std_alone"]},
        "identifiable": dict(cal.identifiable),
        "release": cal.release,
        "n_samples": {c.name: int(c.t.size) for c in rec.channels},
        "plant": {"hand": "fixed", "preset": cfg.plant.preset, "swing": cfg.plant.swing},
        "optimizer": args.optimizer,
        "max_iter": args.max_iter,
        "bootstrap": args.bootstrap,
        "model_evaluations": cal.nfev,
        "message": cal.message,
        "files": {},
    }
    if not all(math.isfinite(v) for v in cal.rms_after.values()):
        raise UsageError("the plant produced no finite prediction for this recording")
    if out is not None:
        sources = " and ".join(x for x in (args.mocap, args.force) if x)
        files = {"plant.yaml": overlay_yaml(cal, sources).encode("utf-8"), "fit.png": figure_png(rec, cal)}
        files.update(report_files(cal.report))
        result["files"] = _write_dir(out, files)
        print(f"wrote {out}/plant.yaml (yoyo run --config {out}/plant.yaml), {out}/report.html "
              f"(offline, with plotly.min.js) and {out}/fit.png")
    return result
