"""`gaitlab backup` and `gaitlab restore`: bad input gets one line and a non-zero exit; a run
backed up part-way (online, while its worker runs), restored into a fresh database and driven
by a new worker there resumes from its last checkpoint and completes with no generation lost
or duplicated."""

from __future__ import annotations

import os
import sqlite3
import subprocess
import sys
from pathlib import Path

import pytest
from sqlalchemy import select

from backend.auth import service as auth
from backend.backup import backup as backup_database
from backend.cli import main
from backend.db import Database, upgrade
from backend.models import Generation
from backend.settings import get_settings

from .conftest import PG_SERVER, create_pg_database, drop_pg_database, postgres_available

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture
def configured(tmp_path: Path, monkeypatch: pytest.MonkeyPatch):  # type: ignore[no-untyped-def]
    """Point the CLI's settings at a database URL."""

    def use(url: str) -> None:
        monkeypatch.setenv("GAITLAB_VAR_DIR", str(tmp_path / "var"))
        monkeypatch.setenv("GAITLAB_DATABASE_URL", url)
        get_settings.cache_clear()

    yield use
    get_settings.cache_clear()


def run_cli(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def one_line(err: str) -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("gaitlab: "), err
    return lines[0]


def test_bad_backup_and_restore_input(tmp_path, capsys, configured) -> None:  # type: ignore[no-untyped-def]
    url = f"sqlite:///{tmp_path / 'live.sqlite'}"
    upgrade(url)
    database = Database(url)
    with database.write() as session:
        auth.create_user(session, "ana")
    database.dispose()
    configured(url)
    backup = tmp_path / "b.sqlite"
    code, out, err = run_cli(capsys, "backup", str(backup))
    assert code == 0 and str(backup) in out and err == ""
    junk = tmp_path / "junk.bin"
    junk.write_bytes(b"not a backup at all")
    cases = [
        (("backup",), 2, "required: FILE"),
        (("restore",), 2, "required: FILE"),
        (("backup", str(backup)), 1, "exists; pass --force"),
        (("backup", str(tmp_path / "no" / "dir" / "b.sqlite")), 1, "no such directory"),
        (("backup", str(tmp_path)), 1, "is a directory"),
        (("restore", str(tmp_path / "missing.sqlite")), 1, "no such file"),
        (("restore", str(junk)), 1, "not a gaitlab backup"),
        (("restore", str(tmp_path)), 1, "is a directory"),
        (("restore", str(backup)), 1, "not empty (users: 1)"),
        (("backup", str(backup), "--bogus"), 2, "unrecognized arguments"),
    ]
    for argv, expected, message in cases:
        code, out, err = run_cli(capsys, *argv)
        assert code == expected, (argv, err)
        assert message in one_line(err), (argv, err)
    code, _, err = run_cli(capsys, "backup", str(backup), "--force")
    assert code == 0, err
    # a SQLite database that is not gaitlab's
    other = tmp_path / "other.sqlite"
    with sqlite3.connect(other) as connection:
        connection.execute("CREATE TABLE t (x)")
    configured(f"sqlite:///{tmp_path / 'fresh.sqlite'}")
    code, _, err = run_cli(capsys, "restore", str(other))
    assert code == 1 and "not a gaitlab one" in one_line(err)
    # a SQLite backup into PostgreSQL, and PostgreSQL without its client tools
    configured("postgresql+psycopg://gaitlab:secret-pw@127.0.0.1:1/none")
    code, _, err = run_cli(capsys, "restore", str(backup))
    assert code == 1 and "is a sqlite backup but the configured database is postgresql" in err
    os.environ["PATH"], path = str(tmp_path / "empty-bin"), os.environ["PATH"]
    try:
        code, _, err = run_cli(capsys, "backup", str(tmp_path / "pg.dump"))
    finally:
        os.environ["PATH"] = path
    assert code == 1 and "pg_dump is not installed" in one_line(err)
    assert "secret-pw" not in err


# ---------------------------------------------------------------------- resuming a restored run
def cli(env: dict[str, str], *argv: str) -> str:
    done = subprocess.run(
        [sys.executable, "-m", "backend.cli", *argv],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 0, done.stderr
    return done.stdout


def told_rows(database: Database, run_id: int) -> list[tuple[int, float, str]]:
    with database.read() as session:
        rows = session.execute(
            select(Generation.index, Generation.best_cost, Generation.created_at)
            .where(Generation.run_id == run_id)
            .order_by(Generation.index)
        ).all()
    return [(int(i), float(c), str(t)) for i, c, t in rows]


@pytest.mark.slow
@pytest.mark.parametrize("kind", ["sqlite", pytest.param("postgres", marks=pytest.mark.postgres)])
def test_a_restored_run_resumes_from_its_last_checkpoint(tmp_path: Path, kind: str) -> None:
    pytest.importorskip("worker.optimize")
    from .test_e2e import RUN, Stack, check_stream, wait_for

    names: list[str] = []
    if kind == "sqlite":
        url_a = f"sqlite:///{tmp_path / 'a.sqlite'}"
        url_b = f"sqlite:///{tmp_path / 'b.sqlite'}"
    else:
        if not postgres_available():
            pytest.skip("PostgreSQL is not running on 127.0.0.1:5432")
        names = [create_pg_database(), create_pg_database()]
        url_a, url_b = (PG_SERVER + name for name in names)
    generations, popsize = 12, 4
    backup = tmp_path / "gaitlab.backup"
    for side in ("a", "b"):
        (tmp_path / side).mkdir()
    a = Stack(tmp_path / "a", url_a, "filesystem://")
    b = None
    try:
        a.start_worker()
        config = {"generations": generations, "popsize": popsize, "duration": 0.3}
        config |= {"stagnation_generations": 1000, "tolfun": 0}
        run_id = a.api.submit({**RUN, **config})["id"]
        wait_for(lambda: len(a.told(run_id)) >= 2, "two generations on the first database")
        # online, what `gaitlab backup` does: the worker goes on writing meanwhile
        print(backup_database(url_a, backup))
        a.kill_worker()
        a.close()
        if kind == "sqlite":
            with sqlite3.connect(backup) as connection:
                backed_up = connection.execute(
                    "SELECT count(*) FROM generations WHERE run_id = ?", (run_id,)
                ).fetchone()[0]
            assert 2 <= backed_up < generations
        out = cli({**a.env, "GAITLAB_DATABASE_URL": url_b}, "restore", str(backup))
        assert "restored" in out
        restored = Database(url_b)
        before = told_rows(restored, run_id)
        restored.dispose()
        assert 2 <= len(before) < generations and [r[0] for r in before] == list(range(len(before)))
        # a new API and worker on the restored database, with a broker that never saw the run
        b = Stack(tmp_path / "b", url_b, "filesystem://", stale_after_s=3)
        assert b.run_row(run_id).state == "RUNNING"
        b.start_worker()
        events = list(b.api.events(run_id))  # the stored ones, then the resumed run's
        check_stream(events, generations)
        final = b.api.run(run_id)
        assert final["state"] == "COMPLETED" and final["stop_reason"] == "max_generations"
        b.check_complete_history(run_id, generations, popsize)
        # the generations of the backup were kept as they were, not computed again
        assert told_rows(b.db, run_id)[: len(before)] == before
    finally:
        if b is not None:
            b.close()
        for name in names:
            drop_pg_database(name)
