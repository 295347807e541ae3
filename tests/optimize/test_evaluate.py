"""evaluate_candidate never raises: failures become a finite penalty with the reason."""

import math

import pytest

import worker.sim
from worker.optimize import Evaluation, Optimization, OptimizerSettings, evaluate_candidate
from worker.optimize.evaluate import penalty_cost
from worker.optimize.evaluators import InProcessEvaluator
from worker.optimize.simconfig import config_to_dict


def initial(config):
    return dict(worker.sim.param_space(config).initial)


def test_a_rollout_gives_its_cost_breakdown_and_metrics(planar_config):
    evaluation = evaluate_candidate(planar_config, initial(planar_config))
    assert evaluation.error is None
    assert math.isfinite(evaluation.cost)
    assert evaluation.breakdown and evaluation.metrics
    again = evaluate_candidate(config_to_dict(planar_config), initial(planar_config))
    assert again.cost == evaluation.cost  # a config dict is as good as the SimConfig
    assert Evaluation.from_dict(evaluation.to_dict()).cost == evaluation.cost


@pytest.mark.parametrize("bad", [float("nan"), 1e9, "fast"])
def test_a_candidate_the_sim_refuses_gets_the_penalty(planar_config, bad):
    values = initial(planar_config) | {"G_SOL": bad}
    evaluation = evaluate_candidate(planar_config, values)
    assert evaluation.cost == penalty_cost(planar_config.duration)
    assert math.isfinite(evaluation.cost)
    assert "G_SOL" in evaluation.error


def test_an_exception_or_a_nan_cost_gets_the_penalty(planar_config, monkeypatch):
    def explode(values, config):
        raise RuntimeError("mj_step diverged")

    monkeypatch.setattr(worker.sim, "simulate", explode)
    evaluation = evaluate_candidate(planar_config, initial(planar_config))
    assert evaluation.cost == penalty_cost(planar_config.duration)
    assert evaluation.error == "RuntimeError: mj_step diverged"

    class NanResult:
        cost = float("nan")
        breakdown: dict = {}
        metrics: dict = {}

    monkeypatch.setattr(worker.sim, "simulate", lambda values, config: NanResult())
    evaluation = evaluate_candidate(planar_config, initial(planar_config))
    assert evaluation.cost == penalty_cost(planar_config.duration)
    assert "non-finite" in evaluation.error


def test_penalty_is_worse_than_falling_at_once():
    # K_fall = 100 every 10 ms: 1e4 per simulated second.
    for duration in (1.0, 20.0, 100.0):
        assert penalty_cost(duration) > 1e4 * duration


def test_the_run_goes_on_past_a_failing_candidate(planar_config):
    class OneFails(InProcessEvaluator):
        def evaluate(self, config, values):
            values = list(values)
            values[0] = values[0] | {"p_SOL": float("nan")}
            return super().evaluate(config, values)

    settings = OptimizerSettings(popsize=4, seed=2, max_generations=2)
    opt = Optimization.create(planar_config, settings)
    assert opt.run(OneFails()) == "max_generations"
    assert [h["failed"] for h in opt.history] == [1, 1]
    assert opt.best_cost < penalty_cost(planar_config.duration)
