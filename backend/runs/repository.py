"""Queries of the runs domain, in one place."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from sqlalchemy import func, select
from sqlalchemy.orm import Session

from backend.models import Candidate, Generation, Recording, Run, User

# The one table of sort keys: each sorts ascending, and descending with a leading "-".
SORT_COLUMNS: dict[str, Any] = {
    "created_at": Run.created_at,
    "updated_at": Run.updated_at,
    "best_cost": Run.best_cost,
    "id": Run.id,
    "state": Run.state,
    "preset": Run.preset,
    "generation": Run.generation,
    "target_speed": Run.sim["target_speed"].as_float(),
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
    sort: str = "-created_at",
    limit: int = 50,
    offset: int = 0,
) -> tuple[list[Run], int]:
    query = select(Run)
    if states:
        query = query.where(Run.state.in_(list(states)))
    if preset:
        query = query.where(Run.preset == preset)
    if owner_id is not None:
        query = query.where(Run.owner_id == owner_id)
    total = session.scalar(select(func.count()).select_from(query.subquery())) or 0
    order = [SORTS[sort], Run.id.desc() if sort.startswith("-") else Run.id.asc()]
    if sort.endswith("best_cost"):
        order.insert(0, Run.best_cost.is_(None))  # runs without a cost last, either way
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
