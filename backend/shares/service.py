"""Share links: an unguessable, revocable token that reads one run and nothing else."""

from __future__ import annotations

from sqlalchemy import select
from sqlalchemy.orm import Session

from backend.auth import tokens
from backend.models import ShareLink, User, utcnow


def create_share(
    session: Session, run_id: int, user: User, label: str = ""
) -> tuple[ShareLink, str]:
    secret = tokens.new_token(tokens.SHARE_PREFIX)
    link = ShareLink(
        run_id=run_id,
        created_by=user.id,
        label=label,
        lookup=tokens.lookup_key(secret),
        digest=tokens.digest(secret),
    )
    session.add(link)
    session.flush()
    return link, secret


def shares_of(session: Session, run_id: int) -> list[ShareLink]:
    return list(
        session.scalars(select(ShareLink).where(ShareLink.run_id == run_id).order_by(ShareLink.id))
    )


def revoke(session: Session, link: ShareLink) -> None:
    if link.revoked_at is None:
        link.revoked_at = utcnow()
