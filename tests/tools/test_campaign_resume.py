"""A campaign killed with SIGKILL mid-run resumes: nothing stored is lost, nothing is run twice.

A real ``yoyo campaign run`` process (2 pool workers) is killed with SIGKILL once a few rows
are committed; its workers must exit on their own; the database must be intact; running the
same command again must run exactly the scenarios that have no row, and leave the stored rows
as they were.
"""

from __future__ import annotations

import json
import os
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

from procs import session_pids

from yoyo.tools.cli.main import main

# ten 6 s scenarios (about 0.7 s of wall time each, without the drop self-calibration): long
# enough to kill the run in the middle
SPEC = """\
name: resume
duration: 6
seed: 5
seeds: 10
base: {observer.calibration: none}
"""

#: Bound on every wait in this test [s] (start-up ~3 s, the whole campaign ~10 s on 2 cores).
TIMEOUT = 120


def _stored(db: Path) -> dict:
    conn = sqlite3.connect(f"file:{db}?mode=ro", uri=True, timeout=10)
    try:
        cur = conn.execute("SELECT * FROM results")
        names = [d[0] for d in cur.description]
        return {r[0]: dict(zip(names, r)) for r in cur.fetchall()}
    except sqlite3.OperationalError:             # not created yet
        return {}
    finally:
        conn.close()


def test_sigkill_mid_run_then_resume(tmp_path):
    spec = tmp_path / "resume.yaml"
    spec.write_text(SPEC)
    out = tmp_path / "run"
    db = out / "campaign.sqlite"
    proc = subprocess.Popen([sys.executable, "-m", "yoyo.tools.cli.main", "campaign", "run", str(spec),
                             "--out", str(out), "--workers", "2", "--no-progress"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                            start_new_session=True)
    try:
        deadline = time.monotonic() + TIMEOUT
        while not (db.exists() and len(_stored(db)) >= 2):
            assert proc.poll() is None, f"the campaign ended before the kill: {proc.stderr.read()}"
            assert time.monotonic() < deadline, "no rows stored in time"
            time.sleep(0.05)
        os.kill(proc.pid, signal.SIGKILL)          # the driver only: its workers must follow
        proc.wait(timeout=TIMEOUT)
        assert proc.returncode == -signal.SIGKILL
        deadline = time.monotonic() + 30
        while session_pids(proc.pid) and time.monotonic() < deadline:
            time.sleep(0.1)
        assert not session_pids(proc.pid), "pool workers outlived their killed driver"
    finally:
        for pid in session_pids(proc.pid):        # cleanup of what this test started
            os.kill(pid, signal.SIGKILL)
        if proc.poll() is None:
            proc.kill()
            proc.wait()

    conn = sqlite3.connect(db)
    assert conn.execute("PRAGMA integrity_check").fetchone() == ("ok",)
    conn.close()
    before = _stored(db)
    assert 2 <= len(before) < 10, f"{len(before)} rows: the kill was not mid-run"
    assert all(r["status"] in ("ok", "lost", "plant-error") for r in before.values())

    js = tmp_path / "resume.json"
    assert main(["campaign", "run", str(spec), "--out", str(out), "--workers", "2",
                 "--no-progress", "--json", str(js)]) == 0
    res = json.loads(js.read_text())
    after = _stored(db)
    assert res["ran"] == 10 - len(before)           # only what was missing
    assert len(after) == 10 and res["counts"]["total"] == 10 and res["counts"]["pending"] == 0
    conn = sqlite3.connect(db)
    assert conn.execute("SELECT COUNT(*), COUNT(DISTINCT id) FROM results").fetchone() == (10, 10)
    conn.close()
    for sid, row in before.items():                 # stored rows untouched (finished_at too)
        assert after[sid] == row
