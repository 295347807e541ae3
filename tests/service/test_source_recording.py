"""A warm-started run's source gait, recorded when a worker starts the run, for its page to
compare the run's best with: a library controller re-simulated on its own model and body over
the run's rollout duration, or the source run's latest recording. The worker's own steps, run in
this process on a real database."""

from __future__ import annotations

import pytest

from backend.runs import pipeline

from .conftest import SMALL_RUN

runner = pytest.importorskip("worker.runner")
pytestmark = pytest.mark.parametrize("database_url", ["sqlite"], indirect=True)

RUN = {**SMALL_RUN, "duration": 1.5, "popsize": 4, "generations": 2, "seed": 3}


@pytest.fixture
def local(settings, monkeypatch):  # type: ignore[no-untyped-def]
    monkeypatch.setattr(
        runner, "_state", {"settings": settings.model_copy(update={"warm_up": False})}
    )


def start(client, users, **changes) -> int:  # type: ignore[no-untyped-def]
    res = client.post("/api/runs", json={**RUN, **changes}, headers=users.ana)
    assert res.status_code == 201, res.text
    rid = res.json()["id"]
    assert runner.start_run(rid) == "started"
    return int(rid)


def test_a_run_from_a_library_controller_keeps_the_controllers_own_gait(
    client, users, local
) -> None:  # type: ignore[no-untyped-def]
    from worker.optimize.library import load_controller
    from worker.sim import simulate

    rid = start(
        client,
        users,
        warm_start={"controller": "planar-walk-1.25"},
        body={"strength": {"SOL": 0.8}},
    )
    res = client.get(f"/api/runs/{rid}/source/recording", headers=users.ana)
    assert res.status_code == 200, res.text
    document = res.json()
    assert document["source"] == {"controller": "planar-walk-1.25"}
    assert "trajectories" not in document
    assert len(document["gait_cycle"]["right"]["knee_flexion_deg"]["mean"]) == 101
    # the controller on the body it was made on (not the run's weaker soleus), over 1.5 s
    controller = load_controller("planar-walk-1.25")
    expected = simulate(dict(controller.values), controller.config(duration=1.5, record=True))
    assert document["metrics"]["duration_s"] == pytest.approx(1.5)
    assert document["cost"] == pytest.approx(expected.cost)
    assert document["human"]["score"] == pytest.approx(expected.human["score"])
    # read through a share link too; another user of a private lab gets a 404
    share = client.post(f"/api/runs/{rid}/shares", json={}, headers=users.ana).json()
    viewer = users.bearer(share["token"])
    assert client.get(f"/api/runs/{rid}/source/recording", headers=viewer).status_code == 200
    assert client.get(f"/api/runs/{rid}/source/recording", headers=users.ben).status_code == 404


def test_a_run_from_another_run_keeps_that_runs_latest_recording(client, users, db, local) -> None:  # type: ignore[no-untyped-def]
    source = client.post("/api/runs", json=RUN, headers=users.ana).json()["id"]
    from .factories import grow_history

    grow_history(db, source, 2)
    recorded = {"generation": 1, "cost": 3.0, "gait_cycle": {"strides": 2}, "trajectories": {}}
    with db.write() as session:
        pipeline.store_recording(session, source, 1, 3.0, recorded, kept=3)
    rid = start(client, users, warm_start={"run_id": source})
    document = client.get(f"/api/runs/{rid}/source/recording", headers=users.ana).json()
    assert document == {
        "generation": 1,
        "cost": 3.0,
        "gait_cycle": {"strides": 2},
        "source": {"run_id": source},
    }


def test_a_controller_source_is_replayed_from_the_run_row_not_the_workers_files(
    client, users, db, local, tmp_path, monkeypatch
) -> None:  # type: ignore[no-untyped-def]
    """The API's library may hold a controller that a worker on another host has no file of
    (added since, or edited): the run row carries its values and simulation configuration."""
    import json

    from backend.catalogue.library import LIBRARY
    from backend.models import Run
    from catalogue.controllers import CONTROLLERS_DIR, load_controller
    from worker.optimize import library
    from worker.sim import simulate
    from worker.sim.config import SimConfig

    shipped = json.loads((CONTROLLERS_DIR / "planar-walk-1.25.json").read_text())
    shipped["name"] = "only-on-the-api-host"
    made_on = load_controller("planar-walk-1.25").config_dict()
    shipped["metadata"]["config"] = {**made_on, "target_speed": 1.2}
    (tmp_path / "only-on-the-api-host.json").write_text(json.dumps(shipped))
    monkeypatch.setattr(LIBRARY, "directory", tmp_path)

    def no_files(name):  # type: ignore[no-untyped-def]
        raise AssertionError(f"the worker read the controller file {name!r}")

    monkeypatch.setattr(library, "load_controller", no_files)
    rid = start(client, users, warm_start={"controller": "only-on-the-api-host"})
    with db.read() as session:
        stored = dict(session.get(Run, rid).config)
    assert stored["source_config"] == shipped["metadata"]["config"]
    document = client.get(f"/api/runs/{rid}/source/recording", headers=users.ana).json()
    assert document["source"] == {"controller": "only-on-the-api-host"}
    config = SimConfig.from_dict({**shipped["metadata"]["config"], "duration": 1.5})
    expected = simulate(dict(shipped["values"]), config.replace(record=True))
    assert document["cost"] == pytest.approx(expected.cost)
    # a clone derives the configuration again, from the library as it is then
    clone = client.post(f"/api/runs/{rid}/clone", json={}, headers=users.ana)
    assert clone.status_code == 201, clone.text
    assert clone.json()["config"]["source_config"] == stored["source_config"]


def test_a_run_stored_before_the_source_config_reads_the_library_file(
    client, users, db, local
) -> None:  # type: ignore[no-untyped-def]
    from backend.models import Run

    res = client.post(
        "/api/runs",
        json={**RUN, "warm_start": {"controller": "planar-walk-1.25"}},
        headers=users.ana,
    )
    rid = res.json()["id"]
    with db.write() as session:
        run = session.get(Run, rid)
        old = {k: v for k, v in run.config.items() if k != "source_config"}
        run.config = old
    document = runner.source_recording(rid, old)
    assert document is not None and document["source"] == {"controller": "planar-walk-1.25"}


def test_a_run_from_nothing_has_no_source(client, users, local) -> None:  # type: ignore[no-untyped-def]
    rid = start(client, users)
    assert client.get(f"/api/runs/{rid}/source/recording", headers=users.ana).status_code == 404
