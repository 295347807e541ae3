"""An optimization in a given world (`--world-*`): every rollout meets it, the controller
replays in it, and a bad world is one line naming the flag."""

import json
import shlex
from pathlib import Path

import pytest

from worker.optimize import curriculum
from worker.optimize.cli import BEST_FILE, optimize_main
from worker.optimize.library import load_controller
from worker.sim import PRESETS, simulate

SHORT = ["--preset", "planar-walk-1.25", "--duration", "0.6", "--popsize", "4", "--workers", "1"]
WORLD = ["--world-push", "0.3,0.1,200,0,0", "--world-slope", "4"]


def test_a_run_optimizes_in_its_world_and_its_command_carries_it(tmp_path: Path) -> None:
    out = tmp_path / "pushed"
    assert optimize_main([*SHORT, "--quiet", "--generations", "1", *WORLD, "--out", str(out)]) == 0
    best = json.loads((out / BEST_FILE).read_text())
    config = best["metadata"]["config"]
    assert config["pushes"] == [
        {
            "time": 0.3,
            "duration": 0.1,
            "force": [200.0, 0.0, 0.0],
            "body": "torso",
            "frame": "heading",
        }
    ]
    assert config["slope_deg"] == 4.0
    command = shlex.split(best["metadata"]["command"])
    assert command[command.index("--world-push") + 1] == "0.3,0.1,200,0,0,torso,heading"
    assert command[command.index("--world-slope") + 1] == "4"
    # its cost is the rollout's in that world, not on flat, calm ground
    controller = load_controller(out / BEST_FILE)
    assert simulate(controller.values, controller.config()).cost == best["metadata"]["cost"]
    flat = PRESETS["planar-walk-1.25"].config.replace(duration=0.6)
    assert simulate(controller.values, flat).cost != best["metadata"]["cost"]
    # a resumed run keeps its world
    resume = ["--resume", str(out), "--generations", "2", "--quiet", "--workers", "1"]
    assert optimize_main([*resume, "--world-slope", "2"]) == 2


def test_a_curriculum_controller_replays_in_its_world(tmp_path: Path) -> None:
    out = tmp_path / "uphill.json"
    argv = [*SHORT[:2], *SHORT[4:], "--stages", "paper:0.6:1:0.2", *WORLD]
    assert curriculum.main([*argv, "--world-terrain-roughness", "0.01", "--out", str(out)]) == 0
    controller = load_controller(out)
    config = controller.config()
    assert config.slope_deg == 4.0 and config.terrain_roughness == 0.01
    assert [p.force for p in config.pushes] == [(200.0, 0.0, 0.0)]
    assert controller.metadata["world"] == {
        "pushes": [
            {
                "time": 0.3,
                "duration": 0.1,
                "force": [200.0, 0.0, 0.0],
                "body": "torso",
                "frame": "heading",
            }
        ],
        "slope_deg": 4.0,
        "terrain": {"roughness": 0.01, "seed": 0},
    }
    assert simulate(controller.values, config).cost == controller.metadata["cost"]


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--world-push", "0.3,0.1,200"], "--world-push 1: expected"),
        (
            ["--world-push", "0.1,0.1,1,0,0", "--world-push", "0.9,0.1,1,0,0"],
            "--world-push 2, time",
        ),
        (["--world-push", "0.1,0.1,9000,0,0"], "--world-push 1, force"),
        (["--world-push", "0.1,0.1,1,0,0,tail"], "--world-push 1, body"),
        (["--world-slope", "45"], "--world-slope: 45 is outside"),
        (["--world-sensor-noise", "-0.1"], "--world-sensor-noise: a noise's SD cannot be negative"),
        (["--world-terrain-seed", "3"], "--world-terrain-seed: give --world-terrain-roughness"),
    ],
)
def test_a_bad_world_is_one_line_naming_the_flag(extra, message, tmp_path, capsys) -> None:
    assert optimize_main([*SHORT, "--out", str(tmp_path / "x"), *extra]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and message in err, err


def test_a_curriculum_push_must_start_within_every_stage(tmp_path: Path, capsys) -> None:
    argv = [*SHORT[:2], *SHORT[4:], "--stages", "paper:1:1:0.2,paper:0.5:1:0.1"]
    code = curriculum.main([*argv, "--world-push", "0.7,0.1,50,0,0", "--out", str(tmp_path / "c")])
    assert code == 2
    err = capsys.readouterr().err
    assert (
        "--world-push 1, time: 0.7 s is not before the end of stage 1's rollout (0.5 s)" in err
    ), err
