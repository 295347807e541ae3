"""`gaitlab backup FILE` and `gaitlab restore FILE`: a consistent copy of the whole database.

SQLite (the embedded default): sqlite3's online backup API copies the database while the API
and workers keep writing (one consistent snapshot, WAL included) into a single self-contained
file; restoring copies it back the same way and migrates it to the current schema.
PostgreSQL: `pg_dump --format=custom` and `pg_restore --clean --single-transaction` (the
PostgreSQL client tools must be installed; the password travels in PGPASSWORD, never on a
command line). Everything a run needs to resume is in the database (state, checkpoints,
candidates, generations, events), so a restored database resumes its runs from their last
checkpoints once a worker runs on it.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import sqlite3
import subprocess
from pathlib import Path

from sqlalchemy.engine import make_url

SQLITE_MAGIC = b"SQLite format 3\x00"
PG_MAGIC = b"PGDMP"
DATA_TABLES = ("users", "runs")


class BackupError(Exception):
    """A problem with the backup or restore, in one line for the command line."""


def kind_of(url: str) -> str:
    if url.startswith("sqlite"):
        return "sqlite"
    if url.startswith("postgresql"):
        return "postgresql"
    raise BackupError(f"cannot back up a {url.split(':', 1)[0]} database (SQLite or PostgreSQL)")


def file_kind(path: Path) -> str:
    """What a backup file holds: "sqlite" or "postgresql"."""
    if not path.exists():
        raise BackupError(f"{path}: no such file")
    if path.is_dir():
        raise BackupError(f"{path}: is a directory, not a backup file")
    with path.open("rb") as fh:
        head = fh.read(16)
    if head.startswith(SQLITE_MAGIC):
        return "sqlite"
    if head.startswith(PG_MAGIC):
        return "postgresql"
    raise BackupError(
        f"{path}: not a gaitlab backup (neither a SQLite database nor a pg_dump archive)"
    )


def _output(path: Path, force: bool) -> None:
    if path.is_dir():
        raise BackupError(f"{path}: is a directory; give the backup file's name")
    if not path.parent.is_dir():
        raise BackupError(f"{path.parent}: no such directory")
    if path.exists() and not force:
        raise BackupError(f"{path}: exists; pass --force to overwrite it")


def _sqlite_file(url: str) -> Path:
    database = make_url(url).database
    if not database or database == ":memory:":
        raise BackupError("an in-memory SQLite database cannot be backed up")
    return Path(database)


def _check_sqlite_backup(path: Path) -> None:
    try:
        with contextlib.closing(sqlite3.connect(f"file:{path}?mode=ro", uri=True)) as db:
            status = db.execute("PRAGMA integrity_check").fetchone()[0]
            tables = {r[0] for r in db.execute("SELECT name FROM sqlite_master")}
    except sqlite3.DatabaseError as exc:
        raise BackupError(f"{path}: not a readable SQLite database ({exc})") from None
    if status != "ok":
        raise BackupError(f"{path}: the SQLite integrity check fails ({status})")
    if "alembic_version" not in tables or "runs" not in tables:
        raise BackupError(f"{path}: a SQLite database, but not a gaitlab one (no runs table)")


def backup(url: str, dest: Path, *, force: bool = False) -> str:
    """Write a consistent copy of the database at `url` to `dest`; returns a summary."""
    kind = kind_of(url)
    dest = Path(dest)
    _output(dest, force)
    partial = dest.with_name(f".{dest.name}.partial")
    partial.unlink(missing_ok=True)
    try:
        if kind == "sqlite":
            source = _sqlite_file(url)
            if not source.exists():
                raise BackupError(f"the database {source} does not exist (nothing to back up)")
            with (
                contextlib.closing(sqlite3.connect(source, timeout=60)) as src,
                contextlib.closing(sqlite3.connect(partial)) as dst,
            ):
                src.backup(dst)  # in one step: a snapshot under one read transaction
                dst.execute("PRAGMA journal_mode=DELETE")  # one self-contained file
            _check_sqlite_backup(partial)
        else:
            _pg(
                "pg_dump",
                url,
                ["--format=custom", "--no-owner", "--no-privileges", "--file", str(partial)],
            )
        os.replace(partial, dest)
    finally:
        partial.unlink(missing_ok=True)
    return f"{kind} backup written to {dest} ({dest.stat().st_size} bytes)"


def restore(source: Path, url: str, *, force: bool = False) -> str:
    """Replace the database at `url` by the backup `source`, then migrate it to head."""
    from backend.db import upgrade

    kind = kind_of(url)
    source = Path(source)
    found = file_kind(source)
    if found != kind:
        raise BackupError(
            f"{source} is a {found} backup but the configured database is {kind} "
            "(GAITLAB_DATABASE_URL): restore it into a database of its kind"
        )
    if not force:
        rows = _rows(url)
        if rows:
            raise BackupError(
                f"the configured database is not empty ({rows}); stop the API and workers "
                "and pass --force to replace it"
            )
    if kind == "sqlite":
        _check_sqlite_backup(source)
        target = _sqlite_file(url)
        target.parent.mkdir(parents=True, exist_ok=True)
        with (
            contextlib.closing(sqlite3.connect(f"file:{source}?mode=ro", uri=True)) as src,
            contextlib.closing(sqlite3.connect(target, timeout=60)) as dst,
        ):
            src.backup(dst)
            dst.execute("PRAGMA journal_mode=WAL")
    else:
        _pg(
            "pg_restore",
            url,
            [
                "--clean",
                "--if-exists",
                "--no-owner",
                "--no-privileges",
                "--single-transaction",
                "--exit-on-error",
                str(source),
            ],
        )
    upgrade(url)
    return f"{kind} database restored from {source}"


def _rows(url: str) -> str:
    """'users: 2, runs: 3' when the database holds data, '' when it is empty or new."""
    from sqlalchemy import create_engine, inspect, text

    if url.startswith("sqlite") and not _sqlite_file(url).exists():
        return ""
    engine = create_engine(url)
    try:
        with engine.connect() as connection:
            present = set(inspect(connection).get_table_names())
            counts = []
            for table in DATA_TABLES:
                if table in present:
                    n = connection.execute(text(f"SELECT count(*) FROM {table}")).scalar_one()
                    if n:
                        counts.append(f"{table}: {n}")
            return ", ".join(counts)
    except Exception as exc:
        raise BackupError(f"cannot read the configured database: {type(exc).__name__}") from None
    finally:
        engine.dispose()


def _pg(tool: str, url: str, arguments: list[str]) -> None:
    exe = shutil.which(tool)
    if exe is None:
        raise BackupError(
            f"{tool} is not installed: the PostgreSQL client tools (e.g. the Debian package "
            "postgresql-client, of the server's major version or newer) are needed"
        )
    parsed = make_url(url)
    env = dict(os.environ)
    if parsed.password is not None:
        env["PGPASSWORD"] = str(parsed.password)
    conninfo = parsed.set(drivername="postgresql", password=None).render_as_string(
        hide_password=False
    )
    done = subprocess.run(
        [exe, "--dbname", conninfo, *arguments], env=env, capture_output=True, text=True
    )
    if done.returncode != 0:
        lines = [line for line in done.stderr.strip().splitlines() if line.strip()]
        raise BackupError(f"{tool} failed: {lines[-1] if lines else f'exit {done.returncode}'}")
