"""Open event streams end when their credential is revoked.

A stream is authorized when it opens and may then stay open for as long as its run goes on, so
every API process keeps a `Credentials` watch over the credentials of its open streams (the
API token or the share link each was opened with). One task checks all of them with one query
per kind, every `check_interval_s` (the embedded stack's only way to learn of a revocation made
elsewhere: the CLI, another process), and at once when a revocation is announced: by this
process's own handler, or, with Redis, by any API process through the event bus. A revoked
credential's streams are told to stop, and end within the interval.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
from collections import defaultdict
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field

from sqlalchemy import select
from starlette.concurrency import run_in_threadpool

from backend.db import Database
from backend.events.bus import cancel
from backend.models import ApiToken, ShareLink

log = logging.getLogger(__name__)

# (API token ids, share link ids) -> those of them that are revoked (or gone)
Check = Callable[[set[int], set[int]], tuple[set[int], set[int]]]


def database_check(db: Database) -> Check:
    def check(token_ids: set[int], share_ids: set[int]) -> tuple[set[int], set[int]]:
        with db.read() as session:
            tokens: set[int] = set()
            shares: set[int] = set()
            if token_ids:
                live = set(
                    session.scalars(
                        select(ApiToken.id).where(
                            ApiToken.id.in_(token_ids), ApiToken.revoked_at.is_(None)
                        )
                    )
                )
                tokens = token_ids - live
            if share_ids:
                live = set(
                    session.scalars(
                        select(ShareLink.id).where(
                            ShareLink.id.in_(share_ids), ShareLink.revoked_at.is_(None)
                        )
                    )
                )
                shares = share_ids - live
            return tokens, shares

    return check


@dataclass
class _Watched:
    tokens: dict[int, set[asyncio.Event]] = field(default_factory=lambda: defaultdict(set))
    shares: dict[int, set[asyncio.Event]] = field(default_factory=lambda: defaultdict(set))


class Credentials:
    def __init__(self, check: Check, check_interval_s: float):
        self.check = check
        self.check_interval_s = check_interval_s
        self._watched = _Watched()
        self._poke: asyncio.Event | None = None
        self._loop: asyncio.AbstractEventLoop | None = None
        self._task: asyncio.Task[None] | None = None

    async def start(self) -> None:
        if self._task is None:
            self._loop = asyncio.get_running_loop()
            self._poke = asyncio.Event()
            self._task = asyncio.create_task(self._run(), name="credential-watch")

    async def stop(self) -> None:
        await cancel(self._task)
        self._task = None

    def announce(self) -> None:
        """A credential was revoked (callable from any thread): check the open streams now."""
        loop, poke = self._loop, self._poke
        if loop is None or poke is None or loop.is_closed():
            return
        with contextlib.suppress(RuntimeError):  # the loop is closing
            loop.call_soon_threadsafe(poke.set)

    @contextlib.contextmanager
    def watch(self, token_id: int | None, share_id: int | None) -> Iterator[asyncio.Event]:
        """An event that is set once the stream's credential is revoked."""
        revoked = asyncio.Event()
        watched = []
        if token_id is not None:
            watched.append((self._watched.tokens, token_id))
        if share_id is not None:
            watched.append((self._watched.shares, share_id))
        for table, key in watched:
            table[key].add(revoked)
        try:
            yield revoked
        finally:
            for table, key in watched:
                table[key].discard(revoked)
                if not table[key]:
                    table.pop(key, None)

    async def _run(self) -> None:
        assert self._poke is not None
        while True:
            with contextlib.suppress(TimeoutError):
                await asyncio.wait_for(self._poke.wait(), self.check_interval_s)
            self._poke.clear()
            tokens, shares = set(self._watched.tokens), set(self._watched.shares)
            if not tokens and not shares:
                continue
            try:
                gone_tokens, gone_shares = await run_in_threadpool(self.check, tokens, shares)
            except Exception as exc:  # keep the streams; try again at the next interval
                log.warning("checking the credentials of open streams failed: %s", exc)
                continue
            for table, gone in (
                (self._watched.tokens, gone_tokens),
                (self._watched.shares, gone_shares),
            ):
                for key in gone:
                    for revoked in table.get(key, ()):
                        revoked.set()
