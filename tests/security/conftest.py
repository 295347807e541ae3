"""The security tests use the service tests' fixtures: a real database, the app, users."""

from tests.service.conftest import (  # noqa: F401  (fixtures)
    Users,
    client,
    database_url,
    db,
    pg_url,
    settings,
    sqlite_template,
    users,
)
