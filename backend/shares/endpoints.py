"""HTTP handlers for share links."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Path, Response
from sqlalchemy.orm import Session

from backend.auth import service as auth
from backend.kit.deps import Ctx, CurrentUser, ItemId, RunId
from backend.kit.errors import OWNER, ApiError, forbidden, not_found, responses
from backend.models import Run, ShareLink, User
from backend.runs.service import run_out
from backend.shares import service
from backend.shares.schemas import ShareCreate, ShareCreated, SharedRun, ShareList, ShareOut

router = APIRouter(tags=["shares"])


def _owned_run(ctx: Ctx, session: Session, user: User, run_id: int) -> Run:
    run = session.get(Run, run_id)
    if run is None or not auth.user_may_read(user, run, ctx.settings.run_visibility):
        raise not_found()
    if not auth.user_may_change(user, run):
        raise forbidden("only the run's owner or an admin can share it")
    return run


@router.post("/runs/{run_id}/shares", status_code=201, response_model=ShareCreated, responses=OWNER)
def create_share(
    run_id: RunId, ctx: Ctx, user: CurrentUser, body: ShareCreate | None = None
) -> ShareCreated:
    with ctx.db.write() as session:
        _owned_run(ctx, session, user, run_id)
        link, secret = service.create_share(session, run_id, user, (body or ShareCreate()).label)
        out = ShareOut.model_validate(link, from_attributes=True)
    base = (ctx.settings.public_url or "").rstrip("/")
    return ShareCreated(**out.model_dump(), token=secret, url=f"{base}/share/{secret}")


@router.get("/runs/{run_id}/shares", response_model=ShareList, responses=OWNER)
def list_shares(run_id: RunId, ctx: Ctx, user: CurrentUser) -> ShareList:
    with ctx.db.read() as session:
        _owned_run(ctx, session, user, run_id)
        items = [
            ShareOut.model_validate(s, from_attributes=True)
            for s in service.shares_of(session, run_id)
        ]
    return ShareList(items=items)


@router.delete("/shares/{share_id}", status_code=204, response_class=Response, responses=OWNER)
def revoke_share(share_id: ItemId, ctx: Ctx, user: CurrentUser) -> Response:
    with ctx.db.write() as session:
        link = session.get(ShareLink, share_id)
        run = session.get(Run, link.run_id) if link is not None else None
        if (
            link is None
            or run is None
            or not auth.user_may_read(user, run, ctx.settings.run_visibility)
        ):
            raise not_found("share link")
        _owned_run(ctx, session, user, link.run_id)
        service.revoke(session, link)
    ctx.revoked()  # the streams open with it end
    return Response(status_code=204)


ShareToken = Annotated[
    str, Path(pattern=r"^gls_[A-Za-z0-9_-]{20,200}$", description="a share token (gls_…)")
]


@router.get("/share/{token}", response_model=SharedRun, responses=responses(404, 422))
def resolve_share(token: ShareToken, ctx: Ctx) -> SharedRun:
    with ctx.db.read() as session:
        principal = auth.authenticate(session, token)
        if principal is None or principal.share is None:
            raise ApiError(404, "share link not found or revoked")
        run = session.get(Run, principal.share.run_id)
        if run is None:
            raise not_found()
        return SharedRun(run_id=run.id, run=run_out(run, None))
