"""`alembic upgrade head` on an empty database yields exactly the models, on both backends."""

from __future__ import annotations

from pathlib import Path

import pytest
from alembic import command
from alembic.autogenerate import compare_metadata
from alembic.migration import MigrationContext
from sqlalchemy import create_engine, inspect

from backend.db import NAMING_CONVENTION, Base, alembic_config, upgrade

from .conftest import PG_SERVER, create_pg_database, drop_pg_database, postgres_available


def _check(url: str) -> None:
    upgrade(url)
    engine = create_engine(url)
    try:
        with engine.connect() as connection:
            context = MigrationContext.configure(connection, opts={"compare_type": True})
            assert compare_metadata(context, Base.metadata) == []
            tables = set(inspect(connection).get_table_names()) - {"alembic_version"}
            assert tables == set(Base.metadata.tables)
            # constraint names follow the naming convention
            uniques = inspect(connection).get_unique_constraints("candidates")
            assert [u["name"] for u in uniques] == ["uq_candidates_run_id_generation_index"]
    finally:
        engine.dispose()
    command.downgrade(alembic_config(url), "base")
    engine = create_engine(url)
    try:
        with engine.connect() as connection:
            assert set(inspect(connection).get_table_names()) <= {"alembic_version"}
    finally:
        engine.dispose()


def test_upgrade_on_empty_sqlite(tmp_path: Path) -> None:
    _check(f"sqlite:///{tmp_path / 'empty.sqlite'}")


@pytest.mark.postgres
def test_upgrade_on_empty_postgres() -> None:
    if not postgres_available():
        pytest.skip("PostgreSQL is not running on 127.0.0.1:5432")
    name = create_pg_database()
    try:
        _check(PG_SERVER + name)
    finally:
        drop_pg_database(name)


def test_naming_convention_is_in_the_metadata() -> None:
    assert Base.metadata.naming_convention["uq"] == NAMING_CONVENTION["uq"]
