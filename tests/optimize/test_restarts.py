"""Restarts of a curriculum stage (IPOP, BIPOP): their schedules and what a stage hands on."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from worker.optimize import curriculum
from worker.optimize.restarts import Restarts, schedule

STAGE = ["--preset", "planar-walk-1.25", "--popsize", "4", "--workers", "1"]


def test_ipop_doubles_the_population_at_each_restart_with_the_stages_sigma() -> None:
    runs = schedule(Restarts("ipop", 3), popsize=16, sigma=0.2, generations=60, seed=7)
    assert [r.popsize for r in runs] == [16, 32, 64, 128]
    assert {r.sigma for r in runs} == {0.2} and {r.generations for r in runs} == {60}
    assert [r.seed for r in runs] == [7, 1007, 2007, 3007]
    assert [r.regime for r in runs] == ["default", "large", "large", "large"]


def test_no_restarts_is_the_stage_alone() -> None:
    (run,) = schedule(None, popsize=16, sigma=0.2, generations=60, seed=7)
    assert (run.popsize, run.sigma, run.generations, run.seed) == (16, 0.2, 60, 7)


def test_bipop_alternates_regimes_by_the_evaluations_each_has_used() -> None:
    runs = schedule(Restarts("bipop", 8), popsize=16, sigma=0.3, generations=50, seed=3)
    used = {"large": runs[0].evaluations, "small": 0}
    latest_large = runs[0]
    for run in runs[1:]:
        expected = "large" if used["small"] >= used["large"] else "small"
        assert run.regime == expected
        used[run.regime] += run.evaluations
        if run.regime == "large":
            assert run.popsize == 2 * latest_large.popsize and run.sigma == 0.3
            latest_large = run
        else:  # a local search: smaller steps, within half the latest large run's evaluations
            assert 0.3 / 100 <= run.sigma <= 0.3
            assert 16 <= run.popsize <= max(16, latest_large.popsize // 2)
            assert run.evaluations <= max(latest_large.evaluations // 2, run.popsize)
    assert {r.regime for r in runs[1:]} == {"large", "small"}


def test_a_schedule_is_a_function_of_its_seed() -> None:
    a = schedule(Restarts("bipop", 6), popsize=16, sigma=0.3, generations=50, seed=11)
    b = schedule(Restarts("bipop", 6), popsize=16, sigma=0.3, generations=50, seed=11)
    c = schedule(Restarts("bipop", 6), popsize=16, sigma=0.3, generations=50, seed=12)
    assert a == b and a != c


@pytest.mark.parametrize("text", ["ipop", "ipop0", "ipop11", "restart2", "bipop-1", "2ipop"])
def test_a_bad_restart_spec_is_refused_with_the_rule(text: str) -> None:
    with pytest.raises(ValueError, match="restarts"):
        Restarts.parse(text)


def test_a_bad_restart_field_is_one_line_naming_the_stage(tmp_path: Path, capsys) -> None:
    out = tmp_path / "x.json"
    code = curriculum.main([*STAGE, "--stages", "paper:1:2:0.2:ipopx", "--out", str(out)])
    assert code == 2 and not out.exists()
    err = capsys.readouterr().err
    assert "--stages" in err and "paper:1:2:0.2:ipopx" in err and err.count("\n") == 1


def test_a_restarting_stage_hands_on_the_best_of_its_runs(tmp_path: Path) -> None:
    out = tmp_path / "r.json"
    stages = "bootstrap:0.3:2:0.3:ipop1,paper:0.3:1:0.1"
    assert curriculum.main([*STAGE, "--stages", stages, "--seed", "4", "--out", str(out)]) == 0
    meta = json.loads(out.read_text())["metadata"]
    runs = meta["restarts"]
    assert [(r["stage"], r["run"], r["popsize"]) for r in runs] == [(0, 0, 4), (0, 1, 8)]
    assert meta["generations"] == 2 + 2 + 1  # both runs of stage 0, then stage 1
    # stage 1 starts from the better run's best: the same as a chain started from that run
    best_run = min(runs, key=lambda r: r["best_cost"])
    alone = tmp_path / "alone.json"
    args = ["--popsize", str(best_run["popsize"]), "--seed", str(best_run["seed"])]
    first = [*STAGE[:2], *STAGE[4:], *args, "--stages", "bootstrap:0.3:2:0.3"]
    assert curriculum.main([*first, "--out", str(alone)]) == 0
    assert json.loads(alone.read_text())["metadata"]["cost"] == best_run["best_cost"]
    then = tmp_path / "then.json"
    rest = [*STAGE, "--from", str(alone), "--stages", "paper:0.3:1:0.1", "--seed", "5"]
    assert curriculum.main([*rest, "--out", str(then)]) == 0
    assert json.loads(then.read_text())["values"] == json.loads(out.read_text())["values"]


def test_a_stage_without_restarts_records_none(tmp_path: Path) -> None:
    out = tmp_path / "n.json"
    assert curriculum.main([*STAGE, "--stages", "bootstrap:0.3:1:0.3", "--out", str(out)]) == 0
    assert json.loads(out.read_text())["metadata"]["restarts"] is None
