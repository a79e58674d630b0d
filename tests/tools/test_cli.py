"""The ``yoyo`` command: the JSON contract of DESIGN §5 and one-line errors with exit code 2."""

import json

import pytest

from yoyo.tools.cli.main import main


@pytest.mark.parametrize("argv, match", [
    (["simulate", "--set", "yoyo.r=-1"], "yoyo.r: -1 is out of range"),
    (["simulate", "--set", "plant.swing=loose"], "plant.swing: 'loose' is not allowed"),
    (["simulate", "--plant", "foo"], "invalid choice: 'foo'"),
    (["run", "--duration", "-1"], "--duration must be in"),
    (["run", "--duration", "abc"], "--duration must be a number"),
    (["simulate", "--config", "/nonexistent.yaml"], "cannot read"),
    (["simulate", "--json", "/nonexistent-dir/out.json"], "directory /nonexistent-dir does not exist"),
    (["simulate", "--render"], "--render: only `yoyo run`"),
    (["bogus"], "invalid choice: 'bogus'"),
])
def test_bad_input_is_one_line_exit_2(argv, match, capsys):
    assert main(argv + ["--no-rerun"] if argv[0] in ("simulate", "run") else argv) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("yoyo: error: ") and match in err
    assert "\n" not in err and "Traceback" not in err


def test_simulate_json_contract(tmp_path):
    out = tmp_path / "out.json"
    assert main(["simulate", "--plant", "analytic", "--duration", "2", "--set", "model.theta_s=held",
                 "--no-rerun", "--json", str(out)]) == 0
    res = json.loads(out.read_text())
    assert res["status"] == "ok" and len(res["bottoms"]) >= 2 and res["apexes"]
    assert {"t", "peak_tension", "theta_dot"} <= set(res["bottoms"][0])
    assert {"t", "climb"} <= set(res["apexes"][0])
    assert list(tmp_path.iterdir()) == [out]          # written whole, no temporary left behind


def test_run_json_contract(tmp_path):
    out = tmp_path / "run.json"
    code = main(["run", "--duration", "3", "--no-rerun", "--no-progress", "--json", str(out)])
    res = json.loads(out.read_text())
    assert code == (0 if res["status"] == "ok" else 1)
    assert res["status"] == "ok"
    b = res["bottoms"][0]
    assert {"t", "peak_tension", "theta_dot", "theta_dot_est", "V"} <= set(b)
    assert {"t", "climb"} <= set(res["apexes"][0])
