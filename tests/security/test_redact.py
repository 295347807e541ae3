"""Log redaction sees through percent-encoding: the server decodes `access%5Ftoken=gla%5F…`
into the same credential, so the log line must not keep it either."""

from __future__ import annotations

import logging

import pytest

from backend.kit.redact import FILTER, HIDDEN, redact

SECRET = "gla_" + "S3cretPart0123456789abcdef"
SHARE = "gls_" + "Sh4redPart0123456789abcdef"


def encode_all(text: str) -> str:
    return "".join(f"%{ord(c):02X}" for c in text)


@pytest.mark.parametrize(
    "line",
    [
        f"GET /api/runs/1/events?access%5Ftoken={SECRET.replace('_', '%5F')} HTTP/1.1",
        f"GET /api/runs/1/events?access%5ftoken={SECRET} HTTP/1.1",
        "GET /api/runs/1/events?%61ccess_token=opaque-operator-token-123 HTTP/1.1",
        f"GET /?%74oken={encode_all('operator-chosen-secret')} HTTP/1.1",
        f"GET /api/runs?x=1&access_token={SECRET.replace('_', '%255F')} HTTP/1.1",  # twice
        f"GET /share/{SHARE.replace('_', '%5F')} HTTP/1.1",
        f"GET /%73hare/{encode_all(SHARE)} HTTP/1.1",
    ],
)
def test_percent_encoded_credentials_are_redacted(line: str) -> None:
    out = redact(line)
    assert HIDDEN in out, out
    for secret in (SECRET, SHARE, "operator-token-123", "operator-chosen-secret"):
        assert secret[4:] not in out and encode_all(secret[4:8]) not in out, out


def test_plain_and_innocent_lines_are_kept() -> None:
    line = "GET /api/runs?name=a%20b%0Ac&sort=-created_at HTTP/1.1"
    assert redact(line) == line  # nothing to hide: left exactly as sent
    decoded = redact(f"GET /x?a=%0A&access%5Ftoken={SECRET}")
    assert "\n" not in decoded and SECRET[4:] not in decoded  # no line break is let in


def test_the_access_log_filter_redacts_encoded_arguments() -> None:
    record = logging.LogRecord(
        "uvicorn.access", logging.INFO, __file__, 1, '%s - "%s %s HTTP/%s" %d',
        ("127.0.0.1:5", "GET", f"/api/runs/1/events?access%5Ftoken={SECRET}", "1.1", 200), None,
    )  # fmt: skip
    assert FILTER.filter(record)
    assert SECRET[4:] not in record.getMessage() and HIDDEN in record.getMessage()
