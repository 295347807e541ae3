"""Templates and staged runs at the API: `GET /api/templates`, a run from a template or with
its own stages (resolved and stored whole), clones, and bad input refused with a 422 naming
the field before anything is stored."""

from __future__ import annotations

import json

from sqlalchemy import func, select

from backend.models import Run
from catalogue import TEMPLATES


def runs_stored(db) -> int:  # type: ignore[no-untyped-def]
    with db.read() as session:
        return int(session.scalar(select(func.count()).select_from(Run)) or 0)


def test_templates_are_listed_with_their_stages(client) -> None:  # type: ignore[no-untyped-def]
    body = client.get("/api/templates").json()  # no credential, as the catalogue
    assert [t["name"] for t in body["items"]] == ["discover-walk", "discover-run", "re-tune"]
    walk = body["items"][0]
    assert walk["preset"] == "walk-1.25"
    assert walk["fields"]["warm_start"] == {
        "values": {"K_trunk": 8.0, "theta_ref": 0.0, "G_HFL": 2.0}
    }
    # the chain of walk-1.25-rev3-act-start: planar first, then 3D, on model revision 3; the
    # discovery under min. activation, then the run's effort
    assert walk["fields"]["model"] == 3 and "walk-1.25-rev3-act-start.json" in walk["source"]
    act = ", min. activation"
    assert [
        (s["name"], s["effort"], s["duration"], s["generations"], s["sigma0"], s["popsize"])
        + (s["planar"],)
        for s in walk["stages"]
    ] == [
        ("planar bootstrap 3 s" + act, "activation", 3.0, 60, 0.6, 24, True),
        ("planar bootstrap 5 s" + act, "activation", 5.0, 100, 0.4, 24, True),
        ("planar paper 10 s" + act, "activation", 10.0, 60, 0.2, 16, True),
        ("bootstrap 3 s" + act, "activation", 3.0, 50, 0.4, 24, None),
        ("bootstrap 5 s" + act, "activation", 5.0, 80, 0.3, 24, None),
        ("paper 10 s" + act, "activation", 10.0, 60, 0.2, 16, None),
        ("paper 20 s" + act, "activation", 20.0, 40, 0.12, 16, None),
        ("paced 20 s" + act, "activation", 20.0, 30, 0.05, 16, None),
        ("paper 20 s", None, 20.0, 40, 0.08, 16, None),
        ("paced 20 s", None, 20.0, 30, 0.05, 16, None),
        ("paced 20 s", None, 20.0, 60, 0.05, 16, None),
        ("paced 20 s", None, 20.0, 100, 0.04, 16, None),
    ]
    assert {s["until"] for s in walk["stages"]} == {None}  # each runs its generations
    assert body["items"][2]["fields"] == {"warm_start": {"controller": "walk-1.25"}}
    catalogue = client.get("/api/catalogue").json()
    assert catalogue["templates"] == list(TEMPLATES)
    assert [r["name"] for r in catalogue["stop_rules"]] == ["no_fall"]


def test_a_template_run_is_stored_with_every_stage_resolved(client, users, db) -> None:  # type: ignore[no-untyped-def]
    response = client.post(
        "/api/runs",
        json={"template": "discover-run", "target_speed": 3.5, "seed": 4, "name": "find"},
        headers=users.ana,
    )
    assert response.status_code == 201, response.text
    run = response.json()
    with db.read() as session:
        stored = dict(session.get(Run, run["id"]).config)
    assert run["preset"] == "run-3.0" and stored["template"] == "discover-run"
    assert len(stored["stages"]) == 10 and {s["target_speed"] for s in stored["stages"]} == {3.5}
    assert stored["stages"][0] == {
        "name": "planar bootstrap 3 s",
        "objective": "bootstrap",
        "effort": "metabolic",
        "duration": 3.0,
        "target_speed": 3.5,
        "planar": True,
        "popsize": 24,
        "sigma0": 0.6,
        "generations": 60,
        "tolfun": 1e-11,
        "stagnation_generations": None,
        "until": None,
    }
    # planar, then the preset's body (3D), on the run's model revision (run-3.0's chain: 1)
    assert [s["planar"] for s in stored["stages"]] == [True] * 4 + [False] * 6
    assert stored["planar"] is False and stored["model"] == 1 and run["sim"]["planar"] is False
    # the run's own fields are its last stage's, its generations all its stages'
    assert (stored["objective"], stored["duration"], stored["popsize"]) == ("paced", 20.0, 24)
    assert run["progress"]["max_generations"] == 60 + 100 + 60 + 40 + 50 + 80 + 40 + 30 + 30 + 40
    assert stored["start_values"] == {"K_trunk": 8.0, "theta_ref": 0.0, "G_HFL": 2.0}
    assert run["stage"] == 0 and [s["first_generation"] for s in run["stages"]] == [0] + [None] * 9
    # without a target speed given, the chain's faster stage keeps its own
    plain = client.post(
        "/api/runs", json={"template": "discover-run", "seed": 4}, headers=users.ana
    ).json()
    assert [s["target_speed"] for s in plain["stages"]] == [3.0] * 8 + [3.4, 3.0]
    # discover-walk: model revision 3 unless the request says another
    walk = client.post(
        "/api/runs", json={"template": "discover-walk", "seed": 4}, headers=users.ana
    ).json()
    assert walk["config"]["model"] == 3 and walk["sim"]["model"] == 3
    # its discovery stages keep their effort model; the run's effort is the others'
    torque = client.post(
        "/api/runs", json={"template": "discover-walk", "effort": "torque"}, headers=users.ana
    ).json()
    assert [s["effort"] for s in torque["stages"]] == ["activation"] * 8 + ["torque"] * 4
    assert [s["effort"] for s in walk["stages"]] == ["activation"] * 8 + ["metabolic"] * 4
    assert torque["config"]["effort"] == "torque" and walk["config"]["effort"] == "metabolic"
    other = client.post(
        "/api/runs", json={"template": "discover-walk", "model": 2}, headers=users.ana
    ).json()
    assert other["config"]["model"] == 2
    # a start and a preset given replace the template's
    other = client.post(
        "/api/runs",
        json={
            "template": "re-tune",
            "preset": "walk-1.5",
            "target_speed": 1.6,
            "warm_start": {"controller": "walk-1.5"},
        },
        headers=users.ana,
    ).json()
    assert other["preset"] == "walk-1.5" and other["config"]["warm_start"] == {
        "controller": "walk-1.5"
    }
    assert [s["target_speed"] for s in other["stages"]] == [1.6, 1.6]


def test_stages_given_take_their_own_values_then_the_runs(client, users) -> None:  # type: ignore[no-untyped-def]
    run = client.post(
        "/api/runs",
        json={
            "preset": "planar-walk-1.25",
            "popsize": 8,
            "duration": 2.0,
            "stages": [
                {"objective": "bootstrap", "popsize": 12},
                {"name": "last", "stagnation_generations": None, "generations": 5},
            ],
        },
        headers=users.ana,
    ).json()
    first, last = run["stages"]
    assert (first["name"], first["objective"], first["popsize"], first["duration"]) == (
        "planar bootstrap 2 s",
        "bootstrap",
        12,
        2.0,
    )
    assert first["generations"] == 100 and first["stagnation_generations"] == 30
    assert (last["name"], last["popsize"], last["generations"]) == ("last", 8, 5)
    assert last["stagnation_generations"] is None and last["objective"] == "paper"
    assert run["progress"]["max_generations"] == 105


def test_a_clone_changes_every_stage_or_takes_another_template(client, users) -> None:  # type: ignore[no-untyped-def]
    source = client.post(
        "/api/runs", json={"template": "re-tune", "seed": 3}, headers=users.ana
    ).json()
    same = client.post(f"/api/runs/{source['id']}/clone", json={}, headers=users.ana).json()
    assert same["stages"] == source["stages"] and same["config"]["template"] == "re-tune"
    faster = client.post(
        f"/api/runs/{source['id']}/clone",
        json={"target_speed": 1.5, "popsize": 8},
        headers=users.ana,
    ).json()
    assert [(s["target_speed"], s["popsize"], s["duration"]) for s in faster["stages"]] == [
        (1.5, 8, 10.0),
        (1.5, 8, 20.0),
    ]
    running = client.post(
        f"/api/runs/{source['id']}/clone", json={"preset": "run-3.0"}, headers=users.ana
    ).json()  # the new preset's target speed, in every stage
    assert [(s["target_speed"], s["duration"]) for s in running["stages"]] == [
        (3.0, 10.0),
        (3.0, 20.0),
    ]
    walk = client.post(
        f"/api/runs/{source['id']}/clone", json={"template": "discover-walk"}, headers=users.ana
    ).json()
    assert len(walk["stages"]) == 12 and walk["config"]["template"] == "discover-walk"
    # a clone on another preset: the stages on the run's body take the new preset's, the
    # planar stages of a 3D run stay planar
    walk = client.post(
        "/api/runs", json={"template": "discover-walk", "seed": 2}, headers=users.ana
    ).json()
    planar = client.post(
        f"/api/runs/{walk['id']}/clone", json={"preset": "planar-walk-1.25"}, headers=users.ana
    ).json()
    assert [s["planar"] for s in planar["stages"]] == [True] * 12
    assert planar["stages"][3]["name"] == "planar bootstrap 3 s, min. activation"
    running = client.post(
        f"/api/runs/{walk['id']}/clone", json={"preset": "run-3.0"}, headers=users.ana
    ).json()
    assert [s["planar"] for s in running["stages"]] == [True] * 3 + [False] * 9
    assert running["config"]["planar"] is False
    # another effort: the stages that had the run's take it, the discovery stages keep theirs
    torque = client.post(
        f"/api/runs/{walk['id']}/clone", json={"effort": "torque"}, headers=users.ana
    ).json()
    assert [s["effort"] for s in torque["stages"]] == ["activation"] * 8 + ["torque"] * 4


def test_bad_templates_and_stages_are_refused_naming_the_field(client, users, db) -> None:  # type: ignore[no-untyped-def]
    cases = [
        ({"template": "discover-fly"}, "template", "unknown template 'discover-fly'"),
        ({"template": 3}, "template", ""),
        ({}, "preset", "give a preset"),
        ({"preset": None}, "preset", "give a preset"),
        ({"preset": "walk-1.0", "stages": []}, "stages", ""),
        ({"preset": "walk-1.0", "stages": [{}] * 21}, "stages", ""),
        ({"preset": "walk-1.0", "stages": [{"duration": 0.1}]}, "stages.0.duration", ""),
        ({"preset": "walk-1.0", "stages": [{}, {"popsize": 1}]}, "stages.1.popsize", ""),
        (
            {"preset": "walk-1.0", "stages": [{"objective": "fastest"}]},
            "stages.0.objective",
            "expected one of paper, bootstrap, paced",
        ),
        (
            {"preset": "walk-1.0", "stages": [{"until": "forever"}]},
            "stages.0.until",
            "expected one of no_fall",
        ),
        ({"preset": "walk-1.0", "stages": [{"sigma0": float("inf")}]}, "stages.0.sigma0", ""),
        (
            {"preset": "walk-1.0", "stages": [{"effort": "laziness"}]},
            "stages.0.effort",
            "expected one of metabolic, activation, torque",
        ),
        ({"preset": "walk-1.0", "stages": ["paper"]}, "stages.0", ""),
        (
            {"preset": "walk-1.0", "stages": [{}, {"target_speed": 3.0}]},
            "stages.1.target_speed",
            "a walk run takes a target speed from 0.5 to 2.2 m/s, got 3",
        ),
        ({"template": "discover-walk", "target_speed": 4.0}, "stages.0.target_speed", "got 4"),
        ({"template": "discover-walk", "generations": 0}, "generations", ""),
        ({"preset": "walk-1.0", "stages": [{"name": "x" * 101}]}, "stages.0.name", ""),
        ({"preset": "walk-1.0", "stages": [{"planar": "sideways"}]}, "stages.0.planar", ""),
        (  # the model revision is the run's, for every stage
            {"preset": "walk-1.0", "stages": [{"model": 3}]},
            "stages.0.model",
            "Extra inputs",
        ),
        (
            {"preset": "walk-1.0", "stages": [{"planar": True}, {}, {"planar": True}]},
            "stages.2.planar",
            "a planar stage cannot follow a 3D one (stage 1 is 3D)",
        ),
        (  # the second stage takes the run's body, planar, after a 3D one
            {"preset": "planar-walk-1.25", "stages": [{"planar": False}, {}]},
            "stages.1.planar",
            "put the planar stages first",
        ),
        (
            {"template": "discover-walk", "free": ["c_d_cor", "a_hip"]},
            "free",
            "the planar model has none of these parameters",
        ),
        (  # revision 5's knee gains on a revision-4 run
            {"preset": "walk-1.25", "model": 4, "free": ["K_sp", "K_sp_knee"]},
            "free",
            "K_sp_knee is a parameter of model revision 5 on; this run is on revision 4",
        ),
    ]
    for body, field, reason in cases:
        content = json.dumps(body)  # allow_nan: Infinity, as some JSON encoders send it
        headers = {**users.ana, "Content-Type": "application/json"}
        response = client.post("/api/runs", content=content, headers=headers)
        assert response.status_code == 422, (body, response.text)
        errors = response.json()["errors"]
        assert field in [e["field"] for e in errors], (body, errors)
        assert reason in " ".join(e["reason"] for e in errors), (body, errors)
    assert runs_stored(db) == 0
