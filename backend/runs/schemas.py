"""Request and response bodies of the runs domain."""

from __future__ import annotations

import datetime as dt
import re
from typing import Annotated, Any, Literal

from pydantic import (
    AfterValidator,
    BaseModel,
    ConfigDict,
    Field,
    ValidationError,
    field_validator,
    model_validator,
)
from pydantic.json_schema import WithJsonSchema
from pydantic_core import InitErrorDetails, PydanticCustomError

from backend.kit.text import Text
from catalogue import (
    EFFORTS,
    GAITS,
    MAX_STAGES,
    NAME_PATTERN,
    OBJECTIVES,
    PARAMETER_NAMES,
    PRESETS,
    RUN_OPTIONS,
    SINCE,
    STOP_RULE_NAMES,
    TEMPLATE_NAMES,
    THREE_D_ONLY,
    planar_after_3d,
)
from catalogue import world as worlds
from catalogue.bodies import DEFAULT_MODEL, MODELS, MUSCLE_GROUPS, check_body
from catalogue.perturbations import check_robust

PARAM_NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_.]{0,99}$")
SIM_FIELDS = ("gait", "target_speed", "duration", "effort", "planar")


def _field_error(loc: tuple[str | int, ...], reason: str, value: Any) -> ValidationError:
    """A validation error of the field at `loc` (a model validator's own errors otherwise name
    the whole model)."""
    return ValidationError.from_exception_data(
        "RunConfig",
        [InitErrorDetails(type=PydanticCustomError("invalid", reason), loc=loc, input=value)],
    )


def _shown(value: str) -> str:
    """A value for an error message, cut short (the message must not echo a huge input)."""
    return repr(value if len(value) <= 40 else value[:40] + "…")


def _member(names: tuple[str, ...]) -> AfterValidator:
    """Checks that a string is one of the catalogue's `names`."""

    def check(value: str) -> str:
        if value not in names:
            raise ValueError(f"expected one of {', '.join(names)}, got {_shown(value)}")
        return value

    return AfterValidator(check)


def _enum(names: tuple[str, ...], description: str | None = None) -> WithJsonSchema:
    schema: dict[str, Any] = {"type": "string", "enum": list(names)}
    if description:
        schema["description"] = description
    return WithJsonSchema(schema)


Gait = Annotated[str, _member(GAITS), _enum(GAITS)]
Effort = Annotated[str, _member(EFFORTS), _enum(EFFORTS)]
Objective = Annotated[
    str,
    _member(OBJECTIVES),
    _enum(
        OBJECTIVES,
        "paper (the default): effort plus the paper's task terms; bootstrap: a shaped cost for "
        "a controller that does not walk yet; paced: the paper's plus a penalty for falling "
        "short of the target speed on average (GET /api/catalogue describes each)",
    ),
]


StopRule = Annotated[
    str,
    _member(STOP_RULE_NAMES),
    _enum(
        STOP_RULE_NAMES,
        "a rule that ends the stage early; no_fall: after the first generation whose best "
        "rollout does not fall (GET /api/catalogue describes each)",
    ),
]


def _ranged(name: str, description: str | None = None) -> Any:
    """An optional field with the range of the catalogue's run option `name`."""
    option = RUN_OPTIONS[name]
    kind = int if option.integer else float
    low, high = kind(option.minimum), kind(option.maximum)
    if option.exclusive_minimum:
        return Field(default=None, gt=low, le=high, description=description)
    return Field(default=None, ge=low, le=high, description=description)


class WarmStart(BaseModel):
    # exactly one of the three keys (the schema says so too)
    model_config = ConfigDict(
        extra="forbid",
        allow_inf_nan=False,
        json_schema_extra={"minProperties": 1, "maxProperties": 1},
    )

    run_id: int | None = Field(
        default=None, ge=1, le=2**31 - 1, description="start from this run's best"
    )
    values: dict[str, float] | None = Field(
        default=None, max_length=1000, description="start from these values"
    )
    controller: str | None = Field(
        default=None,
        pattern=NAME_PATTERN,
        max_length=100,
        description="start from this controller of the gait library (GET /api/controllers)",
    )

    @model_validator(mode="after")
    def _exactly_one(self) -> WarmStart:
        given = [v for v in (self.run_id, self.values, self.controller) if v is not None]
        if len(given) != 1 or len(self.model_fields_set) != 1:
            raise ValueError("give exactly one of run_id, values or controller")
        if self.values is not None:
            if not self.values:
                raise ValueError("values must name at least one parameter")
            for name in self.values:
                if not PARAM_NAME.match(name):
                    raise ValueError(f"not a parameter name: {_shown(name)}")
                if name not in PARAMETER_NAMES:
                    raise ValueError(f"unknown parameter {_shown(name)} in values")
        return self


class StageOptions(BaseModel):
    """One stage of a run as a request gives it: every field optional (a field left out takes
    the run's value; `stagnation_generations: null` turns the stagnation rule off)."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)

    name: Text | None = Field(default=None, max_length=100)
    objective: Objective | None = None
    effort: Effort | None = Field(
        default=None,
        description="the stage's effort model (metabolic, activation, torque); default: the "
        "run's. A template's stage that sets one keeps it (it is part of the recipe: e.g. the "
        "discovery stages under min. activation); the run's effort is the other stages'",
    )
    duration: float | None = _ranged("duration", "s of simulated time per rollout")
    target_speed: float | None = _ranged(
        "target_speed", "m/s; each gait takes its own range (GET /api/catalogue)"
    )
    planar: bool | None = Field(
        default=None,
        description="the stage's body: the sagittal-plane model (true) or the 3D one (false); "
        "default: the run's. A planar stage's best starts a 3D stage by parameter name (the "
        "3D-only parameters at the run's start values); a planar stage may not follow a 3D one",
    )
    popsize: int | None = _ranged("popsize")
    sigma0: float | None = _ranged(
        "sigma0", "the step size the stage's CMA-ES starts with, around the previous best"
    )
    generations: int | None = _ranged("generations", "the stage's generations (maximum)")
    tolfun: float | None = _ranged("tolfun")
    stagnation_generations: int | None = _ranged("stagnation_generations")
    until: StopRule | None = None


class Stage(BaseModel):
    """A stage as stored, every field filled in."""

    name: str
    objective: Objective
    effort: Effort
    duration: float
    target_speed: float
    planar: bool
    popsize: int
    sigma0: float
    generations: int
    tolfun: float
    stagnation_generations: int | None
    until: StopRule | None


class BodyOptions(BaseModel):
    """A what-if body: a weaker (or stronger) muscle or group, another stature or mass, a load
    (docs/model.md, Perturbations). Fields left out keep the preset's body."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)

    strength: dict[str, float] | None = Field(
        default=None,
        description="factor on each named muscle's or group's force (and mass), e.g. "
        '{"plantarflexors": 0.6} or {"SOL_l": 0.8}; groups: ' + ", ".join(MUSCLE_GROUPS),
    )
    stature: float | None = Field(default=None, description="m")
    mass: float | None = Field(default=None, description="kg")
    extra_mass_torso: float | None = Field(default=None, description="kg added to the torso")
    extra_mass_legs: float | None = Field(default=None, description="kg added to each leg")

    @model_validator(mode="after")
    def _in_range(self) -> BodyOptions:
        check_body(self.model_dump(exclude_none=True))
        return self


class RobustOptions(BaseModel):
    """The robust objective: each candidate's cost over K perturbed rollouts, common to a
    generation and fresh each one (docs/model.md, Perturbations; worker/optimize/robust.py)."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)

    k: int = Field(description="rollouts a candidate, world 0 unperturbed unless nominal is false")
    mix: dict[str, Any] | None = Field(
        default=None,
        description="what the perturbed worlds may hold: push_force_n [lo, hi] N (0.1 s on the "
        "torso, push_directions of forward, backward, sideways), slope_deg (±), mass_fraction "
        "(±), timesteps [s], sensor_noise, motor_noise",
    )
    quantile: float | None = Field(default=None, description="pool by this quantile, not the mean")
    nominal: bool = True
    stratified: bool = Field(
        default=False,
        description="draw the slope, push force and mass one world in each equal part of their "
        "range (a Latin hypercube), not independently; stored only when true",
    )

    @model_validator(mode="after")
    def _in_range(self) -> RobustOptions:
        check_robust(self.model_dump(exclude_none=True))
        return self


def _bounds(lo: float, hi: float, _integer: bool = False) -> dict[str, Any]:
    """The JSON schema's bounds of a number within [lo, hi] (its type is the field's, which may
    be null), checked by catalogue.world.check_world, which says why a value is refused."""
    return {"minimum": lo, "maximum": hi}


class PushOptions(BaseModel):
    """A push: a force on one body's centre of mass from `time` for `duration` seconds."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)

    time: float = Field(
        description="s from the start; before the end of every stage's rollout",
        json_schema_extra=_bounds(*worlds.PUSH_RANGES["time"][:2]),
    )
    duration: float = Field(
        description="s", json_schema_extra=_bounds(*worlds.PUSH_RANGES["duration"][:2])
    )
    force: list[float] = Field(
        description=f"N, [forward, left, up] in the heading frame or [x, y, z] in the world's; "
        f"at most {worlds.MAX_PUSH_FORCE_N:g} N in all",
        json_schema_extra={
            "minItems": 3,
            "maxItems": 3,
            "items": {"type": "number", **_bounds(*worlds.PUSH_RANGES["force"][:2])},
        },
    )
    body: str = Field(
        default=worlds.DEFAULT_PUSH_BODY,
        description="the body pushed (its centre of mass)",
        json_schema_extra={"enum": list(worlds.PUSH_BODIES)},
    )
    frame: str = Field(
        default=worlds.DEFAULT_PUSH_FRAME,
        description="heading: forward along the walker's heading, left, up; world: x, y, z",
        json_schema_extra={"enum": list(worlds.PUSH_FRAMES)},
    )


class TerrainOptions(BaseModel):
    """Uneven ground: a height field of Gaussian heights (docs/model.md, Perturbations)."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)

    roughness: float = Field(
        description="m, the SD of the heights; 0: the flat floor",
        json_schema_extra=_bounds(*worlds.TERRAIN_RANGES["roughness"][:2]),
    )
    seed: int = Field(default=0, json_schema_extra=_bounds(*worlds.TERRAIN_RANGES["seed"]))


class WorldOptions(BaseModel):
    """The world the run is optimized and recorded in, in every stage (docs/model.md,
    Perturbations); fields left out leave the level, unpushed, noiseless floor."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)

    pushes: list[PushOptions] | None = Field(
        default=None, json_schema_extra={"maxItems": worlds.MAX_PUSHES}
    )
    slope_deg: float | None = Field(
        default=None,
        description="the ground's slope along the heading, uphill +",
        json_schema_extra=_bounds(*worlds.WORLD_RANGES["slope_deg"][:2]),
    )
    slope_start_m: float | None = Field(
        default=None,
        description="where the slope starts, metres ahead of the start along the heading: "
        f"level ground, then the slope over {worlds.SLOPE_TRANSITION_M:g} m (default 0: the "
        "slope from the start)",
        json_schema_extra=_bounds(*worlds.WORLD_RANGES["slope_start_m"][:2]),
    )
    terrain: TerrainOptions | None = None
    sensor_noise: float | None = Field(
        default=None,
        description="SD of the noise on the feedback signals",
        json_schema_extra=_bounds(*worlds.WORLD_RANGES["sensor_noise"][:2]),
    )
    motor_noise: float | None = Field(
        default=None,
        description="SD of the noise on the excitations",
        json_schema_extra=_bounds(*worlds.WORLD_RANGES["motor_noise"][:2]),
    )
    noise_seed: int | None = Field(
        default=None,
        description="the noise's seed (default 0)",
        json_schema_extra=_bounds(*worlds.WORLD_RANGES["noise_seed"]),
    )


class RunOptions(BaseModel):
    """Everything a run can be configured with; all optional so that a clone can change a few.
    NaN and infinities are refused (JSON parsers accept them), so a stored config is JSON."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)

    name: Text | None = Field(default=None, max_length=200)
    preset: Text | None = None
    # the ranges are the catalogue's (GET /api/catalogue serves them to the dashboard's form)
    target_speed: float | None = _ranged(
        "target_speed", "m/s; each gait takes its own range (GET /api/catalogue)"
    )
    gait: Gait | None = None
    effort: Effort | None = None
    duration: float | None = _ranged("duration", "s of simulated time per rollout")
    planar: bool | None = None
    objective: Objective | None = None
    popsize: int | None = _ranged("popsize")
    sigma0: float | None = _ranged("sigma0")
    generations: int | None = _ranged("generations")
    seed: int | None = _ranged("seed")
    time_budget_s: float | None = _ranged("time_budget_s")
    tolfun: float | None = _ranged("tolfun")
    stagnation_generations: int | None = _ranged("stagnation_generations")
    free: list[str] | None = Field(default=None, min_length=1, max_length=1000)
    warm_start: WarmStart | None = None
    model: int | None = Field(
        default=None,
        description="the model revision (docs/model.md); default: the warm start's (a library "
        f"controller's or a run's), else {DEFAULT_MODEL}",
        json_schema_extra={"enum": list(MODELS)},
    )
    body: BodyOptions | None = Field(
        default=None,
        description="a what-if body the run optimizes under; default: the warm start's (a "
        "controller made on a changed body), else the preset's",
    )
    robust: RobustOptions | None = Field(
        default=None, description="judge each candidate on K perturbed rollouts (none: one)"
    )
    world: WorldOptions | None = Field(
        default=None,
        description="the world every stage is optimized and recorded in: pushes, slope, "
        "uneven ground, noise (none: the level, unpushed floor)",
    )
    template: str | None = Field(
        default=None,
        max_length=100,
        description="a staged run's template (GET /api/templates): its preset, start and "
        "stages, unless given; a run field given applies to every stage of the template",
        json_schema_extra={"enum": list(TEMPLATE_NAMES)},
    )
    stages: list[StageOptions] | None = Field(
        default=None,
        min_length=1,
        max_length=MAX_STAGES,
        description="the run's stages, in order, each warm-started from the previous one's "
        "best; a field a stage leaves out takes the run's value",
    )

    @field_validator("model")
    @classmethod
    def _known_model(cls, value: int | None) -> int | None:
        if value is not None and value not in MODELS:
            raise ValueError(
                f"unknown model revision {value}; known: {', '.join(map(str, MODELS))}"
            )
        return value

    @field_validator("template")
    @classmethod
    def _known_template(cls, value: str | None) -> str | None:
        if value is not None and value not in TEMPLATE_NAMES:
            raise ValueError(
                f"unknown template {_shown(value)}; known: {', '.join(TEMPLATE_NAMES)}"
            )
        return value

    @field_validator("preset")
    @classmethod
    def _known_preset(cls, value: str | None) -> str | None:
        if value is not None and value not in PRESETS:
            raise ValueError(f"unknown preset {_shown(value)}; known: {', '.join(PRESETS)}")
        return value

    @field_validator("free")
    @classmethod
    def _free_names(cls, value: list[str] | None) -> list[str] | None:
        if value is None:
            return None
        if not value:
            raise ValueError("free must name at least one parameter (or be omitted)")
        for name in value:
            if not PARAM_NAME.match(name):
                raise ValueError(f"not a parameter name: {_shown(name)}")
            if name not in PARAMETER_NAMES:
                raise ValueError(f"unknown parameter {_shown(name)}")
        if len(set(value)) != len(value):
            raise ValueError("free names a parameter twice")
        return value


class RunCreate(RunOptions):
    preset: str | None = Field(  # type: ignore[assignment]
        default=None,
        description="a name from GET /api/presets; required unless a template gives it",
        json_schema_extra={"enum": list(PRESETS)},
    )


class RunConfig(BaseModel):
    """A run's complete configuration, as stored: defaults filled in, seed chosen."""

    name: str
    preset: str
    target_speed: float
    gait: Gait
    effort: Effort
    duration: float
    planar: bool
    objective: Objective
    popsize: int
    sigma0: float
    generations: int
    seed: int
    time_budget_s: float | None
    tolfun: float
    stagnation_generations: int
    free: list[str] | None
    warm_start: WarmStart | None
    template: str | None = None
    stages: list[Stage] | None = None
    model: int = DEFAULT_MODEL  # runs stored before it was an option ran on revision 1
    body: dict[str, Any] | None = None  # checked (catalogue.bodies.check_body) when given
    robust: dict[str, Any] | None = None  # checked (catalogue.perturbations.check_robust)
    world: dict[str, Any] | None = None  # checked (catalogue.world.check_world)

    @model_validator(mode="after")
    def _stage_bodies(self) -> RunConfig:
        """The stages' bodies go from planar to 3D only, and every stage has a parameter of
        its model free: a 422 naming the stage's `planar` (or `free`)."""
        stages = [stage.model_dump() for stage in self.stages or []]
        index = planar_after_3d(stages)
        if index is not None:
            earlier = max(i for i in range(index) if not stages[i]["planar"])
            raise _field_error(
                ("stages", index, "planar"),
                f"a planar stage cannot follow a 3D one (stage {earlier} is 3D): a 3D stage's "
                "best has parameters the planar model lacks; put the planar stages first",
                True,
            )
        later = [name for name in self.free or [] if SINCE.get(name, 1) > self.model]
        if later:
            raise _field_error(
                ("free",),
                f"{later[0]} is a parameter of model revision {SINCE[later[0]]} on; this run is "
                f"on revision {self.model} (set model to {SINCE[later[0]]} or leave it out of free)",
                self.free,
            )
        bodies = [stage["planar"] for stage in stages] or [self.planar]
        if self.free and any(bodies) and all(name in THREE_D_ONLY for name in self.free):
            raise _field_error(
                ("free",),
                "the planar model has none of these parameters (all are the 3D model's "
                "only): free at least one parameter of the planar model",
                self.free,
            )
        return self

    def sim(self) -> dict[str, Any]:
        out = {**{key: getattr(self, key) for key in SIM_FIELDS}, "objective": self.objective}
        out["model"] = self.model
        if self.body:
            out.update(self.body)
        out.update(worlds.sim_fields(self.world))  # as the simulation's fields
        return out

    def optimizer(self) -> dict[str, Any]:
        return {
            "popsize": self.popsize,
            "sigma0": self.sigma0,
            "seed": self.seed,
            "max_generations": self.generations,
            "time_budget_s": self.time_budget_s,
            "tolfun": self.tolfun,
            "stagnation_generations": self.stagnation_generations,
        }


class Owner(BaseModel):
    id: int
    name: str


class Progress(BaseModel):
    generation: int
    max_generations: int
    fraction: float
    evaluations: int


class StageOut(Stage):
    index: int
    first_generation: int | None = Field(
        description="the run's generation the stage began with; null until it begins"
    )


class RunOut(BaseModel):
    id: int
    name: str
    state: str
    owner: Owner
    preset: str
    config: dict[str, Any]
    sim: dict[str, Any]
    seed: int
    code_version: str
    created_at: dt.datetime
    started_at: dt.datetime | None
    finished_at: dt.datetime | None
    updated_at: dt.datetime
    progress: Progress
    best_cost: float | None
    best_generation: int | None
    best_metrics: dict[str, Any] | None
    stop_reason: str | None
    error: str | None
    parent_id: int | None
    has_model: bool
    stage: int = Field(description="the index of the stage the run is in (0 for one stage)")
    stages: list[StageOut] = Field(
        description="the run's stages (one for a run without stages), each with the "
        "generation it began with"
    )
    tags: list[str] = Field(description="the run's tags, sorted")
    notes: str = Field(description="the owner's notes, Markdown")
    notes_html: str = Field(
        description="the notes rendered: raw HTML escaped, links only to http, https and "
        "mailto, no images"
    )
    archived: bool = Field(description="hidden from the runs list unless asked for")
    archived_at: dt.datetime | None
    allowed_actions: list[
        Literal["pause", "resume", "cancel", "clone", "share", "edit", "delete"]
    ] = Field(
        description="what the credential that asked may do with the run now: the state "
        "changes its state allows (pause, resume, cancel; owner or admin), clone (an API "
        "token that reads the run), share, edit (rename, tags, notes, archive) and delete "
        "(owner or admin); empty for a share link"
    )


#: the most tags of a run, the longest tag, the longest notes (characters)
MAX_TAGS = 20
MAX_TAG_LENGTH = 40
MAX_NOTES_LENGTH = 20_000
#: a tag: lower case letters of any script, digits and . _ : + - /, starting with a letter or
#: digit (no spaces or commas, so that a list of tags reads unambiguously in a URL or a shell)
TAG_PATTERN = r"^[^\W_][\w.:+/-]*$"
_TAG = re.compile(TAG_PATTERN)


def check_tag(value: str) -> str:
    """A tag as stored: trimmed and lower-cased, then checked (a ValueError says why)."""
    tag = value.strip().lower()
    if not tag:
        raise ValueError("a tag must not be empty")
    if len(tag) > MAX_TAG_LENGTH:
        raise ValueError(f"a tag has at most {MAX_TAG_LENGTH} characters, got {len(tag)}")
    if not _TAG.match(tag):
        raise ValueError(
            f"a tag is letters, digits and . _ : + - /, starting with a letter or a digit; "
            f"got {_shown(tag)}"
        )
    return tag


Tag = Annotated[
    str,
    AfterValidator(check_tag),
    WithJsonSchema({"type": "string", "maxLength": MAX_TAG_LENGTH, "pattern": TAG_PATTERN}),
]


class RunUpdate(BaseModel):
    """What the owner (or an admin) may change of a run: its name, tags, notes, and whether it
    is archived. Fields left out stay as they are; `tags` replaces the whole set."""

    model_config = ConfigDict(extra="forbid")

    name: Text | None = Field(default=None, max_length=200)
    tags: list[Tag] | None = Field(
        default=None,
        description=f"at most {MAX_TAGS}, each at most {MAX_TAG_LENGTH} characters; stored "
        "in lower case, each once",
        json_schema_extra={"maxItems": MAX_TAGS},
    )
    notes: Text | None = Field(
        default=None,
        description="Markdown (raw HTML is text)",
        json_schema_extra={"maxLength": MAX_NOTES_LENGTH},
    )
    archived: bool | None = Field(default=None, description="hide the run from the runs list")

    @field_validator("tags", mode="before")
    @classmethod
    def _few(cls, value: Any) -> Any:
        if isinstance(value, list) and len(value) > MAX_TAGS:
            raise ValueError(f"at most {MAX_TAGS} tags, got {len(value)}")
        return value

    @field_validator("tags")
    @classmethod
    def _once(cls, value: list[str] | None) -> list[str] | None:
        return None if value is None else sorted(set(value))

    @field_validator("notes")
    @classmethod
    def _short(cls, value: str | None) -> str | None:
        if value is not None and len(value) > MAX_NOTES_LENGTH:
            raise ValueError(f"at most {MAX_NOTES_LENGTH} characters, got {len(value)}")
        return value


class StoragePart(BaseModel):
    rows: int
    bytes: int


class StorageOut(BaseModel):
    """What a run's rows take: the bytes of their stored values (JSON as text, blobs, and the
    fixed-width columns), not the database's indexes or page overhead."""

    run_id: int
    generations: StoragePart
    candidates: StoragePart
    recordings: StoragePart
    checkpoints: StoragePart
    events: StoragePart
    total_bytes: int


class RunList(BaseModel):
    items: list[RunOut]
    total: int
    limit: int
    offset: int


class GenerationOut(BaseModel):
    index: int
    best_cost: float
    median_cost: float
    worst_cost: float
    best_index: int
    best_breakdown: dict[str, float]
    best_metrics: dict[str, Any]
    sigma: float | None
    wall_time_s: float
    worker: str | None
    created_at: dt.datetime
    run_best_cost: float
    stage: int = Field(default=0, description="the index of the stage it belongs to")


class GenerationEvent(BaseModel):
    """The data of a `generation` event of a run's stream: the told generation exactly as
    `GET /api/runs/{id}/generations` lists it, the run's progress and its best cost."""

    run_id: int
    generation: GenerationOut
    progress: Progress
    best_cost: float


class GenerationList(BaseModel):
    run_id: int
    last_event_id: int
    total: int
    downsampled: bool
    items: list[GenerationOut]


class CandidateOut(BaseModel):
    index: int
    cost: float | None
    breakdown: dict[str, float] | None
    metrics: dict[str, Any] | None
    values: dict[str, float]
    error: str | None
    worker: str | None


class CandidateList(BaseModel):
    run_id: int
    generation: int
    items: list[CandidateOut]


class RecordingSummary(BaseModel):
    """A recorded best gait, as the run page's generation picker lists it."""

    generation: int = Field(description="the generation whose best it is")
    cost: float
    created_at: dt.datetime
    stage: int = Field(default=0, description="the index of the generation's stage")
    metrics: dict[str, Any] | None = Field(
        default=None, description="the generation's best metrics (GenerationOut.best_metrics)"
    )


class RecordingList(BaseModel):
    items: list[RecordingSummary]


def progress_of(run: Any, done: int) -> Progress:
    """A run's progress once `done` generations are told."""
    return Progress(
        generation=done,
        max_generations=run.max_generations,
        fraction=min(1.0, done / run.max_generations) if run.max_generations else 0.0,
        evaluations=run.evaluations,
    )


def generation_out(g: Any) -> GenerationOut:
    """A told generation (a `Generation` row, or anything with its attributes) as the API lists
    it."""
    return GenerationOut.model_validate(g, from_attributes=True)


def generation_event(run: Any, row: Any) -> dict[str, Any]:
    """The data of the `generation` event for `row`, told for `run`: built from the same
    schema as `GET …/generations` (GenerationEvent), JSON-safe. The workers' pipeline stores
    exactly this, so a stream and the history can never disagree."""
    done = row.index + 1
    return GenerationEvent(
        run_id=run.id,
        generation=generation_out(row),
        progress=progress_of(run, done),
        best_cost=row.run_best_cost,
    ).model_dump(mode="json")


# ---------------------------------------------------------------------------- comparing runs

#: the most runs one comparison takes (a legend, a table column and a replay each)
MAX_COMPARED = 8
#: the comma-separated run ids of GET /api/compare, as the OpenAPI schema describes them
RUN_IDS_PATTERN = rf"^[0-9]{{1,10}}(,[0-9]{{1,10}}){{1,{MAX_COMPARED - 1}}}$"
_RUN_ID = re.compile(r"[0-9]{1,10}")


def parse_run_ids(text: str, max_id: int = 2**31 - 1, minimum: int = 2) -> list[int]:
    """The run ids of `?runs=3,5,9`, in their order; a ValueError says what is wrong (not a
    number, too few or too many, a run given twice, an id out of range)."""
    parts = text.split(",") if text else []
    for part in parts:
        if not _RUN_ID.fullmatch(part):
            raise ValueError(
                f"expected run ids separated by commas, e.g. 3,5,9; {_shown(part)} is not a run id"
            )
    ids = [int(part) for part in parts]
    if not minimum <= len(ids) <= MAX_COMPARED:
        what = "a comparison" if minimum == 2 else "the chart"
        raise ValueError(f"{what} takes {minimum} to {MAX_COMPARED} runs, got {len(ids)}")
    for run_id in ids:
        if not 1 <= run_id <= max_id:
            raise ValueError(f"run ids are from 1 to {max_id}, got {run_id}")
    twice = sorted({i for i in ids if ids.count(i) > 1})
    if twice:
        raise ValueError(f"run {', '.join(map(str, twice))} is given more than once")
    return ids


class HumanFigures(BaseModel):
    """The human-likeness figures of a recorded best gait (worker/sim/humanlike.py,
    docs/model.md), those the compare view shows."""

    score: float | None = Field(default=None, description="0–100 (docs/model.md)")
    band_coverage: dict[str, float | None] | None = Field(
        default=None,
        description="share of the gait cycle inside the human band (hip, knee, ankle, pelvis "
        "tilt); null for running, which has no band",
    )
    cadence_steps_per_min: float | None = None
    stance_knee_flexion_min_deg: float | None = None
    stance_knee_flexion_peak_deg: float | None = Field(
        default=None,
        description="walking: the peak in the first half of stance (loading response, "
        "mid-stance); running: over the whole stance",
    )
    peak_grf_raw_bw: float | None = None
    peak_grf_filtered_bw: float | None = Field(default=None, description="low-passed at 15 Hz")
    com_vertical_excursion_m: float | None = None


class CompareSummary(BaseModel):
    """A run's best gait in figures: from its latest recording when there is one (which also
    brings the human-likeness figures), else from its best generation's metrics."""

    source: Literal["recording", "best", "none"] = Field(
        description="recording: the latest recording of the best gait; best: the best "
        "generation's metrics (no recording yet); none: no generation told yet"
    )
    generation: int | None = Field(description="the generation the figures come from")
    cost: float | None
    mean_speed: float | None = Field(description="m/s")
    stride_length_m: float | None
    stride_frequency_hz: float | None
    cost_of_transport: float | None = Field(description="J/(kg·m), gross")
    peak_grf_bw: float | None = Field(description="peak vertical GRF, body weights")
    fall_time: float | None = Field(description="s; null: no fall")
    human: HumanFigures | None
    generations: int = Field(description="generations told")
    evaluations: int
    wall_time_s: float = Field(description="the told generations' wall time, added up")


class ComparePoint(BaseModel):
    """One generation of a compared run's cost curve."""

    index: int
    best_cost: float
    run_best_cost: float
    sigma: float | None
    breakdown: dict[str, float] = Field(description="the generation's best's cost terms")
    stage: int


class CompareHistory(BaseModel):
    total: int = Field(description="generations told")
    downsampled: bool = Field(description="fewer points than generations (first, last, best kept)")
    items: list[ComparePoint]


class CycleSignal(BaseModel):
    mean: list[float | None]
    sd: list[float | None] | None = None


class CompareCycle(BaseModel):
    """The compared signals of the recorded best gait over the gait cycle (101 samples from
    heel strike to heel strike; docs/architecture.md, Recordings): hip flexion, knee flexion,
    ankle dorsiflexion, pelvis tilt (the hip and the pelvis also in the gait lab's frame,
    `*_lab_deg`, when the recording has them) and vertical GRF."""

    generation: int
    cost: float
    strides: int | None = Field(description="complete strides averaged; 0: none")
    right: dict[str, CycleSignal]
    left: dict[str, CycleSignal]


class ConfigDifference(BaseModel):
    field: str = Field(
        description="a configuration field, dotted (stages.1.duration, body.mass, "
        "robust.k), or parameters.NAME for a parameter the runs start from at different values"
    )
    values: list[Any] = Field(description="each run's value, in the order of `runs`; null: unset")


class ComparedRun(BaseModel):
    run: RunOut
    summary: CompareSummary
    history: CompareHistory
    gait_cycle: CompareCycle | None = Field(
        description="the latest recording's gait cycle; null until the best is recorded"
    )


class CompareOut(BaseModel):
    runs: list[ComparedRun] = Field(description="in the order asked")
    differences: list[ConfigDifference] = Field(
        description="the configuration fields whose values differ between the runs, only those"
    )


# ---------------------------------------------------------------------- gaits against speed

SpeedQuantity = Literal["stride_length_m", "stride_frequency_hz", "cost_of_transport"]


class SpeedPoint(BaseModel):
    """One gait at its measured speed: a library controller's check rollout, or a run's best."""

    kind: Literal["controller", "run"]
    name: str = Field(description="the controller's name, or the run's name (else #id)")
    run_id: int | None = Field(default=None, description="the run's id (runs only)")
    gait: str = Field(description="walk or run (the marker's shape)")
    planar: bool
    model: int = Field(description="the model revision it was made on")
    effort: str | None = None
    target_speed: float | None = Field(default=None, description="m/s")
    source: Literal["check rollout", "recording", "best"] = Field(
        description="where the figures come from: the controller file's check rollout, the "
        "run's latest recording, or (not recorded yet) its best generation's evaluation"
    )
    generation: int | None = Field(default=None, description="the run's generation shown")
    speed: float | None = Field(description="mean speed over the rollout, m/s")
    stride_length_m: float | None
    stride_frequency_hz: float | None
    cadence_steps_per_min: float | None = Field(description="120 × stride frequency")
    cost_of_transport: float | None = Field(description="J/(kg·m), the model's metabolic energy")


class HumanCurve(BaseModel):
    """A human relation against speed: the band's low and high edges and its middle."""

    gait: Literal["walk", "run"]
    quantity: SpeedQuantity
    speed: list[float] = Field(description="m/s")
    low: list[float]
    mid: list[float]
    high: list[float]
    citation: str


class SpeedChartOut(BaseModel):
    """Cost of transport, stride length and stride frequency against speed (GET /api/speeds)."""

    controllers: list[SpeedPoint] = Field(description="the shipped library, sorted by name")
    runs: list[SpeedPoint] = Field(description="the runs asked for, in their order")
    human: list[HumanCurve]
    preferred_walking_speed: tuple[float, float] = Field(
        description="a person's preferred walking speed, mean and SD (m/s)"
    )
    preferred_walking_speed_citation: str
