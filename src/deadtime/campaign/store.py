"""The campaign store: SQLite in WAL mode, one transaction per finished run.

Tables: ``planned`` (every run of the spec, written once when a campaign starts)
and ``results`` (one row per finished or failed run, keyed by run id, inserted
with INSERT OR IGNORE so that two campaign processes on one store never write
the same run twice). A killed campaign loses only the runs in flight.
"""

from __future__ import annotations

import json
import sqlite3
import time
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from deadtime.campaign.spec import CampaignRun

APPLICATION_ID = 0x64656164  # "dead"
SCHEMA_VERSION = 1

_SCHEMA = """
CREATE TABLE IF NOT EXISTS planned (
    run_id TEXT PRIMARY KEY, idx INTEGER NOT NULL, grp TEXT NOT NULL, spec TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS results (
    run_id TEXT PRIMARY KEY, status TEXT NOT NULL, fun REAL, gains TEXT, history TEXT,
    error TEXT, seconds REAL, finished_at REAL NOT NULL, record TEXT);
"""


class StoreError(ValueError):
    """The file is not a usable deadtime store (corrupt, foreign, or unreadable)."""


def _check_existing(path: Path) -> None:
    """Validate an existing file read-only, so that nothing is modified if it is bad."""
    try:
        conn = sqlite3.connect(f"file:{path}?mode=ro", uri=True)
        try:
            app = conn.execute("PRAGMA application_id").fetchone()[0]
            tables = {r[0] for r in conn.execute(
                "SELECT name FROM sqlite_master WHERE type = 'table'")}
        finally:
            conn.close()
    except sqlite3.DatabaseError as exc:
        raise StoreError(f"{path}: not a deadtime store ({exc})") from None
    if app != APPLICATION_ID and (tables or app != 0):
        raise StoreError(f"{path}: an SQLite file of another application (application_id "
                         f"{app:#x}, tables {sorted(tables)}); refusing to touch it")


class Store:
    """A campaign's result store; use as a context manager."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        if self.path.exists():
            if self.path.is_dir():
                raise StoreError(f"{self.path}: is a folder, not a store file")
            if self.path.stat().st_size:
                _check_existing(self.path)
        try:
            self.conn = sqlite3.connect(self.path, timeout=30.0, isolation_level=None)
            self.conn.execute("PRAGMA journal_mode=WAL")
            self.conn.execute("PRAGMA synchronous=NORMAL")
            self.conn.execute(f"PRAGMA application_id = {APPLICATION_ID}")
            self.conn.execute(f"PRAGMA user_version = {SCHEMA_VERSION}")
            self.conn.executescript(_SCHEMA)
        except sqlite3.DatabaseError as exc:
            raise StoreError(f"{self.path}: cannot open the store ({exc})") from None

    def __enter__(self) -> Store:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        self.conn.close()

    # ------------------------------------------------------------------ writing
    def plan(self, runs: Iterable[CampaignRun]) -> None:
        rows = [(r.run_id, r.index, r.group, r.canonical) for r in runs]
        with self.conn:
            self.conn.execute("BEGIN IMMEDIATE")
            self.conn.executemany("INSERT OR IGNORE INTO planned VALUES (?, ?, ?, ?)", rows)

    def record(self, run_id: str, outcome: dict[str, Any]) -> bool:
        """Store a finished (or failed) run in one transaction; False if already stored."""
        ok = outcome.get("status", "done") == "done"
        row = (run_id, "done" if ok else "failed", outcome.get("fun"),
               json.dumps(outcome.get("gains")) if ok else None,
               json.dumps(outcome.get("history_best")) if ok else None,
               outcome.get("error"), outcome.get("seconds"), time.time(),
               json.dumps(outcome) if ok else None)
        with self.conn:
            self.conn.execute("BEGIN IMMEDIATE")
            cur = self.conn.execute(
                "INSERT OR IGNORE INTO results VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?)", row)
            return cur.rowcount == 1

    # ------------------------------------------------------------------ reading
    def finished_ids(self) -> set[str]:
        return {r[0] for r in self.conn.execute("SELECT run_id FROM results")}

    def status(self) -> list[dict[str, Any]]:
        """done / failed / pending per group, in plan order."""
        rows = self.conn.execute("""
            SELECT p.grp, MIN(p.idx),
                   SUM(r.status = 'done'), SUM(r.status = 'failed'), COUNT(*) - COUNT(r.run_id)
            FROM planned p LEFT JOIN results r ON r.run_id = p.run_id
            GROUP BY p.grp ORDER BY MIN(p.idx)""").fetchall()
        return [{"group": g, "done": int(d or 0), "failed": int(f or 0), "pending": int(n)}
                for g, _, d, f, n in rows]

    def rows(self) -> list[dict[str, Any]]:
        out = []
        for run_id, idx, grp, spec, status, fun, gains, error, seconds in self.conn.execute("""
                SELECT p.run_id, p.idx, p.grp, p.spec, r.status, r.fun, r.gains, r.error,
                       r.seconds
                FROM planned p LEFT JOIN results r ON r.run_id = p.run_id ORDER BY p.idx"""):
            out.append({"run_id": run_id, "index": idx, "group": grp,
                        "status": status or "pending", "fun": fun,
                        "gains": json.loads(gains) if gains else None, "error": error,
                        "seconds": seconds, "spec": json.loads(spec)})
        return out

    def count(self) -> int:
        return int(self.conn.execute("SELECT COUNT(*) FROM results").fetchone()[0])
