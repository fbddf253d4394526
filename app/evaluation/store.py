"""The result store: one SQLite file per sweep, one row per finished trial.

Each record is committed as it arrives, so a sweep killed at any moment (even by
SIGKILL) keeps every trial it finished, and ``--resume`` runs only the missing
ones. The ``sweep`` table holds the settings that make the trials what they are
(seed, trials per condition, tasks, PCs, and a fingerprint of the scenes and
demonstrations the trials ran on); resuming with other settings is refused, since the
new trials would not belong to the same sweep — nor after a scene changed.
"""

from __future__ import annotations

import json
import sqlite3
import time
from collections.abc import Iterable, Iterator
from dataclasses import asdict, dataclass, fields
from pathlib import Path

from app.evaluation.trials import TrialRecord
from synergies.errors import FdmsError

SCHEMA_VERSION = 1

_COLUMNS = tuple(f.name for f in fields(TrialRecord))
_SCHEMA = """
CREATE TABLE IF NOT EXISTS sweep (key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS trials (
    task TEXT NOT NULL, line TEXT NOT NULL, k INTEGER NOT NULL,
    seed INTEGER NOT NULL, "index" INTEGER NOT NULL, demo TEXT NOT NULL,
    success INTEGER NOT NULL, cause TEXT NOT NULL,
    drift_mm REAL, drift_deg REAL, text TEXT NOT NULL,
    sim_seconds REAL NOT NULL, wall_seconds REAL NOT NULL, perturbation TEXT NOT NULL,
    finished_at REAL NOT NULL,  -- unix time the driver stored it
    PRIMARY KEY (task, line, k, seed, "index")
);
"""


@dataclass(frozen=True)
class SweepSettings:
    seed: int
    trials: int
    tasks: tuple[str, ...]
    pcs: tuple[int, ...] | None  # None: every line's own PCs
    # What the trials ran on (``app.evaluation.sweep.scene_fingerprint``); "" in a
    # store made before fingerprints, which no current sweep matches.
    scenes: str = ""

    def to_json(self) -> str:
        return json.dumps(asdict(self), sort_keys=True)

    @classmethod
    def from_json(cls, text: str) -> SweepSettings:
        raw = json.loads(text)
        pcs = raw.get("pcs")
        return cls(
            int(raw["seed"]),
            int(raw["trials"]),
            tuple(raw["tasks"]),
            None if pcs is None else tuple(int(k) for k in pcs),
            str(raw.get("scenes", "")),
        )


TrialKey = tuple[str, str, int, int, int]  # task, line, k, seed, index


def key_of(record: TrialRecord) -> TrialKey:
    return (record.task, record.line, record.k, record.seed, record.index)


def _read_only_uri(path: Path) -> str:
    """The URI that opens ``path`` for reading without writing anything beside it.

    ``mode=ro`` alone is not enough for a store in WAL mode (a sweep's stores are): to
    read one, SQLite creates ``-wal`` and ``-shm`` files next to it and leaves them. A
    WAL writer keeps both files while it has the store open, so when they are absent
    nobody is writing and the file is read as ``immutable`` (no locks, no side files);
    when they are present they already exist and are used as they are.
    """
    uri = path.resolve().as_uri() + "?mode=ro"
    try:
        with path.open("rb") as f:
            header = f.read(20)
    except OSError:
        return uri  # sqlite3 reports it
    wal_mode = len(header) == 20 and header[18] == 2  # header byte 18 (write version): 2 = WAL
    if wal_mode and not any(path.with_name(path.name + s).exists() for s in ("-wal", "-shm")):
        uri += "&immutable=1"
    return uri


class ResultStore:
    def __init__(self, path: Path, *, read_only: bool = False) -> None:
        """``read_only``: for reports and comparisons; the file and its directory are
        left byte for byte as they were (a committed store stays clean)."""
        self.path = Path(path)
        if not self.path.parent.is_dir():
            raise FdmsError(f"{self.path}: its directory does not exist")
        try:
            if read_only:
                uri = _read_only_uri(self.path)
                self._db = sqlite3.connect(uri, uri=True, isolation_level=None)
                self._db.execute("SELECT count(*) FROM sqlite_master").fetchone()
                return
            # isolation_level=None: autocommit; each insert is its own transaction.
            self._db = sqlite3.connect(self.path, isolation_level=None)
            self._db.execute("PRAGMA journal_mode=WAL")
            self._db.execute("PRAGMA synchronous=NORMAL")
            self._db.executescript(_SCHEMA)
        except sqlite3.DatabaseError as err:
            raise FdmsError(f"{self.path}: not a result store ({err})") from None

    @classmethod
    def open_existing(cls, path: Path, *, read_only: bool = True) -> ResultStore:
        """An existing store (read-only unless asked), refused if it holds no sweep."""
        path = Path(path)
        if not path.is_file():
            raise FdmsError(f"{path}: no such result store")
        store = cls(path, read_only=read_only)
        if store.settings() is None:
            store.close()
            raise FdmsError(f"{path}: not an fdms result store (no sweep settings)")
        return store

    def close(self) -> None:
        self._db.close()

    def __enter__(self) -> ResultStore:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- settings ----------------------------------------------------------------
    def settings(self) -> SweepSettings | None:
        try:
            row = self._db.execute("SELECT value FROM sweep WHERE key = 'settings'").fetchone()
        except sqlite3.OperationalError:  # read-only open of a database without our tables
            return None
        return None if row is None else SweepSettings.from_json(row[0])

    def start(self, settings: SweepSettings, *, resume: bool) -> None:
        """Begin (or, with ``resume``, continue) the sweep ``settings`` in this file."""
        existing = self.settings()
        if existing is None:
            if self.count():
                raise FdmsError(f"{self.path}: has trials but no sweep settings")
            self._db.execute(
                "INSERT INTO sweep VALUES ('settings', ?), ('schema', ?)",
                (settings.to_json(), str(SCHEMA_VERSION)),
            )
            return
        if existing == settings and not self.count():
            return  # the same sweep, stopped before its first trial
        if not resume:
            raise FdmsError(
                f"{self.path}: already holds a sweep ({self.count()} trials); "
                "add --resume to continue it, or name another --store"
            )
        if existing.scenes != settings.scenes:
            raise FdmsError(
                f"{self.path}: its trials ran on other scenes or demonstrations than "
                "today's (they changed since); name another --store to start anew"
            )
        if existing != settings:
            raise FdmsError(
                f"{self.path}: --resume with other settings than the stored sweep "
                f"({existing.to_json()})"
            )

    # -- trials ------------------------------------------------------------------
    def append(self, record: TrialRecord) -> None:
        values = asdict(record)
        values["success"] = int(record.success)
        placeholders = ", ".join("?" for _ in _COLUMNS)
        names = ", ".join(f'"{name}"' for name in _COLUMNS)
        self._db.execute(
            f"INSERT OR REPLACE INTO trials ({names}, finished_at) VALUES ({placeholders}, ?)",
            (*(values[name] for name in _COLUMNS), time.time()),
        )

    def extend(self, records: Iterable[TrialRecord]) -> None:
        for record in records:
            self.append(record)

    def count(self) -> int:
        return int(self._db.execute("SELECT count(*) FROM trials").fetchone()[0])

    def done_keys(self) -> set[TrialKey]:
        rows = self._db.execute('SELECT task, line, k, seed, "index" FROM trials')
        return {(str(a), str(b), int(c), int(d), int(e)) for a, b, c, d, e in rows}

    def records(self) -> Iterator[TrialRecord]:
        names = ", ".join(f'"{name}"' for name in _COLUMNS)
        query = f'SELECT {names} FROM trials ORDER BY task, line, k, seed, "index"'
        for row in self._db.execute(query):
            values = dict(zip(_COLUMNS, row, strict=True))
            values["success"] = bool(values["success"])
            yield TrialRecord(**values)
