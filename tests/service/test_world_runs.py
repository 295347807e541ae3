"""A run's world as a run option: the pushes, slope, uneven ground and noise every stage is
optimized and recorded in. Stored checked, served by the catalogue, carried by every stage's
SimConfig, by a clone and by a template's stages; a run's candidates are judged and its best
recorded in it; a bad world is a 422 naming the field. The worker's own steps, run in this
process on a real database."""

from __future__ import annotations

import math
from typing import Any

import pytest
from sqlalchemy import select

from backend.models import Candidate
from backend.runs import pipeline
from catalogue import world as worlds

from .factories import evaluate_and_tell

runner = pytest.importorskip("worker.runner")
runsetup = pytest.importorskip("worker.runsetup")

pytestmark = pytest.mark.parametrize("database_url", ["sqlite"], indirect=True)

RUN = {"preset": "planar-walk-1.25", "popsize": 4, "generations": 2, "duration": 0.5, "seed": 3}
WORLD = {
    "pushes": [{"time": 0.2, "duration": 0.1, "force": [80, 0, 0]}],
    "slope_deg": 4,
    "terrain": {"roughness": 0.01},
    "sensor_noise": 0.01,
    "motor_noise": 0.02,
}
STORED = {
    "pushes": [
        {
            "time": 0.2,
            "duration": 0.1,
            "force": [80.0, 0.0, 0.0],
            "body": "torso",
            "frame": "heading",
        }
    ],
    "slope_deg": 4.0,
    "terrain": {"roughness": 0.01, "seed": 0},
    "sensor_noise": 0.01,
    "motor_noise": 0.02,
}


@pytest.fixture
def local(settings, monkeypatch):  # type: ignore[no-untyped-def]
    monkeypatch.setattr(
        runner, "_state", {"settings": settings.model_copy(update={"warm_up": False})}
    )


def create(client, users, **fields):  # type: ignore[no-untyped-def]
    return client.post("/api/runs", json={**RUN, **fields}, headers=users.ana)


def total(client, users) -> int:  # type: ignore[no-untyped-def]
    return int(client.get("/api/runs", headers=users.admin).json()["total"])


def sim_world(config: Any) -> dict[str, Any]:
    """A SimConfig's world fields."""
    return {
        "pushes": [p.to_dict() for p in config.pushes],
        "slope_deg": config.slope_deg,
        "terrain": (config.terrain_roughness, config.terrain_seed),
        "noise": (config.sensor_noise, config.motor_noise, config.noise_seed),
    }


def test_a_staged_run_is_optimized_and_recorded_in_its_world(client, users, db, local) -> None:  # type: ignore[no-untyped-def]
    from worker.optimize import evaluate_candidate

    stages = [{"duration": 0.4, "generations": 1}, {"duration": 0.5, "generations": 1}]
    world = {**WORLD, "terrain": {"roughness": 0.01, "seed": 5}, "noise_seed": 8}
    res = create(client, users, stages=stages, world=world)
    assert res.status_code == 201, res.text
    run = res.json()
    assert run["config"]["world"] == {
        **STORED,
        "terrain": {"roughness": 0.01, "seed": 5},
        "noise_seed": 8,
    }
    # the run's `sim` says it in the simulation's fields
    sim = run["sim"]
    assert sim["pushes"] == STORED["pushes"] and sim["slope_deg"] == 4.0
    assert (sim["terrain_roughness"], sim["terrain_seed"], sim["noise_seed"]) == (0.01, 5, 8)
    rid, config = run["id"], run["config"]

    # every stage's SimConfig carries the world, on its own duration
    setup = runsetup.run_setup(config)
    expected = {
        "pushes": STORED["pushes"],
        "slope_deg": 4.0,
        "terrain": (0.01, 5),
        "noise": (0.01, 0.02, 8),
    }
    assert [s.config.duration for s in setup.stages] == [0.4, 0.5]
    for stage in setup.stages:
        assert sim_world(stage.config) == expected
        assert stage.config_dict["pushes"] == STORED["pushes"]
        assert stage.config_dict["slope_deg"] == 4.0

    # its candidates are judged in it, stage after stage, and its best recorded in it
    assert runner.start_run(rid) == "started"
    for generation, outcome in ((0, "stage 1"), (1, "completed")):
        # the last evaluation tells its generation, in-process
        assert evaluate_and_tell(rid, generation, list(range(4))) == outcome
        with db.read() as session:
            assert pipeline.missing(session, rid, generation) == []  # all four evaluated
    with db.read() as session:
        rows = session.scalars(
            select(Candidate).where(Candidate.run_id == rid, Candidate.generation == 1)
        ).all()
        values, cost = dict(rows[0].values), rows[0].cost
    stage1 = setup.stage(1).config_dict
    assert evaluate_candidate(stage1, values).cost == cost
    flat = {k: v for k, v in stage1.items() if k not in runsetup.world_sim_fields(world)}
    assert evaluate_candidate(flat, values).cost != cost

    listed = client.get(f"/api/runs/{rid}/recordings", headers=users.ana).json()["items"]
    assert sorted(r["stage"] for r in listed) == [0, 1]
    for item in listed:
        document = client.get(
            f"/api/runs/{rid}/recordings/{item['generation']}", headers=users.ana
        ).json()
        recorded = document["world"]
        assert recorded["slope_deg"] == 4.0
        (push,) = recorded["pushes"]
        assert (push["time"], push["body"], push["frame"]) == (0.2, "torso", "heading")
        assert (push["start"], push["end"]) == pytest.approx((0.2, 0.3))
        assert push["force_world"] == [80.0, 0.0, 0.0]
        assert (recorded["terrain"]["roughness"], recorded["terrain"]["seed"]) == (0.01, 5)


def test_a_run_without_a_world_walks_on_the_level_unpushed_floor(client, users) -> None:  # type: ignore[no-untyped-def]
    for given in ({}, {"world": None}, {"world": {}}, {"world": {"pushes": []}}):
        res = create(client, users, **given)
        assert res.status_code == 201, res.text
        assert res.json()["config"]["world"] is None, given
        config = runsetup.run_setup(res.json()["config"]).config
        assert not config.perturbed
        assert "pushes" not in res.json()["sim"]


def test_a_clone_and_a_template_keep_the_world(client, users) -> None:  # type: ignore[no-untyped-def]
    source = create(client, users, world=WORLD).json()
    clone = client.post(f"/api/runs/{source['id']}/clone", json={}, headers=users.ana)
    assert clone.status_code == 201, clone.text
    assert clone.json()["config"]["world"] == STORED
    # a clone may change it, or drop it
    changed = client.post(
        f"/api/runs/{source['id']}/clone", json={"world": {"slope_deg": -3}}, headers=users.ana
    )
    assert changed.json()["config"]["world"] == {"slope_deg": -3.0}
    dropped = client.post(
        f"/api/runs/{source['id']}/clone", json={"world": None}, headers=users.ana
    )
    assert dropped.json()["config"]["world"] is None
    # a clone whose stages end before a push is refused like a new run
    short = client.post(
        f"/api/runs/{source['id']}/clone", json={"duration": 0.2}, headers=users.ana
    )
    assert short.status_code == 422, short.text
    assert short.json()["errors"][0]["field"] == "world.pushes.0.time"

    # a template's stages all run in the world
    res = client.post(
        "/api/runs",
        json={"template": "re-tune", "generations": 1, "world": {**WORLD, "slope_deg": 2}},
        headers=users.ana,
    )
    assert res.status_code == 201, res.text
    setup = runsetup.run_setup(res.json()["config"])
    assert len(setup.stages) == 2
    for stage in setup.stages:
        assert stage.config.slope_deg == 2.0 and len(stage.config.pushes) == 1


def test_a_robust_runs_worlds_are_drawn_on_its_world(client, users) -> None:  # type: ignore[no-untyped-def]
    from worker.optimize.robust import RobustSettings, worlds_of

    robust = {"k": 4, "mix": {"push_force_n": [40, 80], "slope_deg": 3}}
    res = create(client, users, world={**WORLD, "slope_deg": 10}, robust=robust)
    assert res.status_code == 201, res.text
    config = res.json()["config"]
    base = runsetup.run_setup(config).stage(0).config_dict
    drawn = worlds_of(base, RobustSettings.from_dict({**config["robust"], "seed": 3}), 0)
    assert drawn[0] == base  # the nominal world is the run's own
    for w in drawn[1:]:
        assert w["pushes"][0] == STORED["pushes"][0] and len(w["pushes"]) == 2
        assert 7.0 <= w["slope_deg"] <= 13.0 and w["slope_deg"] != 10.0
        assert (w["sensor_noise"], w["motor_noise"], w["terrain_roughness"]) == (0.01, 0.02, 0.01)
    # slopes drawn around the world's stay in the range
    res = create(client, users, world={"slope_deg": 15}, robust={"k": 2, "mix": {"slope_deg": 8}})
    assert res.status_code == 422, res.text
    (error,) = res.json()["errors"]
    assert error["field"] == "robust.mix.slope_deg" and "23°, beyond ±20°" in error["reason"]


PUSH = WORLD["pushes"][0]
NOWHERE = {"controller": "none-such"}


def push(**changes: Any) -> dict[str, Any]:
    return {"world": {"pushes": [dict(PUSH, **changes)]}}


BAD = [
    (push(time=-0.1), "world.pushes.0.time", "a push in the past"),
    (push(time=0.5), "world.pushes.0.time", "not before the end of the rollout (0.5 s)"),
    (
        {
            "world": {"pushes": [PUSH, dict(PUSH, time=0.45)]},
            "stages": [{"duration": 0.5, "generations": 1}, {"duration": 0.4, "generations": 1}],
        },
        "world.pushes.1.time",
        "not before the end of stage 1's rollout (0.4 s); a push must start within every stage's",
    ),
    (push(time=61), "world.pushes.0.time", "outside [0, 60]"),
    (push(time="soon"), "world.pushes.0.time", ""),
    (push(duration=0), "world.pushes.0.duration", "a push must last longer than 0 s, got 0"),
    (push(duration=-1), "world.pushes.0.duration", "longer than 0 s, got -1"),
    (push(duration=11), "world.pushes.0.duration", "outside [0.001, 10]"),
    (
        push(force=[4000, 4000, 0]),
        "world.pushes.0.force",
        "5656.85 N is more than 5000 N, the most a push may have",
    ),
    (push(force=[1, 2]), "world.pushes.0.force", "expected three numbers"),
    (push(body="tail"), "world.pushes.0.body", "unknown body 'tail'; choose one of pelvis, torso"),
    (push(frame="moon"), "world.pushes.0.frame", "unknown frame 'moon'"),
    (push(colour="red"), "world.pushes.0.colour", ""),
    ({"world": {"pushes": [PUSH] * 21}}, "world.pushes", "at most 20 pushes, got 21"),
    ({"world": {"slope_deg": 25}}, "world.slope_deg", "25 is outside [-20, 20]"),
    ({"world": {"slope_deg": -90}}, "world.slope_deg", "-90 is outside [-20, 20]"),
    (
        {"world": {"slope_deg": 5, "slope_start_m": -1}},
        "world.slope_start_m",
        "a slope cannot start behind the walker's start, got -1 m",
    ),
    ({"world": {"slope_deg": 5, "slope_start_m": 80}}, "world.slope_start_m", "outside [0, 50]"),
    ({"world": {"slope_start_m": 3}}, "world.slope_start_m", "needs a slope_deg"),
    ({"world": {"sensor_noise": -0.1}}, "world.sensor_noise", "a noise's SD cannot be negative"),
    ({"world": {"motor_noise": 2}}, "world.motor_noise", "2 is outside [0, 1]"),
    ({"world": {"noise_seed": -1}}, "world.noise_seed", "-1 is outside [0, 2147483647]"),
    ({"world": {"terrain": {"roughness": -0.01}}}, "world.terrain.roughness", "outside [0, 0.03]"),
    ({"world": {"terrain": {"roughness": 0.5}}}, "world.terrain.roughness", "outside [0, 0.03]"),
    ({"world": {"terrain": {"seed": 3}}}, "world.terrain.roughness", ""),
    ({"world": {"terrain": {"roughness": 0.01, "seed": -2}}}, "world.terrain.seed", "outside"),
    ({"world": {"gust": 1}}, "world.gust", ""),
    ({"world": [1]}, "world", ""),
    # a negative strength of a what-if body is refused the same way
    ({"body": {"strength": {"SOL": -0.5}}}, "body", "body.strength.SOL: -0.5 is outside"),
]


@pytest.mark.parametrize(
    ("fields", "field", "reason"), BAD, ids=[f"{b[1]}-{i}" for i, b in enumerate(BAD)]
)
def test_a_bad_world_is_a_422_naming_the_field(client, users, fields, field, reason) -> None:  # type: ignore[no-untyped-def]
    before = total(client, users)
    res = create(client, users, **fields)
    assert res.status_code == 422, res.text
    errors = res.json()["errors"]
    assert [e["field"] for e in errors] == [field], errors
    assert reason in errors[0]["reason"], errors
    assert total(client, users) == before


@pytest.mark.parametrize(
    "where", ["slope_deg", "sensor_noise", "time", "force"], ids=lambda w: f"nan in {w}"
)
def test_nan_in_a_world_is_a_422_naming_the_field(client, users, where) -> None:  # type: ignore[no-untyped-def]
    import json

    world: dict[str, Any] = {"pushes": [dict(PUSH)]}
    field = f"world.{where}"
    if where in ("time", "force"):
        world["pushes"][0][where] = math.nan if where == "time" else [math.nan, 0, 0]
        field = f"world.pushes.0.{where}" + (".0" if where == "force" else "")
    else:
        world[where] = math.nan
    body = json.dumps({**RUN, "world": world})  # NaN as JSON parsers write it
    assert "NaN" in body
    res = client.post(
        "/api/runs", content=body, headers={**users.ana, "Content-Type": "application/json"}
    )
    assert res.status_code == 422, res.text
    assert [e["field"] for e in res.json()["errors"]] == [field]


def test_the_catalogue_serves_the_worlds_ranges(client, users) -> None:  # type: ignore[no-untyped-def]
    served = client.get("/api/catalogue").json()["world"]
    assert {f["name"]: (f["minimum"], f["maximum"], f["integer"]) for f in served["fields"]} == (
        worlds.WORLD_RANGES
    )
    assert {f["name"]: (f["minimum"], f["maximum"], f["integer"]) for f in served["terrain"]} == (
        worlds.TERRAIN_RANGES
    )
    push = served["push"]
    for name, bounds in worlds.PUSH_RANGES.items():
        assert (push[name]["minimum"], push[name]["maximum"], push[name]["integer"]) == bounds
    assert push["max_force_n"] == worlds.MAX_PUSH_FORCE_N == 5000.0
    assert push["bodies"] == list(worlds.PUSH_BODIES) and push["default_body"] == "torso"
    assert [f["name"] for f in push["frames"]] == ["heading", "world"]
    assert all(f["label"] for f in [*served["fields"], *served["terrain"]])

    # every number is taken at its ends and refused past them, naming it
    def cases():  # type: ignore[no-untyped-def]
        for f in served["fields"]:
            # where a slope starts is given with a slope
            slope = {"slope_deg": 3.0} if f["name"] == "slope_start_m" else {}
            yield f, lambda v, n=f["name"], s=slope: {n: v, **s}, f"world.{f['name']}"
        for f in served["terrain"]:
            other = {"roughness": 0.0, "seed": 0}

            def terrain(v, f=f, other=other):  # type: ignore[no-untyped-def]
                return {"terrain": {**other, f["name"]: v}}

            yield f, terrain, f"world.terrain.{f['name']}"
        for name in ("time", "duration"):
            f = push[name]
            yield f, lambda v, n=name: {"pushes": [dict(PUSH, **{n: v})]}, f"world.pushes.0.{name}"
        yield (
            {"minimum": -push["max_force_n"], "maximum": push["max_force_n"]},
            lambda v: {"pushes": [dict(PUSH, force=[0, 0, v])]},
            "world.pushes.0.force",
        )

    checked = 0
    for f, world, path in cases():
        lo, hi = f["minimum"], f["maximum"]
        step = 1 if f.get("integer") else max(1e-4, 1e-3 * (hi - lo))
        as_value = int if f.get("integer") else float
        # a push starts before the end of the rollout: at the longest one's end it never would
        duration = 60.0 if path.endswith(".time") else 0.5
        ends = (lo, hi - step) if path.endswith(".time") else (lo, hi)
        for value in ends:
            res = create(
                client, users, duration=duration, world=world(as_value(value)), warm_start=NOWHERE
            )
            # taken: refused only for the controller that does not exist, checked last
            assert [e["field"] for e in res.json()["errors"]] == ["warm_start.controller"], (
                path,
                value,
                res.text,
            )
        for value in (lo - step, hi + step):
            res = create(client, users, duration=duration, world=world(as_value(value)))
            assert res.status_code == 422, (path, value)
            assert [e["field"] for e in res.json()["errors"]] == [path], (path, value, res.text)
        checked += 1
    assert checked == 5 + 2 + 2 + 1
