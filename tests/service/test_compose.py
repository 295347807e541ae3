"""docker-compose.yml, read (no Docker engine here): services, healthchecks, and that every
command it runs exists in this project."""

from __future__ import annotations

from pathlib import Path

import yaml

from backend.cli import build_parser

ROOT = Path(__file__).resolve().parents[2]


def compose() -> dict:  # type: ignore[type-arg]
    return yaml.safe_load((ROOT / "docker-compose.yml").read_text())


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
    env = data["services"]["api"]["environment"]
    assert env["GAITLAB_DATABASE_URL"].startswith("postgresql+psycopg://")
    assert "@postgres:5432/" in env["GAITLAB_DATABASE_URL"]
    assert env["GAITLAB_BROKER_URL"].startswith("redis://redis:6379")
    # a public bind needs configured auth: the stack refuses to start without a token
    assert ":?" in env["GAITLAB_ADMIN_TOKEN"]
    assert data["services"]["api"]["ports"] == ["127.0.0.1:8000:8000"]


def test_image_builds_from_this_tree() -> None:
    dockerfile = (ROOT / "Dockerfile").read_text()
    assert "uv sync --frozen" in dockerfile
    for line in dockerfile.splitlines():
        if line.startswith("COPY ") and " . ." not in line:
            for source in line.split()[1:-1]:
                assert (ROOT / source).exists(), source
    ignored = (ROOT / ".dockerignore").read_text().split()
    assert {".venv", "var", ".git"} <= set(ignored)
