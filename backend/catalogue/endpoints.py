"""The API's read-only catalogue: what a run can be (`/catalogue`, `/presets`), the gait library
(`/controllers`) and the human reference bands. Everything here is served from the catalogue
(`catalogue/`) and from files shipped in `data/`; nothing is written."""

from __future__ import annotations

import csv
import functools
import re
from typing import Annotated, Any

from fastapi import APIRouter
from fastapi import Path as PathParam

from backend.catalogue import schemas
from backend.catalogue.library import LIBRARY, NAME_PATTERN, ControllerDetail, ControllerList
from backend.catalogue.schemas import Catalogue, PresetList, TemplateList
from backend.kit.deps import CurrentUser
from backend.kit.errors import USER, not_found, responses
from catalogue.controllers import REPO_ROOT

router = APIRouter(tags=["catalogue"])
DATA = REPO_ROOT / "data"
BANDS = DATA / "reference" / "walking_normative_bands.csv"
NOTICE = DATA / "reference" / "NOTICE.md"
UNITS = {"grf_vertical_bw": "body weights"}


@functools.cache
def _catalogue() -> Catalogue:
    return schemas.build()


@router.get("/catalogue", response_model=Catalogue)
def read_catalogue() -> Catalogue:
    """The presets, gaits (with the target speeds each takes), effort models and objectives
    with their descriptions, every numeric run option with its range and default, and the run
    states. No credential: the share page reads it too."""
    return _catalogue()


@router.get("/presets", response_model=PresetList)
def presets() -> PresetList:
    return PresetList(items=schemas.presets())


@router.get("/templates", response_model=TemplateList)
def list_templates() -> TemplateList:
    """The templates of staged runs, the curricula that made the gait library, each with its
    preset, start and stages; a run takes one as `template`. No credential, as the
    catalogue."""
    return TemplateList(items=schemas.templates())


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
