"""CSV logs of a yo-yo run: motion capture and the robot's force sensor (issue 10).

Two formats, each a CSV file with one header row and one row per sample, SI units, times strictly
increasing:

========== ======================================= ==========================================
format      required columns                         optional columns
========== ======================================= ==========================================
mocap       ``t`` [s], ``y`` [m]: height of the      ``x`` [m]: horizontal position of the
            yo-yo centre relative to the fingertip,  centre relative to the fingertip;
            up positive, 0 when fully wound          ``y_t`` [m]: the hand height
force       ``t`` [s], ``force`` [N]: the string     ``y_t`` [m]: hand encoder;
            tension the hand's sensor reads          ``u`` [N]: the commanded hand force
========== ======================================= ==========================================

Columns may come in any order; other columns are ignored; blank lines and lines starting with
``#`` are skipped; CRLF line endings are accepted. The readers raise :class:`LogError` with a
one-line message naming the file, the line and the column, and what is allowed. The writers
produce exactly these formats (every value with the shortest repr that reads back bit for bit),
atomically: the file appears whole or not at all.
"""

from __future__ import annotations

import csv
import io
import math
import os
from pathlib import Path

import numpy as np

__all__ = ["LogError", "MOCAP_COLUMNS", "FORCE_COLUMNS", "MIN_SAMPLES", "read_mocap_log",
           "read_force_log", "write_mocap_log", "write_force_log"]

#: (required, optional) columns of the motion-capture format.
MOCAP_COLUMNS = (("t", "y"), ("x", "y_t"))
#: (required, optional) columns of the force-sensor format.
FORCE_COLUMNS = (("t", "force"), ("y_t", "u"))
#: Fewest samples a log may have (a fit of up to seven parameters needs many more than that).
MIN_SAMPLES = 20


class LogError(ValueError):
    """A log file that cannot be read as the format asked for (one-line message)."""


def _read(path: str | os.PathLike, columns: tuple[tuple[str, ...], tuple[str, ...]],
          what: str) -> dict[str, np.ndarray]:
    """The columns of ``columns`` (required, optional) present in the log at ``path``, checked;
    ``what`` names the log in the messages (the option it came from)."""
    required, optional = columns
    allowed = f"required {', '.join(required)}; optional {', '.join(optional)}"
    name = f"{what} {path}"
    rows = _rows(_text(path, name, allowed))
    if not rows:
        raise LogError(f"{name}: empty file; expected a header row with columns {allowed}")
    header_line, header = rows[0]
    _check_header(name, header_line, header, required, allowed)
    data = rows[1:]
    if not data:
        raise LogError(f"{name}: header only, no samples (need at least {MIN_SAMPLES} rows)")
    if len(data) < MIN_SAMPLES:
        raise LogError(f"{name}: only {len(data)} samples, need at least {MIN_SAMPLES}")
    out = _values(name, header, data, [c for c in required + optional if c in header])
    _check_times(name, out["t"], data)
    return out


def _text(path: str | os.PathLike, name: str, allowed: str) -> str:
    """The file's text (UTF-8, a BOM dropped); LogError if unreadable, binary or not UTF-8."""
    try:
        raw = Path(path).read_bytes()
    except OSError as exc:
        raise LogError(f"{name}: cannot read ({exc.strerror or exc})") from None
    if b"\x00" in raw:
        raise LogError(f"{name}: not a CSV text file (binary content); expected a header row "
                       f"with columns {allowed}")
    try:
        return raw.decode("utf-8-sig")
    except UnicodeDecodeError:
        raise LogError(f"{name}: not a CSV text file (not UTF-8); expected a header row with "
                       f"columns {allowed}") from None


def _rows(text: str) -> list[tuple[int, list[str]]]:
    """(line number, stripped fields) of every CSV row that is not blank or a ``#`` comment."""
    rows = []
    for lineno, row in enumerate(csv.reader(io.StringIO(text, newline="")), start=1):
        if not row or all(not f.strip() for f in row) or row[0].lstrip().startswith("#"):
            continue
        rows.append((lineno, [f.strip() for f in row]))
    return rows


def _check_header(name: str, header_line: int, header: list[str], required: tuple[str, ...],
                  allowed: str) -> None:
    """LogError for a duplicate column, or a required one missing (or no commas at all)."""
    if len(set(header)) != len(header):
        dup = sorted({h for h in header if header.count(h) > 1})
        raise LogError(f"{name}: line {header_line}: duplicate column {dup[0]!r} in the header")
    missing = [c for c in required if c not in header]
    if missing:
        if len(header) == 1:
            raise LogError(f"{name}: not a comma-separated file (one column {header[0][:40]!r}); "
                           f"expected a header row with columns {allowed}")
        raise LogError(f"{name}: missing column {missing[0]!r} (header has "
                       f"{', '.join(repr(h[:20]) for h in header[:8])}); columns: {allowed}")


def _values(name: str, header: list[str], data: list[tuple[int, list[str]]],
            wanted: list[str]) -> dict[str, np.ndarray]:
    """Column name -> float64 array of the ``wanted`` columns; LogError for a row of the wrong
    width or a field that is not a finite number."""
    index = {c: header.index(c) for c in wanted}
    out = {c: np.empty(len(data)) for c in wanted}
    for k, (lineno, row) in enumerate(data):
        if len(row) != len(header):
            raise LogError(f"{name}: line {lineno}: {len(row)} fields, the header has {len(header)}"
                           f" (not a well-formed CSV file)")
        for c in wanted:
            field = row[index[c]]
            try:
                v = float(field)
            except ValueError:
                raise LogError(f"{name}: line {lineno}, column {c!r}: {field[:30]!r} is not a "
                               f"number (SI units, e.g. 0.0123)") from None
            if not math.isfinite(v):
                raise LogError(f"{name}: line {lineno}, column {c!r}: {field!r} is not allowed "
                               f"(finite numbers only: no NaN or inf)")
            out[c][k] = v
    return out


def _check_times(name: str, t: np.ndarray, data: list[tuple[int, list[str]]]) -> None:
    """LogError at the first time [s] that does not increase strictly."""
    dt = np.diff(t)
    bad = np.flatnonzero(dt <= 0.0)
    if bad.size:
        k = int(bad[0]) + 1
        lineno = data[k][0]
        kind = "duplicate time" if dt[k - 1] == 0.0 else "time goes backwards:"
        raise LogError(f"{name}: line {lineno}: {kind} t = {float(t[k])!r} s after t = {float(t[k - 1])!r} s "
                       f"(times must increase strictly)")


def read_mocap_log(path: str | os.PathLike) -> dict[str, np.ndarray]:
    """Read a motion-capture CSV (columns ``t``, ``y``; optional ``x``, ``y_t``; SI units).

    Returns
    -------
    dict
        Column name -> float64 array (the columns present of ``t``, ``y``, ``x``, ``y_t``).

    Raises
    ------
    LogError
        One line naming what was wrong: unreadable, binary or not comma-separated, empty,
        header only, a missing column, a field that is not a finite number, times that do not
        increase strictly, fewer than :data:`MIN_SAMPLES` samples.
    """
    return _read(path, MOCAP_COLUMNS, "--mocap")


def read_force_log(path: str | os.PathLike) -> dict[str, np.ndarray]:
    """Read a force-sensor CSV (columns ``t``, ``force``; optional ``y_t``, ``u``; SI units).

    Returns and raises as :func:`read_mocap_log`.
    """
    return _read(path, FORCE_COLUMNS, "--force")


def _column(name: str, values, n: int | None) -> np.ndarray:
    a = np.asarray(values, dtype=float)
    if a.ndim != 1:
        raise ValueError(f"{name}: expected a 1-D sequence of samples, got shape {a.shape}")
    if n is not None and a.size != n:
        raise ValueError(f"{name}: {a.size} samples, t has {n}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name}: NaN or inf in the samples (finite numbers only)")
    return a


def _write(path, columns: dict) -> Path:
    from yoyo.files import write_atomic

    cols = {k: v for k, v in columns.items() if v is not None}
    t = _column("t", cols["t"], None)
    if t.size and np.any(np.diff(t) <= 0.0):
        raise ValueError("t: times must increase strictly")
    arrays = {k: (t if k == "t" else _column(k, v, t.size)) for k, v in cols.items()}
    names = list(arrays)
    lines = [",".join(names)]
    stacked = [a.tolist() for a in arrays.values()]
    lines.extend(",".join(repr(v) for v in row) for row in zip(*stacked))
    return write_atomic(path, "\n".join(lines) + "\n")


def write_mocap_log(path: str | os.PathLike, t, y, x=None, y_t=None) -> Path:
    """Write a motion-capture CSV that :func:`read_mocap_log` reads back bit for bit.

    Parameters
    ----------
    path : path-like
        The file (written atomically; its directory must exist).
    t : sequence of float
        Sample times [s], strictly increasing.
    y : sequence of float
        Height of the yo-yo centre relative to the fingertip [m], up positive, 0 fully wound.
    x : sequence of float, optional
        Horizontal position of the centre relative to the fingertip [m].
    y_t : sequence of float, optional
        Hand height [m].

    Raises
    ------
    ValueError
        Sequences of different lengths, NaN/inf, times not strictly increasing.
    """
    return _write(path, {"t": t, "y": y, "x": x, "y_t": y_t})


def write_force_log(path: str | os.PathLike, t, force, y_t=None, u=None) -> Path:
    """Write a force-sensor CSV that :func:`read_force_log` reads back bit for bit.

    Parameters
    ----------
    path : path-like
        The file (written atomically; its directory must exist).
    t : sequence of float
        Sample times [s], strictly increasing.
    force : sequence of float
        String tension read by the hand's sensor [N] (noise, bias, faults as the robot sees them).
    y_t : sequence of float, optional
        Hand encoder height [m].
    u : sequence of float, optional
        Commanded hand force [N].

    Raises
    ------
    ValueError
        As :func:`write_mocap_log`.
    """
    return _write(path, {"t": t, "force": force, "y_t": y_t, "u": u})
