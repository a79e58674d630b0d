"""The soak run (not in the default suite; ``python -m pytest -m soak``, about a minute): the
default closed loop for 900 s simulated, 1000+ bounces, RSS growth within the stated bound
(``yoyo soak``; figures in docs/soak.md)."""

import json

import pytest

from yoyo.tools.cli.cmd_soak import DEFAULT_BOUND_MB
from yoyo.tools.cli.main import main


@pytest.mark.soak
def test_soak(tmp_path):
    out = tmp_path / "soak.json"
    code = main(["soak", "--json", str(out)])
    res = json.loads(out.read_text())
    assert res["status"] == "ok" and res["bounces"] >= 1000
    assert res["rss_growth_mb"] <= DEFAULT_BOUND_MB
    assert code == 0
