"""Secrets out of log lines: token query parameters (`?access_token=`, the dashboard's
`/?token=`), share tokens in paths (`/share/gls_…`), bearer headers and URL passwords.

uvicorn's access log writes every request's path with its query string, and the dashboard's
event streams carry their credential there (EventSource cannot send headers)."""

from __future__ import annotations

import logging
import re

HIDDEN = "[redacted]"
PATTERNS = (
    (re.compile(r"(\b(?:access_)?token=)[^&\s\"'#]+", re.I), rf"\g<1>{HIDDEN}"),
    (re.compile(r"(/share/)[^/?\s\"'#]+"), rf"\g<1>{HIDDEN}"),
    (re.compile(r"(\bBearer\s+)[^\s\"',]+", re.I), rf"\g<1>{HIDDEN}"),
    (re.compile(r"(\b[a-z][a-z0-9+.-]*://[^:/@\s]*:)[^@\s/]+(@)", re.I), rf"\g<1>{HIDDEN}\g<2>"),
    (re.compile(r"\bgl[as]_[A-Za-z0-9_-]{8,}"), HIDDEN),
)
LOGGERS = ("uvicorn.access", "uvicorn.error", "uvicorn", "httpx", "gaitlab", "backend", "celery")


def redact(text: str) -> str:
    for pattern, replacement in PATTERNS:
        text = pattern.sub(replacement, text)
    return text


class RedactSecrets(logging.Filter):
    def filter(self, record: logging.LogRecord) -> bool:
        if isinstance(record.msg, str):
            record.msg = redact(record.msg)
        if isinstance(record.args, tuple):
            record.args = tuple(redact(a) if isinstance(a, str) else a for a in record.args)
        elif isinstance(record.args, dict):
            record.args = {
                k: redact(v) if isinstance(v, str) else v for k, v in record.args.items()
            }
        return True


FILTER = RedactSecrets()


def install(*, handlers: bool = False) -> None:
    """Filter the service's loggers (and, with `handlers`, every handler configured so far:
    a handler's filter also sees the records that propagate to it)."""
    for name in LOGGERS:
        logger = logging.getLogger(name)
        if FILTER not in logger.filters:
            logger.addFilter(FILTER)
        if handlers:
            for handler in logger.handlers:
                if FILTER not in handler.filters:
                    handler.addFilter(FILTER)
    if handlers:
        for handler in logging.getLogger().handlers:
            if FILTER not in handler.filters:
                handler.addFilter(FILTER)
