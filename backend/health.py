"""`GET /api/health`: whether the API answers and its database does."""

from __future__ import annotations

from fastapi import APIRouter
from fastapi.responses import JSONResponse
from pydantic import BaseModel
from sqlalchemy import text

from backend.kit.deps import Ctx
from backend.version import code_version

router = APIRouter(tags=["health"])


class Health(BaseModel):
    status: str
    database: str
    version: str


@router.get(
    "/health",
    response_model=Health,
    responses={503: {"model": Health, "description": "the database does not answer"}},
)
def health(ctx: Ctx) -> JSONResponse:
    status, database = "ok", "ok"
    try:
        with ctx.db.read() as session:
            session.execute(text("SELECT 1"))
    except Exception as exc:
        status, database = "error", f"error: {type(exc).__name__}"
    body = {"status": status, "database": database, "version": code_version()}
    return JSONResponse(body, status_code=200 if status == "ok" else 503)
