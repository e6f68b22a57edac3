"""The result store: SQLite in WAL mode, one transaction per finished run.

Tables:

* ``runs``: the canonical content of every run any spec has planned, by run id;
* ``results``: one row per finished (or failed) run, keyed by run id and
  inserted with INSERT OR IGNORE, so two processes on one store never write a
  run twice; the row holds the whole :class:`RunRecord` as JSON;
* ``specs`` and ``spec_runs``: every spec run against the store (its canonical
  text) and the runs it planned, with their groups, in spec order.

A run's id is its content (``deadtime.campaign.keys``), so a grown or
reordered spec finds the runs it shares with earlier specs; status, export and
report speak of one spec at a time (the latest by default) and count the other
stored runs separately. A killed execution loses only the runs in flight.
"""

from __future__ import annotations

import hashlib
import json
import sqlite3
import time
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

from deadtime.campaign.record import RunRecord
from deadtime.campaign.runs import Run, RunLabels
from deadtime.campaign.spec import Campaign
from deadtime.errors import DeadtimeError
from deadtime.files import json_text

APPLICATION_ID = 0x64656164  # "dead"
SCHEMA_VERSION = 2

_SCHEMA = """
CREATE TABLE IF NOT EXISTS runs (run_id TEXT PRIMARY KEY, content TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS results (
    run_id TEXT PRIMARY KEY, status TEXT NOT NULL, fun REAL, record TEXT NOT NULL,
    finished_at REAL NOT NULL);
CREATE TABLE IF NOT EXISTS specs (
    spec_id INTEGER PRIMARY KEY AUTOINCREMENT, name TEXT NOT NULL, digest TEXT UNIQUE NOT NULL,
    text TEXT NOT NULL, planned_at REAL NOT NULL);
CREATE TABLE IF NOT EXISTS spec_runs (
    spec_id INTEGER NOT NULL, position INTEGER NOT NULL, run_id TEXT NOT NULL,
    labels TEXT NOT NULL, PRIMARY KEY (spec_id, position));
"""


class StoreError(DeadtimeError):
    """The file is not a usable deadtime store (corrupt, foreign, old or unreadable)."""


def _check_existing(path: Path) -> None:
    """Validate an existing file read-only, so that nothing is modified if it is bad."""
    try:
        conn = sqlite3.connect(f"file:{path}?mode=ro", uri=True)
        try:
            app = conn.execute("PRAGMA application_id").fetchone()[0]
            version = conn.execute("PRAGMA user_version").fetchone()[0]
            tables = {r[0] for r in conn.execute(
                "SELECT name FROM sqlite_master WHERE type = 'table'")}
        finally:
            conn.close()
    except sqlite3.DatabaseError as exc:
        raise StoreError(f"{path}: not a deadtime store ({exc})") from None
    if app != APPLICATION_ID and (tables or app != 0):
        raise StoreError(f"{path}: an SQLite file of another application (application_id "
                         f"{app:#x}, tables {sorted(tables)}); refusing to touch it")
    if app == APPLICATION_ID and version != SCHEMA_VERSION:
        raise StoreError(f"{path}: a store of schema {version} (an older deadtime, whose run "
                         f"ids were positions, not content); this one reads schema "
                         f"{SCHEMA_VERSION}: run the spec into a new store")


@dataclass(frozen=True)
class GroupStatus:
    group: str
    done: int
    failed: int
    pending: int


@dataclass(frozen=True)
class SpecStatus:
    """The runs of one spec, per group, and how many stored runs are not in it."""

    name: str
    groups: tuple[GroupStatus, ...]
    not_in_spec: int


class Store:
    """A result store; use as a context manager."""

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
    def plan(self, campaign: Campaign, runs: Sequence[Run]) -> None:
        """Record the spec and the runs it plans (once; planning it again marks it latest)."""
        text = json.dumps(campaign.to_mapping(), sort_keys=True, separators=(",", ":"))
        digest = hashlib.sha256(text.encode()).hexdigest()
        with self.conn:
            self.conn.execute("BEGIN IMMEDIATE")
            self.conn.executemany("INSERT OR IGNORE INTO runs VALUES (?, ?)",
                                  [(r.run_id, r.content) for r in runs])
            row = self.conn.execute("SELECT spec_id FROM specs WHERE digest = ?",
                                    (digest,)).fetchone()
            if row is not None:
                self.conn.execute("UPDATE specs SET planned_at = ? WHERE spec_id = ?",
                                  (time.time(), row[0]))
                return
            cur = self.conn.execute(
                "INSERT INTO specs (name, digest, text, planned_at) VALUES (?, ?, ?, ?)",
                (campaign.name, digest, text, time.time()))
            self.conn.executemany("INSERT INTO spec_runs VALUES (?, ?, ?, ?)", [
                (cur.lastrowid, i, r.run_id, json.dumps(_labels(r.labels)))
                for i, r in enumerate(runs)])

    def add(self, record: RunRecord) -> bool:
        """Store a finished (or failed) run in one transaction; False if already stored."""
        row = (record.run_id, record.status, record.fun if record.done else None,
               json_text(record.to_dict()), time.time())
        with self.conn:
            self.conn.execute("BEGIN IMMEDIATE")
            cur = self.conn.execute("INSERT OR IGNORE INTO results VALUES (?, ?, ?, ?, ?)", row)
            return cur.rowcount == 1

    # ------------------------------------------------------------------ reading
    def records_by_id(self, run_ids: Iterable[str]) -> dict[str, RunRecord]:
        """Stored records by run id (labels as stored); ids without a result are absent."""
        out: dict[str, RunRecord] = {}
        ids = list(run_ids)
        for i in range(0, len(ids), 500):  # SQLite's limit on bound parameters
            chunk = ids[i:i + 500]
            marks = ",".join("?" * len(chunk))
            for run_id, record in self.conn.execute(
                    f"SELECT run_id, record FROM results WHERE run_id IN ({marks})", chunk):
                out[run_id] = RunRecord.from_dict(json.loads(record))
        return out

    def records(self, runs: Sequence[Run]) -> dict[str, RunRecord]:
        """The stored records of these runs, under the runs' own labels."""
        found = self.records_by_id(r.run_id for r in runs)
        return {r.run_id: found[r.run_id].relabelled(r.labels) for r in runs
                if r.run_id in found}

    def count(self) -> int:
        return int(self.conn.execute("SELECT COUNT(*) FROM results").fetchone()[0])

    def latest_spec(self) -> tuple[int, str]:
        row = self.conn.execute(
            "SELECT spec_id, name FROM specs ORDER BY planned_at DESC, spec_id DESC LIMIT 1"
        ).fetchone()
        if row is None:
            raise StoreError(f"{self.path}: no spec has been run against this store yet")
        return int(row[0]), str(row[1])

    def spec_id(self, campaign: Campaign) -> int | None:
        text = json.dumps(campaign.to_mapping(), sort_keys=True, separators=(",", ":"))
        row = self.conn.execute("SELECT spec_id FROM specs WHERE digest = ?",
                                (hashlib.sha256(text.encode()).hexdigest(),)).fetchone()
        return None if row is None else int(row[0])

    def spec_runs(self, spec_id: int) -> list[tuple[str, RunLabels]]:
        """(run id, labels) of a stored spec's runs, in spec order."""
        return [(run_id, RunLabels(**json.loads(labels))) for run_id, labels in
                self.conn.execute("SELECT run_id, labels FROM spec_runs WHERE spec_id = ? "
                                  "ORDER BY position", (spec_id,))]

    def spec_records(self, spec_id: int) -> list[tuple[str, RunLabels, RunRecord | None]]:
        """Every run of a stored spec with its record (None while pending)."""
        planned = self.spec_runs(spec_id)
        found = self.records_by_id(run_id for run_id, _ in planned)
        return [(run_id, labels, found[run_id].relabelled(labels) if run_id in found else None)
                for run_id, labels in planned]

    def all_records(self) -> list[RunRecord]:
        """Every stored record, labelled as when it was computed, in finishing order."""
        return [RunRecord.from_dict(json.loads(r)) for (r,) in
                self.conn.execute("SELECT record FROM results ORDER BY finished_at")]

    def status(self, spec_id: int | None = None) -> SpecStatus:
        """done / failed / pending per group of one spec (the latest by default)."""
        if spec_id is None:
            spec_id, name = self.latest_spec()
        else:
            name = self.conn.execute("SELECT name FROM specs WHERE spec_id = ?",
                                     (spec_id,)).fetchone()[0]
        groups: dict[str, dict[str, int]] = {}
        ids = set()
        for run_id, labels, record in self.spec_records(spec_id):
            ids.add(run_id)
            counts = groups.setdefault(labels.group, {"done": 0, "failed": 0, "pending": 0})
            counts["pending" if record is None else record.status] += 1
        outside = sum(1 for (run_id,) in self.conn.execute("SELECT run_id FROM results")
                      if run_id not in ids)
        return SpecStatus(name, tuple(GroupStatus(g, **c) for g, c in groups.items()), outside)


def _labels(labels: RunLabels) -> dict[str, str | int]:
    return {"objective": labels.objective, "scenario": labels.scenario, "plant": labels.plant,
            "structure": labels.structure, "optimizer": labels.optimizer,
            "seed_index": labels.seed_index}
