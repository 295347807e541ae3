"""The per-run event log that Server-Sent Events replay.

`append_event` takes the next sequence number with one atomic `UPDATE … RETURNING` (which also
row-locks the run on PostgreSQL until commit, so sequence numbers have no gaps or repeats) and
marks the session so that listeners are woken once the transaction commits; the webhook
deliveries an event calls for are created in the same transaction (backend/webhooks/notices.py).
"""

from __future__ import annotations

from typing import Any

from sqlalchemy import select, update
from sqlalchemy.orm import Session
from sqlalchemy.orm.attributes import set_committed_value
from sqlalchemy.orm.util import identity_key

from backend.db import NOTIFY_KEY, notify_after_commit
from backend.models import Event, Run
from backend.webhooks import notices

__all__ = ["NOTIFY_KEY", "append_event", "events_after"]


def append_event(session: Session, run_id: int, kind: str, payload: dict[str, Any]) -> int:
    seq = session.execute(
        update(Run)
        .where(Run.id == run_id)
        .values(event_seq=Run.event_seq + 1)
        .returning(Run.event_seq)
        .execution_options(synchronize_session=False)
    ).scalar_one()
    run = session.identity_map.get(identity_key(Run, run_id))
    if run is not None:
        set_committed_value(run, "event_seq", seq)
    session.add(Event(run_id=run_id, seq=seq, kind=kind, payload=payload))
    notify_after_commit(session, run_id)
    notices.on_event(session, run_id, seq, kind, payload)  # the webhooks it calls for
    return seq


def events_after(session: Session, run_id: int, after: int, limit: int = 500) -> list[Event]:
    return list(
        session.scalars(
            select(Event)
            .where(Event.run_id == run_id, Event.seq > after)
            .order_by(Event.seq)
            .limit(limit)
        )
    )
