"""What-if bodies: optimizing under a changed body, and a controller that replays on it."""

import json
from pathlib import Path

import pytest

from worker.optimize import curriculum
from worker.optimize.cli import BEST_FILE, optimize_main
from worker.optimize.library import load_controller
from worker.sim import PRESETS, simulate

SHORT = ["--preset", "planar-walk-1.25", "--duration", "0.4", "--popsize", "4", "--workers", "1"]


def test_a_run_optimizes_under_the_changed_body_and_says_so(tmp_path):
    body = ["--strength", "plantarflexors=0.6", "--mass", "60", "--extra-mass-torso", "5"]
    out = tmp_path / "weak"
    assert optimize_main([*SHORT, "--quiet", "--generations", "1", *body, "--out", str(out)]) == 0
    best = json.loads((out / BEST_FILE).read_text())
    config = best["metadata"]["config"]
    assert config["strength"] == {"plantarflexors": 0.6}
    assert config["mass"] == 60.0 and config["extra_mass_torso"] == 5.0
    assert (
        "--strength plantarflexors=0.6 --mass 60.0 --extra-mass-torso 5.0"
        in (best["metadata"]["command"])
    )
    # its cost is the rollout's on the changed body, not on the preset's
    controller = load_controller(out / BEST_FILE)
    changed = simulate(controller.values, controller.config())
    assert changed.cost == best["metadata"]["cost"]
    plain = simulate(controller.values, PRESETS["planar-walk-1.25"].config.replace(duration=0.4))
    assert plain.cost != changed.cost
    resume = ["--resume", str(out), "--generations", "2", "--quiet", "--workers", "1"]
    assert optimize_main([*resume, "--mass", "70"]) == 2  # a resumed run keeps its body


def test_a_curriculum_controller_replays_on_its_body(tmp_path: Path):
    out = tmp_path / "light.json"
    argv = [*SHORT[:2], *SHORT[4:], "--stages", "paper:0.4:1:0.2", "--stature", "1.6"]
    assert curriculum.main([*argv, "--mass", "55", "--out", str(out)]) == 0
    controller = load_controller(out)
    config = controller.config()
    assert (config.stature, config.mass) == (1.6, 55.0)
    assert simulate(controller.values, config).cost == controller.metadata["cost"]


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--strength", "SOL"], "--strength: expected NAME=NUMBER, got 'SOL'"),
        (["--strength", "calf=0.5"], "--strength calf: unknown muscle or group"),
        (["--strength", "SOL=0"], "--strength SOL: 0.0 is outside"),
        (["--mass", "-3"], "--mass"),
    ],
)
def test_bad_body_options_are_one_line_naming_the_option(extra, message, tmp_path, capsys):
    assert optimize_main([*SHORT, "--out", str(tmp_path / "x"), *extra]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and message in err, err
