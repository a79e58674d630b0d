"""The campaign database: one SQLite file, ``DIR/campaign.sqlite``.

Why SQLite (the standard library's ``sqlite3``) rather than DuckDB: the campaign's writes are
small row-at-a-time commits (one per finished scenario), which is what SQLite's transactional
B-tree is built for, and each commit is atomic and durable against a killed process (write-ahead
log); readers (``status`` while a run goes on) never block the writer in WAL mode. DuckDB is a
columnar engine for analytical scans, allows one writing process per file, and would be a 30 MB
dependency for a table of at most some ten thousand rows. Only the coordinating process writes
(pool and Ray workers return their rows to it), so there are no concurrent writers to arbitrate;
an advisory lock on ``DIR/campaign.lock`` keeps a second ``campaign run`` off the same directory.

Tables: ``meta`` (key, JSON value), ``scenarios`` (the plan: id, indices, seed, the factor
overrides as JSON and one column per factor named by its dotted key), ``results`` (one row per
finished scenario, :data:`~yoyo.tools.campaign.metrics.METRIC_COLUMNS` + ``wall_time``), and the
view ``campaign`` joining them: the exported table.
"""

from __future__ import annotations

import contextlib
import datetime as _dt
import fcntl
import json
import os
import sqlite3
from pathlib import Path

from yoyo.tools.campaign.metrics import METRIC_COLUMNS

__all__ = ["DB_NAME", "Store", "ROW_COLUMNS", "quote", "grid_subset", "row_counts", "SelectionError"]

DB_NAME = "campaign.sqlite"
LOCK_NAME = "campaign.lock"

#: Columns of a result row besides the metrics.
EXTRA_COLUMNS = (("wall_time", "REAL", "wall time of the scenario in its worker [s]"),
                 ("worker", "TEXT", "host:pid of the worker that ran it"),
                 ("finished_at", "TEXT", "UTC time the row was stored (ISO 8601)"))
#: Every column a result carries, in order.
ROW_COLUMNS = tuple(c for c, _, _ in (*METRIC_COLUMNS, *EXTRA_COLUMNS))


def cell(value):
    """A factor value as an SQLite column value: numbers and strings as they are, booleans as
    ``true``/``false``, lists as JSON (the exact value is in the ``overrides`` JSON)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (list, tuple, dict)):
        return json.dumps(value)
    return value


def quote(name: str) -> str:
    """An SQL identifier (a dotted factor key is a valid column name once quoted)."""
    return '"' + name.replace('"', '""') + '"'


class Store:
    """A campaign directory's database (see the module docstring).

    Parameters
    ----------
    directory : path
        The campaign directory; :meth:`create` makes it, :meth:`open` requires it.
    """

    def __init__(self, directory: str | os.PathLike, conn: sqlite3.Connection):
        self.directory = Path(directory)
        self.conn = conn
        self._lock_fd: int | None = None

    @property
    def path(self) -> Path:
        return self.directory / DB_NAME

    # -- opening ------------------------------------------------------------------------------

    @staticmethod
    def _connect(path: Path) -> sqlite3.Connection:
        conn = sqlite3.connect(path, timeout=30.0, isolation_level=None)  # explicit transactions
        conn.execute("PRAGMA journal_mode=WAL")
        conn.execute("PRAGMA synchronous=FULL")      # a committed row survives a crash
        conn.execute("PRAGMA foreign_keys=ON")
        return conn

    @classmethod
    def exists(cls, directory) -> bool:
        return (Path(directory) / DB_NAME).is_file()

    @classmethod
    def open(cls, directory) -> Store:
        """An existing campaign database (raises FileNotFoundError if there is none)."""
        path = Path(directory) / DB_NAME
        if not path.is_file():
            raise FileNotFoundError(str(path))
        return cls(directory, cls._connect(path))

    @classmethod
    def create(cls, directory, meta: dict, factor_keys: list[str]) -> Store:
        """A new database with the campaign's ``meta`` and one column per factor."""
        directory = Path(directory)
        directory.mkdir(parents=True, exist_ok=True)
        store = cls(directory, cls._connect(directory / DB_NAME))
        factor_cols = "".join(f", {quote(k)}" for k in factor_keys)
        metric_cols = ", ".join(f"{quote(c)} {t}" for c, t, _ in (*METRIC_COLUMNS, *EXTRA_COLUMNS))
        with store.transaction() as c:
            c.execute("CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT NOT NULL)")
            c.execute("CREATE TABLE IF NOT EXISTS scenarios (id TEXT PRIMARY KEY, idx INTEGER "
                      "NOT NULL UNIQUE, draw INTEGER NOT NULL, grid INTEGER NOT NULL, rep INTEGER "
                      "NOT NULL, seed INTEGER NOT NULL, duration REAL NOT NULL, plant TEXT NOT "
                      f"NULL, overrides TEXT NOT NULL{factor_cols})")
            c.execute(f"CREATE TABLE IF NOT EXISTS results (id TEXT PRIMARY KEY REFERENCES "
                      f"scenarios(id), {metric_cols})")
            sel = ", ".join(["s.id AS id", *(f"s.{quote(k)} AS {quote(k)}" for k in factor_keys),
                             "s.seed AS seed", *(f"r.{quote(c)} AS {quote(c)}" for c in ROW_COLUMNS)])
            c.execute(f"CREATE VIEW IF NOT EXISTS campaign AS SELECT {sel} FROM scenarios s "
                      f"LEFT JOIN results r ON r.id = s.id ORDER BY s.idx")
            c.executemany("INSERT OR REPLACE INTO meta VALUES (?, ?)",
                          [(k, json.dumps(v, sort_keys=True)) for k, v in meta.items()])
        return store

    def close(self) -> None:
        self.unlock()
        self.conn.close()

    def __enter__(self) -> Store:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    @contextlib.contextmanager
    def transaction(self):
        """BEGIN IMMEDIATE ... COMMIT (ROLLBACK on an exception)."""
        self.conn.execute("BEGIN IMMEDIATE")
        try:
            yield self.conn
        except BaseException:
            self.conn.execute("ROLLBACK")
            raise
        self.conn.execute("COMMIT")

    # -- the run lock -------------------------------------------------------------------------

    def lock(self) -> None:
        """Take the directory's run lock, or raise BlockingIOError if another run holds it
        (the lock dies with its process, SIGKILL included)."""
        fd = os.open(self.directory / LOCK_NAME, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            raise
        os.ftruncate(fd, 0)
        os.write(fd, f"{os.getpid()}\n".encode())
        self._lock_fd = fd

    def unlock(self) -> None:
        if self._lock_fd is not None:
            fcntl.flock(self._lock_fd, fcntl.LOCK_UN)
            os.close(self._lock_fd)
            self._lock_fd = None

    # -- content ------------------------------------------------------------------------------

    def meta(self) -> dict:
        return {k: json.loads(v) for k, v in self.conn.execute("SELECT key, value FROM meta")}

    def factor_keys(self) -> list[str]:
        return list(self.meta()["factor_keys"])

    def add_scenarios(self, scenarios) -> int:
        """Insert the plan (scenarios already there are kept as they are); returns how many
        were new."""
        keys = self.factor_keys()
        cols = ["id", "idx", "draw", "grid", "rep", "seed", "duration", "plant", "overrides", *keys]
        sql = (f"INSERT OR IGNORE INTO scenarios ({', '.join(map(quote, cols))}) "
               f"VALUES ({', '.join('?' * len(cols))})")
        rows = [(s.id, s.index, s.draw, s.grid, s.rep, s.seed, s.duration, s.plant,
                 json.dumps(s.overrides, sort_keys=True), *(cell(s.overrides.get(k)) for k in keys))
                for s in scenarios]
        before = self.conn.total_changes
        with self.transaction() as c:
            c.executemany(sql, rows)
        return self.conn.total_changes - before

    def scenario(self, scenario_id: str) -> dict | None:
        """The plan row of one scenario (overrides decoded), or None."""
        cur = self.conn.execute("SELECT id, idx, draw, grid, rep, seed, duration, plant, overrides "
                                "FROM scenarios WHERE id = ?", (scenario_id,))
        row = cur.fetchone()
        if row is None:
            return None
        names = [d[0] for d in cur.description]
        out = dict(zip(names, row))
        out["overrides"] = json.loads(out["overrides"])
        return out

    def pending_ids(self, retry_failed: bool = False) -> list[str]:
        """Ids of the scenarios with no stored result (or a failed one, with ``retry_failed``),
        in plan order."""
        cond = "r.id IS NULL" + (" OR r.status = 'failed'" if retry_failed else "")
        return [r[0] for r in self.conn.execute(
            f"SELECT s.id FROM scenarios s LEFT JOIN results r ON r.id = s.id WHERE {cond} "
            f"ORDER BY s.idx")]

    def put(self, row: dict) -> None:
        """Store one finished scenario, in its own transaction (replaces a failed row)."""
        cols = ["id", *ROW_COLUMNS]
        values = [row.get(c) for c in cols]
        values[cols.index("finished_at")] = _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds")
        with self.transaction() as c:
            c.execute(f"INSERT OR REPLACE INTO results ({', '.join(map(quote, cols))}) "
                      f"VALUES ({', '.join('?' * len(cols))})", values)

    def result(self, scenario_id: str) -> dict | None:
        """The stored row of one scenario (the ``campaign`` view), or None."""
        rows = self.rows("WHERE id = ?", (scenario_id,))
        return rows[0] if rows else None

    def rows(self, where: str = "", params: tuple = ()) -> list[dict]:
        """Rows of the ``campaign`` view as dicts (``status`` None: not run yet)."""
        cur = self.conn.execute(f"SELECT * FROM campaign {where}", params)
        names = [d[0] for d in cur.description]
        return [dict(zip(names, r)) for r in cur.fetchall()]

    def counts(self) -> dict:
        """``total``, ``done`` (a stored result other than failed), ``failed``, ``pending``,
        and ``by_status`` (count per closed-loop status)."""
        total = self.conn.execute("SELECT COUNT(*) FROM scenarios").fetchone()[0]
        by = dict(self.conn.execute("SELECT status, COUNT(*) FROM results GROUP BY status "
                                    "ORDER BY status").fetchall())
        return _counts(total, by)


class SelectionError(ValueError):
    """A ``--only`` that names no grid factor of the campaign, or a value it does not have."""


def grid_subset(meta: dict, rows: list[dict], overrides: dict, only: dict[str, str]) -> list[dict]:
    """The rows whose scenario has ``only``'s value of each of its grid factors (``values`` in
    the spec), e.g. {"observer.calibration": "none"}: one half of a campaign with a grid factor.

    Raises
    ------
    SelectionError
        One line naming the key or value that is not a grid factor's, and what is allowed.
    """
    grids = {f["key"]: f["args"] for f in meta["factors"] if f["kind"] == "values"}
    keep = rows
    for key, text in only.items():
        if key not in grids:
            allowed = ", ".join(grids) or "none in this campaign"
            raise SelectionError(f"--only {key}: not a grid factor of this campaign (its grid factors: "
                                 f"{allowed})")
        labels = [v if isinstance(v, str) else json.dumps(v) for v in grids[key]]
        if text not in labels:
            raise SelectionError(f"--only {key}={text}: not one of its values ({', '.join(labels)})")
        value = grids[key][labels.index(text)]
        keep = [r for r in keep if overrides[r["id"]][key] == value]
    return keep


def row_counts(rows: list[dict]) -> dict:
    """:meth:`Store.counts` over a list of rows (a :func:`grid_subset`)."""
    by: dict[str, int] = {}
    for r in rows:
        if r["status"] is not None:
            by[r["status"]] = by.get(r["status"], 0) + 1
    return _counts(len(rows), dict(sorted(by.items())))


def _counts(total: int, by_status: dict[str, int]) -> dict:
    """The counts of :meth:`Store.counts` from the scenarios' number and the results by status."""
    failed = by_status.get("failed", 0)
    done = sum(by_status.values()) - failed
    return {"total": total, "done": done, "failed": failed, "pending": total - done - failed,
            "by_status": by_status}
