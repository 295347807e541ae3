"""GET /api/compare: runs side by side in the order asked, their best gaits' figures and gait
cycles, and only the configuration fields that differ; a run the user may not read fails the
whole request; a bad list of runs is a 422 naming `runs`."""

from __future__ import annotations

import pytest

from backend.client import Client
from backend.runs import pipeline
from backend.runs.compare import differences

from .conftest import SMALL_RUN
from .factories import grow_history


def create(client, headers, **changes):  # type: ignore[no-untyped-def]
    response = client.post("/api/runs", json={**SMALL_RUN, "seed": 1, **changes}, headers=headers)
    assert response.status_code == 201, response.text
    return response.json()


def cycle_signal(start: float) -> dict[str, list[float]]:
    return {"mean": [start + i for i in range(101)], "sd": [1.0] * 101}


RECORDING = {
    "cost": 1.0,
    "metrics": {
        "mean_speed": 1.21,
        "stride_length_m": 1.42,
        "stride_frequency_hz": 0.88,
        "cost_of_transport": 5.8,
        "peak_grf_bw": 2.1,
        "fall_time": None,
    },
    "human": {
        "score": 55.0,
        "band_coverage": {"hip": 1.0, "knee": 0.49, "ankle": 0.33, "pelvis_tilt": 0.5},
        "cadence_steps_per_min": 106.0,
        "stance_knee_flexion_min_deg": 6.4,
        "stance_knee_flexion_peak_deg": 37.2,
        "peak_grf_filtered_bw": 1.84,
    },
    "gait_cycle": {
        "strides": 7,
        "right": {
            "hip_flexion_lab_deg": cycle_signal(10.0),
            "knee_flexion_deg": cycle_signal(0.0),
            "activation_SOL": cycle_signal(0.0),
        },
        "left": {"grf_vertical_bw": cycle_signal(0.0)},
    },
    "trajectories": {"time": [0.0, 0.01]},
}


def test_runs_side_by_side_with_only_the_differences(client, users, db) -> None:  # type: ignore[no-untyped-def]
    a = create(client, users.ana, name="metabolic")["id"]
    b = create(
        client,
        users.ana,
        name="torque from a changed soleus",
        effort="torque",
        warm_start={"values": {"p_SOL": 0.05}},
    )["id"]
    grow_history(db, a, 5)
    grow_history(db, b, 2)
    best = client.get(f"/api/runs/{a}", headers=users.ana).json()["best_generation"]
    with db.write() as session:
        pipeline.store_recording(session, a, best, 3.5, RECORDING, kept=3)

    response = client.get(f"/api/compare?runs={b},{a}&max_points=3", headers=users.ana)
    assert response.status_code == 200, response.text
    body = response.json()
    assert [r["run"]["id"] for r in body["runs"]] == [b, a]  # in the order asked
    # only what differs: the effort, the start (and the small step size it brings), the one
    # parameter changed; never the name, nor anything the two runs share
    diff = {d["field"]: d["values"] for d in body["differences"]}
    assert diff == {
        "effort": ["torque", "metabolic"],
        "sigma0": [0.05, 0.3],
        "warm_start": ["given values", None],
        "parameters.p_SOL": [0.05, 0.01],
    }, diff

    second, first = body["runs"]
    # the recorded best: its figures, its human-likeness, its compared signals only
    summary = first["summary"]
    assert summary["source"] == "recording" and summary["generation"] == best
    assert summary["cost"] == 3.5 and summary["stride_length_m"] == 1.42
    assert summary["mean_speed"] == 1.21 and summary["fall_time"] is None
    assert summary["human"]["score"] == 55.0
    assert summary["human"]["band_coverage"]["knee"] == 0.49
    assert summary["generations"] == 5 and summary["evaluations"] == 20
    assert summary["wall_time_s"] >= 0.0
    cycle = first["gait_cycle"]
    assert cycle["generation"] == best and cycle["strides"] == 7
    assert set(cycle["right"]) == {"hip_flexion_lab_deg", "knee_flexion_deg"}
    assert cycle["right"]["hip_flexion_lab_deg"]["mean"][:2] == [10.0, 11.0]
    assert set(cycle["left"]) == {"grf_vertical_bw"}
    # the history, downsampled to 3 points keeping the first, the last and the best
    history = first["history"]
    assert history["total"] == 5 and history["downsampled"] is True
    indices = [p["index"] for p in history["items"]]
    assert len(indices) == 3 and indices[0] == 0 and indices[-1] == 4 and best in indices
    assert set(history["items"][0]["breakdown"]) == {"effort", "vel"}
    # a run not recorded yet: its best generation's figures, no human-likeness, no cycle
    assert second["summary"]["source"] == "best" and second["summary"]["human"] is None
    assert second["gait_cycle"] is None and second["history"]["total"] == 2
    assert second["history"]["downsampled"] is False


def test_a_run_that_may_not_be_read_fails_the_whole_comparison(client, users, db) -> None:  # type: ignore[no-untyped-def]
    mine = create(client, users.ana)["id"]
    also_mine = create(client, users.ana)["id"]
    theirs = create(client, users.ben)["id"]
    assert client.get(f"/api/compare?runs={mine},{also_mine}", headers=users.ana).status_code == 200
    for query, missing in (
        (f"{mine},{theirs}", f"run {theirs}"),
        (f"{mine},{theirs},99999", f"runs {theirs}, 99999"),
        (f"99999,{mine}", "run 99999"),
    ):
        response = client.get(f"/api/compare?runs={query}", headers=users.ana)
        assert response.status_code == 404, response.text
        body = response.json()
        assert body["detail"] == f"{missing} not found"
        assert body["errors"] == [{"field": "runs", "reason": f"{missing} not found"}]
        assert "runs" not in body  # nothing of the readable runs
    # an admin reads both; a share link reads one run only; no credential, no comparison
    assert client.get(f"/api/compare?runs={mine},{theirs}", headers=users.admin).status_code == 200
    share = client.post(f"/api/runs/{mine}/shares", headers=users.ana).json()["token"]
    shared = client.get(f"/api/compare?runs={mine},{also_mine}", headers=users.bearer(share))
    assert shared.status_code == 403
    assert client.get(f"/api/compare?runs={mine},{also_mine}").status_code == 401


@pytest.mark.parametrize(
    ("query", "reason"),
    [
        ("runs=", "a comparison takes 2 to 8 runs, got 0"),
        ("runs=3", "a comparison takes 2 to 8 runs, got 1"),
        ("runs=1,2,3,4,5,6,7,8,9", "a comparison takes 2 to 8 runs, got 9"),
        ("runs=3,x", "expected run ids separated by commas, e.g. 3,5,9; 'x' is not a run id"),
        ("runs=3,,5", "expected run ids separated by commas, e.g. 3,5,9; '' is not a run id"),
        ("runs=3,-5", "expected run ids separated by commas, e.g. 3,5,9; '-5' is not a run id"),
        ("runs=3,5.0", "expected run ids separated by commas, e.g. 3,5,9; '5.0' is not a run id"),
        ("runs=3,5,3", "run 3 is given more than once"),
        ("runs=0,5", "run ids are from 1 to 2147483647, got 0"),
        ("runs=3,9999999999", "run ids are from 1 to 2147483647, got 9999999999"),
        ("", "Field required"),
    ],
)
def test_a_bad_list_of_runs_is_a_422_naming_runs(client, users, query, reason) -> None:  # type: ignore[no-untyped-def]
    response = client.get(f"/api/compare?{query}", headers=users.ana)
    assert response.status_code == 422, response.text
    assert response.json()["errors"] == [{"field": "runs", "reason": reason}]


def test_the_client_compares_and_the_schema_documents_it(client, users, db) -> None:  # type: ignore[no-untyped-def]
    a = create(client, users.ana)["id"]
    b = create(client, users.ana, objective="paced")["id"]
    api = Client("http://testserver", users.ana_token, http=client)
    body = api.compare([a, b])
    assert [r["run"]["id"] for r in body["runs"]] == [a, b]
    assert body["differences"] == [{"field": "objective", "values": ["paper", "paced"]}]
    operation = client.get("/api/openapi.json").json()["paths"]["/api/compare"]["get"]
    ok = operation["responses"]["200"]["content"]["application/json"]["schema"]
    assert ok == {"$ref": "#/components/schemas/CompareOut"}
    assert {"401", "403", "404", "422"} <= set(operation["responses"])
    runs = next(p for p in operation["parameters"] if p["name"] == "runs")
    assert runs["required"] is True and runs["schema"]["pattern"].startswith("^[0-9]")


def test_the_difference_flattens_stages_bodies_and_starts() -> None:
    base = {
        "name": "a",
        "preset": "walk-1.25",
        "gait": "walk",
        "planar": False,
        "body": {"strength": {"SOL": 0.8}, "mass": 72.0},
        "stages": [
            {"objective": "bootstrap", "duration": 3.0},
            {"objective": "paper", "duration": 10.0},
        ],
        "warm_start": {"controller": "walk-1.25", "run_id": None, "values": None},
        "start_values": {"p_SOL": 0.02},
        # stored for the worker (the controller's own simulation); the warm start says it
        "source_config": {"gait": "walk", "target_speed": 1.25, "duration": 20.0},
    }
    other = {
        **base,
        "name": "b",
        "body": {"strength": {"SOL": 0.6}, "mass": 72.0},
        "stages": [
            {"objective": "bootstrap", "duration": 3.0},
            {"objective": "paper", "duration": 20.0},
        ],
        "warm_start": {"run_id": 4},
        "start_values": {"p_SOL": 0.02, "p_TA": 0.03},
        "source_config": None,
        "model": 1,  # the default of a run stored without it
    }
    planar = {**base, "planar": True, "start_values": None}
    found = {d.field: d.values for d in differences([base, other])}
    assert found == {
        "body.strength.SOL": [0.8, 0.6],
        "stages.1.duration": [10.0, 20.0],
        "warm_start": ["controller walk-1.25", "run 4's best"],
        "parameters.p_TA": [0.01, 0.03],
    }
    assert differences([base, dict(base)]) == []
    # the planar model lacks the 3D parameters; it starts from the initial p_SOL
    found = {d.field: d.values for d in differences([base, planar])}
    assert found["planar"] == [False, True] and found["parameters.p_SOL"] == [0.02, 0.01]
    three_d_only = [f for f in found if f.startswith("parameters.") and f != "parameters.p_SOL"]
    assert three_d_only and all(found[f][1] is None for f in three_d_only)
