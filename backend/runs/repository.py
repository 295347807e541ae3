"""Queries of the runs domain, in one place."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from sqlalchemy import (
    BigInteger,
    LargeBinary,
    String,
    Text,
    and_,
    cast,
    delete,
    exists,
    func,
    or_,
    select,
    update,
)
from sqlalchemy.ext.compiler import compiles
from sqlalchemy.orm import Session
from sqlalchemy.sql.functions import FunctionElement

from backend.models import (
    Candidate,
    Checkpoint,
    Event,
    Generation,
    Recording,
    Run,
    RunTag,
    ShareLink,
    User,
)


def _figure(*path: str) -> Any:
    """A number of the run's best metrics (the best generation's, and its recording's
    human-likeness figures once recorded), by its JSON path."""
    return Run.best_metrics[path if len(path) > 1 else path[0]].as_float()


# The one table of sort keys: each sorts ascending, and descending with a leading "-". The
# summary figures are those of the compare view (backend/runs/compare.py); a run without the
# figure comes last either way.
SORT_COLUMNS: dict[str, Any] = {
    "created_at": Run.created_at,
    "updated_at": Run.updated_at,
    "best_cost": Run.best_cost,
    "id": Run.id,
    "name": Run.name,
    "state": Run.state,
    "preset": Run.preset,
    "generation": Run.generation,
    "evaluations": Run.evaluations,
    "target_speed": Run.sim["target_speed"].as_float(),
    "mean_speed": _figure("mean_speed"),
    "stride_length": _figure("stride_length_m"),
    "stride_frequency": _figure("stride_frequency_hz"),
    "cost_of_transport": _figure("cost_of_transport"),
    "peak_grf": _figure("peak_grf_bw"),
    "human_likeness": _figure("human", "score"),
    "cadence": _figure("human", "cadence_steps_per_min"),
    "hip_in_band": _figure("human", "band_coverage", "hip"),
    "knee_in_band": _figure("human", "band_coverage", "knee"),
    "ankle_in_band": _figure("human", "band_coverage", "ankle"),
    "stance_knee_peak": _figure("human", "stance_knee_flexion_peak_deg"),
    "peak_grf_filtered": _figure("human", "peak_grf_filtered_bw"),
    "com_excursion": _figure("human", "com_vertical_excursion_m"),
}
#: the keys whose column may be null: those runs are listed last, ascending or descending
NULLABLE_SORTS = frozenset(SORT_COLUMNS) - {
    "created_at",
    "updated_at",
    "id",
    "name",
    "state",
    "preset",
    "generation",
    "evaluations",
}
SORTS = {
    **{key: column.asc() for key, column in SORT_COLUMNS.items()},
    **{f"-{key}": column.desc() for key, column in SORT_COLUMNS.items()},
}
# as the API lists them: each key, then its descending form
SORT_OPTIONS = tuple(option for key in SORT_COLUMNS for option in (key, f"-{key}"))
DEFAULT_SORT = "-created_at"


def get_run(session: Session, run_id: int) -> Run | None:
    return session.get(Run, run_id)


def user_id(session: Session, name: str) -> int | None:
    return session.scalar(select(User.id).where(User.name == name))


def list_runs(
    session: Session,
    *,
    states: Sequence[str] = (),
    preset: str | None = None,
    owner_id: int | None = None,
    tags: Sequence[str] = (),
    search: str | None = None,
    archived: str = "exclude",
    sort: str = "-created_at",
    limit: int = 50,
    offset: int = 0,
) -> tuple[list[Run], int]:
    """`tags`: runs with every one of them; `search`: words each found (case-insensitively) in
    the name, the notes or a tag; `archived`: "exclude" (the default), "include" or "only"."""
    query = select(Run)
    if states:
        query = query.where(Run.state.in_(list(states)))
    if preset:
        query = query.where(Run.preset == preset)
    if owner_id is not None:
        query = query.where(Run.owner_id == owner_id)
    for tag in tags:
        query = query.where(exists().where(RunTag.run_id == Run.id, RunTag.tag == tag))
    for word in (search or "").split():
        pattern = f"%{_escape_like(word.lower())}%"
        query = query.where(
            or_(
                func.lower(Run.name).like(pattern, escape="\\"),
                func.lower(Run.notes).like(pattern, escape="\\"),
                exists().where(RunTag.run_id == Run.id, RunTag.tag.like(pattern, escape="\\")),
            )
        )
    if archived == "exclude":
        query = query.where(Run.archived_at.is_(None))
    elif archived == "only":
        query = query.where(Run.archived_at.is_not(None))
    total = session.scalar(select(func.count()).select_from(query.subquery())) or 0
    order = [SORTS[sort], Run.id.desc() if sort.startswith("-") else Run.id.asc()]
    if sort.lstrip("-") in NULLABLE_SORTS:
        order.insert(0, SORT_COLUMNS[sort.lstrip("-")].is_(None))  # without it last, either way
    rows = session.scalars(query.order_by(*order).limit(limit).offset(offset)).all()
    return list(rows), int(total)


def generation_costs(session: Session, run_id: int, since: int = 0) -> list[tuple[int, float]]:
    """(index, best_cost) of the generations from `since` on, light enough for 100 000 rows."""
    rows = session.execute(
        select(Generation.index, Generation.best_cost)
        .where(Generation.run_id == run_id, Generation.index >= since)
        .order_by(Generation.index)
    ).all()
    return [(int(i), float(c)) for i, c in rows]


def generation_totals(session: Session, run_id: int) -> tuple[int, float]:
    """How many generations of the run are told, and their wall time added up (s)."""
    count, wall = session.execute(
        select(
            func.count(Generation.id), func.coalesce(func.sum(Generation.wall_time_s), 0.0)
        ).where(Generation.run_id == run_id)
    ).one()
    return int(count), float(wall)


def generations(
    session: Session, run_id: int, since: int = 0, indices: Sequence[int] | None = None
) -> list[Generation]:
    query = select(Generation).where(Generation.run_id == run_id, Generation.index >= since)
    if indices is not None:
        query = query.where(Generation.index.in_(list(indices)))
    return list(session.scalars(query.order_by(Generation.index)))


def candidates(session: Session, run_id: int, generation: int) -> list[Candidate]:
    return list(
        session.scalars(
            select(Candidate)
            .where(Candidate.run_id == run_id, Candidate.generation == generation)
            .order_by(Candidate.index)
        )
    )


def recordings(session: Session, run_id: int) -> list[tuple[Recording, Generation | None]]:
    """The run's recordings in generation order, each with its generation's row (whose best
    is the recorded gait; None for a recording whose generation row is gone)."""
    rows = session.execute(
        select(Recording, Generation)
        .outerjoin(
            Generation,
            (Generation.run_id == Recording.run_id) & (Generation.index == Recording.generation),
        )
        .where(Recording.run_id == run_id)
        .order_by(Recording.generation)
    )
    return [(recording, generation) for recording, generation in rows]


def recording(session: Session, run_id: int, generation: int | None) -> Recording | None:
    query = select(Recording).where(Recording.run_id == run_id)
    if generation is None:
        query = query.order_by(Recording.generation.desc()).limit(1)
    else:
        query = query.where(Recording.generation == generation)
    return session.scalar(query)


def source_recording(session: Session, run_id: int) -> bytes | None:
    """A warm-started run's source gait, recorded (gzip-compressed JSON), or None."""
    return session.scalar(select(Run.source_recording).where(Run.id == run_id))


def downsample(points: Sequence[tuple[int, float]], max_points: int) -> list[int]:
    """Indices of at most `max_points` points, evenly spread, always with first, last and best."""
    if len(points) <= max_points:
        return [i for i, _ in points]
    first, last = points[0][0], points[-1][0]
    best = min(points, key=lambda p: (p[1], p[0]))[0]
    keep = {first, last, best}
    room = max_points - len(keep)
    if room > 0:
        step = (len(points) - 1) / (room + 1)
        for k in range(1, room + 1):
            keep.add(points[round(k * step)][0])
    # rounding can collide with the fixed three; fill from the evenly spaced remainder
    spare = iter(p[0] for p in points[1:-1] if p[0] not in keep)
    while len(keep) < max_points:
        keep.add(next(spare))
    return sorted(keep)


def _escape_like(text: str) -> str:
    return text.replace("\\", "\\\\").replace("%", "\\%").replace("_", "\\_")


# ---------------------------------------------------------------------------- organising


def set_tags(session: Session, run: Run, tags: Sequence[str]) -> None:
    """Replace the run's tags by `tags` (checked and deduplicated by the caller)."""
    wanted = set(tags)
    for row in list(run.tag_rows):
        if row.tag not in wanted:
            run.tag_rows.remove(row)
    have = {row.tag for row in run.tag_rows}
    for tag in sorted(wanted - have):
        run.tag_rows.append(RunTag(tag=tag))


def delete_run(session: Session, run_id: int) -> dict[str, int]:
    """Remove the run and every row of it, in the caller's transaction: its generations,
    candidates, recordings, checkpoints, events, tags and share links (each table by name, not
    through the foreign keys' cascades, so that no backend's setting can leave one behind).
    Runs cloned from it keep their history and lose only the link to it. Returns the rows
    removed per table."""
    removed: dict[str, int] = {}
    for name, table in (
        ("candidates", Candidate),
        ("generations", Generation),
        ("recordings", Recording),
        ("checkpoints", Checkpoint),
        ("events", Event),
        ("tags", RunTag),
        ("share_links", ShareLink),
    ):
        result = session.execute(
            delete(table)
            .where(table.run_id == run_id)  # type: ignore[attr-defined]
            .execution_options(synchronize_session=False)
        )
        removed[name] = int(getattr(result, "rowcount", 0) or 0)
    session.execute(
        update(Run)
        .where(Run.parent_id == run_id)
        .values(parent_id=None)
        .execution_options(synchronize_session=False)
    )
    session.execute(
        delete(Run).where(Run.id == run_id).execution_options(synchronize_session=False)
    )
    return removed


class byte_length(FunctionElement[int]):  # noqa: N801 (a SQL function's name)
    """The bytes a stored value takes: octet_length on PostgreSQL (of its text, for JSON),
    length of the value as a blob on SQLite (whose length() of text counts characters)."""

    type = BigInteger()
    inherit_cache = True


@compiles(byte_length)
def _byte_length_default(element, compiler, **kw):  # type: ignore[no-untyped-def]
    return f"octet_length({compiler.process(element.clauses, **kw)})"


@compiles(byte_length, "sqlite")
def _byte_length_sqlite(element, compiler, **kw):  # type: ignore[no-untyped-def]
    return f"length(CAST({compiler.process(element.clauses, **kw)} AS BLOB))"


def _size(*columns: Any) -> Any:
    """The bytes of a row's variable-width columns (null ones count nothing)."""
    total: Any = 0
    for column in columns:
        value = (
            column if isinstance(column.type, LargeBinary | String | Text) else cast(column, Text)
        )
        total = total + func.coalesce(byte_length(value), 0)
    return total


# (table, its fixed-width bytes per row: ids, numbers and times at 8 bytes, small integers at
# 4; the variable-width columns measured)
STORAGE: dict[str, tuple[Any, int, tuple[Any, ...]]] = {
    "generations": (
        Generation,
        8 * 2 + 4 * 3 + 8 * 6 + 8,
        (Generation.best_breakdown, Generation.best_metrics, Generation.worker),
    ),
    "candidates": (
        Candidate,
        8 * 2 + 4 * 2 + 8 * 2 + 8 * 2,
        (
            Candidate.z,
            Candidate.values,
            Candidate.breakdown,
            Candidate.metrics,
            Candidate.error,
            Candidate.worker,
        ),
    ),
    "recordings": (Recording, 8 * 2 + 4 + 8 + 8, (Recording.data,)),
    "checkpoints": (Checkpoint, 8 * 2 + 4 + 8, (Checkpoint.blob,)),
    "events": (Event, 8 * 2 + 4 + 8, (Event.kind, Event.payload)),
}


def storage(session: Session, run_id: int) -> dict[str, tuple[int, int]]:
    """(rows, bytes) of each kind of row the run holds (STORAGE)."""
    out: dict[str, tuple[int, int]] = {}
    for name, (table, fixed, columns) in STORAGE.items():
        rows, size = session.execute(
            select(
                func.count(),
                func.coalesce(func.sum(_size(*columns)), 0),
            ).where(table.run_id == run_id)
        ).one()
        out[name] = (int(rows), int(size) + fixed * int(rows))
    return out


# ---------------------------------------------------------------------------- retention


def runs_to_thin(session: Session, finished_before: Any) -> list[int]:
    """The finished runs (terminal, finished before `finished_before`), oldest first."""
    return list(
        session.scalars(
            select(Run.id)
            .where(Run.finished_at.is_not(None), Run.finished_at < finished_before)
            .order_by(Run.finished_at, Run.id)
        )
    )


def thinnable(run_id: int, keep_generations: int) -> Any:
    """The condition on candidates that thinning removes: those of the run's told generations
    before its last `keep_generations`, except each generation's best (the summary of every
    generation is its row in `generations`, which stays)."""
    last = select(func.max(Generation.index)).where(Generation.run_id == run_id).scalar_subquery()
    return and_(
        Candidate.run_id == run_id,
        Candidate.generation <= last - keep_generations,
        exists().where(
            Generation.run_id == Candidate.run_id,
            Generation.index == Candidate.generation,
            Generation.best_index != Candidate.index,
        ),
    )


def count_thinnable(session: Session, run_id: int, keep_generations: int) -> int:
    return int(
        session.scalar(
            select(func.count()).select_from(Candidate).where(thinnable(run_id, keep_generations))
        )
        or 0
    )


def thin_candidates(session: Session, run_id: int, keep_generations: int) -> int:
    """Remove the run's thinnable candidates (in the caller's transaction); how many."""
    result = session.execute(
        delete(Candidate)
        .where(thinnable(run_id, keep_generations))
        .execution_options(synchronize_session=False)
    )
    return int(getattr(result, "rowcount", 0) or 0)
