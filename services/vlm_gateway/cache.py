"""A persistent, content-addressed cache of model answers (SQLite).

Keys are SHA-256 digests of the canonical msgpack of ``(procedure, backend, model,
fingerprint, request body)``, the request body without its deadline; values are the
msgpack of the answer. A rerun of an evaluation therefore makes no inference call and
gives identical answers, and several gateway processes (parallel evaluation workers) can
share one file: SQLite in WAL mode lets readers and one writer work at once, and a busy
writer is waited for (``busy_timeout``) rather than failing.

Only valid answers are stored; errors never are. A corrupt row (a value that no longer
decodes) is counted, logged and treated as a miss. A file that is not a sound SQLite
database when the gateway starts (``PRAGMA quick_check``) is moved aside to
``{name}.corrupt-{ns}`` with a warning and a fresh cache starts (issue 26): the answers are
a cache, not data; losing them costs inference calls, never the gateway. A page that goes
bad later makes its lookups misses and its stores no-ops, counted.
"""

from __future__ import annotations

import hashlib
import logging
import sqlite3
import threading
import time
from pathlib import Path
from typing import Any

import msgspec

log = logging.getLogger(__name__)

_SCHEMA = """
CREATE TABLE IF NOT EXISTS answers (
    key TEXT PRIMARY KEY,
    procedure TEXT NOT NULL,
    backend TEXT NOT NULL,
    model TEXT NOT NULL,
    value BLOB NOT NULL,
    created_ns INTEGER NOT NULL
)
"""

_encoder = msgspec.msgpack.Encoder(order="deterministic")


def cache_key(procedure: str, backend: str, model: str, fingerprint: str, body: Any) -> str:
    """The content address of one answer. ``body`` is any msgspec-encodable value."""
    blob = _encoder.encode([procedure, backend, model, fingerprint, body])
    return hashlib.sha256(blob).hexdigest()


class AnswerCache:
    """``get``/``put`` of msgpack answers by key; ``path=None`` keeps it in memory and
    ``enabled=False`` stores nothing (every ``get`` misses)."""

    def __init__(self, path: str | Path | None, *, enabled: bool = True) -> None:
        self.enabled = enabled
        self.path = Path(path) if path and enabled else None
        if self.path is not None:
            self.path.parent.mkdir(parents=True, exist_ok=True)
        self._lock = threading.Lock()
        self.hits = 0
        self.misses = 0
        self.corrupt = 0
        self.moved_aside: Path | None = None     # where a corrupt file went at start
        try:
            self._db = self._open()
        except sqlite3.DatabaseError as exc:
            if self.path is None:
                raise
            self.moved_aside = self.path.with_name(
                f"{self.path.name}.corrupt-{time.time_ns()}")
            self.path.replace(self.moved_aside)
            for suffix in ("-wal", "-shm"):
                Path(f"{self.path}{suffix}").unlink(missing_ok=True)
            log.warning("answer cache %s is not a sound SQLite database (%s); moved aside to "
                        "%s, starting a fresh one", self.path, exc, self.moved_aside)
            self._db = self._open()

    def _open(self) -> sqlite3.Connection:
        db = sqlite3.connect(str(self.path) if self.path else ":memory:",
                             check_same_thread=False, isolation_level=None, timeout=5.0)
        try:
            if self.path is not None:
                db.execute("PRAGMA journal_mode=WAL")
                db.execute("PRAGMA synchronous=NORMAL")
            db.execute("PRAGMA busy_timeout=5000")
            db.execute(_SCHEMA)
            check = db.execute("PRAGMA quick_check").fetchone()
            if check is None or check[0] != "ok":
                raise sqlite3.DatabaseError(f"quick_check: {check[0] if check else None}")
        except sqlite3.DatabaseError:
            db.close()
            raise
        return db

    def get(self, key: str, type_: type) -> Any | None:
        if not self.enabled:
            self.misses += 1
            return None
        try:
            with self._lock:
                row = self._db.execute("SELECT value FROM answers WHERE key = ?",
                                       (key,)).fetchone()
        except sqlite3.DatabaseError as exc:
            self.corrupt += 1
            self.misses += 1
            log.warning("cache lookup %s failed (%s); treated as a miss", key[:12], exc)
            return None
        if row is None:
            self.misses += 1
            return None
        try:
            value = msgspec.msgpack.decode(row[0], type=type_)
        except (msgspec.DecodeError, msgspec.ValidationError) as exc:
            self.corrupt += 1
            self.misses += 1
            log.warning("cache entry %s does not decode as %s (%s); treated as a miss",
                        key[:12], type_.__name__, exc)
            return None
        self.hits += 1
        return value

    def put(self, key: str, procedure: str, backend: str, model: str, value: Any) -> None:
        if not self.enabled:
            return
        blob = _encoder.encode(value)
        try:
            with self._lock:
                self._db.execute(
                    "INSERT OR REPLACE INTO answers (key, procedure, backend, model, value, "
                    "created_ns) VALUES (?, ?, ?, ?, ?, ?)",
                    (key, procedure, backend, model, blob, time.time_ns()))
        except sqlite3.DatabaseError as exc:
            self.corrupt += 1
            log.warning("cache store %s failed (%s); the answer is not kept", key[:12], exc)

    def __len__(self) -> int:
        with self._lock:
            return int(self._db.execute("SELECT COUNT(*) FROM answers").fetchone()[0])

    def close(self) -> None:
        with self._lock:
            self._db.close()
