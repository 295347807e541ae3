"""One attempt of a webhook delivery, as the workers' delivery task makes it.

The body is the delivery's, fixed when it was created (`body`): every attempt sends the same
bytes, each signed afresh with its own timestamp (signing.py). A 2xx answer delivers it;
anything else (another status, a redirect, which is not followed, a timeout, a refused
connection) is a failed attempt, tried again after `backoff_s` until
`GAITLAB_WEBHOOK_MAX_ATTEMPTS` are spent. A URL whose host no longer resolves to an address
a webhook may use (addresses.py) fails the delivery at once. Every attempt is a
`WebhookAttempt` row: its number, status code or error, and duration. The database keeps the
count, so a redelivered or duplicated message never makes more attempts than allowed, and the
workers' watchdog sends again the message of a pending delivery that is long overdue.
"""

from __future__ import annotations

import datetime as dt
import json
import time
from dataclasses import dataclass
from typing import Any

import httpx
from sqlalchemy import select

from backend import tasknames
from backend.db import Database
from backend.models import Webhook, WebhookAttempt, WebhookDelivery, utcnow
from backend.settings import Settings
from backend.webhooks import addresses, signing

MAX_BACKOFF_S = 3600.0


@dataclass(frozen=True)
class Outcome:
    text: str
    retry_in_s: float | None = None  # when the next attempt is due, if there is one


def backoff_s(settings: Settings, attempt: int) -> float:
    """The wait after the `attempt`-th failed attempt: base · 2^(attempt − 1), capped."""
    return float(min(MAX_BACKOFF_S, settings.webhook_retry_base_s * 2 ** (attempt - 1)))


def body(delivery: WebhookDelivery) -> bytes:
    """The bytes every attempt of `delivery` sends (and signs)."""
    created = delivery.created_at.astimezone(dt.UTC).isoformat().replace("+00:00", "Z")
    document: dict[str, Any] = {
        "id": delivery.id,
        "event": delivery.event,
        "created_at": created,
        **delivery.payload,
    }
    return json.dumps(document, separators=(",", ":"), sort_keys=True).encode()


def _post(url: str, content: bytes, headers: dict[str, str], timeout_s: float) -> int:
    with (
        httpx.Client(timeout=timeout_s, follow_redirects=False, trust_env=False) as client,
        client.stream("POST", url, content=content, headers=headers) as response,
    ):
        return response.status_code  # the receiver's body is not read


def attempt(db: Database, settings: Settings, delivery_id: int) -> Outcome:
    """Make the next attempt of delivery `delivery_id` and record it."""
    with db.read() as session:
        delivery = session.get(WebhookDelivery, delivery_id)
        if delivery is None:
            return Outcome("no such delivery")
        if delivery.state != "pending":
            return Outcome(f"{delivery.state} already")
        hook = session.get(Webhook, delivery.webhook_id)
        if hook is None:
            return Outcome("no such webhook")
        if delivery.attempts >= settings.webhook_max_attempts:
            return _finish_spent(db, delivery_id)
        content = body(delivery)
        url, secret, event = hook.url, hook.secret, delivery.event
    status: int | None = None
    error: str | None = None
    final = False
    start = time.perf_counter()
    try:
        addresses.check(url, allow_private=settings.webhooks_allow_private)
        headers = signing.headers(secret, content, event=event, delivery_id=delivery_id)
        status = _post(url, content, headers, settings.webhook_timeout_s)
    except addresses.AddressError as exc:
        error = f"refused: the URL {exc}"
        final = not isinstance(exc, addresses.UnresolvedHost)
    except httpx.HTTPError as exc:
        error = f"{type(exc).__name__}: {exc}"[:1000] or type(exc).__name__
    duration_ms = (time.perf_counter() - start) * 1000.0
    ok = status is not None and 200 <= status < 300
    if status is not None and not ok and error is None and 300 <= status < 400:
        error = "redirects are not followed"
    return _record(db, settings, delivery_id, status, error, duration_ms, ok=ok, final=final)


def _record(
    db: Database,
    settings: Settings,
    delivery_id: int,
    status: int | None,
    error: str | None,
    duration_ms: float,
    *,
    ok: bool,
    final: bool,
) -> Outcome:
    now = utcnow()
    with db.write() as session:
        delivery = session.get(WebhookDelivery, delivery_id, with_for_update=True)
        if delivery is None:
            return Outcome("no such delivery")
        number = delivery.attempts + 1
        session.add(
            WebhookAttempt(
                delivery_id=delivery_id,
                attempt=number,
                status_code=status,
                error=error,
                duration_ms=round(duration_ms, 3),
                created_at=now,
            )
        )
        delivery.attempts = number
        what = f"attempt {number}: " + (str(status) if status is not None else str(error))
        if delivery.state != "pending":
            return Outcome(f"{what}; {delivery.state} already")
        if ok:
            delivery.state, delivery.finished_at, delivery.next_attempt_at = "delivered", now, None
            return Outcome(f"{what}; delivered")
        if final or number >= settings.webhook_max_attempts:
            delivery.state, delivery.finished_at, delivery.next_attempt_at = "failed", now, None
            return Outcome(f"{what}; failed")
        wait_s = backoff_s(settings, number)
        delivery.next_attempt_at = now + dt.timedelta(seconds=wait_s)
        return Outcome(f"{what}; again in {wait_s:g} s", retry_in_s=wait_s)


def _finish_spent(db: Database, delivery_id: int) -> Outcome:
    with db.write() as session:
        delivery = session.get(WebhookDelivery, delivery_id, with_for_update=True)
        if delivery is not None and delivery.state == "pending":
            delivery.state, delivery.finished_at = "failed", utcnow()
            delivery.next_attempt_at = None
    return Outcome("attempts spent; failed")


def overdue(db: Database, settings: Settings, queue: Any) -> list[int]:
    """Send again the task of every pending delivery whose next attempt is overdue by more than
    `stale_after_s` (its message was lost: a worker killed while it held it, a broker that
    forgot it), and move its due time to now so that the next pass waits as long again."""
    now = utcnow()
    threshold = now - dt.timedelta(seconds=settings.stale_after_s)
    with db.write() as session:
        due = list(
            session.scalars(
                select(WebhookDelivery)
                .where(
                    WebhookDelivery.state == "pending",
                    WebhookDelivery.next_attempt_at < threshold,
                )
                .order_by(WebhookDelivery.id)
                .limit(500)
            )
        )
        for delivery in due:
            delivery.next_attempt_at = now
        ids = [d.id for d in due]
    for delivery_id in ids:
        queue.send(tasknames.DELIVER_WEBHOOK, delivery_id)
    return ids
