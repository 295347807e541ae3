"""docker-compose.yml (and docker-compose.multihost.yml), read (no Docker engine here):
services, healthchecks, that every command it runs exists in this project, and what workers on
other hosts rely on."""

from __future__ import annotations

import re
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import pytest
import yaml

from backend.cli import build_parser
from backend.settings import Settings

ROOT = Path(__file__).resolve().parents[2]
#: an innermost ${NAME}, ${NAME:-default} or ${NAME:?error} (its default holds no other)
VARIABLE = re.compile(r"\$\{(\w+)(?::([-?])([^${}]*))?\}")
#: what a worker host sets: the first host's servers
WORKER_HOST = {
    "GAITLAB_DATABASE_URL": "postgresql+psycopg://gaitlab:pw@10.0.0.5:5432/gaitlab",
    "GAITLAB_BROKER_URL": "redis://10.0.0.5:6379/0",
    "GAITLAB_REDIS_URL": "redis://10.0.0.5:6379/1",
}


def compose(name: str = "docker-compose.yml") -> dict:  # type: ignore[type-arg]
    return yaml.safe_load((ROOT / name).read_text())


def interpolate(text: str, env: Mapping[str, str]) -> str:
    """Compose's interpolation of `text` under `env`, for the forms this project's files use
    (innermost first: a default may hold a variable); a required variable unset is a KeyError."""
    while match := VARIABLE.search(text):
        name, kind, word = match.groups()
        value = env.get(name, "")
        if not value and kind == "?":
            raise KeyError(f"{name}: {word}")
        if not value and kind == "-":
            value = word
        text = text[: match.start()] + value + text[match.end() :]
    return text


def resolved(service: dict[str, Any], env: Mapping[str, str]) -> dict[str, str]:
    return {k: interpolate(str(v), env) for k, v in (service.get("environment") or {}).items()}


def gaitlab_commands() -> set[str]:
    parser = build_parser()
    sub = next(a for a in parser._actions if a.dest == "command")
    return set(sub.choices)  # type: ignore[arg-type]


def test_services_and_healthchecks() -> None:
    services = compose()["services"]
    assert set(services) == {"postgres", "redis", "migrate", "api", "worker"}
    for name in ("postgres", "redis", "api", "worker"):
        test = services[name]["healthcheck"]["test"]
        assert test[0] in {"CMD", "CMD-SHELL"} and len(test) > 1
    assert services["migrate"]["restart"] == "no"
    for name in ("api", "worker"):
        depends = services[name]["depends_on"]
        assert depends["migrate"]["condition"] == "service_completed_successfully"
        assert depends["redis"]["condition"] == "service_healthy"
    assert services["migrate"]["depends_on"]["postgres"]["condition"] == "service_healthy"


def test_worker_scales() -> None:
    worker = compose()["services"]["worker"]
    # --scale worker=N needs no fixed name and no host port
    assert "container_name" not in worker and "ports" not in worker


def test_commands_exist_in_the_project() -> None:
    services = compose()["services"]
    known = gaitlab_commands()
    parser = build_parser()
    for name in ("migrate", "api", "worker"):
        command = services[name]["command"]
        assert command[0] == "gaitlab" and command[1] in known
        parser.parse_args(command[1:])  # its options parse
    pyproject = (ROOT / "pyproject.toml").read_text()
    assert 'gaitlab = "backend.cli:main"' in pyproject
    check = services["worker"]["healthcheck"]["test"][1]
    assert "worker.celery_app:app" in check and (ROOT / "worker" / "celery_app.py").exists()
    assert "/api/health" in " ".join(services["api"]["healthcheck"]["test"])


def test_configuration_points_at_the_services() -> None:
    data = compose()
    for name in ("migrate", "api", "worker"):
        env = resolved(data["services"][name], {})
        assert env["GAITLAB_DATABASE_URL"] == (
            "postgresql+psycopg://gaitlab:gaitlab@postgres:5432/gaitlab"
        )
        assert env["GAITLAB_BROKER_URL"] == "redis://redis:6379/0"
        assert env["GAITLAB_REDIS_URL"] == "redis://redis:6379/1"
    password = {"GAITLAB_POSTGRES_PASSWORD": "pw"}
    assert ":pw@postgres:" in resolved(data["services"]["api"], password)["GAITLAB_DATABASE_URL"]
    assert resolved(data["services"]["postgres"], password)["POSTGRES_PASSWORD"] == "pw"
    assert data["services"]["api"]["ports"] == ["127.0.0.1:8000:8000"]
    # a public bind needs configured auth: without GAITLAB_ADMIN_TOKEN the API gets an empty
    # one, and refuses to start
    api = resolved(data["services"]["api"], {})
    assert api["GAITLAB_ADMIN_TOKEN"] == ""
    assert (
        resolved(data["services"]["api"], {"GAITLAB_ADMIN_TOKEN": "gla_x"})["GAITLAB_ADMIN_TOKEN"]
        == "gla_x"
    )
    command = data["services"]["api"]["command"]
    host = command[command.index("--host") + 1]
    with pytest.raises(ValueError, match="set GAITLAB_ADMIN_TOKEN"):
        Settings(_env_file=None, host=host, admin_token=api["GAITLAB_ADMIN_TOKEN"]).check_bind()


def test_a_worker_on_another_host_needs_only_the_servers_urls() -> None:
    """`docker compose up -d --no-deps --scale worker=N worker` on a host of its own: compose
    interpolates the whole file, so no variable may be required that a worker host would
    have to set (the admin's token is the API's); the worker takes the database and broker
    from the environment, and has no volume or port of the first host."""
    text = (ROOT / "docker-compose.yml").read_text()
    assert not [m.group(0) for m in VARIABLE.finditer(text) if m.group(2) == "?"]
    worker = compose()["services"]["worker"]
    assert resolved(worker, WORKER_HOST) == {**resolved(worker, {}), **WORKER_HOST}
    assert "GAITLAB_ADMIN_TOKEN" not in resolved(worker, {})
    assert not any(key in worker for key in ("volumes", "volumes_from", "ports", "env_file"))
    # --no-deps: what it waits for on the first host is not started on a worker host
    assert set(worker["depends_on"]) == {"migrate", "redis"}
    assert "GAITLAB_VAR_DIR" not in resolved(worker, {})  # its own, the image's


def test_the_first_host_publishes_postgres_and_redis_for_the_workers() -> None:
    override = compose("docker-compose.multihost.yml")["services"]
    assert set(override) == {"postgres", "redis"}
    env = {"GAITLAB_SERVICES_ADDRESS": "10.0.0.5", "GAITLAB_POSTGRES_PASSWORD": "pw"}
    ports = {name: [interpolate(p, env) for p in override[name]["ports"]] for name in override}
    assert ports == {"postgres": ["10.0.0.5:5432:5432"], "redis": ["10.0.0.5:6379:6379"]}
    assert resolved(override["postgres"], env) == {"POSTGRES_PASSWORD": "pw"}
    # an address and a password of one's own are required: no server is published by default

    def published(env: dict[str, str]) -> list[str]:
        return [
            interpolate(str(value), env)
            for service in override.values()
            for value in [*service["ports"], *(service.get("environment") or {}).values()]
        ]

    assert published(env) == ["10.0.0.5:5432:5432", "pw", "10.0.0.5:6379:6379"]
    for missing in env:
        with pytest.raises(KeyError, match=missing):
            published({**env, missing: ""})
    # the base file publishes neither
    base = compose()["services"]
    assert "ports" not in base["postgres"] and "ports" not in base["redis"]


def test_image_builds_from_this_tree() -> None:
    dockerfile = (ROOT / "Dockerfile").read_text()
    assert "uv sync --frozen" in dockerfile
    for line in dockerfile.splitlines():
        if line.startswith("COPY ") and " . ." not in line:
            for source in line.split()[1:-1]:
                assert (ROOT / source).exists(), source
    ignored = (ROOT / ".dockerignore").read_text().split()
    assert {".venv", "var", ".git"} <= set(ignored)
