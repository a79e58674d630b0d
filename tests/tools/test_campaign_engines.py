"""Same scenarios, same numbers: 1 pool worker, 2 pool workers, local Ray, a real Ray cluster.

Every metric of every scenario must be bit-identical (``==`` on the stored floats) whatever the
engine and the worker count: each scenario runs from its own config and seed, in whichever
process gets it.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import pytest
from procs import session_pids

from yoyo.tools.campaign.engine import RunOptions, run_campaign
from yoyo.tools.campaign.metrics import METRIC_COLUMNS
from yoyo.tools.campaign.spec import base_config, load_spec
from yoyo.tools.campaign.store import Store
from yoyo.tools.cli.main import main

METRICS = [c for c, _, _ in METRIC_COLUMNS]

# four 4 s scenarios, two of them blind (5 N threshold: lost at 3 s by run.max_blind), two seeds;
# no self-calibration (the engines are under test; the drop would add ~3 s to each scenario)
SPEC = """\
name: engines
duration: 4
seed: 3
seeds: 2
base: {run.max_blind: 3.0, observer.calibration: none}
factors:
  model.params.J: {values: [5.4e-5, 6.6e-5]}
  detector.threshold: {values: [0.1, 5.0]}
"""


def _rows(directory) -> dict:
    with Store.open(directory) as store:
        return {r["id"]: {c: r[c] for c in METRICS} for r in store.rows()}


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("engines")
    spec = tmp / "engines.yaml"
    spec.write_text(SPEC)
    assert main(["campaign", "run", str(spec), "--out", str(tmp / "w1"), "--workers", "1",
                 "--no-progress"]) == 0
    rows = _rows(tmp / "w1")
    assert len(rows) == 8 and all(r["status"] is not None for r in rows.values())
    assert {r["status"] for r in rows.values()} == {"ok", "lost"}
    return {"tmp": tmp, "spec": spec, "rows": rows}


def test_two_workers_give_the_same_metrics(reference):
    out = reference["tmp"] / "w2"
    js = reference["tmp"] / "w2.json"
    assert main(["campaign", "run", str(reference["spec"]), "--out", str(out), "--workers", "2",
                 "--no-progress", "--json", str(js)]) == 0
    res = json.loads(js.read_text())
    assert res["workers"] == 2 and res["ran"] == 8
    assert _rows(out) == reference["rows"]
    with Store.open(out) as store:              # both workers took part
        assert len({r["worker"] for r in store.rows()}) == 2


def test_local_ray_gives_the_same_metrics(reference):
    pytest.importorskip("ray")
    spec = load_spec(reference["spec"])
    out = reference["tmp"] / "ray-local"
    res = run_campaign(spec, base_config(spec), out, RunOptions(workers=2, ray="local",
                                                                progress=False))
    assert res["engine"] == "ray" and res["ran"] == 8
    assert _rows(out) == reference["rows"]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_a_real_ray_cluster_gives_the_same_metrics(reference):
    pytest.importorskip("ray")
    ray_bin = shutil.which("ray", path=str(Path(sys.executable).parent))
    assert ray_bin, "the ray command line comes with the [ray] extra"
    port = _free_port()
    temp = tempfile.mkdtemp(prefix="yoyo-ray-", dir="/tmp")      # short: Ray's socket paths
    cmd = [ray_bin, "start", "--head", "--block", f"--port={port}", "--node-ip-address=127.0.0.1",
           "--num-cpus=2", "--include-dashboard=false", "--disable-usage-stats",
           "--object-store-memory=100000000", f"--temp-dir={temp}"]
    env = {**os.environ, "RAY_ADDRESS": ""}
    head = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            start_new_session=True, env=env)
    lines: list[str] = []
    threading.Thread(target=lambda: lines.extend(head.stdout), daemon=True).start()
    try:
        deadline = time.monotonic() + 90
        while not any("Ray runtime started" in x for x in lines):
            assert head.poll() is None, "ray start exited:\n" + "".join(lines[-30:])
            assert time.monotonic() < deadline, "ray start did not come up in 90 s"
            time.sleep(0.2)
        out = reference["tmp"] / "ray-cluster"
        js = reference["tmp"] / "ray-cluster.json"
        run = subprocess.run([sys.executable, "-m", "yoyo.tools.cli.main", "campaign", "run",
                              str(reference["spec"]), "--out", str(out), "--ray",
                              f"127.0.0.1:{port}", "--no-progress", "--json", str(js)],
                             capture_output=True, text=True, timeout=300, env=env)
        assert run.returncode == 0, run.stderr[-2000:]
        res = json.loads(js.read_text())
        assert res["engine"] == "ray" and res["ran"] == 8
        assert _rows(out) == reference["rows"]
    finally:
        if head.poll() is None:
            head.send_signal(signal.SIGTERM)        # `ray start --block` stops what it started
            try:
                head.wait(timeout=30)
            except subprocess.TimeoutExpired:
                pass
        deadline = time.monotonic() + 20
        while session_pids(head.pid) and time.monotonic() < deadline:
            time.sleep(0.2)
        left = session_pids(head.pid)
        for pid in left:                            # only processes of the session we started
            try:
                os.kill(pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
        if head.poll() is None:
            head.kill()
        head.wait(timeout=10)
        shutil.rmtree(temp, ignore_errors=True)
    assert not left, f"Ray processes left after ray start was stopped: {left}"
