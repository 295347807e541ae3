"""The three evaluators give the same costs as evaluating in this process."""

import pytest

from worker.optimize import Optimization, OptimizerSettings
from worker.optimize.evaluators import (
    EVALUATE_BATCH_TASK,
    CeleryEvaluator,
    Evaluator,
    InProcessEvaluator,
    ProcessPoolEvaluator,
    evaluate_batch,
)


@pytest.fixture
def population(planar_config):
    settings = OptimizerSettings(popsize=5, sigma0=0.5, seed=4)
    opt = Optimization.create(planar_config, settings)
    return [opt.to_values(z) for z in opt.ask()]


def test_process_pool_matches_in_process(planar_config, population):
    bad = population[0] | {"G_VAS": float("inf")}
    serial = InProcessEvaluator().evaluate(planar_config, population)
    with ProcessPoolEvaluator(workers=2) as pool:
        assert isinstance(pool, Evaluator)
        pooled = pool.evaluate(planar_config, population)
        again = pool.evaluate(planar_config, [bad, *population[:2]])  # the pool stays up
    assert [e.cost for e in pooled] == [e.cost for e in serial]
    assert [e.breakdown for e in pooled] == [e.breakdown for e in serial]
    assert all(e.error is None for e in pooled)
    assert again[0].error and "G_VAS" in again[0].error  # a penalty, not an exception
    assert [e.cost for e in again[1:]] == [e.cost for e in serial[:2]]


def test_celery_evaluator_matches_in_process(planar_config, population):
    from celery import Celery
    from celery.contrib.testing.worker import start_worker

    app = Celery("gaitlab-test", broker="memory://", backend="cache+memory://")
    app.conf.update(task_serializer="json", result_serializer="json", accept_content=["json"])
    app.task(name=EVALUATE_BATCH_TASK)(evaluate_batch)

    serial = InProcessEvaluator().evaluate(planar_config, population)
    with start_worker(app, pool="solo", perform_ping_check=False):
        evaluator = CeleryEvaluator(app, batch_size=2, timeout_s=120)
        remote = evaluator.evaluate(planar_config, population)
        missing = CeleryEvaluator(app, task_name="gaitlab.no_such_task", timeout_s=1)
        failed = missing.evaluate(planar_config, population[:1])
    assert [e.cost for e in remote] == [e.cost for e in serial]
    assert failed[0].error and "gaitlab.no_such_task" in failed[0].error
