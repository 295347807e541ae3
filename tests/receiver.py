"""A real HTTP receiver on loopback for the webhook tests: a thread serving http.server, which
records every request (headers and raw body) and answers with the statuses it is given in turn
(then 200), to every request or to those of one event only (the others: 200)."""

from __future__ import annotations

import json
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from typing import Any


@dataclass
class Received:
    path: str
    headers: dict[str, str]
    body: bytes

    @property
    def json(self) -> Any:
        return json.loads(self.body)


@dataclass
class Receiver:
    url: str
    statuses: list[int] = field(default_factory=list)  # answered in turn, then 200
    requests: list[Received] = field(default_factory=list)
    event: str | None = None  # the statuses answer only this event's requests

    def of_event(self, event: str) -> list[Received]:
        return [r for r in self.requests if r.headers.get("x-gaitlab-event") == event]

    def wait_for(
        self, count: int, timeout_s: float = 60.0, event: str | None = None
    ) -> list[Received]:
        """The first `count` requests (of `event` only, when given), once they came."""
        deadline = time.monotonic() + timeout_s

        def got() -> list[Received]:
            return self.of_event(event) if event else list(self.requests)

        while len(got()) < count:
            if time.monotonic() > deadline:
                raise AssertionError(f"{len(got())} requests, expected {count}")
            time.sleep(0.05)
        return got()

    def events(self) -> list[str]:
        return [r.json["event"] for r in self.requests]


@contextmanager
def receiver(statuses: list[int] | None = None, event: str | None = None) -> Iterator[Receiver]:
    state = Receiver(url="", statuses=list(statuses or []), event=event)
    lock = threading.Lock()

    class Handler(BaseHTTPRequestHandler):
        def do_POST(self) -> None:  # noqa: N802
            length = int(self.headers.get("Content-Length") or 0)
            body = self.rfile.read(length)
            with lock:
                received = Received(
                    self.path, {k.lower(): v for k, v in self.headers.items()}, body
                )
                state.requests.append(received)
                mine = state.event is None or received.headers.get("x-gaitlab-event") == state.event
                status = state.statuses.pop(0) if state.statuses and mine else 200
            self.send_response(status)
            self.send_header("Content-Length", "2")
            self.end_headers()
            self.wfile.write(b"ok")

        def log_message(self, *_args: object) -> None:
            pass

    server = ThreadingHTTPServer(("127.0.0.1", 0), Handler)
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    state.url = f"http://127.0.0.1:{server.server_address[1]}/hook"
    try:
        yield state
    finally:
        server.shutdown()
        server.server_close()
