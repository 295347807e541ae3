"""The signature of a webhook's body: HMAC-SHA256, keyed by the webhook's secret, over
`<timestamp>.<raw body>`, sent as `X-Gaitlab-Signature: sha256=<hex>` beside
`X-Gaitlab-Timestamp: <unix seconds>`. The timestamp is signed, so a receiver that refuses an
old timestamp refuses a replayed request too (`verify`, whose few lines the README shows)."""

from __future__ import annotations

import hashlib
import hmac
import secrets
import time

SECRET_PREFIX = "whsec_"
SIGNATURE_HEADER = "X-Gaitlab-Signature"
TIMESTAMP_HEADER = "X-Gaitlab-Timestamp"
EVENT_HEADER = "X-Gaitlab-Event"
DELIVERY_HEADER = "X-Gaitlab-Delivery"
#: how old a timestamp `verify` accepts by default
TOLERANCE_S = 300


def new_secret() -> str:
    return SECRET_PREFIX + secrets.token_urlsafe(32)


def signature(secret: str, timestamp: int, body: bytes) -> str:
    """`sha256=<hex>` of HMAC-SHA256(secret, b"<timestamp>." + body)."""
    mac = hmac.new(secret.encode(), str(int(timestamp)).encode() + b"." + body, hashlib.sha256)
    return "sha256=" + mac.hexdigest()


def headers(
    secret: str, body: bytes, *, event: str, delivery_id: int, now: float | None = None
) -> dict[str, str]:
    """The headers of one attempt (each attempt is signed afresh, at its own time)."""
    timestamp = int(time.time() if now is None else now)
    return {
        "Content-Type": "application/json",
        "User-Agent": "gaitlab-webhooks",
        TIMESTAMP_HEADER: str(timestamp),
        SIGNATURE_HEADER: signature(secret, timestamp, body),
        EVENT_HEADER: event,
        DELIVERY_HEADER: str(delivery_id),
    }


def verify(
    secret: str,
    body: bytes,
    timestamp: str,
    signature_header: str,
    *,
    tolerance_s: float = TOLERANCE_S,
    now: float | None = None,
) -> bool:
    """What a receiver checks: the signature over this timestamp and body, in constant time,
    and a timestamp no further than `tolerance_s` from its clock."""
    try:
        sent_at = int(timestamp)
    except ValueError:
        return False
    if abs((time.time() if now is None else now) - sent_at) > tolerance_s:
        return False
    return hmac.compare_digest(signature(secret, sent_at, body), signature_header)
