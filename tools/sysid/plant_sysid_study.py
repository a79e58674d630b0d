"""The measurements behind docs/calibrate.md: identifiability, Monte Carlo, second recording, cost.

Run ``python -m yoyo.tools.sysid.plant_sysid_study identifiability|montecarlo|holdout|cost [--out DIR]``
(each writes its recordings into DIR, default a temporary directory, and prints a table). They
are minutes of CPU each, which is why they are a script and not part of the test suite.

- ``identifiability``: the whitened Jacobian of a recording of the default full plant at the
  truth, for every yoyo.* and plant.* key, with force + mocap, force alone, mocap alone: each
  key's relative std when it alone is fitted and when all the plant effects (``EFFECT_KEYS``)
  are fitted together (yoyo.* known), and the singular values.
- ``montecarlo``: the recovery fit (:data:`CHANGED` from the defaults) over noise seeds: mean
  reported std against the seed-to-seed spread of the estimates, and how many 95% intervals
  cover the truth.
- ``holdout``: RMS error of the default and of the calibrated plant on a second recording of
  the same yo-yo (another seed and hold time).
- ``cost``: wall time of a calibration over wall time of one plant run of the same span.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import numpy as np

from yoyo.tools.cli.main import main as yoyo

#: The recovery test's yo-yo: three effect values changed from the defaults.
CHANGED = {"plant.string_stiffness": 2600.0, "plant.coulomb_friction": 3e-5,
           "plant.mass_offset": 3e-4}
#: Recording of the recovery test: duration after the release and hold [s].
DURATION, HOLD = 4.0, 0.3


def record(out: Path, name: str, duration: float, hold: float, seed: int, changed: dict,
           mocap_noise: float = 5e-4) -> tuple[str, str]:
    """``yoyo simulate --plant mujoco`` logs (force + mocap) of the yo-yo ``changed``."""
    f, m = str(out / f"{name}_force.csv"), str(out / f"{name}_mocap.csv")
    args = ["simulate", "--plant", "mujoco", "--duration", str(duration), "--hold", str(hold),
            "--sensor-log", f, "--mocap-log", m, "--mocap-noise", str(mocap_noise), "--no-rerun",
            "--set", f"run.seed={seed}"]
    for k, v in changed.items():
        args += ["--set", f"{k}={v!r}"]
    import contextlib
    import io

    with contextlib.redirect_stdout(io.StringIO()):
        assert yoyo(args) == 0
    return m, f


def _calibrate(out: Path, tag: str, mocap, force, fit: list[str], extra=()) -> dict:
    import contextlib
    import io

    js = out / f"{tag}.json"
    args = ["calibrate", "--fit", ",".join(fit), "--json", str(js), *extra]
    if mocap:
        args += ["--mocap", mocap]
    if force:
        args += ["--force", force]
    with contextlib.redirect_stdout(io.StringIO()):
        rc = yoyo(args)
    assert rc == 0, rc
    return json.loads(js.read_text())


def identifiability(out: Path, duration: float = 6.0) -> None:
    from yoyo.config import load_config
    from yoyo.tools.sysid.plant_keys import EFFECT_KEYS, YOYO_KEYS
    from yoyo.tools.sysid.plant_recording import recording_from_logs
    from yoyo.tools.sysid.plant_sysid import jacobian_identifiability
    from yoyo.tools.sysid.sysid_problem import SysidProblem

    cfg = load_config(None, [])
    m, f = record(out, "ident", duration, 0.5, 0, {})
    keys = list(YOYO_KEYS) + list(EFFECT_KEYS)
    print(f"default full plant, {duration:g} s after a 0.5 s hold; force 1 kHz 5 mN, mocap 60 fps 0.5 mm")
    print("relative std (1 sigma) of each key: fitted alone | all 11 effects + t0 fitted together")
    rows = {}
    for label, mo, fo in (("force+mocap", m, f), ("force", None, f), ("mocap", m, None)):
        rec = recording_from_logs(mo, fo)
        ks = [k for k in keys if not (k == "yoyo.m" and fo is None)]
        prob = SysidProblem(cfg, rec, ks, None)
        J = prob.jacobian(prob.params.as_vector())
        names = ks + ["t0"]
        alone = jacobian_identifiability(J, names)["std_alone"]
        eff = [names.index(k) for k in EFFECT_KEYS] + [len(names) - 1]
        joint = jacobian_identifiability(J[:, eff], [names[i] for i in eff])
        rows[label] = ({n: float(alone[i]) for i, n in enumerate(names)},
                       {names[i]: float(joint["std"][j]) for j, i in enumerate(eff)},
                       joint["singular_values"])
    print(f"| key | {' | '.join(rows)} |")
    print("|---|" + "---|" * len(rows))
    for n in keys:
        cells = []
        for label in rows:
            a, j, _ = rows[label]
            if n not in a:
                cells.append("—")
                continue
            cells.append(f"{a[n]:.2%}" + (f" \\| {j[n]:.2%}" if n in j else ""))
        print(f"| `{n}` | {' | '.join(cells)} |")
    for label in rows:
        sv = np.array(rows[label][2])
        print(f"singular values ({label}, effects + t0): {', '.join(f'{v:.3g}' for v in sv)}; "
              f"condition {sv[0] / sv[-1]:.3g}")


def montecarlo(out: Path, seeds: int = 8, bootstrap: int = 6) -> None:
    fit = list(CHANGED)
    est = {k: [] for k in fit}
    std = {m: {k: [] for k in fit} for m in ("bootstrap", "wald")}
    cov = {m: {k: 0 for k in fit} for m in ("bootstrap", "wald")}
    for s in range(seeds):
        m, f = record(out, f"mc{s}", DURATION, HOLD, 100 + s, CHANGED)
        res = _calibrate(out, f"mc{s}", m, f, fit, ["--bootstrap", str(bootstrap)])
        for k in fit:
            p = res["params"][k]
            est[k].append(p["value"])
            for method, q in (("bootstrap", p), ("wald", p["wald"])):
                std[method][k].append(q["std"])
                lo, hi = q["ci95"]
                cov[method][k] += int(lo <= CHANGED[k] <= hi)
        print(f"seed {100 + s}: " + ", ".join(f"{k} {res['params'][k]['value']:.5g} "
                                              f"(std {res['params'][k]['std']:.3g})" for k in fit))
    print(f"{seeds} noise seeds, {DURATION:g} s after a {HOLD:g} s hold, force + mocap; "
          f"--bootstrap {bootstrap}")
    print("| key | truth | mean estimate | spread (std of estimates) | mean reported std: bootstrap "
          "| std / spread | 95% covered | Wald (sysid) std | std / spread | 95% covered |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for k in fit:
        e = np.array(est[k])
        sp = float(np.std(e, ddof=1))
        b, w = float(np.mean(std["bootstrap"][k])), float(np.mean(std["wald"][k]))
        print(f"| `{k}` | {CHANGED[k]:.4g} | {e.mean():.5g} | {sp:.3g} ({sp / CHANGED[k]:.2%}) | "
              f"{b:.3g} | {b / sp:.2f} | {cov['bootstrap'][k]}/{seeds} | {w:.3g} | {w / sp:.2f} | "
              f"{cov['wald'][k]}/{seeds} |")


def holdout(out: Path) -> None:
    fit = list(CHANGED)
    m, f = record(out, "train", DURATION, HOLD, 1, CHANGED)
    cal_dir = out / "cal"
    _calibrate(out, "train", m, f, fit, ["--out", str(cal_dir)])
    m2, f2 = record(out, "second", 8.0, 0.6, 2, CHANGED)
    before = _calibrate(out, "before", m2, f2, fit, ["--max-iter", "0"])
    after = _calibrate(out, "after", m2, f2, fit, ["--max-iter", "0", "--config",
                                                   str(cal_dir / "plant.yaml")])
    print("second recording: 8 s after a 0.6 s hold, run.seed=2 (training: 4 s, 0.3 s hold, seed 1)")
    print("| channel | noise sigma | RMS default plant | RMS calibrated plant |")
    print("|---|---|---|---|")
    for c in before["residual_rms"]["before"]:
        unit = "N" if c == "force" else "m"
        print(f"| {c} | {before['noise_sigma'][c]:.3g} {unit} | "
              f"{before['residual_rms']['before'][c]:.4g} {unit} | "
              f"{after['residual_rms']['before'][c]:.4g} {unit} |")


def cost(out: Path, repeats: int = 3) -> None:
    from yoyo.config import load_config
    from yoyo.tools.sysid.sysid_problem import run

    fit = list(CHANGED)
    m, f = record(out, "cost", DURATION, HOLD, 3, CHANGED)
    cfg = load_config(None, [])
    rows = []
    for k in range(repeats + 1):
        boot = "0" if k < repeats else "6"          # the fit alone, then once with the bootstrap
        t = time.perf_counter()
        run(cfg, DURATION + HOLD)
        sim = time.perf_counter() - t
        t = time.perf_counter()
        res = _calibrate(out, "cost", m, f, fit, ["--bootstrap", boot])
        fit_t = time.perf_counter() - t
        rows.append((boot, fit_t / sim))
        print(f"--bootstrap {boot}: calibration {fit_t:.2f} s ({res['model_evaluations']} plant runs), "
              f"one run of {DURATION + HOLD:g} s {sim:.3f} s: ratio {fit_t / sim:.0f}")
    r0 = [r for b, r in rows if b == "0"]
    print(f"cost in simulations: {min(r0):.0f}-{max(r0):.0f} (fit alone), "
          f"{rows[-1][1]:.0f} (with the default bootstrap)")


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m yoyo.tools.sysid.plant_sysid_study",
                                description=__doc__.split("\n")[0])
    p.add_argument("what", choices=("identifiability", "montecarlo", "holdout", "cost"))
    p.add_argument("--out", help="directory for the recordings (default: a temporary one)")
    p.add_argument("--seeds", type=int, default=8, help="montecarlo: noise seeds (default 8)")
    p.add_argument("--bootstrap", type=int, default=6, help="montecarlo: refits (default 6)")
    a = p.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(a.out) if a.out else Path(tmp)
        out.mkdir(parents=True, exist_ok=True)
        t = time.perf_counter()
        if a.what == "montecarlo":
            montecarlo(out, a.seeds, a.bootstrap)
        else:
            globals()[a.what](out)
        print(f"({time.perf_counter() - t:.0f} s)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
