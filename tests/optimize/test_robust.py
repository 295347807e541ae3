"""The robust objective in the optimizer: K perturbed worlds a candidate, common to a generation."""

import json

import numpy as np
import pytest

from worker.optimize.cli import BEST_FILE, HISTORY_FILE, optimize_main
from worker.optimize.evaluate import Evaluation, evaluate_candidate
from worker.optimize.evaluators import InProcessEvaluator, ProcessPoolEvaluator
from worker.optimize.robust import RobustEvaluator, RobustSettings, pool, worlds_of
from worker.sim import SimConfig, param_space

CONFIG = SimConfig(planar=True, duration=0.4)
MIX = {"push_force_n": [50.0, 150.0], "mass_fraction": 0.1, "slope_deg": 3.0}
VALUES = dict(param_space(CONFIG).initial)


def _other(values, factor):
    return {k: (v * factor if k.startswith("G_") else v) for k, v in values.items()}


def test_the_worlds_are_the_generations_own_and_the_first_is_nominal():
    settings = RobustSettings(k=4, mix=MIX, seed=7)
    a = worlds_of(CONFIG, settings, 3)
    assert len(a) == 4
    assert SimConfig.from_dict(a[0]) == CONFIG  # the unperturbed world
    assert all(SimConfig.from_dict(w) != CONFIG for w in a[1:])
    assert worlds_of(CONFIG, settings, 3) == a  # deterministic in (seed, generation)
    assert worlds_of(CONFIG, settings, 4)[1:] != a[1:]  # fresh each generation
    off = worlds_of(CONFIG, RobustSettings(k=4, mix=MIX, seed=7, nominal=False), 3)
    assert all(SimConfig.from_dict(w) != CONFIG for w in off)


def test_a_candidates_cost_pools_its_worlds_and_every_candidate_meets_the_same_ones():
    settings = RobustSettings(k=3, mix=MIX, seed=2)
    evaluator = RobustEvaluator(InProcessEvaluator(), settings)
    evaluator.at_generation(5)
    other = _other(VALUES, 1.3)
    first, twin, second = evaluator.evaluate(CONFIG, [VALUES, VALUES, other])
    # the same candidate twice in a generation: the same worlds, the same cost
    assert first.cost == twin.cost
    worlds = worlds_of(CONFIG, settings, 5)
    alone = [evaluate_candidate(w, VALUES).cost for w in worlds]
    assert first.metrics["robust_costs"] == alone
    assert first.cost == pytest.approx(np.mean(alone))
    assert second.metrics["robust_costs"] == [evaluate_candidate(w, other).cost for w in worlds]
    assert 0.0 <= first.metrics["robust_survived"] <= 1.0 and first.metrics["robust_k"] == 3
    # the next generation meets other worlds
    evaluator.at_generation(6)
    assert evaluator.evaluate(CONFIG, [VALUES])[0].metrics["robust_costs"] != alone


def test_a_quantile_pools_the_worst_worlds():
    worst = RobustEvaluator(
        InProcessEvaluator(), RobustSettings(k=3, mix=MIX, seed=2, quantile=1.0)
    )
    worst.at_generation(5)
    e = worst.evaluate(CONFIG, [VALUES])[0]
    assert e.cost == max(e.metrics["robust_costs"])


def test_pooling_means_the_breakdown_and_counts_falls():
    a = Evaluation(cost=1.0, breakdown={"effort": 2.0}, metrics={"fell": False, "mean_speed": 1.0})
    b = Evaluation(cost=3.0, breakdown={"effort": 4.0}, metrics={"fell": True, "mean_speed": 0.5})
    p = pool([a, b], None)
    assert p.cost == 2.0 and p.breakdown == {"effort": 3.0}
    assert p.metrics["fell"] is True and p.metrics["mean_speed"] == 0.75
    assert p.metrics["robust_survived"] == 0.5
    assert pool([a, b], 0.0).cost == 1.0


def test_the_pool_spreads_the_pairs_and_gives_what_one_process_gives():
    settings = RobustSettings(k=2, mix=MIX, seed=4)
    serial = RobustEvaluator(InProcessEvaluator(), settings)
    with RobustEvaluator(ProcessPoolEvaluator(2), settings) as spread:
        for e in (serial, spread):
            e.at_generation(1)
        got = spread.evaluate(CONFIG, [VALUES, _other(VALUES, 0.8)])
    want = serial.evaluate(CONFIG, [VALUES, _other(VALUES, 0.8)])
    assert [g.cost for g in got] == [w.cost for w in want]


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--slope", "3"], "--slope needs --robust K"),
        (["--robust", "0"], "--robust: expected an integer in [1, 64], got 0"),
        (["--robust", "2", "--slope", "50"], "--slope: 50.0 is outside [0.0, 20.0]"),
        (["--robust", "2", "--slope-start", "-2"], "--slope-start: -2.0 is outside [0.0, 50.0]"),
        (["--robust", "2", "--push", "9:1"], "--push: expected N or LO:HI with LO <= HI"),
        (["--robust", "2", "--push-directions", "up"], "--push-directions: expected some of"),
        (
            ["--robust", "2", "--robust-quantile", "2"],
            "--robust-quantile: 2.0 is outside [0.0, 1.0]",
        ),
        (["--select-worlds", "4"], "--select-worlds needs --robust K"),
        (["--robust", "2", "--select-worlds", "1"], "--select-worlds: expected an integer in"),
        (["--robust", "2", "--select-last", "3"], "--select-last needs --select-worlds M"),
        (
            ["--robust", "2", "--select-worlds", "3", "--select-last", "0"],
            "--select-last: expected an integer >= 1, got 0",
        ),
    ],
)
def test_bad_robust_options_are_one_line_naming_the_option(extra, message, tmp_path, capsys):
    status = optimize_main(["--planar", "--out", str(tmp_path / "r"), *extra])
    err = capsys.readouterr().err
    assert status == 2 and err.count("\n") == 1
    assert message in err, err


def test_a_robust_run_records_its_settings_and_resumes_into_the_same_worlds(tmp_path):
    short = [
        "--preset", "planar-walk-1.25", "--duration", "0.4", "--popsize", "4", "--workers", "1",
        "--quiet", "--seed", "5", "--robust", "3", "--push", "40:120", "--mass-fraction", "0.1",
    ]  # fmt: skip
    straight, split = tmp_path / "straight", tmp_path / "split"
    assert optimize_main([*short, "--generations", "2", "--out", str(straight)]) == 0
    assert optimize_main([*short, "--generations", "1", "--out", str(split)]) == 0
    resume = ["--resume", str(split), "--generations", "2", "--workers", "1", "--quiet"]
    assert optimize_main([*resume, "--robust", "4"]) == 2  # a resumed run keeps its objective
    assert optimize_main(resume) == 0
    a = json.loads((straight / HISTORY_FILE).read_text())
    b = json.loads((split / HISTORY_FILE).read_text())
    assert [h["best_cost"] for h in a] == [h["best_cost"] for h in b]
    meta = json.loads((straight / BEST_FILE).read_text())["metadata"]
    assert meta["robust"] == {
        "k": 3,
        "mix": {"push_force_n": [40.0, 120.0], "mass_fraction": 0.1},
        "quantile": None,
        "nominal": True,
        "seed": 5,
    }
    assert "--robust 3 --push 40:120 --mass-fraction 0.1" in meta["command"]
    assert meta["metrics"]["robust_k"] == 3


def test_a_selecting_run_keeps_the_held_out_best_and_a_resumed_one_chooses_the_same(tmp_path):
    from worker.optimize.cli import CANDIDATES_FILE

    short = [
        "--preset", "planar-walk-1.25", "--duration", "0.4", "--popsize", "4", "--workers", "1",
        "--quiet", "--seed", "6", "--robust", "2", "--push", "40:120", "--mass-fraction", "0.1",
        "--select-worlds", "3", "--select-last", "2",
    ]  # fmt: skip
    straight, split = tmp_path / "straight", tmp_path / "split"
    assert optimize_main([*short, "--generations", "3", "--out", str(straight)]) == 0
    assert optimize_main([*short, "--generations", "2", "--out", str(split)]) == 0
    resume = ["--resume", str(split), "--generations", "3", "--workers", "1", "--quiet"]
    assert optimize_main([*resume, "--select-worlds", "5"]) == 2  # it keeps its own
    assert optimize_main(resume) == 0
    a = json.loads((straight / BEST_FILE).read_text())
    b = json.loads((split / BEST_FILE).read_text())
    chosen = a["metadata"]["selection"]
    # generations 1 and 2's bests, the kept best unless it is one of them, the final mean
    labels = [line["label"] for line in chosen["candidates"]]
    assert labels[:2] == ["gen 1 best", "gen 2 best"] and labels[-1] == "mean after gen 2"
    assert chosen["worlds"] == 3 and chosen["chosen"] in labels
    costs = [line["cost"] for line in chosen["candidates"]]
    assert chosen["cost"] == min(costs) == a["metadata"]["cost"]
    assert a["metadata"]["metrics"]["robust_k"] == 3  # judged on the held-out worlds
    # the split run noted the same bests across its restart and chose the same
    assert b["metadata"]["selection"] == chosen and b["values"] == a["values"]
    assert "--select-worlds 3 --select-last 2" in a["metadata"]["command"]
    assert [d["generation"] for d in json.loads((split / CANDIDATES_FILE).read_text())] == [1, 2]
    # a finished run resumed again does not choose again
    assert optimize_main(["--resume", str(split), "--workers", "1", "--quiet"]) == 0
    after = json.loads((split / BEST_FILE).read_text())
    assert after["values"] == b["values"] and after["metadata"]["selection"] == chosen


def test_the_optimizer_tells_the_evaluator_each_generation_before_it_evaluates():
    from worker.optimize.engine import Optimization
    from worker.optimize.settings import OptimizerSettings

    class Recorder:
        def __init__(self):
            self.seen = []
            self.generation = None

        def at_generation(self, generation):
            self.generation = generation

        def evaluate(self, config, values):
            self.seen.append(self.generation)
            return [Evaluation(cost=float(sum(abs(x) for x in v.values()))) for v in values]

    opt = Optimization.create(CONFIG, OptimizerSettings(popsize=4, max_generations=3, seed=1))
    recorder = Recorder()
    opt.run(recorder)
    assert recorder.seen == [0, 1, 2]


def test_a_stratified_robust_objective_spreads_its_worlds_and_says_so(tmp_path):
    """--stratified: the drawn worlds' slopes fall one in each part of ±3°; the run records it
    (only when on), its command repeats it, and a settings dict without it reads as off."""
    settings = RobustSettings(k=4, mix=MIX, seed=7, stratified=True)
    worlds = [SimConfig.from_dict(w) for w in worlds_of(CONFIG, settings, 3)[1:]]
    assert sorted(int((w.slope_deg + 3.0) / 2.0) for w in worlds) == [0, 1, 2]
    assert worlds_of(CONFIG, RobustSettings(k=4, mix=MIX, seed=7), 3) != worlds_of(
        CONFIG, settings, 3
    )
    assert settings.to_dict()["stratified"] is True
    assert "stratified" not in RobustSettings(k=4, mix=MIX).to_dict()
    assert RobustSettings.from_dict(settings.to_dict()) == settings
    with pytest.raises(ValueError, match="robust.stratified: expected true or false"):
        RobustSettings(k=4, mix=MIX, stratified="yes")  # type: ignore[arg-type]
    short = [
        "--preset", "planar-walk-1.25", "--duration", "0.3", "--popsize", "4", "--workers", "1",
        "--quiet", "--seed", "5", "--robust", "3", "--slope", "2", "--stratified",
        "--generations", "1", "--out", str(tmp_path / "s"),
    ]  # fmt: skip
    assert optimize_main(short) == 0
    meta = json.loads((tmp_path / "s" / BEST_FILE).read_text())["metadata"]
    assert meta["robust"]["stratified"] is True
    assert "--stratified" in meta["command"]


def test_the_held_out_worlds_are_fixed_and_met_by_no_generation():
    from worker.optimize.robust import held_out_worlds

    settings = RobustSettings(k=4, mix=MIX, seed=7)
    held = held_out_worlds(CONFIG, settings, 6)
    assert len(held) == 6 and SimConfig.from_dict(held[0]) == CONFIG
    assert held_out_worlds(CONFIG, settings, 6) == held  # the same for every stage and call
    met = [w for g in range(40) for w in worlds_of(CONFIG, settings, g)[1:]]
    assert not any(w in met for w in held[1:])
    # stratified: the five drawn masses one in each fifth of the ±10 % range
    masses = sorted(SimConfig.from_dict(w).mass / CONFIG.mass for w in held[1:])
    edges = np.linspace(0.9, 1.1, 6)
    assert all(edges[i] <= m < edges[i + 1] + 1e-12 for i, m in enumerate(masses))


def test_selection_keeps_the_lowest_held_out_cost_of_its_candidates():
    from worker.optimize.robust import held_out_worlds, select

    settings = RobustSettings(k=3, mix=MIX, seed=2)
    candidates = [
        ("start", VALUES),
        ("weaker", _other(VALUES, 0.7)),
        ("stronger", _other(VALUES, 1.3)),
    ]
    chosen, lines, judged = select(InProcessEvaluator(), CONFIG, settings, candidates, 4)
    worlds = held_out_worlds(CONFIG, settings, 4)
    for (label, values), line, e in zip(candidates, lines, judged, strict=True):
        alone = [evaluate_candidate(w, values).cost for w in worlds]
        assert line["label"] == label and line["cost"] == e.cost == pytest.approx(np.mean(alone))
    assert lines[chosen]["cost"] == min(line["cost"] for line in lines)
    with pytest.raises(ValueError, match="--select-worlds"):
        select(InProcessEvaluator(), CONFIG, settings, candidates, 1)
