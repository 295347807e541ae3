"""A recording carries the world its rollout ran in, for the replay: the pushes as the compiled
loop applied them, the slope and the uneven ground's heights, as its SimConfig made them; the API
serves it as stored (the recording and a warm-started run's source recording), and a robust
run's recording is its best gait in the nominal world. The worker's own steps, run in this
process on a real database."""

from __future__ import annotations

import math

import numpy as np
import pytest

from backend.runs import pipeline

from .conftest import SMALL_RUN

runner = pytest.importorskip("worker.runner")
runsetup = pytest.importorskip("worker.runsetup")

pytestmark = pytest.mark.parametrize("database_url", ["sqlite"], indirect=True)

RUN = {**SMALL_RUN, "duration": 0.6, "seed": 4}
PUSHED = {
    "pushes": [
        {"time": 0.2004, "duration": 0.15, "force": [60.0, 0.0, -20.0]},
        {
            "time": 0.1,
            "duration": 0.05,
            "force": [0.0, 0.0, 40.0],
            "body": "pelvis",
            "frame": "world",
        },
        {"time": 50.0, "duration": 0.1, "force": [100.0, 0.0, 0.0]},  # after the rollout's end
    ],
    "slope_deg": 4.0,
    "terrain_roughness": 0.015,
    "terrain_seed": 7,
    "stop_on_fall": False,
}


@pytest.fixture
def local(settings, monkeypatch):  # type: ignore[no-untyped-def]
    monkeypatch.setattr(
        runner, "_state", {"settings": settings.model_copy(update={"warm_up": False})}
    )


def start(client, users, **changes) -> tuple[int, dict]:  # type: ignore[no-untyped-def]
    res = client.post("/api/runs", json={**RUN, **changes}, headers=users.ana)
    assert res.status_code == 201, res.text
    rid = int(res.json()["id"])
    assert runner.start_run(rid) == "started"
    return rid, res.json()["config"]


def initial_values(run_config: dict) -> dict[str, float]:
    return dict(runsetup.run_setup(run_config).space.initial)


def test_a_runs_recording_tells_its_level_world(client, users, local) -> None:  # type: ignore[no-untyped-def]
    rid, config = start(client, users)
    recorded = runner.recording_of(rid, config, 0, initial_values(config))
    assert recorded is not None
    world = recorded["document"]["world"]
    sim = runsetup.run_setup(config).config
    assert world == {
        "heading": sim.heading,
        "slope_deg": 0.0,
        "gravity": [0.0, 0.0, -9.81],
        "pushes": [],
        "terrain": None,
    }


def test_a_recording_carries_the_pushes_slope_and_ground_of_its_config(
    client, users, db, local
) -> None:  # type: ignore[no-untyped-def]
    from worker.optimize.evaluate import json_safe
    from worker.sim import simulate
    from worker.sim.rollout import slope_gravity, terrain_heights

    rid, config = start(client, users)
    sim = runsetup.run_setup(config).config.replace(record=True, **PUSHED)
    result = simulate(initial_values(config), sim)
    document = {**json_safe(result.to_dict()), "run_id": rid, "generation": 0, "stage": 0}
    with db.write() as session:
        pipeline.store_recording(session, rid, 0, float(result.cost), document, 3)

    res = client.get(f"/api/runs/{rid}/recordings/latest", headers=users.ana)
    assert res.status_code == 200, res.text
    world = res.json()["world"]
    assert world["slope_deg"] == 4.0
    assert world["gravity"] == pytest.approx(slope_gravity(4.0, 0.0, [0, 0, -9.81]).tolist())

    # the pushes that acted, on their steps; the one after the rollout's end never did
    t_end = res.json()["metrics"]["duration_s"]
    assert t_end == pytest.approx(0.6)
    first, second = world["pushes"]
    assert first["time"] == 0.2004 and first["body"] == "torso" and first["frame"] == "heading"
    assert first["start"] == pytest.approx(0.2) and first["end"] == pytest.approx(0.35)
    assert first["force_world"] == [60.0, 0.0, -20.0]  # heading 0: forward is +x
    assert second["body"] == "pelvis" and second["frame"] == "world"
    assert (second["start"], second["end"]) == pytest.approx((0.1, 0.15))
    assert second["force_world"] == [0.0, 0.0, 40.0]
    assert all(len(p["point"]) == 3 for p in world["pushes"])

    # the heights are the simulation's own over a window round the walk
    terrain = world["terrain"]
    assert (terrain["roughness"], terrain["seed"], terrain["cell"]) == (0.015, 7, 0.05)
    heights = np.array(terrain["heights"])
    assert heights.shape == (terrain["rows"], terrain["cols"])
    full = terrain_heights(0.015, 7)
    assert full.shape == (terrain["field"]["rows"], terrain["field"]["cols"])
    i0 = round((terrain["y0"] - terrain["field"]["y"][0]) / terrain["cell"])
    j0 = round((terrain["x0"] - terrain["field"]["x"][0]) / terrain["cell"])
    window = full[i0 : i0 + terrain["rows"], j0 : j0 + terrain["cols"]]
    assert np.abs(heights - window).max() < 2e-5  # float32 in MuJoCo, rounded to 10 µm
    assert heights.std() > 0.003  # rough beyond the level start
    pos = np.array(res.json()["trajectories"]["bodies"]["pos"]).reshape(-1, 3)
    x1 = terrain["x0"] + (terrain["cols"] - 1) * terrain["cell"]
    y1 = terrain["y0"] + (terrain["rows"] - 1) * terrain["cell"]
    assert terrain["x0"] <= pos[:, 0].min() and pos[:, 0].max() <= x1
    assert terrain["y0"] <= pos[:, 1].min() and pos[:, 1].max() <= y1

    # a run warm-started from this one keeps the world with its source recording (the worker's
    # step, given the warm start the run would name)
    other, _ = start(client, users)
    assert runner.record_source(other, {"warm_start": {"run_id": rid}}) == "recorded the source"
    source = client.get(f"/api/runs/{other}/source/recording", headers=users.ana)
    assert source.status_code == 200, source.text
    assert "trajectories" not in source.json()
    assert source.json()["world"] == world


def test_a_robust_runs_recording_is_its_best_in_the_nominal_world(client, users, local) -> None:  # type: ignore[no-untyped-def]
    robust = {"k": 2, "mix": {"push_force_n": [80, 120], "slope_deg": 5}}
    rid, config = start(client, users, robust=robust)
    recorded = runner.recording_of(rid, config, 0, initial_values(config))
    assert recorded is not None
    world = recorded["document"]["world"]
    assert world["pushes"] == [] and world["slope_deg"] == 0.0 and world["terrain"] is None
    assert math.isclose(world["gravity"][2], -9.81)
