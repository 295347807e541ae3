"""HTTP handlers for webhooks: a user creates, lists and deletes their own, reads their
deliveries with every attempt, and asks for a test delivery. Another user's webhook is a 404."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Query, Response

from backend.kit.deps import Ctx, CurrentUser, ItemId
from backend.kit.errors import USER, conflict, invalid, not_found, responses
from backend.webhooks import addresses, service
from backend.webhooks.schemas import (
    DeliveryList,
    DeliveryOut,
    WebhookCreate,
    WebhookCreated,
    WebhookList,
    WebhookOut,
)

router = APIRouter(tags=["webhooks"])
MINE = responses(401, 403, 404, 422)


@router.post(
    "/webhooks",
    status_code=201,
    response_model=WebhookCreated,
    responses=responses(401, 403, 409, 422),
)
def create_webhook(body: WebhookCreate, ctx: Ctx, user: CurrentUser) -> WebhookCreated:
    try:
        addresses.check(body.url, allow_private=ctx.settings.webhooks_allow_private)
    except addresses.AddressError as exc:
        raise invalid("url", str(exc)) from None
    cap = ctx.settings.max_webhooks_per_user
    with ctx.db.write() as session:
        held = service.count(session, user)
        if cap and held >= cap:
            raise conflict(
                f"this user holds {held} webhooks, the most allowed "
                f"(GAITLAB_MAX_WEBHOOKS_PER_USER={cap}); delete one first"
            )
        hook, secret = service.create(session, user, body)
        out = WebhookOut.model_validate(hook, from_attributes=True)
    return WebhookCreated(**out.model_dump(), secret=secret)


@router.get("/webhooks", response_model=WebhookList, responses=USER)
def list_webhooks(ctx: Ctx, user: CurrentUser) -> WebhookList:
    with ctx.db.read() as session:
        hooks = service.webhooks_of(session, user)
        return WebhookList(
            items=[WebhookOut.model_validate(h, from_attributes=True) for h in hooks]
        )


@router.delete("/webhooks/{webhook_id}", status_code=204, response_class=Response, responses=MINE)
def delete_webhook(webhook_id: ItemId, ctx: Ctx, user: CurrentUser) -> Response:
    with ctx.db.write() as session:
        hook = service.owned(session, user, webhook_id)
        if hook is None:
            raise not_found("webhook")
        service.delete(session, hook)
    return Response(status_code=204)


@router.post(
    "/webhooks/{webhook_id}/test", status_code=202, response_model=DeliveryOut, responses=MINE
)
def test_webhook(webhook_id: ItemId, ctx: Ctx, user: CurrentUser) -> DeliveryOut:
    """Queue a `webhook.test` delivery; its attempts appear in the delivery log."""
    with ctx.db.write() as session:
        hook = service.owned(session, user, webhook_id)
        if hook is None:
            raise not_found("webhook")
        delivery = service.send_test(session, hook)
        return DeliveryOut.model_validate(service.delivery_out(delivery, []))


@router.get("/webhooks/deliveries", response_model=DeliveryList, responses=MINE)
def list_deliveries(
    ctx: Ctx,
    user: CurrentUser,
    webhook: Annotated[int | None, Query(ge=1, le=2**31 - 1, description="one webhook's")] = None,
    limit: Annotated[int, Query(ge=1, le=200)] = service.DELIVERIES_SHOWN,
) -> DeliveryList:
    """The user's latest deliveries, newest first, each with every attempt."""
    with ctx.db.read() as session:
        if webhook is not None and service.owned(session, user, webhook) is None:
            raise not_found("webhook")
        rows = service.deliveries(session, user, webhook, limit)
        return DeliveryList(
            items=[DeliveryOut.model_validate(service.delivery_out(d, a)) for d, a in rows]
        )
