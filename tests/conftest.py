"""How the suite spreads over processes (`pytest -n N --dist loadgroup`, as `make test` runs it).

Each test file is one group, so that its module- and session-scoped stacks start once and its
tests keep the order they were written for. The files that share the system Redis server's
global state (its numbered databases, and its pub/sub channels, which no database number
separates) form one group, so that no two of them run at the same time.
"""

from __future__ import annotations

import pytest

#: files on the system Redis (127.0.0.1:6379): rate-limit counters (database 14), event
#: wake-ups on pub/sub (15, and the production stack's), a Celery broker (0)
SYSTEM_REDIS = frozenset(
    {
        "tests/security/test_access.py",
        "tests/security/test_revocation.py",
        "tests/service/test_hub.py",
        "tests/service/test_e2e.py",
    }
)


def xdist_group(nodeid: str) -> str:
    """The group a test runs in: its file's, or the system Redis files' one."""
    path = nodeid.split("::", 1)[0]
    return "system-redis" if path in SYSTEM_REDIS else path


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    for item in items:
        item.add_marker(pytest.mark.xdist_group(xdist_group(item.nodeid)))
