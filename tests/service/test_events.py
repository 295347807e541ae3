"""Server-Sent Events: replay after Last-Event-ID, live delivery in order, end on a terminal state."""

from __future__ import annotations

import threading

from backend.client import Client, read_events
from backend.models import Run
from backend.runs.state import Action, transition

from .conftest import SMALL_RUN
from .factories import grow_history


def test_replay_and_resume_from_last_event_id(client, users, db) -> None:  # type: ignore[no-untyped-def]
    api = Client("", users.ana_token, http=client)
    rid = api.submit(SMALL_RUN)["id"]
    grow_history(db, rid, 3, complete=True)
    events = list(api.events(rid))
    assert [e.id for e in events] == [1, 2, 3, 4, 5]
    assert [e.kind for e in events] == ["state", "generation", "generation", "generation", "state"]
    assert [e.data["generation"]["index"] for e in events if e.kind == "generation"] == [0, 1, 2]
    assert events[-1].terminal and events[-1].data["stop_reason"] == "max_generations"
    again = list(api.events(rid, last_event_id=3))
    assert [e.id for e in again] == [4, 5]
    assert list(api.events(rid, last_event_id=5)) == []  # terminal and nothing new: the stream ends
    raw = client.get(f"/api/runs/{rid}/events?last_event_id=4&access_token={users.ana_token}")
    assert raw.headers["content-type"].startswith("text/event-stream")
    assert "id: 5" in raw.text and "id: 4" not in raw.text


def test_live_events_arrive_in_order(client, users, db) -> None:  # type: ignore[no-untyped-def]
    api = Client("", users.ana_token, http=client)
    rid = api.submit(SMALL_RUN)["id"]

    def produce() -> None:
        grow_history(db, rid, 4)
        with db.write() as session:
            run = session.get(Run, rid)
            transition(session, run, Action.CANCEL)
            transition(session, run, Action.FINISH_CANCEL)

    producer = threading.Thread(target=produce)

    with client.stream("GET", f"/api/runs/{rid}/events", headers=users.ana) as response:
        assert response.status_code == 200
        producer.start()  # the stream is open before anything happens
        seen = list(read_events(response))
    producer.join()
    assert [e.id for e in seen] == list(range(1, len(seen) + 1))
    kinds = [(e.kind, e.data.get("state") or e.data["generation"]["index"]) for e in seen]
    assert kinds == [
        ("state", "RUNNING"),
        ("generation", 0),
        ("generation", 1),
        ("generation", 2),
        ("generation", 3),
        ("state", "CANCELLING"),
        ("state", "CANCELLED"),
    ]


def test_share_link_reads_the_stream_but_not_others(client, users, db) -> None:  # type: ignore[no-untyped-def]
    owner = Client("", users.ana_token, http=client)
    rid = owner.submit(SMALL_RUN)["id"]
    other = owner.submit(SMALL_RUN)["id"]
    grow_history(db, rid, 1, complete=True)
    share = owner.share(rid)
    viewer = Client("", share["token"], http=client)
    assert len(list(viewer.events(rid))) == 3
    assert client.get(f"/api/runs/{other}/events?access_token={share['token']}").status_code == 404


def test_the_client_reads_events_with_httpx_sse_and_skips_keepalives() -> None:
    import httpx

    body = (
        ": connected\nretry: 3000\n\n"
        'id: 1\nevent: state\ndata: {"run_id": 1, "state": "RUNNING"}\n\n'
        ": ping\n\n"  # a keep-alive: the last id carries over, no data
        'id: 2\nevent: generation\ndata: {"generation":\ndata:  {"index": 0}}\n\n'
        "\r\n: ping\r\n\r\n"
        'id: 3\nevent: state\ndata: {"run_id": 1, "state": "CANCELLED"}\n\n'
    )

    def answer(request: httpx.Request) -> httpx.Response:
        assert request.headers["authorization"] == "Bearer gla_x" and "token" not in str(
            request.url
        )
        return httpx.Response(200, text=body, headers={"content-type": "text/event-stream"})

    http = httpx.Client(base_url="http://api", transport=httpx.MockTransport(answer))
    events = list(Client("", "gla_x", http=http).events(1, reconnect=False))
    assert [(e.id, e.kind) for e in events] == [(1, "state"), (2, "generation"), (3, "state")]
    assert events[1].data == {"generation": {"index": 0}} and events[-1].terminal


def test_a_generation_event_carries_the_generation_as_the_history_lists_it(
    client, users, db
) -> None:  # type: ignore[no-untyped-def]
    """The stream's generation payload and GET …/generations share one schema
    (GenerationEvent holds a GenerationOut): the same fields, the same values."""
    from backend.models import Generation
    from backend.runs.schemas import GenerationEvent, GenerationOut
    from backend.runs.service import generation_event

    api = Client("", users.ana_token, http=client)
    rid = api.submit(SMALL_RUN)["id"]
    grow_history(db, rid, 3, complete=True)
    history = api.generations(rid)["items"]
    streamed = [e.data for e in api.events(rid) if e.kind == "generation"]
    assert len(streamed) == len(history) == 3
    with db.read() as session:
        run = session.get(Run, rid)
        rows = session.query(Generation).filter_by(run_id=rid).order_by(Generation.index).all()
        built = [generation_event(run, row) for row in rows]
    for data, listed, ours in zip(streamed, history, built, strict=True):
        event = GenerationEvent.model_validate(data)  # every field of the schema, no other
        assert set(data) == set(GenerationEvent.model_fields)
        assert set(data["generation"]) == set(GenerationOut.model_fields) == set(listed)
        assert event.generation == GenerationOut.model_validate(listed)
        assert ours["generation"] == listed  # built from the schema: identical to the listing
        assert data["generation"] == listed  # what the workers stored: the same, field for field
        assert GenerationEvent.model_validate(ours).generation == event.generation
