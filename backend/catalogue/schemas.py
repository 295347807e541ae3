"""Response bodies of the catalogue: what a run can be, as `GET /api/catalogue` serves it."""

from __future__ import annotations

from typing import Any

from pydantic import BaseModel, Field

import catalogue
from catalogue.choices import Choice


class PresetOut(BaseModel):
    name: str
    gait: str
    target_speed: float = Field(description="m/s")
    duration: float = Field(description="s of simulated time per rollout")
    effort: str
    planar: bool
    description: str


class PresetList(BaseModel):
    items: list[PresetOut]


class ChoiceOut(BaseModel):
    name: str = Field(description="the value a run's configuration takes")
    label: str
    description: str


class Range(BaseModel):
    minimum: float
    maximum: float


class GaitOut(ChoiceOut):
    target_speed: Range = Field(description="the target speeds (m/s) a run of this gait takes")


class RunOptionOut(BaseModel):
    name: str
    label: str
    minimum: float
    maximum: float
    integer: bool
    exclusive_minimum: bool = Field(description="whether the minimum itself is refused")
    default: float | None = Field(
        description="the value when the field is left out; null: the preset's value (or, for "
        "the seed, one chosen at random)"
    )
    unit: str
    warm_start_default: float | None = Field(
        default=None,
        description="the value when the field is left out of a warm-started run; null: `default`",
    )


class Catalogue(BaseModel):
    """Everything a new run chooses from, with the ranges the API enforces."""

    presets: list[PresetOut]
    default_preset: str
    gaits: list[GaitOut]
    efforts: list[ChoiceOut]
    default_effort: str
    objectives: list[ChoiceOut]
    default_objective: str
    run_options: dict[str, RunOptionOut] = Field(
        description="every number a run takes, by name: its range and default"
    )
    run_states: list[str]
    terminal_states: list[str] = Field(description="the states a run never leaves")


def _choice(c: Choice) -> ChoiceOut:
    return ChoiceOut(name=c.name, label=c.label, description=c.description)


def presets() -> list[PresetOut]:
    return [PresetOut.model_validate(p.as_dict()) for p in catalogue.PRESETS.values()]


def build() -> Catalogue:
    gaits = [
        GaitOut(
            **_choice(g).model_dump(),
            target_speed=Range(minimum=g.speed_min, maximum=g.speed_max),
        )
        for g in catalogue.GAIT_CHOICES
    ]
    options: dict[str, Any] = {
        name: RunOptionOut.model_validate(o.as_dict()) for name, o in catalogue.RUN_OPTIONS.items()
    }
    return Catalogue(
        presets=presets(),
        default_preset=catalogue.DEFAULT_PRESET,
        gaits=gaits,
        efforts=[_choice(c) for c in catalogue.EFFORT_CHOICES],
        default_effort=catalogue.DEFAULT_EFFORT,
        objectives=[_choice(c) for c in catalogue.OBJECTIVE_CHOICES],
        default_objective=catalogue.DEFAULT_OBJECTIVE,
        run_options=options,
        run_states=list(catalogue.RUN_STATES),
        terminal_states=[s for s in catalogue.RUN_STATES if s in catalogue.TERMINAL_STATES],
    )
