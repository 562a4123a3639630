"""The records file: one robot's negotiation records in SQLite, hash-chained and signed.

Why the standard ``sqlite3`` and not SQLAlchemy with Alembic: the schema is
two tables written by one process in append order, and a migration is a
numbered SQL script applied once, tracked by ``PRAGMA user_version``
(``MIGRATIONS`` below; docs/audit.md says how to add one). An ORM would add
a dependency and its import time to every agent start for no query it helps
with.

Durability: the file is in write-ahead-log mode with ``synchronous=NORMAL``,
so a committed record survives the process being killed (``kill -9``); a
power cut may lose the last commits but never breaks the chain, since each
commit is one transaction. ``secure_delete`` is on, so deleted rows are
overwritten, and ``purge`` ("delete everything") also empties the WAL
(``wal_checkpoint(TRUNCATE)``) and rebuilds the file (``VACUUM``): erased
records cannot be read back from the file's free pages. The store makes no
backups of its own.

Retention (``keep_days``) deletes only from the old end and appends a signed
checkpoint naming the last deleted record and its hash, so the chain that is
left still verifies and a deletion anywhere else does not.
"""

from __future__ import annotations

import contextlib
import json
import os
import sqlite3
import threading
import time
from collections.abc import Callable, Iterator, Mapping
from pathlib import Path

from robethichor._errors import InputError
from robethichor._json import JsonOut

from ._chain import GENESIS, Link, canonical, link_hash, signed_bytes

__all__ = ["MIGRATIONS", "MEMORY", "RecordStore"]

_FAST = json.JSONEncoder(separators=(",", ":"), ensure_ascii=False, allow_nan=False)

#: The path of a store kept in memory only (an agent without an identity and ``--records``).
MEMORY = ":memory:"

#: Schema migrations, in order: the file's ``PRAGMA user_version`` is how many have run.
MIGRATIONS: tuple[str, ...] = (
    """
    CREATE TABLE meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
    CREATE TABLE records (
        seq INTEGER PRIMARY KEY,
        kind TEXT NOT NULL,
        session TEXT,
        recorded_at REAL NOT NULL,
        body TEXT NOT NULL,
        prev TEXT NOT NULL,
        hash TEXT NOT NULL,
        signature TEXT
    );
    CREATE INDEX records_session ON records (session);
    """,
)

Signer = Callable[[bytes], bytes]


class RecordStore:
    """One robot's records file (see the module docstring).

    ``robot`` is the name the chain is bound to; ``sign`` signs with its
    identity (``None``: the records are chained but unsigned, as for an agent
    run ``--insecure``). ``keep_days`` is the retention period (``None``:
    keep everything).
    """

    def __init__(self, path: Path | str, *, robot: str, sign: Signer | None = None,
                 keep_days: float | None = None, clock: Callable[[], float] = time.time) -> None:
        self.path = str(path)
        self.robot = robot
        self._sign = sign
        self._clock = clock
        self.keep_days = keep_days
        self._last_expiry = float("-inf")
        self._lock = threading.Lock()
        if self.path != MEMORY:
            _create_private(Path(self.path))
        self._db = open_database(self.path)
        with self._lock:
            migrate(self._db, self.path)
            found = self._db.execute("SELECT value FROM meta WHERE key = 'robot'").fetchone()
            if found is None:
                self._db.execute("INSERT INTO meta VALUES ('robot', ?)", (robot,))
            elif found[0] != robot:
                self._db.close()
                raise InputError(f"the records file belongs to robot {found[0]!r}, not "
                                 f"{robot!r}", source=self.path, term=found[0])
        self.expire()

    # -- writing ---------------------------------------------------------------------

    def append(self, kind: str, body: Mapping[str, JsonOut], *, session: str | None = None,
               sort: bool = True) -> Link:
        """Add one record at the chain's end, hashed and signed, in one transaction.

        The hash covers the body's text as stored, so the text need not be
        canonical to verify; ``sort=False`` skips sorting the keys (a large
        record whose bytes no other robot must reproduce: a third of the cost
        of keeping an n = 100 negotiation).
        """
        text = canonical(body) if sort else _FAST.encode(body)
        with self._lock, self._transaction():
            link = self._append(kind, text, session)
        if self.keep_days is not None and self._clock() - self._last_expiry > 60:
            self.expire()
        return link

    def _append(self, kind: str, text: str, session: str | None) -> Link:
        last = self._db.execute("SELECT seq, hash FROM records ORDER BY seq DESC LIMIT 1"
                                ).fetchone()
        seq, prev = (1, GENESIS) if last is None else (last[0] + 1, last[1])
        when = self._clock()
        digest = link_hash(self.robot, seq, kind, session, when, prev, text)
        signature = None if self._sign is None else self._sign(signed_bytes(digest)).hex()
        self._db.execute("INSERT INTO records VALUES (?, ?, ?, ?, ?, ?, ?, ?)",
                         (seq, kind, session, when, text, prev, digest, signature))
        return Link(seq, kind, session, when, text, prev, digest, signature)

    def expire(self, now: float | None = None) -> int:
        """Delete the records older than ``keep_days`` from the old end; leave a checkpoint.

        Returns how many were deleted. Deletion stops at the first record that
        is young enough, so the chain stays one piece.
        """
        if self.keep_days is None:
            return 0
        now = self._clock() if now is None else now
        self._last_expiry = now
        cutoff = now - self.keep_days * 86400.0
        with self._lock, self._transaction():
            young = self._db.execute("SELECT MIN(seq) FROM records WHERE recorded_at >= ?",
                                     (cutoff,)).fetchone()[0]
            if young is None:
                young = (self._db.execute("SELECT MAX(seq) FROM records").fetchone()[0]
                         or 0) + 1
            gone = self._db.execute("SELECT seq, hash FROM records WHERE seq < ? "
                                    "ORDER BY seq DESC LIMIT 1", (young,)).fetchone()
            if gone is None:
                return 0
            count = self._db.execute("SELECT COUNT(*) FROM records WHERE seq <= ?",
                                     (gone[0],)).fetchone()[0]
            self._db.execute("DELETE FROM records WHERE seq <= ?", (gone[0],))
            self._append_after("checkpoint", canonical(
                {"through": gone[0], "hash": gone[1], "deleted": count, "before": cutoff}),
                gone)
        return int(count)

    def _append_after(self, kind: str, text: str, gone: tuple[int, str]) -> None:
        """Append ``text``; when everything went, right after the deleted record ``gone``."""
        if self._db.execute("SELECT COUNT(*) FROM records").fetchone()[0]:
            self._append(kind, text, None)
            return
        seq, prev = gone[0] + 1, gone[1]
        when = self._clock()
        digest = link_hash(self.robot, seq, kind, None, when, prev, text)
        signature = None if self._sign is None else self._sign(signed_bytes(digest)).hex()
        self._db.execute("INSERT INTO records VALUES (?, ?, ?, ?, ?, ?, ?, ?)",
                         (seq, kind, None, when, text, prev, digest, signature))

    def purge(self) -> None:
        """"Delete everything": every record, the WAL and the free pages; a new chain starts.

        Unlike retention this leaves no checkpoint: the user asked for the
        records to be gone, and a checkpoint would say how many there were.
        """
        with self._lock:
            with self._transaction():
                self._db.execute("DELETE FROM records")
                self._db.execute("DELETE FROM meta WHERE key != 'robot'")
            self._db.execute("PRAGMA wal_checkpoint(TRUNCATE)")
            self._db.execute("VACUUM")
            self._db.execute("PRAGMA wal_checkpoint(TRUNCATE)")

    def close(self) -> None:
        with self._lock:
            self._db.close()

    @contextlib.contextmanager
    def _transaction(self) -> Iterator[None]:
        self._db.execute("BEGIN IMMEDIATE")
        try:
            yield
        except BaseException:
            self._db.execute("ROLLBACK")
            raise
        self._db.execute("COMMIT")

    # -- reading ---------------------------------------------------------------------

    def links(self, *, session: str | None = None, kind: str | None = None,
              last: int | None = None) -> list[Link]:
        """The records in chain order (of ``session``/``kind`` only; the ``last`` ones)."""
        where, args = [], []
        if session is not None:
            where.append("session = ?")
            args.append(session)
        if kind is not None:
            where.append("kind = ?")
            args.append(kind)
        sql = "SELECT * FROM records" + (" WHERE " + " AND ".join(where) if where else "")
        if last is not None:
            sql = f"SELECT * FROM ({sql} ORDER BY seq DESC LIMIT {int(last)})"
        with self._lock:
            rows = self._db.execute(sql + " ORDER BY seq", args).fetchall()
        return [Link(*row) for row in rows]

    def __len__(self) -> int:
        with self._lock:
            return int(self._db.execute("SELECT COUNT(*) FROM records").fetchone()[0])


def _create_private(path: Path) -> None:
    """Make the file (mode 0600, its new folder 0700) before SQLite opens it."""
    if path.exists():
        return
    if not path.parent.exists():
        path.parent.mkdir(parents=True, mode=0o700)
    try:
        os.close(os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600))
    except FileExistsError:
        pass
    except OSError as error:
        raise InputError(f"cannot create the records file: {error.strerror}",
                         source=path) from None


def open_database(path: str) -> sqlite3.Connection:
    """A connection in WAL mode with ``secure_delete``; ``InputError`` for a non-database."""
    try:
        db = sqlite3.connect(path, isolation_level=None, check_same_thread=False, timeout=10)
        db.execute("PRAGMA journal_mode=WAL")
        db.execute("PRAGMA synchronous=NORMAL")
        db.execute("PRAGMA secure_delete=ON")
    except sqlite3.DatabaseError as error:
        raise InputError(f"not a records file ({error})", source=path) from None
    return db


def migrate(db: sqlite3.Connection, path: str) -> None:
    """Run the migrations the file has not had yet, each in its own transaction."""
    try:
        version = db.execute("PRAGMA user_version").fetchone()[0]
    except sqlite3.DatabaseError as error:
        raise InputError(f"not a records file ({error})", source=path) from None
    if version > len(MIGRATIONS):
        raise InputError(f"the records file has schema version {version}; this robethichor "
                         f"knows up to {len(MIGRATIONS)} (upgrade it)", source=path)
    for number in range(version, len(MIGRATIONS)):
        db.execute("BEGIN IMMEDIATE")
        try:
            for statement in MIGRATIONS[number].split(";"):
                if statement.strip():
                    db.execute(statement)
            db.execute(f"PRAGMA user_version = {number + 1}")
        except BaseException:
            db.execute("ROLLBACK")
            raise
        db.execute("COMMIT")
