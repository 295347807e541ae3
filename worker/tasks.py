"""The Celery tasks: each decodes its message and calls its step in worker.runner, under the
name backend.tasknames gives it. No logic lives here.

Every task is idempotent (a redelivered or duplicated message changes nothing). A task that
meets an unavailable database (PostgreSQL restarting or failing over, SQLite locked for too
long) is retried from its start with a growing delay, jittered so that the tasks of many runs
do not all come back at once; a retry redoes only what was not committed. (Without this the
failed task's message was acknowledged and gone, and its run stood still until the watchdog
found it stale.) After the last retry the watchdog is still there.
"""

from __future__ import annotations

from typing import Any

from celery import shared_task
from sqlalchemy.exc import InterfaceError, OperationalError

from backend import tasknames
from worker import runner
from worker.runner import Watchdog, _state, watchdog_pass

__all__ = [
    "Watchdog",
    "_state",
    "advance_run",
    "deliver_webhook",
    "evaluate",
    "evaluate_batch",
    "record_best",
    "start_run",
    "tell_generation",
    "watchdog_pass",
]

DB_RETRY: dict[str, Any] = {
    "autoretry_for": (OperationalError, InterfaceError),
    "retry_backoff": 1,
    "retry_backoff_max": 30,
    "retry_jitter": True,
    "max_retries": 20,
}


@shared_task(name=tasknames.START_RUN, **DB_RETRY)
def start_run(run_id: int) -> str:
    return runner.start_run(int(run_id))


@shared_task(name=tasknames.EVALUATE, **DB_RETRY)
def evaluate(run_id: int, generation: int, indices: list[int]) -> int:
    return runner.evaluate(int(run_id), int(generation), [int(i) for i in indices])


@shared_task(name=tasknames.TELL, **DB_RETRY)
def tell_generation(run_id: int, generation: int) -> str:
    return runner.tell_generation(int(run_id), int(generation))


@shared_task(name=tasknames.ADVANCE, **DB_RETRY)
def advance_run(run_id: int) -> str:
    return runner.advance(int(run_id))


@shared_task(name=tasknames.RECORD, **DB_RETRY)
def record_best(run_id: int, generation: int) -> str:
    return runner.record_best(int(run_id), int(generation))


@shared_task(name=tasknames.DELIVER_WEBHOOK, bind=True, **DB_RETRY)
def deliver_webhook(self: Any, delivery_id: int) -> str:
    """One attempt; a failed one is retried (Celery's retry, with the countdown of the
    delivery's backoff) while the attempts the database counts last."""
    outcome = runner.deliver_webhook(int(delivery_id))
    if outcome.retry_in_s is not None:
        raise self.retry(countdown=outcome.retry_in_s, max_retries=None)
    return outcome.text


@shared_task(name=tasknames.EVALUATE_BATCH)
def evaluate_batch(config: dict[str, Any], values: list[dict[str, float]]) -> list[dict[str, Any]]:
    from worker.optimize.evaluators import evaluate_batch as body
    from worker.optimize.evaluators import warm_up

    warm_up(config)
    return body(dict(config), [dict(v) for v in values])
