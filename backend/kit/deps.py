"""FastAPI dependencies: the app context and who is asking."""

from __future__ import annotations

from typing import Annotated

from fastapi import Depends, Path, Request
from fastapi.security import HTTPAuthorizationCredentials, HTTPBearer

from backend.auth import service as auth
from backend.auth.service import Principal
from backend.kit.context import AppContext
from backend.kit.errors import MAX_ID, ApiError, forbidden, unauthorized
from backend.kit.ratelimit import Limiter, retry_after
from backend.models import User

RunId = Annotated[int, Path(ge=1, le=MAX_ID, description="the run's id")]
ItemId = Annotated[int, Path(ge=1, le=MAX_ID)]

bearer = HTTPBearer(auto_error=False, description="an API token (gla_…) or a share token (gls_…)")


def get_ctx(request: Request) -> AppContext:
    return request.app.state.ctx  # type: ignore[no-any-return]


Ctx = Annotated[AppContext, Depends(get_ctx)]


def _secret(request: Request, credentials: HTTPAuthorizationCredentials | None) -> str | None:
    if credentials is not None and credentials.scheme.lower() == "bearer":
        return credentials.credentials
    if request.method in ("GET", "HEAD"):
        return request.query_params.get("access_token")
    return None


def get_principal(
    request: Request,
    ctx: Ctx,
    credentials: Annotated[HTTPAuthorizationCredentials | None, Depends(bearer)],
) -> Principal:
    secret = _secret(request, credentials)
    if not secret:
        raise unauthorized("missing credential: send Authorization: Bearer <token>")
    with ctx.db.read() as session:
        principal = auth.authenticate(session, secret)
    if principal is None:
        raise unauthorized("invalid or revoked token")
    if principal.needs_touch and principal.token_id is not None:
        with ctx.db.write() as session:
            auth.touch_token(session, principal.token_id)
    return principal


CurrentPrincipal = Annotated[Principal, Depends(get_principal)]


def get_user(principal: CurrentPrincipal) -> User:
    if principal.user is None:
        raise forbidden("a share link gives read-only access to one run")
    return principal.user


CurrentUser = Annotated[User, Depends(get_user)]


def get_admin(user: CurrentUser) -> User:
    if not user.is_admin:
        raise forbidden("admins only")
    return user


AdminUser = Annotated[User, Depends(get_admin)]


def _take(limiter: Limiter, key: str, what: str, setting: str, rate: str) -> None:
    wait_s = limiter.hit(key)
    if wait_s is None:
        return
    seconds = retry_after(wait_s)
    raise ApiError(
        429,
        f"too many {what} created by this user (at most {rate}, {setting}); retry in {seconds} s",
        headers={"Retry-After": seconds},
    )


def take_run_slot(ctx: AppContext, user: User) -> None:
    """Count a run created by this user (whatever the token); 429 with Retry-After past the
    rate limit."""
    rate = ctx.settings.run_create_rate
    _take(ctx.run_limiter, f"user:{user.id}", "runs", "GAITLAB_RUN_CREATE_RATE", rate)


def take_token_slot(ctx: AppContext, user: User) -> None:
    rate = ctx.settings.token_create_rate
    _take(ctx.token_limiter, f"user:{user.id}", "tokens", "GAITLAB_TOKEN_CREATE_RATE", rate)
