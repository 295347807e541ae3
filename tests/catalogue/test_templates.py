"""The discovery templates are the library's chains: each stage of discover-walk and
discover-run is a stage of a command of the chain in walk-1.25-rev3-act-start's and run-3.0's
metadata, in order, on that command's body (its preset planar or not), effort model,
population and model revision, from the chain's starting values; and the rules of a run's stages (their names and bodies)."""

from __future__ import annotations

import json
import shlex
from typing import Any

import pytest

from catalogue import (
    PRESETS,
    TEMPLATES,
    is_default_name,
    planar_after_3d,
    run_stages,
    stage_name,
)
from catalogue.controllers import CONTROLLERS_DIR
from catalogue.stages import EFFORT_LABELS
from catalogue.templates import DISCOVERY_START


def chain_stages(controller: str) -> tuple[list[dict[str, Any]], dict[str, Any]]:
    """The stages of a controller's chain, one per curriculum stage, and what its first
    command started from (its --set values) and the model revision of every command."""
    meta = json.loads((CONTROLLERS_DIR / f"{controller}.json").read_text())["metadata"]
    stages: list[dict[str, Any]] = []
    sets: dict[str, float] = {}
    models = set()
    for command in meta["chain"]:
        words = shlex.split(command)
        options: dict[str, list[str]] = {}
        for flag, value in zip(words, words[1:], strict=False):
            if flag.startswith("--"):
                options.setdefault(flag, []).append(value)
        preset = PRESETS[options["--preset"][0]]
        models.add(int(options.get("--model", ["1"])[0]))
        speed = float(options.get("--target-speed", [preset.target_speed])[0])
        effort = options.get("--effort", [preset.effort])[0]
        if not stages:
            sets = {k: float(v) for k, v in (s.split("=") for s in options.get("--set", []))}
        for part in options["--stages"][0].split(","):
            objective, duration, generations, sigma = part.split(":")
            stages.append(
                {
                    "objective": objective,
                    "duration": float(duration),
                    "generations": int(generations),
                    "sigma0": float(sigma),
                    "popsize": int(options["--popsize"][0]),
                    "planar": preset.planar,
                    "target_speed": speed,
                    "effort": effort,
                }
            )
    return stages, {"sets": sets, "models": models}


def template_stages(name: str) -> list[dict[str, Any]]:
    """The template's stages as a run on its preset resolves them: a planar stage planar, the
    others on the preset's body; a stage's own target speed, else the preset's."""
    template = TEMPLATES[name]
    preset = PRESETS[template.preset]
    return [
        {
            "objective": s["objective"],
            "duration": s["duration"],
            "generations": s["generations"],
            "sigma0": s["sigma0"],
            "popsize": s["popsize"],
            "planar": bool(s["planar"]) if s["planar"] is not None else preset.planar,
            "target_speed": s["target_speed"] or preset.target_speed,
            "effort": s["effort"] or preset.effort,
        }
        for s in template.stages
    ]


@pytest.mark.parametrize(
    ("template", "controller"),
    [("discover-walk", "walk-1.25-rev3-act-start"), ("discover-run", "run-3.0")],
)
def test_a_discovery_template_is_its_controllers_chain(template: str, controller: str) -> None:
    stages, start = chain_stages(controller)
    assert template_stages(template) == stages
    t = TEMPLATES[template]
    assert start["sets"] == DISCOVERY_START == t.fields["warm_start"]["values"]
    (model,) = start["models"]
    assert t.fields.get("model", 1) == model
    assert f"{controller}.json" in t.source
    # the chain goes planar first, then 3D, and ends on the preset's body
    assert stages[0]["planar"] and not stages[-1]["planar"]
    assert not PRESETS[t.preset].planar and planar_after_3d(stages) is None
    # pycma's default tolerances and no stagnation or stop rule, as the curriculum runs a stage
    assert {(s["tolfun"], s["stagnation_generations"], s["until"]) for s in t.stages} == {
        (1e-11, None, None)
    }
    for stage in t.stages:
        own = f", {EFFORT_LABELS[stage['effort']]}" if stage["effort"] else ""
        assert stage["name"] == stage_name({**stage, "effort": None}) + own
        assert stage["name"].startswith("planar ") == bool(stage["planar"])


def test_stage_names_and_bodies() -> None:
    assert stage_name({"objective": "bootstrap", "duration": 3.0, "planar": True}) == (
        "planar bootstrap 3 s"
    )
    assert stage_name({"objective": "paced", "duration": 20, "planar": False}) == "paced 20 s"
    # a default name follows the stage's fields, with or without its body
    stage = {"objective": "paper", "duration": 10.0, "planar": False}
    assert is_default_name("paper 10 s", stage) and is_default_name("planar paper 10 s", stage)
    assert not is_default_name("paper 20 s", stage) and not is_default_name("mine", stage)
    assert planar_after_3d([{"planar": True}, {"planar": True}, {"planar": False}]) is None
    assert planar_after_3d([{"planar": False}, {"planar": False}]) is None
    assert planar_after_3d([{"planar": True}, {"planar": False}, {"planar": True}]) == 2


def test_stages_stored_without_a_body_are_on_the_runs() -> None:
    stored = {"objective": "paper", "duration": 1.0, "name": "paper 1 s", "generations": 2}
    assert [s["planar"] for s in run_stages({"planar": True, "stages": [stored] * 2})] == [
        True,
        True,
    ]
    mixed = [{**stored, "planar": True}, {**stored, "planar": False}]
    assert [s["planar"] for s in run_stages({"planar": False, "stages": mixed})] == [True, False]
    (one,) = run_stages({"planar": True, "objective": None, "duration": 0.5})
    assert one["planar"] is True and one["name"] == "planar paper 0.5 s"
    # stages stored before a stage had an effort model of its own are on the run's
    assert [s["effort"] for s in run_stages({"effort": "torque", "stages": [stored] * 2})] == [
        "torque",
        "torque",
    ]
    own = [{**stored, "effort": "activation"}, stored]
    assert [s["effort"] for s in run_stages({"effort": "metabolic", "stages": own})] == [
        "activation",
        "metabolic",
    ]
    # a run of one stage: its name does not repeat the run's effort
    (plain,) = run_stages({"effort": "activation", "objective": "paced", "duration": 2.0})
    assert plain["effort"] == "activation" and plain["name"] == "paced 2 s"
    # a stage's own effort model is in its default name, which follows it
    stage = {"objective": "paper", "duration": 10.0, "planar": False, "effort": "activation"}
    assert stage_name(stage) == "paper 10 s, min. activation"
    assert stage_name(stage, run_effort="activation") == "paper 10 s"
    assert is_default_name("paper 10 s, min. activation", stage)
    assert is_default_name("paper 10 s", stage) and not is_default_name("paper 10 s, x", stage)
