"""Workers' heartbeats and the recovery from a gone worker (backend/runs/liveness.py, the
runner's `heartbeat` and `gone_worker_pass`): the worker's own steps run in this process on a
real database, several workers played by renaming this one, the broker replaced by a list of
the messages sent. (Real workers killed with SIGKILL: tests/faults.)"""

from __future__ import annotations

import datetime as dt

import pytest
from sqlalchemy import select, update

from backend.models import Candidate, Run, WorkerBeat, utcnow
from backend.runs import liveness, pipeline
from backend.tasknames import EVALUATE, START_RUN, TELL

from .conftest import SMALL_RUN
from .factories import Sent

runner = pytest.importorskip("worker.runner")

RUN = {**SMALL_RUN, "duration": 0.2, "generations": 5, "seed": 5}


@pytest.fixture
def sent(monkeypatch: pytest.MonkeyPatch, settings) -> Sent:  # type: ignore[no-untyped-def]
    monkeypatch.setattr(
        runner,
        "_state",
        {
            "settings": settings.model_copy(
                update={"warm_up": False, "eval_chunk_size": 1, "worker_gone_after_s": 600.0}
            )
        },
    )
    return Sent(monkeypatch)


def as_worker(name: str) -> None:
    """This process is now the worker `name` (the runner's identity, as `become_worker` sets)."""
    runner._state["worker_id"] = name
    runner._state["concurrency"] = 2


def silence(db, name: str, seconds: float) -> None:  # type: ignore[no-untyped-def]
    """The worker `name` last beat `seconds` ago."""
    with db.write() as session:
        session.execute(
            update(WorkerBeat)
            .where(WorkerBeat.name == name)
            .values(beat_at=utcnow() - dt.timedelta(seconds=seconds))
        )


def claims(db, rid: int, generation: int) -> dict[int, str | None]:  # type: ignore[no-untyped-def]
    with db.read() as session:
        rows = session.execute(
            select(Candidate.index, Candidate.claimed_by).where(
                Candidate.run_id == rid, Candidate.generation == generation
            )
        ).all()
    return {int(i): c for i, c in rows}


def test_a_worker_beats_and_counts_its_pool(db, sent) -> None:  # type: ignore[no-untyped-def]
    assert runner.heartbeat() is False  # not a worker
    as_worker("host:1:a")
    assert runner.heartbeat() is True
    assert runner.heartbeat() is True
    assert runner.worker_slots() == 2
    as_worker("host:2:b")
    runner.heartbeat()
    assert runner.worker_slots() == 4
    silence(db, "host:1:a", 3600)  # silent: no longer counted
    assert runner.worker_slots() == 2
    runner.leave()  # a clean stop: its row goes
    with db.read() as session:
        assert [w.name for w in session.scalars(select(WorkerBeat))] == ["host:1:a"]


def test_what_a_gone_worker_held_is_dispatched_again_once(client, users, db, sent) -> None:  # type: ignore[no-untyped-def]
    rid = client.post("/api/runs", json=RUN, headers=users.ana).json()["id"]
    as_worker("host:1:dead")
    runner.heartbeat()
    assert runner.start_run(rid) == "started"
    assert sent.take(EVALUATE) == [(rid, 0, [i]) for i in range(4)]
    # the worker evaluates candidate 0, then holds 1 (claimed) when it is killed
    assert runner.evaluate(rid, 0, [0]) == 1
    with db.write() as session:
        liveness.claim(pipeline.pending(session, rid, 0, [1]), "host:1:dead")
    # another worker holds candidate 2; candidate 3 waits in the broker still
    as_worker("host:2:live")
    runner.heartbeat()
    with db.write() as session:
        liveness.claim(pipeline.pending(session, rid, 0, [2]), "host:2:live")
    assert claims(db, rid, 0) == {0: None, 1: "host:1:dead", 2: "host:2:live", 3: None}
    assert runner.gone_worker_pass() == []  # every worker beats
    silence(db, "host:1:dead", 3600)
    acted = runner.gone_worker_pass()
    assert acted == [("host:1:dead", [(rid, "re-dispatched 2 of generation 0")])]
    # what no live worker holds: the gone worker's candidate and the one waiting in the broker
    assert sent.take(EVALUATE) == [(rid, 0, [1]), (rid, 0, [3])]
    assert runner.gone_worker_pass() == []  # found gone once
    with db.read() as session:
        assert session.get(WorkerBeat, "host:1:dead").gone_at is not None
    # the messages sent again complete the generation (the last evaluation tells it); the
    # message waiting in the broker comes second and finds nothing to do
    assert runner.evaluate(rid, 0, [1]) == 1
    assert runner.evaluate(rid, 0, [2]) == 1
    assert runner.evaluate(rid, 0, [3]) == 1
    assert runner.evaluate(rid, 0, [3]) == 0
    with db.read() as session:
        assert session.get(Run, rid).generation == 1
    assert set(claims(db, rid, 0).values()) == {None}  # a stored cost clears its claim
    # the gone worker was only slow: it beats again, and is counted again
    as_worker("host:1:dead")
    assert runner.heartbeat() is False
    assert runner.heartbeat() is True
    assert runner.worker_slots() == 4


def test_a_gone_worker_may_have_held_a_start_or_a_tell(client, users, db, sent) -> None:  # type: ignore[no-untyped-def]
    """The runs that made no progress since the gone worker's last beat are re-driven: a run
    whose start message it held is started again, a complete generation nobody told is told."""
    queued = client.post("/api/runs", json=RUN, headers=users.ana).json()["id"]
    complete = client.post("/api/runs", json=RUN, headers=users.ana).json()["id"]
    sent.take(START_RUN)
    as_worker("host:1:dead")
    runner.heartbeat()
    assert runner.start_run(complete) == "started"
    tell = runner.tell_generation
    runner.tell_generation = lambda *_args: "killed before it told"  # type: ignore[assignment]
    try:
        assert runner.evaluate(complete, 0, [0, 1, 2, 3]) == 4
    finally:
        runner.tell_generation = tell  # type: ignore[assignment]
    sent.take(EVALUATE)
    with db.write() as session:  # no progress since before its last beat
        session.execute(update(Run).values(progress_at=utcnow() - dt.timedelta(seconds=7200)))
    as_worker("host:2:live")
    runner.heartbeat()
    silence(db, "host:1:dead", 3600)
    outcomes = dict(runner.gone_worker_pass()[0][1])
    assert outcomes == {queued: "start sent", complete: "tell sent"}
    assert sent.take(START_RUN) == [(queued,)]
    assert sent.take(TELL) == [(complete, 0)]
