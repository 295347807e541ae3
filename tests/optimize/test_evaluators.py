"""The three evaluators give the same costs as evaluating in this process."""

import time

import pytest

from worker.optimize import Optimization, OptimizerSettings
from worker.optimize.evaluators import (
    EVALUATE_BATCH_TASK,
    CeleryEvaluator,
    Evaluator,
    InProcessEvaluator,
    ProcessPoolEvaluator,
    task_timeout_s,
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
    import worker.tasks  # noqa: F401  (its shared evaluate_batch task joins every app)

    assert app.tasks[EVALUATE_BATCH_TASK].run.__module__ == "worker.tasks"

    serial = InProcessEvaluator().evaluate(planar_config, population)
    with start_worker(app, pool="solo", perform_ping_check=False):
        evaluator = CeleryEvaluator(app, batch_size=2, timeout_s=120)
        remote = evaluator.evaluate(planar_config, population)
        missing = CeleryEvaluator(app, task_name="gaitlab.no_such_task", timeout_s=1)
        failed = missing.evaluate(planar_config, population[:1])
    assert [e.cost for e in remote] == [e.cost for e in serial]
    assert failed[0].error and "gaitlab.no_such_task" in failed[0].error


HANG_S = 3600.0  # how long a hung candidate sleeps


def crash_on_marker(config_dict, values):
    """Runs in a pool process: dies like a native crash, or hangs, on a marked candidate."""
    import os
    import time

    from worker.optimize.evaluate import Evaluation

    if values.get("crash"):
        os._exit(1)
    if values.get("hang"):
        time.sleep(HANG_S)
    time.sleep(values.get("sleep", 0.0))
    return Evaluation(cost=float(values["x"]))


def test_a_dying_process_costs_only_its_candidate():
    with ProcessPoolEvaluator(workers=2, function=crash_on_marker) as pool:
        # the two slow candidates are in flight on the other process while one dies
        result = pool.evaluate(
            {"duration": 1.0},
            [{"x": 1.0, "sleep": 0.5}, {"x": 2.0, "crash": 1.0}, {"x": 3.0, "sleep": 0.5}],
        )
        after = pool.evaluate({"duration": 1.0}, [{"x": 4.0}, {"x": 5.0}])
        assert pool.lost == 1
    assert result[0].cost == 1.0 and result[2].cost == 3.0
    assert result[0].error is None and result[2].error is None
    assert result[1].error and "died" in result[1].error
    assert result[1].cost >= 1e6
    assert [e.cost for e in after] == [4.0, 5.0]  # the lost process was replaced


def test_a_hung_rollout_times_out_and_the_generation_goes_on():
    with ProcessPoolEvaluator(workers=2, function=crash_on_marker, timeout_s=2.0) as pool:
        begin = time.monotonic()
        result = pool.evaluate(
            {"duration": 1.0}, [{"x": 1.0, "hang": 1.0}, {"x": 2.0}, {"x": 3.0}, {"x": 4.0}]
        )
        elapsed = time.monotonic() - begin
        after = pool.evaluate({"duration": 1.0}, [{"x": 5.0}, {"x": 6.0}])
    # it gave the hung rollout up after its timeout instead of waiting for it (a bound on
    # logic, not on speed: a loaded machine may take a while to start the processes)
    assert elapsed < HANG_S / 10
    assert result[0].error and "timed out" in result[0].error and result[0].cost >= 1e6
    assert [e.cost for e in result[1:]] == [2.0, 3.0, 4.0]
    assert [e.cost for e in after] == [5.0, 6.0]


def test_the_default_timeout_grows_with_the_rollout():
    assert task_timeout_s(20.0) > task_timeout_s(1.0) >= 60.0
    with pytest.raises(ValueError, match="timeout_s"):
        ProcessPoolEvaluator(timeout_s=0.0)
