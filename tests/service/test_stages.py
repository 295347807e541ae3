"""Staged runs, driven by the worker's own steps in this process on a real database: each
stage warm-started from the previous one's best, its generations persisted with their stage,
a stage's stop rule, and pause, resume and cancel across a stage boundary. (Real workers,
SIGKILL at a boundary, backup and share: test_stages_e2e.py.)"""

from __future__ import annotations

import csv
import io

import numpy as np
import pytest
from sqlalchemy import select
from sqlalchemy.orm.attributes import set_committed_value

from backend.models import Candidate, Event, Generation, Run
from backend.runs import pipeline
from backend.runs.state import StageError, enter_stage
from catalogue import THREE_D_ONLY
from worker.runsetup import run_setup

from .factories import evaluate_and_tell as evaluate

runner = pytest.importorskip("worker.runner")
runsetup = pytest.importorskip("worker.runsetup")

pytestmark = pytest.mark.parametrize("database_url", ["sqlite"], indirect=True)

# two short stages on the planar walker: the paper's objective over 0.3 s, then the paced one
# over 0.5 s at another speed, with another population and σ₀
STAGED = {
    "preset": "planar-walk-1.25",
    "seed": 5,
    "stages": [
        {"name": "short", "duration": 0.3, "popsize": 4, "sigma0": 0.3, "generations": 2},
        {
            "name": "long",
            "objective": "paced",
            "duration": 0.5,
            "target_speed": 1.1,
            "popsize": 6,
            "sigma0": 0.1,
            "generations": 2,
        },
    ],
}


@pytest.fixture
def local(settings, monkeypatch):  # type: ignore[no-untyped-def]
    """The worker's steps in this process, on the test's database."""
    monkeypatch.setattr(
        runner, "_state", {"settings": settings.model_copy(update={"warm_up": False})}
    )


def submit(client, users, body):  # type: ignore[no-untyped-def]
    response = client.post("/api/runs", json=body, headers=users.ana)
    assert response.status_code == 201, response.text
    return response.json()["id"]


def step(db, rid: int) -> str | None:  # type: ignore[no-untyped-def]
    """Evaluate the run's current generation, which its last evaluation tells (what the tasks
    do); the tell's outcome."""
    with db.read() as session:
        generation = session.get(Run, rid).generation
        missing = pipeline.missing(session, rid, generation)
    return evaluate(rid, generation, missing)


def drive(db, rid: int, limit: int = 20) -> list[str]:  # type: ignore[no-untyped-def]
    outcomes = []
    for _ in range(limit):
        with db.read() as session:
            state = session.get(Run, rid).state
        if state != "RUNNING":
            break
        outcomes.append(step(db, rid))
    return outcomes


def generation_rows(db, rid: int) -> list[Generation]:  # type: ignore[no-untyped-def]
    with db.read() as session:
        return list(
            session.scalars(
                select(Generation).where(Generation.run_id == rid).order_by(Generation.index)
            )
        )


def events(db, rid: int) -> list[tuple[str, dict]]:  # type: ignore[no-untyped-def]
    with db.read() as session:
        rows = session.scalars(select(Event).where(Event.run_id == rid).order_by(Event.seq))
        return [(e.kind, e.payload) for e in rows]


def test_each_stage_starts_at_the_previous_stages_best(client, users, db, local) -> None:  # type: ignore[no-untyped-def]
    from worker.optimize import Optimization

    rid = submit(client, users, STAGED)
    assert runner.start_run(rid) == "started"
    assert step(db, rid) == "told"
    # the generation that ends stage 0 stores stage 1's fresh CMA-ES as checkpoint 2
    assert step(db, rid) == "stage 1"
    with db.read() as session:
        run = session.get(Run, rid)
        assert (run.stage, run.stage_starts, run.generation, run.state) == (1, [0, 2], 2, "RUNNING")
        blob = pipeline.checkpoint(session, rid, 2)
        stage0_best = dict(run.best_values)
        first = pipeline.candidates(session, rid, 2)
    setup = runsetup.run_setup(dict(run.config))
    opt = Optimization.restore(blob, space=setup.space)
    # its mean is stage 0's best, its step size the stage's σ₀, its settings the stage's
    assert np.allclose(opt.mean_z, setup.space.to_normalized(stage0_best))
    assert opt.sigma == pytest.approx(0.1)
    assert (opt.settings.popsize, opt.settings.max_generations, opt.settings.seed) == (6, 2, 6)
    assert opt.metadata["stage"] == 1 and opt.generation == 0
    assert opt.config["duration"] == 0.5 and opt.config["objective"] == "paced"
    assert opt.config["target_speed"] == 1.1
    assert len(first) == 6
    assert drive(db, rid) == ["told", "completed"]
    rows = generation_rows(db, rid)
    assert [(g.index, g.stage) for g in rows] == [(0, 0), (1, 0), (2, 1), (3, 1)]
    with db.read() as session:
        candidates = session.scalars(select(Candidate).where(Candidate.run_id == rid)).all()
        final = session.get(Run, rid)
    # each stage's candidates ran under its own configuration
    for c in candidates:
        stage = 0 if c.generation < 2 else 1
        assert c.metrics["duration_s"] == pytest.approx([0.3, 0.5][stage]), c.metrics
        assert ("progress" in c.breakdown) == (stage == 1)  # the paced objective's own term
    assert [sum(c.generation == g for c in candidates) for g in range(4)] == [4, 4, 6, 6]
    # the run's best is its last stage's (costs of different stages do not compare)
    assert final.state == "COMPLETED" and final.best_generation in (2, 3)
    assert final.best_cost == min(g.best_cost for g in rows[2:])
    kinds = [(k, p.get("generation"), p.get("stage")) for k, p in events(db, rid)]
    boundary = kinds.index(("stage", 2, 1))
    # the ending stage's best is recorded with its last generation, before the next begins
    assert kinds[boundary - 1][0] == "recording" and kinds[boundary - 1][1] in (0, 1)
    assert kinds[boundary - 2][0] == "generation"
    # the API reports the stages and where each began
    body = client.get(f"/api/runs/{rid}", headers=users.ana).json()
    assert body["stage"] == 1
    assert [(s["name"], s["first_generation"]) for s in body["stages"]] == [
        ("short", 0),
        ("long", 2),
    ]
    history = client.get(f"/api/runs/{rid}/generations", headers=users.ana).json()["items"]
    assert [g["stage"] for g in history] == [0, 0, 1, 1]
    assert body["progress"]["max_generations"] == 4 and body["progress"]["fraction"] == 1.0
    exported = client.get(f"/api/runs/{rid}/export?format=csv", headers=users.ana).text
    assert [row["stage"] for row in csv.DictReader(io.StringIO(exported))] == ["0", "0", "1", "1"]


def test_a_stop_rule_ends_a_stage_early(client, users, db, local) -> None:  # type: ignore[no-untyped-def]
    # the shipped planar walker walks on over 0.3 s at once: the no_fall rule ends stage 0
    # after its first generation of five
    body = {
        "preset": "planar-walk-1.25",
        "seed": 2,
        "warm_start": {"controller": "planar-walk-1.25"},
        "stages": [
            {
                "objective": "bootstrap",
                "duration": 0.3,
                "popsize": 4,
                "generations": 5,
                "until": "no_fall",
            },
            {"duration": 0.3, "popsize": 4, "generations": 1},
        ],
    }
    rid = submit(client, users, body)
    runner.start_run(rid)
    assert drive(db, rid) == ["stage 1", "completed"]
    assert [(g.index, g.stage) for g in generation_rows(db, rid)] == [(0, 0), (1, 1)]
    stage_events = [p for k, p in events(db, rid) if k == "stage"]
    assert stage_events == [
        {
            "run_id": rid,
            "stage": 1,
            "previous": 0,
            "name": "planar paper 0.3 s",
            "generation": 1,
            "reason": "no_fall",
        }
    ]


def test_pause_at_a_stage_boundary_then_resume_and_cancel(client, users, db, local) -> None:  # type: ignore[no-untyped-def]
    rid = submit(client, users, {**STAGED, "stages": [*STAGED["stages"], {"generations": 3}]})
    runner.start_run(rid)
    assert step(db, rid) == "told"
    with db.read() as session:
        missing = pipeline.missing(session, rid, 1)
    assert evaluate(rid, 1, missing[:-1]) is None
    # paused while the stage's last generation is in flight: it is told, the run enters the
    # next stage, paused, and nothing of that stage is evaluated until it is resumed
    assert client.post(f"/api/runs/{rid}/pause", headers=users.ana).json()["state"] == "PAUSED"
    assert evaluate(rid, 1, missing[-1:]) == "stage 1"
    with db.read() as session:
        run = session.get(Run, rid)
        assert (run.state, run.stage, run.generation) == ("PAUSED", 1, 2)
        assert not pipeline.has_candidates(session, rid, 2)
        assert pipeline.has_checkpoint(session, rid, 2)
    assert client.post(f"/api/runs/{rid}/resume", headers=users.ana).json()["state"] == "RUNNING"
    assert runner.advance(rid) == "dispatched"  # what the resume message does
    with db.read() as session:
        assert len(pipeline.candidates(session, rid, 2)) == 6  # stage 1's population
    assert [step(db, rid), step(db, rid), step(db, rid)] == ["told", "stage 2", "told"]
    # the best of stage 2 is not recorded yet: CANCELLING until the recording step ends it
    cancelled = client.post(f"/api/runs/{rid}/cancel", headers=users.ana).json()
    assert cancelled["state"] == "CANCELLING"
    assert drive(db, rid) == []
    best = cancelled["best_generation"]
    assert runner.record_best(rid, best) == f"cancelled, recorded {best}"  # its RECORD message
    rows = generation_rows(db, rid)
    assert [(g.index, g.stage) for g in rows] == [(0, 0), (1, 0), (2, 1), (3, 1), (4, 2)]
    states = [p["state"] for k, p in events(db, rid) if k == "state"]
    assert states == ["RUNNING", "PAUSED", "RUNNING", "CANCELLING", "CANCELLED"]
    kinds = [(k, p.get("state") or p.get("generation")) for k, p in events(db, rid)][-3:]
    assert kinds == [("state", "CANCELLING"), ("recording", best), ("state", "CANCELLED")]
    body = client.get(f"/api/runs/{rid}", headers=users.ana).json()
    assert body["stage"] == 2 and [s["first_generation"] for s in body["stages"]] == [0, 2, 4]


def test_a_stage_is_entered_once_and_only_the_next(client, users, db, local) -> None:  # type: ignore[no-untyped-def]
    rid = submit(client, users, STAGED)
    runner.start_run(rid)
    with db.write() as session:
        run = pipeline.lock_run(session, rid)
        with pytest.raises(StageError, match="from stage 0"):
            enter_stage(session, run, 2, 5, name="x", reason="test")
        enter_stage(session, run, 1, 2, name="long", reason="max_generations")
    with db.write() as session:
        stale = session.get(Run, rid)
        # a writer that read the run before the stage changed
        set_committed_value(stale, "stage", 0)
        set_committed_value(stale, "stage_starts", [0])
        with pytest.raises(StageError, match="in stage 1"):
            enter_stage(session, stale, 1, 2, name="long", reason="again")
    with db.read() as session:
        run = session.get(Run, rid)
        assert (run.stage, run.stage_starts) == (1, [0, 2])
        assert pipeline.stage_of(run, 0) == 0 and pipeline.stage_of(run, 1) == 0
        assert pipeline.stage_of(run, 2) == 1 and pipeline.stage_of(run, 9) == 1
    assert [p["stage"] for k, p in events(db, rid) if k == "stage"] == [1]
    client.post(f"/api/runs/{rid}/cancel", headers=users.ana)
    with db.write() as session:
        run = pipeline.lock_run(session, rid)
        with pytest.raises(StageError, match="CANCELLED"):
            enter_stage(session, run, 2, 4, name="x", reason="test")


def test_a_run_without_stages_is_one_stage_as_before(client, users, db, local) -> None:  # type: ignore[no-untyped-def]
    rid = submit(
        client,
        users,
        {"preset": "planar-walk-1.25", "popsize": 4, "generations": 2, "duration": 0.3, "seed": 1},
    )
    with db.read() as session:
        config = dict(session.get(Run, rid).config)
    assert config["stages"] is None and config["template"] is None
    setup = runsetup.run_setup(config)
    assert len(setup.stages) == 1 and setup.stage(0).settings == setup.settings
    assert setup.settings.seed == 1 and setup.settings.max_generations == 2
    runner.start_run(rid)
    assert drive(db, rid) == ["told", "completed"]
    assert [(g.index, g.stage) for g in generation_rows(db, rid)] == [(0, 0), (1, 0)]
    assert not [k for k, _ in events(db, rid) if k == "stage"]
    body = client.get(f"/api/runs/{rid}", headers=users.ana).json()
    assert body["stage"] == 0 and len(body["stages"]) == 1
    assert body["stages"][0] | {"index": 0} == {
        "name": "planar paper 0.3 s",
        "objective": "paper",
        "effort": "metabolic",
        "duration": 0.3,
        "target_speed": 1.25,
        "planar": True,
        "popsize": 4,
        "sigma0": 0.3,
        "generations": 2,
        "tolfun": 1e-6,
        "stagnation_generations": 30,
        "until": None,
        "index": 0,
        "first_generation": 0,
    }


def test_a_template_runs_through_every_stage(client, users, db, local) -> None:  # type: ignore[no-untyped-def]
    # discover-walk: the planar stages, then the 3D ones, on model revision 3, shrunk by run
    # fields that apply to every stage
    rid = submit(
        client,
        users,
        {"template": "discover-walk", "popsize": 4, "generations": 1, "duration": 0.3, "seed": 1},
    )
    runner.start_run(rid)
    with db.read() as session:
        first = pipeline.candidates(session, rid, 0)
    assert len(first) == 4 and not pipeline.stage_of(session.get(Run, rid), 0)
    with db.read() as session:
        start = dict(session.get(Run, rid).config["start_values"])
    # the template's start: the supplement's values with the chains' three changes
    assert start == {"K_trunk": 8.0, "theta_ref": 0.0, "G_HFL": 2.0}
    assert drive(db, rid) == [f"stage {k}" for k in range(1, 12)] + ["completed"]
    assert [(g.index, g.stage) for g in generation_rows(db, rid)] == [(i, i) for i in range(12)]
    stage_events = [p for k, p in events(db, rid) if k == "stage"]
    # the stages' names follow the duration the run gave them all, and say which are planar
    # and which have an effort model of their own
    act = ", min. activation"
    assert [(p["name"], p["reason"]) for p in stage_events] == [
        (name, "max_generations")
        for name in (
            "planar bootstrap 0.3 s" + act,
            "planar paper 0.3 s" + act,
            "bootstrap 0.3 s" + act,
            "bootstrap 0.3 s" + act,
            "paper 0.3 s" + act,
            "paper 0.3 s" + act,
            "paced 0.3 s" + act,
            "paper 0.3 s",
            "paced 0.3 s",
            "paced 0.3 s",
            "paced 0.3 s",
        )
    ]
    with db.read() as session:
        rows = session.scalars(select(Candidate).where(Candidate.run_id == rid)).all()
        run = session.get(Run, rid)
    # each stage's objective: bootstrap (no head term), paper (no progress term), paced (both)
    terms = {
        g: {
            (("head" in c.breakdown), ("progress" in c.breakdown))
            for c in rows
            if c.generation == g
        }
        for g in range(12)
    }
    bootstrap, paper, paced = {(False, True)}, {(True, False)}, {(True, True)}
    assert terms == dict(
        enumerate(
            [bootstrap, bootstrap, paper, bootstrap, bootstrap, paper, paper, paced]
            + [paper, paced, paced, paced]
        )
    )
    # the discovery under min. activation, then the run's effort: each stage's rollouts are
    # simulated (and charged) under its own
    setup = run_setup(dict(run.config))
    assert [setup.stage(k).config.effort for k in range(12)] == ["activation"] * 8 + [
        "metabolic"
    ] * 4
    # the first three stages on the planar model (its parameters only), then the 3D one
    for c in rows:
        assert bool(THREE_D_ONLY & set(c.values)) == (c.generation >= 3), c.generation
    assert {c.metrics["duration_s"] for c in rows} == {0.3}  # the run's duration, every stage
    assert run.state == "COMPLETED" and run.stage == 11 and run.stage_starts == list(range(12))
    assert run.config["model"] == 3 and run.sim["planar"] is False
    # each stage's best was recorded when it ended (the latest kept)
    recorded = [p["generation"] for k, p in events(db, rid) if k == "recording"]
    assert recorded == list(range(12))


# a planar stage, then a 3D one, on model revision 3; the start sets a 3D-only parameter
PLANAR_THEN_3D = {
    "preset": "walk-1.25",
    "seed": 5,
    "model": 3,
    "warm_start": {"values": {"K_trunk": 8.0, "c_d_cor": 0.5}},
    "stages": [
        {"planar": True, "duration": 0.3, "popsize": 4, "sigma0": 0.3, "generations": 2},
        {"objective": "paced", "duration": 0.3, "popsize": 6, "sigma0": 0.1, "generations": 2},
    ],
}


def test_a_planar_stage_hands_on_to_a_3d_stage_by_name(client, users, db, local) -> None:  # type: ignore[no-untyped-def]
    from catalogue.parameters import fill_inherited
    from worker.optimize import Optimization
    from worker.optimize.engine import CheckpointError
    from worker.sim import param_space

    rid = submit(client, users, PLANAR_THEN_3D)
    body = client.get(f"/api/runs/{rid}", headers=users.ana).json()
    assert [(s["name"], s["planar"]) for s in body["stages"]] == [
        ("planar paper 0.3 s", True),
        ("paced 0.3 s", False),
    ]
    assert body["sim"]["planar"] is False and body["config"]["model"] == 3
    assert runner.start_run(rid) == "started"
    with db.read() as session:
        run = session.get(Run, rid)
        mjcf = run.model_mjcf
    assert "hip_adduction" in mjcf  # the run's model is its result's: 3D
    assert [step(db, rid), step(db, rid)] == ["told", "stage 1"]
    with db.read() as session:
        run = session.get(Run, rid)
        planar_best = dict(run.best_values)
        config = dict(run.config)
        blob = pipeline.checkpoint(session, rid, 2)
        first = pipeline.candidates(session, rid, 2)
    setup = runsetup.run_setup(config)
    planar_space, space = setup.stage(0).space, setup.stage(1).space
    assert planar_space.names == param_space(setup.stage(0).config).names
    assert not THREE_D_ONLY & set(planar_best) and set(space.names) >= THREE_D_ONLY
    # stage 1's CMA-ES is on the 3D space: its mean is the planar best by name, the 3D-only
    # parameters at the run's start values (given: c_d_cor) or else the initial ones
    opt = runner.restore(config, blob, 1)
    # (a later revision's parameters the best does not carry take those they inherit from)
    start = fill_inherited({**space.initial, "c_d_cor": 0.5, **planar_best}, planar_best)
    # (the start, as CMA-ES keeps it; its mean is the start in pycma's bounded coordinates)
    assert opt.base_values == pytest.approx(start)
    assert opt.to_values(opt.mean_z)["c_d_cor"] == pytest.approx(0.5)
    assert opt.base_values["c_d_cor"] == 0.5 and opt.base_values["a_hip"] == space.initial["a_hip"]
    assert opt.sigma == pytest.approx(0.1) and opt.config["planar"] is False
    assert opt.config["model"] == 3 and opt.settings.popsize == 6
    with pytest.raises(CheckpointError, match="free parameters differ"):
        Optimization.restore(blob, space=planar_space)  # a checkpoint is its stage's
    assert len(first) == 6 and all(set(c.values) >= THREE_D_ONLY for c in first)
    assert drive(db, rid) == ["told", "completed"]
    rows = generation_rows(db, rid)
    assert [(g.index, g.stage) for g in rows] == [(0, 0), (1, 0), (2, 1), (3, 1)]
    kinds = [(k, p.get("generation")) for k, p in events(db, rid)]
    # the planar stage's best was recorded (on its own body) before the 3D stage began
    assert kinds[kinds.index(("stage", 2)) - 1][0] == "recording"


def test_pause_resume_and_recovery_across_a_planar_to_3d_boundary(client, users, db, local) -> None:  # type: ignore[no-untyped-def]
    rid = submit(client, users, PLANAR_THEN_3D)
    runner.start_run(rid)
    assert step(db, rid) == "told"
    with db.read() as session:
        missing = pipeline.missing(session, rid, 1)
    assert evaluate(rid, 1, missing[:-1]) is None
    # paused while the planar stage's last generation is in flight: its last evaluation tells
    # it, and the run enters the 3D stage paused, with its checkpoint and no candidates
    assert client.post(f"/api/runs/{rid}/pause", headers=users.ana).json()["state"] == "PAUSED"
    assert evaluate(rid, 1, missing[-1:]) == "stage 1"
    with db.read() as session:
        run = session.get(Run, rid)
        assert (run.state, run.stage, run.generation) == ("PAUSED", 1, 2)
        assert not pipeline.has_candidates(session, rid, 2)
    assert client.post(f"/api/runs/{rid}/resume", headers=users.ana).json()["state"] == "RUNNING"
    # what the resume message does: the 3D stage's checkpoint restored on the 3D space
    assert runner.advance(rid) == "dispatched"
    with db.read() as session:
        population = pipeline.candidates(session, rid, 2)
    assert len(population) == 6 and all(set(c.values) >= THREE_D_ONLY for c in population)
    # a worker lost after evaluating part of the 3D stage's first generation: the watchdog's
    # re-drive sends the rest, and the tell restores the 3D checkpoint
    runner.evaluate(rid, 2, [0, 1])
    assert runner.advance(rid, redispatch_missing=True) == "re-dispatched 4"
    with db.read() as session:
        missing = pipeline.missing(session, rid, 2)
    assert evaluate(rid, 2, missing) == "told"  # the tell restores the 3D checkpoint
    assert drive(db, rid) == ["completed"]
    rows = generation_rows(db, rid)
    assert [(g.index, g.stage) for g in rows] == [(0, 0), (1, 0), (2, 1), (3, 1)]
    states = [p["state"] for k, p in events(db, rid) if k == "state"]
    assert states == ["RUNNING", "PAUSED", "RUNNING", "COMPLETED"]
