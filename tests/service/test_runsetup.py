"""A run's stored configuration read once (worker.runsetup), and its free subset driving the
optimization: the worker's own steps, run in this process on a real database."""

from __future__ import annotations

import pytest
from sqlalchemy import select

from backend.models import Candidate, Run
from backend.runs import pipeline

from .conftest import SMALL_RUN

runner = pytest.importorskip("worker.runner")
runsetup = pytest.importorskip("worker.runsetup")
FREE = ["G_VAS", "G_SOL", "K_trunk"]  # not in the space's order: the space's order wins


def stored_config(client, users, db, **fields):  # type: ignore[no-untyped-def]
    run = client.post("/api/runs", json={**SMALL_RUN, **fields}, headers=users.ana).json()
    with db.read() as session:
        return run["id"], dict(session.get(Run, run["id"]).config)


def test_the_setup_carries_every_field_of_the_run(client, users, db) -> None:  # type: ignore[no-untyped-def]
    from worker.sim import param_space

    _, config = stored_config(
        client, users, db, free=FREE, seed=7, tolfun=1e-4, time_budget_s=60.0, sigma0=0.2
    )
    setup = runsetup.run_setup(config)
    full = param_space(setup.config)
    assert setup.config.planar and setup.config.duration == 0.5
    assert setup.config_dict["target_speed"] == setup.config.target_speed
    assert setup.space.free == [n for n in full.free if n in FREE]
    assert (setup.settings.popsize, setup.settings.seed, setup.settings.sigma0) == (4, 7, 0.2)
    assert setup.settings.tolfun == 1e-4 and setup.settings.max_generations == 3
    assert setup.settings.time_budget_s is None and setup.time_budget_s == 60.0
    assert runsetup.run_setup({**config, "free": None}).space.free == list(full.free)
    with pytest.raises(ValueError, match="G_NOSUCH"):
        runsetup.run_setup({**config, "free": ["G_NOSUCH"]})


@pytest.mark.parametrize("database_url", ["sqlite"], indirect=True)
def test_a_run_with_a_free_subset_moves_only_those_parameters(
    client, users, db, settings, monkeypatch
) -> None:  # type: ignore[no-untyped-def]
    from worker.optimize import CheckpointError, Optimization
    from worker.sim import param_space

    # this test's own process state: no database or queue left from another test's settings
    monkeypatch.setattr(
        runner, "_state", {"settings": settings.model_copy(update={"warm_up": False})}
    )
    rid, config = stored_config(client, users, db, free=FREE, generations=2, duration=0.2)
    assert runner.start_run(rid) == "started"
    for generation in range(2):
        assert runner.evaluate(rid, generation, [0, 1, 2, 3]) == 4
        runner.tell_generation(rid, generation)
    with db.read() as session:
        rows = session.scalars(select(Candidate).where(Candidate.run_id == rid)).all()
        final = session.get(Run, rid)
        blob = pipeline.checkpoint(session, rid, 2)
    assert final.state == "COMPLETED" and len(rows) == 8
    for row in rows:
        assert len(row.z) == len(FREE)
    for name in rows[0].values:
        seen = {row.values[name] for row in rows}
        assert (len(seen) > 1) == (name in FREE), name
    # the checkpoint knows its free subset: another space refuses to take it
    setup = runsetup.run_setup(config)
    assert Optimization.restore(blob, space=setup.space).free == setup.space.free
    with pytest.raises(CheckpointError, match="free parameters"):
        Optimization.restore(blob, space=param_space(setup.config))
