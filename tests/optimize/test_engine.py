"""The CMA-ES driver on a small stand-in space: determinism, checkpoints, bounds, stopping."""

import time

import numpy as np
import pytest

from tests.optimize.standin import BoxSpace, sphere
from worker.optimize import CheckpointError, Optimization, OptimizerSettings, penalty_cost

CONFIG = {"duration": 1.0}


def make(seed=3, popsize=6, generations=10, **kw):
    settings = OptimizerSettings(
        popsize=popsize, sigma0=0.25, seed=seed, max_generations=generations, **kw
    )
    return Optimization.create(CONFIG, settings, space=BoxSpace())


def generation(opt):
    zs = opt.ask()
    costs = [sphere(opt.to_values(z)) for z in zs]
    opt.tell(zs, costs)
    return np.array(zs), costs


def test_resumed_run_matches_uninterrupted_one():
    straight = make()
    straight_trace = [generation(straight) for _ in range(10)]

    first = make()
    trace = [generation(first) for _ in range(4)]
    blob = first.checkpoint()
    del first
    np.random.seed(12345)  # other code using numpy's global generator must not matter
    np.random.rand(17)
    resumed = Optimization.restore(blob, space=BoxSpace())
    trace += [generation(resumed) for _ in range(6)]

    for (za, ca), (zb, cb) in zip(straight_trace, trace, strict=True):
        assert np.array_equal(za, zb)
        assert ca == cb
    assert resumed.best_cost == straight.best_cost
    assert resumed.best_values == straight.best_values
    assert resumed.stop_reason == straight.stop_reason == "max_generations"
    # the checkpoint holds no history: the resumed run records from where it went on
    assert resumed.history == [] or resumed.history[0]["generation"] == 5
    assert [h["best_cost"] for h in resumed.history] == [
        h["best_cost"] for h in straight.history[4:]
    ]


def stopping_state(opt):
    """Everything a stopping rule reads, or that a stopped run reports."""
    return {
        "generation": opt.generation,
        "without_improvement": opt.generations_without_improvement,
        "elapsed_s": opt.elapsed_s,
        "best_cost": opt.best_cost,
        "best_generation": opt.best_generation,
        "stop_reason": opt.stop_reason,
        "sigma": opt.sigma,
        "cma_stop": dict(opt._es.stop()),
        "cma_iterations": opt._es.countiter,
        "cma_evaluations": opt._es.countevals,
    }


def plateau(opt):
    """A sphere for 6 generations, then flat: the stagnation counter runs up to the stop."""
    zs = opt.ask()
    if opt.generation < 6:
        costs = [sphere(opt.to_values(z)) for z in zs]
    else:
        costs = [100.0 + 1e-9 * i for i in range(len(zs))]
    opt.tell(zs, costs)


@pytest.mark.parametrize("interrupt_at", [3, 8, 11])
def test_a_restored_run_has_the_stopping_state_of_an_uninterrupted_one(interrupt_at):
    settings = dict(generations=100, stagnation_generations=7, tolfun=1e-3)
    straight = make(**settings)
    states = []
    while straight.stop_reason is None:
        plateau(straight)
        states.append(stopping_state(straight))
    assert straight.stop_reason == "stagnation"  # after the plateau, not a CMA-ES criterion

    first = make(**settings)
    for _ in range(interrupt_at):
        plateau(first)
    before = stopping_state(first)
    first.ask()  # a checkpoint taken between ask and tell, as the service takes them
    restored = Optimization.restore(first.checkpoint(), space=BoxSpace())
    assert stopping_state(restored) == before  # elapsed time included, to the bit
    assert restored.elapsed_s > 0.0  # the time spent before the interruption still counts
    resumed_states = [before]
    while restored.stop_reason is None:
        plateau(restored)
        resumed_states.append(stopping_state(restored))

    def untimed(states):  # wall time differs between two runs, everything else may not
        return [{k: v for k, v in s.items() if k != "elapsed_s"} for s in states]

    assert untimed(resumed_states) == untimed(states)[interrupt_at - 1 :]
    assert restored.generation == straight.generation
    assert restored.elapsed_s >= before["elapsed_s"]


def test_a_restored_time_budget_counts_the_time_before_the_interruption():
    opt = make(generations=100, time_budget_s=0.5)
    zs = opt.ask()
    time.sleep(0.3)
    opt.tell(zs, [sphere(opt.to_values(z)) for z in zs])
    restored = Optimization.restore(opt.checkpoint(), space=BoxSpace())
    assert restored.elapsed_s == opt.elapsed_s >= 0.3
    zs = restored.ask()
    time.sleep(0.3)
    restored.tell(zs, [sphere(restored.to_values(z)) for z in zs])
    assert restored.stop_reason == "time_budget" and restored.generation == 2


def test_the_checkpoint_does_not_grow_with_the_run():
    opt = make(generations=10_000, stagnation_generations=None, tolfun=0.0, tolx=0.0)
    sizes = {}
    rng = np.random.default_rng(0)
    for g in range(1, 401):
        zs = opt.ask()
        opt.tell(zs, [sphere(opt.to_values(z)) + float(rng.random()) for z in zs])
        if g in (20, 400):
            sizes[g] = len(opt.checkpoint())
    assert opt.stop_reason is None and len(opt.history) == 400
    # 380 more generations of history would add some 40 kB; pycma's own bounded records
    # add a little
    assert sizes[400] - sizes[20] < 4_000, sizes


def test_a_version_1_checkpoint_with_its_history_still_restores():
    import pickle

    opt = make()
    generation(opt)
    state = pickle.loads(opt.checkpoint())
    state.update(version=1, history=list(opt.history))
    old = Optimization.restore(pickle.dumps(state), space=BoxSpace())
    assert old.history == opt.history and old.generation == 1
    generation(old)
    generation(opt)
    assert old.best_cost == opt.best_cost


def test_checkpoint_between_ask_and_tell_keeps_the_population():
    opt = make()
    generation(opt)
    asked = opt.ask()
    restored = Optimization.restore(opt.checkpoint(), space=BoxSpace())
    again = restored.ask()
    assert all(np.array_equal(a, b) for a, b in zip(asked, again, strict=True))
    restored.tell(again, [sphere(restored.to_values(z)) for z in again])
    opt.tell(asked, [sphere(opt.to_values(z)) for z in asked])
    assert np.array_equal(opt.mean_z, restored.mean_z)


def test_ask_is_deterministic_and_idempotent():
    a, b = make(seed=5), make(seed=5)
    first = a.ask()
    assert all(np.array_equal(x, y) for x, y in zip(first, a.ask(), strict=True))
    assert all(np.array_equal(x, y) for x, y in zip(first, b.ask(), strict=True))
    other = make(seed=6).ask()
    assert not np.array_equal(first[0], other[0])


def test_interleaved_runs_do_not_share_random_state():
    alone = make(seed=9)
    alone_trace = [generation(alone) for _ in range(3)]
    a, b = make(seed=9), make(seed=10)
    trace = []
    for _ in range(3):
        trace.append(generation(a))
        generation(b)
    for (za, _), (zb, _) in zip(alone_trace, trace, strict=True):
        assert np.array_equal(za, zb)


def test_candidates_stay_within_bounds():
    space = BoxSpace()
    settings = OptimizerSettings(popsize=10, sigma0=2.0, seed=1, max_generations=5)
    opt = Optimization.create(CONFIG, settings, space=space)
    lower, upper = space.to_normalized(space.lower), space.to_normalized(space.upper)
    for _ in range(5):
        zs = opt.ask()
        for z in zs:
            assert np.all(z >= lower - 1e-12) and np.all(z <= upper + 1e-12)
        opt.tell(zs, [float(np.sum(z**2)) for z in zs])


def test_optimization_lowers_the_cost_and_keeps_fixed_parameters():
    opt = make(generations=30, popsize=8)
    start_cost = sphere(opt.best_values)
    while opt.stop_reason is None:
        generation(opt)
    assert opt.best_cost < 0.1 * start_cost
    assert opt.best_values["fixed"] == 1.0
    assert len(opt.history) == opt.generation == 30
    record = opt.history[-1]
    assert record["best_cost"] <= record["median_cost"] <= record["worst_cost"]
    assert record["sigma"] > 0


def test_warm_start_values_are_the_starting_mean():
    start = {"p0": 2.0, "p1": -1.0, "fixed": 0.5, "not_a_parameter": 7.0}
    settings = OptimizerSettings(popsize=4, seed=1, max_generations=2)
    opt = Optimization.create(CONFIG, settings, start=start, space=BoxSpace())
    values = opt.to_values(opt.mean_z)
    assert values["p0"] == pytest.approx(2.0)
    assert values["p1"] == pytest.approx(-1.0)
    assert values["p2"] == pytest.approx(1.0)
    assert values["fixed"] == 0.5
    assert "not_a_parameter" not in values


def test_tell_refuses_other_candidates_and_replaces_non_finite_costs():
    opt = make()
    zs = opt.ask()
    with pytest.raises(ValueError, match="candidate 0"):
        opt.tell([z + 0.1 for z in zs], [1.0] * len(zs))
    with pytest.raises(ValueError, match="expected 6"):
        opt.tell(zs[:-1], [1.0] * (len(zs) - 1))
    costs = [float("nan")] + [1.0] * (len(zs) - 1)
    opt.tell(zs, costs)
    assert opt.history[-1]["worst_cost"] == penalty_cost(1.0)


def test_stagnation_and_extension():
    opt = make(generations=50, stagnation_generations=3)
    while opt.stop_reason is None:
        zs = opt.ask()
        opt.tell(zs, [1.0] * len(zs))  # flat: never improves after the first generation
    assert opt.stop_reason in ("stagnation", "tolflatfitness", "tolfun")
    capped = make(generations=2)
    generation(capped)
    generation(capped)
    assert capped.stop_reason == "max_generations"
    capped.extend(max_generations=3)
    assert capped.stop_reason is None
    generation(capped)
    assert capped.stop_reason == "max_generations" and capped.generation == 3


def test_restore_refuses_garbage_and_other_spaces():
    with pytest.raises(CheckpointError):
        Optimization.restore(b"not a checkpoint", space=BoxSpace())
    blob = make().checkpoint()
    with pytest.raises(CheckpointError, match="free parameters"):
        Optimization.restore(blob, space=BoxSpace(n=4))


def test_time_budget_stops_the_run():
    opt = make(generations=50, time_budget_s=1e-3)
    zs = opt.ask()
    time.sleep(0.01)  # the generation's evaluations take longer than the whole budget
    opt.tell(zs, [sphere(opt.to_values(z)) for z in zs])
    assert opt.stop_reason == "time_budget"
    assert opt.elapsed_s >= 1e-3
    with pytest.raises(RuntimeError, match="stopped"):
        opt.tell(opt.ask(), [1.0] * 6)
    opt.extend(time_budget_s=3600.0)
    assert opt.stop_reason is None


RESTORE_AND_RUN = """
import sys, json, numpy as np
from worker.optimize import Optimization
from tests.optimize.standin import BoxSpace, sphere
opt = Optimization.restore(open(sys.argv[1], 'rb').read(), space=BoxSpace())
out = []
for _ in range(3):
    zs = opt.ask()
    costs = [sphere(opt.to_values(z)) for z in zs]
    opt.tell(zs, costs)
    out.append([np.asarray(zs).tolist(), costs])
print(json.dumps(out))
"""


@pytest.mark.parametrize("pending", [False, True], ids=["after-tell", "after-ask"])
def test_restore_in_another_process_continues_exactly(tmp_path, pending):
    """As the service does: a checkpoint told in one process, restored in another (with its
    own hash seed), must continue as the uninterrupted run."""
    import json
    import os
    import subprocess
    import sys

    straight = make()
    expected = [generation(straight) for _ in range(5)]
    first = make()
    for _ in range(2):
        generation(first)
    if pending:
        first.ask()
    blob = tmp_path / "checkpoint.bin"
    blob.write_bytes(first.checkpoint())
    env = dict(os.environ, PYTHONHASHSEED="12345")
    done = subprocess.run(
        [sys.executable, "-c", RESTORE_AND_RUN, str(blob)],
        capture_output=True,
        text=True,
        check=True,
        env=env,
        timeout=120,
    )
    got = json.loads(done.stdout)
    for (z_expected, c_expected), (z_got, c_got) in zip(expected[2:], got, strict=True):
        assert np.array_equal(z_expected, np.array(z_got))
        assert c_expected == c_got
