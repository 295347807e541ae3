"""Staged runs on real workers (subprocesses) on the embedded stack: a worker SIGKILLed on
either side of a stage boundary and restarted, while a share link follows the run; and a
backup taken in a run's second stage, restored into a fresh database, where the run goes on
in that stage and through the next boundary. The kill at a boundary is also one from a planar
stage to a 3D one. Nothing persisted is lost or repeated, and each generation is in its stage
(and on its body)."""

from __future__ import annotations

import sqlite3
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from sqlalchemy import func, select

from backend.backup import backup as backup_database
from backend.client import Client
from backend.db import Database
from backend.models import Candidate, Generation, Run
from catalogue import THREE_D_ONLY

from .conftest import PG_SERVER, create_pg_database, drop_pg_database, postgres_available
from .test_backup import cli, told_rows
from .test_e2e import Stack, wait_for

pytest.importorskip("worker.optimize")
pytestmark = pytest.mark.slow

BASE = {"preset": "planar-walk-1.25", "seed": 11, "stagnation_generations": 1000, "tolfun": 0}


def staged(*stages: dict[str, Any]) -> dict[str, Any]:
    return {**BASE, "stages": list(stages)}


def stage_rows(database: Database, run_id: int) -> list[tuple[int, int]]:
    """(generation, stage) of every told generation, repeats included."""
    with database.read() as session:
        rows = session.execute(
            select(Generation.index, Generation.stage)
            .where(Generation.run_id == run_id)
            .order_by(Generation.index)
        ).all()
    return [(int(i), int(s)) for i, s in rows]


def check_staged_history(database: Database, run_id: int, stages: list[tuple[int, int]]) -> None:
    """`stages`: (generations, popsize) of each stage. Every generation once, in its stage,
    every candidate of it evaluated, no cost counted twice, the run in its last stage."""
    expected = [(g, s) for s, (n, _) in enumerate(stages) for g in range(n)]
    expected = [(i, s) for i, (_, s) in enumerate(expected)]
    assert stage_rows(database, run_id) == expected
    sizes = [size for n, size in stages for _ in range(n)]
    with database.read() as session:
        counts = session.execute(
            select(Candidate.generation, func.count(), func.count(Candidate.cost))
            .where(Candidate.run_id == run_id)
            .group_by(Candidate.generation)
            .order_by(Candidate.generation)
        ).all()
        run = session.get(Run, run_id)
        assert run is not None
        assert [tuple(c) for c in counts] == [(g, n, n) for g, n in enumerate(sizes)]
        assert run.evaluations == sum(sizes)
        assert run.state == "COMPLETED" and run.stop_reason == "max_generations"
        assert run.stage == len(stages) - 1
        starts = [sum(n for n, _ in stages[:k]) for k in range(len(stages))]
        assert run.stage_starts == starts


def evaluated(stack: Stack, run_id: int, generation: int) -> int:
    with stack.db.read() as session:
        return int(
            session.scalar(
                select(func.count(Candidate.cost)).where(
                    Candidate.run_id == run_id, Candidate.generation == generation
                )
            )
            or 0
        )


@pytest.fixture
def embedded(tmp_path: Path) -> Iterator[Stack]:
    stack = Stack(tmp_path, f"sqlite:///{tmp_path / 'gaitlab.sqlite'}", "filesystem://")
    stack.start_worker()
    yield stack
    stack.close()


# the planar-to-planar boundary under the same kills is the fault suite's
# (tests/faults/test_faults.py); here the planar-to-3D one, read through a share link
@pytest.mark.parametrize("bodies", ["planar-3D"])
def test_worker_killed_at_a_stage_boundary_goes_on_in_the_right_stage(
    embedded: Stack, bodies: str
) -> None:
    """`planar-3D`: the planar stage's best hands on to a 3D stage (the run's preset's body)
    by parameter name, the boundary crossed by a worker killed on either side of it."""
    stages = [(2, 12), (2, 6)]
    # stage 0 long enough to catch half evaluated: twelve candidates near a walking gait, each
    # walking its whole 2 s (the supplement's values fall within a second and are done at once)
    body = staged(
        {"name": "first", "duration": 2.0, "popsize": 12, "generations": 2, "sigma0": 0.02},
        {
            "name": "second",
            "objective": "paced",
            "duration": 1.0 if bodies == "planar" else 0.3,
            "popsize": 6,
            "generations": 2,
            "sigma0": 0.1,
        },
    )
    body["warm_start"] = {"controller": "planar-walk-1.25"}
    if bodies == "planar-3D":  # the first stage planar, the second on walk-1.25's body, 3D
        body["preset"] = "walk-1.25"
        body["stages"][0]["planar"] = True
    run_id = embedded.api.submit(body)["id"]
    share = embedded.api.share(run_id, "watcher")
    viewer = Client("", share["token"], http=embedded.http)
    # the last generation of stage 0 half evaluated: the worker dies before its tell
    wait_for(
        lambda: (
            embedded.run_row(run_id).generation == 1 and 0 < evaluated(embedded, run_id, 1) < 12
        ),
        "stage 0's last generation half evaluated",
    )
    embedded.kill_worker()
    assert embedded.run_row(run_id).stage == 0
    embedded.start_worker()
    # then as soon as the run is in stage 1, before its first generation is done
    wait_for(lambda: embedded.run_row(run_id).stage == 1, "the run in stage 1")
    embedded.kill_worker()
    embedded.start_worker()
    events = list(viewer.events(run_id))  # through the share link, to the end
    check_staged_history(embedded.db, run_id, stages)
    ids = [e.id for e in events]
    assert ids == sorted(ids) and len(set(ids)) == len(ids)
    told = [
        (e.data["generation"]["index"], e.data["generation"]["stage"])
        for e in events
        if e.kind == "generation"
    ]
    assert told == [(0, 0), (1, 0), (2, 1), (3, 1)]
    entered = [e.data for e in events if e.kind == "stage"]
    assert [(d["stage"], d["generation"], d["name"]) for d in entered] == [(1, 2, "second")]
    assert [e.data["state"] for e in events if e.kind == "state"] == ["RUNNING", "COMPLETED"]
    # the share link reads the run's stages and where each began
    shared = embedded.http.get(f"/api/share/{share['token']}").json()["run"]
    assert shared["stage"] == 1
    assert [(s["name"], s["first_generation"]) for s in shared["stages"]] == [
        ("first", 0),
        ("second", 2),
    ]
    history = viewer.generations(run_id)["items"]
    assert [g["stage"] for g in history] == [0, 0, 1, 1]
    # each stage's candidates on its own body: the planar model's parameters, then the 3D's
    three_d = bodies == "planar-3D"
    assert [s["planar"] for s in shared["stages"]] == [True, not three_d]
    with embedded.db.read() as session:
        candidates = session.scalars(select(Candidate).where(Candidate.run_id == run_id)).all()
    for c in candidates:
        assert bool(THREE_D_ONLY & set(c.values)) == (three_d and c.generation >= 2)
    recorded = {e.data["generation"] for e in events if e.kind == "recording"}
    assert recorded & {0, 1} and recorded & {2, 3}  # each stage's best, on its body


@pytest.mark.parametrize("kind", ["sqlite", pytest.param("postgres", marks=pytest.mark.postgres)])
def test_a_run_restored_in_its_second_stage_goes_on_there(tmp_path: Path, kind: str) -> None:
    names: list[str] = []
    if kind == "sqlite":
        url_a = f"sqlite:///{tmp_path / 'a.sqlite'}"
        url_b = f"sqlite:///{tmp_path / 'b.sqlite'}"
    else:
        if not postgres_available():
            pytest.skip("PostgreSQL is not running on 127.0.0.1:5432")
        names = [create_pg_database(), create_pg_database()]
        url_a, url_b = (PG_SERVER + name for name in names)
    stages = [(2, 4), (4, 4), (2, 4)]
    body = staged(
        {"duration": 0.3, "popsize": 4, "generations": 2},
        {"duration": 0.5, "popsize": 4, "generations": 4, "sigma0": 0.1},
        {"objective": "paced", "duration": 0.5, "popsize": 4, "generations": 2, "sigma0": 0.05},
    )
    backup = tmp_path / "gaitlab.backup"
    for side in ("a", "b"):
        (tmp_path / side).mkdir()
    a = Stack(tmp_path / "a", url_a, "filesystem://")
    b = None
    try:
        a.start_worker()
        run_id = a.api.submit(body)["id"]
        wait_for(lambda: a.run_row(run_id).stage == 1, "the run in stage 1")
        print(backup_database(url_a, backup))  # online: the worker goes on meanwhile
        a.kill_worker()
        a.close()
        if kind == "sqlite":
            with sqlite3.connect(backup) as connection:
                stage, state = connection.execute(
                    "SELECT stage, state FROM runs WHERE id = ?", (run_id,)
                ).fetchone()
            assert stage == 1 and state == "RUNNING"
        assert "restored" in cli({**a.env, "GAITLAB_DATABASE_URL": url_b}, "restore", str(backup))
        restored = Database(url_b)
        before = told_rows(restored, run_id)
        with restored.read() as session:
            assert session.get(Run, run_id).stage == 1
        restored.dispose()
        assert 2 <= len(before) < 6
        b = Stack(tmp_path / "b", url_b, "filesystem://", stale_after_s=3)
        b.start_worker()
        events = list(b.api.events(run_id))
        check_staged_history(b.db, run_id, stages)
        assert told_rows(b.db, run_id)[: len(before)] == before  # kept, not computed again
        entered = [(e.data["stage"], e.data["generation"]) for e in events if e.kind == "stage"]
        assert entered == [(1, 2), (2, 6)]
        final = b.api.run(run_id)
        assert final["stage"] == 2 and final["best_generation"] in (6, 7)
    finally:
        if b is not None:
            b.close()
        for name in names:
            drop_pg_database(name)


def test_pause_on_a_stage_boundary_resume_and_cancel_on_real_workers(embedded: Stack) -> None:
    api = embedded.api
    body = staged(
        {"duration": 1.0, "popsize": 4, "generations": 2},
        {"name": "second", "duration": 0.5, "popsize": 6, "generations": 50, "sigma0": 0.1},
    )
    run_id = api.submit(body)["id"]
    wait_for(
        # stage 0's last generation in flight (how much of it is evaluated when the pause lands
        # depends on the machine's load; the boundary is crossed paused either way)
        lambda: embedded.run_row(run_id).generation == 1,
        "stage 0's last generation in flight",
    )
    assert api.pause(run_id)["state"] == "PAUSED"
    # the generation in flight is told and the run enters stage 1, paused: nothing of the new
    # stage is evaluated until it is resumed
    wait_for(lambda: embedded.run_row(run_id).stage == 1, "the paused run in stage 1")
    time.sleep(2.0)
    paused = embedded.run_row(run_id)
    assert (paused.state, paused.generation, paused.stage_starts) == ("PAUSED", 2, [0, 2])
    with embedded.db.read() as session:
        assert not session.scalar(
            select(func.count()).where(Candidate.run_id == run_id, Candidate.generation == 2)
        )
    view = api.run(run_id)
    assert view["stage"] == 1 and view["stages"][1]["first_generation"] == 2
    assert api.resume(run_id)["state"] == "RUNNING"
    wait_for(lambda: len(embedded.told(run_id)) >= 4, "two generations of stage 1")
    # CANCELLING while a worker records the best, then CANCELLED
    assert api.cancel(run_id)["state"] in ("CANCELLING", "CANCELLED")
    wait_for(lambda: embedded.run_row(run_id).state == "CANCELLED", "the cancel to end")
    time.sleep(1.5)
    settled = stage_rows(embedded.db, run_id)
    time.sleep(1.5)
    assert stage_rows(embedded.db, run_id) == settled
    assert settled[:2] == [(0, 0), (1, 0)] and all(s == 1 for _, s in settled[2:])
    assert [g for g, _ in settled] == list(range(len(settled)))
    with embedded.db.read() as session:
        sizes = session.execute(
            select(Candidate.generation, func.count())
            .where(Candidate.run_id == run_id)
            .group_by(Candidate.generation)
            .order_by(Candidate.generation)
        ).all()
    assert [n for _, n in sizes][:3] == [4, 4, 6]
    events = list(api.events(run_id))
    assert [e.data["state"] for e in events if e.kind == "state"] == [
        "RUNNING",
        "PAUSED",
        "RUNNING",
        "CANCELLING",
        "CANCELLED",
    ]
    assert [(e.data["stage"], e.data["generation"]) for e in events if e.kind == "stage"] == [
        (1, 2)
    ]
