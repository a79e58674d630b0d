"""Config loading and every validation path: one-line errors naming the dotted key."""

import math

import pytest

from yoyo.config import ConfigError, default_config_path, load_config


def test_table2_defaults_and_derived_geometry():
    cfg = load_config()
    p = cfg.yoyo
    assert (p.m, p.m_t, p.r, p.l, p.l_w, p.J, p.e, p.c) == (0.052, 52e-6, 0.010, 0.09364, 0.001, 6e-5,
                                                          0.00065, 0.1)
    # DESIGN §2: r_s = sqrt(r^2 + l l_w / pi) = 11.393 mm, theta_b = 2 pi (r_s - r) / l_w = 8.754 rad
    assert p.r_s == pytest.approx(math.sqrt(0.010 ** 2 + 0.09364 * 0.001 / math.pi))
    assert p.r_s == pytest.approx(11.393e-3, abs=5e-7)
    assert p.theta_b == pytest.approx(2 * math.pi * (p.r_s - p.r) / p.l_w, rel=1e-12)
    assert p.theta_b == pytest.approx(8.754, abs=5e-4)
    assert default_config_path().is_file()


def test_theta_b_limit_without_thickness():
    cfg = load_config(overrides=["yoyo.l_w=0"])
    assert cfg.yoyo.theta_b == pytest.approx(cfg.yoyo.l / cfg.yoyo.r, rel=1e-12)


def test_model_params_mismatch():
    cfg = load_config(overrides=["model.params.J=6.6e-5"])
    assert cfg.yoyo.J == 6e-5 and cfg.model_params.J == 6.6e-5
    assert cfg.model_params.m == cfg.yoyo.m


@pytest.mark.parametrize("override, match", [
    ("yoyo.r=-1", r"^yoyo\.r: -1 is out of range, allowed \(0, inf\]$"),
    ("yoyo.m=0", r"^yoyo\.m: 0 is out of range"),
    ("yoyo.J=abc", r"^yoyo\.J: expected a number, got 'abc'$"),
    ("yoyo.l_w=-0.001", r"^yoyo\.l_w: .* out of range, allowed \[0, inf\]"),
    ("yoyo.l_w=0.05", r"^yoyo\.l_w: 0\.05 m must be smaller than the axle diameter"),
    ("yoyo.e=.nan", r"^yoyo\.e: expected a finite number"),
    ("yoyo.bogus=1", r"^yoyo\.bogus: unknown key, allowed m, m_t, r"),
    ("bogus.x=1", r"^bogus\.x: unknown section 'bogus'"),
    ("yoyo=1", r"^yoyo: name a key inside the section"),
    ("model.variant=thin", r"^model\.variant: 'thin' is not allowed, choose one of thick, past$"),
    ("model.theta_s=loose",
     r"^model\.theta_s: 'loose' is not allowed, choose one of free, held, transition$"),
    ("model.coupling=x", r"^model\.coupling: .* choose one of exact, paper$"),
    ("model.left_length=x", r"^model\.left_length: .* choose one of mirror, paper$"),
    ("model.params.Q=1", r"^model\.params\.Q: unknown key"),
    ("model.params.J=-1", r"^model\.params\.J: -1 is out of range"),
    ("model.params.l_w=0.03", r"^model\.params\.l_w: .* must be smaller than the axle diameter"),
    ("model.dt=1", r"^model\.dt: 1 is out of range"),
    ("hand.mode=flying", r"^hand\.mode: 'flying' is not allowed"),
    ("hand.feedforward=3", r"^hand\.feedforward: expected true or false"),
    ("observer.partitions=0", r"^observer\.partitions: 0 is out of range"),
    ("observer.partitions=2.5", r"^observer\.partitions: expected an integer"),
    ("observer.poles=[]", r"^observer\.poles: expected 2\.\.2 numbers, got 0$"),
    ("control.E_d=-1", r"^control\.E_d: -1 is out of range"),
    ("run.seed=-3", r"^run\.seed: -3 is out of range"),
    ("noequals", r"expected dotted\.key=value"),
])
def test_bad_override(override, match):
    with pytest.raises(ConfigError, match=match) as info:
        load_config(overrides=[override])
    assert "\n" not in str(info.value)


def test_null_E_d_allowed():
    assert load_config(overrides=["control.E_d=null"]).control.E_d is None


def test_bad_files(tmp_path):
    with pytest.raises(ConfigError, match=r"cannot read"):
        load_config(tmp_path / "missing.yaml")
    bad = tmp_path / "bad.yaml"
    bad.write_text("yoyo: [1, 2\n")
    with pytest.raises(ConfigError, match=r"not valid YAML at line"):
        load_config(bad)
    top = tmp_path / "top.yaml"
    top.write_text("- 1\n- 2\n")
    with pytest.raises(ConfigError, match=r"expected a mapping of sections"):
        load_config(top)
    sec = tmp_path / "sec.yaml"
    sec.write_text("yoyo: 3\n")
    with pytest.raises(ConfigError, match=r"^yoyo: expected a mapping of keys"):
        load_config(sec)
    unk = tmp_path / "unk.yaml"
    unk.write_text("yoyo:\n  mass: 1\n")
    with pytest.raises(ConfigError, match=r"^yoyo\.mass: unknown key"):
        load_config(unk)


def test_file_then_overrides(tmp_path):
    f = tmp_path / "c.yaml"
    f.write_text("yoyo:\n  m_t: 0.052\nmodel:\n  variant: past\n")
    cfg = load_config(f, ["model.variant=thick"])
    assert cfg.yoyo.m_t == 0.052 and cfg.model.variant == "thick"
    assert cfg.yoyo.m == 0.052          # untouched keys keep their defaults


def test_frozen():
    cfg = load_config()
    with pytest.raises(AttributeError):
        cfg.yoyo.m = 1.0


def test_every_shipped_config_loads_and_the_uncalibrated_one_is_the_papers_set_up():
    """The YAML files the README names (`--config yoyo/configs/NAME.yaml`) are valid configs; the
    uncalibrated robot believes model.params and keeps the integral gain tuned for that."""
    folder = default_config_path().parent
    names = sorted(p.name for p in folder.glob("*.yaml"))
    assert {"table2.yaml", "paper.yaml", "uncalibrated.yaml"} <= set(names)
    for name in names:
        load_config(folder / name)
    un = load_config(folder / "uncalibrated.yaml")
    assert un.observer.calibration == "none" and un.control.ki == 60.0
    assert load_config().observer.calibration == "drop"
