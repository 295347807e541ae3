"""Webhooks: created, listed, deleted and tested by their owner only; URLs checked (422s
naming the field, private addresses refused unless allowed); bodies signed so that a receiver
can verify them; deliveries retried with backoff and every attempt logged; and the three
notices of a real run (its state changes, its first generation that passes the 20 s criteria,
its stagnation) reaching a real receiver on loopback. The worker's steps run in this process
on a real database, with the broker replaced by a list of the messages sent."""

from __future__ import annotations

import datetime as dt
import json
import time
from typing import Any

import pytest
from fastapi.testclient import TestClient

from backend.app import create_app
from backend.models import WebhookDelivery
from backend.tasknames import DELIVER_WEBHOOK, RECORD
from backend.webhooks import delivery, notices, signing
from tests.receiver import receiver

from .factories import Sent

runner = pytest.importorskip("worker.runner")


@pytest.fixture
def settings(settings):  # type: ignore[no-untyped-def]
    """The receiver is on loopback: these tests allow private addresses (one test does not)."""
    return settings.model_copy(
        update={"webhooks_allow_private": True, "webhook_retry_base_s": 0.01, "warm_up": False}
    )


@pytest.fixture
def sent(monkeypatch: pytest.MonkeyPatch, settings) -> Sent:  # type: ignore[no-untyped-def]
    monkeypatch.setattr(runner, "_state", {"settings": settings})
    return Sent(monkeypatch)


def deliver_all(sent: Sent, settings, db) -> list[str]:  # type: ignore[no-untyped-def]
    """Make one attempt of every delivery sent so far, as the worker's task does."""
    return [delivery.attempt(db, settings, *args).text for args in sent.take(DELIVER_WEBHOOK)]


def create(client: TestClient, headers: dict[str, str], url: str, **fields: Any) -> dict[str, Any]:
    res = client.post("/api/webhooks", json={"url": url, **fields}, headers=headers)
    assert res.status_code == 201, res.text
    return res.json()  # type: ignore[no-any-return]


# ------------------------------------------------------------------------- the API
@pytest.mark.parametrize("database_url", ["sqlite"], indirect=True)
def test_only_the_owner_sees_deletes_and_tests_a_webhook(client, users, sent) -> None:  # type: ignore[no-untyped-def]
    hook = create(
        client,
        users.ana,
        "http://127.0.0.1:9/hook",
        description="lab",
        events=["run.state_changed"],
    )
    assert hook["secret"].startswith("whsec_") and len(hook["secret"]) > 30
    assert hook["events"] == ["run.state_changed"] and hook["stagnation_generations"] == 20
    listed = client.get("/api/webhooks", headers=users.ana).json()["items"]
    assert [h["id"] for h in listed] == [hook["id"]]
    assert "secret" not in listed[0] and hook["secret"] not in json.dumps(listed)
    assert client.get("/api/webhooks", headers=users.ben).json()["items"] == []
    for method, path in [
        ("delete", f"/api/webhooks/{hook['id']}"),
        ("post", f"/api/webhooks/{hook['id']}/test"),
        ("get", f"/api/webhooks/deliveries?webhook={hook['id']}"),
    ]:
        res = client.request(method, path, headers=users.ben)
        assert res.status_code == 404, (path, res.text)
    assert client.post(f"/api/webhooks/{hook['id']}/test", headers=users.ana).status_code == 202
    assert client.get("/api/webhooks/deliveries", headers=users.ben).json()["items"] == []
    assert len(client.get("/api/webhooks/deliveries", headers=users.ana).json()["items"]) == 1
    assert client.get("/api/webhooks").status_code == 401
    assert client.delete(f"/api/webhooks/{hook['id']}", headers=users.ana).status_code == 204
    assert client.delete(f"/api/webhooks/{hook['id']}", headers=users.ana).status_code == 404
    assert client.get("/api/webhooks/deliveries", headers=users.ana).json()["items"] == []


@pytest.mark.parametrize("database_url", ["sqlite"], indirect=True)
@pytest.mark.parametrize(
    ("body", "field"),
    [
        ({"url": "ftp://example.org/hook"}, "url"),
        ({"url": "example.org/hook"}, "url"),
        ({"url": "http:///hook"}, "url"),
        ({"url": "https://user:pw@example.org/hook"}, "url"),
        ({"url": "http://example.org:99999/"}, "url"),
        ({}, "url"),
        ({"url": "https://example.org/" + "a" * 2000}, "url"),
        ({"url": "https://example.org/", "stagnation_generations": 0}, "stagnation_generations"),
        ({"url": "https://example.org/", "events": ["run.nope"]}, "events.0"),
        ({"url": "https://example.org/", "events": []}, "events"),
        ({"url": "https://example.org/", "events": ["run.stagnated"] * 2}, "events"),
        ({"url": "https://example.org/", "secret": "mine"}, "secret"),
    ],
)
def test_a_bad_webhook_is_a_422_naming_its_field(client, users, body, field) -> None:  # type: ignore[no-untyped-def]
    res = client.post("/api/webhooks", json=body, headers=users.ana)
    assert res.status_code == 422, res.text
    assert field in [e["field"] for e in res.json()["errors"]], res.json()
    assert client.get("/api/webhooks", headers=users.ana).json()["items"] == []


@pytest.mark.parametrize("database_url", ["sqlite"], indirect=True)
@pytest.mark.parametrize(
    "url",
    [
        "http://127.0.0.1:8000/hook",
        "http://localhost/hook",
        "http://[::1]/hook",
        "http://10.1.2.3/hook",
        "http://192.168.0.10/hook",
        "http://169.254.169.254/latest/meta-data/",
        "http://[::ffff:127.0.0.1]/hook",
        "http://0.0.0.0/hook",
    ],
)
def test_private_addresses_are_refused_unless_allowed(settings, db, users, url) -> None:  # type: ignore[no-untyped-def]
    closed = settings.model_copy(update={"webhooks_allow_private": False})
    with TestClient(create_app(closed, db)) as client:
        res = client.post("/api/webhooks", json={"url": url}, headers=users.ana)
    assert res.status_code == 422, res.text
    [error] = res.json()["errors"]
    assert error["field"] == "url" and "GAITLAB_WEBHOOKS_ALLOW_PRIVATE" in error["reason"]
    with TestClient(create_app(settings, db)) as client:  # allowed
        assert client.post("/api/webhooks", json={"url": url}, headers=users.ana).status_code == 201


@pytest.mark.parametrize("database_url", ["sqlite"], indirect=True)
def test_a_delivery_to_a_host_that_became_private_fails_at_once(
    settings, db, client, users, sent
) -> None:  # type: ignore[no-untyped-def]
    hook = create(client, users.ana, "http://127.0.0.1:9/hook")
    client.post(f"/api/webhooks/{hook['id']}/test", headers=users.ana)
    closed = settings.model_copy(update={"webhooks_allow_private": False})
    [(delivery_id,)] = sent.take(DELIVER_WEBHOOK)
    outcome = delivery.attempt(db, closed, delivery_id)
    assert outcome.retry_in_s is None and outcome.text.endswith("failed"), outcome
    [item] = client.get("/api/webhooks/deliveries", headers=users.ana).json()["items"]
    assert item["state"] == "failed" and item["log"][0]["status_code"] is None
    assert "GAITLAB_WEBHOOKS_ALLOW_PRIVATE" in item["log"][0]["error"]


# ------------------------------------------------------------------------- signing, retries
@pytest.mark.parametrize("database_url", ["sqlite"], indirect=True)
def test_a_test_delivery_is_signed_over_its_timestamp_and_raw_body(
    settings, db, client, users, sent
) -> None:  # type: ignore[no-untyped-def]
    with receiver() as rx:
        hook = create(client, users.ana, rx.url)
        res = client.post(f"/api/webhooks/{hook['id']}/test", headers=users.ana)
        assert res.status_code == 202 and res.json()["state"] == "pending"
        assert deliver_all(sent, settings, db) == ["attempt 1: 200; delivered"]
        [got] = rx.requests
    headers, body = got.headers, got.body
    assert got.json["event"] == "webhook.test" and got.json["id"] == res.json()["id"]
    assert headers["x-gaitlab-event"] == "webhook.test"
    assert headers["x-gaitlab-delivery"] == str(res.json()["id"])
    stamp, mac = headers["x-gaitlab-timestamp"], headers["x-gaitlab-signature"]
    assert abs(int(stamp) - time.time()) < 60 and mac.startswith("sha256=")
    assert signing.verify(hook["secret"], body, stamp, mac)
    # what a receiver refuses: another secret, a changed body, a replay with a new timestamp,
    # an old request
    assert not signing.verify("whsec_other", body, stamp, mac)
    assert not signing.verify(hook["secret"], body.replace(b"test", b"tesT"), stamp, mac)
    assert not signing.verify(hook["secret"], body, str(int(stamp) + 1), mac)
    assert not signing.verify(hook["secret"], body, stamp, mac, now=int(stamp) + 301)
    # the README's receiver code, as written there
    import hashlib
    import hmac

    expected = (
        "sha256="
        + hmac.new(
            hook["secret"].encode(), stamp.encode() + b"." + body, hashlib.sha256
        ).hexdigest()
    )
    assert hmac.compare_digest(expected, mac)
    [item] = client.get("/api/webhooks/deliveries", headers=users.ana).json()["items"]
    assert item["state"] == "delivered" and item["attempts"] == 1
    [attempt] = item["log"]
    assert attempt["attempt"] == 1 and attempt["status_code"] == 200 and attempt["error"] is None
    assert attempt["duration_ms"] > 0


@pytest.mark.parametrize("database_url", ["sqlite"], indirect=True)
def test_failed_attempts_back_off_exponentially_until_they_are_spent(
    settings, db, client, users, sent
) -> None:  # type: ignore[no-untyped-def]
    tight = settings.model_copy(update={"webhook_max_attempts": 3, "webhook_retry_base_s": 5.0})
    with receiver([500, 503, 500, 200]) as rx:
        hook = create(client, users.ana, rx.url)
        client.post(f"/api/webhooks/{hook['id']}/test", headers=users.ana)
        [(delivery_id,)] = sent.take(DELIVER_WEBHOOK)
        waits = []
        for _ in range(4):
            before = dt.datetime.now(dt.UTC)
            outcome = delivery.attempt(db, tight, delivery_id)
            waits.append(outcome.retry_in_s)
            if outcome.retry_in_s is not None:
                with db.read() as session:
                    due = session.get(WebhookDelivery, delivery_id).next_attempt_at
                assert due - before >= dt.timedelta(seconds=outcome.retry_in_s)
        assert len(rx.requests) == 3  # the fourth finds the delivery failed
        bodies = {r.body for r in rx.requests}
        assert len(bodies) == 1  # every attempt sends the same body
    assert waits == [5.0, 10.0, None, None]
    [item] = client.get("/api/webhooks/deliveries", headers=users.ana).json()["items"]
    assert item["state"] == "failed" and item["attempts"] == 3
    assert [(a["attempt"], a["status_code"]) for a in item["log"]] == [(1, 500), (2, 503), (3, 500)]


@pytest.mark.parametrize("database_url", ["sqlite"], indirect=True)
def test_the_celery_task_retries_a_failed_attempt_with_its_backoff(
    settings, db, client, users, sent, monkeypatch
) -> None:  # type: ignore[no-untyped-def]
    from celery.exceptions import Retry

    from worker import tasks

    with receiver([500, 200]) as rx:
        hook = create(client, users.ana, rx.url)
        client.post(f"/api/webhooks/{hook['id']}/test", headers=users.ana)
        [(delivery_id,)] = sent.take(DELIVER_WEBHOOK)
        countdowns: list[float] = []
        retry = tasks.deliver_webhook.retry

        def recorded_retry(*args: Any, **kwargs: Any) -> Any:
            countdowns.append(kwargs["countdown"])
            return retry(*args, **kwargs)

        monkeypatch.setattr(tasks.deliver_webhook, "retry", recorded_retry)
        result = tasks.deliver_webhook.apply(args=[delivery_id])  # eager: a retry runs at once
        assert result.get() == "attempt 2: 200; delivered", result
        assert len(rx.requests) == 2
    assert countdowns == [settings.webhook_retry_base_s]
    [item] = client.get("/api/webhooks/deliveries", headers=users.ana).json()["items"]
    assert item["state"] == "delivered"
    assert [(a["attempt"], a["status_code"]) for a in item["log"]] == [(1, 500), (2, 200)]
    assert Retry  # the task raised Celery's Retry in between (the countdowns above)


@pytest.mark.parametrize("database_url", ["sqlite"], indirect=True)
def test_the_watchdog_sends_an_overdue_delivery_again(settings, db, client, users, sent) -> None:  # type: ignore[no-untyped-def]
    hook = create(client, users.ana, "http://127.0.0.1:9/hook")
    client.post(f"/api/webhooks/{hook['id']}/test", headers=users.ana)
    [(delivery_id,)] = sent.take(DELIVER_WEBHOOK)  # and lost
    assert runner.webhook_pass() == []  # not overdue yet
    with db.write() as session:
        row = session.get(WebhookDelivery, delivery_id)
        row.next_attempt_at = row.next_attempt_at - dt.timedelta(seconds=settings.stale_after_s + 1)
    assert runner.webhook_pass() == [delivery_id]
    assert sent.take(DELIVER_WEBHOOK) == [(delivery_id,)]
    assert runner.webhook_pass() == []  # its due time moved on


# ------------------------------------------------------------------------- a real run's notices
# warm-started from the shipped planar walk (which passes the 20 s criteria), over 20 s
# σ₀ small: every candidate stays near the shipped walk (an optimum of this objective), so each
# walks its 20 s and the best cost soon stops falling (a larger step makes some candidates fall,
# and whether a generation improves then hangs on the last bits of the machine's BLAS)
RUN = {
    "preset": "planar-walk-1.25",
    "warm_start": {"controller": "planar-walk-1.25"},
    "duration": 20,
    "popsize": 4,
    "generations": 6,
    "sigma0": 0.01,
    "seed": 3,
}


def passes(metrics: dict[str, Any], target: float) -> bool:
    """bench/gaits.py's 20 s check, on what a generation's stored best holds."""
    return (
        metrics["fall_time"] is None
        and metrics["duration_s"] >= 20
        and abs(metrics["speed_last_half"] - target) <= 0.1
    )


@pytest.mark.parametrize("database_url", ["sqlite"], indirect=True)
def test_a_real_run_notifies_its_states_its_criteria_and_its_stagnation(
    settings, db, client, users, sent
) -> None:  # type: ignore[no-untyped-def]
    with receiver() as rx, receiver() as rx2, receiver() as other:
        hook = create(client, users.ana, rx.url, stagnation_generations=1)
        create(client, users.ana, rx2.url, stagnation_generations=2, events=["run.stagnated"])
        create(client, users.ben, other.url)  # ben's webhook hears nothing of ana's run
        rid = client.post("/api/runs", json=RUN, headers=users.ana).json()["id"]
        assert runner.start_run(rid) == "started"
        for generation in range(RUN["generations"]):
            assert runner.evaluate(rid, generation, [0, 1, 2, 3]) == 4
            runner.tell_generation(rid, generation)
            for args in sent.take(RECORD):
                runner.record_best(*args)
        run = client.get(f"/api/runs/{rid}", headers=users.ana).json()
        assert run["state"] == "COMPLETED", run
        outcomes = deliver_all(sent, settings, db)
        assert outcomes and all(o.endswith("delivered") for o in outcomes), outcomes
        assert other.requests == []
    for got in rx.requests:  # every one signed
        assert signing.verify(
            hook["secret"],
            got.body,
            got.headers["x-gaitlab-timestamp"],
            got.headers["x-gaitlab-signature"],
        )
    bodies = [r.json for r in rx.requests]
    states = [
        (b["data"]["previous"], b["data"]["state"])
        for b in bodies
        if b["event"] == "run.state_changed"
    ]
    assert states == [("QUEUED", "RUNNING"), ("RUNNING", "COMPLETED")]
    assert all(b["run"]["id"] == rid and b["webhook_id"] == hook["id"] for b in bodies)

    generations = client.get(f"/api/runs/{rid}/generations", headers=users.ana).json()["items"]
    target = 1.25
    passing = [g["index"] for g in generations if passes(g["best_metrics"], target)]
    assert passing, [g["best_metrics"] for g in generations]  # the shipped walk walks on
    criteria = [b for b in bodies if b["event"] == "run.criteria_met"]
    assert [b["data"]["generation"] for b in criteria] == passing[:1]  # the first one, once
    first = generations[passing[0]]["best_metrics"]
    assert criteria[0]["data"]["speed"] == pytest.approx(first["speed_last_half"])
    assert criteria[0]["data"]["fall_time"] is None and criteria[0]["data"]["duration_s"] >= 20

    def stagnations(n: int) -> list[tuple[int, int]]:
        """(generation, best generation) of each generation that is the n-th in a row in
        which the run's best cost did not fall: once per plateau."""
        expected, best_at = [], 0
        for g in generations[1:]:
            if g["run_best_cost"] < generations[g["index"] - 1]["run_best_cost"]:
                best_at = g["index"]
            elif g["index"] - best_at == n:
                expected.append((g["index"], best_at))
        return expected

    def stagnated(requests: list[Any]) -> list[tuple[int, int]]:
        return [
            (r.json["data"]["generation"], r.json["data"]["best_generation"])
            for r in requests
            if r.json["event"] == "run.stagnated"
        ]

    assert stagnations(1), [g["run_best_cost"] for g in generations]
    assert stagnated(rx.requests) == stagnations(1)
    assert stagnated(rx2.requests) == stagnations(2)
    assert {r.json["event"] for r in rx2.requests} <= {"run.stagnated"}
    order = [b["event"] for b in bodies]
    assert order[0] == "run.state_changed" and order[-1] == "run.state_changed"


@pytest.mark.parametrize("database_url", ["sqlite"], indirect=True)
def test_a_webhook_hears_only_the_events_it_chose(settings, db, client, users, sent) -> None:  # type: ignore[no-untyped-def]
    with receiver() as rx:
        create(client, users.ana, rx.url, events=["run.criteria_met"])
        rid = client.post(
            "/api/runs", json={**RUN, "duration": 0.5, "generations": 1}, headers=users.ana
        ).json()["id"]
        assert runner.start_run(rid) == "started"
        runner.evaluate(rid, 0, [0, 1, 2, 3])
        runner.tell_generation(rid, 0)
        assert client.get(f"/api/runs/{rid}", headers=users.ana).json()["state"] == "COMPLETED"
        assert deliver_all(sent, settings, db) == []  # two state changes, none chosen
        assert rx.requests == []


def test_the_criteria_are_the_gait_librarys() -> None:
    gaits = pytest.importorskip("bench.gaits")
    assert notices.SPEED_TOLERANCE == gaits.SPEED_TOLERANCE
    assert notices.CRITERIA_DURATION_S == 2 * gaits.SPEED_WINDOW_S  # the last half is its window
    target = 1.25
    walk = {
        "duration_s": 20.0,
        "fell": False,
        "fall_time": None,
        "speed_last_half": 1.3,
        "mean_speed": 1.1,
    }
    assert notices.criteria(walk, target) is not None
    assert notices.criteria({**walk, "speed_last_half": 1.36}, target) is None
    assert notices.criteria({**walk, "duration_s": 10.0}, target) is None
    assert notices.criteria({**walk, "fell": True, "fall_time": 12.0}, target) is None
