"""Secrets out of log lines: token query parameters (`?access_token=`, the dashboard's
`/?token=`), share tokens in paths (`/share/gls_…`), bearer headers and URL passwords.

uvicorn's access log writes every request's path with its query string as the client sent it,
percent-encoded or not (`access%5Ftoken=gla%5F…` is the same parameter to the server), so a
word with percent-escapes is decoded (up to three times, for double encoding) and redacted as
decoded; a word with nothing to redact is left as it was."""

from __future__ import annotations

import logging
import re
from urllib.parse import unquote

HIDDEN = "[redacted]"
PATTERNS = (
    (re.compile(r"(\b(?:access_)?token=)[^&\s\"'#]+", re.I), rf"\g<1>{HIDDEN}"),
    (re.compile(r"(/share/)[^/?\s\"'#]+"), rf"\g<1>{HIDDEN}"),
    (re.compile(r"(\bBearer\s+)[^\s\"',]+", re.I), rf"\g<1>{HIDDEN}"),
    (re.compile(r"(\b[a-z][a-z0-9+.-]*://[^:/@\s]*:)[^@\s/]+(@)", re.I), rf"\g<1>{HIDDEN}\g<2>"),
    (re.compile(r"\bgl[as]_[A-Za-z0-9_-]{8,}"), HIDDEN),
)
LOGGERS = ("uvicorn.access", "uvicorn.error", "uvicorn", "httpx", "gaitlab", "backend", "celery")


ENCODED_WORD = re.compile(r"[^\s\"']*%[0-9A-Fa-f]{2}[^\s\"']*")
CONTROL = re.compile(r"[\x00-\x20\x7f]")


def _plain(text: str) -> str:
    for pattern, replacement in PATTERNS:
        text = pattern.sub(replacement, text)
    return text


def _decoded(match: re.Match[str]) -> str:
    word = decoded = match.group(0)
    for _ in range(3):
        step = unquote(decoded)
        if step == decoded:
            break
        decoded = step
    hidden = _plain(decoded)
    if hidden == decoded:
        return word
    # decoded, a word could hold a line break or a space: those stay encoded
    return CONTROL.sub(lambda c: f"%{ord(c.group()):02X}", hidden)


def redact(text: str) -> str:
    return _plain(ENCODED_WORD.sub(_decoded, text))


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
