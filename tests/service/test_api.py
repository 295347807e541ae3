"""The REST API on a real database (SQLite and PostgreSQL)."""

from __future__ import annotations

import csv
import gzip
import io
import json
import re

import pytest

from backend.client import Client
from backend.runs import pipeline

from .conftest import SMALL_RUN
from .factories import grow_history


def create(client, headers, **changes):  # type: ignore[no-untyped-def]
    response = client.post("/api/runs", json={**SMALL_RUN, **changes}, headers=headers)
    assert response.status_code == 201, response.text
    return response.json()


def test_health_presets_and_bands(client) -> None:  # type: ignore[no-untyped-def]
    assert client.get("/api/health").json()["status"] == "ok"
    presets = client.get("/api/presets").json()["items"]
    assert {"walk-1.25", "planar-walk-1.25", "run-3.0"} <= {p["name"] for p in presets}
    bands = client.get("/api/reference/bands").json()
    assert len(bands["gait_cycle_percent"]) == 101
    assert "knee_flexion_deg" in bands["variables"]
    assert len(bands["columns"]["knee_flexion_deg_mean"]) == 101
    assert "Bovi" in bands["attribution"]


def test_create_read_and_list(client, users) -> None:  # type: ignore[no-untyped-def]
    run = create(client, users.ana, name="first", seed=7, target_speed=1.4)
    assert run["state"] == "QUEUED" and run["owner"]["name"] == "ana"
    assert run["config"]["seed"] == 7 and run["sim"]["target_speed"] == 1.4
    assert run["sim"]["planar"] is True and run["config"]["popsize"] == 4
    assert client.get(f"/api/runs/{run['id']}", headers=users.ana).json()["name"] == "first"
    assert client.get(f"/api/runs/{run['id']}", headers=users.admin).json()["name"] == "first"
    assert client.get(f"/api/runs/{run['id']}", headers=users.ben).status_code == 404
    create(client, users.ben, preset="walk-1.0")
    create(client, users.ana, preset="walk-1.0")
    listing = client.get("/api/runs", headers=users.admin).json()
    assert listing["total"] == 3 and [r["id"] for r in listing["items"]] == [3, 2, 1]
    own = client.get("/api/runs", headers=users.ana).json()  # owners see their own runs
    assert own["total"] == 2 and [r["id"] for r in own["items"]] == [3, 1]
    mine = client.get("/api/runs?owner=me&sort=id", headers=users.ana).json()
    assert [r["id"] for r in mine["items"]] == [1, 3]
    by_name = client.get("/api/runs?owner=ben", headers=users.admin).json()
    assert [r["id"] for r in by_name["items"]] == [2]
    assert client.get("/api/runs?owner=ben", headers=users.ana).json()["total"] == 0
    preset = client.get("/api/runs?preset=walk-1.0&sort=id", headers=users.admin).json()
    assert [r["id"] for r in preset["items"]] == [2, 3]
    page = client.get("/api/runs?limit=1&offset=1&sort=id", headers=users.admin).json()
    assert page["total"] == 3 and [r["id"] for r in page["items"]] == [2]
    client.post("/api/runs/2/cancel", headers=users.ben)
    cancelled = client.get("/api/runs?state=CANCELLED", headers=users.admin).json()
    assert [r["id"] for r in cancelled["items"]] == [2]
    both = client.get("/api/runs?state=CANCELLED&state=QUEUED", headers=users.admin).json()
    assert both["total"] == 3


def test_list_sorted_by_other_columns(client, users, db) -> None:  # type: ignore[no-untyped-def]
    slow = create(client, users.ana, preset="walk-1.0")["id"]
    fast = create(client, users.ana, preset="run-4.0", target_speed=4.5)["id"]
    mid = create(client, users.ana, preset="walk-1.75")["id"]
    grow_history(db, mid, 2)
    client.post(f"/api/runs/{slow}/cancel", headers=users.ana)

    def order(sort: str) -> list[int]:
        items = client.get(f"/api/runs?sort={sort}", headers=users.ana).json()["items"]
        return [r["id"] for r in items]

    assert order("target_speed") == [slow, mid, fast]
    assert order("-target_speed") == [fast, mid, slow]
    assert order("state") == [slow, fast, mid]  # CANCELLED, QUEUED, RUNNING
    assert order("preset") == [fast, slow, mid]
    assert order("-generation")[0] == mid


def test_list_sorted_by_best_cost(client, users, db) -> None:  # type: ignore[no-untyped-def]
    a, b, c = (create(client, users.ana)["id"] for _ in range(3))
    grow_history(db, a, 1, seed=1)
    grow_history(db, b, 2, seed=2)
    ids = [
        r["id"] for r in client.get("/api/runs?sort=best_cost", headers=users.ana).json()["items"]
    ]
    costs = {
        r["id"]: r["best_cost"] for r in client.get("/api/runs", headers=users.ana).json()["items"]
    }
    assert ids[-1] == c  # no cost yet: last
    assert costs[ids[0]] <= costs[ids[1]]


@pytest.mark.parametrize(
    ("body", "field"),
    [
        ({"preset": "walk-9.9"}, "preset"),
        ({"popsize": 1}, "popsize"),
        ({"popsize": "many"}, "popsize"),
        ({"sigma0": 0}, "sigma0"),
        ({"generations": 0}, "generations"),
        ({"target_speed": 20}, "target_speed"),
        ({"gait": "hop"}, "gait"),
        ({"effort": "joy"}, "effort"),
        ({"duration": 0.01}, "duration"),
        ({"seed": -1}, "seed"),
        ({"free": ["bad name!"]}, "free"),
        ({"free": []}, "free"),
        ({"free": ["G_SOL", "G_NOSUCH"]}, "free"),
        ({"warm_start": {"run_id": 1, "values": {"a": 1}}}, "warm_start"),
        ({"warm_start": {"run_id": 999}}, "warm_start.run_id"),
        ({"colour": "red"}, "colour"),
    ],
)
def test_invalid_input_names_the_field(client, users, body, field) -> None:  # type: ignore[no-untyped-def]
    response = client.post("/api/runs", json={**SMALL_RUN, **body}, headers=users.ana)
    assert response.status_code == 422, response.text
    errors = response.json()["errors"]
    assert field in [e["field"] for e in errors], errors
    assert all(e["reason"] for e in errors)


def test_missing_preset_and_bad_query(client, users) -> None:  # type: ignore[no-untyped-def]
    response = client.post("/api/runs", json={"popsize": 4}, headers=users.ana)
    assert response.status_code == 422
    assert response.json()["errors"][0]["field"] == "preset"
    response = client.get("/api/runs?limit=0", headers=users.ana)
    assert response.status_code == 422 and response.json()["errors"][0]["field"] == "limit"
    response = client.get("/api/runs?sort=colour", headers=users.ana)
    assert response.status_code == 422 and response.json()["errors"][0]["field"] == "sort"
    response = client.post(
        "/api/runs", content=b"{", headers={**users.ana, "content-type": "application/json"}
    )
    assert response.status_code == 422


def test_oversized_body_is_refused(client, users) -> None:  # type: ignore[no-untyped-def]
    body = json.dumps({**SMALL_RUN, "name": "x" * (2 << 20)})
    response = client.post(
        "/api/runs", content=body, headers={**users.ana, "content-type": "application/json"}
    )
    assert response.status_code == 422
    assert response.json()["errors"][0]["field"] == "body"


def test_authentication(client, users, db) -> None:  # type: ignore[no-untyped-def]
    assert client.get("/api/runs").status_code == 401
    assert client.get("/api/runs", headers={"Authorization": "Bearer gla_nope"}).status_code == 401
    assert client.get("/api/me", headers=users.ana).json()["name"] == "ana"
    assert client.get(f"/api/runs?access_token={users.ana_token}").status_code == 200
    # query credentials are for GET only
    assert (
        client.post(f"/api/runs?access_token={users.ana_token}", json=SMALL_RUN).status_code == 401
    )
    token = client.post("/api/tokens", json={"name": "laptop"}, headers=users.ana).json()
    assert client.get("/api/me", headers=users.bearer(token["token"])).status_code == 200
    listed = client.get("/api/tokens", headers=users.ana).json()["items"]
    assert "token" not in listed[0] and {t["name"] for t in listed} == {"test", "laptop"}
    assert client.delete(f"/api/tokens/{token['id']}", headers=users.ben).status_code == 404
    assert client.delete(f"/api/tokens/{token['id']}", headers=users.ana).status_code == 204
    assert client.get("/api/me", headers=users.bearer(token["token"])).status_code == 401


def test_tokens_are_stored_hashed(client, users, db) -> None:  # type: ignore[no-untyped-def]
    from backend.models import ApiToken

    with db.read() as session:
        stored = {row.digest for row in session.query(ApiToken)} | {
            row.lookup for row in session.query(ApiToken)
        }
    assert users.ana_token not in stored and all(users.ana_token not in s for s in stored)


def test_admin_manages_users(client, users) -> None:  # type: ignore[no-untyped-def]
    assert client.post("/api/users", json={"name": "cleo"}, headers=users.ana).status_code == 403
    created = client.post("/api/users", json={"name": "cleo"}, headers=users.admin)
    assert created.status_code == 201
    cleo = users.bearer(created.json()["token"])
    assert client.get("/api/me", headers=cleo).json() == {
        "id": 4,
        "name": "cleo",
        "is_admin": False,
    }
    again = client.post("/api/users", json={"name": "cleo"}, headers=users.admin)
    assert again.status_code == 422 and again.json()["errors"][0]["field"] == "name"
    names = [u["name"] for u in client.get("/api/users", headers=users.admin).json()["items"]]
    assert names == ["admin", "ana", "ben", "cleo"]


def test_pause_resume_cancel_rules(client, users, db) -> None:  # type: ignore[no-untyped-def]
    run = create(client, users.ana)
    rid = run["id"]
    assert client.post(f"/api/runs/{rid}/pause", headers=users.ana).status_code == 409
    grow_history(db, rid, 1)  # now RUNNING
    assert client.post(f"/api/runs/{rid}/pause", headers=users.ana).json()["state"] == "PAUSED"
    assert client.post(f"/api/runs/{rid}/pause", headers=users.ana).status_code == 409
    assert client.post(f"/api/runs/{rid}/resume", headers=users.ana).json()["state"] == "RUNNING"
    # its best is not recorded yet: CANCELLING until a worker has recorded it
    assert (
        client.post(f"/api/runs/{rid}/cancel", headers=users.admin).json()["state"] == "CANCELLING"
    )
    response = client.post(f"/api/runs/{rid}/resume", headers=users.ana)
    assert response.status_code == 409 and "CANCELLING" in response.json()["detail"]
    assert client.post("/api/runs/999/cancel", headers=users.ana).status_code == 404


def test_only_owner_or_admin_changes_a_run(client, users, db) -> None:  # type: ignore[no-untyped-def]
    rid = create(client, users.ana)["id"]
    grow_history(db, rid, 1)
    for action in ("pause", "cancel"):  # another owner cannot even see it
        response = client.post(f"/api/runs/{rid}/{action}", headers=users.ben)
        assert response.status_code == 404
    assert client.post(f"/api/runs/{rid}/shares", headers=users.ben).status_code == 404
    assert client.get(f"/api/runs/{rid}", headers=users.ana).json()["state"] == "RUNNING"
    assert client.post(f"/api/runs/{rid}/pause", headers=users.admin).json()["state"] == "PAUSED"


def test_share_links(client, users, db) -> None:  # type: ignore[no-untyped-def]
    rid = create(client, users.ana)["id"]
    other = create(client, users.ana)["id"]
    grow_history(db, rid, 2)
    share = client.post(
        f"/api/runs/{rid}/shares", json={"label": "for cleo"}, headers=users.ana
    ).json()
    assert share["url"] == f"/share/{share['token']}" and share["token"].startswith("gls_")
    viewer = users.bearer(share["token"])
    resolved = client.get(f"/api/share/{share['token']}").json()
    assert resolved["run_id"] == rid and resolved["run"]["id"] == rid
    # read-only access to this run's page and data
    assert client.get(f"/api/runs/{rid}", headers=viewer).status_code == 200
    assert len(client.get(f"/api/runs/{rid}/generations", headers=viewer).json()["items"]) == 2
    assert (
        client.get(f"/api/runs/{rid}/generations/0/candidates", headers=viewer).status_code == 200
    )
    assert client.get(f"/api/runs/{rid}/best", headers=viewer).status_code == 200
    assert client.get(f"/api/runs/{rid}/export?format=json", headers=viewer).status_code == 200
    assert client.get(f"/api/runs/{rid}/model?access_token={share['token']}").status_code == 200
    # and nothing else
    assert client.get(f"/api/runs/{other}", headers=viewer).status_code == 404
    assert client.get("/api/runs", headers=viewer).status_code == 403
    assert client.get("/api/me", headers=viewer).status_code == 403
    for action in ("pause", "cancel", "resume", "clone", "shares"):
        assert client.post(f"/api/runs/{rid}/{action}", headers=viewer).status_code == 403
    assert client.post("/api/runs", json=SMALL_RUN, headers=viewer).status_code == 403
    assert client.get(f"/api/runs/{rid}", headers=users.ana).json()["state"] == "RUNNING"
    listed = client.get(f"/api/runs/{rid}/shares", headers=users.ana).json()["items"]
    assert [s["label"] for s in listed] == ["for cleo"] and "token" not in listed[0]
    assert client.delete(f"/api/shares/{share['id']}", headers=users.ben).status_code == 404
    assert client.delete(f"/api/shares/{share['id']}", headers=users.ana).status_code == 204
    assert client.get(f"/api/runs/{rid}", headers=viewer).status_code == 401
    assert client.get(f"/api/share/{share['token']}").status_code == 404


def test_clone_with_changes(client, users, db) -> None:  # type: ignore[no-untyped-def]
    source = create(client, users.ana, name="base", seed=5)
    hidden = client.post(f"/api/runs/{source['id']}/clone", json={}, headers=users.ben)
    assert hidden.status_code == 404  # another owner's run
    clone = client.post(f"/api/runs/{source['id']}/clone", json={"popsize": 6}, headers=users.admin)
    assert clone.status_code == 201
    body = clone.json()
    assert body["parent_id"] == source["id"] and body["owner"]["name"] == "admin"
    assert body["config"]["popsize"] == 6 and body["config"]["seed"] == 5
    assert body["name"] == "clone of base" and body["state"] == "QUEUED"
    moved = client.post(
        f"/api/runs/{source['id']}/clone", json={"preset": "run-3.0"}, headers=users.ana
    ).json()
    assert moved["sim"]["gait"] == "run" and moved["sim"]["target_speed"] == 3.0
    bad = client.post(f"/api/runs/{source['id']}/clone", json={"popsize": 0}, headers=users.ana)
    assert bad.status_code == 422 and bad.json()["errors"][0]["field"] == "popsize"


def test_warm_start_from_another_run(client, users, db) -> None:  # type: ignore[no-untyped-def]
    source = create(client, users.ana)["id"]
    response = client.post(
        "/api/runs", json={**SMALL_RUN, "warm_start": {"run_id": source}}, headers=users.ana
    )
    assert (
        response.status_code == 422 and response.json()["errors"][0]["field"] == "warm_start.run_id"
    )
    grow_history(db, source, 1)
    run = create(client, users.ana, warm_start={"run_id": source})
    assert run["config"]["start_values"] == {"a": 1.0}
    run = create(client, users.ana, warm_start={"values": {"p_SOL": 0.025}})
    assert run["config"]["start_values"] == {"p_SOL": 0.025}


def test_a_warm_start_from_a_run_of_the_other_model_is_refused(client, users, db) -> None:  # type: ignore[no-untyped-def]
    planar = create(client, users.ana)["id"]  # planar-walk-1.25
    grow_history(db, planar, 1)
    response = client.post(
        "/api/runs",
        json={**SMALL_RUN, "preset": "walk-1.25", "warm_start": {"run_id": planar}},
        headers=users.ana,
    )
    assert response.status_code == 422, response.text
    (error,) = response.json()["errors"]
    assert error["field"] == "warm_start.run_id"
    assert "planar" in error["reason"] and "3D" in error["reason"]
    assert "planar-walk-1.25" in error["reason"]  # the source's preset, to choose instead
    # nothing was stored
    assert client.get("/api/runs", headers=users.ana).json()["total"] == 1
    # a 3D preset made planar is the planar model: accepted, as is the source's own preset
    create(client, users.ana, preset="walk-1.25", planar=True, warm_start={"run_id": planar})
    create(client, users.ana, warm_start={"run_id": planar})
    spatial = create(client, users.ana, preset="walk-1.25")["id"]
    grow_history(db, spatial, 1)
    back = client.post(
        "/api/runs", json={**SMALL_RUN, "warm_start": {"run_id": spatial}}, headers=users.ana
    )
    assert back.status_code == 422 and back.json()["errors"][0]["field"] == "warm_start.run_id"


def test_a_warm_started_run_defaults_to_a_small_step_size(client, users, db) -> None:  # type: ignore[no-untyped-def]
    catalogue = client.get("/api/catalogue").json()["run_options"]["sigma0"]
    assert (catalogue["default"], catalogue["warm_start_default"]) == (0.3, 0.05)
    assert create(client, users.ana)["config"]["sigma0"] == 0.3
    source = create(client, users.ana)["id"]
    grow_history(db, source, 1)
    for warm_start in (
        {"run_id": source},
        {"controller": "planar-walk-1.25"},
        {"values": {"p_SOL": 0.025}},
    ):
        run = create(client, users.ana, warm_start=warm_start)
        assert run["config"]["sigma0"] == 0.05, warm_start
    # a step size given is kept
    assert (
        create(client, users.ana, warm_start={"run_id": source}, sigma0=0.2)["config"]["sigma0"]
        == 0.2
    )


def test_generations_since_and_downsampled(client, users, db) -> None:  # type: ignore[no-untyped-def]
    rid = create(client, users.ana, generations=40)["id"]
    bests = grow_history(db, rid, 30, seed=3)
    everything = client.get(f"/api/runs/{rid}/generations", headers=users.ana).json()
    assert [g["index"] for g in everything["items"]] == list(range(30))
    assert [g["best_cost"] for g in everything["items"]] == pytest.approx(bests)
    since = client.get(f"/api/runs/{rid}/generations?since=25", headers=users.ana).json()
    assert [g["index"] for g in since["items"]] == [25, 26, 27, 28, 29]
    small = client.get(f"/api/runs/{rid}/generations?max_points=5", headers=users.ana).json()
    indices = [g["index"] for g in small["items"]]
    best = min(range(30), key=lambda i: bests[i])
    assert small["downsampled"] and small["total"] == 30 and len(indices) == 5
    assert indices == sorted(indices) and {0, 29, best} <= set(indices)
    assert (
        client.get(f"/api/runs/{rid}/generations?max_points=2", headers=users.ana).status_code
        == 422
    )
    run = client.get(f"/api/runs/{rid}", headers=users.ana).json()
    assert run["progress"]["generation"] == 30 and run["progress"]["evaluations"] == 120
    assert run["best_cost"] == pytest.approx(min(bests))
    assert run["best_generation"] == best
    assert run["best_metrics"] == everything["items"][best]["best_metrics"]
    assert run["best_metrics"]["distance_m"] > 0
    # subscribing to the events from last_event_id misses no generation after these
    assert small["last_event_id"] == everything["last_event_id"] == 31  # RUNNING + 30 generations
    assert client.post(f"/api/runs/{rid}/cancel", headers=users.ana).json()["state"] == (
        "CANCELLING"
    )
    with db.write() as session:  # as the worker that records the best would
        assert pipeline.finish_cancel(session, rid)
    events = list(Client("", users.ana_token, http=client).events(rid, small["last_event_id"]))
    assert [(e.id, e.kind, e.data["state"]) for e in events] == [
        (32, "state", "CANCELLING"),
        (33, "state", "CANCELLED"),
    ]


def test_candidates_best_export_and_model(client, users, db) -> None:  # type: ignore[no-untyped-def]
    rid = create(client, users.ana)["id"]
    assert client.get(f"/api/runs/{rid}/best", headers=users.ana).status_code == 404
    assert client.get(f"/api/runs/{rid}/model", headers=users.ana).status_code == 404
    grow_history(db, rid, 3)
    cands = client.get(f"/api/runs/{rid}/generations/1/candidates", headers=users.ana).json()
    assert [c["index"] for c in cands["items"]] == [0, 1, 2, 3]
    assert all(c["cost"] > 0 and c["worker"] == "test-worker" for c in cands["items"])
    assert (
        client.get(f"/api/runs/{rid}/generations/9/candidates", headers=users.ana).status_code
        == 404
    )
    best = client.get(f"/api/runs/{rid}/best", headers=users.ana)
    assert "attachment" in best.headers["content-disposition"]
    assert best.json()["values"] == {"a": 1.0}
    exported = client.get(f"/api/runs/{rid}/export?format=csv", headers=users.ana)
    rows = list(csv.DictReader(io.StringIO(exported.text)))
    assert [int(r["index"]) for r in rows] == [0, 1, 2]
    assert "breakdown.effort" in rows[0] and "metrics.distance_m" in rows[0]
    as_json = client.get(f"/api/runs/{rid}/export?format=json", headers=users.ana).json()
    assert as_json["run"]["id"] == rid and len(as_json["generations"]) == 3
    model = client.get(f"/api/runs/{rid}/model", headers=users.ana)
    assert model.headers["content-type"].startswith("application/xml") and "<mujoco" in model.text
    assert client.get(f"/api/runs/{rid}", headers=users.ana).json()["has_model"] is True


def test_the_model_is_read_like_the_recordings(client, users, db) -> None:  # type: ignore[no-untyped-def]
    """The MJCF the 3D replay draws: its owner and a share link of its run read it; another
    user, a share link of another run and a revoked link do not."""
    rid = create(client, users.ana)["id"]
    other = create(client, users.ana)["id"]
    grow_history(db, rid, 1)
    grow_history(db, other, 1)
    share = client.post(f"/api/runs/{rid}/shares", json={}, headers=users.ana).json()
    foreign = client.post(f"/api/runs/{other}/shares", json={}, headers=users.ana).json()
    owner = client.get(f"/api/runs/{rid}/model", headers=users.ana)
    assert owner.status_code == 200 and owner.text.startswith("<mujoco")
    for reader in (
        client.get(f"/api/runs/{rid}/model", headers=users.bearer(share["token"])),
        client.get(f"/api/runs/{rid}/model?access_token={share['token']}"),
    ):
        assert reader.status_code == 200 and reader.text == owner.text
    assert client.get(f"/api/runs/{rid}/model", headers=users.ben).status_code == 404
    assert client.get(f"/api/runs/{rid}/model?access_token={foreign['token']}").status_code == 404
    assert client.get(f"/api/runs/{rid}/model").status_code == 401
    assert client.delete(f"/api/shares/{share['id']}", headers=users.ana).status_code == 204
    revoked = client.get(f"/api/runs/{rid}/model", headers=users.bearer(share["token"]))
    assert revoked.status_code == 401


def test_recordings(client, users, db) -> None:  # type: ignore[no-untyped-def]
    rid = create(client, users.ana)["id"]
    grow_history(db, rid, 1)
    assert client.get(f"/api/runs/{rid}/recordings/latest", headers=users.ana).status_code == 404
    document = {"cost": 5.0, "trajectories": {"time": [0.0, 0.01]}, "gait_cycle": {"strides": 0}}
    for generation in range(5):
        with db.write() as session:
            pipeline.store_recording(session, rid, generation, 10.0 - generation, document, kept=3)
    listed = client.get(f"/api/runs/{rid}/recordings", headers=users.ana).json()["items"]
    assert [r["generation"] for r in listed] == [2, 3, 4]
    latest = client.get(f"/api/runs/{rid}/recordings/latest", headers=users.ana)
    assert latest.json()["trajectories"]["time"] == [0.0, 0.01]
    raw = client.get(
        f"/api/runs/{rid}/recordings/3", headers={**users.ana, "Accept-Encoding": "identity"}
    )
    assert raw.json()["gait_cycle"] == {"strides": 0}
    assert client.get(f"/api/runs/{rid}/recordings/1", headers=users.ana).status_code == 404
    assert client.get(f"/api/runs/{rid}/recordings/nope", headers=users.ana).status_code == 422
    assert gzip.decompress(gzip.compress(b"x")) == b"x"


def test_every_kept_recording_is_listed_with_its_generations_figures_and_read_by_index(
    client, users, db
) -> None:  # type: ignore[no-untyped-def]
    """The run page's generation picker: the list names each recorded best with its
    generation's metrics and stage, and each one is read by its generation, by the owner and
    through a share link alike, never by another user of a private lab."""
    rid = create(client, users.ana)["id"]
    grow_history(db, rid, 4)
    for generation in (0, 2, 3):
        document = {"cost": float(generation), "gait_cycle": {"strides": generation}}
        with db.write() as session:
            pipeline.store_recording(session, rid, generation, 10.0 - generation, document, kept=3)
    history = client.get(f"/api/runs/{rid}/generations", headers=users.ana).json()["items"]
    listed = client.get(f"/api/runs/{rid}/recordings", headers=users.ana).json()["items"]
    assert [r["generation"] for r in listed] == [0, 2, 3]
    assert [r["cost"] for r in listed] == [10.0, 8.0, 7.0]
    for r in listed:
        assert r["metrics"] == history[r["generation"]]["best_metrics"] and r["stage"] == 0
    share = client.post(f"/api/runs/{rid}/shares", json={}, headers=users.ana).json()
    for headers in (users.ana, users.bearer(share["token"])):
        for generation in (0, 2, 3):
            doc = client.get(f"/api/runs/{rid}/recordings/{generation}", headers=headers).json()
            assert doc["gait_cycle"]["strides"] == generation
    assert client.get(f"/api/runs/{rid}/recordings/1", headers=users.ana).status_code == 404
    assert client.get(f"/api/runs/{rid}/recordings", headers=users.ben).status_code == 404
    assert client.get(f"/api/runs/{rid}/recordings/2", headers=users.ben).status_code == 404
    # a fourth recording: the oldest goes, the list says so
    with db.write() as session:
        pipeline.store_recording(session, rid, 4, 6.0, {"cost": 4.0}, kept=3)
    listed = client.get(f"/api/runs/{rid}/recordings", headers=users.ana).json()["items"]
    assert [(r["generation"], r["metrics"]) for r in listed][-1] == (4, None)  # no row for 4
    assert [r["generation"] for r in listed] == [2, 3, 4]


def test_dashboard_pages_and_headers(client, users) -> None:  # type: ignore[no-untyped-def]
    js = client.get("/static/vendor/plotly-basic.min.js")
    assert js.status_code == 200 and 500_000 < len(js.content) < 2_000_000  # the partial bundle
    assert client.get("/static/vendor/plotly.min.js").status_code == 404  # not the full one
    page = client.get("/")
    # no Plotly before the app starts; every module preloaded at once
    assert "plotly" not in page.text
    preloads = re.findall(r'<link rel="modulepreload" href="([^"]+)">', page.text)
    assert "/static/js/api.js" in preloads and "/static/js/pages/run.js" in preloads
    assert all(client.get(url).status_code == 200 for url in preloads)
    for path in ("/", "/new", "/runs/3", "/share/gls_abc"):
        page = client.get(path)
        assert page.headers["x-content-type-options"] == "nosniff"
        assert "frame-ancestors 'none'" in page.headers["content-security-policy"]
        assert "default-src 'self'" in page.headers["content-security-policy"]
        assert page.headers["referrer-policy"] == "no-referrer"
    api = client.get("/api/runs", headers={**users.ana, "Origin": "https://evil.example"})
    assert "access-control-allow-origin" not in api.headers
    assert client.get("/api/openapi.json").json()["info"]["title"] == "gaitlab"


def test_the_best_gaits_recording_brings_its_human_likeness_figures(client, users, db) -> None:  # type: ignore[no-untyped-def]
    rid = create(client, users.ana)["id"]
    grow_history(db, rid, 3)
    best = client.get(f"/api/runs/{rid}", headers=users.ana).json()
    best_generation = best["best_generation"]
    assert "human" not in (best["best_metrics"] or {})
    human = {"score": 61.0, "cadence_steps_per_min": 108.0}
    with db.write() as session:
        # a recording of another generation than the best changes nothing
        other = (best_generation + 1) % 3
        pipeline.store_recording(session, rid, other, 9.0, {"human": {"score": 1.0}}, kept=3)
    assert "human" not in client.get(f"/api/runs/{rid}", headers=users.ana).json()["best_metrics"]
    with db.write() as session:
        pipeline.store_recording(session, rid, best_generation, 5.0, {"human": human}, kept=3)
    metrics = client.get(f"/api/runs/{rid}", headers=users.ana).json()["best_metrics"]
    assert metrics["human"] == human


def test_static_files_are_compressed_and_revalidated(client) -> None:  # type: ignore[no-untyped-def]
    gz = {"Accept-Encoding": "gzip"}
    first = client.get("/static/js/api.js", headers=gz)
    assert first.status_code == 200 and first.headers["content-encoding"] == "gzip"
    assert first.headers["content-type"].startswith("text/javascript")
    assert first.headers["vary"] == "Accept-Encoding"
    assert first.headers["cache-control"] == "no-cache"
    etag, modified = first.headers["etag"], first.headers["last-modified"]
    assert "export" in first.text  # httpx decompressed it
    plain = client.get("/static/js/api.js", headers={"Accept-Encoding": "identity"})
    assert "content-encoding" not in plain.headers and plain.content == first.content
    assert plain.headers["etag"] != etag  # each encoding its own validator
    again = client.get("/static/js/api.js", headers={**gz, "If-None-Match": etag})
    assert again.status_code == 304 and again.content == b"" and again.headers["etag"] == etag
    since = client.get("/static/js/api.js", headers={**gz, "If-Modified-Since": modified})
    assert since.status_code == 304
    head = client.head("/static/js/api.js", headers=gz)
    assert head.status_code == 200 and head.headers["etag"] == etag
    assert (
        client.get("/static/js/api.js", headers={**gz, "If-None-Match": '"other"'}).status_code
        == 200
    )
    # the vendored Plotly bundle goes over the wire in under a third of its size
    raw = client.get("/static/vendor/plotly-basic.min.js", headers={"Accept-Encoding": "identity"})
    with client.stream("GET", "/static/vendor/plotly-basic.min.js", headers=gz) as res:
        wire = b"".join(res.iter_raw())
    assert res.headers["content-encoding"] == "gzip"
    assert len(wire) < len(raw.content) / 3
    for bad in (
        "/static/../backend/app.py",
        "/static/%2e%2e/backend/app.py",
        "/static/js",
        "/static/nope.js",
    ):
        assert client.get(bad).status_code == 404, bad


def test_the_api_docs_serve_swagger_ui_from_the_dashboard(client) -> None:  # type: ignore[no-untyped-def]
    docs = client.get("/docs")
    assert docs.status_code == 200
    urls = re.findall(r'(?:src|href)="([^"]+)"', docs.text)
    assert "/static/vendor/swagger-ui/swagger-ui-bundle.js" in urls
    assert "/static/vendor/swagger-ui/swagger-ui.css" in urls
    assert not [u for u in urls if u.startswith(("http:", "https:", "//"))], urls
    for url in urls:
        assert client.get(url).status_code == 200, url
