"""HTTP handlers for users and API tokens."""

from __future__ import annotations

from fastapi import APIRouter, Response
from sqlalchemy import select

from backend.auth import service
from backend.auth.schemas import (
    TokenCreate,
    TokenCreated,
    TokenList,
    TokenOut,
    UserCreate,
    UserCreated,
    UserList,
    UserOut,
)
from backend.kit.deps import AdminUser, Ctx, CurrentUser, ItemId, take_token_slot
from backend.kit.errors import USER, conflict, invalid, not_found, responses
from backend.models import User

router = APIRouter(tags=["users"])


@router.get("/me", response_model=UserOut, responses=responses(401, 403))
def me(user: CurrentUser) -> UserOut:
    return UserOut.model_validate(user, from_attributes=True)


@router.post("/users", status_code=201, response_model=UserCreated, responses=USER)
def create_user(body: UserCreate, ctx: Ctx, _admin: AdminUser) -> UserCreated:
    with ctx.db.write() as session:
        try:
            user = service.create_user(session, body.name, is_admin=body.is_admin)
        except service.NameTaken:
            raise invalid("name", f"a user named {body.name!r} exists") from None
        _, secret = service.issue_token(session, user, "created by an admin")
        out = UserOut.model_validate(user, from_attributes=True)
    return UserCreated(user=out, token=secret)


@router.get("/users", response_model=UserList, responses=responses(401, 403))
def list_users(ctx: Ctx, _admin: AdminUser) -> UserList:
    with ctx.db.read() as session:
        users = session.scalars(select(User).order_by(User.id)).all()
        return UserList(items=[UserOut.model_validate(u, from_attributes=True) for u in users])


@router.post(
    "/tokens",
    status_code=201,
    response_model=TokenCreated,
    responses=responses(401, 403, 409, 422, 429),
)
def create_token(ctx: Ctx, user: CurrentUser, body: TokenCreate | None = None) -> TokenCreated:
    cap = ctx.settings.max_tokens_per_user
    with ctx.db.write() as session:
        held = service.count_active_tokens(session, user)  # locks the user's row
        if cap and held >= cap:
            raise conflict(
                f"this user holds {held} tokens, the most allowed "
                f"(GAITLAB_MAX_TOKENS_PER_USER={cap}); revoke one first"
            )
        take_token_slot(ctx, user)
        row, secret = service.issue_token(session, user, (body or TokenCreate()).name)
        return TokenCreated(id=row.id, name=row.name, token=secret, created_at=row.created_at)


@router.get("/tokens", response_model=TokenList, responses=responses(401, 403))
def list_tokens(ctx: Ctx, user: CurrentUser) -> TokenList:
    with ctx.db.read() as session:
        rows = service.list_tokens(session, user)
        return TokenList(items=[TokenOut.model_validate(r, from_attributes=True) for r in rows])


@router.delete(
    "/tokens/{token_id}",
    status_code=204,
    response_class=Response,
    responses=responses(401, 403, 404, 422),
)
def revoke_token(token_id: ItemId, ctx: Ctx, user: CurrentUser) -> Response:
    with ctx.db.write() as session:
        if not service.revoke_token(session, user, token_id):
            raise not_found("token")
    ctx.revoked()  # the streams open with it end
    return Response(status_code=204)
