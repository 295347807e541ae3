"""The pipeline's database side: idempotent writes, the join query, checkpoints, the
watchdog's claim."""

from __future__ import annotations

import datetime as dt

from sqlalchemy import select, update

from backend.models import Checkpoint, Run, utcnow
from backend.runs import pipeline

from .conftest import SMALL_RUN
from .factories import grow_history


def new_run(client, users) -> int:  # type: ignore[no-untyped-def]
    return client.post("/api/runs", json=SMALL_RUN, headers=users.ana).json()["id"]


def test_costs_are_written_once(client, users, db) -> None:  # type: ignore[no-untyped-def]
    rid = new_run(client, users)
    with db.write() as session:
        assert pipeline.insert_candidates(session, rid, 0, [([0.0], {"a": 1.0})] * 3)
    with db.write() as session:
        assert not pipeline.insert_candidates(session, rid, 0, [([9.0], {"a": 9.0})] * 3)
    first = {"cost": 5.0, "breakdown": {"vel": 5.0}, "metrics": {}, "error": None}
    again = {"cost": 1.0, "breakdown": {"vel": 1.0}, "metrics": {}, "error": None}
    with db.write() as session:
        assert pipeline.record_evaluation(session, rid, 0, 1, first, "w1")
    with db.write() as session:  # a redelivered task
        assert not pipeline.record_evaluation(session, rid, 0, 1, again, "w2")
    with db.read() as session:
        assert pipeline.missing(session, rid, 0) == [0, 2]
        assert [c.index for c in pipeline.pending(session, rid, 0, [1, 2])] == [2]
        assert session.get(Run, rid).evaluations == 1
    for index in (0, 2):
        with db.write() as session:
            pipeline.record_evaluation(session, rid, 0, index, first, "w1")
    with db.read() as session:
        assert pipeline.missing(session, rid, 0) == []
        rows = session.scalars(
            select(pipeline.Candidate).where(pipeline.Candidate.run_id == rid)
        ).all()
        assert {(r.cost, r.worker) for r in rows} == {(5.0, "w1")}


def test_checkpoints_are_pruned_but_the_run_stays_started(client, users, db) -> None:  # type: ignore[no-untyped-def]
    rid = new_run(client, users)
    with db.read() as session:
        assert not pipeline.has_started(session, rid)
    grow_history(db, rid, 5)
    with db.read() as session:
        kept = session.scalars(
            select(Checkpoint.generation)
            .where(Checkpoint.run_id == rid)
            .order_by(Checkpoint.generation)
        ).all()
        assert kept == [4, 5]
        assert pipeline.checkpoint(session, rid, 5) == b"state-5"
        assert pipeline.has_started(session, rid)
        assert pipeline.is_told(session, rid, 4) and not pipeline.is_told(session, rid, 5)


def test_one_watchdog_claims_a_stale_run(client, users, db) -> None:  # type: ignore[no-untyped-def]
    rid = new_run(client, users)
    grow_history(db, rid, 1)
    threshold = utcnow() - dt.timedelta(seconds=60)
    with db.read() as session:
        assert pipeline.stale_runs(session, threshold) == []  # it just made progress
    with db.write() as session:  # no progress for an hour
        session.execute(
            update(Run).where(Run.id == rid).values(progress_at=utcnow() - dt.timedelta(hours=1))
        )
    with db.read() as session:
        assert pipeline.stale_runs(session, threshold) == [rid]
    with db.write() as session:
        assert pipeline.claim_stale(session, rid, threshold)
    with db.write() as session:  # a second watchdog looking at the same moment
        assert not pipeline.claim_stale(session, rid, threshold)
    with db.read() as session:
        assert pipeline.stale_runs(session, threshold) == []
        # once the claim itself is stale, the run can be claimed again
        assert pipeline.stale_runs(session, utcnow() + dt.timedelta(seconds=1)) == [rid]
    client.post(f"/api/runs/{rid}/cancel", headers=users.ana)
    with db.read() as session:  # CANCELLING: its best to record, which the watchdog re-asks
        assert pipeline.stale_runs(session, utcnow() + dt.timedelta(days=1)) == [rid]
    with db.write() as session:
        assert pipeline.finish_cancel(session, rid)
    with db.read() as session:  # finished runs are never stale
        assert pipeline.stale_runs(session, utcnow() + dt.timedelta(days=1)) == []
