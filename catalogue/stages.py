"""A run's stages as plain data: what a stage sets, the rules that can end one early, and how
a stored run's configuration reads as its list of stages.

A run is a sequence of stages; each is one CMA-ES optimization with its own objective, effort
model, rollout duration, target speed, body (planar or 3D), population, σ₀ and stopping rules, whose
mean starts at the previous stage's best (the first stage starts at the run's start values).
The model revision is the run's, for every stage. A planar stage's best hands on to a 3D stage
by parameter name, the 3D-only parameters keeping the run's start values (as the library's
chains went from the planar to the 3D model); a 3D stage's best has parameters the planar
model lacks, so a planar stage never follows a 3D one (`planar_after_3d`). A run without
stages is one stage made of its own fields, as every run was before stages existed, so a run
stored then reads the same.

    run_stages(run_config)   [{name, objective, effort, duration, target_speed, planar,
                               popsize, sigma0, generations, tolfun, stagnation_generations,
                               until}, ...]

The worker (`worker/runsetup.py`) turns each into a simulation config and optimizer settings;
the API (`backend/runs/schemas.py`) validates them and reports them.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from catalogue.choices import Choice

#: what a stage sets; a field a stage leaves out takes the run's value
STAGE_FIELDS: tuple[str, ...] = (
    "name",
    "objective",
    "effort",
    "duration",
    "target_speed",
    "planar",
    "popsize",
    "sigma0",
    "generations",
    "tolfun",
    "stagnation_generations",
    "until",
)
#: the stage fields that are also fields of a run (the run's value is their default)
RUN_STAGE_FIELDS: tuple[str, ...] = tuple(f for f in STAGE_FIELDS if f not in ("name", "until"))
#: the run fields a staged run takes from its last stage (what its result is optimized for);
#: its generations are the sum of its stages', its stopping rules its own
LAST_STAGE_FIELDS: tuple[str, ...] = tuple(
    f for f in RUN_STAGE_FIELDS if f not in ("generations", "tolfun", "stagnation_generations")
)
#: the most stages a run takes
MAX_STAGES = 20
#: how a stage's own effort model reads in its name
EFFORT_LABELS = {"activation": "min. activation", "torque": "min. torque", "metabolic": "metabolic"}

#: rules that end a stage before its generations are spent (besides CMA-ES's own criteria and
#: the stagnation rule); the stage's stop reason is the rule's name
STOP_RULES: tuple[Choice, ...] = (
    Choice(
        "no_fall",
        "Until it walks on",
        "The stage ends after the first generation whose best rollout does not fall over the "
        "stage's whole duration.",
    ),
)
STOP_RULE_NAMES: tuple[str, ...] = tuple(r.name for r in STOP_RULES)


def stage_name(stage: Mapping[str, Any], run_effort: str | None = None) -> str:
    """A stage's default name: its objective and duration, e.g. "bootstrap 3 s", its body when
    planar, e.g. "planar bootstrap 3 s", and its effort model when it is its own (not
    `run_effort`, the run's), e.g. "paper 10 s, min. activation"."""
    body = "planar " if stage.get("planar") else ""
    name = f"{body}{stage['objective']} {float(stage['duration']):g} s"
    effort = stage.get("effort")
    if effort and effort != run_effort:
        name = f"{name}, {EFFORT_LABELS.get(effort, effort)}"
    return name


def is_default_name(name: str, stage: Mapping[str, Any]) -> bool:
    """Whether `name` only says what the stage's default name says (its objective and
    duration, with or without the body and its effort model): such a name follows the
    stage's fields."""
    bare = name.removeprefix("planar ")
    flat = {**stage, "planar": False}
    return bare in (stage_name(flat, run_effort=stage.get("effort")), stage_name(flat))


def planar_after_3d(stages: Sequence[Mapping[str, Any]]) -> int | None:
    """The index of the first planar stage that follows a 3D one, or None: a 3D best has
    parameters the planar model lacks, so the bodies may only go from planar to 3D."""
    seen_3d = False
    for index, stage in enumerate(stages):
        if stage.get("planar"):
            if seen_3d:
                return index
        else:
            seen_3d = True
    return None


def run_stages(run_config: Mapping[str, Any]) -> list[dict[str, Any]]:
    """The stages of a stored run's configuration, every field filled in.

    A run stored with `stages` has them as they were resolved at creation; a run without (or
    stored before stages existed) is one stage of its own fields.
    """
    stored = run_config.get("stages")
    if stored:
        # stages stored before a stage had a body (or an effort model) of its own ran on the
        # run's
        planar = bool(run_config.get("planar"))
        return [
            {
                **stage,
                "planar": bool(stage.get("planar", planar)),
                "effort": stage.get("effort") or run_config.get("effort"),
            }
            for stage in stored
        ]
    stage = {key: run_config.get(key) for key in RUN_STAGE_FIELDS}
    stage["objective"] = stage["objective"] or "paper"  # runs stored before it was an option
    stage["planar"] = bool(stage["planar"])
    stage["until"] = None
    stage["name"] = stage_name(stage, run_effort=stage["effort"])
    return [stage]
