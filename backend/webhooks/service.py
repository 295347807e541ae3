"""Webhooks and their deliveries in the database: a user's own, and nobody else's."""

from __future__ import annotations

import secrets
from typing import Any

from sqlalchemy import func, select
from sqlalchemy.orm import Session

from backend.models import User, Webhook, WebhookAttempt, WebhookDelivery, utcnow
from backend.webhooks import signing
from backend.webhooks.notices import send_after_commit
from backend.webhooks.schemas import TEST_EVENT, WebhookCreate

#: the deliveries a listing shows, newest first
DELIVERIES_SHOWN = 50


def create(session: Session, user: User, body: WebhookCreate) -> tuple[Webhook, str]:
    secret = signing.new_secret()
    hook = Webhook(
        user_id=user.id,
        url=body.url,
        description=body.description,
        secret=secret,
        events=list(body.events),
        stagnation_generations=body.stagnation_generations,
        created_at=utcnow(),
    )
    session.add(hook)
    session.flush()
    return hook, secret


def count(session: Session, user: User) -> int:
    """The user's webhooks, the user's row locked so that two creations count in turn."""
    session.execute(select(User.id).where(User.id == user.id).with_for_update())
    return int(
        session.scalar(select(func.count(Webhook.id)).where(Webhook.user_id == user.id)) or 0
    )


def webhooks_of(session: Session, user: User) -> list[Webhook]:
    return list(
        session.scalars(select(Webhook).where(Webhook.user_id == user.id).order_by(Webhook.id))
    )


def owned(session: Session, user: User, webhook_id: int) -> Webhook | None:
    """The user's webhook `webhook_id` (None for another user's: theirs are not to be known)."""
    hook = session.get(Webhook, webhook_id)
    return hook if hook is not None and hook.user_id == user.id else None


def delete(session: Session, hook: Webhook) -> None:
    session.delete(hook)  # its deliveries and their attempts go with it (ON DELETE CASCADE)


def send_test(session: Session, hook: Webhook) -> WebhookDelivery:
    """A test delivery to `hook`, sent once this transaction commits."""
    now = utcnow()
    delivery = WebhookDelivery(
        webhook_id=hook.id,
        run_id=None,
        event=TEST_EVENT,
        key=f"test:{secrets.token_hex(8)}",
        payload={
            "webhook_id": hook.id,
            "run": None,
            "data": {"message": "a test delivery from gaitlab", "url": hook.url},
        },
        state="pending",
        attempts=0,
        next_attempt_at=now,
        created_at=now,
    )
    session.add(delivery)
    session.flush()
    send_after_commit(session, [delivery.id])
    return delivery


def deliveries(
    session: Session, user: User, webhook_id: int | None = None, limit: int = DELIVERIES_SHOWN
) -> list[tuple[WebhookDelivery, list[WebhookAttempt]]]:
    """The user's latest deliveries (of one webhook, or of all), newest first, with their
    attempts in order."""
    query = (
        select(WebhookDelivery)
        .join(Webhook, Webhook.id == WebhookDelivery.webhook_id)
        .where(Webhook.user_id == user.id)
        .order_by(WebhookDelivery.id.desc())
        .limit(limit)
    )
    if webhook_id is not None:
        query = query.where(WebhookDelivery.webhook_id == webhook_id)
    rows = list(session.scalars(query))
    attempts: dict[int, list[WebhookAttempt]] = {r.id: [] for r in rows}
    if rows:
        for a in session.scalars(
            select(WebhookAttempt)
            .where(WebhookAttempt.delivery_id.in_(list(attempts)))
            .order_by(WebhookAttempt.delivery_id, WebhookAttempt.attempt)
        ):
            attempts[a.delivery_id].append(a)
    return [(r, attempts[r.id]) for r in rows]


def delivery_out(delivery: WebhookDelivery, attempts: list[WebhookAttempt]) -> dict[str, Any]:
    return {
        "id": delivery.id,
        "webhook_id": delivery.webhook_id,
        "run_id": delivery.run_id,
        "event": delivery.event,
        "state": delivery.state,
        "attempts": delivery.attempts,
        "next_attempt_at": delivery.next_attempt_at,
        "created_at": delivery.created_at,
        "finished_at": delivery.finished_at,
        "payload": delivery.payload,
        "log": [
            {
                "attempt": a.attempt,
                "status_code": a.status_code,
                "error": a.error,
                "duration_ms": a.duration_ms,
                "created_at": a.created_at,
            }
            for a in attempts
        ],
    }
