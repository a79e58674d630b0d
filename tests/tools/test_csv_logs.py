"""CSV logs of `yoyo identify` (issue 10): round trip of the writers, one-line errors of the readers."""

from __future__ import annotations

import numpy as np
import pytest

from yoyo.tools.cli.main import main
from yoyo.tools.logs.csv_logs import (
    MIN_SAMPLES,
    LogError,
    read_force_log,
    read_mocap_log,
    write_force_log,
    write_mocap_log,
)

N = 40


def _rows(header="t,force", n=N, fmt=lambda k: f"{k * 1e-3},{0.5 + 1e-3 * k}"):
    return header + "\n" + "\n".join(fmt(k) for k in range(n)) + "\n"


def test_round_trip_bit_for_bit(tmp_path):
    rng = np.random.default_rng(3)
    t = np.cumsum(rng.uniform(1e-4, 2e-3, 500))
    f, yt, u = rng.normal(0.5, 0.1, 500), rng.normal(0, 1e-3, 500), rng.normal(0, 1, 500)
    write_force_log(tmp_path / "f.csv", t, f, y_t=yt, u=u)
    d = read_force_log(tmp_path / "f.csv")
    assert set(d) == {"t", "force", "y_t", "u"}
    for k, v in (("t", t), ("force", f), ("y_t", yt), ("u", u)):
        assert np.array_equal(d[k], v)
    y, x = rng.normal(-0.05, 0.02, 500), rng.normal(0.01, 1e-3, 500)
    write_mocap_log(tmp_path / "m.csv", t, y, x=x)
    d = read_mocap_log(tmp_path / "m.csv")
    assert set(d) == {"t", "y", "x"} and np.array_equal(d["y"], y) and np.array_equal(d["x"], x)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["f.csv", "m.csv"]   # no temporaries


def test_writer_rejects_bad_columns(tmp_path):
    with pytest.raises(ValueError, match="force: 3 samples, t has 4"):
        write_force_log(tmp_path / "f.csv", [0, 1, 2, 3], [1, 2, 3])
    with pytest.raises(ValueError, match="increase strictly"):
        write_mocap_log(tmp_path / "m.csv", [0, 1, 1], [0, 0, 0])
    with pytest.raises(ValueError, match="NaN or inf"):
        write_mocap_log(tmp_path / "m.csv", [0, 1, 2], [0, np.nan, 0])
    assert list(tmp_path.iterdir()) == []


def test_crlf_comments_any_column_order_and_extra_columns(tmp_path):
    text = "# recorded by hand\r\nforce,extra,t\r\n" + "".join(
        f"{0.5 + k * 1e-3},x,{k * 1e-3}\r\n" for k in range(N)) + "\r\n"
    (tmp_path / "f.csv").write_bytes(text.encode())
    d = read_force_log(tmp_path / "f.csv")
    assert set(d) == {"t", "force"} and d["t"].size == N and d["force"][1] == 0.501


BAD = [
    ("empty", b"", "empty file; expected a header row"),
    ("header only", b"t,force\n", "header only, no samples"),
    ("missing column", _rows("t,tension").encode(), "missing column 'force'"),
    ("too few samples", _rows(n=MIN_SAMPLES - 1).encode(), f"only {MIN_SAMPLES - 1} samples, need at least"),
    ("duplicate time", _rows(fmt=lambda k: f"{min(k, 5) * 1e-3 if k < 7 else k * 1e-3},0.5").encode(),
     "line 8: duplicate time t = 0.005 s"),
    ("time backwards", _rows(fmt=lambda k: f"{(k if k != 9 else 3) * 1e-3},0.5").encode(),
     "line 11: time goes backwards: t = 0.003 s"),
    ("nan", _rows(fmt=lambda k: f"{k * 1e-3},{'nan' if k == 4 else 0.5}").encode(),
     "line 6, column 'force': 'nan' is not allowed (finite numbers only"),
    ("inf", _rows(fmt=lambda k: f"{k * 1e-3},{'inf' if k == 4 else 0.5}").encode(), "'inf' is not allowed"),
    ("text", _rows(fmt=lambda k: f"{k * 1e-3},{'abc' if k == 2 else 0.5}").encode(),
     "line 4, column 'force': 'abc' is not a number"),
    ("ragged", _rows(fmt=lambda k: f"{k * 1e-3},0.5" + (",1" if k == 3 else "")).encode(),
     "line 5: 3 fields, the header has 2"),
    ("binary", b"\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR", "not a CSV text file (binary content)"),
    ("not utf-8", b"t,force\n\xff\xfe\n", "not a CSV text file (not UTF-8)"),
    ("tab separated", _rows("t\tforce", fmt=lambda k: f"{k}\t0.5").encode(), "not a comma-separated file"),
    ("duplicate column", _rows("t,force,t").encode(), "duplicate column 't'"),
]


@pytest.mark.parametrize("content, match", [(c, m) for _, c, m in BAD], ids=[b[0] for b in BAD])
def test_reader_errors(tmp_path, content, match):
    p = tmp_path / "bad.csv"
    p.write_bytes(content)
    with pytest.raises(LogError, match=None) as exc:
        read_force_log(p)
    msg = str(exc.value)
    assert match in msg and "\n" not in msg and msg.startswith(f"--force {p}")


def test_missing_file():
    with pytest.raises(LogError, match="cannot read"):
        read_mocap_log("/nonexistent/mocap.csv")


@pytest.mark.parametrize("content, match", [(c, m) for _, c, m in BAD[:6]], ids=[b[0] for b in BAD[:6]])
def test_cli_bad_log_is_one_line_exit_2(tmp_path, capsys, content, match):
    p = tmp_path / "bad.csv"
    p.write_bytes(content)
    out = tmp_path / "res"
    assert main(["identify", "--force", str(p), "--out", str(out), "--json", str(tmp_path / "r.json")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("yoyo: error: --force") and match in err and "\n" not in err
    assert sorted(x.name for x in tmp_path.iterdir()) == ["bad.csv"]     # nothing written


def test_mocap_missing_y_column(tmp_path):
    p = tmp_path / "m.csv"
    p.write_text(_rows("t,height"))
    with pytest.raises(LogError, match="missing column 'y'.*required t, y; optional x, y_t"):
        read_mocap_log(p)
