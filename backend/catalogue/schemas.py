"""Response bodies of the catalogue: what a run can be, as `GET /api/catalogue` serves it."""

from __future__ import annotations

from typing import Any, Literal

from pydantic import BaseModel, Field

import catalogue
from catalogue import bodies, perturbations, world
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
    effort: str | None = Field(
        default=None,
        description="the stage's own effort model, which the run's does not replace; null: the "
        "run's",
    )
    duration: float = Field(description="s of simulated time per rollout")
    popsize: int
    sigma0: float = Field(description="the step size its CMA-ES starts with, around the best")
    generations: int = Field(description="the stage's generations (maximum)")
    tolfun: float
    stagnation_generations: int | None = Field(description="null: no stagnation rule")
    until: str | None = Field(description="a stop rule that ends the stage early, or null")
    target_speed: float | None = Field(default=None, description="null: the run's")
    planar: bool | None = Field(
        default=None,
        description="true: the stage is on the planar model (its best starts a 3D stage by "
        "parameter name); null: the run's body",
    )


class TemplateOut(BaseModel):
    name: str = Field(description="what a run's `template` takes")
    label: str
    description: str
    preset: str = Field(description="the run's preset unless the request gives one")
    fields: dict[str, Any] = Field(
        description="the run's fields the template sets unless the request does (its start, "
        "its model revision)"
    )
    stages: list[StageTemplateOut]
    source: str = Field(description="the library chain its stages come from")


class TemplateList(BaseModel):
    items: list[TemplateOut]


class BoundedOut(BaseModel):
    """A number (or a pair, or a list of numbers) a run's body or robust objective takes."""

    name: str
    label: str
    minimum: float = Field(description="each number's lowest value, included")
    maximum: float = Field(description="each number's highest value, included")
    unit: str
    integer: bool = False
    shape: Literal["number", "pair", "list"] = Field(
        default="number", description="one number, [low, high], or a list of numbers"
    )
    default: Any = Field(
        default=None,
        description="what a field left out means; null: unchanged (the preset's body), or "
        "the rule the field's description gives",
    )


class NamedOut(BaseModel):
    name: str
    label: str


class MuscleGroupOut(NamedOut):
    muscles: list[str]


class BodyCatalogue(BaseModel):
    """What a what-if body (a run's `body`) takes: catalogue/bodies.py."""

    fields: list[BoundedOut] = Field(description="stature, mass and the extra masses")
    strength: Range = Field(description="the range of a strength factor")
    muscles: list[NamedOut] = Field(description="the muscles (of one leg) a factor may name")
    groups: list[MuscleGroupOut] = Field(description="the groups a factor may name")
    sides: list[NamedOut] = Field(
        description="suffixes that restrict a muscle or group to one leg (both without)"
    )


class RobustCatalogue(BaseModel):
    """What a run's `robust` objective takes: catalogue/perturbations.py."""

    k: BoundedOut
    quantile: BoundedOut
    nominal_default: bool = Field(description="whether world 0 is unperturbed by default")
    mix: list[BoundedOut] = Field(description="the perturbations' numbers, by name")
    push_directions: list[str]
    push_directions_default: list[str]


class PushCatalogue(BaseModel):
    """What a push of a run's `world` takes: catalogue/world.py."""

    time: BoundedOut = Field(description="s; also before the end of every stage's rollout")
    duration: BoundedOut
    force: BoundedOut = Field(description="each of the three components, N")
    max_force_n: float = Field(description="the most a push's force may have in all, N")
    max_pushes: int
    bodies: list[str] = Field(description="the bodies a push may act on, the model's")
    default_body: str
    frames: list[NamedOut] = Field(description="the frames a force may be given in")
    default_frame: str


class WorldCatalogue(BaseModel):
    """What a run's `world` takes: catalogue/world.py."""

    fields: list[BoundedOut] = Field(
        description="the slope, where it starts, the noises and the noise's seed"
    )
    slope_transition_m: float = Field(
        description="how far the ground takes to turn from level to a slope that starts ahead"
    )
    push: PushCatalogue
    terrain: list[BoundedOut] = Field(description="the uneven ground's roughness and seed")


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
    body: BodyCatalogue
    robust: RobustCatalogue
    world: WorldCatalogue
    models: list[ModelOut] = Field(
        default_factory=list,
        description="the model revisions a run may simulate (a run's `model`; docs/model.md)",
    )
    default_model: int = Field(
        bodies.DEFAULT_MODEL,
        description="a run's revision when neither it nor its warm start names one",
    )


class ModelOut(BaseModel):
    revision: int
    label: str
    description: str


def _choice(c: Choice) -> ChoiceOut:
    return ChoiceOut(name=c.name, label=c.label, description=c.description)


def body() -> BodyCatalogue:
    fields = []
    for name, (label, unit) in bodies.BODY_LABELS.items():
        lo, hi = bodies.BODY_FIELDS[name]  # type: ignore[misc]
        fields.append(BoundedOut(name=name, label=label, minimum=lo, maximum=hi, unit=unit))
    return BodyCatalogue(
        fields=fields,
        strength=Range(minimum=bodies.MIN_STRENGTH, maximum=bodies.MAX_STRENGTH),
        muscles=[NamedOut(name=m, label=bodies.MUSCLE_LABELS[m]) for m in bodies.MUSCLE_NAMES],
        groups=[
            MuscleGroupOut(name=g, label=g.replace("_", " "), muscles=list(members))
            for g, members in bodies.MUSCLE_GROUPS.items()
        ],
        sides=[NamedOut(name=suffix, label=side) for suffix, side in bodies.SIDES.items()],
    )


def robust() -> RobustCatalogue:
    mix = []
    for name, (lo, hi) in perturbations.MIX_RANGES.items():
        label, unit = perturbations.MIX_LABELS[name]
        default = perturbations.MIX_DEFAULTS[name]
        mix.append(
            BoundedOut(
                name=name,
                label=label,
                minimum=lo,
                maximum=hi,
                unit=unit,
                shape="pair"
                if name in perturbations.MIX_PAIRS
                else "list"
                if name in perturbations.MIX_LISTS
                else "number",
                default=list(default) if isinstance(default, tuple) else default,
            )
        )
    return RobustCatalogue(
        k=BoundedOut(
            name="k",
            label="Rollouts a candidate (K)",
            minimum=perturbations.MIN_ROBUST_K,
            maximum=perturbations.MAX_ROBUST_K,
            unit="",
            integer=True,
        ),
        quantile=BoundedOut(
            name="quantile",
            label="Pool by quantile",
            minimum=perturbations.QUANTILE_RANGE[0],
            maximum=perturbations.QUANTILE_RANGE[1],
            unit="",
            default=None,
        ),
        nominal_default=perturbations.DEFAULT_NOMINAL,
        mix=mix,
        push_directions=list(perturbations.PUSH_DIRECTIONS),
        push_directions_default=list(perturbations.MIX_DEFAULTS["push_directions"]),
    )


def _bounded(
    name: str, ranges: dict[str, tuple[float, float, bool]], labels: dict[str, tuple[str, str]]
) -> BoundedOut:
    lo, hi, integer = ranges[name]
    label, unit = labels[name]
    return BoundedOut(name=name, label=label, minimum=lo, maximum=hi, unit=unit, integer=integer)


def world_catalogue() -> WorldCatalogue:
    push = {
        name: _bounded(name, world.PUSH_RANGES, world.PUSH_LABELS) for name in world.PUSH_RANGES
    }
    return WorldCatalogue(
        fields=[_bounded(n, world.WORLD_RANGES, world.WORLD_LABELS) for n in world.WORLD_RANGES],
        slope_transition_m=world.SLOPE_TRANSITION_M,
        push=PushCatalogue(
            **push,
            max_force_n=world.MAX_PUSH_FORCE_N,
            max_pushes=world.MAX_PUSHES,
            bodies=list(world.PUSH_BODIES),
            default_body=world.DEFAULT_PUSH_BODY,
            frames=[NamedOut(name=f, label=world.FRAME_LABELS[f]) for f in world.PUSH_FRAMES],
            default_frame=world.DEFAULT_PUSH_FRAME,
        ),
        terrain=[
            _bounded(n, world.TERRAIN_RANGES, world.TERRAIN_LABELS) for n in world.TERRAIN_RANGES
        ],
    )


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
        body=body(),
        robust=robust(),
        world=world_catalogue(),
        models=[
            ModelOut(revision=r, label=label, description=text)
            for r, (label, text) in bodies.MODEL_LABELS.items()
        ],
        default_model=bodies.DEFAULT_MODEL,
    )


def templates() -> list[TemplateOut]:
    return [TemplateOut.model_validate(t.as_dict()) for t in catalogue.TEMPLATES.values()]
