"""`yoyo calibrate`: recovery of changed plant effects from a noisy recording, outputs, bad input.

The recording is made by `yoyo simulate --plant mujoco` itself (the protocol a user's log would
follow: held for --hold s, released fully wound at rest), 4 s after a 0.3 s hold, with the
sensor's 5 mN noise and 0.5 mm of mocap noise. The Monte-Carlo check of the intervals (8 noise
seeds) is `python -m yoyo.tools.sysid.plant_sysid_study montecarlo`, reported in docs/calibrate.md.
"""

from __future__ import annotations

import contextlib
import io
import json

import numpy as np
import pytest

from yoyo.config import load_config
from yoyo.tools.cli.main import main
from yoyo.tools.sysid.plant_sysid_study import CHANGED, DURATION, HOLD

pytest.importorskip("mujoco.sysid.report")

SENSOR_NOISE, MOCAP_NOISE = 0.005, 5e-4        # the noise the recording was made with (the truth)
#: bootstrap refits of the recovery test (the default is 6; 4 keeps the test near a minute, its
#: Student-t interval with 3 degrees of freedom is correspondingly wider)
BOOTSTRAP = 4


def _run(argv):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(argv)
    return code, out.getvalue(), err.getvalue()


def _simulate(d, name, duration, hold, seed, changed):
    f, m = d / f"{name}_force.csv", d / f"{name}_mocap.csv"
    argv = ["simulate", "--plant", "mujoco", "--duration", str(duration), "--hold", str(hold),
            "--sensor-log", str(f), "--mocap-log", str(m), "--mocap-noise", str(MOCAP_NOISE),
            "--no-rerun", "--set", f"run.seed={seed}"]
    for k, v in changed.items():
        argv += ["--set", f"{k}={v!r}"]
    code, _, err = _run(argv)
    assert code == 0, err
    return f, m


@pytest.fixture(scope="module")
def logs(tmp_path_factory):
    d = tmp_path_factory.mktemp("calibrate")
    f, m = _simulate(d, "rec", DURATION, HOLD, 5, CHANGED)
    fs, ms = _simulate(d, "short", 0.6, 0.3, 5, {})
    return {"dir": d, "force": f, "mocap": m, "short_force": fs, "short_mocap": ms}


@pytest.fixture(scope="module")
def recovered(logs):
    out, js = logs["dir"] / "cal", logs["dir"] / "cal.json"
    code, table, err = _run(["calibrate", "--mocap", str(logs["mocap"]), "--force", str(logs["force"]),
                             "--fit", ",".join(CHANGED), "--bootstrap", str(BOOTSTRAP), "--out", str(out),
                             "--json", str(js)])
    assert code == 0, err
    return json.loads(js.read_text()), out, table


def test_recovery_of_three_changed_effects(recovered):
    res, _, table = recovered
    assert list(res["params"]) == [*CHANGED, "t0"]
    for key, truth in CHANGED.items():
        p = res["params"][key]
        lo, hi = p["ci95"]
        # the acceptance: the truth inside the reported 95% interval (the bootstrap's;
        # their coverage over noise seeds is the Monte Carlo of docs/calibrate.md)
        assert lo <= truth <= hi, (key, p)
        assert p["ci95_method"].startswith("parametric bootstrap, 4 refits")
        assert p["initial"] == load_config(None, []).to_dict()["plant"][key.split(".")[1]]
        if p["identifiable"]:
            # the acceptance bound: a 95% interval no wider than +-25% of the value
            assert hi - p["value"] <= 0.25 * p["value"] and p["value"] - lo <= 0.25 * p["value"], key
    # the string's stiffness (its ringing in the force), the Coulomb friction (the decay of the
    # bounces) and the mass offset are pinned by a drop: the Fisher information of
    # docs/calibrate.md gives 0.04%, 2.1% and 0.7% (1 sigma) for them even with all eleven
    # effects fitted together
    assert all(res["identifiable"][k] for k in CHANGED), res["identifiable"]
    # the release time: the recording's hold is 0.3 s exactly
    assert res["release"]["fitted"] and abs(res["release"]["t0"] - HOLD) < 1e-4
    assert "NOT IDENTIFIABLE" not in table
    assert res["bootstrap"] == BOOTSTRAP and res["model_evaluations"] > 5 * 20   # 5 fits of >= 20 runs


def test_residuals_reach_the_noise_the_recording_was_made_with(recovered):
    """After the fit the residual RMS is the injected noise (an independent truth: the sensor
    noise of the config and --mocap-noise); 3% covers the sampling error of an RMS over 259 mocap
    frames (1/sqrt(2 n) = 4.4% at 1 sigma for y and x: 8% allowed there) and 4300 force samples
    (1.1%)."""
    res, _, _ = recovered
    rms = res["residual_rms"]["after"]
    assert abs(rms["force"] / SENSOR_NOISE - 1) < 0.03, rms
    assert abs(rms["y"] / MOCAP_NOISE - 1) < 0.08 and abs(rms["x"] / MOCAP_NOISE - 1) < 0.08, rms
    assert res["residual_rms"]["before"]["force"] > 5 * SENSOR_NOISE     # the defaults do not fit
    # the weights: each channel's noise from its third differences, within 5% of the truth
    assert abs(res["noise_sigma"]["force"] / SENSOR_NOISE - 1) < 0.05
    assert abs(res["noise_sigma"]["y"] / MOCAP_NOISE - 1) < 0.15
    assert 0.9 < res["chi2_per_dof"] < 1.1
    C = np.array(res["correlation"]["matrix"])
    assert C.shape == (4, 4) and np.allclose(np.diag(C), 1.0) and np.allclose(C, C.T)
    assert len(res["identifiability"]["singular_values"]) == 4


def test_outputs_plant_yaml_report_png(recovered, logs):
    res, out, _ = recovered
    cfg = load_config([out / "plant.yaml"])          # what `yoyo run --config DIR/plant.yaml` reads
    for key in CHANGED:
        if res["identifiable"][key]:
            assert getattr(cfg.plant, key.split(".")[1]) == res["params"][key]["value"]
    assert cfg.yoyo == load_config(None, []).yoyo      # only the fitted keys change
    html = (out / "report.html").read_text()
    assert "cdn.plot.ly" not in html and '<script src="plotly.min.js"></script>' in html
    assert (out / "plotly.min.js").stat().st_size > 1_000_000
    assert "plant.string_stiffness" in html and "Covariance" in html
    assert (out / "fit.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert set(res["files"]) == {"plant.yaml", "fit.png", "report.html", "plotly.min.js"}
    assert not [p for p in logs["dir"].iterdir() if p.name.startswith(".cal.")]   # no leftovers


def test_evaluate_only_is_deterministic_and_reads_the_mocap_release(logs, tmp_path):
    """--max-iter 0 evaluates and analyses the starting plant (what the README's second-recording
    table uses); twice gives the same JSON byte for byte. From the mocap alone the release comes
    from y(t) (its alignment with the starting plant): within 1 ms of the recording's hold."""
    outs = []
    for k in range(2):
        js = tmp_path / f"e{k}.json"
        code, _, err = _run(["calibrate", "--mocap", str(logs["mocap"]), "--fit",
                             "plant.coulomb_friction,plant.twist_damping", "--max-iter", "0",
                             "--json", str(js)])
        assert code == 0, err
        outs.append(js.read_bytes())
    assert outs[0] == outs[1]
    res = json.loads(outs[0])
    assert res["release"]["source"] == "detected from the mocap"
    assert abs(res["release"]["t0"] - HOLD) < 1e-3
    assert res["residual_rms"]["before"] == res["residual_rms"]["after"]
    # what the camera alone can tell (docs/calibrate.md): the friction (~1% alone), not the
    # twist damping (~450% alone)
    assert res["identifiable"]["plant.coulomb_friction"] and not res["identifiable"]["plant.twist_damping"]
    assert "half-width" in res["params"]["plant.twist_damping"]["flag"]


def _err(argv, out=None):
    code, _, err = _run(argv)
    assert code == 2, err
    assert err.startswith("yoyo: error: ") and err.count("\n") == 1 and "Traceback" not in err
    if out is not None:
        assert not out.exists()
    return err


@pytest.mark.parametrize("fit, match", [
    ("plant.nonsense", "unknown key 'plant.nonsense'"),
    ("model.params.J", "is not a plant key"),
    ("sensor.noise", "is not a plant key"),
    ("plant.timestep", "a solver setting"),
    ("plant.swing", "a choice, not a number"),
    ("plant.hand_contact", "a switch, not a number"),
    ("yoyo.m_t", "the hand is clamped"),
    ("yoyo.g", "gravity"),
    ("plant.string_stiffness,plant.string_stiffness", "given twice"),
    (",", "no keys given"),
])
def test_bad_fit_keys(logs, tmp_path, fit, match):
    out = tmp_path / "cal"
    err = _err(["calibrate", "--force", str(logs["force"]), "--fit", fit, "--out", str(out)], out)
    assert match in err, err


@pytest.mark.parametrize("sets, fit, match", [
    (["plant.coulomb_friction=0"], "plant.coulomb_friction", "is 0 in the config"),
    (["plant.twist_stiffness=0"], "plant.twist_damping", "plant.twist_stiffness=0"),
    (["plant.preset=analytic-equivalent"], "plant.string_stiffness", "analytic-equivalent"),
    (["plant.swing=held"], "yoyo.c", "plant.swing=held"),
])
def test_ill_chosen_keys_for_this_plant(logs, tmp_path, sets, fit, match):
    out = tmp_path / "cal"
    argv = ["calibrate", "--force", str(logs["force"]), "--fit", fit, "--out", str(out)]
    for s in sets:
        argv += ["--set", s]
    assert match in _err(argv, out)


def test_bad_logs_and_paths(logs, tmp_path):
    out = tmp_path / "cal"
    assert "give --mocap FILE and/or --force FILE" in _err(["calibrate", "--out", str(out)], out)
    assert "cannot read" in _err(["calibrate", "--force", str(tmp_path / "missing.csv")])
    assert "cannot read" in _err(["calibrate", "--mocap", str(tmp_path / "missing.csv"),
                                  "--out", str(out)], out)
    assert "the log is too short" in _err(["calibrate", "--force", str(logs["short_force"]),
                                           "--mocap", str(logs["short_mocap"]), "--out", str(out)], out)
    bad = tmp_path / "bad.csv"
    bad.write_text("t,force\n" + "".join(f"{k * 1e-3},0.5\n" for k in range(5)))
    assert "only 5 samples" in _err(["calibrate", "--force", str(bad)])
    assert "yoyo.m cannot be identified from the motion alone" in _err(
        ["calibrate", "--mocap", str(logs["mocap"]), "--fit", "yoyo.m"])
    assert "--release-time" in _err(["calibrate", "--force", str(logs["force"]), "--release-time", "nan"])
    assert "--release-time" in _err(["calibrate", "--force", str(logs["force"]), "--release-time", "9"])
    a_file = tmp_path / "a-file"
    a_file.write_text("x")
    assert "is not a directory" in _err(["calibrate", "--force", str(logs["force"]), "--out", str(a_file)])
    assert "does not exist" in _err(["calibrate", "--force", str(logs["force"]),
                                     "--out", str(tmp_path / "no" / "cal")])
    assert "--max-iter" in _err(["calibrate", "--force", str(logs["force"]), "--max-iter", "-1"])
    assert not out.exists()


def test_pushed_hand_is_refused(tmp_path):
    from yoyo.tools.logs.csv_logs import write_force_log

    t = np.arange(1, 2001) * 1e-3
    f = tmp_path / "pushed.csv"
    write_force_log(f, t, np.full(t.size, 0.5), u=np.where(t > 1, 0.2, 0.0))
    assert "commanded hand force" in _err(["calibrate", "--force", str(f)])
