"""The run state machine: every change of a run's state goes through `transition`.

    QUEUED → RUNNING ⇄ PAUSED → COMPLETED | CANCELLING → CANCELLED | FAILED

A run cancelled after a generation was told passes through CANCELLING: its best gait is
recorded there (a worker re-simulates it; the API runs no simulation), and the recording is
stored in the transaction that makes the run CANCELLED, so every event stream (which ends with
the terminal state event) delivers it. With nothing to record, the API makes both steps at once.

A transition is a compare-and-set on the stored state (`UPDATE … WHERE state = :old`), so
concurrent writers (the API pausing, a worker completing) never overwrite each other: the loser
gets `TransitionError` with the state it lost to. Each transition appends a `state` event.

Stages go the same way: a run in RUNNING or PAUSED moves from its stage k to k + 1 only, by
`enter_stage`, a compare-and-set on the stored stage (`UPDATE … WHERE stage = :k`) that
records the generation the stage begins with and appends a `stage` event; the run's state is
not changed by it (a paused run enters its next stage paused, and goes on in it when resumed).
The states themselves, and which are terminal, are the catalogue's (`catalogue/runs.py`).
"""

from __future__ import annotations

import enum
from typing import Any

from sqlalchemy import update
from sqlalchemy.orm import Session
from sqlalchemy.orm.attributes import set_committed_value

from backend.db import rowcount
from backend.events.store import append_event
from backend.models import Run, utcnow
from catalogue.runs import TERMINAL_STATES, RunState


class Action(enum.StrEnum):
    START = "start"
    PAUSE = "pause"
    RESUME = "resume"
    COMPLETE = "complete"
    CANCEL = "cancel"
    FAIL = "fail"
    FINISH_CANCEL = "finish_cancel"


S, A = RunState, Action

TRANSITIONS: dict[tuple[RunState, Action], RunState] = {
    (S.QUEUED, A.START): S.RUNNING,
    (S.QUEUED, A.CANCEL): S.CANCELLED,
    (S.QUEUED, A.FAIL): S.FAILED,
    (S.RUNNING, A.PAUSE): S.PAUSED,
    (S.RUNNING, A.COMPLETE): S.COMPLETED,
    (S.RUNNING, A.CANCEL): S.CANCELLING,
    (S.RUNNING, A.FAIL): S.FAILED,
    (S.PAUSED, A.RESUME): S.RUNNING,
    # the generation in flight when the run was paused may be its last one
    (S.PAUSED, A.COMPLETE): S.COMPLETED,
    (S.PAUSED, A.CANCEL): S.CANCELLING,
    (S.PAUSED, A.FAIL): S.FAILED,
    # the best gait recorded (or nothing to record): the cancel ends
    (S.CANCELLING, A.FINISH_CANCEL): S.CANCELLED,
    (S.CANCELLING, A.FAIL): S.FAILED,
}

#: the catalogue's terminal states (a run never leaves one)
TERMINAL = TERMINAL_STATES
# states in which the evaluations of a generation already dispatched still run
EVALUATING = frozenset({S.RUNNING, S.PAUSED})


class TransitionError(Exception):
    """The action is not allowed from the run's current state."""

    def __init__(self, state: RunState, action: Action):
        self.state = state
        self.action = action
        super().__init__(f"cannot {action.value} a run that is {state.value}")


def next_state(state: RunState | str, action: Action | str) -> RunState:
    state, action = RunState(state), Action(action)
    try:
        return TRANSITIONS[(state, action)]
    except KeyError:
        raise TransitionError(state, action) from None


def allowed_actions(state: RunState | str) -> list[Action]:
    return [a for (s, a) in TRANSITIONS if s == RunState(state)]


# the actions a user asks for through the API (the others are the pipeline's)
USER_ACTIONS = (A.PAUSE, A.RESUME, A.CANCEL)


def user_actions(state: RunState | str) -> list[Action]:
    """The state changes a user may ask for in `state`, in the order of USER_ACTIONS."""
    allowed = set(allowed_actions(state))
    return [a for a in USER_ACTIONS if a in allowed]


def transition(
    session: Session,
    run: Run,
    action: Action | str,
    *,
    error: str | None = None,
    stop_reason: str | None = None,
) -> RunState:
    """Apply `action` to `run` inside the caller's transaction; returns the new state."""
    old = RunState(run.state)
    new = next_state(old, action)
    now = utcnow()
    values: dict[str, Any] = {"state": new.value, "updated_at": now}
    if new is S.RUNNING and run.started_at is None:
        values["started_at"] = now
    if new in TERMINAL:
        values["finished_at"] = now
    if error is not None:
        values["error"] = error[:10_000]
    if stop_reason is not None:
        values["stop_reason"] = stop_reason
    if new in (S.RUNNING, S.CANCELLING):
        values["progress_at"] = now  # a resumed run is not stale, nor one just cancelled
    result = session.execute(
        update(Run)
        .where(Run.id == run.id, Run.state == old.value)
        .values(**values)
        .execution_options(synchronize_session=False)
    )
    if rowcount(result) != 1:
        session.refresh(run)
        raise TransitionError(RunState(run.state), Action(action))
    for key, value in values.items():
        set_committed_value(run, key, value)  # mirror the stored row without a second UPDATE
    append_event(
        session,
        run.id,
        "state",
        {
            "run_id": run.id,
            "state": new.value,
            "previous": old.value,
            "stop_reason": values.get("stop_reason", run.stop_reason),
            "error": values.get("error", run.error),
        },
    )
    return new


class StageError(Exception):
    """The run cannot enter that stage (not the next one, another writer got there first, or
    the run is not evaluating)."""


def enter_stage(
    session: Session,
    run: Run,
    stage: int,
    generation: int,
    *,
    name: str,
    reason: str,
) -> None:
    """`run` enters `stage` (its current stage + 1) with `generation`, inside the caller's
    transaction: the previous stage ended for `reason` (its stop reason)."""
    old = int(run.stage or 0)
    if stage != old + 1:
        raise StageError(f"cannot enter stage {stage} from stage {old}")
    if RunState(run.state) not in EVALUATING:
        raise StageError(f"cannot enter stage {stage} of a run that is {run.state}")
    starts = [*(run.stage_starts or [0]), int(generation)]
    now = utcnow()
    values: dict[str, Any] = {"stage": stage, "stage_starts": starts, "updated_at": now}
    result = session.execute(
        update(Run)
        .where(Run.id == run.id, Run.stage == old, Run.state.in_([s.value for s in EVALUATING]))
        .values(**values)
        .execution_options(synchronize_session=False)
    )
    if rowcount(result) != 1:
        session.refresh(run)
        raise StageError(f"cannot enter stage {stage}: the run is in stage {run.stage}")
    for key, value in values.items():
        set_committed_value(run, key, value)
    append_event(
        session,
        run.id,
        "stage",
        {
            "run_id": run.id,
            "stage": stage,
            "previous": old,
            "name": name,
            "generation": int(generation),
            "reason": reason,
        },
    )
