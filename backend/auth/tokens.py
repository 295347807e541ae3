"""Bearer secrets: generated with `secrets`, stored as SHA-256, compared in constant time.

The row is found by a prefix of the hash (`lookup`), never by the secret itself, and the full
digest is then compared with `hmac.compare_digest`. Any string works as a token (so that an
operator can fix the admin token in the environment); generated ones carry a kind prefix.
"""

from __future__ import annotations

import hashlib
import hmac
import secrets

API_PREFIX = "gla_"
SHARE_PREFIX = "gls_"
MIN_LENGTH = 24


def new_token(prefix: str) -> str:
    return prefix + secrets.token_urlsafe(32)


def digest(token: str) -> str:
    return hashlib.sha256(token.encode("utf-8")).hexdigest()


def lookup_key(token: str) -> str:
    return digest(token)[:16]


def matches(token: str, stored_digest: str) -> bool:
    return hmac.compare_digest(digest(token).encode(), stored_digest.encode())
