"""Same config and seed, two separate processes: bit-identical JSON (``yoyo simulate`` on both
plants, a short ``yoyo run``). The recordings are off (``--no-rerun``): an .rrd carries a fresh
recording id and wall-clock times by design."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest


def _yoyo() -> list[str]:
    exe = Path(sys.executable).with_name("yoyo")
    return [str(exe)] if exe.exists() else [sys.executable, "-m", "yoyo.tools.cli.main"]


@pytest.mark.parametrize("argv", [
    ["simulate", "--plant", "analytic", "--duration", "2", "--set", "model.theta_s=held"],
    ["simulate", "--plant", "analytic", "--duration", "1"],                  # theta_s free: Radau
    ["simulate", "--plant", "mujoco", "--duration", "2"],
    ["run", "--duration", "4", "--no-progress", "--set", "run.seed=7"],      # noise from the seed
], ids=["simulate-analytic-held", "simulate-analytic-free", "simulate-mujoco", "run"])
def test_two_processes_give_identical_json(argv, tmp_path):
    outs = [tmp_path / f"{k}.json" for k in (1, 2)]
    procs = [subprocess.Popen([*_yoyo(), *argv, "--no-rerun", "--json", str(o)],
                              stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
             for o in outs]                                   # side by side: 2 cores
    for p in procs:
        _, err = p.communicate(timeout=600)
        assert p.returncode == 0, err
    a, b = (o.read_bytes() for o in outs)
    assert len(a) > 200 and a == b
