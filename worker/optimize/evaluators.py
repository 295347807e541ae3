"""Evaluators: how a population's rollouts happen. One interface, three ways.

``evaluate(config, list_of_values) -> list[Evaluation]`` (in order, one per candidate, never
raising for a bad candidate):

- ``InProcessEvaluator``: one after another in this process.
- ``ProcessPoolEvaluator(workers=N)``: N local processes (all cores by default, a
  ``pebble.ProcessPool``), started with the 'spawn' context (safe with MuJoCo and numba), each
  warming the simulation once (the compiled model and numba functions) in its initializer,
  then kept for the next generations; one task per candidate, with a timeout.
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
import math
import multiprocessing
import os
import signal
from collections.abc import Callable, Mapping, Sequence
from typing import Any, Protocol, runtime_checkable

import pebble

from worker.optimize.evaluate import Evaluation, evaluate_candidate
from worker.optimize.simconfig import ConfigLike, config_duration, config_to_dict, replace_config

logger = logging.getLogger("gaitlab.optimize")

EVALUATE_BATCH_TASK = "gaitlab.evaluate_batch"
WARMUP_DURATION_S = 0.05
TASK_TIMEOUT_BASE_S = 120.0
TASK_TIMEOUT_PER_SIMULATED_S = 10.0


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

    def evaluate_pairs(
        self, pairs: Sequence[tuple[ConfigLike, Mapping[str, float]]]
    ) -> list[Evaluation]:
        """Candidates each under its own configuration (the robust objective's worlds)."""
        return [evaluate_candidate(c, v) for c, v in pairs]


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


def task_timeout_s(duration_s: float | None) -> float:
    """How long one candidate may take in a pool process before it is given up.

    Generous: a rollout runs at 20-50x real time on one core, and a process whose on-disk
    compiled cache is cold compiles for some seconds first. A rollout that takes longer has
    hung (a solver that no longer converges, a deadlock in native code).
    """
    if duration_s is None or not math.isfinite(duration_s):
        return TASK_TIMEOUT_BASE_S
    return TASK_TIMEOUT_BASE_S + TASK_TIMEOUT_PER_SIMULATED_S * max(0.0, float(duration_s))


class ProcessPoolEvaluator(_EvaluatorBase):
    """Rollouts spread over ``workers`` local processes (all cores by default), on ``pebble``.

    The processes start on the first ``evaluate`` (or ``start``) and stay for later calls;
    ``close()`` (or ``with``) stops them. Each candidate is one task with a timeout
    (``timeout_s``, else ``task_timeout_s(duration)``): a rollout that hangs is stopped with
    its process and gets the penalty cost, and so does a candidate whose process dies (a
    crash in native code). Either way only that candidate fails: the other tasks of the
    generation go on, and the pool replaces the lost process. ``function`` is what runs in
    the processes (``evaluate_candidate`` after a warm-up unless given).
    """

    def __init__(
        self,
        workers: int | None = None,
        context: str = "spawn",
        function: PoolFunction | None = None,
        timeout_s: float | None = None,
    ) -> None:
        if workers is not None and (not isinstance(workers, int) or workers < 1):
            raise ValueError(f"workers: must be an integer >= 1, got {workers!r}")
        if timeout_s is not None and not (math.isfinite(timeout_s) and timeout_s > 0):
            raise ValueError(f"timeout_s: must be a number > 0, got {timeout_s!r}")
        self.workers = workers or os.cpu_count() or 1
        self.timeout_s = timeout_s
        self._context = multiprocessing.get_context(context)
        self._function: PoolFunction = function or _pool_evaluate
        self._pool: pebble.ProcessPool | None = None
        self.lost = 0  # candidates given up: their process died or they timed out

    def start(self, config: ConfigLike | None = None) -> None:
        """Start the processes now, warming each for ``config``."""
        if self._pool is None:
            warm = config is not None and self._function is _pool_evaluate
            config_dict = config_to_dict(config) if warm else None
            self._pool = pebble.ProcessPool(
                max_workers=self.workers,
                initializer=_pool_initializer,
                initargs=(config_dict,),
                context=self._context,
            )

    def evaluate(
        self, config: ConfigLike, values: Sequence[Mapping[str, float]]
    ) -> list[Evaluation]:
        config_dict = config_to_dict(config)
        return self.evaluate_pairs([(config_dict, v) for v in values])

    def evaluate_pairs(
        self, pairs: Sequence[tuple[ConfigLike, Mapping[str, float]]]
    ) -> list[Evaluation]:
        """Candidates each under its own configuration, all spread over the processes at once
        (the robust objective's worlds)."""
        dicts = [(config_to_dict(c), dict(v)) for c, v in pairs]
        if not dicts:
            return []
        self.start(dicts[0][0])
        assert self._pool is not None
        futures = []
        durations = []
        for config_dict, v in dicts:
            duration = config_duration(config_dict)
            timeout = self.timeout_s if self.timeout_s is not None else task_timeout_s(duration)
            durations.append((duration, timeout))
            futures.append(
                self._pool.schedule(self._function, args=(config_dict, v), timeout=timeout)
            )
        results: list[Evaluation] = []
        for future, (duration, timeout) in zip(futures, durations, strict=True):
            try:
                results.append(future.result())
                continue
            except pebble.ProcessExpired as exc:
                reason = f"worker process died (exit code {exc.exitcode})"
            except TimeoutError:
                reason = f"rollout timed out after {timeout:g} s"
            except Exception as exc:  # pickling errors and the like
                reason = f"{type(exc).__name__}: {exc}"
            self.lost += 1
            logger.warning("candidate failed in the pool, penalty cost given: %s", reason)
            results.append(Evaluation.failure(reason, duration))
        return results

    def close(self) -> None:
        if self._pool is not None:
            self._pool.stop()
            self._pool.join()
            self._pool = None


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
