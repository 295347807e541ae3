"""Database engines and sessions, shared by the API and the workers.

SQLite (the embedded default) runs in WAL mode with a busy timeout, and every write transaction
starts with `BEGIN IMMEDIATE`: a deferred transaction that reads and then writes fails at once
when another writer committed in between, which concurrent workers would hit constantly.
PostgreSQL needs none of this. There the read sessions have an engine of their own, in
autocommit: a read-only session then costs no BEGIN and no ROLLBACK round trip, and every
statement still sees what was committed when it started (as under READ COMMITTED); it pings a
connection before use only when it sat idle for a while (a server restart is still noticed, a
busy API does not pay a round trip per checkout). On both, the read pool keeps as many
connections as the API has threads to use them, so a burst of requests neither waits for a
connection nor opens and closes overflow ones. No engine puts a statement's bound values in
its error messages (`hide_parameters`): they include token lookups and digests, and error logs
print those messages.
"""

from __future__ import annotations

import contextlib
import os
import time
import weakref
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any, cast

from sqlalchemy import CursorResult, MetaData, Result, create_engine, event, exc
from sqlalchemy.engine import Engine, make_url
from sqlalchemy.orm import DeclarativeBase, Session, sessionmaker

NAMING_CONVENTION = {
    "ix": "ix_%(table_name)s_%(column_0_N_name)s",
    "uq": "uq_%(table_name)s_%(column_0_N_name)s",
    "ck": "ck_%(table_name)s_%(constraint_name)s",
    "fk": "fk_%(table_name)s_%(column_0_name)s_%(referred_table_name)s",
    "pk": "pk_%(table_name)s",
}


# Where a write session collects the runs whose listeners to wake once it commits
# (backend.events.store.append_event adds to it; the after_commit hook below hands it to
# `on_commit`). It lives here, not in the event store, so that this module needs nothing of
# the modules built on it: db ← models ← events.store, never back.
NOTIFY_KEY = "gaitlab_notify_runs"


def notify_after_commit(session: Session, run_id: int) -> None:
    """Wake the listeners of `run_id` once `session` commits (and never if it rolls back)."""
    session.info.setdefault(NOTIFY_KEY, set()).add(run_id)


class Base(DeclarativeBase):
    metadata = MetaData(naming_convention=NAMING_CONVENTION)


# the API runs sync handlers on 40 threads (anyio's default); each holds one read connection
READ_POOL_SIZE = 20
READ_POOL_OVERFLOW = 24
PING_IDLE_S = 2.0  # ping a pooled read connection before use when idle longer than this


def _sqlite_engine(url: str, begin: str, **pool: int) -> Engine:
    parsed = make_url(url)
    if parsed.database and parsed.database != ":memory:":
        Path(parsed.database).parent.mkdir(parents=True, exist_ok=True)
    engine = create_engine(
        url,
        connect_args={"timeout": 60, "check_same_thread": False},
        hide_parameters=True,
        **pool,
    )

    @event.listens_for(engine, "connect")
    def _connect(dbapi_connection, _record):  # type: ignore[no-untyped-def]
        dbapi_connection.isolation_level = None  # let the "begin" hook below emit BEGIN
        cursor = dbapi_connection.cursor()
        cursor.execute("PRAGMA journal_mode=WAL")
        cursor.execute("PRAGMA foreign_keys=ON")
        cursor.execute("PRAGMA busy_timeout=60000")
        cursor.execute("PRAGMA synchronous=NORMAL")
        cursor.close()

    @event.listens_for(engine, "begin")
    def _begin(conn):  # type: ignore[no-untyped-def]
        conn.exec_driver_sql(begin)

    return engine


def _postgres_read_engine(url: str) -> Engine:
    engine = create_engine(
        url,
        isolation_level="AUTOCOMMIT",
        hide_parameters=True,
        pool_size=READ_POOL_SIZE,
        max_overflow=READ_POOL_OVERFLOW,
        pool_recycle=1800,
        pool_use_lifo=True,  # the warm connections are reused; the idle ones time out
    )

    @event.listens_for(engine, "checkin")
    def _checkin(_dbapi_connection, record):  # type: ignore[no-untyped-def]
        record.info["returned_at"] = time.monotonic()

    @event.listens_for(engine, "checkout")
    def _checkout(dbapi_connection, record, _proxy):  # type: ignore[no-untyped-def]
        if time.monotonic() - record.info.get("returned_at", 0.0) < PING_IDLE_S:
            return
        try:
            cursor = dbapi_connection.cursor()
            cursor.execute("SELECT 1")
            cursor.close()
        except Exception as error:  # the pool reconnects and retries the checkout
            raise exc.DisconnectionError(str(error)) from error

    return engine


_databases: weakref.WeakSet[Database] = weakref.WeakSet()


class Database:
    """The engines and session factories for one database URL."""

    def __init__(self, url: str, on_commit: Callable[[set[int]], None] | None = None):
        self.url = url
        self.pid = os.getpid()  # the process whose connections the pools hold
        _databases.add(self)
        self.is_sqlite = url.startswith("sqlite")
        if self.is_sqlite:
            self.engine = _sqlite_engine(
                url, "BEGIN", pool_size=READ_POOL_SIZE, max_overflow=READ_POOL_OVERFLOW
            )
            self.write_engine = _sqlite_engine(url, "BEGIN IMMEDIATE")
        else:
            self.write_engine = create_engine(
                url, pool_pre_ping=True, pool_size=10, max_overflow=20, hide_parameters=True
            )
            self.engine = _postgres_read_engine(url)
        self._read = sessionmaker(self.engine, expire_on_commit=False, autoflush=False)
        self._write = sessionmaker(self.write_engine, expire_on_commit=False)
        self.on_commit = on_commit

        @event.listens_for(self._write, "after_commit")
        def _after_commit(session: Session) -> None:
            run_ids = session.info.pop(NOTIFY_KEY, None)
            if run_ids and self.on_commit is not None:
                self.on_commit(run_ids)

        @event.listens_for(self._write, "after_rollback")
        def _after_rollback(session: Session) -> None:
            session.info.pop(NOTIFY_KEY, None)

    @contextlib.contextmanager
    def read(self) -> Iterator[Session]:
        """A session for queries; nothing it does is committed."""
        with self._read() as session:
            yield session

    @contextlib.contextmanager
    def write(self) -> Iterator[Session]:
        """A session whose work is committed on success and rolled back on error."""
        with self._write() as session:
            try:
                yield session
                session.commit()
            except BaseException:
                session.rollback()
                raise

    def dispose(self, close: bool = True) -> None:
        """Close the pooled connections; `close=False` only forgets them (in a forked child,
        where they are the parent's: closing them would end the parent's sessions)."""
        self.engine.dispose(close=close)
        if self.write_engine is not self.engine:
            self.write_engine.dispose(close=close)


def dispose_inherited() -> int:
    """In a forked child: forget every pooled connection inherited from the parent, so that
    this process opens its own and never uses or closes the parent's. Returns how many
    databases were concerned."""
    inherited = [d for d in list(_databases) if d.pid != os.getpid()]
    for database in inherited:
        database.dispose(close=False)
        database.pid = os.getpid()
    return len(inherited)


def alembic_config(url: str):  # type: ignore[no-untyped-def]
    from alembic.config import Config

    root = Path(__file__).resolve().parent.parent
    cfg = Config()
    cfg.set_main_option("script_location", str(root / "migrations"))
    cfg.set_main_option("sqlalchemy.url", url.replace("%", "%%"))
    return cfg


def upgrade(url: str, revision: str = "head") -> None:
    """Bring the database at `url` to `revision` (runs the Alembic migrations)."""
    from alembic import command

    if url.startswith("sqlite"):
        parsed = make_url(url)
        if parsed.database and parsed.database != ":memory:":
            Path(parsed.database).parent.mkdir(parents=True, exist_ok=True)
    command.upgrade(alembic_config(url), revision)


def database_for(settings) -> Database:  # type: ignore[no-untyped-def]
    """The database of `settings`, publishing event wake-ups on Redis when one is configured."""
    from backend.events.bus import Publisher

    publisher = Publisher.for_settings(settings)
    return Database(settings.database_url, on_commit=publisher.publish)


def rowcount(result: Result[Any]) -> int:
    """Rows an UPDATE or DELETE matched (`Session.execute` is typed as returning any Result)."""
    return cast(CursorResult[Any], result).rowcount
