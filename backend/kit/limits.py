"""What a request body must be, checked as it arrives, before any handler runs: at most
`max_bytes` (a 422 that names the body), UTF-8 (a 422: Python's JSON parser would also read
UTF-16 and UTF-32), and received without a pause longer than `timeout_s` (a 408: a client
that sends part of a body and then nothing must not hold the request open).

Starlette's own size limit answers 413 in plain text, outside the JSON error format; this one
checks `Content-Length` before reading anything and counts the bytes of a streamed (chunked)
body as they arrive, so that an oversized request is refused before it is parsed, stored or
queued.
"""

from __future__ import annotations

import asyncio
import codecs
import json

from starlette.exceptions import HTTPException
from starlette.types import ASGIApp, Message, Receive, Scope, Send


class BodyTooLarge(HTTPException):
    def __init__(self, limit: int):
        self.reason = f"larger than the limit of {limit} bytes"
        super().__init__(status_code=422, detail=f"body: {self.reason}")
        self.errors = [{"field": "body", "reason": self.reason}]


class BodyNotUtf8(HTTPException):
    def __init__(self) -> None:
        self.reason = "is not UTF-8 text"
        super().__init__(status_code=422, detail=f"body: {self.reason}")
        self.errors = [{"field": "body", "reason": self.reason}]


class BodyTimeout(HTTPException):
    def __init__(self, timeout_s: float):
        self.reason = f"not received: nothing came for {timeout_s:g} s"
        super().__init__(status_code=408, detail=f"body: {self.reason}")
        self.errors = [{"field": "body", "reason": self.reason}]


class BodyLimit:
    def __init__(self, app: ASGIApp, max_bytes: int, timeout_s: float = 30.0):
        self.app = app
        self.max_bytes = max_bytes
        self.timeout_s = timeout_s

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        for name, value in scope.get("headers", ()):
            if name == b"content-length" and (not value.isdigit() or int(value) > self.max_bytes):
                await self._refuse(send, BodyTooLarge(self.max_bytes))
                return
        received = 0
        started = False
        complete = False  # the whole body has arrived: later receives wait for a disconnect
        decoder = codecs.getincrementaldecoder("utf-8")()

        async def limited() -> Message:
            nonlocal received, complete
            if complete:
                # a streaming response (SSE) listens for the client's disconnect for as long as
                # it runs: that wait is not a body that stalls
                return await receive()
            try:
                message = await asyncio.wait_for(receive(), self.timeout_s)
            except TimeoutError:
                raise BodyTimeout(self.timeout_s) from None
            if message["type"] == "http.request":
                complete = not message.get("more_body", False)
                chunk = message.get("body", b"")
                received += len(chunk)
                if received > self.max_bytes:
                    raise BodyTooLarge(self.max_bytes)
                if b"\x00" in chunk:  # valid UTF-8, but in JSON text only UTF-16 or -32 has it
                    raise BodyNotUtf8()
                try:
                    decoder.decode(chunk, final=not message.get("more_body", False))
                except UnicodeDecodeError:
                    raise BodyNotUtf8() from None
            return message

        async def tracking(message: Message) -> None:
            nonlocal started
            if message["type"] == "http.response.start":
                started = True
            await send(message)

        try:
            await self.app(scope, limited, tracking)
        except (BodyTooLarge, BodyNotUtf8, BodyTimeout) as error:
            if started:
                raise
            await self._refuse(send, error)

    async def _refuse(self, send: Send, error: BodyTooLarge | BodyNotUtf8 | BodyTimeout) -> None:
        payload = json.dumps({"detail": error.detail, "errors": error.errors}).encode()
        await send(
            {
                "type": "http.response.start",
                "status": error.status_code,
                "headers": [
                    (b"content-type", b"application/json"),
                    (b"content-length", str(len(payload)).encode()),
                    (b"connection", b"close"),
                ],
            }
        )
        await send({"type": "http.response.body", "body": payload})
