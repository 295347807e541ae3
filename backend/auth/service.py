"""Users, API tokens and authentication."""

from __future__ import annotations

import datetime as dt
import logging
from dataclasses import dataclass

from sqlalchemy import func, select
from sqlalchemy.orm import Session

from backend.auth import tokens
from backend.models import ApiToken, Run, ShareLink, User, utcnow

log = logging.getLogger(__name__)
LAST_USED_RESOLUTION = dt.timedelta(minutes=1)


@dataclass(frozen=True)
class Principal:
    """Who is asking: a user (through an API token) or a share link (one run, read-only)."""

    user: User | None = None
    share: ShareLink | None = None
    token_id: int | None = None
    last_used_at: dt.datetime | None = None

    @property
    def needs_touch(self) -> bool:
        if self.token_id is None:
            return False
        return self.last_used_at is None or utcnow() - self.last_used_at > LAST_USED_RESOLUTION

    @property
    def is_admin(self) -> bool:
        return self.user is not None and self.user.is_admin

    def can_read(self, run: Run, visibility: str = "owner") -> bool:
        """A share link reads its run; a user reads what `user_may_read` allows."""
        if self.user is not None:
            return user_may_read(self.user, run, visibility)
        return self.share is not None and self.share.run_id == run.id


def user_may_read(user: User, run: Run, visibility: str = "owner") -> bool:
    """Owners are isolated from each other: a run is read by its owner and the admins, or by
    every user when the service is configured for a lab that shares its runs ("lab")."""
    return visibility == "lab" or user.is_admin or user.id == run.owner_id


def user_may_change(user: User, run: Run) -> bool:
    return user.is_admin or user.id == run.owner_id


class NameTaken(Exception):
    pass


def create_user(session: Session, name: str, *, is_admin: bool = False) -> User:
    if session.scalar(select(User).where(User.name == name)) is not None:
        raise NameTaken(name)
    user = User(name=name, is_admin=is_admin)
    session.add(user)
    session.flush()
    return user


def issue_token(
    session: Session, user: User, name: str = "", *, token: str | None = None
) -> tuple[ApiToken, str]:
    """Store a new token for `user`; returns the row and the secret (shown once)."""
    secret = token or tokens.new_token(tokens.API_PREFIX)
    if len(secret) < tokens.MIN_LENGTH:
        raise ValueError(f"a token needs at least {tokens.MIN_LENGTH} characters")
    row = ApiToken(
        user_id=user.id, name=name, lookup=tokens.lookup_key(secret), digest=tokens.digest(secret)
    )
    session.add(row)
    session.flush()
    return row, secret


def ensure_admin(session: Session, name: str = "admin", token: str | None = None) -> str | None:
    """Make sure an admin exists; returns a new token for it, or None when nothing was needed.

    With `token` (GAITLAB_ADMIN_TOKEN) that exact token is made valid for the admin, unless it
    was revoked: a revoked token stays revoked (`gaitlab migrate` runs on every start, and must
    not bring back a token an admin revoked); the operator sets a new value instead.
    """
    admin = session.scalar(select(User).where(User.name == name))
    if admin is None:
        admin = create_user(session, name, is_admin=True)
    elif not admin.is_admin:
        admin.is_admin = True
    if token is not None:
        existing = session.scalar(
            select(ApiToken).where(ApiToken.lookup == tokens.lookup_key(token))
        )
        if existing is not None and tokens.matches(token, existing.digest):
            if existing.revoked_at is not None:
                log.warning("GAITLAB_ADMIN_TOKEN was revoked and stays revoked: set a new value")
            return None
        issue_token(session, admin, "GAITLAB_ADMIN_TOKEN", token=token)
        return token
    _, secret = issue_token(session, admin, "local admin")
    return secret


def authenticate(session: Session, secret: str) -> Principal | None:
    """The principal a bearer secret stands for, or None."""
    lookup = tokens.lookup_key(secret)
    if secret.startswith(tokens.SHARE_PREFIX):
        share = session.scalar(select(ShareLink).where(ShareLink.lookup == lookup))
        if share is None or share.revoked_at is not None:
            return None
        if not tokens.matches(secret, share.digest):
            return None
        return Principal(share=share)
    row = session.scalar(select(ApiToken).where(ApiToken.lookup == lookup))
    if row is None or row.revoked_at is not None or not tokens.matches(secret, row.digest):
        return None
    return Principal(user=row.user, token_id=row.id, last_used_at=row.last_used_at)


def touch_token(session: Session, token_id: int) -> None:
    """Record that a token was used (callers do it at most once a minute per token)."""
    row = session.get(ApiToken, token_id)
    if row is not None:
        row.last_used_at = utcnow()


def count_active_tokens(session: Session, user: User) -> int:
    """The user's tokens that are not revoked, counted with the user's row locked (PostgreSQL;
    SQLite serializes writers), so that concurrent creations see each other."""
    session.execute(select(User.id).where(User.id == user.id).with_for_update())
    return int(
        session.scalar(
            select(func.count())
            .select_from(ApiToken)
            .where(ApiToken.user_id == user.id, ApiToken.revoked_at.is_(None))
        )
        or 0
    )


def list_tokens(session: Session, user: User) -> list[ApiToken]:
    return list(
        session.scalars(select(ApiToken).where(ApiToken.user_id == user.id).order_by(ApiToken.id))
    )


def revoke_token(session: Session, user: User, token_id: int) -> bool:
    row = session.get(ApiToken, token_id)
    if row is None or (row.user_id != user.id and not user.is_admin):
        return False
    if row.revoked_at is None:
        row.revoked_at = utcnow()
    return True
