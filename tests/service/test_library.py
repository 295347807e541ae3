"""The gait library through the API: GET /api/controllers, runs started from a controller,
and the objective of a run, from the request to the worker's SimConfig."""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest

from backend.catalogue.library import CONTROLLERS_DIR, Library
from backend.client import Client
from backend.models import Run
from catalogue import OBJECTIVES
from catalogue.bodies import MODELS

from .conftest import SMALL_RUN

SHIPPED = sorted(CONTROLLERS_DIR.glob("*.json"))


def shipped(name: str) -> dict:  # type: ignore[type-arg]
    return json.loads((CONTROLLERS_DIR / f"{name}.json").read_text())


def create(client, headers, **changes):  # type: ignore[no-untyped-def]
    return client.post("/api/runs", json={**SMALL_RUN, **changes}, headers=headers)


def test_the_list_is_the_library_without_its_stages(client, users) -> None:  # type: ignore[no-untyped-def]
    res = client.get("/api/controllers", headers=users.ana)
    assert res.status_code == 200, res.text
    items = res.json()["items"]
    assert [c["name"] for c in items] == sorted(json.loads(p.read_text())["name"] for p in SHIPPED)
    assert not any("stages" in c["name"] or c["name"].endswith("-20s") for c in items)
    by_name = {c["name"]: c for c in items}
    walk = by_name["walk-1.25"]
    meta = shipped("walk-1.25")["metadata"]
    assert "values" not in walk
    assert (walk["preset"], walk["gait"], walk["planar"], walk["effort"]) == (
        "walk-1.25",
        "walk",
        False,
        "metabolic",
    )
    assert walk["target_speed"] == meta["target_speed"]
    assert walk["objective"] == meta["objective"]
    assert walk["duration"] == meta["duration"]
    assert walk["generations"] == meta["generations"]
    assert walk["total_wall_time_s"] == meta["total_wall_time_s"]
    for key in ("mean_speed", "stride_length_m", "stride_frequency_hz", "cost_of_transport"):
        assert walk["metrics"][key] == meta["metrics"][key], key
    assert by_name["planar-walk-1.25"]["planar"] is True
    assert by_name["planar-walk-1.25-min-torque"]["effort"] == "torque"


def test_the_detail_adds_the_values(client, users) -> None:  # type: ignore[no-untyped-def]
    api = Client("", users.ben_token, http=client)
    assert [c["name"] for c in api.controllers()][:1] == ["planar-run-3.0"]
    body = api.controller("planar-walk-1.25")
    assert body["values"] == shipped("planar-walk-1.25")["values"]
    assert body["preset"] == "planar-walk-1.25" and body["metrics"]["mean_speed"] > 1.0


def test_an_unknown_controller_is_a_404_with_the_error_body(client, users) -> None:  # type: ignore[no-untyped-def]
    for name in ("walk-9.0", "...", "stages", "walk-1.25-20s", "walk-1.25.json"):
        res = client.get(f"/api/controllers/{name}", headers=users.ana)
        assert res.status_code == 404, (name, res.text)
        assert res.json() == {"detail": "controller not found", "errors": []}


def test_names_that_are_not_plain_are_refused(client, users) -> None:  # type: ignore[no-untyped-def]
    for name in ("walk%201.25", "walk$", "walk-1.25%00", "x" * 101):
        res = client.get(f"/api/controllers/{name}", headers=users.ana)
        assert res.status_code == 422, (name, res.text)
        assert [e["field"] for e in res.json()["errors"]] == ["name"]
    # an encoded slash is a path the router does not know: no file is read through it
    for path in ("..%2Fcontrollers%2Fwalk-1.25", "stages%2Fwalk-1.25-20s", "..%2F..%2Fpyproject"):
        res = client.get(f"/api/controllers/{path}", headers=users.ana)
        assert res.status_code == 404, (path, res.text)
        assert set(res.json()) == {"detail", "errors"} and "values" not in res.text


def test_the_library_needs_an_api_token(client, users) -> None:  # type: ignore[no-untyped-def]
    for path in ("/api/controllers", "/api/controllers/walk-1.25"):
        res = client.get(path)
        assert res.status_code == 401 and res.headers["WWW-Authenticate"] == "Bearer"
        assert client.get(path, headers=users.bearer("gla_wrong")).status_code == 401
    run = create(client, users.ana).json()
    share = client.post(f"/api/runs/{run['id']}/shares", headers=users.ana).json()["token"]
    res = client.get("/api/controllers", headers=users.bearer(share))
    assert res.status_code == 403 and res.json()["errors"] == []


def test_a_run_from_a_controller_stores_its_values(client, users, db) -> None:  # type: ignore[no-untyped-def]
    res = create(client, users.ana, warm_start={"controller": "planar-walk-1.25"})
    assert res.status_code == 201, res.text
    run = res.json()
    assert run["config"]["warm_start"]["controller"] == "planar-walk-1.25"
    with db.read() as session:
        stored = session.get(Run, run["id"]).config
    assert stored["start_values"] == shipped("planar-walk-1.25")["values"]
    # a clone starts from the same controller
    clone = client.post(f"/api/runs/{run['id']}/clone", json={}, headers=users.ana)
    assert clone.status_code == 201, clone.text
    with db.read() as session:
        assert session.get(Run, clone.json()["id"]).config["start_values"] == stored["start_values"]


def test_an_unknown_or_ambiguous_controller_warm_start_is_a_422(client, users) -> None:  # type: ignore[no-untyped-def]
    before = client.get("/api/runs", headers=users.admin).json()["total"]
    res = create(client, users.ana, warm_start={"controller": "walk-9.0"})
    assert res.status_code == 422
    assert [e["field"] for e in res.json()["errors"]] == ["warm_start.controller"]
    assert "walk-1.25" in res.json()["errors"][0]["reason"]  # it names the known ones
    res = create(client, users.ana, warm_start={"controller": "../walk-1.25"})
    assert res.status_code == 422
    assert [e["field"] for e in res.json()["errors"]] == ["warm_start.controller"]
    res = create(client, users.ana, warm_start={"controller": "walk-1.25", "run_id": 1})
    assert res.status_code == 422 and res.json()["errors"][0]["field"] == "warm_start"
    assert "exactly one" in res.json()["errors"][0]["reason"]
    assert client.get("/api/runs", headers=users.admin).json()["total"] == before


def test_the_objective_is_stored_and_defaults_to_the_papers(client, users) -> None:  # type: ignore[no-untyped-def]
    plain = create(client, users.ana).json()
    assert plain["config"]["objective"] == "paper" and plain["sim"]["objective"] == "paper"
    paced = create(client, users.ana, objective="paced").json()
    assert paced["config"]["objective"] == "paced" and paced["sim"]["objective"] == "paced"
    clone = client.post(f"/api/runs/{paced['id']}/clone", json={}, headers=users.ana).json()
    assert clone["config"]["objective"] == "paced"
    changed = client.post(
        f"/api/runs/{paced['id']}/clone", json={"objective": "bootstrap"}, headers=users.ana
    ).json()
    assert changed["config"]["objective"] == "bootstrap"


@pytest.mark.parametrize("objective", ["fast", "", "PAPER", 3, None])
def test_a_bad_objective_is_a_422_naming_the_field(client, users, objective) -> None:  # type: ignore[no-untyped-def]
    res = create(client, users.ana, objective=objective)
    if objective is None:  # null is "not given": the default
        assert res.status_code == 201 and res.json()["config"]["objective"] == "paper"
        return
    assert res.status_code == 422, res.text
    assert [e["field"] for e in res.json()["errors"]] == ["objective"]


def test_the_objective_reaches_the_workers_sim_config(client, users, db) -> None:  # type: ignore[no-untyped-def]
    runsetup = pytest.importorskip("worker.runsetup")
    pytest.importorskip("worker.sim")
    ids = {o: create(client, users.ana, objective=o).json()["id"] for o in OBJECTIVES}
    for objective, run_id in ids.items():
        with db.read() as session:
            run_config = dict(session.get(Run, run_id).config)
        assert runsetup.sim_config(run_config).objective == objective
        assert runsetup.run_setup(run_config).config_dict["objective"] == objective
    # a run stored before the option existed optimizes the paper's objective
    old = {k: v for k, v in run_config.items() if k != "objective"}
    assert runsetup.sim_config(old).objective == "paper"


def test_the_library_reads_a_file_again_only_when_it_changes(tmp_path: Path) -> None:
    library = Library(tmp_path)
    assert library.controllers() == {}
    path = tmp_path / "a.json"
    path.write_text(json.dumps({"values": {"p_SOL": 0.01}, "metadata": {"preset": "walk-1.0"}}))
    first = library.get("a")
    assert first is not None and first.values == {"p_SOL": 0.01}
    assert library.get("a") is first  # cached
    path.write_text(json.dumps({"values": {"p_SOL": 0.02}, "metadata": {"preset": "walk-1.0"}}))
    stat = path.stat()
    os.utime(path, ns=(stat.st_atime_ns, stat.st_mtime_ns + 1_000_000_000))
    second = library.get("a")
    assert second is not None and second.values == {"p_SOL": 0.02}
    (tmp_path / "bad.json").write_text("{not json")
    (tmp_path / "nan.json").write_text('{"values": {"p_SOL": NaN}, "metadata": {}}')
    (tmp_path / "odd.json").write_text('{"values": {"p_SOL": 1}, "metadata": {"planar": "x"}}')
    (tmp_path / "stages").mkdir()
    (tmp_path / "stages" / "b.json").write_text(path.read_text())
    assert list(library.controllers()) == ["a"]  # the bad files are left out, not a 500
    path.unlink()
    assert library.controllers() == {} and library.get("a") is None
    assert library.get("../a") is None


def test_a_run_from_a_controller_runs_on_its_model_and_body(client, users, db) -> None:  # type: ignore[no-untyped-def]
    from worker.runsetup import sim_config

    rev2 = create(
        client, users.ana, preset="walk-1.25", warm_start={"controller": "walk-1.25-rev2"}
    )
    assert rev2.status_code == 201, rev2.text
    run = rev2.json()
    assert run["config"]["model"] == 2 and run["sim"]["model"] == 2
    with db.read() as session:
        stored = session.get(Run, run["id"]).config
    assert sim_config(stored).model == 2  # what the worker simulates
    # the request may say otherwise; a run without a warm start is on revision 1
    one = create(
        client, users.ana, preset="walk-1.25", model=1, warm_start={"controller": "walk-1.25-rev2"}
    )
    assert one.json()["config"]["model"] == 1
    assert create(client, users.ana).json()["config"]["model"] == 1
    # a what-if body: given, stored, simulated; a clone keeps it
    weak = create(
        client,
        users.ana,
        preset="walk-1.25",
        model=2,
        body={"strength": {"plantarflexors": 0.6}, "mass": 60},
    ).json()
    assert weak["config"]["body"] == {"strength": {"plantarflexors": 0.6}, "mass": 60.0}
    with db.read() as session:
        config = sim_config(session.get(Run, weak["id"]).config)
    assert config.strength == (("plantarflexors", 0.6),) and config.mass == 60.0
    clone = client.post(f"/api/runs/{weak['id']}/clone", json={}, headers=users.ana).json()
    assert clone["config"]["body"] == weak["config"]["body"] and clone["config"]["model"] == 2


def test_a_run_from_a_what_if_controller_takes_its_body(
    client, users, tmp_path, monkeypatch
) -> None:  # type: ignore[no-untyped-def]
    from backend.catalogue.library import LIBRARY

    # a library holding a controller made on a body with weaker plantarflexors
    name = "walk-1.25-plantarflexors-0.6"
    (tmp_path / f"{name}.json").write_text(
        (CONTROLLERS_DIR / "whatif" / f"{name}.json").read_text()
    )
    monkeypatch.setattr(LIBRARY, "directory", tmp_path)
    run = create(client, users.ana, preset="walk-1.25", warm_start={"controller": name})
    assert run.status_code == 201, run.text
    assert run.json()["config"]["body"] == {"strength": {"plantarflexors": 0.6}}
    assert run.json()["config"]["model"] == 2
    # an explicit body (none) wins
    plain = create(client, users.ana, preset="walk-1.25", body={}, warm_start={"controller": name})
    assert plain.json()["config"]["body"] is None


UNKNOWN_MODEL = max(MODELS) + 1


@pytest.mark.parametrize(
    ("changes", "field", "reason"),
    [
        ({"model": UNKNOWN_MODEL}, "model", f"unknown model revision {UNKNOWN_MODEL}"),
        (
            {"body": {"strength": {"calf": 0.5}}},
            "body",
            "body.strength.calf: unknown muscle or group",
        ),
        (
            {"body": {"strength": {"SOL": 0}}},
            "body",
            "body.strength.SOL: 0.0 is outside [0.01, 5.0]",
        ),
        ({"body": {"mass": 500}}, "body", "body.mass: 500.0 is outside [30.0, 200.0]"),
        ({"body": {"height": 1.6}}, "body.height", ""),
    ],
)
def test_a_bad_model_or_body_is_a_422_naming_it(client, users, changes, field, reason) -> None:  # type: ignore[no-untyped-def]
    before = client.get("/api/runs", headers=users.admin).json()["total"]
    res = create(client, users.ana, **changes)
    assert res.status_code == 422, res.text
    (error,) = res.json()["errors"]
    assert error["field"] == field and reason in error["reason"], error
    assert client.get("/api/runs", headers=users.admin).json()["total"] == before
