"""The fixed overlay of a run's calibration (issue 20's same-results check) round-trips exactly."""

import pytest

from yoyo.config import load_config
from yoyo.tools.bench.same_results import compare, main, overlay


def _run_json():
    params = {"m": 0.05200282755440175, "r": 0.009802004900983742, "l_w": 0.0009576154860826126,
              "J": 5.886389114469194e-05, "e": 0.0010987331094725443}
    return {"calibration": {"status": "accepted", "variant": "past", "alpha0": 112.40218296442089,
                            "force_offset": -0.1234567890123,
                            "params": {k: {"value": v, "std": 1e-6} for k, v in params.items()}},
            "bottoms": [{"t": 0.5}], "apexes": [], "summary": {"bounces": 1}}, params


def test_overlay_gives_the_calibrated_belief_bit_for_bit(tmp_path):
    run, params = _run_json()
    path = tmp_path / "fixed.yaml"
    path.write_text(overlay(run))
    cfg = load_config(path)
    assert cfg.observer.calibration == "none" and cfg.model.variant == "past"
    assert all(getattr(cfg.model_params, k) == v for k, v in params.items())
    assert cfg.control.alpha0 == run["calibration"]["alpha0"]
    assert cfg.observer.force_offset == run["calibration"]["force_offset"]


def test_compare_and_its_exit_code(tmp_path):
    run, _ = _run_json()
    other = dict(run, bottoms=[{"t": 0.5000000000000001}])
    assert compare(run, run) == {"bottoms": True, "apexes": True, "summary": True}
    assert compare(run, other)["bottoms"] is False
    a, b = tmp_path / "a.json", tmp_path / "b.json"
    import json
    a.write_text(json.dumps(run))
    b.write_text(json.dumps(other))
    assert main(["compare", str(a), str(a)]) == 0
    assert main(["compare", str(a), str(b)]) == 1


def test_a_run_without_accepted_calibration_is_refused(tmp_path):
    with pytest.raises(ValueError, match="no accepted calibration"):
        overlay({"calibration": {"status": "refused"}})
    assert main(["overlay", str(tmp_path / "missing.json"), str(tmp_path / "o.yaml")]) == 2
    assert not (tmp_path / "o.yaml").exists()
