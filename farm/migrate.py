"""Schema migrations of the farm database: farm/migrations/NNN_name.sql, each applied once, in order,
each in its own transaction with its row in schema_migrations (so a failed one leaves nothing behind
and is tried again next time). A migration already applied whose file has changed since is refused:
the database no longer matches the repository, and that needs a new migration, not an edit."""
from __future__ import annotations

import hashlib
import re
from dataclasses import dataclass
from pathlib import Path

import psycopg

MIGRATIONS_DIR = Path(__file__).with_name("migrations")
NAME_RE = re.compile(r"(\d{3})_[a-z0-9_]+\.sql")
LOCK_KEY = 0x6661726D          # "farm": one migrator at a time per database (an advisory lock)


class MigrationError(RuntimeError):
    pass


@dataclass(frozen=True)
class Migration:
    number: int
    name: str
    sql: str

    @property
    def checksum(self) -> str:
        return hashlib.sha256(self.sql.encode()).hexdigest()


def migrations(folder: Path = MIGRATIONS_DIR) -> list[Migration]:
    """The migration files in order; a misnamed .sql file or a number used twice is an error."""
    found: list[Migration] = []
    for path in sorted(folder.glob("*.sql")):
        m = NAME_RE.fullmatch(path.name)
        if m is None:
            raise MigrationError(f"{path}: a migration is named NNN_lowercase_name.sql")
        found.append(Migration(int(m.group(1)), path.name, path.read_text(encoding="utf-8")))
    numbers = [m.number for m in found]
    if len(set(numbers)) != len(numbers):
        raise MigrationError(f"{folder}: two migrations share a number ({', '.join(m.name for m in found)})")
    return found


def migrate(dsn: str, folder: Path = MIGRATIONS_DIR) -> list[str]:
    """Apply the migrations not yet applied; returns their names (empty: the database was up to date)."""
    todo = migrations(folder)
    applied: list[str] = []
    with psycopg.connect(dsn, autocommit=True) as conn:
        conn.execute("SELECT pg_advisory_lock(%s)", (LOCK_KEY,))
        conn.execute("CREATE TABLE IF NOT EXISTS schema_migrations (number integer PRIMARY KEY, name text NOT NULL,"
                     " checksum text NOT NULL, applied_at timestamptz NOT NULL DEFAULT now())")
        done = {n: (name, sum_) for n, name, sum_ in
                conn.execute("SELECT number, name, checksum FROM schema_migrations").fetchall()}
        for m in todo:
            if m.number in done:
                name, sum_ = done[m.number]
                if (name, sum_) != (m.name, m.checksum):
                    raise MigrationError(f"migration {m.number:03d}: applied as {name} (sha256 {sum_[:12]}...), "
                                         f"but the file is now {m.name} (sha256 {m.checksum[:12]}...): "
                                         f"write a new migration instead of editing an applied one")
                continue
            try:
                with conn.transaction():
                    conn.execute(m.sql.encode())         # bytes: the file's % signs are not parameters
                    conn.execute("INSERT INTO schema_migrations (number, name, checksum) VALUES (%s, %s, %s)",
                                 (m.number, m.name, m.checksum))
            except psycopg.Error as exc:
                raise MigrationError(f"{m.name}: {exc}") from exc
            applied.append(m.name)
    return applied
