"""What the end-to-end and fault tests check in the database: nothing lost, nothing twice."""

from __future__ import annotations

from sqlalchemy import func, select

from backend.db import Database
from backend.models import Candidate, Generation, Run


def told(db: Database, run_id: int) -> list[int]:
    """The generation numbers persisted for the run, repeats included."""
    with db.read() as session:
        return list(
            session.scalars(
                select(Generation.index)
                .where(Generation.run_id == run_id)
                .order_by(Generation.index)
            )
        )


def assert_complete_history(db: Database, run_id: int, generations: int, popsize: int) -> None:
    """Generations 0..N-1 each exactly once, every candidate of each evaluated, and no cost
    counted twice."""
    assert told(db, run_id) == list(range(generations))
    with db.read() as session:
        rows = session.execute(
            select(Candidate.generation, func.count(), func.count(Candidate.cost))
            .where(Candidate.run_id == run_id)
            .group_by(Candidate.generation)
            .order_by(Candidate.generation)
        ).all()
        run = session.get(Run, run_id)
        evaluations = run.evaluations if run is not None else None
    assert [tuple(r) for r in rows] == [(g, popsize, popsize) for g in range(generations)]
    assert evaluations == generations * popsize
