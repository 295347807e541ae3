"""The workers' Celery application: the configuration of backend.broker, the tasks of
worker.tasks, and the worker process's signals (priority, warm-up, watchdog, log redaction).

Reliability settings (backend.broker): late acks with prefetch 1 (a message is acknowledged only
after its task finished, and a worker holds one message at a time), requeue when a pool process
dies, a hard time limit per task, and worker processes recycled after a number of tasks. No
result backend is needed by the run pipeline (its results go to the database); the stateless
`evaluate_batch` task uses one when `GAITLAB_RESULT_BACKEND` is set.
"""

from __future__ import annotations

import os

from celery.signals import (
    after_setup_logger,
    after_setup_task_logger,
    worker_init,
    worker_process_init,
    worker_ready,
    worker_shutdown,
)
from celery.utils.log import get_logger

from backend.broker import FilesystemTransport, make_celery
from backend.settings import get_settings

__all__ = ["FilesystemTransport", "app", "make_celery"]

# One BLAS thread per process, set before numpy loads (the task modules import it): the pool is
# the parallelism, and a threaded eigendecomposition in a tell waits for cores the rollouts
# hold (CMA-ES's 65 × 65 `eigh` took 70 ms instead of 1 ms on two busy cores).
for _variable in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_variable, "1")

TASK_MODULES = ("worker.tasks",)

app = make_celery(include=TASK_MODULES)


_watchdogs: list[object] = []
log = get_logger("gaitlab.worker")


@worker_init.connect
def _lower_priority(**_kwargs: object) -> None:
    """Run the worker (and the pool it forks, which inherits it) at GAITLAB_WORKER_NICE.

    Simulating is throughput work and answering the API latency work; where both share the
    cores, the API's requests and event streams should not queue behind a rollout. A worker
    alone on its machine loses nothing: niceness only matters when something else wants the
    CPU. The priority is only ever lowered (raising it needs privileges)."""
    target = get_settings().worker_nice
    try:
        current = os.getpriority(os.PRIO_PROCESS, 0)
        if target > current:
            os.setpriority(os.PRIO_PROCESS, 0, target)
    except OSError as exc:
        log.warning("could not lower the worker's priority: %s", exc)


@worker_init.connect
def _warm_up(**_kwargs: object) -> None:
    """Import the science and compile the simulation (numba, the models) once in the parent,
    before the pool forks: every pool process, and every recycled one, then starts warm."""
    if not get_settings().warm_up:
        return
    try:
        import time

        import worker.tasks  # noqa: F401  (and with it nothing yet: the imports below)
        from worker.optimize import Optimization  # noqa: F401
        from worker.optimize.evaluators import warm_up
        from worker.optimize.simconfig import config_to_dict
        from worker.sim import PRESETS

        start = time.perf_counter()
        for name in ("walk-1.25", "planar-walk-1.25"):
            warm_up(config_to_dict(PRESETS[name].config))
        log.info("simulation compiled in %.1f s", time.perf_counter() - start)
    except Exception as exc:  # an optimisation only; the tasks will report real failures
        log.warning("warm-up failed: %s: %s", type(exc).__name__, exc)


def _prepare_for_threads() -> None:
    """Import and create, in the worker's main thread, everything the watchdog thread would
    otherwise import or create lazily: the database engines with their dialect and driver (a
    first connection and the watchdog's own query) and the task queue's broker connection.

    The pool forks replacement processes while that thread runs. A child forked while another
    thread is in the middle of an import inherits that module's import lock held by a thread
    it does not have, and blocks for ever on its first import of that module (its first
    database use): one pool slot lost, and a warm shutdown that hangs on it."""
    import datetime as dt

    from backend.models import utcnow
    from backend.runs import pipeline
    from worker import runner

    database = runner.db()
    try:
        for engine in {database.engine, database.write_engine}:
            with engine.connect() as connection:
                connection.exec_driver_sql("SELECT 1")
        with database.read() as session:
            pipeline.stale_runs(session, utcnow() - dt.timedelta(days=1))
    except Exception as exc:  # the database is away: the watchdog's passes will say so
        log.warning("could not reach the database before starting the watchdog: %s", exc)
    celery = runner.queue().celery
    try:
        with celery.connection_for_write() as connection:
            connection.ensure_connection(max_retries=1)
            celery.amqp.producer_pool  # noqa: B018  (created now, not in the thread)
    except Exception as exc:
        log.warning("could not reach the broker before starting the watchdog: %s", exc)


@worker_process_init.connect
def _forget_inherited_connections(**_kwargs: object) -> None:
    """A new pool process holds its parent's pooled database connections: forget them (never
    use or close them), so that it opens its own."""
    from backend.db import dispose_inherited

    dispose_inherited()


@worker_init.connect
def _become_worker(sender: object = None, **_kwargs: object) -> None:
    """Name this worker before its pool forks, so that the pool's processes claim their
    candidates under the name its heartbeat carries (worker.runner.become_worker)."""
    from worker import runner

    runner.become_worker(int(getattr(sender, "concurrency", None) or os.cpu_count() or 1))


@worker_ready.connect
def _start_watchdog(sender: object = None, **_kwargs: object) -> None:
    """Each worker process (the parent of the pool) runs a watchdog thread (its heartbeat, the
    re-dispatch of a gone worker's work, the stale runs), started once everything it uses is
    imported and created (`_prepare_for_threads`)."""
    settings = get_settings()
    if settings.watchdog_interval_s > 0 or settings.heartbeat_interval_s > 0:
        from worker.runner import Watchdog

        _prepare_for_threads()
        watchdog = Watchdog(settings.watchdog_interval_s, settings.heartbeat_interval_s)
        watchdog.start()
        _watchdogs.append(watchdog)


@worker_shutdown.connect
def _stop_watchdog(**_kwargs: object) -> None:
    for watchdog in _watchdogs:
        watchdog.stop()  # type: ignore[attr-defined]
    if _watchdogs:
        from worker import runner

        try:
            runner.leave()  # a clean stop: no peer re-dispatches what this worker finished
        except Exception as exc:
            log.warning("could not sign the worker off: %s", exc)


@after_setup_logger.connect
@after_setup_task_logger.connect
def _redact_logs(logger: object = None, **_kwargs: object) -> None:
    """No token or URL password in the worker's log lines (backend.kit.redact)."""
    from backend.kit import redact

    redact.install(handlers=True)
    for handler in getattr(logger, "handlers", []):
        if redact.FILTER not in handler.filters:
            handler.addFilter(redact.FILTER)
