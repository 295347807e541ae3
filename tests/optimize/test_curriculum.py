"""The staged optimization that makes the gait library: its output carries its whole recipe."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from worker.optimize import curriculum
from worker.sim import load_params

STAGE = ["--preset", "planar-walk-1.25", "--popsize", "4", "--workers", "1"]


def run(tmp: Path, name: str, *extra: str) -> dict:
    out = tmp / f"{name}.json"
    code = curriculum.main([*STAGE, "--stages", "bootstrap:0.3:2:0.3", *extra, "--out", str(out)])
    assert code == 0
    return json.loads(out.read_text())


def test_a_stage_started_from_another_carries_its_chain(tmp_path: Path) -> None:
    first = run(tmp_path, "first")
    second = run(tmp_path, "second", "--from", str(tmp_path / "first.json"))
    m1, m2 = first["metadata"], second["metadata"]
    assert m1["chain"] == [m1["command"]]
    assert len(m2["chain"]) == 2 and m2["chain"][0] == m1["command"]
    assert m2["command"] == " && ".join(m2["chain"])
    assert m2["generations"] == 4
    assert m1["total_wall_time_s"] == pytest.approx(m1["wall_time_s"], abs=0.1)
    assert m2["total_wall_time_s"] == pytest.approx(m1["wall_time_s"] + m2["wall_time_s"], abs=0.2)
    # the written values load as a parameter set
    assert load_params(tmp_path / "second.json")


def test_a_bad_stage_list_is_one_line_and_exit_2(tmp_path: Path, capsys) -> None:
    code = curriculum.main([*STAGE, "--stages", "paper:10:5", "--out", str(tmp_path / "x.json")])
    assert code == 2
    err = capsys.readouterr().err
    assert "--stages" in err and err.count("\n") == 1


def test_the_written_controller_is_the_last_stages_best_and_reproducible(tmp_path: Path) -> None:
    from worker.sim import PRESETS, simulate

    stages = "bootstrap:0.3:2:0.3,paper:0.4:2:0.2"
    args = [*STAGE, "--stages", stages, "--seed", "5"]
    assert curriculum.main([*args, "--out", str(tmp_path / "a.json")]) == 0
    assert curriculum.main([*args, "--out", str(tmp_path / "b.json")]) == 0
    a = json.loads((tmp_path / "a.json").read_text())
    b = json.loads((tmp_path / "b.json").read_text())
    assert a["values"] == b["values"]  # the same command, the same controller
    meta = a["metadata"]
    assert (meta["objective"], meta["duration"], meta["generations"]) == ("paper", 0.4, 4)
    config = PRESETS["planar-walk-1.25"].config.replace(duration=0.4, objective="paper")
    result = simulate(a["values"], config)
    assert result.cost == meta["cost"]  # its cost is the rollout's, under the last stage
    assert meta["metrics"]["distance_m"] == result.metrics["distance_m"]
    assert math.isfinite(meta["cost"])


def test_a_process_pool_gives_the_same_controller(tmp_path: Path) -> None:
    args = ["--preset", "planar-walk-1.25", "--popsize", "4", "--stages", "bootstrap:0.3:2:0.3"]
    assert curriculum.main([*args, "--workers", "1", "--out", str(tmp_path / "one.json")]) == 0
    assert curriculum.main([*args, "--workers", "2", "--out", str(tmp_path / "two.json")]) == 0
    one = json.loads((tmp_path / "one.json").read_text())
    two = json.loads((tmp_path / "two.json").read_text())
    assert one["values"] == two["values"]
    assert one["metadata"]["cost"] == two["metadata"]["cost"]


def test_a_seed_out_of_range_is_refused_before_any_stage(tmp_path: Path, capsys) -> None:
    out = tmp_path / "x.json"
    code = curriculum.main([*STAGE, "--stages", "paper:1:2:0.2", "--seed", "-1", "--out", str(out)])
    assert code == 2 and not out.exists()
    assert "seed" in capsys.readouterr().err


def test_a_robust_chain_records_its_objective(tmp_path: Path, capsys) -> None:
    robust = ["--robust", "2", "--push", "60", "--seed", "3"]
    a = run(tmp_path, "robust", *robust)["metadata"]
    assert a["robust"]["k"] == 2 and a["robust"]["mix"] == {"push_force_n": [60.0, 60.0]}
    assert "--robust 2 --push 60" in a["command"]
    assert a["metrics"]["robust_k"] == 2
    plain = run(tmp_path, "plain", "--seed", "3")["metadata"]
    assert plain["robust"] is None and plain["cost"] != a["cost"]
    out = tmp_path / "bad.json"
    code = curriculum.main(
        [*STAGE, "--stages", "bootstrap:0.3:2:0.3", "--slope", "2", "--out", str(out)]
    )
    assert code == 2 and "--slope needs --robust K" in capsys.readouterr().err


def test_a_held_parameter_keeps_its_starting_value_through_every_stage(tmp_path: Path) -> None:
    stages = "bootstrap:0.3:2:0.5,paper:0.3:2:0.5"
    out = tmp_path / "held.json"
    code = curriculum.main(
        [*STAGE, "--stages", stages, "--set", "knee_target_sp=0.2", "--hold", "knee_target_sp"]
        + ["--out", str(out)]
    )
    assert code == 0
    made = json.loads(out.read_text())
    free = run(tmp_path, "free", "--set", "knee_target_sp=0.2")
    assert made["values"]["knee_target_sp"] == 0.2
    assert free["values"]["knee_target_sp"] != 0.2  # free, CMA-ES moves it
    moved = [n for n in made["values"] if made["values"][n] != free["values"][n]]
    assert len(moved) > 10  # and the rest of the search goes on
    assert made["metadata"]["held"] == ["knee_target_sp"]
    assert free["metadata"]["held"] is None


def test_holding_an_unknown_parameter_is_one_line_and_exit_2(tmp_path: Path, capsys) -> None:
    out = tmp_path / "x.json"
    code = curriculum.main(
        [*STAGE, "--stages", "paper:1:2:0.2", "--hold", "knee_tagret_sp", "--out", str(out)]
    )
    assert code == 2 and not out.exists()
    err = capsys.readouterr().err
    assert "--hold" in err and "knee_tagret_sp" in err and err.count("\n") == 1


def test_a_robust_stage_keeps_the_candidate_best_on_its_held_out_worlds(tmp_path: Path) -> None:
    from worker.optimize.evaluate import evaluate_candidate
    from worker.optimize.robust import RobustSettings, held_out_worlds
    from worker.sim import PRESETS

    doc = run(
        tmp_path,
        "selected",
        "--robust",
        "2",
        "--push",
        "60",
        "--seed",
        "3",
        "--select-worlds",
        "3",
        "--select-last",
        "2",
    )
    meta = doc["metadata"]
    (record,) = meta["selection"]
    labels = [c["label"] for c in record["candidates"]]
    # the last two generations' bests and the final mean (the kept best is one of the two)
    assert labels == ["gen 0 best", "gen 1 best", "mean after gen 1"]
    costs = [c["cost"] for c in record["candidates"]]
    chosen = labels.index(record["chosen"])
    assert costs[chosen] == min(costs) and meta["cost"] == costs[chosen]
    # the written controller is the chosen one: its held-out cost is the recorded one
    settings = RobustSettings.from_dict(meta["robust"])
    stage = PRESETS["planar-walk-1.25"].config.replace(duration=0.3, objective="bootstrap")
    worlds = held_out_worlds(stage, settings, 3)
    again = [evaluate_candidate(w, doc["values"]).cost for w in worlds]
    assert math.isclose(sum(again) / 3, costs[chosen], rel_tol=1e-12)
    assert "--select-worlds 3" in meta["command"]


def test_selection_needs_a_robust_objective(tmp_path: Path, capsys) -> None:
    out = tmp_path / "x.json"
    code = curriculum.main(
        [*STAGE, "--stages", "bootstrap:0.3:2:0.3", "--select-worlds", "4", "--out", str(out)]
    )
    assert code == 2 and "--select-worlds needs --robust K" in capsys.readouterr().err
    code = curriculum.main(
        [
            *STAGE,
            "--stages",
            "bootstrap:0.3:2:0.3",
            "--robust",
            "2",
            "--select-worlds",
            "1",
            "--out",
            str(out),
        ]
    )
    assert (
        code == 2 and "--select-worlds: expected an integer in [2, 256]" in capsys.readouterr().err
    )
    assert not out.exists()
