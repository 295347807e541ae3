"""GET /api/catalogue: the catalogue as the dashboard's form reads it, and the ranges it serves
are exactly the ones the API enforces (at each end: taken; just past it: a 422 naming the
field), so the form and the API cannot disagree (issue 15: the API took walk-1.25 at 3.0 m/s
while the form refused it)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

import catalogue
from backend.settings import Settings

from .conftest import SMALL_RUN


@pytest.fixture
def settings(tmp_path: Path, database_url: str) -> Settings:
    # every end of every range is submitted: more runs than the default rate allows a minute
    return Settings(
        _env_file=None,
        var_dir=tmp_path / "var",
        database_url=database_url,
        broker_url="filesystem://",
        run_create_rate="off",
    )


@pytest.fixture
def served(client) -> dict[str, Any]:  # type: ignore[no-untyped-def]
    res = client.get("/api/catalogue")  # no credential: the share page reads it too
    assert res.status_code == 200, res.text
    return res.json()


def post(client, headers, **fields):  # type: ignore[no-untyped-def]
    return client.post("/api/runs", json={**SMALL_RUN, **fields}, headers=headers)


def refused_field(res) -> list[str]:  # type: ignore[no-untyped-def]
    assert res.status_code == 422, res.text
    return [e["field"] for e in res.json()["errors"]]


def test_the_catalogue_is_served_as_the_package_holds_it(client, served) -> None:  # type: ignore[no-untyped-def]
    assert [p["name"] for p in served["presets"]] == list(catalogue.PRESETS)
    assert served["presets"] == client.get("/api/presets").json()["items"]
    assert served["default_preset"] in catalogue.PRESETS
    assert [(g["name"], g["target_speed"]) for g in served["gaits"]] == [
        (g.name, {"minimum": g.speed_min, "maximum": g.speed_max}) for g in catalogue.GAIT_CHOICES
    ]
    assert [e["name"] for e in served["efforts"]] == list(catalogue.EFFORTS)
    assert [o["name"] for o in served["objectives"]] == list(catalogue.OBJECTIVES)
    assert all(c["label"] and c["description"] for c in served["efforts"] + served["objectives"])
    assert served["default_objective"] == "paper" and served["default_effort"] == "metabolic"
    assert set(served["run_options"]) == set(catalogue.RUN_OPTIONS)
    assert served["terminal_states"] == ["COMPLETED", "CANCELLED", "FAILED"]
    assert served["run_states"][0] == "QUEUED"


def test_every_model_revision_is_offered_and_taken(client, users, served) -> None:  # type: ignore[no-untyped-def]
    from catalogue.bodies import DEFAULT_MODEL, MODELS

    assert [m["revision"] for m in served["models"]] == list(MODELS)
    assert all(m["label"] and m["description"] for m in served["models"])
    assert served["default_model"] == DEFAULT_MODEL
    for revision in MODELS:
        res = post(client, users.ana, model=revision)
        assert res.status_code == 201, res.text
        assert res.json()["config"]["model"] == revision
    assert refused_field(post(client, users.ana, model=max(MODELS) + 1)) == ["model"]


def test_every_run_option_is_taken_at_its_ends_and_refused_past_them(client, users, served) -> None:  # type: ignore[no-untyped-def]
    for name, o in served["run_options"].items():
        if name == "target_speed":
            continue  # per gait, below
        lo, hi = o["minimum"], o["maximum"]
        step = 1 if o["integer"] else max(1e-3, 1e-3 * (hi - lo))
        first = lo + step if o["exclusive_minimum"] else lo
        for value in (first, hi):
            res = post(client, users.ana, **{name: int(value) if o["integer"] else value})
            assert res.status_code == 201, (name, value, res.text)
            assert res.json()["config"][name] == value, name
        for value in (lo if o["exclusive_minimum"] else lo - step, hi + step):
            assert name in refused_field(post(client, users.ana, **{name: value})), (name, value)
        if o["integer"]:
            assert name in refused_field(post(client, users.ana, **{name: lo + 0.5})), name


def test_each_gait_takes_its_own_target_speeds(client, users, served) -> None:  # type: ignore[no-untyped-def]
    for gait in served["gaits"]:
        preset = next(p["name"] for p in served["presets"] if p["gait"] == gait["name"])
        lo, hi = gait["target_speed"]["minimum"], gait["target_speed"]["maximum"]
        for value in (lo, hi):
            res = post(client, users.ana, preset=preset, target_speed=value)
            assert res.status_code == 201, (preset, value, res.text)
            assert res.json()["sim"]["target_speed"] == value
        for value in (lo - 0.01, hi + 0.01):
            fields = refused_field(post(client, users.ana, preset=preset, target_speed=value))
            assert fields == ["target_speed"], (preset, value)
    # the case: a walk at a running speed, and the gait changed without the speed
    assert refused_field(post(client, users.ana, preset="walk-1.25", target_speed=3.0)) == [
        "target_speed"
    ]
    res = post(client, users.ana, preset="walk-1.25", target_speed=3.0)
    assert res.json()["errors"][0]["reason"] == (
        "a walk run takes a target speed from 0.5 to 2.2 m/s, got 3"
    )
    assert refused_field(post(client, users.ana, preset="run-3.0", gait="walk")) == ["target_speed"]
    assert post(
        client, users.ana, preset="walk-1.25", gait="run", target_speed=3.0
    ).status_code == (201)


def test_a_clone_is_held_to_the_same_ranges(client, users) -> None:  # type: ignore[no-untyped-def]
    walk = post(client, users.ana, preset="walk-1.25").json()
    res = client.post(
        f"/api/runs/{walk['id']}/clone", json={"target_speed": 3.0}, headers=users.ana
    )
    assert refused_field(res) == ["target_speed"]
    res = client.post(
        f"/api/runs/{walk['id']}/clone", json={"preset": "run-3.0"}, headers=users.ana
    )
    assert res.status_code == 201 and res.json()["sim"]["target_speed"] == 3.0


def test_a_field_left_out_takes_the_served_default(client, users, served) -> None:  # type: ignore[no-untyped-def]
    run = client.post("/api/runs", json={"preset": "planar-walk-1.25"}, headers=users.ana).json()
    for name, o in served["run_options"].items():
        if o["default"] is not None:
            assert run["config"][name] == o["default"], name
    assert run["config"]["objective"] == served["default_objective"]
    preset = next(p for p in served["presets"] if p["name"] == "planar-walk-1.25")
    assert run["sim"]["duration"] == preset["duration"]
    assert run["sim"]["target_speed"] == preset["target_speed"]


NO_CONTROLLER = {"controller": "no-such-controller"}


def reason(res) -> str:  # type: ignore[no-untyped-def]
    assert res.status_code == 422, res.text
    (error,) = res.json()["errors"]
    return str(error["reason"])


def test_the_body_and_robust_ranges_are_the_packages(served) -> None:  # type: ignore[no-untyped-def]
    from catalogue import bodies, perturbations

    body = served["body"]
    assert {f["name"]: (f["minimum"], f["maximum"]) for f in body["fields"]} == {
        k: v for k, v in bodies.BODY_FIELDS.items() if v is not None
    }
    assert body["strength"] == {"minimum": bodies.MIN_STRENGTH, "maximum": bodies.MAX_STRENGTH}
    assert [m["name"] for m in body["muscles"]] == list(bodies.MUSCLE_NAMES)
    assert {g["name"]: g["muscles"] for g in body["groups"]} == {
        k: list(v) for k, v in bodies.MUSCLE_GROUPS.items()
    }
    robust = served["robust"]
    assert (robust["k"]["minimum"], robust["k"]["maximum"]) == (1, perturbations.MAX_ROBUST_K)
    assert {m["name"]: (m["minimum"], m["maximum"]) for m in robust["mix"]} == (
        perturbations.MIX_RANGES
    )
    assert robust["push_directions"] == list(perturbations.PUSH_DIRECTIONS)
    assert all(f["label"] for f in body["fields"] + robust["mix"])


def test_every_body_and_mix_number_is_taken_at_its_ends_and_refused_past_them(
    client, users, served
) -> None:  # type: ignore[no-untyped-def]
    def cases():  # type: ignore[no-untyped-def]
        for f in served["body"]["fields"]:
            yield f, lambda v, n=f["name"]: {"body": {n: v}}, f"body.{f['name']}"
        s = served["body"]["strength"]
        strength = {"name": "strength", "shape": "number", **s}
        yield strength, lambda v: {"body": {"strength": {"SOL_l": v}}}, "body.strength.SOL_l"
        for f in served["robust"]["mix"]:

            def mix(v, f=f):  # type: ignore[no-untyped-def]
                value = {"pair": [v, v], "list": [v]}.get(f["shape"], v)
                return {"robust": {"k": 2, "mix": {f["name"]: value}}}

            yield f, mix, f"robust.mix.{f['name']}"
        for name in ("k", "quantile"):
            f = served["robust"][name]
            yield f, lambda v, n=name: {"robust": {"k": 2, n: v}}, f"robust.{name}"

    checked = 0
    for f, fields, path in cases():
        lo, hi = f["minimum"], f["maximum"]
        step = 1 if f.get("integer") else max(1e-4, 1e-3 * (hi - lo))
        as_value = int if f.get("integer") else float
        for value in (lo, hi):
            # taken: refused only for the controller that does not exist, checked last
            res = post(client, users.ana, **fields(as_value(value)), warm_start=NO_CONTROLLER)
            assert refused_field(res) == ["warm_start.controller"], (path, value)
        for value in (lo - step, hi + step):
            assert reason(post(client, users.ana, **fields(as_value(value)))).startswith(path), (
                path,
                value,
            )
        checked += 1
    assert checked == 4 + 1 + 9 + 2
