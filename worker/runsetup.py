"""The one translation of a service run's stored configuration (``backend.runs.schemas
.RunConfig``, as the run row keeps it) into what its optimization runs on: the simulation
config, the parameter space with the run's free subset, the optimizer settings, the start
values. Every task reads a run through ``run_setup``; nothing else reads those fields.

    setup = run_setup(run.config)
    setup.config        worker.sim.SimConfig        (preset, then the run's own fields)
    setup.config_dict   its dict, as evaluations take it
    setup.space         stage 0's parameter space (below)
    setup.settings      OptimizerSettings           (no time budget: the service counts it
    setup.time_budget_s                              over its generation rows, across workers)
    setup.start_values  the warm start (a full or partial parameter set) or None
    setup.stages        one StageSetup per stage (one for a run without stages): its
                        SimConfig and dict (the run's, with the stage's objective, duration,
                        target speed and body, planar or 3D; the run's model revision), its
                        parameter space (param_space of its SimConfig, restricted to the
                        run's `free` names that model has), its OptimizerSettings (popsize,
                        σ₀, generations, stopping rules, seed + stage index) and its stop rule
                        (`until`)
    setup.stage(k)      stage k's; setup.config/config_dict/space/settings are stage 0's

Stage k's CMA-ES starts at stage k-1's best with the stage's σ₀, handed on by parameter name
(`worker.optimize.space.carry_over`: from a planar stage to a 3D one, the 3D-only parameters
keep the run's start values) (worker.runner).
"""

from __future__ import annotations

import functools
import json
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from catalogue import THREE_D_ONLY, run_stages
from catalogue.world import sim_fields as world_sim_fields
from worker.optimize.settings import OptimizerSettings
from worker.optimize.simconfig import config_to_dict
from worker.optimize.space import restrict


@dataclass(frozen=True)
class StageSetup:
    index: int
    name: str
    config: Any  # worker.sim.SimConfig
    config_dict: dict[str, Any]
    space: Any  # worker.sim.ParamSpace of the stage's body, or a FreeSubspace of it
    settings: OptimizerSettings
    until: str | None  # a stop rule of catalogue.STOP_RULES, or None


@dataclass(frozen=True)
class RunSetup:
    config: Any  # worker.sim.SimConfig
    config_dict: dict[str, Any]
    space: Any  # worker.sim.ParamSpace or a FreeSubspace of it
    settings: OptimizerSettings
    time_budget_s: float | None
    start_values: dict[str, float] | None
    stages: tuple[StageSetup, ...] = ()

    def stage(self, index: int) -> StageSetup:
        """Stage `index`'s setup, its config_dict the caller's to change."""
        stage = self.stages[index]
        return StageSetup(
            index=stage.index,
            name=stage.name,
            config=stage.config,
            config_dict=dict(stage.config_dict),
            space=stage.space,
            settings=stage.settings,
            until=stage.until,
        )

    @property
    def last_stage(self) -> int:
        return len(self.stages) - 1


def sim_config(run_config: Mapping[str, Any]) -> Any:
    """The run's SimConfig: its preset's, with the run's gait, speed, duration, effort, model
    and objective, its body and its world (pushes, slope, ground, noise: every stage's)."""
    from worker.sim import PRESETS

    preset = PRESETS[run_config["preset"]].config
    return preset.replace(
        gait=run_config["gait"],
        target_speed=float(run_config["target_speed"]),
        duration=float(run_config["duration"]),
        effort=run_config["effort"],
        planar=bool(run_config["planar"]),
        objective=run_config.get("objective") or "paper",  # runs stored before it was an option
        model=int(run_config.get("model") or 1),  # runs stored before it was an option: 1
        **dict(run_config.get("body") or {}),  # a what-if body (catalogue.bodies)
        **world_sim_fields(run_config.get("world")),  # its world (catalogue.world)
    )


def optimizer_settings(run_config: Mapping[str, Any], stage: int = 0) -> OptimizerSettings:
    """A stage's optimizer settings (`run_config` the stage's fields over the run's); stage k
    draws from seed + k, as the curriculum's stages do."""
    return OptimizerSettings(
        popsize=int(run_config["popsize"]),
        sigma0=float(run_config["sigma0"]),
        seed=int(run_config["seed"]) + stage,
        max_generations=int(run_config["generations"]),
        tolfun=float(run_config["tolfun"]),
        stagnation_generations=run_config.get("stagnation_generations"),
        time_budget_s=None,  # counted by the service over generations (see worker.runner)
    )


def stage_space(config: Any, free: list[str] | None) -> Any:
    """The parameter space of a stage's SimConfig (its body's parameters), restricted to the
    run's `free` names that body has (a planar stage leaves the 3D-only ones out: they keep
    their values, which a 3D stage after it frees)."""
    from worker.sim import param_space

    space = param_space(config)
    if not free:
        return space
    own = [n for n in free if not (config.planar and n in THREE_D_ONLY)]
    if not own:
        raise ValueError("free: the planar model has none of these parameters")
    return restrict(space, own)


def _stage_setup(
    run_config: Mapping[str, Any], index: int, stage: Mapping[str, Any], spaces: dict[bool, Any]
) -> StageSetup:
    fields = {**run_config, **stage}
    config = sim_config(fields)
    if config.planar not in spaces:  # one space per body (the gait is the run's)
        spaces[config.planar] = stage_space(config, run_config.get("free"))
    return StageSetup(
        index=index,
        name=str(stage["name"]),
        config=config,
        config_dict=config_to_dict(config),
        space=spaces[config.planar],
        settings=optimizer_settings(fields, index),
        until=stage.get("until"),
    )


@functools.lru_cache(maxsize=32)
def _setup(frozen: str) -> RunSetup:
    run_config = json.loads(frozen)
    budget = run_config.get("time_budget_s")
    start = run_config.get("start_values")
    spaces: dict[bool, Any] = {}
    stages = tuple(
        _stage_setup(run_config, i, s, spaces) for i, s in enumerate(run_stages(run_config))
    )
    return RunSetup(
        config=stages[0].config,
        config_dict=dict(stages[0].config_dict),
        space=stages[0].space,
        settings=stages[0].settings,
        time_budget_s=None if budget is None else float(budget),
        start_values=None if start is None else {str(k): float(v) for k, v in start.items()},
        stages=stages,
    )


def run_setup(run_config: Mapping[str, Any]) -> RunSetup:
    """The run's setup (cached per configuration: a worker reads the same run many times)."""
    setup = _setup(json.dumps(dict(run_config), sort_keys=True))
    # the dicts are the caller's to change; the rest is immutable or never changed
    return RunSetup(
        config=setup.config,
        config_dict=dict(setup.config_dict),
        space=setup.space,
        settings=setup.settings,
        time_budget_s=setup.time_budget_s,
        start_values=None if setup.start_values is None else dict(setup.start_values),
        stages=setup.stages,
    )
