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


class StageTemplateOut(BaseModel):
    """A stage of a template: what it sets (a field it leaves out takes the run's value)."""

    name: str
    objective: str
    duration: float = Field(description="s of simulated time per rollout")
    popsize: int
    sigma0: float = Field(description="the step size its CMA-ES starts with, around the best")
    generations: int = Field(description="the stage's generations (maximum)")
    tolfun: float
    stagnation_generations: int | None = Field(description="null: no stagnation rule")
    until: str | None = Field(description="a stop rule that ends the stage early, or null")
    target_speed: float | None = Field(default=None, description="null: the run's")


class TemplateOut(BaseModel):
    name: str = Field(description="what a run's `template` takes")
    label: str
    description: str
    preset: str = Field(description="the run's preset unless the request gives one")
    fields: dict[str, Any] = Field(
        description="the run's fields the template sets unless the request does (its start)"
    )
    stages: list[StageTemplateOut]
    source: str = Field(description="the library chain its stages come from")


class TemplateList(BaseModel):
    items: list[TemplateOut]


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
    stop_rules: list[ChoiceOut] = Field(
        default_factory=list, description="the rules that end a stage early (`until`)"
    )
    templates: list[str] = Field(
        default_factory=list, description="the templates' names (GET /api/templates)"
    )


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
        stop_rules=[_choice(c) for c in catalogue.STOP_RULES],
        templates=list(catalogue.TEMPLATE_NAMES),
    )


def templates() -> list[TemplateOut]:
    return [TemplateOut.model_validate(t.as_dict()) for t in catalogue.TEMPLATES.values()]
