"""CMA-ES on the real simulation: resuming is exact, and a short run lowers the cost."""

import numpy as np

from worker.optimize import Optimization, OptimizerSettings
from worker.optimize.evaluate import evaluate_candidate
from worker.optimize.evaluators import InProcessEvaluator


def trace(opt, generations):
    evaluator = InProcessEvaluator()
    out = []
    for _ in range(generations):
        zs = opt.ask()
        evaluations = evaluator.evaluate(opt.config, [opt.to_values(z) for z in zs])
        opt.tell(zs, [e.cost for e in evaluations], evaluations)
        out.append((np.array(zs), [e.cost for e in evaluations]))
    return out


def test_resumed_optimization_matches_an_uninterrupted_one(planar_config):
    settings = OptimizerSettings(popsize=4, sigma0=0.5, seed=11, max_generations=3)
    straight = Optimization.create(planar_config, settings)
    expected = trace(straight, 3)

    interrupted = Optimization.create(planar_config, settings)
    got = trace(interrupted, 1)
    resumed = Optimization.restore(interrupted.checkpoint())
    got += trace(resumed, 2)

    for (z_a, c_a), (z_b, c_b) in zip(expected, got, strict=True):
        assert np.array_equal(z_a, z_b)
        assert c_a == c_b
    assert resumed.best_values == straight.best_values
    assert resumed.best_cost == straight.best_cost
    assert resumed.stop_reason == "max_generations"


def test_short_optimization_lowers_the_cost(planar_config):
    start_cost = evaluate_candidate(
        planar_config, Optimization.create(planar_config, OptimizerSettings()).best_values
    ).cost
    settings = OptimizerSettings(popsize=6, sigma0=0.5, seed=1, max_generations=4)
    opt = Optimization.create(planar_config, settings)
    opt.run(InProcessEvaluator())
    assert opt.best_cost < start_cost
    assert evaluate_candidate(planar_config, opt.best_values).cost == opt.best_cost
    assert opt.history[-1]["best_so_far"] == opt.best_cost
    assert opt.best_evaluation["metrics"]["duration_s"] > 0
