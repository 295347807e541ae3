"""The run pipeline's database side, used by the worker's run steps (worker.runner); no
optimizer or simulation code here, and every query the steps need.

A generation g of a run lives in these rows:

- `checkpoints (run, g)`: the CMA-ES state before g was asked (written when g-1 was told);
- `candidates (run, g, i)`: the population CMA-ES asked, cost NULL until evaluated;
- `generations (run, g)`: written once, when g is told, with checkpoint g+1 and the
  candidates of g+1 in the same transaction.

A staged run numbers its generations across its stages (0, 1, … over the whole run); the
run row holds its current stage and the generation each stage began with (`stage_of`), and
each told generation row its stage. The generation that ends a stage (not the last) is
persisted with the next stage's fresh checkpoint and first population, the recording of the
ending stage's best and the run's entry into the next stage (`backend.runs.state
.enter_stage`), in one transaction: a worker killed on either side of it finds either the old
stage's last generation untold or the new stage's first one stored.

Every write is idempotent: a cost is set only while it is NULL, a generation or checkpoint row
is unique. The join of a generation is a query (`missing`), not a counter. The checkpoint holds
the optimizer's state only; the generations' history is the `generations` table.

The recording policy is here too (`recording_due`): the best gait is re-simulated with
recording on when it improved, at most every `record_every_s` seconds (an improvement inside
that window is deferred to the first generation told after it, never dropped), and always at
the end: a completed run's
final best is stored with the generation that ends it, before its terminal state event
(`persist_generation`'s `final_recording`), a failed run's by `fail`, and a cancelled run's by
`finish_cancel`, which ends its CANCELLING state in the transaction that stores it.
"""

from __future__ import annotations

import datetime as dt
import gzip
import json
from collections.abc import Sequence
from typing import Any

from sqlalchemy import delete, func, select, update
from sqlalchemy.orm import Session

from backend.db import rowcount
from backend.events.store import append_event
from backend.models import Candidate, Checkpoint, Generation, Recording, Run, utcnow
from backend.runs.repository import candidates as candidates  # a generation's, in order
from backend.runs.schemas import generation_event
from backend.runs.state import EVALUATING, Action, RunState, enter_stage, transition

CHECKPOINTS_KEPT = 2


def lock_run(session: Session, run_id: int) -> Run | None:
    """The run, row-locked until commit on PostgreSQL (SQLite's write transaction is the lock)."""
    return session.get(Run, run_id, with_for_update={"of": Run}, populate_existing=True)


def stage_of(run: Run, generation: int) -> int:
    """The stage of the run's `generation` (told, or the one being evaluated)."""
    starts = list(run.stage_starts or [0])
    return max(i for i, start in enumerate(starts) if start <= generation or i == 0)


def checkpoint(session: Session, run_id: int, generation: int) -> bytes | None:
    return session.scalar(
        select(Checkpoint.blob).where(
            Checkpoint.run_id == run_id, Checkpoint.generation == generation
        )
    )


def has_checkpoint(session: Session, run_id: int, generation: int) -> bool:
    return (
        session.scalar(
            select(Checkpoint.id).where(
                Checkpoint.run_id == run_id, Checkpoint.generation == generation
            )
        )
        is not None
    )


def has_started(session: Session, run_id: int) -> bool:
    """Whether the run's optimization was created (some checkpoint exists; old ones are pruned)."""
    return (
        session.scalar(select(Checkpoint.id).where(Checkpoint.run_id == run_id).limit(1))
        is not None
    )


def store_checkpoint(session: Session, run_id: int, generation: int, blob: bytes) -> None:
    session.add(Checkpoint(run_id=run_id, generation=generation, blob=blob))
    session.execute(
        delete(Checkpoint).where(
            Checkpoint.run_id == run_id, Checkpoint.generation <= generation - CHECKPOINTS_KEPT
        )
    )


def has_candidates(session: Session, run_id: int, generation: int) -> bool:
    return (
        session.scalar(
            select(Candidate.id)
            .where(Candidate.run_id == run_id, Candidate.generation == generation)
            .limit(1)
        )
        is not None
    )


def insert_candidates(
    session: Session,
    run_id: int,
    generation: int,
    population: Sequence[tuple[list[float], dict[str, float]]],
) -> bool:
    """Store the asked population of a generation once; False if it was there already."""
    if has_candidates(session, run_id, generation):
        return False
    now = utcnow()
    session.add_all(
        Candidate(run_id=run_id, generation=generation, index=i, z=z, values=values, created_at=now)
        for i, (z, values) in enumerate(population)
    )
    session.execute(update(Run).where(Run.id == run_id).values(progress_at=now))
    return True


def pending(
    session: Session, run_id: int, generation: int, indices: Sequence[int]
) -> list[Candidate]:
    """The candidates among `indices` still without a cost."""
    return list(
        session.scalars(
            select(Candidate)
            .where(
                Candidate.run_id == run_id,
                Candidate.generation == generation,
                Candidate.index.in_(list(indices)),
                Candidate.cost.is_(None),
            )
            .order_by(Candidate.index)
        )
    )


def missing(session: Session, run_id: int, generation: int) -> list[int]:
    """Indices of the generation's candidates still without a cost."""
    return list(
        session.scalars(
            select(Candidate.index)
            .where(
                Candidate.run_id == run_id,
                Candidate.generation == generation,
                Candidate.cost.is_(None),
            )
            .order_by(Candidate.index)
        )
    )


def record_evaluation(
    session: Session,
    run_id: int,
    generation: int,
    index: int,
    evaluation: dict[str, Any],
    worker: str,
) -> bool:
    """Set a candidate's cost unless it has one; True if this call set it."""
    now = utcnow()
    result = session.execute(
        update(Candidate)
        .where(
            Candidate.run_id == run_id,
            Candidate.generation == generation,
            Candidate.index == index,
            Candidate.cost.is_(None),
        )
        .values(
            cost=float(evaluation["cost"]),
            breakdown=evaluation.get("breakdown") or {},
            metrics=evaluation.get("metrics") or {},
            error=evaluation.get("error"),
            wall_time_s=evaluation.get("wall_time_s"),
            worker=worker,
            evaluated_at=now,
            claimed_by=None,
        )
        .execution_options(synchronize_session=False)
    )
    if rowcount(result) != 1:
        return False
    session.execute(
        update(Run)
        .where(Run.id == run_id)
        .values(evaluations=Run.evaluations + 1, progress_at=now)
        .execution_options(synchronize_session=False)
    )
    return True


def is_told(session: Session, run_id: int, generation: int) -> bool:
    return (
        session.scalar(
            select(Generation.id).where(Generation.run_id == run_id, Generation.index == generation)
        )
        is not None
    )


def elapsed_s(session: Session, run_id: int) -> float:
    """Wall time spent in told generations (the run's time budget counts this)."""
    return float(
        session.scalar(
            select(func.coalesce(func.sum(Generation.wall_time_s), 0.0)).where(
                Generation.run_id == run_id
            )
        )
        or 0.0
    )


def summarize(
    candidates: Sequence[Candidate], record: dict[str, Any], now: dt.datetime
) -> dict[str, Any]:
    """A told generation's row values: the optimizer's record of it (`Optimization.tell`'s
    best, median and worst cost and the best's position, computed there and only there) with
    what the database knows (the best candidate's terms and worker, the wall time from the
    first candidate stored to `now`)."""
    best = candidates[int(record["best_index"])]
    started = min(c.created_at for c in candidates)
    return {
        "best_cost": float(record["best_cost"]),
        "median_cost": float(record["median_cost"]),
        "worst_cost": float(record["worst_cost"]),
        "best_index": best.index,
        "best_breakdown": best.breakdown or {},
        "best_metrics": best.metrics or {},
        "wall_time_s": max(0.0, (now - started).total_seconds()),
        "worker": best.worker,
    }


def persist_generation(
    session: Session,
    run: Run,
    generation: int,
    summary: dict[str, Any],
    *,
    improved: bool,
    sigma: float | None,
    run_best_cost: float,
    run_best_values: dict[str, float],
    blob: bytes,
    stop_reason: str | None,
    next_population: Sequence[tuple[list[float], dict[str, float]]] | None,
    final_recording: dict[str, Any] | None = None,
    recordings_kept: int = 3,
    stage: int = 0,
    next_stage: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """Write a told generation, its checkpoint, the run's progress and the next population.

    `stage`: the stage the generation belongs to. `next_stage` ({stage, name, reason}), when
    the generation ends its stage and the run goes on: `blob` and `next_population` are the
    next stage's, `final_recording` the ending stage's best gait (stored with this
    generation), and the run enters that stage with generation + 1.

    `improved`: whether the run's best improved in this generation (the optimizer's record
    says). `final_recording` ({generation, cost, document}), when the run ends here: the
    recording of its best gait, stored after the generation's event and before the terminal
    state event, so that a stream (which ends with that event) delivers it. Returns what
    happened: `improved`, `completed`, `dispatched` (the next generation's candidates were
    stored), `recorded` (the final recording was stored by this call), `stage_entered` (the
    run entered its next stage).
    """
    now = utcnow()
    row = Generation(
        run_id=run.id,
        index=generation,
        stage=stage,
        sigma=sigma,
        run_best_cost=run_best_cost,
        created_at=now,
        **summary,
    )
    session.add(row)
    store_checkpoint(session, run.id, generation + 1, blob)
    run.generation = generation + 1
    if improved:
        run.best_cost = run_best_cost
        run.best_values = run_best_values
        run.best_generation = generation
        run.best_metrics = summary.get("best_metrics") or {}
    run.progress_at = now
    run.updated_at = now
    session.flush()
    payload = generation_event(run, row)
    append_event(session, run.id, "generation", payload)
    outcome = {
        "improved": improved,
        "completed": False,
        "dispatched": False,
        "recorded": False,
        "stage_entered": False,
    }
    ends = stop_reason is not None or next_stage is not None
    if (
        ends
        and final_recording is not None
        and not has_recording(session, run.id, int(final_recording["generation"]))
    ):
        store_recording(
            session,
            run.id,
            int(final_recording["generation"]),
            float(final_recording["cost"]),
            final_recording["document"],
            recordings_kept,
        )
        outcome["recorded"] = True
    if stop_reason is not None:
        transition(session, run, Action.COMPLETE, stop_reason=stop_reason)
        outcome["completed"] = True
        return outcome
    if next_stage is not None:
        enter_stage(
            session,
            run,
            int(next_stage["stage"]),
            generation + 1,
            name=str(next_stage["name"]),
            reason=str(next_stage["reason"]),
        )
        outcome["stage_entered"] = True
    if run.state == RunState.RUNNING.value and next_population is not None:
        outcome["dispatched"] = insert_candidates(session, run.id, generation + 1, next_population)
    return outcome


def fail(
    session: Session,
    run_id: int,
    error: str,
    *,
    final_recording: dict[str, Any] | None = None,
    recordings_kept: int = 3,
) -> None:
    """The run FAILED; with `final_recording` (as `persist_generation` takes it), its best
    gait's recording is stored first, before the terminal state event."""
    run = lock_run(session, run_id)
    if run is not None and run.state in {RunState.QUEUED.value, *EVALUATING}:
        _store_final(session, run_id, final_recording, recordings_kept)
        transition(session, run, Action.FAIL, error=error)


def _store_final(
    session: Session, run_id: int, final_recording: dict[str, Any] | None, recordings_kept: int
) -> None:
    """Store a run's final recording (as `persist_generation` takes it) unless it is there."""
    if final_recording is None:
        return
    generation = int(final_recording["generation"])
    if not has_recording(session, run_id, generation):
        store_recording(
            session,
            run_id,
            generation,
            float(final_recording["cost"]),
            final_recording["document"],
            recordings_kept,
        )


def finish_cancel(
    session: Session,
    run_id: int,
    *,
    final_recording: dict[str, Any] | None = None,
    recordings_kept: int = 3,
) -> bool:
    """A CANCELLING run becomes CANCELLED; with `final_recording` (as `persist_generation`
    takes it), its best gait's recording is stored first, before the terminal state event.
    False when the run is no longer CANCELLING (another worker ended the cancel)."""
    run = lock_run(session, run_id)
    if run is None or run.state != RunState.CANCELLING.value:
        return False
    _store_final(session, run_id, final_recording, recordings_kept)
    transition(session, run, Action.FINISH_CANCEL)
    return True


def has_recording(session: Session, run_id: int, generation: int) -> bool:
    return (
        session.scalar(
            select(Recording.id).where(
                Recording.run_id == run_id, Recording.generation == generation
            )
        )
        is not None
    )


def store_recording(
    session: Session, run_id: int, generation: int, cost: float, document: dict[str, Any], kept: int
) -> None:
    data = gzip.compress(json.dumps(document, allow_nan=False).encode(), compresslevel=6)
    session.add(Recording(run_id=run_id, generation=generation, cost=cost, data=data))
    session.flush()
    old = session.scalars(
        select(Recording.id)
        .where(Recording.run_id == run_id)
        .order_by(Recording.generation.desc())
        .offset(max(1, kept))
    ).all()
    if old:
        session.execute(delete(Recording).where(Recording.id.in_(old)))
    run = session.get(Run, run_id)
    human = document.get("human")
    if run is not None and human and run.best_generation == generation:
        # the best gait's human-likeness figures come with its recording (an evaluation keeps
        # no trajectories to compute them from): the API's best metrics carry them from now on
        run.best_metrics = {**(run.best_metrics or {}), "human": human}
    append_event(
        session, run_id, "recording", {"run_id": run_id, "generation": generation, "cost": cost}
    )


def stale_runs(session: Session, threshold: dt.datetime) -> list[int]:
    return list(
        session.scalars(
            select(Run.id).where(
                Run.state.in_(
                    [RunState.QUEUED.value, RunState.RUNNING.value, RunState.CANCELLING.value]
                ),
                Run.progress_at < threshold,
                (Run.watchdog_at.is_(None)) | (Run.watchdog_at < threshold),
            )
        )
    )


def claim_stale(session: Session, run_id: int, threshold: dt.datetime) -> bool:
    """Compare-and-set: True for exactly one of several watchdogs looking at the same run."""
    result = session.execute(
        update(Run)
        .where(
            Run.id == run_id,
            Run.progress_at < threshold,
            (Run.watchdog_at.is_(None)) | (Run.watchdog_at < threshold),
        )
        .values(watchdog_at=utcnow())
        .execution_options(synchronize_session=False)
    )
    return rowcount(result) == 1


def release_claim(session: Session, run_id: int) -> None:
    """Undo `claim_stale` (the watchdog could not act): the next pass may claim the run again."""
    session.execute(
        update(Run)
        .where(Run.id == run_id)
        .values(watchdog_at=None)
        .execution_options(synchronize_session=False)
    )


def latest_recording_document(session: Session, run_id: int) -> dict[str, Any] | None:
    """The run's latest recording, decoded (None when it has none)."""
    data = session.scalar(
        select(Recording.data)
        .where(Recording.run_id == run_id)
        .order_by(Recording.generation.desc())
        .limit(1)
    )
    return json.loads(gzip.decompress(data)) if data is not None else None


def store_source_recording(session: Session, run_id: int, document: dict[str, Any]) -> None:
    """The gait a warm-started run started from, recorded (its `source` says which); kept once."""
    run = session.get(Run, run_id)
    if run is not None and run.source_recording is None:
        data = json.dumps(document, allow_nan=False).encode()
        run.source_recording = gzip.compress(data, compresslevel=6)


def generation_row(session: Session, run_id: int, generation: int) -> Generation | None:
    return session.scalar(
        select(Generation).where(Generation.run_id == run_id, Generation.index == generation)
    )


def candidate_query(run_id: int, generation: int, index: int) -> Any:
    return select(Candidate).where(
        Candidate.run_id == run_id, Candidate.generation == generation, Candidate.index == index
    )


def run_state(session: Session, run_id: int) -> str | None:
    return session.scalar(select(Run.state).where(Run.id == run_id))


def recording_due(
    session: Session, run: Run, outcome: dict[str, Any], every_s: float, now: dt.datetime
) -> int | None:
    """The generation whose best gait to record after `persist_generation`'s `outcome`, or None.

    A recording is one more rollout (the evaluations keep no trajectories), so while a run goes
    its best gait is recorded at most every `every_s` seconds. An improvement inside that
    window is not dropped but deferred: every told generation looks again, so the first one
    told after the window's end records the run's best (the latest improvement). No message
    waits in the broker for the window to end; one that is asked for opens the window as a
    stored one does (`record_sent_at`), so that the generations told while it is recorded do
    not ask again, and one that is lost is asked for again after the window. A completed run's final best is recorded by the step that completes it
    (`persist_generation`'s `final_recording`); what is left here is a final best that step
    could not record.
    """
    generation = run.best_generation
    if generation is None or has_recording(session, run.id, generation):
        return None
    if outcome["completed"] or outcome.get("stage_entered"):
        return generation
    last = session.scalar(select(func.max(Recording.created_at)).where(Recording.run_id == run.id))
    # a recording asked for and not stored yet (it takes a rollout) opens the window too:
    # the generations told meanwhile do not ask again (one that was lost is asked for again
    # once the window is over)
    if run.record_sent_at is not None and (last is None or run.record_sent_at > last):
        last = run.record_sent_at
    if last is None or now - last >= dt.timedelta(seconds=every_s):
        run.record_sent_at = now
        return generation
    return None


def unrecorded_best(session: Session, run_id: int) -> int | None:
    """The run's best generation when it has no recording yet, else None."""
    generation = session.scalar(select(Run.best_generation).where(Run.id == run_id))
    if generation is None or has_recording(session, run_id, generation):
        return None
    return int(generation)


def best_of_run(
    session: Session, run_id: int, *, unrecorded: bool = False
) -> tuple[int, dict[str, float]] | None:
    """The run's best generation so far and its best candidate's values, or None (no
    generation told yet; with `unrecorded`, also when that best is recorded already)."""
    generation = session.scalar(select(Run.best_generation).where(Run.id == run_id))
    if generation is None or (unrecorded and has_recording(session, run_id, generation)):
        return None
    best = best_candidate(session, run_id, generation)
    if best is None:
        return None
    return int(generation), dict(best.values)


def best_candidate(session: Session, run_id: int, generation: int) -> Candidate | None:
    """The best candidate of a told generation."""
    row = generation_row(session, run_id, generation)
    if row is None:
        return None
    return session.scalar(candidate_query(run_id, generation, row.best_index))
