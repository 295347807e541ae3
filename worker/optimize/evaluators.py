"""Evaluators: how a population's rollouts happen. One interface, three ways.

``evaluate(config, list_of_values) -> list[Evaluation]`` (in order, one per candidate, never
raising for a bad candidate):

- ``InProcessEvaluator``: one after another in this process.
- ``ProcessPoolEvaluator(workers=N)``: N local processes (all cores by default), started with
  the 'spawn' context (safe with MuJoCo and numba), each warming the simulation once (the
  compiled model and numba functions) in its initializer, then kept for the next generations.
- ``CeleryEvaluator(app)``: Celery tasks named ``gaitlab.evaluate_batch``.

The Celery task contract (the service registers it; this module does not import the service):

    name      "gaitlab.evaluate_batch"   (EVALUATE_BATCH_TASK)
    args      (config_dict, list_of_values)   config_to_dict(SimConfig), [{param: value}, ...]
    returns   list[dict]   Evaluation.to_dict() of each candidate, in order

``evaluate_batch`` below is that task's body, ready to wrap:
``@app.task(name=EVALUATE_BATCH_TASK)\\ndef evaluate_batch_task(c, v): return evaluate_batch(c, v)``.
"""

from __future__ import annotations

import logging
import multiprocessing
import os
import signal
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import Future, ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from typing import Any, Protocol, runtime_checkable

from worker.optimize.evaluate import Evaluation, evaluate_candidate
from worker.optimize.simconfig import ConfigLike, config_duration, config_to_dict, replace_config

logger = logging.getLogger("gaitlab.optimize")

EVALUATE_BATCH_TASK = "gaitlab.evaluate_batch"
WARMUP_DURATION_S = 0.05


@runtime_checkable
class Evaluator(Protocol):
    """Computes the costs of a population; see the module docstring."""

    def evaluate(
        self, config: ConfigLike, values: Sequence[Mapping[str, float]]
    ) -> list[Evaluation]: ...

    def close(self) -> None: ...


def evaluate_batch(
    config_dict: Mapping[str, Any], values: Sequence[Mapping[str, float]]
) -> list[dict[str, Any]]:
    """The body of the ``gaitlab.evaluate_batch`` task: JSON in, JSON out."""
    return [evaluate_candidate(dict(config_dict), dict(v)).to_dict() for v in values]


class _EvaluatorBase:
    def close(self) -> None:
        """Release processes or connections (nothing for most evaluators)."""

    def __enter__(self) -> Any:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class InProcessEvaluator(_EvaluatorBase):
    """Rollouts one after another in the calling process."""

    workers = 1

    def evaluate(
        self, config: ConfigLike, values: Sequence[Mapping[str, float]]
    ) -> list[Evaluation]:
        return [evaluate_candidate(config, v) for v in values]


# ---------------------------------------------------------------------- process pool
_WARMED: set[str] = set()


def warm_up(config_dict: Mapping[str, Any]) -> None:
    """Compile what the simulation compiles (model, numba functions) with a short rollout.

    Runs once per process and configuration; a failure here is logged, never raised (the real
    evaluation will then report it per candidate).
    """
    key = repr(sorted(config_dict.items()))
    if key in _WARMED:
        return
    _WARMED.add(key)
    try:
        from worker.sim import param_space

        short = replace_config(dict(config_dict), duration=WARMUP_DURATION_S, record=False)
        evaluate_candidate(short, dict(param_space(short).initial))
    except Exception as exc:  # warming is an optimisation only
        logger.warning("warm-up failed: %s: %s", type(exc).__name__, exc)


def _pool_initializer(config_dict: Mapping[str, Any] | None) -> None:
    # Ctrl-C is the parent's to handle: it stops the run between generations, while a child
    # killed mid-rollout would turn its candidates into penalties.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    # One rollout thread per process: the pool is the parallelism.
    for variable in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ.setdefault(variable, "1")
    if config_dict is not None:
        warm_up(config_dict)


def _pool_evaluate(config_dict: dict[str, Any], values: dict[str, float]) -> Evaluation:
    warm_up(config_dict)
    return evaluate_candidate(config_dict, values)


PoolFunction = Callable[[dict[str, Any], dict[str, float]], Evaluation]


class ProcessPoolEvaluator(_EvaluatorBase):
    """Rollouts spread over ``workers`` local processes (all cores by default).

    The processes start on the first ``evaluate`` (or ``start``) and stay for later calls;
    ``close()`` (or ``with``) stops them. If a process dies (a crash in native code), the pool
    is restarted and the candidates it took down are tried again one at a time; a candidate
    that kills its process on its own gets the penalty cost. ``function`` is what runs in the processes
    (``evaluate_candidate`` after a warm-up unless given).
    """

    def __init__(
        self,
        workers: int | None = None,
        context: str = "spawn",
        function: PoolFunction | None = None,
    ) -> None:
        if workers is not None and (not isinstance(workers, int) or workers < 1):
            raise ValueError(f"workers: must be an integer >= 1, got {workers!r}")
        self.workers = workers or os.cpu_count() or 1
        self._context = multiprocessing.get_context(context)
        self._function: PoolFunction = function or _pool_evaluate
        self._executor: ProcessPoolExecutor | None = None
        self.restarts = 0

    def start(self, config: ConfigLike | None = None) -> None:
        """Start the processes now, warming each for ``config``."""
        if self._executor is None:
            warm = config is not None and self._function is _pool_evaluate
            config_dict = config_to_dict(config) if warm else None
            self._executor = ProcessPoolExecutor(
                max_workers=self.workers,
                mp_context=self._context,
                initializer=_pool_initializer,
                initargs=(config_dict,),
            )

    def _run(
        self, config_dict: dict[str, Any], values: list[dict[str, float]], indices: list[int]
    ) -> tuple[dict[int, Evaluation], dict[int, str]]:
        """Evaluate ``values[i]`` for i in indices: results, and the indices lost to a crash."""
        self.start(config_dict)
        assert self._executor is not None
        futures: dict[int, Future[Evaluation]] = {}
        lost: dict[int, str] = {}
        for i in indices:
            try:
                futures[i] = self._executor.submit(self._function, config_dict, values[i])
            except BrokenProcessPool as exc:
                lost[i] = f"worker process died: {exc}"
        done: dict[int, Evaluation] = {}
        duration = config_duration(config_dict)
        for i, future in futures.items():
            try:
                done[i] = future.result()
            except BrokenProcessPool as exc:
                lost[i] = f"worker process died: {exc}"
            except Exception as exc:  # pickling errors and the like
                done[i] = Evaluation.failure(f"{type(exc).__name__}: {exc}", duration)
        if lost:
            logger.warning("a pool process died; restarting the pool")
            self.close()
            self.restarts += 1
        return done, lost

    def evaluate(
        self, config: ConfigLike, values: Sequence[Mapping[str, float]]
    ) -> list[Evaluation]:
        config_dict = config_to_dict(config)
        candidates = [dict(v) for v in values]
        done, lost = self._run(config_dict, candidates, list(range(len(candidates))))
        # A crash takes every candidate in flight down with it: try those again one at a
        # time in a fresh pool, so that only a candidate that crashes by itself is penalised.
        duration = config_duration(config_dict)
        for i in sorted(lost):
            retried, lost_again = self._run(config_dict, candidates, [i])
            done.update(retried)
            if i in lost_again:
                done[i] = Evaluation.failure(lost_again[i], duration)
        return [done[i] for i in range(len(candidates))]

    def close(self) -> None:
        if self._executor is not None:
            self._executor.shutdown(wait=True, cancel_futures=True)
            self._executor = None


# ---------------------------------------------------------------------- Celery
class CeleryEvaluator(_EvaluatorBase):
    """Rollouts as ``gaitlab.evaluate_batch`` tasks on a Celery app's workers.

    The population is cut into batches of ``batch_size`` candidates, one task each, sent with
    ``app.send_task`` (so this module needs only the task's name, not the service's code) and
    gathered in order. A task that fails or times out gives its candidates the penalty cost.
    Call it from a driver process, not from inside a Celery task (Celery forbids waiting on
    tasks there; the service joins generations through its database instead).
    """

    def __init__(
        self,
        app: Any,
        *,
        batch_size: int = 1,
        queue: str | None = None,
        timeout_s: float | None = None,
        task_name: str = EVALUATE_BATCH_TASK,
    ) -> None:
        if not isinstance(batch_size, int) or batch_size < 1:
            raise ValueError(f"batch_size: must be an integer >= 1, got {batch_size!r}")
        self.app = app
        self.batch_size = batch_size
        self.queue = queue
        self.timeout_s = timeout_s
        self.task_name = task_name

    def evaluate(
        self, config: ConfigLike, values: Sequence[Mapping[str, float]]
    ) -> list[Evaluation]:
        config_dict = config_to_dict(config)
        duration = config_duration(config_dict)
        batches = [
            [dict(v) for v in values[i : i + self.batch_size]]
            for i in range(0, len(values), self.batch_size)
        ]
        options: dict[str, Any] = {} if self.queue is None else {"queue": self.queue}
        handles = [
            self.app.send_task(self.task_name, args=(config_dict, batch), **options)
            for batch in batches
        ]
        results: list[Evaluation] = []
        for batch, handle in zip(batches, handles, strict=True):
            try:
                payload = handle.get(timeout=self.timeout_s)
                if not isinstance(payload, list) or len(payload) != len(batch):
                    raise ValueError(
                        f"task returned {type(payload).__name__} "
                        f"of {len(payload) if isinstance(payload, list) else '?'} results "
                        f"for {len(batch)} candidates"
                    )
                results.extend(Evaluation.from_dict(item) for item in payload)
            except Exception as exc:
                reason = f"{self.task_name} failed: {type(exc).__name__}: {exc}"
                logger.warning("%s", reason)
                results.extend(Evaluation.failure(reason, duration) for _ in batch)
        return results
