"""The steps of a service run, each one idempotent: what the Celery tasks of worker.tasks do.

    start_run(run)                 QUEUED → RUNNING, model + checkpoint 0 + population 0 stored
    evaluate(run, g, indices)      costs of some candidates of g, each committed as it is done;
                                   the step that finds g complete tells it
    tell_generation(run, g)        one generation step: CMA-ES told; generation, checkpoint g+1
                                   and population g+1 stored in one transaction; the next
                                   evaluations dispatched; the best recorded when it is due.
                                   When g ends its stage and another follows, checkpoint g+1
                                   and population g+1 are the next stage's: a fresh CMA-ES
                                   whose mean is the ending stage's best, with its σ₀
    advance(run)                   re-drive a run from what the database holds (resume, watchdog)
    deliver_webhook(delivery)      one attempt of a webhook delivery (backend/webhooks)
    record_best(run, g)            the best gait re-simulated with recording on (a CANCELLING
                                   run becomes CANCELLED with it)
    watchdog_pass()                re-drive the runs that made no progress for a while
    heartbeat(), gone_worker_pass()
                                   this worker's beat; the re-dispatch of what a worker that
                                   stopped beating held (backend/runs/liveness.py)

The database side (every query, the recording policy) is backend.runs.pipeline; the reading of
a run's configuration is worker.runsetup; the optimizer is worker.optimize. This module joins
them and holds each process's database, queue and settings.
"""

from __future__ import annotations

import datetime as dt
import math
import os
import socket
import uuid
from collections.abc import Sequence
from typing import Any

from celery.utils.log import get_logger
from sqlalchemy.exc import InterfaceError, OperationalError

from backend import tasknames
from backend.db import Database, database_for
from backend.models import Run, utcnow
from backend.queue import TaskQueue
from backend.runs import liveness, pipeline
from backend.runs.state import EVALUATING, Action, RunState, transition
from backend.settings import Settings, get_settings
from backend.webhooks import delivery as webhook_delivery
from worker.runsetup import run_setup

log = get_logger("gaitlab.worker")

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


def become_worker(concurrency: int) -> str:
    """Name this process a worker (in the Celery worker's process, before its pool forks: the
    pool's processes claim their candidates under the name of the worker that beats)."""
    _state["worker_id"] = f"{worker_name()}:{uuid.uuid4().hex[:8]}"
    _state["concurrency"] = max(1, int(concurrency))
    return str(_state["worker_id"])


def worker_id() -> str | None:
    """The name this process's worker beats under (`become_worker`); None outside a worker."""
    return _state.get("worker_id")


def model_mjcf(config: Any) -> str:
    """The MJCF text of the run's compiled model (stored so that the API needs no MuJoCo)."""
    from worker.sim import export_mjcf

    return export_mjcf(
        stature=config.stature, mass=config.mass, planar=config.planar, model=config.model
    )


def population(opt: Any) -> list[tuple[list[float], dict[str, float]]]:
    return [([float(x) for x in z], opt.to_values(z)) for z in opt.ask()]


def restore(run_config: dict[str, Any], blob: bytes, stage: int = 0) -> Any:
    """A checkpoint of stage `stage`, on that stage's parameter space (its body's)."""
    from worker.optimize import Optimization

    return Optimization.restore(blob, space=run_setup(run_config).stage(stage).space)


def create_stage(
    run_id: int, run_config: dict[str, Any], stage: int, previous: dict[str, float] | None
) -> Any:
    """Stage `stage`'s optimization: CMA-ES on the stage's config, space and settings, its
    mean at the run's start values (stage 0) or the previous stage's best (`previous`), handed
    on by parameter name: from a planar stage to a 3D one the 3D-only parameters keep the run's
    start values (`carry_over`, as the curriculum starts the 3D model from a planar result)."""
    from worker.optimize import Optimization
    from worker.optimize.space import carry_over

    setup = run_setup(run_config)
    stage_setup = setup.stage(stage)
    return Optimization.create(
        stage_setup.config,
        stage_setup.settings,
        start=carry_over(stage_setup.space, setup.start_values, previous),
        space=stage_setup.space,
        metadata={"run_id": run_id, "stage": stage},
    )


def stage_stop(stage_setup: Any, record: dict[str, Any]) -> str | None:
    """The stop reason of the stage's own rule (`until`) after a generation's record, or None."""
    walks_on = (record.get("best_metrics") or {}).get("fell") is False
    return "no_fall" if stage_setup.until == "no_fall" and walks_on else None


def worker_slots() -> int:
    """The pool processes of the live workers (by their beats), or this machine's CPUs when no
    worker beats (the API before any worker started, a test without workers)."""
    since = utcnow() - dt.timedelta(seconds=settings().worker_gone_after_s)
    with db().read() as session:
        slots = liveness.live_slots(session, since)
    return slots or os.cpu_count() or 1


def chunk_size(popsize: int) -> int:
    """Candidates per evaluation task: `eval_chunk_size`, or two tasks per live pool process
    (a task's overhead is a message and a few queries; smaller tasks balance better)."""
    return settings().eval_chunk_size or max(1, math.ceil(popsize / (2 * worker_slots())))


def dispatch(run_id: int, generation: int, indices: Sequence[int], popsize: int) -> bool:
    """Send the evaluations of `indices`; True if every message went out."""
    size = chunk_size(popsize)
    indices = list(indices)
    sent = [
        queue().send(tasknames.EVALUATE, run_id, generation, indices[start : start + size])
        for start in range(0, len(indices), size)
    ]
    return all(sent)


def _sent(ok: bool, what: str) -> str:
    return f"{what} sent" if ok else f"{what} {NOT_SENT}"


# ---------------------------------------------------------------------- the steps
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
        setup = run_setup(run_config)
        opt = create_stage(run_id, run_config, 0, None)
        # the model of the run's result, its last stage's body (a planar stage's recordings
        # pose the same bodies)
        mjcf = model_mjcf(setup.stage(setup.last_stage).config)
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
    record_source(run_id, run_config)
    return "started"


def source_recording(run_id: int, run_config: dict[str, Any]) -> dict[str, Any] | None:
    """The gait a warm-started run starts from, recorded, for its page to compare the run's
    best with: a library controller re-simulated with recording on, on the model, body and
    task it was made for, over the run's rollout duration; another run's latest recording as
    stored. Without trajectories (the comparison is of the gait cycle and the figures); its
    `source` names it. None for a run from nothing or from given values, a source run without
    a recording, or a rollout that raised (logged).

    A controller is replayed from what the run row holds (its values, `start_values`, and its
    simulation configuration, `source_config`, both stored by the API when it created the
    run), not from a file: the worker may be on another host than the API's library. Only a
    run stored before `source_config` existed reads the worker's own copy of the library."""
    warm = run_config.get("warm_start") or {}
    if warm.get("run_id"):
        with db().read() as session:
            document = pipeline.latest_recording_document(session, int(warm["run_id"]))
        if document is None:
            return None
        source: dict[str, Any] = {"run_id": int(warm["run_id"])}
    elif warm.get("controller"):
        from worker.optimize.evaluate import json_safe
        from worker.optimize.library import load_controller
        from worker.optimize.simconfig import replace_config
        from worker.sim import simulate

        try:
            duration = run_setup(run_config).config.duration
            stored = run_config.get("source_config")
            if stored is not None and run_config.get("start_values"):
                name = str(warm["controller"])
                values = dict(run_config["start_values"])
                config = replace_config(dict(stored), duration=duration, record=True)
            else:  # a run stored before the API kept the controller's configuration
                controller = load_controller(warm["controller"])
                name, values = controller.name, dict(controller.values)
                config = controller.config(duration=duration, record=True)
            result = simulate(values, config)
            document = json_safe(result.to_dict())
        except Exception:
            log.exception("run %s: the recording of its source %s failed", run_id, warm)
            return None
        source = {"controller": name}
    else:
        return None
    document = {k: v for k, v in document.items() if k != "trajectories"}
    return {**document, "source": source}


def record_source(run_id: int, run_config: dict[str, Any]) -> str:
    """Store the run's source gait, recorded (source_recording); a failure leaves the run as
    it is, without one."""
    document = source_recording(run_id, run_config)
    if document is None:
        return "no source"
    with db().write() as session:
        pipeline.store_source_recording(session, run_id, document)
    return "recorded the source"


def _judge(run_config: dict[str, Any], stage: int, generation: int) -> Any:
    """How one candidate is evaluated: one rollout, or with the run's robust objective its K
    perturbed worlds of this generation (drawn from the run's seed + stage, the same for every
    candidate of the generation, so the candidates a worker holds and those of another worker
    meet the same worlds), pooled into one evaluation."""
    from worker.optimize import evaluate_candidate

    robust = run_config.get("robust")
    if not robust:
        return evaluate_candidate
    from worker.optimize.evaluators import InProcessEvaluator
    from worker.optimize.robust import RobustEvaluator, RobustSettings

    settings = RobustSettings.from_dict({**robust, "seed": int(run_config["seed"]) + stage})
    evaluator = RobustEvaluator(InProcessEvaluator(), settings)
    evaluator.at_generation(generation)
    return lambda config, values: evaluator.evaluate(config, [values])[0]


def evaluate(run_id: int, generation: int, indices: list[int]) -> int:
    """Evaluate the candidates of `indices` still without a cost, storing each as it is done;
    the task that finds the generation complete tells it. Two transactions per candidate at
    most: the claim (for the whole task, with the reading of what is left) and the cost (with
    the run's state, so that a paused or cancelled run stops before its next rollout)."""
    from worker.optimize.evaluators import warm_up

    holder = worker_id()
    with db().write() as session:
        run = session.get(Run, run_id)
        if run is None or run.state not in EVALUATING:
            return 0
        run_config = dict(run.config)
        stage = pipeline.stage_of(run, generation)
        pending = pipeline.pending(session, run_id, generation, indices)
        todo = [(c.index, dict(c.values)) for c in pending]
        if holder is not None:
            # recorded, so that a peer re-dispatches them should this worker die (liveness)
            liveness.claim(pending, holder)
    config = run_setup(run_config).stage(stage).config_dict
    warm_up(config)
    judge = _judge(run_config, stage, generation)
    done = 0
    complete = told = False
    for n, (index, values) in enumerate(todo):
        evaluation = judge(config, values).to_dict()
        with db().write() as session:
            done += pipeline.record_evaluation(
                session, run_id, generation, index, evaluation, worker_name()
            )
            state = pipeline.run_state(session, run_id)
            if n == len(todo) - 1:
                complete = not pipeline.missing(session, run_id, generation)
                told = pipeline.is_told(session, run_id, generation)
        if state not in EVALUATING:
            return done
    if not todo:  # a message sent again for work done: the tell may be what was lost
        with db().read() as session:
            complete = not pipeline.missing(session, run_id, generation)
            told = pipeline.is_told(session, run_id, generation)
    if complete and not told:
        # told here, not through the broker: the generation's last hand-off costs no round
        # trip (two tasks that both see it complete: one tells, the other finds it told)
        tell_generation(run_id, generation)
    return done


def tell_generation(run_id: int, generation: int) -> str:
    """One generation step: restore, tell, persist, dispatch, record; at the end of a stage
    that another follows, the next stage's optimization is created from this one's best."""
    from worker.optimize import Evaluation

    with db().read() as session:
        run = session.get(Run, run_id)
        if run is None or run.state not in EVALUATING:
            return "not running"
        if pipeline.is_told(session, run_id, generation):
            return "told already"
        rows = pipeline.candidates(session, run_id, generation)
        if not rows or any(c.cost is None for c in rows):
            return "incomplete"
        blob = pipeline.checkpoint(session, run_id, generation)
        if blob is None:
            return "no checkpoint"
        run_config = dict(run.config)
        stage = pipeline.stage_of(run, generation)
        elapsed = pipeline.elapsed_s(session, run_id)
    setup = run_setup(run_config)
    opt = restore(run_config, blob, stage)
    zs = opt.ask()
    evaluations = [
        Evaluation.from_dict(
            {"cost": c.cost, "breakdown": c.breakdown, "metrics": c.metrics, "error": c.error}
        )
        for c in rows
    ]
    record = opt.tell(zs, [e.cost for e in evaluations], evaluations)
    summary = pipeline.summarize(rows, record, utcnow())
    stage_reason = opt.stop_reason or stage_stop(setup.stage(stage), record)
    budget = setup.time_budget_s
    out_of_time = budget is not None and elapsed + summary["wall_time_s"] >= budget
    next_stage = None
    if out_of_time:
        stop_reason: str | None = "time_budget"  # the run's budget ends every stage
    elif stage_reason is not None and stage < setup.last_stage:
        stop_reason = None
        next_stage = {"stage": stage + 1, "name": setup.stage(stage + 1).name}
        next_stage["reason"] = stage_reason
    else:
        stop_reason = stage_reason
    blob_next = opt.checkpoint()
    next_population = None
    if next_stage is not None:
        # the next stage's CMA-ES: its mean at this stage's best, its own σ₀ and settings (and
        # body: a planar best starts a 3D stage by parameter name)
        try:
            following = create_stage(run_id, run_config, stage + 1, opt.best_values)
            blob_next = following.checkpoint()
            next_population = population(following)
        except Exception as exc:  # as start_run: a stage that cannot start fails the run
            log.exception("run %s: stage %s cannot start", run_id, stage + 1)
            with db().write() as session:
                pipeline.fail(
                    session, run_id, f"stage {stage + 1} cannot start: {type(exc).__name__}: {exc}"
                )
            return "failed"
    elif stop_reason is None:
        next_population = population(opt)
    final_recording = None
    if stop_reason is not None or next_stage is not None:
        # the run (or the stage) ends here: its best gait is recorded now and stored with this
        # generation, before the terminal state event (which ends every event stream) or the
        # next stage's first generation (whose best becomes the run's)
        if record["improved"]:
            best_at: tuple[int, dict[str, float]] | None = (
                generation,
                dict(rows[int(record["best_index"])].values),
            )
        else:
            with db().read() as session:
                best_at = pipeline.best_of_run(session, run_id, unrecorded=True)
        if best_at is not None:
            final_recording = recording_of(run_id, run_config, *best_at, stage=stage)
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
            improved=bool(record["improved"]),
            sigma=float(record["sigma"]),
            run_best_cost=float(record["best_so_far"]),
            run_best_values=opt.best_values,
            blob=blob_next,
            stop_reason=stop_reason,
            next_population=next_population,
            final_recording=final_recording,
            recordings_kept=settings().recordings_kept,
            stage=stage,
            next_stage=next_stage,
        )
        to_record = pipeline.recording_due(
            session, run, outcome, settings().record_every_s, utcnow()
        )
    if outcome["dispatched"] and next_population is not None:
        dispatch(run_id, generation + 1, range(len(next_population)), len(next_population))
    if to_record is not None:
        queue().send(tasknames.RECORD, run_id, to_record)
    if outcome["completed"]:
        return "completed"
    return f"stage {stage + 1}" if outcome["stage_entered"] else "told"


def advance(run_id: int, *, redispatch_missing: bool = False) -> str:
    """Re-drive a run from the database: prepare, evaluate or tell whatever is due, or end a
    cancel whose recording was lost."""
    with db().read() as session:
        run = session.get(Run, run_id)
        if run is None:
            return "no such run"
        if run.state == RunState.QUEUED.value:
            return _sent(queue().send(tasknames.START_RUN, run_id), "start")
        cancelling = run.state == RunState.CANCELLING.value
        best_generation = run.best_generation
        if not cancelling and run.state != RunState.RUNNING.value:
            return f"run is {run.state}"
        if not cancelling and not pipeline.has_started(session, run_id):
            return _sent(queue().send(tasknames.START_RUN, run_id), "start")
    if cancelling:
        # the recording that ends the cancel was lost, or its worker died: ask for it again
        if best_generation is None:
            return finish_cancel(run_id, None)
        return _sent(queue().send(tasknames.RECORD, run_id, best_generation), "record")
    with db().read() as session:
        run = session.get(Run, run_id)
        if run is None or run.state != RunState.RUNNING.value:
            return "not running"
        generation = run.generation
        run_config = dict(run.config)
        stage = pipeline.stage_of(run, generation)
        prepared = pipeline.has_candidates(session, run_id, generation)
        missing = pipeline.missing(session, run_id, generation) if prepared else []
        blob = None if prepared else pipeline.checkpoint(session, run_id, generation)
    popsize = run_setup(run_config).stage(stage).settings.popsize
    if prepared and missing:
        if redispatch_missing:
            if dispatch(run_id, generation, missing, popsize):
                return f"re-dispatched {len(missing)}"
            return f"re-dispatch of {len(missing)} {NOT_SENT}"
        return "in flight"
    if prepared:
        return _sent(queue().send(tasknames.TELL, run_id, generation), "tell")
    if blob is None:
        with db().read() as session:
            best_at = pipeline.best_of_run(session, run_id, unrecorded=True)
            run = session.get(Run, run_id)
            best_stage = pipeline.stage_of(run, best_at[0]) if run and best_at else 0
        final = (
            recording_of(run_id, run_config, *best_at, stage=best_stage)
            if best_at is not None
            else None
        )
        with db().write() as session:
            pipeline.fail(
                session,
                run_id,
                f"checkpoint of generation {generation} is missing",
                final_recording=final,
                recordings_kept=settings().recordings_kept,
            )
        return "failed"
    opt = restore(run_config, blob, stage)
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


def recording_of(
    run_id: int,
    run_config: dict[str, Any],
    generation: int,
    values: dict[str, float],
    *,
    stage: int = 0,
) -> dict[str, Any] | None:
    """The best gait of `generation` (its `values`) re-simulated with recording on under its
    stage's configuration, as {generation, cost, document}; None (logged) if the rollout
    raised."""
    from worker.optimize.evaluate import json_safe
    from worker.sim import simulate

    try:
        config = run_setup(run_config).stage(stage).config.replace(record=True)
        result = simulate(values, config)
        document = json_safe(result.to_dict())
    except Exception:
        log.exception("run %s: the recording of generation %s failed", run_id, generation)
        return None
    document.update({"run_id": run_id, "generation": generation, "stage": stage, "values": values})
    return {"generation": generation, "cost": float(result.cost), "document": document}


def record_best(run_id: int, generation: int) -> str:
    """Record the run's best gait: the best of `generation`, or of a later generation if the
    best improved since this was sent (a deferred recording records the latest improvement).
    A CANCELLING run becomes CANCELLED in the transaction that stores it (and without it when
    there is nothing to record or its rollout failed: a cancel always ends)."""
    with db().read() as session:
        run = session.get(Run, run_id)
        if run is None:
            return "nothing to do"
        cancelling = run.state == RunState.CANCELLING.value
        if run.best_generation is not None and run.best_generation > generation:
            generation = run.best_generation
        best = None
        if not pipeline.has_recording(session, run_id, generation):
            if pipeline.generation_row(session, run_id, generation) is None:
                return finish_cancel(run_id, None) if cancelling else "no such generation"
            best = pipeline.best_candidate(session, run_id, generation)
            if best is None:
                return finish_cancel(run_id, None) if cancelling else "no candidate"
        run_config = dict(run.config)
        values = dict(best.values) if best is not None else None
        stage = pipeline.stage_of(run, generation)
    if values is None:
        return finish_cancel(run_id, None) if cancelling else "nothing to do"
    recording = recording_of(run_id, run_config, generation, values, stage=stage)
    if cancelling:
        return finish_cancel(run_id, recording)
    if recording is None:
        return "failed"
    with db().write() as session:
        if pipeline.has_recording(session, run_id, generation):
            return "recorded elsewhere"
        pipeline.store_recording(
            session,
            run_id,
            generation,
            recording["cost"],
            recording["document"],
            settings().recordings_kept,
        )
    return f"recorded {generation}"


def finish_cancel(run_id: int, recording: dict[str, Any] | None) -> str:
    """End a CANCELLING run's cancel, storing `recording` (its best gait) before the terminal
    state event."""
    with db().write() as session:
        done = pipeline.finish_cancel(
            session, run_id, final_recording=recording, recordings_kept=settings().recordings_kept
        )
    if not done:
        return "not cancelling"
    return f"cancelled, recorded {recording['generation']}" if recording else "cancelled"


# ---------------------------------------------------------------------- the watchdog
def watchdog_pass() -> list[tuple[int, str]]:
    """Re-drive every QUEUED, RUNNING or CANCELLING run that made no progress for
    `stale_after_s`.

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


def heartbeat() -> bool:
    """This worker's beat (`workers`); False outside a worker, or when it had been declared
    gone meanwhile (logged: a peer re-dispatched what it held)."""
    name = worker_id()
    if name is None:
        return False
    host, pid = socket.gethostname(), os.getpid()
    with db().write() as session:
        alive = liveness.beat(session, name, host, pid, int(_state.get("concurrency", 1)), utcnow())
    if not alive:
        log.warning("worker %s was declared gone (its beats stopped) and beats again", name)
    return alive


def leave() -> None:
    """This worker's clean shutdown: it beats no more, and nothing it held is re-dispatched."""
    name = worker_id()
    if name is not None:
        with db().write() as session:
            liveness.leave(session, name)


def redispatch(run_id: int, generation: int, indices: Sequence[int]) -> str:
    """Send the evaluations of `indices` of the run's `generation` again."""
    with db().read() as session:
        run = session.get(Run, run_id)
        if run is None or run.state not in EVALUATING:
            return "not running"
        run_config = dict(run.config)
        stage = pipeline.stage_of(run, generation)
    popsize = run_setup(run_config).stage(stage).settings.popsize
    indices = list(indices)
    if dispatch(run_id, generation, indices, popsize):
        return f"re-dispatched {len(indices)} of generation {generation}"
    return f"re-dispatch of {len(indices)} of generation {generation} {NOT_SENT}"


def gone_worker_pass() -> list[tuple[str, list[tuple[int, str]]]]:
    """Re-drive what the workers silent for `worker_gone_after_s` held.

    A worker killed outright (SIGKILL, a lost machine) takes the messages it held with it: on
    the filesystem broker they are gone, on Redis they come back only after the visibility
    timeout. Once it is gone, the candidates of the current generations that no live worker
    holds are dispatched again at once (`liveness.orphaned`), and every other active run that
    made no progress since its last beat is re-driven (`advance`: a start, a tell or a
    recording it may have held is sent again). Several workers run this; `mark_gone` lets
    exactly one act on each gone worker."""
    me = worker_id() or ""
    now = utcnow()
    threshold = now - dt.timedelta(seconds=settings().worker_gone_after_s)
    with db().read() as session:
        names = liveness.silent(session, threshold, me)
    acted = []
    for name in names:
        with db().write() as session:
            last = liveness.mark_gone(session, name, threshold, now)
        if last is None:
            continue
        with db().read() as session:
            orphans = liveness.orphaned(session, threshold)
            idle = liveness.idle_since(session, last)
        outcomes = [
            (run_id, redispatch(run_id, generation, indices))
            for (run_id, generation), indices in orphans.items()
        ]
        done = {run_id for run_id, _ in orphans}
        outcomes += [(run_id, advance(run_id)) for run_id in idle if run_id not in done]
        silent_s = (now - last).total_seconds()
        if not outcomes:
            log.warning("watchdog: worker %s is gone (silent %.1f s): nothing held", name, silent_s)
        for run_id, outcome in outcomes:
            log.warning(
                "watchdog: worker %s is gone (silent %.1f s): run %s: %s",
                name,
                silent_s,
                run_id,
                outcome,
            )
        acted.append((name, outcomes))
    if acted:
        with db().write() as session:
            liveness.forget_gone(session, now)
    return acted


def deliver_webhook(delivery_id: int) -> webhook_delivery.Outcome:
    """One attempt of a webhook delivery (backend/webhooks/delivery.py); its `retry_in_s`
    says when the task is to try again, if it is."""
    return webhook_delivery.attempt(db(), settings(), delivery_id)


def webhook_pass() -> list[int]:
    """Send again the lost messages of overdue webhook deliveries (backend/webhooks)."""
    return webhook_delivery.overdue(db(), settings(), queue())


def retention_pass() -> int:
    """Thin the candidates of old finished runs as the settings say (backend/runs/retention.py);
    how many were removed. A failure is logged, and the next pass tries again."""
    from backend.runs import retention

    if settings().retention_after_days <= 0:
        return 0
    try:
        thinned = retention.thin_by_settings(db(), settings())
    except Exception:
        log.exception("retention pass failed")
        return 0
    removed = sum(t.candidates for t in thinned)
    if removed:
        log.info("retention: %s candidates of %s runs thinned", removed, len(thinned))
    return removed


class Watchdog:
    """On a daemon thread of the worker process: this worker's `heartbeat` and the
    `gone_worker_pass` every `heartbeat_s` seconds (none when 0), `watchdog_pass` and
    `webhook_pass` every `interval_s` seconds (none when 0)."""

    def __init__(self, interval_s: float, heartbeat_s: float = 0.0):
        import threading

        self.interval_s = interval_s
        self.heartbeat_s = heartbeat_s
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._loop, name="gaitlab-watchdog", daemon=True)

    def start(self) -> None:
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()

    def _loop(self) -> None:
        import time

        ticks = [s for s in (self.interval_s, self.heartbeat_s) if s > 0]
        if not ticks:
            return
        tick = min(ticks)
        thinned_at = watched_at = time.monotonic()
        if self.heartbeat_s > 0:
            self._guarded(heartbeat)
        while not self._stop.wait(tick):
            if self.heartbeat_s > 0:
                self._guarded(heartbeat)
                self._guarded(gone_worker_pass)
            if self.interval_s <= 0 or time.monotonic() - watched_at < self.interval_s - 1e-3:
                continue
            watched_at = time.monotonic()
            if time.monotonic() - thinned_at >= settings().retention_interval_s:
                thinned_at = time.monotonic()
                retention_pass()
            self._guarded(watchdog_pass)
            self._guarded(webhook_pass)

    @staticmethod
    def _guarded(step: Any) -> None:
        try:
            step()
        except (OperationalError, InterfaceError) as exc:  # the database is away
            reason = str(exc.orig or exc).splitlines()[0]
            log.warning("watchdog: %s skipped: %s", step.__name__, reason)
        except Exception:  # the next pass tries again
            log.exception("watchdog: %s failed", step.__name__)
