"""The FastAPI application: `/api` (OpenAPI at /api/openapi.json, docs at /docs) and the dashboard."""

from __future__ import annotations

import contextlib
from collections.abc import AsyncIterator

from fastapi import APIRouter, FastAPI
from fastapi.middleware.cors import CORSMiddleware

from backend import dashboard, health
from backend.auth.endpoints import router as auth_router
from backend.catalogue.endpoints import router as catalogue_router
from backend.db import Database, database_for
from backend.events.bus import Listener, Publisher
from backend.events.hub import Hub, database_fetch
from backend.events.revocations import Credentials, database_check
from backend.kit import errors, redact
from backend.kit.context import AppContext
from backend.kit.limits import BodyLimit
from backend.kit.ratelimit import limiter_for
from backend.queue import TaskQueue
from backend.runs.endpoints import router as runs_router
from backend.settings import Settings, get_settings
from backend.shares.endpoints import router as shares_router
from backend.version import code_version
from backend.webhooks import notices as webhook_notices
from backend.webhooks.endpoints import router as webhooks_router

DESCRIPTION = """Submit, run and watch muscle-driven gait optimizations.

Authenticate with `Authorization: Bearer <token>`: an API token (`gla_…`) or, read-only for one
run, a share token (`gls_…`). Errors are `{"detail": …, "errors": [{"field", "reason"}]}`."""


def create_app(settings: Settings | None = None, db: Database | None = None) -> FastAPI:
    settings = settings or get_settings()
    db = db or database_for(settings)
    credentials = Credentials(database_check(db), settings.sse_credential_check_s)
    listener = Listener.for_settings(settings, on_revoked=credentials.announce)
    ctx = AppContext(
        settings=settings,
        db=db,
        queue=TaskQueue(settings),
        listener=listener,
        # one database reader per watched run, whatever the number of its watchers
        hub=Hub(
            database_fetch(db),
            listener,
            poll_interval_s=listener.poll_interval_s,
            ping_interval_s=settings.sse_ping_interval_s,
        ),
        run_limiter=limiter_for(
            settings.run_create_limit, settings.redis_url, "runs", settings.deployment
        ),
        token_limiter=limiter_for(
            settings.token_create_limit, settings.redis_url, "tokens", settings.deployment
        ),
        credentials=credentials,
        publisher=Publisher.for_settings(settings),
    )

    @contextlib.asynccontextmanager
    async def lifespan(_app: FastAPI) -> AsyncIterator[None]:
        redact.install(handlers=True)  # the server has configured its logging by now
        await ctx.listener.start()
        await ctx.credentials.start()
        try:
            yield
        finally:
            await ctx.hub.stop()
            await ctx.credentials.stop()
            await ctx.listener.stop()

    app = FastAPI(
        title="gaitlab",
        version=code_version(),
        description=DESCRIPTION,
        openapi_url="/api/openapi.json",
        docs_url=None,  # /docs is the dashboard's, with Swagger UI's own copy (no CDN)
        redoc_url=None,
        lifespan=lifespan,
    )
    app.state.ctx = ctx
    webhook_notices.use_queue(ctx.queue)  # the deliveries its requests call for
    errors.install(app)
    redact.install()

    api = APIRouter(prefix="/api")
    api.include_router(health.router)
    api.include_router(catalogue_router)
    api.include_router(auth_router)
    api.include_router(runs_router)
    api.include_router(shares_router)
    api.include_router(webhooks_router)
    app.include_router(api)

    app.add_middleware(
        BodyLimit, max_bytes=settings.max_body_bytes, timeout_s=settings.request_body_timeout_s
    )
    # after the body limit, so that its security headers are on the limit's refusals too
    dashboard.install(app, hsts=(settings.public_url or "").startswith("https://"))
    if settings.cors_origins:
        app.add_middleware(
            CORSMiddleware,
            allow_origins=settings.cors_origins,
            allow_methods=["GET", "POST", "DELETE"],
            allow_headers=["Authorization", "Content-Type", "Last-Event-ID"],
        )
    return app
