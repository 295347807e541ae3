"""Revoking a share link or an API token closes the event streams open with it, within a few
seconds, while the run goes on: on the embedded stack (SQLite, streams poll) and on the
production one (PostgreSQL, Redis pub/sub wakes the streams and carries the revocation)."""

from __future__ import annotations

import threading
import time
import uuid
from collections.abc import Iterator
from typing import Any

import pytest
from fastapi.testclient import TestClient

from backend.app import create_app
from backend.db import Database
from backend.events.store import append_event
from backend.models import Run
from backend.runs.state import Action, transition
from backend.settings import Settings
from tests.service.conftest import SMALL_RUN, Users

CLOSE_WITHIN_S = 5.0


@pytest.fixture
def stack_settings(settings: Settings, database_url: str) -> Settings:
    """SQLite: the embedded default's polling (0.5 s); PostgreSQL: with Redis, as in production."""
    changes: dict[str, Any] = {"sse_poll_interval_s": 0.5, "sse_ping_interval_s": 15.0}
    if not database_url.startswith("sqlite"):
        import redis

        url = "redis://127.0.0.1:6379/15"
        try:
            redis.Redis.from_url(url).ping()
        except redis.RedisError:
            pytest.skip("Redis is not running on 127.0.0.1:6379")
        # the periodic check is pushed out of the way: only the notice on Redis can close
        # the stream in time
        changes |= {
            "redis_url": url,
            "deployment": f"test-{uuid.uuid4().hex[:8]}",
            "sse_credential_check_s": 60.0,
        }
    return settings.model_copy(update=changes)


@pytest.fixture
def live(stack_settings: Settings, db: Database) -> Iterator[tuple[TestClient, TestClient]]:
    """Two API processes on one database (and one Redis): streams are opened on the first,
    credentials revoked on the second."""
    with (
        TestClient(create_app(stack_settings, db)) as one,
        TestClient(create_app(stack_settings, db)) as other,
    ):
        yield one, other


class Producer(threading.Thread):
    """A run that goes on: an event every 0.1 s until stopped."""

    def __init__(self, db: Database, run_id: int):
        super().__init__(daemon=True)
        self.db, self.run_id = db, run_id
        self.halt = threading.Event()

    def run(self) -> None:
        n = 0
        while not self.halt.wait(0.1):
            n += 1
            with self.db.write() as session:
                append_event(session, self.run_id, "note", {"run_id": self.run_id, "n": n})


def running_run(client: TestClient, db: Database, users: Users) -> int:
    rid = int(client.post("/api/runs", json=SMALL_RUN, headers=users.ana).json()["id"])
    with db.write() as session:
        transition(session, session.get(Run, rid), Action.START)
    return rid


def stream_until_closed(
    client: TestClient, rid: int, secret: str, revoke: Any, *, query: bool = False
) -> tuple[int, float]:
    """Open the stream with `secret`, revoke it once two events arrived; returns the events
    seen and the seconds from the revocation to the end of the stream."""
    revoked_at: float | None = None
    seen = 0
    url = f"/api/runs/{rid}/events"
    kwargs: dict[str, Any] = (
        {"params": {"access_token": secret}}
        if query
        else {"headers": {"Authorization": f"Bearer {secret}"}}
    )
    with client.stream("GET", url, **kwargs) as response:
        assert response.status_code == 200
        for line in response.iter_lines():
            if line.startswith("id: "):
                seen += 1
                if seen == 2 and revoked_at is None:
                    revoke()
                    revoked_at = time.monotonic()
            if revoked_at is not None:
                assert time.monotonic() - revoked_at < CLOSE_WITHIN_S + 10, "never closed"
    assert revoked_at is not None
    return seen, time.monotonic() - revoked_at


def test_revoking_a_share_link_closes_its_open_streams(live, db, users) -> None:  # type: ignore[no-untyped-def]
    live, other = live
    rid = running_run(live, db, users)
    share = live.post(f"/api/runs/{rid}/shares", headers=users.ana).json()
    producer = Producer(db, rid)
    producer.start()
    try:
        revoke = lambda: other.delete(f"/api/shares/{share['id']}", headers=users.ana)  # noqa: E731
        _, took = stream_until_closed(live, rid, share["token"], revoke, query=True)
        print(f"closed {took:.2f} s after the revocation")
        assert took < CLOSE_WITHIN_S, f"the stream went on {took:.1f} s after the revocation"
        # the run goes on, and the link opens nothing any more
        again = live.get(f"/api/runs/{rid}/events?access_token={share['token']}")
        assert again.status_code == 401
        assert live.get(f"/api/runs/{rid}", headers=users.ana).json()["state"] == "RUNNING"
    finally:
        producer.halt.set()
        producer.join()


def test_revoking_an_api_token_closes_its_open_streams(live, db, users) -> None:  # type: ignore[no-untyped-def]
    live, other = live
    rid = running_run(live, db, users)
    laptop = live.post("/api/tokens", json={"name": "laptop"}, headers=users.ana).json()
    producer = Producer(db, rid)
    producer.start()
    try:
        revoke = lambda: other.delete(f"/api/tokens/{laptop['id']}", headers=users.ana)  # noqa: E731
        _, took = stream_until_closed(live, rid, laptop["token"], revoke)
        print(f"closed {took:.2f} s after the revocation")
        assert took < CLOSE_WITHIN_S, f"the stream went on {took:.1f} s after the revocation"
        # a stream of another token of the same user is not closed by it
        with live.stream("GET", f"/api/runs/{rid}/events", headers=users.ana) as response:
            ids = 0
            started = time.monotonic()
            for line in response.iter_lines():
                ids += line.startswith("id: ")
                if time.monotonic() - started > 3:
                    break
        assert ids >= 10
    finally:
        producer.halt.set()
        producer.join()
