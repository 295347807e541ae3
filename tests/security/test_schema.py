"""schemathesis against the OpenAPI schema, in process on a throwaway database, SQLite and
PostgreSQL (which refuses inputs SQLite takes, such as NUL characters): every operation, with
the owner's token and with none, positive and negative inputs; no 500 and no status code,
content type, header or body the schema does not document. No operation is skipped silently:
each runs its positive examples, and only an operation with no input at all may have no
negative ones.

Bounded and deterministic: a fixed number of examples per operation, derandomized Hypothesis,
no shrinking. The read-only operations go first on finished runs (an event stream of a live
run would not end), then the ones that change things, revoking tokens last.
"""

from __future__ import annotations

import warnings
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from fastapi.testclient import TestClient
from hypothesis import HealthCheck, Phase, given, settings
from hypothesis.errors import Unsatisfiable

from backend.app import create_app
from backend.auth import service as auth
from backend.db import Database, database_for, upgrade
from backend.runs import pipeline
from backend.settings import Settings
from tests.service.conftest import (
    PG_SERVER,
    create_pg_database,
    drop_pg_database,
    postgres_available,
)
from tests.service.factories import grow_history

schemathesis = pytest.importorskip("schemathesis")
from schemathesis import GenerationMode  # noqa: E402
from schemathesis.checks import not_a_server_error  # noqa: E402
from schemathesis.specs.openapi.checks import (  # noqa: E402
    content_type_conformance,
    negative_data_rejection,
    response_headers_conformance,
    response_schema_conformance,
    status_code_conformance,
)

CHECKS = [
    not_a_server_error,
    status_code_conformance,
    content_type_conformance,
    response_headers_conformance,
    response_schema_conformance,
    negative_data_rejection,
]
EXAMPLES = 20  # per operation, generation mode and credential
RUN = {"preset": "planar-walk-1.25", "popsize": 4, "generations": 2, "duration": 0.3}
ORDER = {"GET": 0, "POST": 1, "PATCH": 1, "DELETE": 2}
WARNINGS: list[str] = []  # what schemathesis or Hypothesis warned about while exploring


class Api:
    def __init__(self, tmp: Path, url: str):
        upgrade(url)
        self.settings = Settings(
            _env_file=None,
            var_dir=tmp / "var",
            database_url=url,
            broker_url="filesystem://",
            sse_poll_interval_s=0.02,
            sse_ping_interval_s=0.1,
        )
        self.db: Database = database_for(self.settings)
        with self.db.write() as session:
            ana = auth.create_user(session, "ana")
            ben = auth.create_user(session, "ben")
            _, self.owner_token = auth.issue_token(session, ana, "schemathesis")
            _, ben_token = auth.issue_token(session, ben, "other")
        self.app = create_app(self.settings, self.db)
        with TestClient(self.app) as client:
            owner = {"Authorization": f"Bearer {self.owner_token}"}
            self.run_id = client.post("/api/runs", json=RUN, headers=owner).json()["id"]
            other = {"Authorization": f"Bearer {ben_token}"}
            other_run = client.post("/api/runs", json=RUN, headers=other).json()["id"]
            self.share_id = client.post(f"/api/runs/{self.run_id}/shares", headers=owner).json()[
                "id"
            ]
        # finished runs with a history, a recording and a model: their streams end
        grow_history(self.db, self.run_id, 2, complete=True)
        grow_history(self.db, other_run, 1, complete=True)
        with self.db.write() as session:
            document = {"cost": 1.0, "trajectories": {"time": [0.0]}, "gait_cycle": {}}
            pipeline.store_recording(session, self.run_id, 1, 1.0, document, kept=3)


@pytest.fixture(
    scope="module", params=["sqlite", pytest.param("postgres", marks=pytest.mark.postgres)]
)
def api(request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory) -> Iterator[Api]:
    tmp = tmp_path_factory.mktemp("schemathesis")
    if request.param == "sqlite":
        served = Api(tmp, f"sqlite:///{tmp / 'gaitlab.sqlite'}")
        yield served
        served.db.dispose()
        return
    if not postgres_available():
        pytest.skip("PostgreSQL is not running on 127.0.0.1:5432")
    name = create_pg_database()
    try:
        served = Api(tmp, PG_SERVER + name)
        yield served
        served.db.dispose()
    finally:
        drop_pg_database(name)


def _has_input(operation: Any) -> bool:
    return any(
        len(list(group))
        for group in (
            operation.path_parameters,
            operation.query,
            operation.headers,
            operation.body,
        )
    )


def _explore(operation: Any, strategy: Any, headers: dict[str, str]) -> tuple[str | None, int]:
    """Run the examples; the first failure's report (or None), and how many were sent."""
    sent_count = 0

    @settings(
        max_examples=EXAMPLES,
        derandomize=True,
        database=None,
        deadline=None,
        phases=[Phase.explicit, Phase.generate],
        suppress_health_check=list(HealthCheck),
    )
    @given(case=strategy)
    def check(case: Any) -> None:
        nonlocal sent_count
        sent = {k: v for k, v in (case.headers or {}).items() if k.lower() != "authorization"}
        case.headers = {**sent, **headers}
        sent_count += 1
        case.call_and_validate(checks=CHECKS)

    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            check()
        WARNINGS.extend(
            f"{operation.label}: {w.category.__name__}: {w.message}"
            for w in caught
            if "schemathesis" in w.filename or "hypothesis" in w.filename
        )
    except Unsatisfiable:  # no negative input exists: counted, and checked by the caller
        return None, sent_count
    except (Exception, BaseExceptionGroup) as exc:  # a schemathesis failure report
        return f"{operation.label}: {exc}", sent_count
    return None, sent_count


@pytest.mark.timeout(900)
def test_every_operation_conforms_to_the_schema(api: Api) -> None:
    schema = schemathesis.openapi.from_asgi("/api/openapi.json", api.app)
    operations = sorted(
        (result.ok() for result in schema.get_all_operations()),
        key=lambda op: (ORDER[op.method.upper()], "token" in op.path, op.path),
    )
    assert len(operations) >= 30
    fixed = {
        "run_id": api.run_id,
        "index": 0,
        "which": "latest",
        "share_id": api.share_id,
        "name": "walk-1.25",  # a controller of the library
    }
    credentials = {"owner": {"Authorization": f"Bearer {api.owner_token}"}, "none": {}}
    WARNINGS.clear()
    failures = []
    sent: dict[tuple[str, str], int] = {}
    for operation in operations:
        names = {p.name for p in operation.path_parameters}
        for mode in (GenerationMode.POSITIVE, GenerationMode.NEGATIVE):
            for headers in credentials.values():
                strategy = operation.as_strategy(generation_mode=mode)
                failure, count = _explore(operation, strategy, headers)
                failures.append(failure)
                key = (operation.label, mode.value)
                sent[key] = sent.get(key, 0) + count
        if names and names <= set(fixed):  # the seeded run's own resources, as its owner
            path = {name: fixed[name] for name in names}
            strategy = operation.as_strategy(path_parameters=path)
            failure, count = _explore(operation, strategy, credentials["owner"])
            failures.append(failure)
            sent[(operation.label, "fixed")] = count
    found = [f for f in failures if f]
    assert not found, "\n\n".join(found)
    assert not WARNINGS, "\n".join(sorted(set(WARNINGS)))
    # nothing skipped: every operation sent positive examples, and every one with an input
    # sent negative ones too
    unexplored = [
        f"{operation.label} ({mode.value})"
        for operation in operations
        for mode in (GenerationMode.POSITIVE, GenerationMode.NEGATIVE)
        if sent[(operation.label, mode.value)] == 0
        and (mode is GenerationMode.POSITIVE or _has_input(operation))
    ]
    assert not unexplored, f"operations that sent no example: {unexplored}"
    assert sum(sent.values()) >= len(operations) * EXAMPLES * 2
