"""Retention: a long-lived lab database keeps every run's history, not every candidate.

A finished run (terminal, `finished_at` older than GAITLAB_RETENTION_AFTER_DAYS) has the
candidates of its old generations thinned: each told generation keeps its summary (its row of
`generations`: best, median and worst cost, the best's cost terms and metrics, σ, wall time)
and its best candidate (the parameters of that best, which the run page, a warm start or an
export may ask for), and the run's last `keep_generations` generations keep every candidate.
Each run is thinned in a transaction of its own, with the run row locked, so a crash loses
nothing but the thinning not yet done, and running it again is harmless.
"""

from __future__ import annotations

import datetime as dt
from dataclasses import dataclass

from backend.db import Database
from backend.models import utcnow
from backend.runs import pipeline, repository
from catalogue.runs import TERMINAL_STATES


@dataclass(frozen=True)
class Thinned:
    run_id: int
    candidates: int  # removed (or, in a dry run, that would be)


def thin(
    db: Database,
    *,
    after_days: float,
    keep_generations: int,
    dry_run: bool = False,
    now: dt.datetime | None = None,
) -> list[Thinned]:
    """Thin the candidates of every run finished more than `after_days` days before `now`;
    the runs that had some to thin, and how many. `after_days` of 0 or less thins nothing."""
    if after_days <= 0:
        return []
    before = (now or utcnow()) - dt.timedelta(days=after_days)
    with db.read() as session:
        run_ids = repository.runs_to_thin(session, before)
    done = []
    for run_id in run_ids:
        if dry_run:
            with db.read() as session:
                count = repository.count_thinnable(session, run_id, keep_generations)
        else:
            with db.write() as session:
                run = pipeline.lock_run(session, run_id)
                if run is None or run.state not in TERMINAL_STATES:
                    continue
                count = repository.thin_candidates(session, run_id, keep_generations)
        if count:
            done.append(Thinned(run_id, count))
    return done


def thin_by_settings(db: Database, settings: object, dry_run: bool = False) -> list[Thinned]:
    return thin(
        db,
        after_days=float(getattr(settings, "retention_after_days", 0.0)),
        keep_generations=int(getattr(settings, "retention_keep_generations", 10)),
        dry_run=dry_run,
    )
