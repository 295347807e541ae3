"""Which workers are alive, and which evaluations each holds: the database side of the
recovery from a dead worker (worker.runner's `gone_worker_pass`).

Every worker (the Celery worker process, parent of its pool) beats in `workers` every
`heartbeat_interval_s`. An evaluation task claims the candidates it is about to evaluate
(`Candidate.claimed_by`, its worker's name; cleared when the cost is stored). A worker silent
for `worker_gone_after_s` is gone: the first live worker to see it marks it so
(`mark_gone`, a compare-and-set: one acts) and dispatches again what no live worker holds
(`orphaned`). A worker declared gone that was only slow does no harm: its evaluations
are idempotent, so the same candidate evaluated twice is stored once.

A claim is a record, not a lock: any task may still evaluate a claimed candidate (a message
redelivered after a pool process died re-claims it), so no claim can hold work back.
"""

from __future__ import annotations

import datetime as dt
from collections.abc import Sequence

from sqlalchemy import delete, func, select, update
from sqlalchemy.orm import Session

from backend.db import rowcount
from backend.models import Candidate, Run, WorkerBeat
from backend.runs.state import EVALUATING, RunState

GONE_KEPT = dt.timedelta(days=1)  # rows of gone workers are deleted after this


def beat(
    session: Session, name: str, hostname: str, pid: int, concurrency: int, now: dt.datetime
) -> bool:
    """Record the worker `name` alive at `now` (its row created on its first beat); False if
    it had been declared gone meanwhile (it is alive again: a peer re-dispatched what it held,
    which it may finish too, harmlessly)."""
    row = session.get(WorkerBeat, name, with_for_update=True)
    if row is None:
        session.add(
            WorkerBeat(
                name=name,
                hostname=hostname,
                pid=pid,
                concurrency=concurrency,
                started_at=now,
                beat_at=now,
            )
        )
        return True
    was_gone = row.gone_at is not None
    row.beat_at, row.gone_at, row.concurrency = now, None, concurrency
    return not was_gone


def leave(session: Session, name: str) -> None:
    """A worker's clean shutdown: its row goes (what it held finished before it stopped)."""
    session.execute(delete(WorkerBeat).where(WorkerBeat.name == name))


def live_slots(session: Session, since: dt.datetime) -> int:
    """The pool processes of the workers that beat since `since` (0 when none did)."""
    total = session.scalar(
        select(func.coalesce(func.sum(WorkerBeat.concurrency), 0)).where(
            WorkerBeat.gone_at.is_(None), WorkerBeat.beat_at >= since
        )
    )
    return int(total or 0)


def silent(session: Session, threshold: dt.datetime, me: str) -> list[str]:
    """The workers (other than `me`) not declared gone whose last beat is before `threshold`."""
    return list(
        session.scalars(
            select(WorkerBeat.name).where(
                WorkerBeat.gone_at.is_(None),
                WorkerBeat.beat_at < threshold,
                WorkerBeat.name != me,
            )
        )
    )


def mark_gone(
    session: Session, name: str, threshold: dt.datetime, now: dt.datetime
) -> dt.datetime | None:
    """Compare-and-set: declare `name` gone if it is still silent since `threshold`; its last
    beat for exactly one of the workers asking, None for the others."""
    last = session.scalar(select(WorkerBeat.beat_at).where(WorkerBeat.name == name))
    result = session.execute(
        update(WorkerBeat)
        .where(
            WorkerBeat.name == name,
            WorkerBeat.gone_at.is_(None),
            WorkerBeat.beat_at < threshold,
        )
        .values(gone_at=now)
        .execution_options(synchronize_session=False)
    )
    return last if rowcount(result) == 1 else None


def forget_gone(session: Session, now: dt.datetime) -> None:
    """Delete the rows of workers gone for longer than GONE_KEPT."""
    session.execute(
        delete(WorkerBeat).where(
            WorkerBeat.gone_at.is_not(None), WorkerBeat.gone_at < now - GONE_KEPT
        )
    )


def claim(candidates: Sequence[Candidate], name: str) -> None:
    """Record that the worker `name` holds `candidates` (rows of an open session, read by
    `pipeline.pending`: those still without a cost)."""
    for candidate in candidates:
        candidate.claimed_by = name


def orphaned(session: Session, live_since: dt.datetime) -> dict[tuple[int, int], list[int]]:
    """The candidates of running runs' current generations without a cost that no live worker
    (one that beat since `live_since`) holds, by (run, generation), in index order: those a
    gone worker held, and those whose message a worker took and died with before claiming
    them (or that wait in the broker still: sent again, the copy that comes second finds the
    cost stored and does nothing)."""
    live = set(
        session.scalars(
            select(WorkerBeat.name).where(
                WorkerBeat.gone_at.is_(None), WorkerBeat.beat_at >= live_since
            )
        )
    )
    rows = session.execute(
        select(Candidate.run_id, Candidate.generation, Candidate.index, Candidate.claimed_by)
        .join(Run, Run.id == Candidate.run_id)
        .where(
            Run.state.in_(sorted(s.value for s in EVALUATING)),
            Candidate.generation == Run.generation,
            Candidate.cost.is_(None),
        )
        .order_by(Candidate.run_id, Candidate.generation, Candidate.index)
    ).all()
    held: dict[tuple[int, int], list[int]] = {}
    for run_id, generation, index, holder in rows:
        if holder not in live:
            held.setdefault((int(run_id), int(generation)), []).append(int(index))
    return held


def idle_since(session: Session, since: dt.datetime) -> list[int]:
    """The active runs (QUEUED, RUNNING, CANCELLING) with no progress since `since`: those a
    worker gone at `since` may have held a message of (a start, a tell, a recording)."""
    return list(
        session.scalars(
            select(Run.id)
            .where(
                Run.state.in_(
                    [RunState.QUEUED.value, RunState.RUNNING.value, RunState.CANCELLING.value]
                ),
                Run.progress_at < since,
            )
            .order_by(Run.id)
        )
    )
