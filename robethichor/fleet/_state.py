"""The resource's durable state: its run counter and its last grant, in SQLite.

Why it exists: after a crash the controller must never issue a second
unexpired grant, and its fencing numbers must keep growing. So before a grant
is sent the controller writes it here (fencing number, holder, when its lease
ends on the wall clock) and commits; on restart it reads it back and stays
quiet until that lease has ended (never longer than one lease: the wall
clock may have jumped). Without a state file the resource waits one full
lease after every start and takes its fencing numbers from the wall clock in
microseconds, which also only grows.
"""

from __future__ import annotations

import sqlite3
import time
from dataclasses import dataclass
from pathlib import Path

from robethichor._errors import InputError

__all__ = ["GrantStore", "Restored"]

_SCHEMA = """
CREATE TABLE IF NOT EXISTS grant_state (
    id INTEGER PRIMARY KEY CHECK (id = 1),
    runs INTEGER NOT NULL,
    fencing INTEGER NOT NULL,
    holder TEXT,
    expires REAL NOT NULL
)
"""


@dataclass(frozen=True)
class Restored:
    """What a starting controller needs: its run id, last fencing number, quiet time."""

    epoch: str
    fencing: int
    quiet: float  # seconds from now before it may grant


class GrantStore:
    """The state file (``--state``), or nothing when the resource keeps none."""

    def __init__(self, path: Path | None) -> None:
        self.path = path
        self._db: sqlite3.Connection | None = None
        if path is not None:
            try:
                self._db = sqlite3.connect(str(path), isolation_level=None,
                                           check_same_thread=False)
                self._db.execute("PRAGMA synchronous=FULL")
                self._db.execute(_SCHEMA)
            except sqlite3.Error as error:
                raise InputError(f"cannot use the state file: {error}", source=path) from None

    def start(self, lease: float) -> Restored:
        """Count this run and say how the controller restarts (see the module docstring)."""
        now_us = time.time_ns() // 1000
        if self._db is None:
            return Restored(epoch=f"t{now_us}", fencing=now_us, quiet=lease)
        with self._db:
            row = self._db.execute(
                "SELECT runs, fencing, holder, expires FROM grant_state WHERE id = 1").fetchone()
            runs, fencing, holder, expires = row if row is not None else (0, 0, None, 0.0)
            runs += 1
            self._db.execute(
                "INSERT INTO grant_state (id, runs, fencing, holder, expires) "
                "VALUES (1, ?, ?, ?, ?) ON CONFLICT(id) DO UPDATE SET runs = excluded.runs",
                (runs, fencing, holder, expires))
        quiet = 0.0 if holder is None else min(lease, max(0.0, expires - time.time()))
        return Restored(epoch=str(runs), fencing=int(fencing), quiet=quiet)

    def write(self, fencing: int, holder: str | None, remaining: float) -> None:
        """The grant state now; committed (fsync'd) before the caller sends the grant."""
        if self._db is None:
            return
        self._db.execute("UPDATE grant_state SET fencing = ?, holder = ?, expires = ? "
                         "WHERE id = 1", (fencing, holder, time.time() + remaining))

    def close(self) -> None:
        if self._db is not None:
            self._db.close()
            self._db = None
