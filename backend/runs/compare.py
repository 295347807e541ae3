"""Runs side by side (GET /api/compare, the compare page, `gaitlab compare`): each run's cost
curve, its best gait's figures and gait cycle, and the configuration fields that differ.

A comparison is refused as a whole when one of its runs may not be read (or does not exist):
the answer never leaves a run out silently."""

from __future__ import annotations

import gzip
import json
from collections.abc import Sequence
from typing import Any

from backend.db import Database
from backend.models import Run, User
from backend.runs import repository
from backend.runs.schemas import (
    CompareCycle,
    ComparedRun,
    CompareHistory,
    CompareOut,
    ComparePoint,
    CompareSummary,
    ConfigDifference,
    CycleSignal,
    HumanFigures,
)
from backend.runs.service import readable_runs, run_out
from catalogue.bodies import DEFAULT_MODEL
from catalogue.parameters import definitions

#: the signals of a gait cycle compared against the human bands (the hip and the pelvis also
#: in the gait lab's pelvis frame, as the run page draws them when a recording has them)
CYCLE_SIGNALS = (
    "hip_flexion_deg",
    "hip_flexion_lab_deg",
    "knee_flexion_deg",
    "ankle_dorsiflexion_deg",
    "pelvis_tilt_deg",
    "pelvis_tilt_lab_deg",
    "grf_vertical_bw",
)
SUMMARY_METRICS = (
    "mean_speed",
    "stride_length_m",
    "stride_frequency_hz",
    "cost_of_transport",
    "peak_grf_bw",
    "fall_time",
)
#: stored configuration keys left out of the difference: the name (the legend says it), the
#: start values (compared parameter by parameter), a library controller's simulation
#: configuration (the warm start names the controller)
NOT_COMPARED = ("name", "start_values", "source_config")
HISTORY_POINTS = 400


def compare_runs(
    db: Database,
    user: User,
    run_ids: Sequence[int],
    *,
    visibility: str = "owner",
    max_points: int = HISTORY_POINTS,
) -> CompareOut:
    """The runs `run_ids`, in that order, side by side; a 404 naming every run the user may
    not read (or that does not exist), before anything else is read."""
    with db.read() as session:
        runs = dict(zip(run_ids, readable_runs(session, user, run_ids, visibility), strict=True))
        compared = [_compared(session, runs[run_id], max_points) for run_id in run_ids]  # type: ignore[arg-type]
        configs = [dict(runs[run_id].config) for run_id in run_ids]  # type: ignore[union-attr]
    return CompareOut(runs=compared, differences=differences(configs))


def _compared(session: Any, run: Run, max_points: int) -> ComparedRun:
    history = _history(session, run.id, max_points)
    told, wall_time_s = repository.generation_totals(session, run.id)
    row = repository.recording(session, run.id, None)
    document = json.loads(gzip.decompress(row.data)) if row is not None else None
    summary = _summary(run, row, document, told, wall_time_s)
    cycle = _cycle(row.generation, row.cost, document) if row is not None else None
    return ComparedRun(run=run_out(run), summary=summary, history=history, gait_cycle=cycle)


def _history(session: Any, run_id: int, max_points: int) -> CompareHistory:
    points = repository.generation_costs(session, run_id)
    keep = repository.downsample(points, max_points)
    downsampled = len(keep) < len(points)
    rows = repository.generations(session, run_id, 0, keep if downsampled else None)
    items = [
        ComparePoint(
            index=g.index,
            best_cost=g.best_cost,
            run_best_cost=g.run_best_cost,
            sigma=g.sigma,
            breakdown=dict(g.best_breakdown or {}),
            stage=g.stage or 0,
        )
        for g in rows
    ]
    return CompareHistory(total=len(points), downsampled=downsampled, items=items)


def _summary(
    run: Run, row: Any, document: dict[str, Any] | None, told: int, wall_time_s: float
) -> CompareSummary:
    if row is not None and document is not None:
        source, generation, cost = "recording", row.generation, row.cost
        metrics = document.get("metrics") or {}
        human = document.get("human")
    elif run.best_generation is not None:
        source, generation, cost = "best", run.best_generation, run.best_cost
        metrics = run.best_metrics or {}
        human = metrics.get("human")
    else:
        source, generation, cost, metrics, human = "none", None, None, {}, None
    return CompareSummary(
        source=source,  # type: ignore[arg-type]
        generation=generation,
        cost=cost,
        **{key: _number(metrics.get(key)) for key in SUMMARY_METRICS},
        human=HumanFigures.model_validate(human) if isinstance(human, dict) else None,
        generations=told,
        evaluations=run.evaluations or 0,
        wall_time_s=wall_time_s,
    )


def _number(value: Any) -> float | None:
    return float(value) if isinstance(value, int | float) and not isinstance(value, bool) else None


def _cycle(generation: int, cost: float, document: dict[str, Any] | None) -> CompareCycle | None:
    cycle = (document or {}).get("gait_cycle")
    if not isinstance(cycle, dict):
        return None
    sides: dict[str, dict[str, CycleSignal]] = {}
    for side in ("right", "left"):
        found = cycle.get(side)
        signals: dict[str, Any] = found if isinstance(found, dict) else {}
        sides[side] = {
            key: CycleSignal(mean=signals[key].get("mean") or [], sd=signals[key].get("sd"))
            for key in CYCLE_SIGNALS
            if isinstance(signals.get(key), dict)
        }
    strides = cycle.get("strides")
    if not isinstance(strides, int):  # counted per leg
        per_leg = [
            cycle[side].get("strides")
            for side in ("right", "left")
            if isinstance(cycle.get(side), dict)
        ]
        counts = [n for n in per_leg if isinstance(n, int)]
        strides = max(counts) if counts else None
    return CompareCycle(generation=generation, cost=cost, strides=strides, **sides)


# ---------------------------------------------------------------------------- the difference


def differences(configs: Sequence[dict[str, Any]]) -> list[ConfigDifference]:
    """The configuration fields whose values are not the same in every one of `configs`
    (stored run configurations), in a stable order: the run's own fields, the stages', then
    the parameters the runs start from (the preset's initial values where a run has no warm
    start) that differ."""
    flat = [_flatten(config) for config in configs]
    fields = list(dict.fromkeys(key for f in flat for key in f))
    out = [
        ConfigDifference(field=key, values=values)
        for key in fields
        if not _same(values := [f.get(key) for f in flat])
    ]
    starts = [_start_values(config) for config in configs]
    names = list(dict.fromkeys(name for s in starts for name in s))
    out += [
        ConfigDifference(field=f"parameters.{name}", values=values)
        for name in names
        if not _same(values := [s.get(name) for s in starts])
    ]
    return out


def _same(values: list[Any]) -> bool:
    return all(v == values[0] for v in values[1:])


def _flatten(config: dict[str, Any]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in config.items():
        if key in NOT_COMPARED:
            continue
        if key == "warm_start":
            out[key] = warm_start_text(value)
        elif key == "stages" and isinstance(value, list):
            for i, stage in enumerate(value):
                _into(out, f"stages.{i}", stage)
        else:
            _into(out, key, value)
    out.setdefault("model", DEFAULT_MODEL)  # runs stored before it was an option
    out.setdefault("warm_start", None)
    return out


def _into(out: dict[str, Any], prefix: str, value: Any) -> None:
    """Nested objects as dotted fields; lists and scalars as they are."""
    if isinstance(value, dict):
        for key, inner in value.items():
            _into(out, f"{prefix}.{key}", inner)
    else:
        out[prefix] = value


def warm_start_text(warm: Any) -> str | None:
    """What a run started from, in words (its values are compared as parameters)."""
    if not isinstance(warm, dict):
        return None
    given = {k: v for k, v in warm.items() if v is not None}
    if "controller" in given:
        return f"controller {given['controller']}"
    if "run_id" in given:
        return f"run {given['run_id']}'s best"
    if "values" in given:
        return "given values"
    return None


def _start_values(config: dict[str, Any]) -> dict[str, float]:
    """The parameter values a run starts from: its warm start's over the initial values of its
    gait on its model (planar or 3D)."""
    gait = str(config.get("gait", "walk"))
    planar = bool(config.get("planar", False))
    values = {d.name: d.initial(gait) for d in definitions(planar)}
    values.update({str(k): float(v) for k, v in (config.get("start_values") or {}).items()})
    return values
