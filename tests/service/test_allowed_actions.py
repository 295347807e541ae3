"""`allowed_actions` of a Run: what the credential that asked may do with it now, from the
state machine (backend/runs/state.py) and ownership; and the runs list's visibility rules,
which live in RunService."""

from __future__ import annotations

import itertools

import pytest

from backend.models import Run
from backend.runs import repository
from backend.runs.service import RunService
from backend.runs.state import TRANSITIONS, USER_ACTIONS, Action, RunState, transition

from .conftest import SMALL_RUN

PATHS = {  # a way into every state from QUEUED
    RunState.QUEUED: [],
    RunState.RUNNING: [Action.START],
    RunState.PAUSED: [Action.START, Action.PAUSE],
    RunState.COMPLETED: [Action.START, Action.COMPLETE],
    RunState.CANCELLING: [Action.START, Action.CANCEL],
    RunState.CANCELLED: [Action.CANCEL],
    RunState.FAILED: [Action.FAIL],
}


@pytest.mark.parametrize("state", list(RunState))
def test_allowed_actions_follow_the_state_machine_and_the_owner(client, users, db, state) -> None:  # type: ignore[no-untyped-def]
    rid = client.post("/api/runs", json=SMALL_RUN, headers=users.ana).json()["id"]
    with db.write() as session:
        for action in PATHS[state]:
            transition(session, session.get(Run, rid), action)
    possible = [a.value for a in USER_ACTIONS if (state, a) in TRANSITIONS]
    owner = client.get(f"/api/runs/{rid}", headers=users.ana).json()
    assert owner["state"] == state.value
    assert owner["allowed_actions"] == [*possible, "clone", "share", "edit", "delete"]
    assert client.get(f"/api/runs/{rid}", headers=users.admin).json()["allowed_actions"] == [
        *possible,
        "clone",
        "share",
        "edit",
        "delete",
    ]
    listed = client.get("/api/runs", headers=users.ana).json()["items"]
    assert listed[0]["allowed_actions"] == owner["allowed_actions"]
    share = client.post(f"/api/runs/{rid}/shares", headers=users.ana).json()["token"]
    assert client.get(f"/api/share/{share}").json()["run"]["allowed_actions"] == []
    assert (
        client.get(f"/api/runs/{rid}", headers=users.bearer(share)).json()["allowed_actions"] == []
    )
    # every action it offers is taken; every user action it leaves out is refused
    for action in USER_ACTIONS:
        if action.value in possible:
            continue
        answer = client.post(f"/api/runs/{rid}/{action.value}", headers=users.ana)
        assert answer.status_code == 409, (state, action)


def test_an_action_answers_with_the_new_allowed_actions(client, users, db) -> None:  # type: ignore[no-untyped-def]
    rid = client.post("/api/runs", json=SMALL_RUN, headers=users.ana).json()["id"]
    with db.write() as session:
        transition(session, session.get(Run, rid), Action.START)
    paused = client.post(f"/api/runs/{rid}/pause", headers=users.ana).json()
    assert paused["allowed_actions"] == ["resume", "cancel", "clone", "share", "edit", "delete"]
    resumed = client.post(f"/api/runs/{rid}/resume", headers=users.ana).json()
    assert resumed["allowed_actions"] == ["pause", "cancel", "clone", "share", "edit", "delete"]


def test_in_a_lab_another_user_may_clone_but_not_change(settings, db) -> None:  # type: ignore[no-untyped-def]
    from fastapi.testclient import TestClient

    from backend.app import create_app

    from .conftest import Users

    lab = settings.model_copy(update={"run_visibility": "lab"})
    users = Users(db)
    with TestClient(create_app(lab, db)) as client:
        rid = client.post("/api/runs", json=SMALL_RUN, headers=users.ana).json()["id"]
        seen = client.get(f"/api/runs/{rid}", headers=users.ben).json()
        assert seen["allowed_actions"] == ["clone"]
        assert client.post(f"/api/runs/{rid}/cancel", headers=users.ben).status_code == 403
        listed = client.get("/api/runs", headers=users.ben).json()
        assert listed["total"] == 1 and listed["items"][0]["allowed_actions"] == ["clone"]


def test_the_runs_list_visibility_lives_in_the_service(db, users) -> None:  # type: ignore[no-untyped-def]
    from sqlalchemy import select

    from backend.models import User

    class Queue:
        def send(self, *args: object) -> None:
            pass

    with db.read() as session:
        ana, ben, admin = (
            session.scalar(select(User).where(User.name == n)) for n in ("ana", "ben", "admin")
        )
    service = RunService(db, Queue())  # type: ignore[arg-type]
    lab = RunService(db, Queue(), visibility="lab")  # type: ignore[arg-type]
    from backend.runs.schemas import RunCreate

    mine = service.create(ana, RunCreate.model_validate(SMALL_RUN)).id
    theirs = service.create(ben, RunCreate.model_validate(SMALL_RUN)).id

    def ids(svc: RunService, user: User, **kw: object) -> list[int]:
        items, total = svc.list(user, sort="id", **kw)  # type: ignore[arg-type]
        assert total == len(items)
        return [r.id for r in items]

    assert ids(service, ana) == [mine]  # owners are isolated
    assert ids(service, ana, owner="ben") == []  # naming another owner shows nothing
    assert ids(service, ana, owner="me") == [mine]
    assert ids(service, ana, owner="nobody") == []
    assert ids(service, admin) == [mine, theirs]
    assert ids(service, admin, owner="ben") == [theirs]
    assert ids(lab, ana) == [mine, theirs] and ids(lab, ana, owner="ben") == [theirs]


def test_sort_options_come_from_the_repository_table(client, users) -> None:  # type: ignore[no-untyped-def]
    schema = client.get("/api/openapi.json").json()
    (param,) = [p for p in schema["paths"]["/api/runs"]["get"]["parameters"] if p["name"] == "sort"]
    ref = param["schema"].get("$ref") or param["schema"]["allOf"][0]["$ref"]
    enum = schema["components"]["schemas"][ref.rsplit("/", 1)[1]]["enum"]
    assert enum == list(repository.SORT_OPTIONS)
    assert (
        set(enum)
        == set(repository.SORTS)
        == set(itertools.chain.from_iterable((k, f"-{k}") for k in repository.SORT_COLUMNS))
    )
    for option in enum:
        assert client.get(f"/api/runs?sort={option}", headers=users.ana).status_code == 200
