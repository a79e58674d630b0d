"""`yoyo identify` end to end: JSON contract, config overlay, figure, flags and one-line errors."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest

from yoyo.config import load_config
from yoyo.observer import identify as idf
from yoyo.observer.analytic.compiled import simulate_fast
from yoyo.observer.analytic.dynamics import YoyoModel
from yoyo.tools.cli.main import main
from yoyo.tools.logs.csv_logs import write_force_log, write_mocap_log

TRUTH = {"m": 0.054, "r": 0.0103, "J": 6.3e-5}


def _truth(duration):
    cfg = load_config(None, ["model.theta_s=held"])
    p = replace(cfg.model_params, **TRUTH)
    return simulate_fast(YoyoModel(p, cfg.model, cfg.hand), duration, dt=1e-4), p


@pytest.fixture(scope="module")
def logs(tmp_path_factory):
    d = tmp_path_factory.mktemp("logs")
    tr, p = _truth(3.6)
    rng = np.random.default_rng(7)
    t = np.arange(4000) / 1000.0 + 2e-4             # 4 s at 1 kHz, held for the first 0.5 s
    tau = t - 0.5
    f = np.interp(tau, tr.t, tr.tension)
    f[tau < 0] = p.m * p.g
    write_force_log(d / "drop.csv", t, f + 5e-3 * rng.standard_normal(t.size), y_t=np.zeros(t.size),
                    u=np.zeros(t.size))
    tm = np.arange(0, 3.5, 1 / 60.0)
    y = np.interp(tm, tr.t, tr.centre[:, 1] - tr.x[:, 3])
    write_mocap_log(d / "mocap.csv", tm, y + 5e-4 * rng.standard_normal(tm.size))
    write_mocap_log(d / "short.csv", tm[:24], y[:24] + 5e-4 * rng.standard_normal(24))
    write_mocap_log(d / "moving.csv", tm, y, y_t=1e-3 * np.sin(tm))
    write_force_log(d / "pushed.csv", t, f, u=np.where(t > 1, 0.2, 0.0))
    return d


def test_force_log_json_yaml_png(logs, tmp_path, capsys):
    out, js = tmp_path / "id", tmp_path / "id.json"
    assert main(["identify", "--force", str(logs / "drop.csv"), "--out", str(out), "--json", str(js)]) == 0
    table = capsys.readouterr().out
    assert "release t0" in table and "detected from the force" in table
    res = json.loads(js.read_text())
    assert set(res["params"]) == {"m", "r", "l_w", "J", "e", "t0"}
    for p in res["params"].values():
        assert {"value", "std", "ci95"} <= set(p) and p["ci95"][0] < p["value"] < p["ci95"][1]
        assert p["identifiable"] is True
    for name, v in TRUTH.items():         # the truth within 4 reported std (a loose sanity bound)
        assert abs(res["params"][name]["value"] - v) < 4 * res["params"][name]["std"], name
    assert abs(res["release"]["t0"] - 0.5) < 1e-3 and res["release"]["hold"] is True
    assert res["correlation"]["order"] == ["m", "r", "l_w", "J", "e", "t0"]
    C = np.array(res["correlation"]["matrix"])
    assert C.shape == (6, 6) and np.allclose(np.diag(C), 1.0) and np.allclose(C, C.T)
    assert set(res["residual_rms"]) == {"force"} and res["n_samples"]["force"] > 3900
    # the noise the data were made with, recovered from the residuals (4000 samples: ~1.1% 1-sigma)
    assert abs(res["residual_rms"]["force"] / 5e-3 - 1) < 0.05
    assert res["fixed"]["l"] == 0.09364 and "m" not in res["fixed"]
    # the overlay is a partial config that load_config accepts, and the model believes its values
    cfg = load_config(tmp_path / "id.yaml")
    for name in ("m", "r", "l_w", "J", "e"):
        assert getattr(cfg.model_params, name) == res["params"][name]["value"]
    png = (tmp_path / "id.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 10_000
    assert sorted(p.name for p in tmp_path.iterdir()) == ["id.json", "id.png", "id.yaml"]


def test_mocap_default_set_and_joint(logs, tmp_path):
    js = tmp_path / "m.json"
    assert main(["identify", "--mocap", str(logs / "mocap.csv"), "--profile", "none",
                 "--set", f"yoyo.m={TRUTH['m']}", "--json", str(js)]) == 0
    res = json.loads(js.read_text())
    assert list(res["params"]) == ["r", "l_w", "J", "e"] and res["fixed"]["m"] == TRUTH["m"]
    assert abs(res["params"]["J"]["value"] - TRUTH["J"]) < 4 * res["params"]["J"]["std"]


def test_short_record_flags_friction(logs, tmp_path, capsys):
    # 0.4 s of mocap ends before the first bottom: the spin friction barely acts in it
    js = tmp_path / "s.json"
    assert main(["identify", "--mocap", str(logs / "short.csv"), "--fit", "J,e", "--json", str(js)]) == 0
    res = json.loads(js.read_text())
    assert res["identifiable"]["e"] is False and "half-width" in res["params"]["e"]["flag"]
    assert res["identifiable"]["J"] is True
    assert "NOT DETERMINED" in capsys.readouterr().out
    # an e fitted as not determined is left out of the overlay
    assert main(["identify", "--mocap", str(logs / "short.csv"), "--fit", "J,e", "--out",
                 str(tmp_path / "s")]) == 0
    assert "e:" not in (tmp_path / "s.yaml").read_text()


@pytest.mark.parametrize("args, match", [
    ([], "give --mocap FILE and/or --force FILE"),
    (["--mocap", "{logs}/mocap.csv", "--fit", "m,J"], "m cannot be identified from the yo-yo's motion alone"),
    (["--mocap", "{logs}/mocap.csv", "--fit", "J,k"], "--fit: unknown parameter 'k'"),
    (["--mocap", "{logs}/mocap.csv", "--fit", "J,J"], "give each parameter once"),
    (["--mocap", "{logs}/moving.csv"], "column y_t moves by"),
    (["--force", "{logs}/pushed.csv"], "column u is nonzero"),
    (["--force", "{logs}/drop.csv", "--release-time", "9"], "--release-time 9.0: must lie within the data"),
    (["--force", "{logs}/drop.csv", "--profile", "l"], "--profile: 'l' is not fitted"),
    (["--force", "{logs}/drop.csv", "--loss", "l3"], "invalid choice: 'l3'"),
    (["--force", "{logs}/drop.csv", "--out", "/nonexistent/id"], "directory /nonexistent does not exist"),
])
def test_bad_input_one_line_exit_2(logs, tmp_path, capsys, args, match):
    argv = ["identify"] + [a.format(logs=logs) for a in args] + ["--json", str(tmp_path / "x.json")]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("yoyo: error: ") and match in err and "\n" not in err
    assert list(tmp_path.iterdir()) == []


def test_release_detection_without_hold():
    t = np.arange(2000) / 1000.0
    tr, p = _truth(2.1)
    f = np.interp(t, tr.t, tr.tension)
    t0, hold = idf.detect_release(t, f)
    assert (t0, hold) == (0.0, False)
