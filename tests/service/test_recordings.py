"""The best gait's recording: an improvement inside the `record_every_s` window is deferred to
the first generation told after it, which records the run's latest best; a completed run's final best is recorded
before its terminal state event (so that the event stream delivers it), and so is a cancelled
run's (it is CANCELLING until then); a paused run's best is recorded at once. The worker's own steps, run in this process on a real
database, with the broker replaced by a list of the messages sent."""

from __future__ import annotations

import datetime as dt

import pytest
from sqlalchemy import update

from backend.client import Client
from backend.models import Recording, Run, utcnow
from backend.tasknames import RECORD

from .conftest import SMALL_RUN
from .factories import Sent

runner = pytest.importorskip("worker.runner")
pytestmark = pytest.mark.parametrize("database_url", ["sqlite"], indirect=True)

# a seed whose run improves after generation 0 (each test checks that it does)
RUN = {**SMALL_RUN, "duration": 0.3, "sigma0": 0.5, "seed": 5}


@pytest.fixture
def sent(monkeypatch: pytest.MonkeyPatch, settings) -> Sent:  # type: ignore[no-untyped-def]
    # a window longer than the test: every improvement after the first recording falls in it
    monkeypatch.setattr(
        runner,
        "_state",
        {"settings": settings.model_copy(update={"warm_up": False, "record_every_s": 3600.0})},
    )
    return Sent(monkeypatch)


def tell(rid: int, generation: int, sent: Sent) -> None:
    """Evaluate and tell one generation; the recordings it asks for are made at once."""
    assert runner.evaluate(rid, generation, [0, 1, 2, 3]) == 4
    runner.tell_generation(rid, generation)
    for args in sent.take(RECORD):
        runner.record_best(*args)


def recorded(client, users, rid: int) -> list[int]:  # type: ignore[no-untyped-def]
    items = client.get(f"/api/runs/{rid}/recordings", headers=users.ana).json()["items"]
    return sorted(r["generation"] for r in items)


def test_an_improvement_inside_the_window_is_recorded_after_it(client, users, db, sent) -> None:  # type: ignore[no-untyped-def]
    rid = client.post("/api/runs", json={**RUN, "generations": 50}, headers=users.ana).json()["id"]
    assert runner.start_run(rid) == "started"
    for generation in range(6):
        tell(rid, generation, sent)
    run = client.get(f"/api/runs/{rid}", headers=users.ana).json()
    best = run["best_generation"]
    assert run["state"] == "RUNNING" and best > 0, run  # improved after the first recording
    assert recorded(client, users, rid) == [0]  # inside the window: not recorded yet
    with db.write() as session:  # the window ends (it runs from the last recording asked for)
        long_ago = utcnow() - dt.timedelta(seconds=3601)
        session.execute(
            update(Recording).where(Recording.run_id == rid).values(created_at=long_ago)
        )
        session.execute(update(Run).where(Run.id == rid).values(record_sent_at=long_ago))
    tell(rid, 6, sent)
    after = client.get(f"/api/runs/{rid}", headers=users.ana).json()
    assert after["best_generation"] == best  # generation 6 did not improve: no new best
    # the next generation told records the improvement the window held back
    assert recorded(client, users, rid) == [0, best]
    latest = client.get(f"/api/runs/{rid}/recordings/latest", headers=users.ana).json()
    assert latest["generation"] == best
    assert latest["cost"] == pytest.approx(run["best_cost"])


def test_a_recording_asked_for_is_not_asked_again_while_it_is_made(client, users, sent) -> None:  # type: ignore[no-untyped-def]
    """The generations told while the best is recorded (a rollout long) do not ask for it again:
    the recording asked for opens the window as a stored one does."""
    rid = client.post("/api/runs", json={**RUN, "generations": 50}, headers=users.ana).json()["id"]
    assert runner.start_run(rid) == "started"
    assert runner.evaluate(rid, 0, [0, 1, 2, 3]) == 4  # the last evaluation tells it
    assert sent.take(RECORD) == [(rid, 0)]  # generation 0's best, not stored yet
    for generation in range(1, 4):
        assert runner.evaluate(rid, generation, [0, 1, 2, 3]) == 4
    assert sent.take(RECORD) == []
    assert recorded(client, users, rid) == []


def test_the_recording_step_records_the_latest_best(client, users, sent) -> None:  # type: ignore[no-untyped-def]
    rid = client.post("/api/runs", json={**RUN, "generations": 50}, headers=users.ana).json()["id"]
    assert runner.start_run(rid) == "started"
    for generation in range(6):
        tell(rid, generation, sent)
    best = client.get(f"/api/runs/{rid}", headers=users.ana).json()["best_generation"]
    assert best > 1
    # a message sent for an older improvement records the run's best at the time it runs
    assert runner.record_best(rid, 1) == f"recorded {best}"
    assert recorded(client, users, rid) == [0, best]
    assert runner.record_best(rid, 1) == "nothing to do"


def test_the_final_best_is_recorded_before_the_terminal_event(client, users, sent) -> None:  # type: ignore[no-untyped-def]
    rid = client.post("/api/runs", json={**RUN, "generations": 4}, headers=users.ana).json()["id"]
    assert runner.start_run(rid) == "started"
    for generation in range(4):
        tell(rid, generation, sent)
    run = client.get(f"/api/runs/{rid}", headers=users.ana).json()
    assert run["state"] == "COMPLETED" and run["best_generation"] > 0, run
    events = list(Client("", users.ana_token, http=client).events(rid))  # ends at the terminal
    kinds = [(e.kind, e.data.get("generation")) for e in events]
    final = ("recording", run["best_generation"])
    assert final in kinds, kinds
    assert events[-1].terminal and kinds.index(final) < len(kinds) - 1
    # the recording event follows its generation's event
    told = [i for i, e in enumerate(events) if e.kind == "generation"]
    assert kinds.index(final) > told[-1]
    latest = client.get(f"/api/runs/{rid}/recordings/latest", headers=users.ana).json()
    assert latest["generation"] == run["best_generation"]
    assert latest["cost"] == pytest.approx(run["best_cost"])
    # the best metrics carry the recording's human-likeness figures
    assert "human" in run["best_metrics"]
    # recorded by the step that completed the run: nothing left for a later task
    assert [args for args in sent.take(RECORD) if args[1] == run["best_generation"]] == []


def test_a_cancelled_run_records_its_best_before_the_terminal_event(client, users, sent) -> None:  # type: ignore[no-untyped-def]
    rid = client.post("/api/runs", json={**RUN, "generations": 50}, headers=users.ana).json()["id"]
    assert runner.start_run(rid) == "started"
    for generation in range(6):
        tell(rid, generation, sent)
    best = client.get(f"/api/runs/{rid}", headers=users.ana).json()["best_generation"]
    assert best > 0 and recorded(client, users, rid) == [0]  # held back by the window
    res = client.post(f"/api/runs/{rid}/cancel", headers=users.ana)
    # the best is being recorded: not terminal yet, nothing left to ask of it
    assert res.status_code == 200 and res.json()["state"] == "CANCELLING"
    assert res.json()["allowed_actions"] == ["clone", "share", "edit", "delete"]
    assert client.post(f"/api/runs/{rid}/cancel", headers=users.ana).status_code == 409
    messages = sent.take(RECORD)
    assert messages == [(rid, best)]
    assert runner.tell_generation(rid, 6) == "not running"  # a generation in flight: dropped
    assert runner.record_best(*messages[0]) == f"cancelled, recorded {best}"
    assert client.get(f"/api/runs/{rid}", headers=users.ana).json()["state"] == "CANCELLED"
    assert recorded(client, users, rid) == [0, best]
    events = list(Client("", users.ana_token, http=client).events(rid))  # ends at the terminal
    kinds = [(e.kind, e.data.get("state") or e.data.get("generation")) for e in events]
    assert kinds[-3:] == [("state", "CANCELLING"), ("recording", best), ("state", "CANCELLED")]
    assert events[-1].terminal
    assert runner.record_best(rid, best) == "nothing to do"


def test_a_cancel_with_nothing_to_record_ends_at_once(client, users, sent) -> None:  # type: ignore[no-untyped-def]
    rid = client.post("/api/runs", json={**RUN, "generations": 50}, headers=users.ana).json()["id"]
    assert runner.start_run(rid) == "started"
    tell(rid, 0, sent)  # generation 0's best is recorded at once (no recording before it)
    assert recorded(client, users, rid) == [0]
    res = client.post(f"/api/runs/{rid}/cancel", headers=users.ana)
    assert res.status_code == 200 and res.json()["state"] == "CANCELLED"
    assert sent.take(RECORD) == []
    states = [
        e.data["state"]
        for e in Client("", users.ana_token, http=client).events(rid)
        if e.kind == "state"
    ]
    assert states == ["RUNNING", "CANCELLING", "CANCELLED"]


def test_the_watchdog_ends_a_cancel_whose_recording_was_lost(client, users, db, sent) -> None:  # type: ignore[no-untyped-def]
    from backend.models import Run

    rid = client.post("/api/runs", json={**RUN, "generations": 50}, headers=users.ana).json()["id"]
    assert runner.start_run(rid) == "started"
    for generation in range(6):
        tell(rid, generation, sent)
    best = client.get(f"/api/runs/{rid}", headers=users.ana).json()["best_generation"]
    assert client.post(f"/api/runs/{rid}/cancel", headers=users.ana).json()["state"] == (
        "CANCELLING"
    )
    assert sent.take(RECORD) == [(rid, best)]  # ... and lost
    with db.write() as session:  # no progress for an hour
        session.execute(
            update(Run).where(Run.id == rid).values(progress_at=utcnow() - dt.timedelta(hours=1))
        )
    assert runner.watchdog_pass() == [(rid, "record sent")]
    for args in sent.take(RECORD):
        runner.record_best(*args)
    assert client.get(f"/api/runs/{rid}", headers=users.ana).json()["state"] == "CANCELLED"
    assert recorded(client, users, rid) == [0, best]


def test_a_paused_run_records_its_best(client, users, sent) -> None:  # type: ignore[no-untyped-def]
    rid = client.post("/api/runs", json={**RUN, "generations": 50}, headers=users.ana).json()["id"]
    assert runner.start_run(rid) == "started"
    for generation in range(6):
        tell(rid, generation, sent)
    best = client.get(f"/api/runs/{rid}", headers=users.ana).json()["best_generation"]
    assert best > 0 and recorded(client, users, rid) == [0]
    assert client.post(f"/api/runs/{rid}/pause", headers=users.ana).json()["state"] == "PAUSED"
    assert sent.take(RECORD) == [(rid, best)]


def test_a_failed_run_records_its_best_before_the_terminal_event(client, users, db, sent) -> None:  # type: ignore[no-untyped-def]
    from sqlalchemy import delete

    from backend.models import Candidate, Checkpoint

    rid = client.post("/api/runs", json={**RUN, "generations": 50}, headers=users.ana).json()["id"]
    assert runner.start_run(rid) == "started"
    for generation in range(6):
        tell(rid, generation, sent)
    best = client.get(f"/api/runs/{rid}", headers=users.ana).json()["best_generation"]
    assert best > 0 and recorded(client, users, rid) == [0]
    with db.write() as session:  # generation 6 can be neither evaluated nor asked again
        for table in (Candidate, Checkpoint):
            session.execute(delete(table).where(table.run_id == rid, table.generation == 6))
    assert runner.advance(rid) == "failed"
    events = list(Client("", users.ana_token, http=client).events(rid))
    assert events[-1].terminal and events[-1].data["state"] == "FAILED"
    assert [e.data["generation"] for e in events if e.kind == "recording"] == [0, best]
    assert recorded(client, users, rid) == [0, best]
