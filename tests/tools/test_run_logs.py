"""The logs ``yoyo simulate`` and ``yoyo run`` write for ``yoyo identify``, read back.

Checked against independent facts: while held, the sensor reads the weight m g (noise-free
here); released, the tension drops at once to m g J / (J + m r_s²) (the fall of a wound yo-yo
from rest, DESIGN §9); motion capture reads 0 before the release and falls by ½ a t² with
a = g m r_s² / (J + m r_s²) at first; the run's log has one row per control tick.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from yoyo.config import load_config
from yoyo.tools.cli.main import main
from yoyo.tools.logs.csv_logs import read_force_log, read_mocap_log


@pytest.mark.parametrize("plant", ["analytic", "mujoco"])
def test_simulate_hold_sensor_and_mocap_logs(tmp_path, plant):
    hold, cfg = 0.3, load_config()
    y = cfg.yoyo
    sensor, mocap, js = tmp_path / "f.csv", tmp_path / "m.csv", tmp_path / "r.json"
    extra = ["--set", "plant.preset=analytic-equivalent"] if plant == "mujoco" else []
    code = main(["simulate", "--plant", plant, "--duration", "1.2", "--hold", str(hold),
                 "--sensor-log", str(sensor), "--mocap-log", str(mocap), "--mocap-rate", "200",
                 "--no-rerun", "--json", str(js), "--set", "sensor.noise=0", *extra])
    assert code == 0
    f = read_force_log(sensor)
    weight = y.m * y.g
    held = f["t"] < hold - 1e-9
    np.testing.assert_allclose(f["force"][held], weight, rtol=1e-12)
    assert f["t"][1] - f["t"][0] == pytest.approx(1e-3)
    fall = f["force"][(f["t"] > hold + 0.002) & (f["t"] < hold + 0.004)]
    expect = weight * y.J / (y.J + y.m * y.r_s ** 2)
    # within 1%: R falls from r_s by ~l_w/2π x θ (θ ~ 0.05 rad here) and the hand/string settle
    np.testing.assert_allclose(fall, expect, rtol=0.01)
    m = read_mocap_log(mocap)
    assert m["t"][1] == pytest.approx(1 / 200)
    np.testing.assert_allclose(m["y"][m["t"] <= hold], 0.0, atol=1e-9)
    a = y.g * y.m * y.r_s ** 2 / (y.J + y.m * y.r_s ** 2)
    early = (m["t"] > hold) & (m["t"] < hold + 0.05)
    np.testing.assert_allclose(m["y"][early], -0.5 * a * (m["t"][early] - hold) ** 2, atol=2e-5)
    res = json.loads(js.read_text())
    assert res["release_time"] == hold and res["bottoms"][0]["t"] > hold


def test_run_sensor_log_has_a_row_per_tick(tmp_path):
    log = tmp_path / "run.csv"
    assert main(["run", "--plant", "analytic", "--duration", "1", "--no-rerun", "--no-progress",
                 "--sensor-log", str(log)]) == 0
    f = read_force_log(log)
    assert f["t"].size == 1000 and f["t"][0] == pytest.approx(1e-3)
    assert set(f) >= {"t", "force", "y_t", "u"}
    assert np.all(np.isfinite(f["force"])) and math.isclose(f["t"][-1], 1.0, rel_tol=1e-9)


def test_unwritable_log_paths_fail_in_one_line(tmp_path, capsys):
    code = main(["simulate", "--duration", "0.5", "--sensor-log", str(tmp_path / "no" / "f.csv"),
                 "--no-rerun"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "--sensor-log" in err[0]
    code = main(["simulate", "--duration", "0.5", "--mocap-log", str(tmp_path), "--no-rerun"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "is a directory" in err[0]
