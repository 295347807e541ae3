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


def _old_run_reads(url: str) -> None:
    """A run and its generations stored at revision 0002 (before stages) read after the
    upgrade as a run of one stage, its generations in stage 0, on the API and the worker."""
    import datetime as dt
    import json

    from sqlalchemy import text

    upgrade(url, "0002")
    engine = create_engine(url)
    now = dt.datetime(2026, 12, 1, tzinfo=dt.UTC)
    config = {
        "name": "old",
        "preset": "planar-walk-1.25",
        "target_speed": 1.25,
        "gait": "walk",
        "effort": "metabolic",
        "duration": 0.5,
        "planar": True,
        "objective": "paper",
        "popsize": 4,
        "sigma0": 0.3,
        "generations": 3,
        "seed": 9,
        "time_budget_s": None,
        "tolfun": 1e-6,
        "stagnation_generations": 30,
        "free": None,
        "warm_start": None,
        "start_values": None,
    }
    try:
        with engine.begin() as connection:
            connection.execute(
                text(
                    "INSERT INTO users (id, name, is_admin, created_at) VALUES (1, 'ana', false, :t)"
                ),
                {"t": now},
            )
            connection.execute(
                text(
                    "INSERT INTO runs (id, name, owner_id, preset, config, sim, seed, code_version,"
                    " state, created_at, updated_at, generation, max_generations, evaluations,"
                    " progress_at, event_seq) VALUES (1, 'old', 1, 'planar-walk-1.25', :config,"
                    " '{}', 9, 'x', 'RUNNING', :t, :t, 1, 3, 4, :t, 0)"
                ),
                {"config": json.dumps(config), "t": now},
            )
            connection.execute(
                text(
                    'INSERT INTO generations (run_id, "index", best_cost, median_cost, worst_cost,'
                    " best_index, best_breakdown, best_metrics, run_best_cost, wall_time_s,"
                    " created_at) VALUES (1, 0, 1.0, 2.0, 3.0, 0, '{}', '{}', 1.0, 0.1, :t)"
                ),
                {"t": now},
            )
    finally:
        engine.dispose()
    upgrade(url)
    from backend.db import Database
    from backend.models import Generation, Run
    from backend.runs import pipeline
    from backend.runs.service import run_out

    database = Database(url)
    try:
        with database.read() as session:
            run = session.get(Run, 1)
            view = run_out(run)
            generation = session.get(Generation, 1)
            assert (run.stage, run.stage_starts, generation.stage) == (0, None, 0)
            assert pipeline.stage_of(run, 1) == 0
        assert view.stage == 0 and len(view.stages) == 1
        # a planar run (its config's body), its one stage on it
        assert view.stages[0].name == "planar paper 0.5 s" and view.stages[0].planar
        assert view.stages[0].first_generation == 0
        assert (view.stages[0].popsize, view.stages[0].generations) == (4, 3)
    finally:
        database.dispose()
    runsetup = pytest.importorskip("worker.runsetup")
    setup = runsetup.run_setup(config)
    assert len(setup.stages) == 1 and setup.stage(0).settings.seed == 9
    assert setup.stage(0).config.duration == 0.5 and setup.settings.max_generations == 3


def test_an_old_run_reads_after_the_upgrade_on_sqlite(tmp_path: Path) -> None:
    _old_run_reads(f"sqlite:///{tmp_path / 'old.sqlite'}")


@pytest.mark.postgres
def test_an_old_run_reads_after_the_upgrade_on_postgres() -> None:
    if not postgres_available():
        pytest.skip("PostgreSQL is not running on 127.0.0.1:5432")
    name = create_pg_database()
    try:
        _old_run_reads(PG_SERVER + name)
    finally:
        drop_pg_database(name)


def _run_before_organising_reads(url: str) -> None:
    """A run stored at revision 0003 (before tags, notes and archiving) reads after the
    upgrade untagged, without notes and not archived, and takes tags then."""
    import datetime as dt

    from sqlalchemy import text

    upgrade(url, "0003")
    engine = create_engine(url)
    now = dt.datetime(2026, 12, 1, tzinfo=dt.UTC)
    try:
        with engine.begin() as connection:
            connection.execute(
                text(
                    "INSERT INTO users (id, name, is_admin, created_at) VALUES (1, 'ana', false, :t)"
                ),
                {"t": now},
            )
            connection.execute(
                text(
                    "INSERT INTO runs (id, name, owner_id, preset, config, sim, seed, code_version,"
                    " state, created_at, updated_at, generation, max_generations, evaluations,"
                    " progress_at, event_seq, stage) VALUES (1, 'old', 1, 'planar-walk-1.25',"
                    " '{}', '{}', 9, 'x', 'COMPLETED', :t, :t, 0, 3, 0, :t, 0, 0)"
                ),
                {"t": now},
            )
    finally:
        engine.dispose()
    upgrade(url)
    from backend.db import Database
    from backend.models import Run
    from backend.runs import repository

    database = Database(url)
    try:
        with database.write() as session:
            run = session.get(Run, 1)
            assert (run.notes, run.archived_at, run.tag_rows) == ("", None, [])
            repository.set_tags(session, run, ["old"])
        with database.read() as session:
            runs, total = repository.list_runs(session, tags=["old"])
            assert total == 1 and [t.tag for t in runs[0].tag_rows] == ["old"]
    finally:
        database.dispose()


def test_a_run_before_organising_reads_after_the_upgrade_on_sqlite(tmp_path: Path) -> None:
    _run_before_organising_reads(f"sqlite:///{tmp_path / 'old.sqlite'}")


@pytest.mark.postgres
def test_a_run_before_organising_reads_after_the_upgrade_on_postgres() -> None:
    if not postgres_available():
        pytest.skip("PostgreSQL is not running on 127.0.0.1:5432")
    name = create_pg_database()
    try:
        _run_before_organising_reads(PG_SERVER + name)
    finally:
        drop_pg_database(name)
