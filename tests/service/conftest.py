"""Fixtures of the service tests: a real database (SQLite file, or a throwaway PostgreSQL
database on 127.0.0.1), the app on it, and users with tokens."""

from __future__ import annotations

import shutil
import uuid
from collections.abc import Iterator
from pathlib import Path

import pytest
from fastapi.testclient import TestClient
from sqlalchemy import text

from backend.app import create_app
from backend.auth import service as auth
from backend.db import Base, Database, database_for, upgrade
from backend.settings import Settings

PG_SERVER = "postgresql+psycopg://postgres@127.0.0.1:5432/"


def postgres_available() -> bool:
    try:
        import psycopg

        with psycopg.connect("host=127.0.0.1 user=postgres dbname=postgres", connect_timeout=3):
            return True
    except Exception:
        return False


def create_pg_database() -> str:
    import psycopg

    name = f"gaitlab_test_{uuid.uuid4().hex[:10]}"
    with psycopg.connect("host=127.0.0.1 user=postgres dbname=postgres", autocommit=True) as c:
        c.execute(f'CREATE DATABASE "{name}"')
    return name


def drop_pg_database(name: str) -> None:
    import psycopg

    with psycopg.connect("host=127.0.0.1 user=postgres dbname=postgres", autocommit=True) as c:
        c.execute(f'DROP DATABASE IF EXISTS "{name}" WITH (FORCE)')


@pytest.fixture(scope="session")
def pg_url() -> Iterator[str]:
    if not postgres_available():
        pytest.skip("PostgreSQL is not running on 127.0.0.1:5432")
    name = create_pg_database()
    url = PG_SERVER + name
    upgrade(url)
    yield url
    drop_pg_database(name)


@pytest.fixture(scope="session")
def sqlite_template(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("template") / "gaitlab.sqlite"
    upgrade(f"sqlite:///{path}")
    return path


@pytest.fixture(params=["sqlite", pytest.param("postgres", marks=pytest.mark.postgres)])
def database_url(
    request: pytest.FixtureRequest, tmp_path: Path, sqlite_template: Path
) -> Iterator[str]:
    if request.param == "sqlite":
        path = tmp_path / "gaitlab.sqlite"
        shutil.copy(sqlite_template, path)
        yield f"sqlite:///{path}"
        return
    url = request.getfixturevalue("pg_url")
    yield url
    database = Database(url)
    tables = ", ".join(t.name for t in reversed(Base.metadata.sorted_tables))
    with database.write() as session:
        session.execute(text(f"TRUNCATE {tables} RESTART IDENTITY CASCADE"))
    database.dispose()


@pytest.fixture
def settings(tmp_path: Path, database_url: str) -> Settings:
    return Settings(
        _env_file=None,
        var_dir=tmp_path / "var",
        database_url=database_url,
        broker_url="filesystem://",
        sse_poll_interval_s=0.05,
        sse_ping_interval_s=0.5,
    )


@pytest.fixture
def db(settings: Settings) -> Iterator[Database]:
    database = database_for(settings)
    yield database
    database.dispose()


@pytest.fixture
def client(settings: Settings, db: Database) -> Iterator[TestClient]:
    with TestClient(create_app(settings, db)) as test_client:
        yield test_client


class Users:
    """Tokens of an admin and two plain users, as Authorization headers."""

    def __init__(self, db: Database):
        with db.write() as session:
            self.admin_token = auth.ensure_admin(session)
            ana = auth.create_user(session, "ana")
            ben = auth.create_user(session, "ben")
            _, self.ana_token = auth.issue_token(session, ana, "test")
            _, self.ben_token = auth.issue_token(session, ben, "test")
            self.ana_id, self.ben_id = ana.id, ben.id

    @staticmethod
    def bearer(token: str | None) -> dict[str, str]:
        return {"Authorization": f"Bearer {token}"}

    @property
    def admin(self) -> dict[str, str]:
        return self.bearer(self.admin_token)

    @property
    def ana(self) -> dict[str, str]:
        return self.bearer(self.ana_token)

    @property
    def ben(self) -> dict[str, str]:
        return self.bearer(self.ben_token)


@pytest.fixture
def users(db: Database) -> Users:
    return Users(db)


SMALL_RUN = {"preset": "planar-walk-1.25", "popsize": 4, "generations": 3, "duration": 0.5}
