"""The run state machine, exhaustively: every (state, action) pair, and the stored transition."""

from __future__ import annotations

import itertools

import pytest
from sqlalchemy import select, update

from backend.auth import service as auth
from backend.models import Event, Run
from backend.runs.state import (
    TERMINAL,
    TRANSITIONS,
    Action,
    RunState,
    TransitionError,
    allowed_actions,
    next_state,
    transition,
)

EXPECTED = {
    RunState.QUEUED: {
        Action.START: RunState.RUNNING,
        Action.CANCEL: RunState.CANCELLED,
        Action.FAIL: RunState.FAILED,
    },
    RunState.RUNNING: {
        Action.PAUSE: RunState.PAUSED,
        Action.COMPLETE: RunState.COMPLETED,
        Action.CANCEL: RunState.CANCELLING,
        Action.FAIL: RunState.FAILED,
    },
    RunState.PAUSED: {
        Action.RESUME: RunState.RUNNING,
        Action.COMPLETE: RunState.COMPLETED,
        Action.CANCEL: RunState.CANCELLING,
        Action.FAIL: RunState.FAILED,
    },
    RunState.CANCELLING: {
        Action.FINISH_CANCEL: RunState.CANCELLED,
        Action.FAIL: RunState.FAILED,
    },
    RunState.COMPLETED: {},
    RunState.CANCELLED: {},
    RunState.FAILED: {},
}


@pytest.mark.parametrize(("state", "action"), list(itertools.product(RunState, Action)))
def test_every_pair(state: RunState, action: Action) -> None:
    expected = EXPECTED[state].get(action)
    if expected is None:
        with pytest.raises(TransitionError) as info:
            next_state(state, action)
        assert info.value.state is state and info.value.action is action
    else:
        assert next_state(state, action) is expected


def test_table_is_what_the_design_says() -> None:
    assert {k: v for k, v in TRANSITIONS.items()} == {
        (s, a): t for s, m in EXPECTED.items() for a, t in m.items()
    }
    for state in TERMINAL:
        assert allowed_actions(state) == []
    # every state is reachable from QUEUED
    seen, frontier = {RunState.QUEUED}, [RunState.QUEUED]
    while frontier:
        state = frontier.pop()
        for action in allowed_actions(state):
            target = next_state(state, action)
            if target not in seen:
                seen.add(target)
                frontier.append(target)
    assert seen == set(RunState)


def _run(session, owner_id: int) -> Run:  # type: ignore[no-untyped-def]
    run = Run(
        preset="walk-1.25",
        config={},
        sim={},
        seed=1,
        code_version="t",
        state=RunState.QUEUED.value,
        max_generations=3,
        owner_id=owner_id,
    )
    session.add(run)
    session.flush()
    return run


def test_transition_stores_state_timestamps_and_an_event(db) -> None:  # type: ignore[no-untyped-def]
    with db.write() as session:
        user = auth.create_user(session, "u")
        run = _run(session, user.id)
        assert transition(session, run, Action.START) is RunState.RUNNING
        assert run.started_at is not None
        transition(session, run, Action.PAUSE)
        transition(session, run, Action.RESUME)
        transition(session, run, Action.COMPLETE, stop_reason="max_generations")
        run_id = run.id
    with db.read() as session:
        stored = session.get(Run, run_id)
        assert stored.state == "COMPLETED"
        assert stored.finished_at is not None and stored.stop_reason == "max_generations"
        events = session.scalars(
            select(Event).where(Event.run_id == run_id).order_by(Event.seq)
        ).all()
        assert [e.seq for e in events] == [1, 2, 3, 4]
        assert [e.payload["state"] for e in events] == ["RUNNING", "PAUSED", "RUNNING", "COMPLETED"]
        assert events[-1].payload["previous"] == "RUNNING"
        assert stored.event_seq == 4


def test_a_concurrent_change_wins_over_a_stale_view(db) -> None:  # type: ignore[no-untyped-def]
    with db.write() as session:
        user = auth.create_user(session, "u")
        run_id = _run(session, user.id).id
    with db.write() as session:
        stale = session.get(Run, run_id)
        # someone else cancels the run meanwhile
        session.execute(update(Run).where(Run.id == run_id).values(state="CANCELLED"))
        with pytest.raises(TransitionError) as info:
            transition(session, stale, Action.START)
        assert info.value.state is RunState.CANCELLED
        assert stale.state == "CANCELLED"
    with db.read() as session:
        assert session.scalars(select(Event).where(Event.run_id == run_id)).all() == []
