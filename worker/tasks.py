"""Celery tasks: thin glue between the database pipeline (backend.runs.pipeline), the optimizer
(worker.optimize) and the simulation (worker.sim).

    start_run(run)                 QUEUED → RUNNING, model + checkpoint 0 + population 0 stored
    evaluate(run, g, indices)      costs of some candidates of g, each committed as it is done;
                                   the task that finds g complete enqueues tell_generation
    tell_generation(run, g)        CMA-ES told; generation, checkpoint g+1 and population g+1
                                   stored in one transaction; next evaluations dispatched
    advance_run(run)               re-drive a run from what the database holds (resume, watchdog)
    record_best(run, g)            the best gait re-simulated with recording on
    evaluate_batch(config, values) stateless, for worker.optimize's CeleryEvaluator

Every task is idempotent; a redelivered or duplicated message changes nothing.
"""

from __future__ import annotations

import functools
import math
import os
import socket
from collections.abc import Sequence
from typing import Any

from celery import shared_task
from celery.utils.log import get_logger
from sqlalchemy.exc import InterfaceError, OperationalError

from backend.db import Database, database_for
from backend.models import Candidate, Run, utcnow
from backend.queue import TaskQueue
from backend.runs import pipeline
from backend.runs.state import EVALUATING, Action, RunState, transition
from backend.settings import Settings, get_settings

log = get_logger("gaitlab.worker")

START_RUN = "gaitlab.start_run"
EVALUATE = "gaitlab.evaluate"
TELL = "gaitlab.tell_generation"
ADVANCE = "gaitlab.advance_run"
RECORD = "gaitlab.record_best"

# A task that meets an unavailable database (PostgreSQL restarting or failing over, SQLite
# locked for too long) is retried from its start with a growing delay, jittered so that the
# tasks of many runs do not all come back at once. Every task is idempotent: a retry redoes
# only what was not committed. (Without this the failed task's message was acknowledged and
# gone, and its run stood still until the watchdog found it stale.) After the last retry the
# watchdog is still there.
DB_RETRY: dict[str, Any] = {
    "autoretry_for": (OperationalError, InterfaceError),
    "retry_backoff": 1,
    "retry_backoff_max": 30,
    "retry_jitter": True,
    "max_retries": 20,
}

NOT_SENT = "not sent"  # how an outcome of `advance` ends when the broker refused a message

_state: dict[str, Any] = {}


def settings() -> Settings:
    return _state.get("settings") or get_settings()


def db() -> Database:
    """This process's database (engines are not shared across fork)."""
    pid = os.getpid()
    if _state.get("db_pid") != pid:
        _state["db"] = database_for(settings())
        _state["db_pid"] = pid
    return _state["db"]  # type: ignore[no-any-return]


def queue() -> TaskQueue:
    pid = os.getpid()
    if _state.get("queue_pid") != pid:
        _state["queue"] = TaskQueue(settings())
        _state["queue_pid"] = pid
    return _state["queue"]  # type: ignore[no-any-return]


def worker_name() -> str:
    return f"{socket.gethostname()}:{os.getpid()}"


# ---------------------------------------------------------------------- the science side
class FreeSubspace:
    """A parameter space whose free parameters are a chosen subset of another's."""

    def __init__(self, space: Any, free: Sequence[str]):
        unknown = [n for n in free if n not in space.free]
        if unknown:
            raise ValueError(f"free: {unknown[0]!r} is not a free parameter of this model")
        self.base = space
        self.names = list(space.names)
        self.initial = space.initial
        self.lower = space.lower
        self.upper = space.upper
        self.free = [n for n in space.free if n in set(free)]
        self._idx = [list(space.free).index(n) for n in self.free]

    def to_normalized(self, values: Any = None) -> Any:
        return self.base.to_normalized(values)[self._idx]

    def from_normalized(self, z: Any) -> dict[str, float]:
        import numpy as np

        full = np.zeros(len(self.base.free))
        full[self._idx] = np.asarray(z, dtype=float)
        return self.base.from_normalized(full)


def sim_config(run_config: dict[str, Any]) -> Any:
    from worker.sim import PRESETS

    preset = PRESETS[run_config["preset"]].config
    return preset.replace(
        gait=run_config["gait"],
        target_speed=float(run_config["target_speed"]),
        duration=float(run_config["duration"]),
        effort=run_config["effort"],
        planar=bool(run_config["planar"]),
        objective=run_config.get("objective") or "paper",  # runs stored before it was an option
    )


def space_for(run_config: dict[str, Any], config: Any) -> Any:
    from worker.sim import param_space

    space = param_space(config)
    free = run_config.get("free")
    return FreeSubspace(space, free) if free else space


def optimizer_settings(run_config: dict[str, Any]) -> Any:
    from worker.optimize import OptimizerSettings

    return OptimizerSettings(
        popsize=int(run_config["popsize"]),
        sigma0=float(run_config["sigma0"]),
        seed=int(run_config["seed"]),
        max_generations=int(run_config["generations"]),
        tolfun=float(run_config["tolfun"]),
        stagnation_generations=run_config.get("stagnation_generations"),
        time_budget_s=None,  # counted by the service over generations (see tell_generation)
    )


@functools.lru_cache(maxsize=32)
def _config_dict(run_id: int, frozen: str) -> dict[str, Any]:
    import json

    from worker.optimize.simconfig import config_to_dict

    return config_to_dict(sim_config(json.loads(frozen)))


def config_dict(run_id: int, run_config: dict[str, Any]) -> dict[str, Any]:
    import json

    return dict(_config_dict(run_id, json.dumps(run_config, sort_keys=True)))


def model_mjcf(config: Any) -> str:
    """The MJCF text of the run's compiled model (stored so that the API needs no MuJoCo)."""
    from worker.sim import export_mjcf

    return export_mjcf(stature=config.stature, mass=config.mass, planar=config.planar)


def population(opt: Any) -> list[tuple[list[float], dict[str, float]]]:
    return [([float(x) for x in z], opt.to_values(z)) for z in opt.ask()]


def dispatch(run_id: int, generation: int, indices: Sequence[int], popsize: int) -> bool:
    """Send the evaluations of `indices`; True if every message went out."""
    size = settings().eval_chunk_size or max(1, math.ceil(popsize / (2 * (os.cpu_count() or 1))))
    indices = list(indices)
    sent = [
        queue().send(EVALUATE, run_id, generation, indices[start : start + size])
        for start in range(0, len(indices), size)
    ]
    return all(sent)


def _sent(ok: bool, what: str) -> str:
    return f"{what} sent" if ok else f"{what} {NOT_SENT}"


# ---------------------------------------------------------------------- tasks
@shared_task(name=START_RUN, **DB_RETRY)
def start_run(run_id: int) -> str:
    with db().write() as session:
        run = pipeline.lock_run(session, run_id)
        if run is None:
            return "no such run"
        if run.state == RunState.QUEUED.value:
            transition(session, run, Action.START)
        elif run.state != RunState.RUNNING.value:
            return f"run is {run.state}"
        run_config = dict(run.config)
        started = pipeline.has_started(session, run_id)
    if started:
        return advance(run_id)
    try:
        from worker.optimize import Optimization

        config = sim_config(run_config)
        space = space_for(run_config, config)
        opt = Optimization.create(
            config,
            optimizer_settings(run_config),
            start=run_config.get("start_values"),
            space=space,
            metadata={"run_id": run_id},
        )
        mjcf = model_mjcf(config)
        blob = opt.checkpoint()
        first = population(opt)
    except Exception as exc:
        log.exception("run %s cannot start", run_id)
        with db().write() as session:
            pipeline.fail(session, run_id, f"{type(exc).__name__}: {exc}")
        return "failed"
    with db().write() as session:
        run = pipeline.lock_run(session, run_id)
        if run is None or run.state not in EVALUATING or pipeline.has_started(session, run_id):
            return "started elsewhere"
        pipeline.store_checkpoint(session, run_id, 0, blob)
        run.model_mjcf = mjcf
        pipeline.insert_candidates(session, run_id, 0, first)
        popsize = len(first)
    dispatch(run_id, 0, range(popsize), popsize)
    return "started"


@shared_task(name=EVALUATE, **DB_RETRY)
def evaluate(run_id: int, generation: int, indices: list[int]) -> int:
    from worker.optimize import evaluate_candidate
    from worker.optimize.evaluators import warm_up

    with db().read() as session:
        run = session.get(Run, run_id)
        if run is None or run.state not in EVALUATING:
            return 0
        run_config = dict(run.config)
        todo = [
            (c.index, dict(c.values))
            for c in pipeline.pending(session, run_id, generation, indices)
        ]
    config = config_dict(run_id, run_config)
    warm_up(config)
    done = 0
    for index, values in todo:
        with db().read() as session:
            state = session.scalar(_state_of(run_id))
        if state not in EVALUATING:
            return done
        evaluation = evaluate_candidate(config, values).to_dict()
        with db().write() as session:
            done += pipeline.record_evaluation(
                session, run_id, generation, index, evaluation, worker_name()
            )
    with db().read() as session:
        complete = not pipeline.missing(session, run_id, generation)
        told = pipeline.is_told(session, run_id, generation)
    if complete and not told:
        queue().send(TELL, run_id, generation)
    return done


def _state_of(run_id: int) -> Any:
    from sqlalchemy import select

    return select(Run.state).where(Run.id == run_id)


@shared_task(name=TELL, **DB_RETRY)
def tell_generation(run_id: int, generation: int) -> str:
    from worker.optimize import Evaluation, Optimization

    with db().read() as session:
        run = session.get(Run, run_id)
        if run is None or run.state not in EVALUATING:
            return "not running"
        if pipeline.is_told(session, run_id, generation):
            return "told already"
        rows = _candidates(session, run_id, generation)
        if not rows or any(c.cost is None for c in rows):
            return "incomplete"
        blob = pipeline.checkpoint(session, run_id, generation)
        if blob is None:
            return "no checkpoint"
        run_config = dict(run.config)
        elapsed = pipeline.elapsed_s(session, run_id)
    config = sim_config(run_config)
    opt = Optimization.restore(blob, space=space_for(run_config, config))
    zs = opt.ask()
    evaluations = [
        Evaluation.from_dict(
            {"cost": c.cost, "breakdown": c.breakdown, "metrics": c.metrics, "error": c.error}
        )
        for c in rows
    ]
    opt.tell(zs, [e.cost for e in evaluations], evaluations)
    summary = pipeline.summarize(rows, utcnow())
    stop_reason = opt.stop_reason
    budget = run_config.get("time_budget_s")
    if stop_reason is None and budget is not None and elapsed + summary["wall_time_s"] >= budget:
        stop_reason = "time_budget"
    next_population = population(opt) if stop_reason is None else None
    with db().write() as session:
        run = pipeline.lock_run(session, run_id)
        if run is None or run.state not in EVALUATING:
            return "not running"
        if pipeline.is_told(session, run_id, generation):
            return "told already"
        outcome = pipeline.persist_generation(
            session,
            run,
            generation,
            summary,
            sigma=float(opt.sigma),
            run_best_cost=float(opt.best_cost),
            run_best_values=opt.best_values,
            blob=opt.checkpoint(),
            stop_reason=stop_reason,
            next_population=next_population,
        )
    if outcome["dispatched"] and next_population is not None:
        dispatch(run_id, generation + 1, range(len(next_population)), len(next_population))
    if should_record(run_id, generation, outcome):
        queue().send(RECORD, run_id, best_generation(run_id))
    return "completed" if outcome["completed"] else "told"


def best_generation(run_id: int) -> int | None:
    with db().read() as session:
        run = session.get(Run, run_id)
        return None if run is None else run.best_generation


def should_record(run_id: int, generation: int, outcome: dict[str, Any]) -> bool:
    """Record the best gait when it improved, at most every `record_every_s` seconds (a
    recording is one more rollout, taken from the evaluations), and always when the run ends."""
    import datetime as dt

    from sqlalchemy import func, select

    from backend.models import Recording

    if not (outcome["improved"] or outcome["completed"]):
        return False
    with db().read() as session:
        run = session.get(Run, run_id)
        last = session.scalar(
            select(func.max(Recording.created_at)).where(Recording.run_id == run_id)
        )
        best_generation = run.best_generation if run is not None else None
        recorded = best_generation is not None and pipeline.has_recording(
            session, run_id, best_generation
        )
    if best_generation is None or recorded:
        return False
    if outcome["completed"] or last is None:
        return True
    return utcnow() - last >= dt.timedelta(seconds=settings().record_every_s)


def _candidates(session: Any, run_id: int, generation: int) -> list[Candidate]:
    from backend.runs import repository

    return repository.candidates(session, run_id, generation)


def advance(run_id: int, *, redispatch_missing: bool = False) -> str:
    """Re-drive a run from the database: prepare, evaluate or tell whatever is due."""
    from worker.optimize import Optimization

    with db().read() as session:
        run = session.get(Run, run_id)
        if run is None:
            return "no such run"
        if run.state == RunState.QUEUED.value:
            return _sent(queue().send(START_RUN, run_id), "start")
        if run.state != RunState.RUNNING.value:
            return f"run is {run.state}"
        if not pipeline.has_started(session, run_id):
            return _sent(queue().send(START_RUN, run_id), "start")
        generation = run.generation
        run_config = dict(run.config)
        prepared = pipeline.has_candidates(session, run_id, generation)
        missing = pipeline.missing(session, run_id, generation) if prepared else []
        blob = None if prepared else pipeline.checkpoint(session, run_id, generation)
    popsize = int(run_config["popsize"])
    if prepared and missing:
        if redispatch_missing:
            if dispatch(run_id, generation, missing, popsize):
                return f"re-dispatched {len(missing)}"
            return f"re-dispatch of {len(missing)} {NOT_SENT}"
        return "in flight"
    if prepared:
        return _sent(queue().send(TELL, run_id, generation), "tell")
    if blob is None:
        with db().write() as session:
            pipeline.fail(session, run_id, f"checkpoint of generation {generation} is missing")
        return "failed"
    config = sim_config(run_config)
    opt = Optimization.restore(blob, space=space_for(run_config, config))
    if opt.stop_reason is not None:
        with db().write() as session:
            run = pipeline.lock_run(session, run_id)
            if run is not None and run.state in EVALUATING:
                transition(session, run, Action.COMPLETE, stop_reason=opt.stop_reason)
        return "completed"
    nxt = population(opt)
    with db().write() as session:
        run = pipeline.lock_run(session, run_id)
        if run is None or run.state != RunState.RUNNING.value:
            return "not running"
        inserted = pipeline.insert_candidates(session, run_id, generation, nxt)
    if inserted and not dispatch(run_id, generation, range(len(nxt)), len(nxt)):
        return f"generation {generation} {NOT_SENT}"
    return "dispatched"


@shared_task(name=ADVANCE, **DB_RETRY)
def advance_run(run_id: int) -> str:
    return advance(run_id)


@shared_task(name=RECORD, **DB_RETRY)
def record_best(run_id: int, generation: int) -> str:
    from worker.sim import simulate

    with db().read() as session:
        run = session.get(Run, run_id)
        if run is None or pipeline.has_recording(session, run_id, generation):
            return "nothing to do"
        gen = pipeline.generation_row(session, run_id, generation)
        if gen is None:
            return "no such generation"
        best = session.scalar(pipeline.candidate_query(run_id, generation, gen.best_index))
        if best is None:
            return "no candidate"
        run_config, values = dict(run.config), dict(best.values)
    config = sim_config(run_config).replace(record=True)
    result = simulate(values, config)
    document = _json_safe(result.to_dict() if hasattr(result, "to_dict") else vars(result))
    document.update({"run_id": run_id, "generation": generation, "values": values})
    with db().write() as session:
        if pipeline.has_recording(session, run_id, generation):
            return "recorded elsewhere"
        pipeline.store_recording(
            session, run_id, generation, float(result.cost), document, settings().recordings_kept
        )
    return "recorded"


def _json_safe(value: Any) -> Any:
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {str(k): _json_safe(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_json_safe(v) for v in value]
    if hasattr(value, "tolist"):
        return _json_safe(value.tolist())
    return value


@shared_task(name="gaitlab.evaluate_batch")
def evaluate_batch(config: dict[str, Any], values: list[dict[str, float]]) -> list[dict[str, Any]]:
    from worker.optimize.evaluators import evaluate_batch as body
    from worker.optimize.evaluators import warm_up

    warm_up(config)
    return body(config, values)


# ---------------------------------------------------------------------- the watchdog
def watchdog_pass() -> list[tuple[int, str]]:
    """Re-drive every QUEUED or RUNNING run that made no progress for `stale_after_s`.

    A lost message (a worker killed before acknowledging it on a broker that does not
    redeliver, a Redis restart) leaves a generation with candidates nobody evaluates, or a
    complete generation nobody tells. Several watchdogs may run (one per worker); the
    compare-and-set in `claim_stale` lets exactly one act on each stale run.
    """
    import datetime as dt

    threshold = utcnow() - dt.timedelta(seconds=settings().stale_after_s)
    with db().read() as session:
        candidates = pipeline.stale_runs(session, threshold)
    acted = []
    for run_id in candidates:
        with db().write() as session:
            claimed = pipeline.claim_stale(session, run_id, threshold)
        if claimed:
            outcome = advance(run_id, redispatch_missing=True)
            log.warning("watchdog: run %s was stale: %s", run_id, outcome)
            if outcome.endswith(NOT_SENT):
                # the broker is away: give the claim back, so that the next pass tries again
                # instead of waiting another `stale_after_s` once the broker is back
                with db().write() as session:
                    pipeline.release_claim(session, run_id)
            acted.append((run_id, outcome))
    return acted


class Watchdog:
    """`watchdog_pass` every `interval_s` seconds on a daemon thread of the worker process."""

    def __init__(self, interval_s: float):
        import threading

        self.interval_s = interval_s
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._loop, name="gaitlab-watchdog", daemon=True)

    def start(self) -> None:
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()

    def _loop(self) -> None:
        while not self._stop.wait(self.interval_s):
            try:
                watchdog_pass()
            except (OperationalError, InterfaceError) as exc:  # the database is away
                log.warning("watchdog pass skipped: %s", str(exc.orig or exc).splitlines()[0])
            except Exception:  # the next pass tries again
                log.exception("watchdog pass failed")
