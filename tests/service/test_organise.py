"""Organising runs: tags and Markdown notes (the owner edits, readers see them), rename,
archive and delete (owner or admin; a run still going is cancelled first; every row of the
run goes in one transaction and its open streams end), the runs list filtered by tag,
searched and sorted by the best gait's figures, each run's storage, and retention thinning
the candidates of old finished runs while keeping every generation's summary and best."""

from __future__ import annotations

import datetime as dt
import threading
import time

import pytest
from fastapi.testclient import TestClient
from sqlalchemy import event, func, select, update

from backend.app import create_app
from backend.models import (
    Candidate,
    Checkpoint,
    Event,
    Generation,
    Recording,
    Run,
    RunTag,
    ShareLink,
)
from backend.runs import pipeline, retention
from backend.runs.schemas import MAX_NOTES_LENGTH, MAX_TAGS

from .conftest import SMALL_RUN
from .factories import grow_history


def create(client, headers, **changes):  # type: ignore[no-untyped-def]
    response = client.post("/api/runs", json={**SMALL_RUN, **changes}, headers=headers)
    assert response.status_code == 201, response.text
    return response.json()


def patch(client, rid, headers, **body):  # type: ignore[no-untyped-def]
    return client.patch(f"/api/runs/{rid}", json=body, headers=headers)


def rows_of(db, run_id: int) -> dict[str, int]:  # type: ignore[no-untyped-def]
    with db.read() as session:
        return {
            table.__tablename__: int(
                session.scalar(
                    select(func.count()).select_from(table).where(table.run_id == run_id)
                )
                or 0
            )
            for table in (Candidate, Generation, Recording, Checkpoint, Event, RunTag, ShareLink)
        }


# ---------------------------------------------------------------------------- tags and notes


def test_the_owner_tags_names_and_annotates_a_run(client, users) -> None:  # type: ignore[no-untyped-def]
    rid = create(client, users.ana, name="first")["id"]
    response = patch(
        client,
        rid,
        users.ana,
        name="metabolic, seed 3",
        tags=["Effort", "seed:3", "effort"],
        notes="Walks **well**.",
    )
    assert response.status_code == 200, response.text
    run = response.json()
    assert run["name"] == "metabolic, seed 3" and run["config"]["name"] == "metabolic, seed 3"
    assert run["tags"] == ["effort", "seed:3"]  # lower case, each once, sorted
    assert run["notes"] == "Walks **well**."
    assert run["notes_html"] == "<p>Walks <strong>well</strong>.</p>\n"
    assert run["allowed_actions"][-3:] == ["share", "edit", "delete"]
    # a field left out stays; tags replace the whole set
    again = patch(client, rid, users.ana, tags=["gait"]).json()
    assert (again["name"], again["tags"], again["notes"]) == (
        "metabolic, seed 3",
        ["gait"],
        run["notes"],
    )
    assert client.get(f"/api/runs/{rid}", headers=users.ana).json()["tags"] == ["gait"]
    # a clone starts from the new name
    clone = client.post(f"/api/runs/{rid}/clone", json={}, headers=users.ana).json()
    assert clone["name"] == "clone of metabolic, seed 3" and clone["tags"] == []


def test_notes_render_no_raw_html_and_only_web_and_mail_links(client, users) -> None:  # type: ignore[no-untyped-def]
    rid = create(client, users.ana)["id"]
    notes = (
        "<script>alert(1)</script>\n\n<img src=x onerror=alert(1)>\n\n"
        "[bad](javascript:alert(1)) [worse](JaVaScRiPt:alert(1)) [hidden](java&#115;cript:alert(1)) "
        "[data](data:text/html,<b>x</b>) [file](file:///etc/passwd) "
        "[paper](https://doi.org/10.1145/2185520.2185521) [mail](mailto:lab@example.org) "
        "![pic](https://example.org/x.png)"
    )
    html = patch(client, rid, users.ana, notes=notes).json()["notes_html"]
    assert "<script" not in html and "<img" not in html
    assert "&lt;script&gt;alert(1)&lt;/script&gt;" in html
    assert html.count("<a ") == 3  # the paper, the mail, and the picture's link (no image)
    assert 'href="https://doi.org/10.1145/2185520.2185521"' in html
    assert 'href="mailto:lab@example.org"' in html
    for scheme in ("javascript", "data:", "file:"):
        assert f'href="{scheme}' not in html.lower()
    assert 'rel="noopener noreferrer nofollow"' in html


def test_readers_see_tags_and_notes_but_only_the_owner_or_an_admin_edits(
    settings, db, users
) -> None:  # type: ignore[no-untyped-def]
    lab = settings.model_copy(update={"run_visibility": "lab"})
    with TestClient(create_app(lab, db)) as client:
        rid = create(client, users.ana)["id"]
        patch(client, rid, users.ana, tags=["shared"], notes="hello")
        seen = client.get(f"/api/runs/{rid}", headers=users.ben).json()
        assert (seen["tags"], seen["notes"]) == (["shared"], "hello")
        assert "edit" not in seen["allowed_actions"] and "delete" not in seen["allowed_actions"]
        response = patch(client, rid, users.ben, tags=["mine"])
        assert response.status_code == 403 and "owner" in response.json()["detail"]
        assert client.delete(f"/api/runs/{rid}", headers=users.ben).status_code == 403
        assert patch(client, rid, users.admin, tags=["checked"]).status_code == 200
        # a share link reads the tags and notes, and changes nothing
        share = client.post(f"/api/runs/{rid}/shares", headers=users.ana).json()["token"]
        shared = client.get(f"/api/share/{share}").json()["run"]
        assert shared["tags"] == ["checked"] and shared["notes_html"] == "<p>hello</p>\n"
        assert shared["allowed_actions"] == []
        token = users.bearer(share)
        assert patch(client, rid, token, name="x").status_code == 403
        assert client.delete(f"/api/runs/{rid}", headers=token).status_code == 403
        assert client.get(f"/api/runs/{rid}", headers=users.ana).json()["name"] != "x"


def test_another_owners_run_is_not_found(client, users) -> None:  # type: ignore[no-untyped-def]
    rid = create(client, users.ana)["id"]
    for response in (
        patch(client, rid, users.ben, name="mine"),
        client.delete(f"/api/runs/{rid}", headers=users.ben),
        client.get(f"/api/runs/{rid}/storage", headers=users.ben),
        patch(client, 99999, users.ana, name="none"),
        client.delete("/api/runs/99999", headers=users.ana),
    ):
        assert response.status_code == 404, response.text
        assert response.json()["detail"] == "run not found"
    assert client.get(f"/api/runs/{rid}", headers=users.ana).status_code == 200


@pytest.mark.parametrize(
    ("body", "field", "words"),
    [
        ({"tags": ["ok", "not ok"]}, "tags.1", "letters, digits"),
        ({"tags": ["_x"]}, "tags.0", "starting with a letter"),
        ({"tags": ["x" * 41]}, "tags.0", "at most 40 characters"),
        ({"tags": [""]}, "tags.0", "must not be empty"),
        ({"tags": [f"t{i}" for i in range(MAX_TAGS + 1)]}, "tags", f"at most {MAX_TAGS} tags"),
        ({"tags": "solo"}, "tags", "list"),
        ({"notes": "x" * (MAX_NOTES_LENGTH + 1)}, "notes", f"at most {MAX_NOTES_LENGTH}"),
        ({"notes": "a\x00b"}, "notes", "NUL"),
        ({"name": "n" * 201}, "name", "at most 200"),
        ({"name": None}, "name", "must not be null"),
        ({"archived": "maybe"}, "archived", "boolean"),
        ({"colour": "red"}, "colour", "Extra inputs"),
    ],
)
def test_invalid_changes_are_422s_naming_the_field(client, users, body, field, words) -> None:  # type: ignore[no-untyped-def]
    rid = create(client, users.ana, name="kept")["id"]
    response = client.patch(f"/api/runs/{rid}", json=body, headers=users.ana)
    assert response.status_code == 422, response.text
    errors = response.json()["errors"]
    assert [e["field"] for e in errors] == [field], errors
    assert words in errors[0]["reason"], errors
    run = client.get(f"/api/runs/{rid}", headers=users.ana).json()
    assert (run["name"], run["tags"], run["notes"]) == ("kept", [], "")


# ---------------------------------------------------------------------------- the list


def listed(client, headers, **query) -> list[int]:  # type: ignore[no-untyped-def]
    response = client.get("/api/runs", params=query, headers=headers)
    assert response.status_code == 200, response.text
    return [r["id"] for r in response.json()["items"]]


def test_the_list_filters_by_tag_searches_and_hides_archived_runs(client, users) -> None:  # type: ignore[no-untyped-def]
    a = create(client, users.ana, name="Metabolic walker")["id"]
    b = create(client, users.ana, name="torque")["id"]
    c = create(client, users.ana, name="100% done_ok")["id"]
    patch(client, a, users.ana, tags=["effort", "walk"], notes="Knee too **straight**")
    patch(client, b, users.ana, tags=["effort"], notes="compare with run 1")
    other = create(client, users.ben, name="metabolic too")["id"]
    patch(client, other, users.ben, tags=["effort"])

    assert listed(client, users.ana, tag="effort") == [b, a]
    assert listed(client, users.ana, tag=["effort", "walk"]) == [a]  # each of them
    assert listed(client, users.ana, tag="EFFORT") == [b, a]  # tags are lower case
    assert listed(client, users.ana, tag="nothing") == []
    assert listed(client, users.ana, search="METABOLIC") == [a]  # the name, in any case
    assert listed(client, users.ana, search="straight") == [a]  # the notes
    assert listed(client, users.ana, search="walk") == [a]  # a tag, or the name
    assert listed(client, users.ana, search="run 1") == [b]  # each word somewhere
    assert listed(client, users.ana, search="100%") == [c]  # % and _ are literal
    assert listed(client, users.ana, search="o_e") == []  # "one" would match a wildcard
    assert listed(client, users.ana, search="done_ok") == [c]
    assert listed(client, users.admin, tag="effort") == [other, b, a]

    patch(client, a, users.ana, archived=True)
    run = client.get(f"/api/runs/{a}", headers=users.ana).json()
    assert run["archived"] and run["archived_at"] is not None
    assert listed(client, users.ana) == [c, b]  # hidden by default
    assert listed(client, users.ana, archived="include") == [c, b, a]
    assert listed(client, users.ana, archived="only") == [a]
    assert listed(client, users.ana, archived="only", tag="walk") == [a]
    assert client.get("/api/runs", headers=users.ana).json()["total"] == 2
    patch(client, a, users.ana, archived=False)
    assert listed(client, users.ana) == [c, b, a]

    for query, field in (
        ({"tag": "a b"}, "tag"),
        ({"tag": ["ok", "_x"]}, "tag.1"),
        ({"archived": "all"}, "archived"),
        ({"search": "x" * 201}, "search"),
        ({"sort": "-charisma"}, "sort"),
    ):
        response = client.get("/api/runs", params=query, headers=users.ana)
        assert response.status_code == 422, (query, response.text)
        assert [e["field"] for e in response.json()["errors"]] == [field]


def test_the_list_sorts_by_the_best_gaits_figures_runs_without_last(client, users, db) -> None:  # type: ignore[no-untyped-def]
    ids = [create(client, users.ana, name=f"r{i}")["id"] for i in range(4)]
    figures = {ids[0]: (47.0, 1.2), ids[1]: (55.0, 1.0), ids[2]: (21.0, 1.4)}  # ids[3]: none
    with db.write() as session:
        for rid, (score, speed) in figures.items():
            session.execute(
                update(Run)
                .where(Run.id == rid)
                .values(best_metrics={"mean_speed": speed, "human": {"score": score}})
            )
    assert listed(client, users.ana, sort="-human_likeness") == [ids[1], ids[0], ids[2], ids[3]]
    assert listed(client, users.ana, sort="human_likeness") == [ids[2], ids[0], ids[1], ids[3]]
    assert listed(client, users.ana, sort="-mean_speed") == [ids[2], ids[0], ids[1], ids[3]]
    assert listed(client, users.ana, sort="name") == ids
    schema = client.get("/api/openapi.json").json()
    sort = next(p for p in schema["paths"]["/api/runs"]["get"]["parameters"] if p["name"] == "sort")
    assert sort["schema"]["$ref"] == "#/components/schemas/Sort"
    assert "-human_likeness" in schema["components"]["schemas"]["Sort"]["enum"]


# ---------------------------------------------------------------------------- delete


def test_deleting_removes_every_row_of_the_run_and_nothing_else(client, users, db) -> None:  # type: ignore[no-untyped-def]
    rid = create(client, users.ana)["id"]
    keep = create(client, users.ana)["id"]
    grow_history(db, rid, 3, complete=True)
    grow_history(db, keep, 2, complete=True)
    with db.write() as session:
        pipeline.store_recording(session, rid, 0, 1.0, {"metrics": {}}, kept=3)
    patch(client, rid, users.ana, tags=["gone"])
    client.post(f"/api/runs/{rid}/shares", json={"label": "x"}, headers=users.ana)
    child = client.post(f"/api/runs/{rid}/clone", json={}, headers=users.ana).json()["id"]
    before = rows_of(db, rid)
    assert all(before[t] > 0 for t in before), before
    kept = rows_of(db, keep)

    response = client.delete(f"/api/runs/{rid}", headers=users.ana)
    assert response.status_code == 204, response.text
    assert set(rows_of(db, rid).values()) == {0}
    assert rows_of(db, keep) == kept
    assert client.get(f"/api/runs/{rid}", headers=users.ana).status_code == 404
    assert client.get(f"/api/runs/{child}", headers=users.ana).json()["parent_id"] is None
    assert rid not in listed(client, users.ana, archived="include")
    assert client.delete(f"/api/runs/{rid}", headers=users.ana).status_code == 404


def test_a_failed_deletion_removes_nothing(client, users, db) -> None:  # type: ignore[no-untyped-def]
    rid = create(client, users.ana)["id"]
    grow_history(db, rid, 2, complete=True)
    client.post(f"/api/runs/{rid}/shares", headers=users.ana)
    before = rows_of(db, rid)

    def fail(conn, cursor, statement, *args):  # type: ignore[no-untyped-def]
        if statement.lstrip().upper().startswith("DELETE FROM SHARE_LINKS"):
            raise RuntimeError("the database went away")

    event.listen(db.write_engine, "before_cursor_execute", fail)
    try:
        with pytest.raises(RuntimeError):
            client.delete(f"/api/runs/{rid}", headers=users.ana)
    finally:
        event.remove(db.write_engine, "before_cursor_execute", fail)
    assert rows_of(db, rid) == before  # the candidates, deleted first, are back too
    assert client.get(f"/api/runs/{rid}", headers=users.ana).status_code == 200


def _stream(client, url, headers, seen, done):  # type: ignore[no-untyped-def]
    with client.stream("GET", url, headers=headers) as response:
        assert response.status_code == 200
        for line in response.iter_lines():
            if line.startswith("event: ") or line.startswith("data: "):
                seen.append(line)
    done.set()


def test_deleting_a_running_run_cancels_it_and_ends_its_open_streams(client, users, db) -> None:  # type: ignore[no-untyped-def]
    rid = create(client, users.ana)["id"]
    grow_history(db, rid, 2)  # RUNNING, two generations told
    assert client.get(f"/api/runs/{rid}", headers=users.ana).json()["state"] == "RUNNING"
    share = client.post(f"/api/runs/{rid}/shares", headers=users.ana).json()["token"]
    streams = []
    for headers in (users.ana, users.bearer(share)):
        seen: list[str] = []
        done = threading.Event()
        thread = threading.Thread(
            target=_stream,
            args=(client, f"/api/runs/{rid}/events", headers, seen, done),
            daemon=True,
        )
        thread.start()
        streams.append((seen, done))
    deadline = time.monotonic() + 10
    while not all(any("generation" in line for line in seen) for seen, _ in streams):
        assert time.monotonic() < deadline, "the streams never delivered the history"
        time.sleep(0.05)
    assert not any(done.is_set() for _, done in streams)  # open while the run goes on

    started = time.monotonic()
    assert client.delete(f"/api/runs/{rid}", headers=users.ana).status_code == 204
    for _, done in streams:
        assert done.wait(5), "a stream stayed open after its run was deleted"
    print(f"streams ended {time.monotonic() - started:.2f} s after the deletion")
    assert set(rows_of(db, rid).values()) == {0}
    assert client.get(f"/api/runs/{rid}/events", headers=users.ana).status_code == 404


def test_deleting_a_queued_run_cancels_it_first(client, users, db, monkeypatch) -> None:  # type: ignore[no-untyped-def]
    from backend.runs import repository

    rid = create(client, users.ana)["id"]
    states = []

    def spy(session, run_id):  # type: ignore[no-untyped-def]
        states.append(session.get(Run, run_id).state)
        raise RuntimeError("stop before deleting")

    monkeypatch.setattr(repository, "delete_run", spy)
    with pytest.raises(RuntimeError):
        client.delete(f"/api/runs/{rid}", headers=users.ana)
    assert states == ["CANCELLED"]
    # the cancel is committed on its own: the run stays, cancelled, to be deleted again
    run = client.get(f"/api/runs/{rid}", headers=users.ana).json()
    assert run["state"] == "CANCELLED"


# ---------------------------------------------------------------------------- storage


def test_storage_counts_the_bytes_of_each_kind_of_row(client, users, db) -> None:  # type: ignore[no-untyped-def]
    rid = create(client, users.ana)["id"]
    empty = client.get(f"/api/runs/{rid}/storage", headers=users.ana).json()
    assert empty["total_bytes"] == 0 and empty["candidates"] == {"rows": 0, "bytes": 0}
    grow_history(db, rid, 2)
    with db.write() as session:
        pipeline.store_recording(session, rid, 0, 1.0, {"metrics": {"x": [1.0] * 5000}}, kept=3)
    one = client.get(f"/api/runs/{rid}/storage", headers=users.ana).json()
    assert one["candidates"]["rows"] == 8 and one["generations"]["rows"] == 2
    with db.read() as session:
        blob = session.scalar(
            select(func.sum(func.length(Recording.data))).where(Recording.run_id == rid)
        )
    assert one["recordings"]["bytes"] > blob  # the compressed document and the row's numbers
    assert one["total_bytes"] == sum(
        one[k]["bytes"]
        for k in ("generations", "candidates", "recordings", "checkpoints", "events")
    )
    longer = create(client, users.ana)["id"]
    grow_history(db, longer, 4)  # two more generations
    two = client.get(f"/api/runs/{longer}/storage", headers=users.ana).json()
    assert (
        two["candidates"]["rows"] == 16 and two["candidates"]["bytes"] > one["candidates"]["bytes"]
    )


# ---------------------------------------------------------------------------- retention


def _finish(db, rid: int, days_ago: float) -> None:  # type: ignore[no-untyped-def]
    with db.write() as session:
        session.execute(
            update(Run)
            .where(Run.id == rid)
            .values(finished_at=dt.datetime.now(dt.UTC) - dt.timedelta(days=days_ago))
        )


def test_retention_thins_old_finished_runs_keeping_every_summary_and_best(
    client, users, db
) -> None:  # type: ignore[no-untyped-def]
    old = create(client, users.ana, popsize=4, generations=6)["id"]
    recent = create(client, users.ana, popsize=4, generations=6)["id"]
    going = create(client, users.ana, popsize=4, generations=9)["id"]
    grow_history(db, old, 6, complete=True)
    grow_history(db, recent, 6, complete=True)
    grow_history(db, going, 6)
    _finish(db, old, 40)
    _finish(db, recent, 2)
    history = client.get(f"/api/runs/{old}/generations", headers=users.ana).json()["items"]
    best_before = client.get(f"/api/runs/{old}/best", headers=users.ana).json()
    size_before = client.get(f"/api/runs/{old}/storage", headers=users.ana).json()

    counted = retention.thin(db, after_days=30, keep_generations=2, dry_run=True)
    assert [(t.run_id, t.candidates) for t in counted] == [(old, 4 * 3)]
    assert rows_of(db, old)["candidates"] == 24  # a dry run removes nothing

    thinned = retention.thin(db, after_days=30, keep_generations=2)
    assert [(t.run_id, t.candidates) for t in thinned] == [(old, 12)]
    for g in history:  # each generation keeps its summary and its best
        candidates = client.get(
            f"/api/runs/{old}/generations/{g['index']}/candidates", headers=users.ana
        ).json()["items"]
        if g["index"] < 4:
            assert [c["index"] for c in candidates] == [g["best_index"]]
            assert candidates[0]["cost"] == g["best_cost"]
        else:  # the last two keep every candidate
            assert len(candidates) == 4
    assert client.get(f"/api/runs/{old}/generations", headers=users.ana).json()["items"] == history
    assert client.get(f"/api/runs/{old}/best", headers=users.ana).json() == best_before
    with db.read() as session:
        assert pipeline.best_of_run(session, old) is not None
    size_after = client.get(f"/api/runs/{old}/storage", headers=users.ana).json()
    assert size_after["candidates"]["bytes"] < size_before["candidates"]["bytes"]
    # the recent and the running run are untouched; a second pass has nothing left to do
    assert rows_of(db, recent)["candidates"] == 24 and rows_of(db, going)["candidates"] == 24
    assert retention.thin(db, after_days=30, keep_generations=2) == []
    assert retention.thin(db, after_days=0, keep_generations=0) == []  # off
