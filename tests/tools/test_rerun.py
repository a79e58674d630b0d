"""The Rerun recording of ``yoyo run`` / ``yoyo simulate``, read back from the ``.rrd`` with the SDK.

No viewer: the recordings go to files in a temporary directory and are read back with
``rerun.chunk.RrdReader``. Checks: the entity paths, real and virtual series of the run's length,
the event markers equal to the run's JSON, and geometric facts the 3D part must obey
(independent of the logger: the true bottom is θ = θ_b + π/2; the string leaves the axle at the
lever arm R(θ) from the centre, r <= R <= r_s).
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from yoyo.config import load_config
from yoyo.tools.cli.main import main
from yoyo.tools.viewer.rerun_logger import RATE_3D, RATE_SERIES, planar_centre
from yoyo.tools.viewer.rerun_reader import read_recording, scalar_series

DURATION = 3.0


def _cli(tmp_path, *argv):
    js = tmp_path / "out.json"
    rrd = tmp_path / "out.rrd"
    code = main([*argv, "--rrd", str(rrd), "--json", str(js)])
    return code, json.loads(js.read_text()), rrd


@pytest.fixture(scope="module")
def mujoco_run(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("rerun_run")
    code, res, rrd = _cli(tmp, "run", "--duration", str(DURATION), "--no-progress")
    return res, read_recording(rrd), rrd


@pytest.fixture(scope="module")
def analytic_run(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("rerun_run_analytic")
    code, res, rrd = _cli(tmp, "run", "--plant", "analytic", "--duration", "2", "--no-progress")
    return res, read_recording(rrd), rrd


PATHS = ["/real/hand", "/real/string", "/real/yoyo", "/real/yoyo/discs", "/real/yoyo/mark",
         "/real/trace", "/virtual/hand", "/virtual/string", "/virtual/yoyo", "/virtual/yoyo/discs",
         "/virtual/yoyo/mark", "/virtual/trace", "/events"]
SERIES = ["theta", "theta_dot", "energy"]


def test_entity_paths(mujoco_run):
    res, data, rrd = mujoco_run
    assert res["rrd"] == str(rrd)
    for p in PATHS:
        assert p in data, p
    for q in SERIES:
        assert f"/plots/{q}/real" in data and f"/plots/{q}/virtual" in data
    for p in ("height/real_y", "height/virtual_y", "height/real_hand", "height/virtual_hand",
              "force/measured", "force/true", "force/events", "error/theta", "error/theta_dot",
              "control/u", "V/real", "V/virtual", "V/events", "effects/twist_angle",
              "effects/tilt_angle", "effects/stretch"):
        assert f"/plots/{p}" in data, p
    # the static parts are static; the moving ones are on the sim_time timeline
    assert data["/real/yoyo/discs"]["Cylinders3D:radii"][0] is None
    assert data["/real/yoyo"]["Transform3D:translation"][0] is not None


def test_blueprint_shipped(mujoco_run):
    import rerun as rr

    reader = rr.chunk.RrdReader(str(mujoco_run[2]))
    assert len(reader.blueprints()) == 1 and len(reader.recordings()) == 1


def test_series_lengths(mujoco_run):
    res, data, _ = mujoco_run
    cfg = load_config(None, [])
    assert res["status"] == "ok"           # else the loop stopped early and the count is shorter
    n_ticks = round(DURATION * cfg.run.control_rate)
    every = max(1, round(cfg.run.control_rate / RATE_SERIES))
    n = -(-n_ticks // every)                 # rows logged: every `every`-th tick from the first
    for q in SERIES + ["force/measured", "control/u"]:
        for side in (("real", "virtual") if q in SERIES else ("",)):
            path = f"/plots/{q}/{side}".rstrip("/")
            t, v = scalar_series(data, path)
            assert len(t) == n, path
            assert np.all(np.diff(t) > 0)
    t_real, _ = scalar_series(data, "/plots/theta/real")
    t_virt, _ = scalar_series(data, "/plots/theta/virtual")
    np.testing.assert_array_equal(t_real, t_virt)
    # 3D at ~RATE_3D on a subset of the logged rows
    every_3d = every * max(1, round(cfg.run.control_rate / (RATE_3D * every)))
    assert len(data["/real/yoyo"]["Transform3D:translation"][0]) == -(-n_ticks // every_3d)
    assert len(data["/virtual/string"]["LineStrips3D:strips"][0]) == -(-n_ticks // every_3d)


def _check_events(res, data):
    b = res["bottoms"]
    assert b, "the run has no bottoms to compare"
    t_ev = np.array([x["t"] for x in b])
    for path, key in (("/plots/V/events", "V"), ("/plots/theta_dot/events", "theta_dot_est"),
                      ("/plots/force/events", "peak_tension")):
        t, v = scalar_series(data, path)
        # the timeline has nanosecond resolution
        np.testing.assert_allclose(t, t_ev, atol=1e-9, rtol=0)
        np.testing.assert_array_equal(v, np.array([x[key] for x in b], dtype=float))
    texts = data["/events"]["TextLog:text"][1]
    assert sum("bottom " in s[0] for s in texts) == len(b) + res["rejected_events"]
    # E_d of the JSON, logged at every accepted bottom
    _, ed = scalar_series(data, "/plots/energy/E_d")
    assert ed[-1] == res["E_d"]


def test_event_values_equal_json(mujoco_run):
    _check_events(mujoco_run[0], mujoco_run[1])


def test_real_theta_at_true_bottoms(mujoco_run):
    """Logged real θ, interpolated at the plant's own bottom times, is θ_b + π/2."""
    res, data, _ = mujoco_run
    cfg = load_config(None, [])
    t, th = scalar_series(data, "/plots/theta/real")
    _, thd = scalar_series(data, "/plots/theta_dot/real")
    tb = [x["t_true"] for x in res["bottoms"] if x["t_true"] is not None]
    assert tb
    target = cfg.yoyo.theta_b + 0.5 * math.pi
    # linear interpolation between 1 ms samples: error <= |θ̈| dt² / 8 (θ̈ ~ θ̇²·... in the
    # transition, bounded here by |Δθ̇| per tick times dt), so 0.01 rad is generous
    assert np.max(np.abs(np.interp(tb, t, th) - target)) < 0.01
    # the true θ̇ markers equal the JSON's
    tt, v = scalar_series(data, "/plots/theta_dot/true_bottoms")
    np.testing.assert_array_equal(v, [x["theta_dot"] for x in res["bottoms"] if x["t_true"] is not None])
    assert np.all(np.abs(np.interp(tt, t, thd) - v) < 0.05 * np.abs(v))


def _poses(data, side):
    tm, trans = data[f"/{side}/yoyo"]["Transform3D:translation"]
    _, quat = data[f"/{side}/yoyo"]["Transform3D:quaternion"]
    _, strips = data[f"/{side}/string"]["LineStrips3D:strips"]
    centre = np.array([r[0] for r in trans])
    q = np.array([r[0] for r in quat])
    strip = np.array([r[0] for r in strips])
    return tm, centre, q, strip


@pytest.mark.parametrize("side", ["real", "virtual"])
def test_geometry(mujoco_run, side):
    """Unit quaternions; the string ends at the lever arm R (r <= R <= r_s) from the centre."""
    _, data, _ = mujoco_run
    p = load_config(None, []).yoyo
    tm, centre, q, strip = _poses(data, side)
    np.testing.assert_allclose(np.linalg.norm(q, axis=1), 1.0, atol=1e-6)
    R = np.linalg.norm(strip[:, 1] - centre, axis=1)
    # float32 positions (Rerun's Vec3D) ~ 1e-8 m; the MuJoCo constraints hold to ~1e-5 m
    assert np.all(R > p.r - 2e-4) and np.all(R < p.r_s + 2e-4)
    # the hand end of the string is at the hand
    _, hand = data[f"/{side}/hand"]["Transform3D:translation"]
    np.testing.assert_allclose(strip[:, 0], np.array([h[0] for h in hand]), atol=1e-6)
    # the 3D centre height is the plotted height y at the same times
    t, y = scalar_series(data, f"/plots/height/{side}_y")
    np.testing.assert_allclose(centre[:, 2], np.interp(tm, t, y), atol=1e-6)


def test_virtual_centre_vectorised_matches_model():
    """planar_centre (vectorised, used by the logger) against Spool.centre, through every phase."""
    from yoyo.observer.analytic.dynamics import Spool

    cfg = load_config(None, [])
    spool = Spool.from_params(cfg.model_params, cfg.model.variant, cfg.model.left_length)
    th = np.linspace(0.0, spool.theta_end, 2001)
    for ths in (0.0, 0.3, -0.2):
        cx, cy, L = planar_centre(spool, th, ths)
        ref = np.array([spool.centre(a, ths)[0][:2] for a in th])
        np.testing.assert_allclose(cx, ref[:, 0], atol=1e-12)
        np.testing.assert_allclose(cy, ref[:, 1], atol=1e-12)
        np.testing.assert_allclose(L, [spool.length_radius(a)[0] for a in th], atol=1e-12)


def test_analytic_plant_run(analytic_run):
    res, data, _ = analytic_run
    for p in PATHS:
        assert p in data, p
    assert "/plots/effects/twist_angle" not in data         # no MuJoCo effects on this plant
    _check_events(res, data)


def test_simulate_analytic_is_virtual(tmp_path):
    code, res, rrd = _cli(tmp_path, "simulate", "--duration", "2")
    data = read_recording(rrd)
    assert code == 0 and res["rrd"] == str(rrd)
    assert "/virtual/yoyo" in data and "/real/yoyo" not in data
    t, v = scalar_series(data, "/plots/theta_dot/events")
    np.testing.assert_allclose(t, [b["t"] for b in res["bottoms"]], atol=1e-9, rtol=0)
    np.testing.assert_array_equal(v, [b["theta_dot"] for b in res["bottoms"]])


def test_simulate_mujoco_is_real(tmp_path):
    code, res, rrd = _cli(tmp_path, "simulate", "--plant", "mujoco", "--duration", "1.5")
    data = read_recording(rrd)
    assert "/real/yoyo" in data and "/virtual/yoyo" not in data
    t, v = scalar_series(data, "/plots/force/events")
    np.testing.assert_array_equal(v, [b["peak_tension"] for b in res["bottoms"]])
    assert not list(tmp_path.glob("*.csv"))


def test_no_rerun(tmp_path):
    js = tmp_path / "out.json"
    rrd = tmp_path / "x.rrd"
    main(["simulate", "--duration", "0.5", "--no-rerun", "--rrd", str(rrd), "--json", str(js)])
    assert not rrd.exists() and "rrd" not in json.loads(js.read_text())


def test_rrd_directory_must_exist(tmp_path, capsys):
    code = main(["simulate", "--duration", "0.5", "--rrd", str(tmp_path / "nope" / "x.rrd")])
    assert code == 2 and "--rrd" in capsys.readouterr().err


def _wrap(a):
    return (np.asarray(a) + math.pi) % (2 * math.pi) - math.pi


@pytest.mark.parametrize("side", ["real", "virtual"])
def test_disc_orientation_is_the_spin_angle(mujoco_run, side):
    """The disc (and its spin mark) is turned by θ − θ_s about +y (the wobble tilts the real one)."""
    _, data, _ = mujoco_run
    tm, _, q, _ = _poses(data, side)
    x, y, z, w = q.T
    # image of the body x axis under the rotation; its angle in the x-z plane
    xx = 1 - 2 * (y * y + z * z)
    xz = 2 * (x * z - w * y)
    angle = np.arctan2(-xz, xx)
    t, th = scalar_series(data, f"/plots/theta/{side}")
    ths = np.interp(tm, *scalar_series(data, "/plots/effects/swing_angle")) if side == "real" else 0.0
    err = _wrap(angle - (np.interp(tm, t, th) - ths))
    # float32 quaternions: 1e-6 rad; the real yo-yo's tilt and twist: a few degrees at most
    assert np.max(np.abs(err)) < (0.1 if side == "real" else 1e-5)


def test_render_logs_camera_frames(tmp_path):
    """--render: JPEG frames of the MuJoCo offscreen camera under real/camera, one per 3D pose,
    each a decodable image of the configured size."""
    import io

    from PIL import Image

    rrd = tmp_path / "render.rrd"
    code = main(["run", "--duration", "1", "--render", "--no-progress", "--rrd", str(rrd)])
    assert code in (0, 1)
    data = read_recording(str(rrd))
    t, blobs = data["/real/camera"]["EncodedImage:blob"]
    cfg = load_config(None, [])
    n_ticks = round(1.0 * cfg.run.control_rate)
    every = max(1, round(cfg.run.control_rate / RATE_SERIES))
    every_3d = every * max(1, round(cfg.run.control_rate / (RATE_3D * every)))
    assert len(t) == -(-n_ticks // every_3d)
    x = blobs[-1]
    while isinstance(x, (list, tuple)) and len(x) == 1:
        x = x[0]
    img = Image.open(io.BytesIO(np.asarray(x, dtype=np.uint8).tobytes()))
    assert img.size == (320, 240)
    assert np.asarray(img).mean() > 1.0          # not a black frame: the scene was drawn


def test_default_rrd_paths_do_not_collide(tmp_path):
    from yoyo.tools.viewer.rerun_sink import default_rrd_path

    first = default_rrd_path("run", tmp_path)
    first.write_bytes(b"")
    second = default_rrd_path("run", tmp_path)
    assert second != first and second.parent == first.parent


def test_event_log_is_on_the_timeline(mujoco_run):
    """Every events/ line is temporal: a static TextLog on the same entity would shadow all of
    them in the viewer (the events panel then shows nothing)."""
    res, data, _ = mujoco_run
    t, text = data["/events"]["TextLog:text"]
    assert all(x is not None for x in t)
    assert t[0] == 0.0 and "closed loop" in str(text[0])
    assert len(t) >= len(res["bottoms"]) + 1


def test_params_believed_beside_true(tmp_path):
    """With a drift and the on-line re-identification, the recording holds the true e over time
    (``real/params/e``) and the believed e with its 95 % interval (``virtual/params/...``), the
    numbers of the run JSON, in one view of the blueprint."""
    import rerun as rr

    from yoyo.tools.viewer.rerun_logger import PARAMS_VIEW, blueprint

    code, res, rrd = _cli(tmp_path, "run", "--duration", "8", "--no-progress", "--set",
                          "drift.friction_rate=1.0", "--set", "observer.online=window", "--set",
                          "observer.online_window=3", "--set", "observer.online_every=3", "--set",
                          "observer.online_delay=1")
    data = read_recording(rrd)
    t, e = scalar_series(data, "/real/params/e")
    assert np.allclose(e, res["drift"]["e"]) and np.allclose(t, res["drift"]["t"])
    o = res["online"]
    assert len(o["t"]) >= 3                          # the start and at least two fits
    for k in ("e", "e_lo", "e_hi"):
        t, v = scalar_series(data, f"/virtual/params/{k}")
        assert np.allclose(v[:-1], o[k]) and v[-1] == o[k][-1]
    lo, hi = scalar_series(data, "/virtual/params/e_lo")[1], scalar_series(data, "/virtual/params/e_hi")[1]
    assert np.all(lo < hi)
    assert len(rr.chunk.RrdReader(str(rrd)).blueprints()) == 1
    views = [c for c in _views(blueprint().root_container) if getattr(c, "name", None) == PARAMS_VIEW]
    assert len(views) == 1


def _views(container):
    out = []
    for c in getattr(container, "contents", None) or []:
        out += [c] + _views(c)
    return out
