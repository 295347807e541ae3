"""Who may do what: hashed tokens, share links that read one run, owners isolated from each
other, CORS closed by default, security headers, and the rate limit on creating runs."""

from __future__ import annotations

import hashlib
import sqlite3
import time
import uuid
from collections.abc import Iterator
from pathlib import Path

import pytest
from fastapi.testclient import TestClient
from sqlalchemy.engine import make_url

from backend.app import create_app
from backend.db import Database
from backend.kit.ratelimit import RateLimit
from backend.runs import pipeline
from backend.settings import Settings, parse_rate
from tests.service.conftest import SMALL_RUN, Users
from tests.service.factories import grow_history


def create(client: TestClient, headers: dict[str, str], **changes: object) -> int:
    response = client.post("/api/runs", json={**SMALL_RUN, **changes}, headers=headers)
    assert response.status_code == 201, response.text
    return int(response.json()["id"])


def finished_run(client: TestClient, db: Database, headers: dict[str, str]) -> int:
    """A run with two told generations, a recording, its source gait's recording, a model,
    and a terminal state."""
    rid = create(client, headers)
    grow_history(db, rid, 2, complete=True)
    trajectories = {
        "time": [0.0],
        "joint_angles_deg": {"pelvis_tilt": [0.0], "knee_flexion_l": [5.0]},
        "muscles": {"names": ["SOL_l"], "activation": {"SOL_l": [0.1]}},
    }
    document = {"cost": 1.0, "trajectories": trajectories, "gait_cycle": {"strides": 0}}
    with db.write() as session:
        pipeline.store_recording(session, rid, 1, 1.0, document, kept=3)
        pipeline.store_source_recording(session, rid, document)
    return rid


# ---------------------------------------------------------------------- tokens at rest
RUN_LENGTH = 8  # no run of this many characters of a secret may be stored


def database_dump(database_url: str) -> str:
    """Every stored value, as text: sqlite3's dump, or pg_dump's."""
    if database_url.startswith("sqlite"):
        with sqlite3.connect(make_url(database_url).database) as connection:
            return "\n".join(connection.iterdump())
    import subprocess

    target = make_url(database_url).set(drivername="postgresql")
    return subprocess.run(
        ["pg_dump", "--data-only", target.render_as_string(hide_password=False)],
        capture_output=True, text=True, check=True,
    ).stdout  # fmt: skip


def stored_runs_of(secret: str, dump: str, length: int = RUN_LENGTH) -> list[str]:
    """The runs of `length` characters of `secret` that appear in `dump`."""
    return [
        secret[i : i + length]
        for i in range(len(secret) - length + 1)
        if secret[i : i + length] in dump
    ]


def test_no_part_of_a_token_is_stored(client, users, db, database_url) -> None:  # type: ignore[no-untyped-def]
    rid = create(client, users.ana)
    share = client.post(f"/api/runs/{rid}/shares", headers=users.ana).json()["token"]
    laptop = client.post("/api/tokens", json={"name": "laptop"}, headers=users.ana).json()["token"]
    secrets = [users.admin_token, users.ana_token, users.ben_token, share, laptop]
    for secret in secrets[:3] + [laptop]:  # every one of them works...
        assert client.get("/api/me", headers=users.bearer(secret)).status_code == 200
    assert client.get(f"/api/runs/{rid}", headers=users.bearer(share)).status_code == 200
    # ...and no 8 consecutive characters of any of them are anywhere in the database
    dump = database_dump(database_url)
    for secret in secrets:
        assert stored_runs_of(secret, dump) == [], "a part of a secret is stored"
        assert hashlib.sha256(secret.encode()).hexdigest() in dump  # stored as its SHA-256
    # the probe sees what it looks for: a stored secret's runs are all found
    assert len(stored_runs_of(dump[1000:1040], dump)) == 40 - RUN_LENGTH + 1
    # a token that differs in its last character is refused
    almost = users.ana_token[:-1] + ("A" if users.ana_token[-1] != "A" else "B")
    assert client.get("/api/me", headers=users.bearer(almost)).status_code == 401


def test_tokens_are_compared_in_constant_time(client, users, db, monkeypatch) -> None:  # type: ignore[no-untyped-def]
    """Every authentication's decision is hmac.compare_digest's, on the full digests: with
    compare_digest answering no, a valid token is refused; with it answering as itself, each
    request compares once, the SHA-256 of the sent secret against the stored digest."""
    import hmac

    rid = create(client, users.ana)
    share = client.post(f"/api/runs/{rid}/shares", headers=users.ana).json()["token"]
    real = hmac.compare_digest
    calls: list[tuple[bytes, bytes]] = []

    def recording(a, b):  # type: ignore[no-untyped-def]
        calls.append((bytes(a), bytes(b)))
        return real(a, b)

    monkeypatch.setattr(hmac, "compare_digest", recording)
    for secret, path in [(users.ana_token, "/api/me"), (share, f"/api/runs/{rid}")]:
        calls.clear()
        assert client.get(path, headers=users.bearer(secret)).status_code == 200
        expected = hashlib.sha256(secret.encode()).hexdigest().encode()
        assert calls == [(expected, expected)]
    monkeypatch.setattr(hmac, "compare_digest", lambda a, b: False)
    assert client.get("/api/me", headers=users.bearer(users.ana_token)).status_code == 401
    assert client.get(f"/api/runs/{rid}", headers=users.bearer(share)).status_code == 401
    monkeypatch.setattr(hmac, "compare_digest", real)
    assert client.get("/api/me", headers=users.bearer(users.ana_token)).status_code == 200


def test_a_share_link_reads_exactly_one_run(client, users, db) -> None:  # type: ignore[no-untyped-def]
    rid = finished_run(client, db, users.ana)
    other = finished_run(client, db, users.ana)
    share = client.post(f"/api/runs/{rid}/shares", headers=users.ana).json()
    viewer = users.bearer(share["token"])
    reads = [
        "",
        "/generations",
        "/generations/0/candidates",
        "/best",
        "/recordings",
        "/recordings/latest",
        "/export?format=json",
        "/model",
        "/events",
    ]
    for tail in reads:
        assert client.get(f"/api/runs/{rid}{tail}", headers=viewer).status_code == 200, tail
        # and the same of another run: as if it did not exist
        response = client.get(f"/api/runs/{other}{tail}", headers=viewer)
        assert response.status_code == 404, (tail, response.text)
    # the event stream by query parameter (EventSource cannot send headers)
    events = client.get(f"/api/runs/{rid}/events?access_token={share['token']}")
    assert events.status_code == 200 and "event: generation" in events.text
    assert client.get(f"/api/runs/{other}/events?access_token={share['token']}").status_code == 404
    # no listing, no account, no change
    for path in ("/api/runs", "/api/me", "/api/tokens", "/api/users", f"/api/runs/{rid}/shares"):
        assert client.get(path, headers=viewer).status_code == 403, path
    for action in ("pause", "resume", "cancel", "clone", "shares"):
        assert client.post(f"/api/runs/{rid}/{action}", headers=viewer).status_code == 403
    assert client.post("/api/runs", json=SMALL_RUN, headers=viewer).status_code == 403
    assert client.post("/api/tokens", json={}, headers=viewer).status_code == 403
    assert client.delete(f"/api/shares/{share['id']}", headers=viewer).status_code == 403
    # a query credential is for reading only
    assert client.post(f"/api/runs/{rid}/cancel?access_token={share['token']}").status_code == 401
    assert client.get(f"/api/runs/{rid}", headers=users.ana).json()["state"] == "COMPLETED"
    # revoked: nothing at all
    assert client.delete(f"/api/shares/{share['id']}", headers=users.ana).status_code == 204
    for tail in reads:
        assert client.get(f"/api/runs/{rid}{tail}", headers=viewer).status_code == 401


# ---------------------------------------------------------------------- owners
def run_operations(client: TestClient) -> list[tuple[str, str]]:
    """(method, path) of every operation on one run, from the OpenAPI schema."""
    schema = client.get("/api/openapi.json").json()
    return [
        (method.upper(), path)
        for path, item in schema["paths"].items()
        if path.startswith("/api/runs/{run_id}")
        for method in item
    ]


def test_owners_are_isolated_from_each_other(client, users, db) -> None:  # type: ignore[no-untyped-def]
    ana_run = finished_run(client, db, users.ana)
    ben_run = finished_run(client, db, users.ben)
    share = client.post(f"/api/runs/{ana_run}/shares", headers=users.ana).json()
    operations = run_operations(client)
    assert len(operations) >= 15
    for method, path in operations:
        url = path.format(run_id=ana_run, index=0, which="latest", format="mot")
        body = {} if method in ("POST", "PATCH") else None
        response = client.request(method, url, json=body, headers=users.ben)
        assert response.status_code == 404, (method, url, response.text)
        if method == "GET":  # the owner and an admin do read it
            for reader in (users.ana, users.admin):
                assert client.get(url, headers=reader).status_code == 200, url
    # listing: each owner sees their own runs; an admin sees all
    listed = {r["id"] for r in client.get("/api/runs", headers=users.ben).json()["items"]}
    assert listed == {ben_run}
    assert client.get("/api/runs?owner=ana", headers=users.ben).json()["items"] == []
    everything = client.get("/api/runs", headers=users.admin).json()["items"]
    assert {r["id"] for r in everything} == {ana_run, ben_run}
    # another owner's share link cannot be revoked, nor their tokens
    assert client.delete(f"/api/shares/{share['id']}", headers=users.ben).status_code == 404
    ben_tokens = client.get("/api/tokens", headers=users.ben).json()["items"]
    token_id = ben_tokens[0]["id"]
    assert client.delete(f"/api/tokens/{token_id}", headers=users.ana).status_code == 404
    assert client.get("/api/me", headers=users.ben).status_code == 200
    # nor their best parameters reached through a warm start
    response = client.post(
        "/api/runs", json={**SMALL_RUN, "warm_start": {"run_id": ana_run}}, headers=users.ben
    )
    assert response.status_code == 422
    assert response.json()["errors"][0]["field"] == "warm_start.run_id"
    assert "does not exist" in response.json()["errors"][0]["reason"]
    # nothing of ana's changed
    run = client.get(f"/api/runs/{ana_run}", headers=users.ana).json()
    assert run["state"] == "COMPLETED" and run["progress"]["generation"] == 2
    shares = client.get(f"/api/runs/{ana_run}/shares", headers=users.ana).json()["items"]
    assert [s["revoked_at"] for s in shares] == [None]
    assert len(client.get("/api/runs", headers=users.admin).json()["items"]) == 2


def test_a_lab_that_shares_its_runs_still_keeps_changes_to_the_owner(
    tmp_path: Path, settings: Settings, db: Database
) -> None:
    lab = settings.model_copy(update={"run_visibility": "lab"})
    users = Users(db)
    with TestClient(create_app(lab, db)) as client:
        rid = finished_run(client, db, users.ana)
        assert client.get(f"/api/runs/{rid}", headers=users.ben).status_code == 200
        assert client.get(f"/api/runs/{rid}/generations", headers=users.ben).status_code == 200
        for action in ("pause", "resume", "cancel", "shares"):
            assert client.post(f"/api/runs/{rid}/{action}", headers=users.ben).status_code == 403
        clone = client.post(f"/api/runs/{rid}/clone", json={}, headers=users.ben)
        assert clone.status_code == 201 and clone.json()["owner"]["name"] == "ben"


# ---------------------------------------------------------------------- CORS and headers
def test_cors_is_closed_by_default(client, users) -> None:  # type: ignore[no-untyped-def]
    foreign = {"Origin": "https://evil.example"}
    for response in (
        client.get("/api/runs", headers={**users.ana, **foreign}),
        client.get("/api/health", headers=foreign),
        client.options(
            "/api/runs",
            headers={
                **foreign,
                "Access-Control-Request-Method": "POST",
                "Access-Control-Request-Headers": "authorization",
            },
        ),
    ):
        assert "access-control-allow-origin" not in response.headers
        assert "access-control-allow-credentials" not in response.headers


def test_cors_opens_to_the_configured_origins_only(settings: Settings, db: Database) -> None:
    users = Users(db)
    opened = settings.model_copy(update={"cors_origins": ["https://lab.example"]})
    with TestClient(create_app(opened, db)) as client:
        ok = client.get("/api/runs", headers={**users.ana, "Origin": "https://lab.example"})
        assert ok.headers["access-control-allow-origin"] == "https://lab.example"
        evil = client.get("/api/runs", headers={**users.ana, "Origin": "https://evil.example"})
        assert "access-control-allow-origin" not in evil.headers


def test_security_headers_on_pages_and_the_api(client, users) -> None:  # type: ignore[no-untyped-def]
    for path in ("/", "/new", "/runs/3", "/share/gls_abc", "/static/js/api.js"):
        page = client.get(path)
        csp = page.headers["content-security-policy"]
        assert "default-src 'self'" in csp and "frame-ancestors 'none'" in csp, path
        assert "script-src 'self'" in csp and "'unsafe-eval'" not in csp
        assert page.headers["x-frame-options"] == "DENY"
        assert page.headers["x-content-type-options"] == "nosniff"
        assert page.headers["referrer-policy"] == "no-referrer"
    big = b"{" + b" " * (2 << 20) + b"}"
    for response in (
        client.get("/api/runs", headers=users.ana),
        client.get("/api/health"),
        client.get("/api/runs"),  # a 401
        client.post("/api/runs", content=big, headers=users.ana),  # the body limit's 422
        client.post("/api/tokens", json={}, headers=users.ana),  # carries a new secret
    ):
        headers = response.headers
        assert headers["content-security-policy"] == "default-src 'none'; frame-ancestors 'none'"
        assert headers["x-frame-options"] == "DENY"
        assert headers["x-content-type-options"] == "nosniff"
        assert headers["referrer-policy"] == "no-referrer"
        assert headers["cache-control"] == "no-store"
    assert client.get("/api/runs").headers["www-authenticate"] == "Bearer"


# ---------------------------------------------------------------------- rate limit
def limited(settings: Settings, rate: str, **changes: object) -> Settings:
    return settings.model_copy(update={"run_create_rate": rate, **changes})


def test_creating_runs_is_rate_limited_per_user(settings: Settings, db: Database) -> None:
    users = Users(db)
    with TestClient(create_app(limited(settings, "3/minute"), db)) as client:
        first = create(client, users.ana)
        create(client, users.ana)
        assert (
            client.post(f"/api/runs/{first}/clone", json={}, headers=users.ana).status_code == 201
        )
        refused = client.post("/api/runs", json=SMALL_RUN, headers=users.ana)
        assert refused.status_code == 429
        assert 1 <= int(refused.headers["retry-after"]) <= 60
        detail = refused.json()["detail"]
        assert "retry in" in detail and "GAITLAB_RUN_CREATE_RATE" in detail
        assert refused.json()["errors"] == []
        assert (
            client.post(f"/api/runs/{first}/clone", json={}, headers=users.ana).status_code == 429
        )
        # a fresh token of the same user shares the user's allowance...
        laptop = client.post("/api/tokens", json={}, headers=users.ana).json()["token"]
        again = client.post("/api/runs", json=SMALL_RUN, headers=users.bearer(laptop))
        assert again.status_code == 429
        # ...and another user has their own
        create(client, users.ben)
        # invalid runs are refused for what they are, not counted, and not stored
        bad = client.post("/api/runs", json={**SMALL_RUN, "popsize": 0}, headers=users.ben)
        assert bad.status_code == 422
        assert client.get("/api/runs?owner=me", headers=users.ana).json()["total"] == 3


def test_the_window_moves(settings: Settings) -> None:
    """A moving window: a hit leaves it exactly `window` after it was counted."""
    limiter = RateLimit(parse_rate("2/2s"), None, "test")  # type: ignore[arg-type]
    assert limiter.hit("t") is None
    time.sleep(0.5)
    assert limiter.hit("t") is None
    wait = limiter.hit("t")
    assert wait is not None and 1.0 <= wait <= 1.6  # the first hit leaves at 2 s
    assert limiter.hit("other") is None
    time.sleep(wait + 0.1)
    assert limiter.hit("t") is None
    assert limiter.hit("t") is not None  # the second hit is still in


def test_creating_tokens_is_capped(settings: Settings, db: Database) -> None:
    """Sixty tokens in one burst were all granted: token creation has a rate per user, and a
    user holds a bounded number of tokens that are not revoked."""
    users = Users(db)
    capped = settings.model_copy(
        update={"token_create_rate": "3/minute", "max_tokens_per_user": 50}
    )
    with TestClient(create_app(capped, db)) as client:
        for _ in range(3):
            assert client.post("/api/tokens", json={}, headers=users.ana).status_code == 201
        refused = client.post("/api/tokens", json={}, headers=users.ana)
        assert refused.status_code == 429 and int(refused.headers["retry-after"]) >= 1
        assert "GAITLAB_TOKEN_CREATE_RATE" in refused.json()["detail"]
        assert client.post("/api/tokens", json={}, headers=users.ben).status_code == 201
        assert len(client.get("/api/tokens", headers=users.ana).json()["items"]) == 4
    few = settings.model_copy(update={"max_tokens_per_user": 3})
    with TestClient(create_app(few, db)) as client:
        # ben holds 2 (the fixture's and one above): one more, then 409 naming the limit
        assert client.post("/api/tokens", json={}, headers=users.ben).status_code == 201
        refused = client.post("/api/tokens", json={}, headers=users.ben)
        assert refused.status_code == 409
        assert "GAITLAB_MAX_TOKENS_PER_USER" in refused.json()["detail"]
        items = client.get("/api/tokens", headers=users.ben).json()["items"]
        assert len(items) == 3
        assert client.delete(f"/api/tokens/{items[-1]['id']}", headers=users.ben).status_code == 204
        assert client.post("/api/tokens", json={}, headers=users.ben).status_code == 201


def test_runs_queued_or_running_are_capped_per_user(settings: Settings, db: Database) -> None:
    users = Users(db)
    capped = limited(settings, "off", max_active_runs=2)
    with TestClient(create_app(capped, db)) as client:
        first = create(client, users.ana)
        create(client, users.ana)
        for refused in (
            client.post("/api/runs", json=SMALL_RUN, headers=users.ana),
            client.post(f"/api/runs/{first}/clone", json={}, headers=users.ana),
        ):
            assert refused.status_code == 409, refused.text
            detail = refused.json()["detail"]
            assert "GAITLAB_MAX_ACTIVE_RUNS" in detail and "2" in detail
        create(client, users.ben)  # another user's runs are theirs
        assert client.get("/api/runs?owner=me", headers=users.ana).json()["total"] == 2
        cancel = client.post(f"/api/runs/{first}/cancel", headers=users.ana)
        assert cancel.status_code == 200
        create(client, users.ana)  # a finished run frees its place


@pytest.fixture
def redis_url() -> Iterator[str]:
    import redis

    url = "redis://127.0.0.1:6379/14"
    try:
        redis.Redis.from_url(url).ping()
    except redis.RedisError:
        pytest.skip("Redis is not running on 127.0.0.1:6379")
    yield url


@pytest.mark.redis
def test_the_rate_limit_holds_across_api_processes_on_redis(
    settings: Settings, db: Database, redis_url: str
) -> None:
    """Two apps (two API processes) on one Redis share each user's window."""
    import redis

    users = Users(db)
    shared = limited(settings, "3/minute", redis_url=redis_url)
    try:
        with (
            TestClient(create_app(shared, db)) as one,
            TestClient(create_app(shared, db)) as two,
        ):
            create(one, users.ana)
            create(two, users.ana)
            create(one, users.ana)
            refused = two.post("/api/runs", json=SMALL_RUN, headers=users.ana)
            assert refused.status_code == 429 and int(refused.headers["retry-after"]) >= 1
            create(two, users.ben)
    finally:
        client = redis.Redis.from_url(redis_url)
        for key in client.scan_iter("gaitlab:rate*"):
            client.delete(key)


@pytest.mark.redis
def test_a_short_window_lets_runs_through_again(
    settings: Settings, db: Database, redis_url: str
) -> None:
    """The window slides: refused inside it, let through once the first run leaves it. The
    window is a few seconds so that a loaded machine's slow first request still lands in it."""
    users = Users(db)
    rate = limited(settings, "1/4s", redis_url=redis_url)
    rate = rate.model_copy(update={"deployment": uuid.uuid4().hex})  # a window of its own
    with TestClient(create_app(rate, db)) as client:
        create(client, users.ana)
        assert client.post("/api/runs", json=SMALL_RUN, headers=users.ana).status_code == 429
        deadline = time.monotonic() + 30
        while client.post("/api/runs", json=SMALL_RUN, headers=users.ana).status_code == 429:
            assert time.monotonic() < deadline, "the window never slid"
            time.sleep(0.2)


# ---------------------------------------------------------------------- the fixed admin token
def test_a_revoked_admin_token_stays_revoked_across_migrations(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    """compose runs `gaitlab migrate` on every start with GAITLAB_ADMIN_TOKEN set: a token an
    admin revoked must not come back, and a new value of the setting must work."""
    from backend import cli
    from backend.settings import get_settings

    url = f"sqlite:///{tmp_path / 'admin.sqlite'}"
    first = "gla_" + uuid.uuid4().hex + "first"
    monkeypatch.setenv("GAITLAB_DATABASE_URL", url)
    monkeypatch.setenv("GAITLAB_VAR_DIR", str(tmp_path / "var"))
    monkeypatch.setenv("GAITLAB_ADMIN_TOKEN", first)

    def migrate() -> Settings:
        get_settings.cache_clear()
        assert cli.main(["migrate"]) == 0
        return get_settings()

    try:
        settings = migrate()
        database = Database(url)
        with TestClient(create_app(settings, database)) as client:
            admin = {"Authorization": f"Bearer {first}"}
            assert client.get("/api/me", headers=admin).status_code == 200
            mine = client.get("/api/tokens", headers=admin).json()["items"]
            assert client.delete(f"/api/tokens/{mine[0]['id']}", headers=admin).status_code == 204
            assert client.get("/api/me", headers=admin).status_code == 401
        capsys.readouterr()
        migrate()  # the next start: it says so instead of calling the token valid
        said = capsys.readouterr()
        assert "revoked and stays revoked" in said.out + said.err
        assert "is valid" not in said.out + said.err
        with TestClient(create_app(settings, database)) as client:
            assert client.get("/api/me", headers=admin).status_code == 401
        second = "gla_" + uuid.uuid4().hex + "second"
        monkeypatch.setenv("GAITLAB_ADMIN_TOKEN", second)
        capsys.readouterr()
        settings = migrate()  # the operator chose a new value
        assert "is valid" in capsys.readouterr().out
        with TestClient(create_app(settings, database)) as client:
            assert client.get("/api/me", headers=admin).status_code == 401
            me = client.get("/api/me", headers={"Authorization": f"Bearer {second}"})
            assert me.status_code == 200 and me.json()["is_admin"]
        database.dispose()
    finally:
        get_settings.cache_clear()


def test_only_runs_created_count_against_the_rate_limit(settings: Settings, db: Database) -> None:
    """Requests the service refuses (an unknown controller, a run to start from that does not
    exist or has no best yet, a clone of a run that does not exist) take no slot."""
    users = Users(db)
    with TestClient(create_app(limited(settings, "2/minute"), db)) as client:
        first = create(client, users.ana)
        for body in [
            {**SMALL_RUN, "warm_start": {"controller": "no-such-controller"}},
            {**SMALL_RUN, "warm_start": {"run_id": 999_999}},
            {**SMALL_RUN, "warm_start": {"run_id": first}},  # no best parameters yet
        ]:
            for _ in range(3):
                refused = client.post("/api/runs", json=body, headers=users.ana)
                assert refused.status_code == 422, refused.text
        for _ in range(3):
            missing = client.post("/api/runs/999999/clone", json={}, headers=users.ana)
            assert missing.status_code == 404
            bad = client.post(
                f"/api/runs/{first}/clone",
                json={"warm_start": {"controller": "no-such-controller"}},
                headers=users.ana,
            )
            assert bad.status_code == 422
        assert (
            client.post(f"/api/runs/{first}/clone", json={}, headers=users.ana).status_code == 201
        )
        assert client.post("/api/runs", json=SMALL_RUN, headers=users.ana).status_code == 429
