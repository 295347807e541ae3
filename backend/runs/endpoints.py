"""HTTP handlers of the runs domain: translate between HTTP and RunService / the repository."""

from __future__ import annotations

import csv
import enum
import functools
import gzip
import io
import json
import re
import threading
from collections import OrderedDict
from collections.abc import AsyncIterator
from typing import Annotated, Any, Literal

from fastapi import APIRouter, Depends, Header, Path, Query, Request, Response
from fastapi.responses import JSONResponse
from fastapi.sse import EventSourceResponse, ServerSentEvent

from backend.kit.deps import Ctx, CurrentPrincipal, CurrentUser, RunId, take_run_slot
from backend.kit.errors import MAX_ID, OWNER, READ, USER, invalid, not_found, responses
from backend.kit.text import Text
from backend.models import Run
from backend.runs import repository
from backend.runs.compare import HISTORY_POINTS, compare_runs
from backend.runs.schemas import (
    MAX_COMPARED,
    MAX_TAGS,
    RUN_IDS_PATTERN,
    CandidateList,
    CandidateOut,
    CompareOut,
    GenerationList,
    RecordingList,
    RecordingSummary,
    RunCreate,
    RunList,
    RunOptions,
    RunOut,
    RunUpdate,
    SpeedChartOut,
    StorageOut,
    check_tag,
    parse_run_ids,
)
from backend.runs.service import RunService, generation_out, run_out
from backend.runs.speeds import speed_chart
from backend.runs.state import Action, RunState
from catalogue import opensim

router = APIRouter(tags=["runs"])

DECIMAL = re.compile(r"[0-9]{1,10}")
CREATE = responses(401, 403, 404, 409, 422, 429)
ACT = responses(401, 403, 404, 409, 422)


def _service(ctx: Ctx) -> RunService:
    return RunService(
        ctx.db,
        ctx.queue,
        visibility=ctx.settings.run_visibility,
        max_active_runs=ctx.settings.max_active_runs,
    )


def readable_run(ctx: Ctx, principal: CurrentPrincipal, run_id: int) -> Run:
    """The run if the principal may read it; 404 otherwise (a share link, and another owner,
    cannot tell a run they may not read from one that does not exist)."""
    with ctx.db.read() as session:
        run = repository.get_run(session, run_id)
    if run is None or not principal.can_read(run, ctx.settings.run_visibility):
        raise not_found()
    return run


@router.post("/runs", status_code=201, response_model=RunOut, responses=CREATE)
def create_run(body: RunCreate, ctx: Ctx, user: CurrentUser) -> RunOut:
    admit = functools.partial(take_run_slot, ctx, user)
    return run_out(_service(ctx).create(user, body, admit=admit), user)


Sort = enum.StrEnum("Sort", {key: key for key in repository.SORT_OPTIONS})  # type: ignore[misc]
DEFAULT_SORT = Sort(repository.DEFAULT_SORT)


@router.get("/runs", response_model=RunList, responses=USER)
def list_runs(
    ctx: Ctx,
    user: CurrentUser,
    state: Annotated[list[RunState] | None, Query()] = None,
    preset: Annotated[Text | None, Query(max_length=200)] = None,
    owner: Annotated[Text | None, Query(max_length=200, description="a user name, or 'me'")] = None,
    tag: Annotated[
        list[Text] | None,
        Query(max_length=MAX_TAGS, description="runs with this tag (given again: with each)"),
    ] = None,
    search: Annotated[
        Text | None,
        Query(
            max_length=200,
            description="words each found, in any case, in the run's name, notes or tags",
        ),
    ] = None,
    archived: Annotated[
        Literal["exclude", "include", "only"],
        Query(description="archived runs: left out (the default), listed too, or only them"),
    ] = "exclude",
    sort: Annotated[
        Sort,
        Query(
            description="a key; a leading '-' sorts descending; the summary figures (speed, "
            "stride, cost of transport, GRF, human-likeness…) are the best gait's, and runs "
            "without one come last either way"
        ),
    ] = DEFAULT_SORT,
    limit: Annotated[int, Query(ge=1, le=200)] = 50,
    offset: Annotated[int, Query(ge=0, le=MAX_ID)] = 0,
) -> Response:
    tags = []
    for i, given in enumerate(tag or []):
        try:
            tags.append(check_tag(given))
        except ValueError as exc:
            raise invalid(f"tag.{i}" if len(tag or []) > 1 else "tag", str(exc)) from None
    items, total = _service(ctx).list(
        user,
        states=[s.value for s in state or []],
        preset=preset,
        owner=owner,
        tags=tags,
        search=search,
        archived=archived,
        sort=str(sort.value),
        limit=limit,
        offset=offset,
    )
    body = RunList(items=items, total=total, limit=limit, offset=offset)
    return Response(body.model_dump_json(), media_type="application/json")


@router.get(
    "/compare",
    response_model=CompareOut,
    responses=responses(401, 403, 404, 422),
)
def compare(
    ctx: Ctx,
    user: CurrentUser,
    runs: Annotated[
        str,
        Query(
            max_length=200,
            description=f"2 to {MAX_COMPARED} run ids, separated by commas, each once; a run "
            "the credential may not read fails the whole request (404)",
            json_schema_extra={"pattern": RUN_IDS_PATTERN},
            examples=["3,5,9"],
        ),
    ],
    max_points: Annotated[
        int, Query(ge=3, le=5000, description="the most points of each run's cost curve")
    ] = HISTORY_POINTS,
) -> CompareOut:
    """Runs side by side: each run's cost curve (downsampled), its best gait's figures and
    gait cycle, and the configuration fields whose values differ between them."""
    try:
        run_ids = parse_run_ids(runs, MAX_ID)
    except ValueError as exc:
        raise invalid("runs", str(exc)) from None
    return compare_runs(
        ctx.db, user, run_ids, visibility=ctx.settings.run_visibility, max_points=max_points
    )


@router.get("/speeds", response_model=SpeedChartOut, responses=responses(401, 403, 404, 422))
def speeds(
    ctx: Ctx,
    user: CurrentUser,
    runs: Annotated[
        str,
        Query(
            max_length=200,
            description=f"0 to {MAX_COMPARED} run ids, separated by commas, each once; a run "
            "the credential may not read fails the whole request (404)",
            examples=["3,5"],
        ),
    ] = "",
) -> SpeedChartOut:
    """Cost of transport, stride length and stride frequency against speed: the shipped
    controllers (their files' check rollouts), the runs' bests (latest recording, else best
    generation) and a person's relations with their sources."""
    run_ids: list[int] = []
    if runs.strip():
        try:
            run_ids = parse_run_ids(runs.strip(), MAX_ID, minimum=1)
        except ValueError as exc:
            raise invalid("runs", str(exc)) from None
    return speed_chart(ctx.db, user, run_ids, visibility=ctx.settings.run_visibility)


@router.get("/runs/{run_id}", response_model=RunOut, responses=READ)
def read_run(run_id: RunId, ctx: Ctx, principal: CurrentPrincipal) -> RunOut:
    return run_out(readable_run(ctx, principal, run_id), principal.user)


@router.patch("/runs/{run_id}", response_model=RunOut, responses=OWNER)
def update_run(run_id: RunId, body: RunUpdate, ctx: Ctx, user: CurrentUser) -> RunOut:
    """Rename the run, replace its tags, write its notes (Markdown), archive or unarchive it:
    the fields given change, the others stay (the owner or an admin)."""
    return run_out(_service(ctx).update(user, run_id, body), user)


@router.delete("/runs/{run_id}", status_code=204, response_class=Response, responses=OWNER)
def delete_run(run_id: RunId, ctx: Ctx, user: CurrentUser) -> Response:
    """Delete the run and everything of it: generations, candidates, recordings, checkpoints,
    events, tags and share links, in one transaction (the owner or an admin). A run still
    going is cancelled first; its open event streams end."""
    _service(ctx).delete(user, run_id)
    ctx.revoked()  # streams opened with its share links end at once, in every process
    return Response(status_code=204)


@router.get("/runs/{run_id}/storage", response_model=StorageOut, responses=READ)
def run_storage(run_id: RunId, ctx: Ctx, principal: CurrentPrincipal) -> StorageOut:
    """What the run's rows take in the database, per kind of row."""
    return _service(ctx).storage(readable_run(ctx, principal, run_id))


@router.post("/runs/{run_id}/pause", response_model=RunOut, responses=ACT)
def pause_run(run_id: RunId, ctx: Ctx, user: CurrentUser) -> RunOut:
    return run_out(_service(ctx).act(user, run_id, Action.PAUSE), user)


@router.post("/runs/{run_id}/resume", response_model=RunOut, responses=ACT)
def resume_run(run_id: RunId, ctx: Ctx, user: CurrentUser) -> RunOut:
    return run_out(_service(ctx).act(user, run_id, Action.RESUME), user)


@router.post("/runs/{run_id}/cancel", response_model=RunOut, responses=ACT)
def cancel_run(run_id: RunId, ctx: Ctx, user: CurrentUser) -> RunOut:
    return run_out(_service(ctx).act(user, run_id, Action.CANCEL), user)


@router.post(
    "/runs/{run_id}/clone",
    status_code=201,
    response_model=RunOut,
    responses=responses(401, 403, 404, 409, 422, 429),
)
def clone_run(
    run_id: RunId,
    ctx: Ctx,
    user: CurrentUser,
    changes: RunOptions | None = None,
) -> RunOut:
    admit = functools.partial(take_run_slot, ctx, user)
    return run_out(_service(ctx).clone(user, run_id, changes or RunOptions(), admit=admit), user)


class _HistoryCache:
    """Serialized generation listings, keyed by the run's told-generation count: a run's
    history only grows, and every told generation moves the count, so an entry never goes
    stale. Reading a long history downsampled is the dashboard's most frequent request."""

    def __init__(self, size: int = 128):
        self.size = size
        self._items: OrderedDict[tuple[int, ...], bytes] = OrderedDict()
        self._lock = threading.Lock()

    def get(self, key: tuple[int, ...]) -> bytes | None:
        with self._lock:
            value = self._items.get(key)
            if value is not None:
                self._items.move_to_end(key)
            return value

    def put(self, key: tuple[int, ...], value: bytes) -> None:
        with self._lock:
            self._items[key] = value
            self._items.move_to_end(key)
            while len(self._items) > self.size:
                self._items.popitem(last=False)


_history = _HistoryCache()


@router.get("/runs/{run_id}/generations", response_model=GenerationList, responses=READ)
def list_generations(
    run_id: RunId,
    ctx: Ctx,
    principal: CurrentPrincipal,
    since: Annotated[int, Query(ge=0, le=MAX_ID)] = 0,
    max_points: Annotated[int | None, Query(ge=3, le=100_000)] = None,
) -> Response:
    run = readable_run(ctx, principal, run_id)
    key = (id(ctx.db), run_id, run.generation, since, max_points or 0)
    cached = _history.get(key)
    if cached is not None:
        return Response(cached, media_type="application/json")
    with ctx.db.read() as session:
        if max_points is None:
            rows = repository.generations(session, run_id, since)
            total, downsampled = len(rows), False
        else:
            points = repository.generation_costs(session, run_id, since)
            keep = repository.downsample(points, max_points)
            total, downsampled = len(points), len(keep) < len(points)
            rows = (
                repository.generations(session, run_id, since, keep)
                if downsampled
                else repository.generations(session, run_id, since)
            )
        items = [generation_out(g) for g in rows]
    body = GenerationList(
        run_id=run_id,
        last_event_id=run.event_seq,  # read before the rows: subscribing from it misses nothing
        total=total,
        downsampled=downsampled,
        items=items,
    )
    data = body.model_dump_json().encode()
    if items and items[-1].index == run.generation - 1:  # the snapshot matches the key
        _history.put(key, data)
    return Response(data, media_type="application/json")


@router.get(
    "/runs/{run_id}/generations/{index}/candidates", response_model=CandidateList, responses=READ
)
def list_candidates(
    run_id: RunId,
    index: Annotated[int, Path(ge=0, le=MAX_ID)],
    ctx: Ctx,
    principal: CurrentPrincipal,
) -> CandidateList:
    readable_run(ctx, principal, run_id)
    with ctx.db.read() as session:
        rows = repository.candidates(session, run_id, index)
    if not rows:
        raise not_found("generation")
    items = [CandidateOut.model_validate(c, from_attributes=True) for c in rows]
    return CandidateList(run_id=run_id, generation=index, items=items)


@router.get("/runs/{run_id}/best", responses=READ)
def best_parameters(run_id: RunId, ctx: Ctx, principal: CurrentPrincipal) -> JSONResponse:
    run = readable_run(ctx, principal, run_id)
    if not run.best_values:
        raise not_found("best parameters (no generation told yet)")
    document = {
        "run_id": run.id,
        "generation": run.best_generation,
        "cost": run.best_cost,
        "preset": run.preset,
        "sim": run.sim,
        "values": run.best_values,
    }
    return JSONResponse(
        document,
        headers={"Content-Disposition": f'attachment; filename="run-{run.id}-best.json"'},
    )


@router.get("/runs/{run_id}/recordings", response_model=RecordingList, responses=READ)
def list_recordings(run_id: RunId, ctx: Ctx, principal: CurrentPrincipal) -> RecordingList:
    readable_run(ctx, principal, run_id)
    with ctx.db.read() as session:
        items = [
            RecordingSummary(
                generation=r.generation,
                cost=r.cost,
                created_at=r.created_at,
                stage=g.stage if g is not None else 0,
                metrics=g.best_metrics if g is not None else None,
            )
            for r, g in repository.recordings(session, run_id)
        ]
    return RecordingList(items=items)


@router.get(
    "/runs/{run_id}/recordings/{which}",
    responses={200: {"content": {"application/json": {}}}, **READ},
    response_class=Response,
)
def read_recording(
    run_id: RunId,
    which: Annotated[
        str,
        Path(pattern=r"^(latest|[0-9]{1,10})$", description="a generation index, or 'latest'"),
    ],
    ctx: Ctx,
    principal: CurrentPrincipal,
    accept_encoding: Annotated[str, Header()] = "",
) -> Response:
    readable_run(ctx, principal, run_id)
    if which == "latest":
        generation = None
    elif DECIMAL.fullmatch(which) and int(which) <= MAX_ID:
        generation = int(which)
    else:
        raise invalid("which", "expected a generation index or 'latest'")
    with ctx.db.read() as session:
        row = repository.recording(session, run_id, generation)
        data = row.data if row is not None else None
    if data is None:
        raise not_found("recording")
    return _gzipped_json(data, accept_encoding)


def _gzipped_json(data: bytes, accept_encoding: str) -> Response:
    """Stored gzip-compressed JSON, as it is to a client that takes gzip, else decompressed."""
    if "gzip" in accept_encoding.lower():
        return Response(
            data,
            media_type="application/json",
            headers={"Content-Encoding": "gzip", "Vary": "Accept-Encoding"},
        )
    return Response(gzip.decompress(data), media_type="application/json")


@router.get(
    "/runs/{run_id}/source/recording",
    responses={200: {"content": {"application/json": {}}}, **READ},
    response_class=Response,
)
def read_source_recording(
    run_id: RunId,
    ctx: Ctx,
    principal: CurrentPrincipal,
    accept_encoding: Annotated[str, Header()] = "",
) -> Response:
    """The gait a warm-started run started from, recorded when the run started (a library
    controller re-simulated on its own model and body over the run's rollout duration, or the
    source run's latest recording), without trajectories; its `source` names it. 404 for a
    run from nothing or given values, and until a worker has started the run."""
    readable_run(ctx, principal, run_id)
    with ctx.db.read() as session:
        data = repository.source_recording(session, run_id)
    if data is None:
        raise not_found("source recording")
    return _gzipped_json(data, accept_encoding)


def _flat_scalars(prefix: str, values: dict[str, Any] | None) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in (values or {}).items():
        if value is None or isinstance(value, bool | int | float | str):
            out[f"{prefix}.{key}"] = value
    return out


@router.get(
    "/runs/{run_id}/export",
    response_class=Response,
    responses={
        200: {
            "description": "the history, as CSV or as JSON",
            "content": {"text/csv": {"schema": {"type": "string"}}, "application/json": {}},
        },
        **READ,
    },
)
def export_history(
    run_id: RunId,
    ctx: Ctx,
    principal: CurrentPrincipal,
    format: Literal["csv", "json"] = "csv",  # noqa: A002 (the query parameter's name)
) -> Response:
    run = readable_run(ctx, principal, run_id)
    with ctx.db.read() as session:
        items = [
            generation_out(g).model_dump(mode="json")
            for g in repository.generations(session, run_id)
        ]
    filename = f"run-{run_id}-history.{format}"
    headers = {"Content-Disposition": f'attachment; filename="{filename}"'}
    if format == "json":
        body = {"run": run_out(run, principal.user).model_dump(mode="json"), "generations": items}
        return Response(json.dumps(body), media_type="application/json", headers=headers)
    base = [
        "index",
        "best_cost",
        "median_cost",
        "worst_cost",
        "run_best_cost",
        "best_index",
        "sigma",
        "wall_time_s",
        "worker",
        "created_at",
        "stage",
    ]
    rows = []
    extra: dict[str, None] = {}
    for g in items:
        row = {key: g[key] for key in base}
        flat = _flat_scalars("breakdown", g["best_breakdown"]) | _flat_scalars(
            "metrics", g["best_metrics"]
        )
        extra.update(dict.fromkeys(flat))
        rows.append(row | flat)
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=base + sorted(extra), extrasaction="ignore")
    writer.writeheader()
    writer.writerows(rows)
    return Response(buffer.getvalue(), media_type="text/csv", headers=headers)


OPENSIM_MEDIA = {"mot": "text/plain", "sto": "text/plain"}


@router.get(
    "/runs/{run_id}/export.{format}",
    response_class=Response,
    responses={
        200: {
            "description": "the recorded best gait as an OpenSim Storage file: joint angles "
            "(.mot, degrees) or muscle activations (.sto)",
            "content": {"text/plain": {"schema": {"type": "string"}}},
        },
        **READ,
    },
)
def export_opensim(
    run_id: RunId,
    format: Annotated[  # noqa: A002 (the path's name)
        Literal["mot", "sto"], Path(description="mot: joint angles; sto: muscle activations")
    ],
    ctx: Ctx,
    principal: CurrentPrincipal,
    generation: Annotated[
        int | None,
        Query(ge=0, le=MAX_ID, description="a recorded generation; by default the latest"),
    ] = None,
) -> Response:
    """A recorded best gait (the latest recording, or the generation's) for OpenSim or SCONE:
    docs/api.md lists the columns and their signs."""
    readable_run(ctx, principal, run_id)
    with ctx.db.read() as session:
        row = repository.recording(session, run_id, generation)
        data, recorded = (row.data, row.generation) if row is not None else (None, None)
    if data is None:
        raise not_found("recording")
    document = json.loads(gzip.decompress(data))
    name = f"run-{run_id}-generation-{recorded}"
    try:
        text = opensim.export(document, format, name)
    except opensim.ExportError as exc:
        raise not_found(f"recording with trajectories ({exc})") from None
    filename = f"{name}.{format}"
    return Response(
        text,
        media_type=OPENSIM_MEDIA[format],
        headers={"Content-Disposition": f'attachment; filename="{filename}"'},
    )


@router.get(
    "/runs/{run_id}/model",
    response_class=Response,
    responses={
        200: {
            "description": "the compiled model (MJCF)",
            "content": {"application/xml": {"schema": {"type": "string"}}},
        },
        **READ,
    },
)
def compiled_model(run_id: RunId, ctx: Ctx, principal: CurrentPrincipal) -> Response:
    readable_run(ctx, principal, run_id)
    with ctx.db.read() as session:
        run = repository.get_run(session, run_id)
        mjcf = run.model_mjcf if run is not None else None
    if not mjcf:
        raise not_found("model (stored when the run starts)")
    return Response(
        mjcf,
        media_type="application/xml",
        headers={"Content-Disposition": f'inline; filename="run-{run_id}.xml"'},
    )


def _readable(run_id: RunId, ctx: Ctx, principal: CurrentPrincipal) -> Run:
    return readable_run(ctx, principal, run_id)


@router.get(
    "/runs/{run_id}/events",
    response_class=EventSourceResponse,
    responses=responses(401, 404, 422, as_json=True),
)
async def run_events(
    run_id: RunId,
    request: Request,
    ctx: Ctx,
    _run: Annotated[Run, Depends(_readable)],  # checked before the stream starts
    principal: CurrentPrincipal,
    last_event_id_header: Annotated[str | None, Header(alias="Last-Event-ID")] = None,
    last_event_id: Annotated[int | None, Query(ge=0, le=MAX_ID)] = None,
) -> AsyncIterator[ServerSentEvent]:
    after = last_event_id or 0
    header = (last_event_id_header or "").strip()
    if DECIMAL.fullmatch(header) and int(header) <= MAX_ID:  # anything else: from the start
        after = max(after, int(header))
    yield ServerSentEvent(comment="connected", retry=3000)
    share_id = principal.share.id if principal.share is not None else None
    # the credential is re-checked while the stream is open: revoked, the stream ends (and a
    # reconnection gets 401)
    with ctx.credentials.watch(principal.token_id, share_id) as revoked:
        async for event in ctx.hub.watch(run_id, after, stop=revoked):
            if event is None:  # idle for the ping interval
                if await request.is_disconnected():
                    return
                yield ServerSentEvent(comment="ping")
                continue
            yield ServerSentEvent(id=str(event.seq), event=event.kind, raw_data=event.data)
        if revoked.is_set():
            yield ServerSentEvent(comment="credential revoked")
