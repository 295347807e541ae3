"""Health, the preset catalogue, the gait library and the human reference bands."""

from __future__ import annotations

import csv
import functools
import re
from pathlib import Path
from typing import Annotated, Any

from fastapi import APIRouter
from fastapi import Path as PathParam
from fastapi.responses import JSONResponse
from pydantic import BaseModel
from sqlalchemy import text

from backend.kit.deps import Ctx, CurrentUser
from backend.kit.errors import USER, not_found, responses
from backend.library import LIBRARY, NAME_PATTERN, ControllerDetail, ControllerList
from backend.presets import PRESETS
from backend.version import code_version

router = APIRouter(tags=["meta"])
DATA = Path(__file__).resolve().parent.parent / "data"
BANDS = DATA / "reference" / "walking_normative_bands.csv"
NOTICE = DATA / "reference" / "NOTICE.md"
UNITS = {"grf_vertical_bw": "body weights"}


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


@router.get("/presets")
def presets() -> dict[str, Any]:
    return {"items": [p.as_dict() for p in PRESETS.values()]}


@router.get("/controllers", response_model=ControllerList, responses=USER)
def list_controllers(_user: CurrentUser) -> ControllerList:
    """The shipped gait library (data/controllers/*.json), sorted by name."""
    return ControllerList(items=[c.summary() for c in LIBRARY.controllers().values()])


ControllerName = Annotated[
    str, PathParam(pattern=NAME_PATTERN, max_length=100, description="a name from the library")
]


@router.get(
    "/controllers/{name}", response_model=ControllerDetail, responses=responses(401, 403, 404, 422)
)
def read_controller(name: ControllerName, _user: CurrentUser) -> ControllerDetail:
    """A controller of the library with its parameter values."""
    controller = LIBRARY.get(name)
    if controller is None:
        raise not_found("controller")
    return controller.detail()


@functools.cache
def _bands() -> dict[str, Any]:
    if not BANDS.exists():
        raise not_found("reference bands")
    with BANDS.open(newline="") as fh:
        reader = csv.DictReader(fh)
        names = list(reader.fieldnames or [])
        rows = list(reader)
    columns = {name: [float(row[name]) for row in rows] for name in names}
    percent = columns.pop("gait_cycle_percent", [])
    variables = list(dict.fromkeys(re.sub(r"_(min|mean|max)$", "", n) for n in columns))
    units = {v: UNITS.get(v, "degree") for v in variables}
    attribution = ""
    if NOTICE.exists():
        match = re.search(r"Attribution:(.*?)(?:\n\n|$)", NOTICE.read_text(), re.S)
        if match:
            attribution = " ".join(match.group(1).split())
    return {
        "gait_cycle_percent": percent,
        "columns": columns,
        "variables": variables,
        "units": units,
        "attribution": attribution,
    }


@router.get("/reference/bands", responses=responses(404))
def reference_bands() -> dict[str, Any]:
    return _bands()
