"""Bad input is refused with a 422 that names the field, before anything is stored or queued:
no run row and no broker message exists afterwards (the broker is the embedded filesystem
one, whose queue is a folder of message files)."""

from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from fastapi.testclient import TestClient
from sqlalchemy import func, select

from backend.app import create_app
from backend.db import Database
from backend.models import Run
from backend.settings import Settings
from tests.service.conftest import SMALL_RUN
from tests.service.factories import grow_history

LIMIT = 1 << 20


@pytest.fixture
def settings(tmp_path: Path, database_url: str) -> Settings:  # the embedded broker, always
    return Settings(
        _env_file=None,
        var_dir=tmp_path / "var",
        database_url=database_url,
        broker_url="filesystem://",
        sse_poll_interval_s=0.05,
    )


@pytest.fixture
def client(settings: Settings, db: Database) -> Iterator[TestClient]:
    with TestClient(create_app(settings, db), raise_server_exceptions=False) as test_client:
        yield test_client


def runs(db: Database) -> int:
    with db.read() as session:
        return int(session.scalar(select(func.count()).select_from(Run)) or 0)


def messages(settings: Settings) -> list[Path]:
    folder = settings.broker_folder / "queue"
    return sorted(folder.glob("*.msg")) if folder.exists() else []


def assert_nothing_queued(db: Database, settings: Settings, runs_before: int = 0) -> None:
    assert runs(db) == runs_before
    assert messages(settings) == []


def test_a_valid_run_is_stored_and_queued(client, users, db, settings) -> None:  # type: ignore[no-untyped-def]
    """The two probes below see what they look for: a valid run leaves a row and a message."""
    assert client.post("/api/runs", json=SMALL_RUN, headers=users.ana).status_code == 201
    assert runs(db) == 1
    (message,) = messages(settings)
    assert "gaitlab.start_run" in message.read_text()


ABSURD: list[tuple[Any, str]] = [
    ({"popsize": 10**6}, "popsize"),
    ({"popsize": -4}, "popsize"),
    ({"duration": 1e5}, "duration"),
    ({"duration": -1}, "duration"),
    ({"generations": -5}, "generations"),
    ({"generations": 0}, "generations"),
    ({"generations": 10**12}, "generations"),
    ({"preset": "walk-99"}, "preset"),
    ({"preset": "x" * 500_000}, "preset"),
    ({"preset": None}, "preset"),
    ({"name": "n" * 900_000}, "name"),
    ({"name": 5}, "name"),
    ({"popsize": "many"}, "popsize"),
    ({"popsize": 4.5}, "popsize"),
    ({"planar": [1]}, "planar"),
    ({"duration": {"s": 1}}, "duration"),
    ({"target_speed": 1e308 * 10}, "target_speed"),  # json.dumps writes Infinity
    ({"seed": 2**63}, "seed"),
    ({"sigma0": 0}, "sigma0"),
    ({"time_budget_s": -1}, "time_budget_s"),
    ({"tolfun": -1}, "tolfun"),
    ({"free": ["G_SOL"] * 2000}, "free"),
    ({"free": "G_SOL"}, "free"),
    ({"warm_start": {"run_id": 10**20}}, "warm_start.run_id"),
    ({"warm_start": {"run_id": 1}}, "warm_start.run_id"),  # no such run
    ({"warm_start": {"values": {"G_SOL": "fast"}}}, "warm_start.values.G_SOL"),
    ({"warm_start": {"values": {f"p{i}": 1.0 for i in range(2000)}}}, "warm_start.values"),
    ({"warm_start": []}, "warm_start"),
    ({"colour": "red"}, "colour"),
]


@pytest.mark.parametrize(("change", "field"), ABSURD, ids=[f for _, f in ABSURD])
def test_absurd_values_get_a_422_naming_the_field_and_queue_nothing(
    client, users, db, settings, change, field
) -> None:  # type: ignore[no-untyped-def]
    body = json.dumps({**SMALL_RUN, **change})  # allow_nan: Infinity as Python writes it
    response = client.post(
        "/api/runs", content=body, headers={**users.ana, "content-type": "application/json"}
    )
    assert response.status_code == 422, response.text[:300]
    errors = response.json()["errors"]
    assert field in [e["field"] for e in errors], errors
    assert len(response.content) < 10_000  # the message does not echo a huge input
    assert_nothing_queued(db, settings)


@pytest.mark.parametrize("literal", ["NaN", "Infinity", "-Infinity"])
@pytest.mark.parametrize("field", ["target_speed", "duration", "sigma0", "tolfun"])
def test_nan_and_infinity_in_json_are_refused(client, users, db, settings, literal, field) -> None:  # type: ignore[no-untyped-def]
    body = json.dumps(SMALL_RUN)[:-1] + f', "{field}": {literal}}}'
    response = client.post(
        "/api/runs", content=body, headers={**users.ana, "content-type": "application/json"}
    )
    assert response.status_code == 422, response.text
    assert field in [e["field"] for e in response.json()["errors"]]
    assert_nothing_queued(db, settings)


def test_nan_in_warm_start_values_is_refused(client, users, db, settings) -> None:  # type: ignore[no-untyped-def]
    body = json.dumps(SMALL_RUN)[:-1] + ', "warm_start": {"values": {"G_SOL": NaN}}}'
    response = client.post(
        "/api/runs", content=body, headers={**users.ana, "content-type": "application/json"}
    )
    assert response.status_code == 422, response.text
    assert response.json()["errors"][0]["field"] == "warm_start.values.G_SOL"
    assert_nothing_queued(db, settings)


@pytest.mark.parametrize(
    "content",
    [b"", b"{", b"[1, 2]", b'"walk"', b"null", b"\xff\xfe\x00{", b'{"preset": "walk-1.0",}'],
    ids=["empty", "truncated", "array", "string", "null", "not-utf8", "trailing-comma"],
)
def test_bodies_that_are_not_a_run_get_a_422(client, users, db, settings, content) -> None:  # type: ignore[no-untyped-def]
    response = client.post(
        "/api/runs", content=content, headers={**users.ana, "content-type": "application/json"}
    )
    assert response.status_code == 422, response.text
    assert response.json()["errors"], response.text
    assert_nothing_queued(db, settings)


def test_an_oversized_body_gets_a_422_before_it_is_read(client, users, db, settings) -> None:  # type: ignore[no-untyped-def]
    body = json.dumps({**SMALL_RUN, "name": "x" * (LIMIT + 10)}).encode()
    response = client.post(
        "/api/runs", content=body, headers={**users.ana, "content-type": "application/json"}
    )
    assert response.status_code == 422
    assert response.json()["errors"] == [
        {"field": "body", "reason": f"larger than the limit of {LIMIT} bytes"}
    ]
    assert response.headers["x-content-type-options"] == "nosniff"
    # streamed without a Content-Length: counted as it arrives
    chunks = iter([json.dumps(SMALL_RUN)[:-1].encode(), b', "name": "', *[b"y" * 65536] * 20])
    response = client.post(
        "/api/runs", content=chunks, headers={**users.ana, "content-type": "application/json"}
    )
    assert response.status_code == 422 and response.json()["errors"][0]["field"] == "body"
    # a clone too
    response = client.post(
        "/api/runs/1/clone", content=body, headers={**users.ana, "content-type": "application/json"}
    )
    assert response.status_code == 422
    assert_nothing_queued(db, settings)
    # just under the limit is read (and refused for its too long name, not its size)
    body = json.dumps({**SMALL_RUN, "name": "x" * (LIMIT - 200)}).encode()
    response = client.post(
        "/api/runs", content=body, headers={**users.ana, "content-type": "application/json"}
    )
    assert response.status_code == 422 and response.json()["errors"][0]["field"] == "name"


def test_bad_clone_changes_queue_nothing(client, users, db, settings) -> None:  # type: ignore[no-untyped-def]
    source = client.post("/api/runs", json=SMALL_RUN, headers=users.ana).json()["id"]
    for message in messages(settings):
        message.unlink()
    for change, field in [({"popsize": 10**6}, "popsize"), ({"preset": "walk-99"}, "preset")]:
        response = client.post(f"/api/runs/{source}/clone", json=change, headers=users.ana)
        assert response.status_code == 422 and response.json()["errors"][0]["field"] == field
    assert_nothing_queued(db, settings, runs_before=1)


HUGE = [2**31, 2**63, 10**20, -1]


def test_every_integer_parameter_takes_huge_values_without_a_500(client, users, db) -> None:  # type: ignore[no-untyped-def]
    """Every integer path and query parameter of the schema, out of range: 422, never 500
    (values past 2^63 were an OverflowError in SQLite's driver)."""
    rid = client.post("/api/runs", json=SMALL_RUN, headers=users.ana).json()["id"]
    grow_history(db, rid, 1, complete=True)
    schema = client.get("/api/openapi.json").json()
    tried = 0
    for path, item in schema["paths"].items():
        for method, operation in item.items():
            params = operation.get("parameters", [])
            ints = [p for p in params if p["schema"].get("type") == "integer"]
            ints += [  # Optional[int] parameters are anyOf [integer, null]
                p
                for p in params
                if any(s.get("type") == "integer" for s in p["schema"].get("anyOf", []))
            ]
            for param in ints:
                for value in HUGE:
                    values = {p["name"]: rid for p in params if p["in"] == "path"}
                    values.setdefault("index", 0)
                    values["which"] = "latest"
                    url = path.format(**values)
                    query = {}
                    if param["in"] == "path":
                        url = path.format(**{**values, param["name"]: value})
                    else:
                        query[param["name"]] = value
                    response = client.request(method, url, params=query, headers=users.ana)
                    assert response.status_code == 422, (method, url, query, response.text)
                    assert param["name"] in [e["field"] for e in response.json()["errors"]]
                    tried += 1
    assert tried >= 60
    for which in (str(2**63), "\u00b2", "\u0661", "-1", "1.0"):
        response = client.get(f"/api/runs/{rid}/recordings/{which}", headers=users.ana)
        assert response.status_code == 422 and response.json()["errors"][0]["field"] == "which"
    response = client.post(
        "/api/runs", json={**SMALL_RUN, "warm_start": {"run_id": 2**63}}, headers=users.ana
    )
    assert response.status_code == 422


@pytest.mark.parametrize("header", [b"\xb2", "9" * 30, "-3", "abc", " 2 "])
def test_a_bad_last_event_id_replays_from_the_start(client, users, db, header) -> None:  # type: ignore[no-untyped-def]
    rid = client.post("/api/runs", json=SMALL_RUN, headers=users.ana).json()["id"]
    grow_history(db, rid, 1, complete=True)
    response = client.get(f"/api/runs/{rid}/events", headers={**users.ana, "Last-Event-ID": header})
    assert response.status_code == 200
    ids = [int(line[4:]) for line in response.text.splitlines() if line.startswith("id: ")]
    assert ids == ([3] if header == " 2 " else [1, 2, 3])  # RUNNING, generation 0, COMPLETED


def test_users_tokens_and_shares_refuse_bad_bodies(client, users, db) -> None:  # type: ignore[no-untyped-def]
    for path, body, field in [
        ("/api/users", {"name": "a b"}, "name"),
        ("/api/users", {"name": "x" * 101}, "name"),
        ("/api/users", {"name": "cleo", "is_admin": "maybe"}, "is_admin"),
        ("/api/tokens", {"name": "x" * 101}, "name"),
        ("/api/tokens", {"name": "laptop", "scope": "all"}, "scope"),
    ]:
        response = client.post(path, json=body, headers=users.admin)
        assert response.status_code == 422, (path, response.text)
        assert field in [e["field"] for e in response.json()["errors"]]
    rid = client.post("/api/runs", json=SMALL_RUN, headers=users.ana).json()["id"]
    response = client.post(f"/api/runs/{rid}/shares", json={"label": "l" * 201}, headers=users.ana)
    assert response.status_code == 422 and response.json()["errors"][0]["field"] == "label"


# ---------------------------------------------------------------------- NUL bytes
NUL = "a\x00b"


def test_a_nul_byte_gets_a_422_naming_the_field(client, users, db, settings) -> None:  # type: ignore[no-untyped-def]
    """PostgreSQL refuses NUL in text and JSON: every text field and filter that reaches the
    database refuses it first, with a 422 naming it (SQLite stores it, which is no better)."""
    rid = client.post("/api/runs", json=SMALL_RUN, headers=users.ana).json()["id"]
    before = runs(db)
    for method, path, body, field in [
        ("post", "/api/runs", {**SMALL_RUN, "name": NUL}, "name"),
        ("post", f"/api/runs/{rid}/clone", {"name": NUL}, "name"),
        ("post", f"/api/runs/{rid}/shares", {"label": NUL}, "label"),
        ("post", "/api/tokens", {"name": NUL}, "name"),
        ("get", "/api/runs?preset=a%00b", None, "preset"),
        ("get", "/api/runs?owner=a%00b", None, "owner"),
    ]:
        response = client.request(method, path, json=body, headers=users.ana)
        assert response.status_code == 422, (path, response.status_code, response.text)
        assert [e["field"] for e in response.json()["errors"]] == [field], response.text
    assert runs(db) == before
    assert client.get(f"/api/runs/{rid}/shares", headers=users.ana).json()["items"] == []
    names = [t["name"] for t in client.get("/api/tokens", headers=users.ana).json()["items"]]
    assert names == ["test"]


def test_a_refused_nul_name_takes_no_rate_limit_slot(settings, db, users) -> None:  # type: ignore[no-untyped-def]
    one = settings.model_copy(update={"run_create_rate": "1/minute"})
    with TestClient(create_app(one, db), raise_server_exceptions=False) as client:
        for _ in range(3):
            bad = client.post("/api/runs", json={**SMALL_RUN, "name": NUL}, headers=users.ana)
            assert bad.status_code == 422
        assert client.post("/api/runs", json=SMALL_RUN, headers=users.ana).status_code == 201


def test_a_500_is_json_with_the_security_headers(settings, db) -> None:  # type: ignore[no-untyped-def]
    app = create_app(settings, db)

    def boom() -> None:
        raise RuntimeError("an unexpected failure")

    app.add_api_route("/api/boom", boom, methods=["GET"])
    with TestClient(app, raise_server_exceptions=False) as client:
        response = client.get("/api/boom")
    assert response.status_code == 500
    assert response.headers["content-type"] == "application/json"
    assert response.json() == {"detail": "internal server error", "errors": []}
    assert "an unexpected failure" not in response.text
    assert response.headers["content-security-policy"].startswith("default-src 'none'")
    assert response.headers["x-content-type-options"] == "nosniff"
    assert response.headers["x-frame-options"] == "DENY"
    assert response.headers["cache-control"] == "no-store"


def test_database_errors_do_not_carry_sql_parameters(db) -> None:  # type: ignore[no-untyped-def]
    """A failed statement's message (what an error log prints) names no bound value: the
    token lookups and digests of authentication are bound values."""
    from sqlalchemy import text

    for session_of in (db.read, db.write):
        with pytest.raises(Exception) as caught, session_of() as session:
            session.execute(
                text("SELECT no_such_column FROM api_tokens WHERE lookup = :lookup"),
                {"lookup": "0123456789abcdef-secret"},
            )
        assert "0123456789abcdef-secret" not in str(caught.value)
        assert "no_such_column" in str(caught.value)


# ---------------------------------------------------------------------- smaller points
@pytest.mark.parametrize("encoding", ["utf-16", "utf-16-le", "utf-32"])
def test_a_body_that_is_not_utf8_gets_a_422(client, users, db, settings, encoding) -> None:  # type: ignore[no-untyped-def]
    """Python's JSON parser reads UTF-16 and UTF-32 too; the API takes UTF-8 only."""
    body = json.dumps(SMALL_RUN).encode(encoding)
    response = client.post(
        "/api/runs", content=body, headers={**users.ana, "content-type": "application/json"}
    )
    assert response.status_code == 422, response.text
    assert response.json()["errors"][0]["field"] == "body"
    assert_nothing_queued(db, settings)


def test_unknown_warm_start_values_are_refused_naming_the_first(
    client, users, db, settings
) -> None:  # type: ignore[no-untyped-def]
    values = {"p_SOL": 0.01, "no_such_gain": 1.0, "another_unknown": 2.0}
    response = client.post(
        "/api/runs", json={**SMALL_RUN, "warm_start": {"values": values}}, headers=users.ana
    )
    assert response.status_code == 422, response.text
    (error,) = response.json()["errors"]
    assert error["field"].startswith("warm_start")
    assert "no_such_gain" in error["reason"] and "another_unknown" not in error["reason"]
    assert_nothing_queued(db, settings)


def test_a_405_names_every_method_the_path_allows(client, users) -> None:  # type: ignore[no-untyped-def]
    for method, path, allowed in [
        ("DELETE", "/api/runs", {"GET", "POST"}),
        ("PUT", "/api/tokens", {"GET", "POST"}),
        ("POST", "/api/runs/1", {"GET", "PATCH", "DELETE"}),
        ("GET", "/api/tokens/1", {"DELETE"}),
    ]:
        response = client.request(method, path, headers=users.ana)
        assert response.status_code == 405, (method, path)
        assert {m.strip() for m in response.headers["allow"].split(",")} == allowed, path
        assert response.json()["errors"] == []


def test_the_schema_declares_what_the_server_enforces(client) -> None:  # type: ignore[no-untyped-def]
    from catalogue import PRESETS

    schema = client.get("/api/openapi.json").json()
    components = schema["components"]["schemas"]
    create_body = components["RunCreate"]["properties"]
    assert create_body["preset"]["enum"] == list(PRESETS)
    free = next(s for s in create_body["free"]["anyOf"] if s.get("type") == "array")
    assert free["minItems"] == 1
    warm = components["WarmStart"]
    assert warm["minProperties"] == 1 and warm["maxProperties"] == 1
    recording = schema["paths"]["/api/runs/{run_id}/recordings/{which}"]["get"]
    (which,) = [p for p in recording["parameters"] if p["name"] == "which"]
    assert which["schema"]["pattern"] == r"^(latest|[0-9]{1,10})$"


def test_a_request_body_that_stalls_is_given_up(settings, db) -> None:  # type: ignore[no-untyped-def]
    """A client that sends its headers and then part of a body (or nothing) holds a request
    open: past `request_body_timeout_s` without a byte, the API answers and lets go."""
    import asyncio
    import concurrent.futures
    import time

    app = create_app(settings.model_copy(update={"request_body_timeout_s": 1.0}), db)
    sent: list[dict[str, Any]] = []

    async def call() -> float:
        first = True

        async def receive() -> dict[str, Any]:
            nonlocal first
            if first:
                first = False
                return {"type": "http.request", "body": b'{"preset": ', "more_body": True}
            await asyncio.sleep(3600)  # the rest never comes
            raise AssertionError("unreachable")

        async def send(message: dict[str, Any]) -> None:
            sent.append(message)

        scope = {
            "type": "http",
            "asgi": {"version": "3.0"},
            "http_version": "1.1",
            "method": "POST",
            "scheme": "http",
            "path": "/api/runs",
            "raw_path": b"/api/runs",
            "query_string": b"",
            "root_path": "",
            "headers": [(b"content-type", b"application/json"), (b"host", b"test")],
            "client": ("127.0.0.1", 1),
            "server": ("test", 80),
            "state": {},
        }
        started = time.monotonic()
        await asyncio.wait_for(app(scope, receive, send), 30)
        return time.monotonic() - started

    with concurrent.futures.ThreadPoolExecutor(1) as pool:
        took = pool.submit(asyncio.run, call()).result()
    assert took < 10
    start = next(m for m in sent if m["type"] == "http.response.start")
    assert start["status"] == 408
    body = b"".join(m.get("body", b"") for m in sent if m["type"] == "http.response.body")
    assert json.loads(body)["errors"][0]["field"] == "body"


def test_a_streaming_response_outlives_the_body_timeout() -> None:
    """Once the whole body has arrived, a response that waits for the client's disconnect (an
    event stream) is not cut at `request_body_timeout_s`."""
    import asyncio
    import concurrent.futures

    from backend.kit.limits import BodyLimit

    sent: list[dict[str, Any]] = []

    async def stream_app(scope, receive, send) -> None:  # type: ignore[no-untyped-def]
        await receive()  # the (empty) body
        await send({"type": "http.response.start", "status": 200, "headers": []})
        # listen for a disconnect for longer than the body timeout, as an SSE response does
        message = await receive()
        assert message["type"] == "http.disconnect"
        await send({"type": "http.response.body", "body": b"done", "more_body": False})

    async def call() -> None:
        calls = 0

        async def receive() -> dict[str, Any]:
            nonlocal calls
            calls += 1
            if calls == 1:
                return {"type": "http.request", "body": b"", "more_body": False}
            await asyncio.sleep(1.5)  # the client stays connected past the 0.5 s timeout
            return {"type": "http.disconnect"}

        async def send(message: dict[str, Any]) -> None:
            sent.append(message)

        app = BodyLimit(stream_app, max_bytes=1000, timeout_s=0.5)
        await app({"type": "http", "headers": []}, receive, send)

    with concurrent.futures.ThreadPoolExecutor(1) as pool:
        pool.submit(asyncio.run, call()).result()
    assert [m.get("status") for m in sent if m["type"] == "http.response.start"] == [200]
    assert sent[-1]["body"] == b"done"
