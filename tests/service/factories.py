"""Runs with history written through the pipeline's own functions (what a worker would do)."""

from __future__ import annotations

import random
import statistics
from typing import Any

import pytest

from backend.db import Database
from backend.models import Run
from backend.queue import TaskQueue
from backend.runs import pipeline
from backend.runs.state import Action, transition


def grow_history(
    db: Database,
    run_id: int,
    generations: int,
    popsize: int = 4,
    seed: int = 0,
    complete: bool = False,
) -> list[float]:
    """Start the run and tell `generations` generations of random costs; returns their bests."""
    rng = random.Random(seed)
    bests = []
    with db.write() as session:
        run = session.get(Run, run_id)
        if run.state == "QUEUED":
            transition(session, run, Action.START)
        pipeline.store_checkpoint(session, run_id, 0, b"state-0")
        run.model_mjcf = "<mujoco model='test'/>"
    best_so_far = float("inf")
    for g in range(generations):
        population = [([0.1 * i], {"a": float(i), "b": float(g)}) for i in range(popsize)]
        with db.write() as session:
            pipeline.insert_candidates(session, run_id, g, population)
        for i in range(popsize):
            cost = rng.uniform(100, 1000) / (g + 1)
            evaluation = {
                "cost": cost,
                "breakdown": {"effort": cost / 2, "vel": cost / 2},
                "metrics": {"distance_m": 1.0 + i, "fall_time": None},
                "error": None,
                "wall_time_s": 0.01,
            }
            with db.write() as session:
                pipeline.record_evaluation(session, run_id, g, i, evaluation, "test-worker")
        with db.write() as session:
            run = pipeline.lock_run(session, run_id)
            rows = pipeline.pending(session, run_id, g, range(popsize))
            assert rows == []
            candidates = pipeline.candidates(session, run_id, g)
            # the optimizer's record of the generation (Optimization.tell makes it)
            costs = [c.cost for c in candidates]
            best_index = min(range(popsize), key=lambda i: (costs[i], i))
            improved = costs[best_index] < best_so_far
            best_so_far = min(best_so_far, costs[best_index])
            record = {
                "best_cost": costs[best_index],
                "median_cost": statistics.median(costs),
                "worst_cost": max(costs),
                "best_index": best_index,
            }
            summary = pipeline.summarize(candidates, record, candidates[0].created_at)
            last = complete and g == generations - 1
            pipeline.persist_generation(
                session,
                run,
                g,
                summary,
                improved=improved,
                sigma=0.3,
                run_best_cost=best_so_far,
                run_best_values={"a": 1.0},
                blob=f"state-{g + 1}".encode(),
                stop_reason="max_generations" if last else None,
                next_population=None,
            )
        bests.append(summary["best_cost"])
    return bests


class Sent:
    """Every message sent through a TaskQueue, the API's and the worker's: (name, args). Made
    with a test's monkeypatch, which undoes the capture at the test's end."""

    def __init__(self, monkeypatch: pytest.MonkeyPatch):
        self.messages: list[tuple[str, tuple[Any, ...]]] = []

        def send(_queue: TaskQueue, name: str, *args: Any) -> bool:
            self.messages.append((name, args))
            return True

        monkeypatch.setattr(TaskQueue, "send", send)

    def take(self, name: str) -> list[tuple[Any, ...]]:
        """The arguments of every message `name` sent so far, in order; taken off the list."""
        taken = [args for n, args in self.messages if n == name]
        self.messages = [m for m in self.messages if m[0] != name]
        return taken


def evaluate_and_tell(rid: int, generation: int, indices: list[int]) -> str | None:
    """`worker.runner.evaluate`, as the tasks run it; the outcome of the tell its last
    evaluation made in-process (None when it made none)."""
    from worker import runner

    outcomes: list[str] = []
    tell = runner.tell_generation

    def telling(*args: int) -> str:
        outcomes.append(tell(*args))
        return outcomes[-1]

    runner.tell_generation = telling  # type: ignore[assignment]
    try:
        runner.evaluate(rid, generation, indices)
    finally:
        runner.tell_generation = tell  # type: ignore[assignment]
    return outcomes[-1] if outcomes else None
