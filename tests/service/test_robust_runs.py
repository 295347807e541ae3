"""The robust objective as a run option: each candidate judged on the generation's K perturbed
worlds by the worker, driven by the worker's own steps in this process on a real database."""

from __future__ import annotations

import pytest
from sqlalchemy import select

from backend.models import Candidate, Run
from backend.runs import pipeline

runner = pytest.importorskip("worker.runner")
runsetup = pytest.importorskip("worker.runsetup")

pytestmark = pytest.mark.parametrize("database_url", ["sqlite"], indirect=True)

ROBUST = {"k": 3, "mix": {"push_force_n": [40, 120], "mass_fraction": 0.1}}
RUN = {
    "preset": "planar-walk-1.25",
    "seed": 9,
    "duration": 0.4,
    "popsize": 4,
    "generations": 2,
    "robust": ROBUST,
}


@pytest.fixture
def local(settings, monkeypatch):  # type: ignore[no-untyped-def]
    monkeypatch.setattr(
        runner, "_state", {"settings": settings.model_copy(update={"warm_up": False})}
    )


def test_each_candidate_is_judged_on_the_generations_worlds(client, users, db, local) -> None:  # type: ignore[no-untyped-def]
    from worker.optimize import evaluate_candidate
    from worker.optimize.robust import RobustSettings, worlds_of

    response = client.post("/api/runs", json=RUN, headers=users.ana)
    assert response.status_code == 201, response.text
    run = response.json()
    assert run["config"]["robust"] == {
        **ROBUST,
        "mix": {"push_force_n": [40.0, 120.0], "mass_fraction": 0.1},
        "quantile": None,
        "nominal": True,
    }
    rid = run["id"]
    assert runner.start_run(rid) == "started"
    with db.read() as session:
        missing = pipeline.missing(session, rid, 0)
        config = dict(session.get(Run, rid).config)
    runner.evaluate(rid, 0, missing)
    with db.read() as session:
        candidates = session.scalars(
            select(Candidate).where(Candidate.run_id == rid, Candidate.generation == 0)
        ).all()
        rows = [(dict(c.values), c.cost, dict(c.metrics or {})) for c in candidates]
    worlds = worlds_of(
        runsetup.run_setup(config).stage(0).config_dict,
        RobustSettings.from_dict({**config["robust"], "seed": 9}),
        0,
    )
    assert len(worlds) == 3
    for values, cost, metrics in rows:
        costs = [evaluate_candidate(w, values).cost for w in worlds]
        assert metrics["robust_k"] == 3 and metrics["robust_costs"] == costs
        assert cost == pytest.approx(sum(costs) / 3)
    # the run goes on as any run: told, next generation, completed
    assert runner.tell_generation(rid, 0)
    with db.read() as session:
        assert session.get(Run, rid).generation == 1


@pytest.mark.parametrize(
    ("robust", "reason"),
    [
        ({"k": 0}, "robust.k: expected an integer in [1, 64]"),
        ({"k": 2, "mix": {"slope_deg": 40}}, "robust.mix.slope_deg: 40 is outside [0.0, 20.0]"),
        ({"k": 2, "mix": {"gust": 1}}, "robust.mix.gust: unknown perturbation"),
        (
            {"k": 2, "mix": {"push_directions": ["up"]}},
            "robust.mix.push_directions: expected some of",
        ),
        ({"k": 2, "quantile": 3}, "robust.quantile: 3.0 is outside [0.0, 1.0]"),
    ],
)
def test_bad_robust_options_are_a_422_naming_the_field(client, users, robust, reason) -> None:  # type: ignore[no-untyped-def]
    response = client.post("/api/runs", json={**RUN, "robust": robust}, headers=users.ana)
    assert response.status_code == 422, response.text
    (error,) = response.json()["errors"]
    assert error["field"] == "robust" and reason in error["reason"], error


def test_a_stratified_robust_objective_is_stored_only_when_on(client, users) -> None:  # type: ignore[no-untyped-def]
    on = client.post(
        "/api/runs", json={**RUN, "robust": {**ROBUST, "stratified": True}}, headers=users.ana
    )
    assert on.status_code == 201, on.text
    assert on.json()["config"]["robust"]["stratified"] is True
    off = client.post(
        "/api/runs", json={**RUN, "robust": {**ROBUST, "stratified": False}}, headers=users.ana
    )
    assert off.status_code == 201, off.text
    assert "stratified" not in off.json()["config"]["robust"]
    bad = client.post(
        "/api/runs", json={**RUN, "robust": {**ROBUST, "stratified": "maybe"}}, headers=users.ana
    )
    assert bad.status_code == 422, bad.text
    (error,) = bad.json()["errors"]
    assert error["field"] == "robust.stratified", error
