"""GET /api/speeds: the library's gaits at their measured speeds (their files' check rollouts,
recomputed here by replaying two of them), the asked runs' bests, and a person's relations; a
run the user may not read fails the whole request, a bad list is a 422 naming `runs`."""

from __future__ import annotations

import json

import pytest

from backend.catalogue.library import CONTROLLERS_DIR
from backend.runs import pipeline
from catalogue import reference

from .conftest import SMALL_RUN
from .factories import grow_history

pytestmark = pytest.mark.parametrize("database_url", ["sqlite"], indirect=True)
FIGURES = ("speed", "stride_length_m", "stride_frequency_hz", "cost_of_transport")


def create(client, headers, **changes):  # type: ignore[no-untyped-def]
    response = client.post("/api/runs", json={**SMALL_RUN, "seed": 1, **changes}, headers=headers)
    assert response.status_code == 201, response.text
    return response.json()["id"]


def test_the_library_at_the_speeds_its_files_measured(client, users) -> None:  # type: ignore[no-untyped-def]
    response = client.get("/api/speeds", headers=users.ana)
    assert response.status_code == 200, response.text
    body = response.json()
    points = {p["name"]: p for p in body["controllers"]}
    files = sorted(CONTROLLERS_DIR.glob("*.json"))
    assert len(points) == len(files) >= 10 and body["runs"] == []
    for path in files:
        data = json.loads(path.read_text())
        meta, point = data["metadata"], points[data.get("name", path.stem)]
        metrics = meta["metrics"]
        assert point["speed"] == metrics["mean_speed"]
        assert point["stride_length_m"] == metrics["stride_length_m"]
        assert point["stride_frequency_hz"] == metrics["stride_frequency_hz"]
        assert point["cadence_steps_per_min"] == pytest.approx(120 * metrics["stride_frequency_hz"])
        assert point["cost_of_transport"] == metrics["cost_of_transport"]
        assert point["gait"] == meta["gait"] and point["planar"] == meta["planar"]
        assert point["model"] == meta.get("model", 1)  # revision 1's files name none
        assert point["source"] == "check rollout" and point["kind"] == "controller"
    gaits = {(p["gait"], p["planar"], p["model"]) for p in points.values()}
    assert {("walk", False, 2), ("run", True, 1), ("walk", True, 1)} <= gaits


@pytest.mark.parametrize("name", ["planar-walk-1.25", "planar-run-3.0"])
def test_the_library_figures_are_those_of_replaying_the_controller(client, users, name) -> None:  # type: ignore[no-untyped-def]
    """The file's figures are what its own rollout gives: replayed here (20 s planar, about
    half a second), bit for bit."""
    library = pytest.importorskip("worker.optimize.library")
    from worker.sim import simulate

    controller = library.load_controller(name)
    metrics = simulate(controller.values, controller.config()).metrics
    point = next(
        p
        for p in client.get("/api/speeds", headers=users.ana).json()["controllers"]
        if p["name"] == name
    )
    assert point["speed"] == metrics["mean_speed"]
    assert point["stride_length_m"] == metrics["stride_length_m"]
    assert point["stride_frequency_hz"] == metrics["stride_frequency_hz"]
    assert point["cost_of_transport"] == metrics["cost_of_transport"]


def test_a_person_s_relations(client, users) -> None:  # type: ignore[no-untyped-def]
    curves = client.get("/api/speeds", headers=users.ana).json()["human"]
    found = {(c["gait"], c["quantity"]): c for c in curves}
    assert set(found) == {
        (g, q)
        for g in ("walk", "run")
        for q in ("stride_length_m", "stride_frequency_hz", "cost_of_transport")
    }
    stride = found[("walk", "stride_length_m")]
    at = stride["speed"].index(1.25)
    assert stride["mid"][at] == pytest.approx(1.4)  # 0.9 + 0.4 v
    assert stride["low"][at] == pytest.approx(0.92 * 1.4) and "Umberger" in stride["citation"]
    frequency = found[("walk", "stride_frequency_hz")]
    assert frequency["mid"][at] == pytest.approx(1.25 / 1.4)  # ≈ 0.9 Hz
    cadence = found[("run", "stride_frequency_hz")]
    assert cadence["mid"][cadence["speed"].index(3.0)] == pytest.approx((150 + 21) / 120)
    cot = found[("walk", "cost_of_transport")]
    assert (min(cot["low"]), max(cot["high"])) == reference.COST_OF_TRANSPORT["walk"]
    assert (
        "Roberts" in cot["citation"]
        and "Margaria" in found[("run", "cost_of_transport")]["citation"]
    )
    assert all(max(c["speed"]) <= 2.0 for (g, _), c in found.items() if g == "walk")


def test_runs_at_their_best_gaits_speeds(client, users, db) -> None:  # type: ignore[no-untyped-def]
    recorded = create(client, users.ana, name="recorded")
    unrecorded = create(client, users.ana, preset="run-3.0", model=2)
    grow_history(db, recorded, 2)
    grow_history(db, unrecorded, 1)
    best = client.get(f"/api/runs/{recorded}", headers=users.ana).json()["best_generation"]
    metrics = {
        "mean_speed": 1.21,
        "stride_length_m": 1.42,
        "stride_frequency_hz": 0.85,
        "cost_of_transport": 5.8,
    }
    with db.write() as session:
        pipeline.store_recording(session, recorded, best, 3.5, {"metrics": metrics}, kept=3)
    body = client.get(f"/api/speeds?runs={unrecorded},{recorded}", headers=users.ana).json()
    first, second = body["runs"]
    assert (first["run_id"], second["run_id"]) == (unrecorded, recorded)  # in the order asked
    assert second["source"] == "recording" and second["generation"] == best
    assert [second[k] for k in FIGURES] == [1.21, 1.42, 0.85, 5.8]
    assert second["cadence_steps_per_min"] == pytest.approx(102.0)
    assert (second["gait"], second["planar"], second["model"]) == ("walk", True, 1)
    assert second["name"] == "recorded" and first["name"] == f"#{unrecorded}"
    # not recorded: its best generation's evaluation (the factory's metrics have no speed)
    assert first["source"] == "best" and first["speed"] is None
    assert (first["gait"], first["planar"], first["model"]) == ("run", False, 2)
    assert len(body["controllers"]) >= 10  # the library comes with them


def test_a_run_the_user_may_not_read_fails_the_chart(client, users) -> None:  # type: ignore[no-untyped-def]
    mine = create(client, users.ana)
    theirs = create(client, users.ben)
    response = client.get(f"/api/speeds?runs={mine},{theirs}", headers=users.ana)
    assert response.status_code == 404
    assert response.json()["errors"] == [{"field": "runs", "reason": f"run {theirs} not found"}]
    assert client.get(f"/api/speeds?runs={mine},999", headers=users.ana).status_code == 404
    assert client.get(f"/api/speeds?runs={theirs}", headers=users.admin).status_code == 200
    share = client.post(f"/api/runs/{mine}/shares", headers=users.ana).json()["token"]
    assert client.get(f"/api/speeds?runs={mine}", headers=users.bearer(share)).status_code == 403
    assert client.get("/api/speeds").status_code == 401


@pytest.mark.parametrize(
    ("query", "reason"),
    [
        ("runs=1,2,3,4,5,6,7,8,9", "the chart takes 1 to 8 runs, got 9"),
        ("runs=3,x", "expected run ids separated by commas, e.g. 3,5,9; 'x' is not a run id"),
        ("runs=3,3", "run 3 is given more than once"),
        ("runs=0", "run ids are from 1 to 2147483647, got 0"),
    ],
)
def test_a_bad_list_of_runs_is_a_422_naming_runs(client, users, query, reason) -> None:  # type: ignore[no-untyped-def]
    response = client.get(f"/api/speeds?{query}", headers=users.ana)
    assert response.status_code == 422, response.text
    assert response.json()["errors"] == [{"field": "runs", "reason": reason}]


def test_the_client_and_gaitlab_speeds(client, users, db, capsys, monkeypatch) -> None:  # type: ignore[no-untyped-def]
    import backend.cli.remote as remote
    from backend.cli import main
    from backend.client import Client

    rid = create(client, users.ana, name="mine")
    api = Client("http://testserver", users.ana_token, http=client)
    assert api.speeds([rid]) == client.get(f"/api/speeds?runs={rid}", headers=users.ana).json()
    monkeypatch.setattr(remote, "api_client", lambda _args: api)
    capsys.readouterr()
    assert main(["speeds", str(rid), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["runs"][0]["run_id"] == rid
    monkeypatch.setenv("COLUMNS", "250")
    assert main(["speeds", str(rid)]) == 0
    table = capsys.readouterr().out
    # walk-1.25-rev2 at 1.25 m/s: 1.42 m against a person's 0.9 + 0.4 × 1.25 = 1.40 m
    assert "walk-1.25-rev2" in table and "1.42 (1.40)" in table and f"#{rid} mine" in table
    assert main(["speeds", "x"]) == 2
    assert capsys.readouterr().err.count("\n") == 1
