"""Gaits against speed (GET /api/speeds, the library page, `gaitlab speeds`): cost of transport,
stride length and stride frequency of the shipped controllers, each at its measured speed, and
of any runs' bests, with a person's relations (`catalogue/reference.py`).

A controller's figures are those of its file's check rollout (`metadata.metrics`, written by the
rollout that made it and read once per file by the library); a run's are its latest
recording's, else its best generation's evaluation. As in a comparison, a run the user may not
read refuses the whole answer."""

from __future__ import annotations

import gzip
import json
from collections.abc import Mapping, Sequence
from typing import Any

from backend.catalogue.library import LIBRARY, Controller, Library
from backend.db import Database
from backend.models import Run, User
from backend.runs import repository
from backend.runs.schemas import HumanCurve, SpeedChartOut, SpeedPoint
from backend.runs.service import readable_runs
from catalogue import reference
from catalogue.bodies import DEFAULT_MODEL
from catalogue.controllers import model_of


def speed_chart(
    db: Database,
    user: User,
    run_ids: Sequence[int] = (),
    *,
    visibility: str = "owner",
    library: Library = LIBRARY,
) -> SpeedChartOut:
    """The library's gaits and the runs `run_ids` (in that order) against speed; a 404 naming
    every run the user may not read, before anything else is read."""
    with db.read() as session:
        runs = dict(zip(run_ids, readable_runs(session, user, run_ids, visibility), strict=True))
        points = [_run_point(session, runs[run_id]) for run_id in run_ids]  # type: ignore[arg-type]
    return SpeedChartOut(
        controllers=[controller_point(c) for c in library.controllers().values()],
        runs=points,
        human=[
            HumanCurve(
                gait=c.gait,  # type: ignore[arg-type]
                quantity=c.quantity,  # type: ignore[arg-type]
                speed=list(c.speed),
                low=list(c.low),
                mid=list(c.mid),
                high=list(c.high),
                citation=c.citation,
            )
            for c in reference.curves()
        ],
        preferred_walking_speed=reference.PREFERRED_WALKING_SPEED,
        preferred_walking_speed_citation="Kowalsky et al. 2019, J Exp Biol 222",
    )


def _number(value: Any) -> float | None:
    return float(value) if isinstance(value, int | float) and not isinstance(value, bool) else None


def _figures(metrics: Mapping[str, Any]) -> dict[str, float | None]:
    frequency = _number(metrics.get("stride_frequency_hz"))
    return {
        "speed": _number(metrics.get("mean_speed")),
        "stride_length_m": _number(metrics.get("stride_length_m")),
        "stride_frequency_hz": frequency,
        "cadence_steps_per_min": 120.0 * frequency if frequency is not None else None,
        "cost_of_transport": _number(metrics.get("cost_of_transport")),
    }


def controller_point(controller: Controller) -> SpeedPoint:
    """A library controller at the speed its check rollout measured."""
    summary = controller.summary_dict()
    meta = controller.metadata
    metrics = meta.get("metrics") if isinstance(meta.get("metrics"), Mapping) else {}
    return SpeedPoint(
        kind="controller",
        name=controller.name,
        gait=str(summary.get("gait") or "walk"),
        planar=bool(summary.get("planar")),
        model=model_of(meta) or DEFAULT_MODEL,
        effort=summary.get("effort"),
        target_speed=_number(summary.get("target_speed")),
        source="check rollout",
        **_figures(metrics),  # type: ignore[arg-type]
    )


def _run_point(session: Any, run: Run) -> SpeedPoint:
    row = repository.recording(session, run.id, None)
    generation: int | None
    if row is not None:
        document = json.loads(gzip.decompress(row.data))
        source, generation = "recording", row.generation
        metrics = document.get("metrics") or {}
    else:
        source, generation, metrics = "best", run.best_generation, run.best_metrics or {}
    sim = run.sim or {}
    model = sim.get("model", (run.config or {}).get("model", DEFAULT_MODEL))
    return SpeedPoint(
        kind="run",
        name=run.name or f"#{run.id}",
        run_id=run.id,
        gait=str(sim.get("gait") or "walk"),
        planar=bool(sim.get("planar")),
        model=int(model) if isinstance(model, int) else DEFAULT_MODEL,
        effort=sim.get("effort"),
        target_speed=_number(sim.get("target_speed")),
        source=source,  # type: ignore[arg-type]
        generation=generation,
        **_figures(metrics if isinstance(metrics, Mapping) else {}),  # type: ignore[arg-type]
    )
