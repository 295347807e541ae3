"""A candidate whose simulation fails gets a finite penalty, and its run goes on to complete:
the worker's own tasks, run in this process on a real database, with one candidate the
simulation refuses (a value far outside its bounds, as a diverging rollout would be)."""

from __future__ import annotations

import math

import pytest
from sqlalchemy import select

from backend.models import Candidate, Generation, Run

from .conftest import SMALL_RUN

tasks = pytest.importorskip("worker.tasks")
pytest.importorskip("worker.optimize")


@pytest.mark.parametrize("database_url", ["sqlite"], indirect=True)
def test_a_failing_candidate_costs_a_finite_penalty_and_the_run_completes(
    client, users, db, settings, monkeypatch
) -> None:  # type: ignore[no-untyped-def]
    from worker.optimize.evaluate import penalty_cost

    # this test's own process state: no database or queue left from another test's settings
    runner = pytest.importorskip("worker.runner")
    monkeypatch.setattr(
        runner, "_state", {"settings": settings.model_copy(update={"warm_up": False})}
    )
    run = client.post(
        "/api/runs", json={**SMALL_RUN, "generations": 2, "duration": 0.3}, headers=users.ana
    ).json()
    rid = run["id"]
    assert tasks.start_run(rid) == "started"
    with db.write() as session:
        bad = session.scalar(select(Candidate).where(Candidate.run_id == rid, Candidate.index == 0))
        bad.values = {**bad.values, "G_SOL": 1e9}
    for generation in range(2):
        assert tasks.evaluate(rid, generation, [0, 1, 2, 3]) == 4
        tasks.tell_generation(rid, generation)
    with db.read() as session:
        failed = session.scalar(
            select(Candidate).where(
                Candidate.run_id == rid, Candidate.generation == 0, Candidate.index == 0
            )
        )
        first = session.scalar(
            select(Generation).where(Generation.run_id == rid, Generation.index == 0)
        )
        final = session.get(Run, rid)
    assert failed.cost == penalty_cost(0.3) and math.isfinite(failed.cost)
    assert "G_SOL" in failed.error
    assert first.worst_cost == failed.cost and first.best_cost < failed.cost
    assert final.state == "COMPLETED" and final.error is None
    assert final.best_cost is not None and final.best_cost < failed.cost
