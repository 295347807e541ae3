"""A small typed client of the gaitlab API (httpx), used by the CLI and by scripts.

from backend.client import Client
with Client("http://127.0.0.1:8000", token) as api:
    run = api.submit({"preset": "walk-1.25", "generations": 50})
    for event in api.events(run["id"]):
        print(event.kind, event.data)
"""

from __future__ import annotations

import json
import time
from collections.abc import AsyncIterator, Iterator
from dataclasses import dataclass
from typing import Any, Literal
from urllib.parse import quote

import httpx
from httpx_sse import EventSource, ServerSentEvent

from catalogue.runs import TERMINAL_STATES as TERMINAL


class ApiError(Exception):
    """An error answer of the API: status, message and the fields it names."""

    def __init__(self, status: int, detail: str, errors: list[dict[str, str]] | None = None):
        super().__init__(f"{status}: {detail}")
        self.status = status
        self.detail = detail
        self.errors = errors or []


@dataclass(frozen=True)
class Event:
    """One Server-Sent Event of a run's stream."""

    id: int | None
    kind: str
    data: dict[str, Any]

    @property
    def terminal(self) -> bool:
        return self.kind == "state" and self.data.get("state") in TERMINAL


def to_event(sse: ServerSentEvent) -> Event | None:
    """The Event of a parsed SSE message, or None for one without data (the stream's opening
    `retry:` field; a keep-alive after an event, which carries that event's id again)."""
    if not sse.data:
        return None
    return Event(
        id=int(sse.id) if sse.id and sse.id.isdigit() else None,
        kind=sse.event or "message",
        data=json.loads(sse.data),
    )


def read_events(response: httpx.Response) -> Iterator[Event]:
    """The Events of a streamed text/event-stream response (parsed by httpx-sse)."""
    for sse in EventSource(response).iter_sse():
        event = to_event(sse)
        if event is not None:
            yield event


async def aread_events(response: httpx.Response) -> AsyncIterator[Event]:
    """`read_events` for an httpx.AsyncClient's streamed response."""
    async for sse in EventSource(response).aiter_sse():
        event = to_event(sse)
        if event is not None:
            yield event


class Client:
    def __init__(
        self,
        base_url: str,
        token: str | None = None,
        *,
        timeout: float = 30.0,
        http: httpx.Client | None = None,
    ):
        self._auth = {"Authorization": f"Bearer {token}"} if token else {}
        self._own = http is None
        self.http = http or httpx.Client(base_url=base_url.rstrip("/"), timeout=timeout)

    def close(self) -> None:
        if self._own:
            self.http.close()

    def __enter__(self) -> Client:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ------------------------------------------------------------------ plumbing
    def _request(self, method: str, path: str, **kwargs: Any) -> httpx.Response:
        response = self.http.request(method, path, headers=self._auth, **kwargs)
        if response.status_code >= 400:
            try:
                body = response.json()
                raise ApiError(response.status_code, body.get("detail", ""), body.get("errors"))
            except ValueError:
                raise ApiError(response.status_code, response.text[:200]) from None
        return response

    def _json(self, method: str, path: str, **kwargs: Any) -> Any:
        return self._request(method, path, **kwargs).json()

    # ------------------------------------------------------------------ runs
    def health(self) -> dict[str, Any]:
        return self._json("GET", "/api/health")  # type: ignore[no-any-return]

    def me(self) -> dict[str, Any]:
        return self._json("GET", "/api/me")  # type: ignore[no-any-return]

    def presets(self) -> list[dict[str, Any]]:
        return self._json("GET", "/api/presets")["items"]  # type: ignore[no-any-return]

    def controllers(self) -> list[dict[str, Any]]:
        return self._json("GET", "/api/controllers")["items"]  # type: ignore[no-any-return]

    def controller(self, name: str) -> dict[str, Any]:
        return self._json("GET", f"/api/controllers/{quote(name, safe='')}")  # type: ignore[no-any-return]

    def templates(self) -> list[dict[str, Any]]:
        return list(self._json("GET", "/api/templates")["items"])

    def submit(self, config: dict[str, Any]) -> dict[str, Any]:
        return self._json("POST", "/api/runs", json=config)  # type: ignore[no-any-return]

    def runs(
        self,
        *,
        state: list[str] | None = None,
        preset: str | None = None,
        owner: str | None = None,
        tag: list[str] | None = None,
        search: str | None = None,
        archived: Literal["exclude", "include", "only"] = "exclude",
        sort: str = "-created_at",
        limit: int = 50,
        offset: int = 0,
    ) -> dict[str, Any]:
        """A page of runs: `tag`, runs with each of these tags; `search`, words found in the
        name, notes or tags; `archived`, whether archived runs are left out, listed too or
        listed alone."""
        params: dict[str, Any] = {"sort": sort, "limit": limit, "offset": offset}
        if state:
            params["state"] = state
        if preset:
            params["preset"] = preset
        if owner:
            params["owner"] = owner
        if tag:
            params["tag"] = tag
        if search:
            params["search"] = search
        if archived != "exclude":
            params["archived"] = archived
        return self._json("GET", "/api/runs", params=params)  # type: ignore[no-any-return]

    def run(self, run_id: int) -> dict[str, Any]:
        return self._json("GET", f"/api/runs/{run_id}")  # type: ignore[no-any-return]

    def compare(self, run_ids: list[int], max_points: int | None = None) -> dict[str, Any]:
        """Runs side by side (GET /api/compare): each run with its summary, cost curve and
        gait cycle, and the configuration fields that differ."""
        params: dict[str, Any] = {"runs": ",".join(str(i) for i in run_ids)}
        if max_points is not None:
            params["max_points"] = max_points
        return self._json("GET", "/api/compare", params=params)  # type: ignore[no-any-return]

    def pause(self, run_id: int) -> dict[str, Any]:
        return self._json("POST", f"/api/runs/{run_id}/pause")  # type: ignore[no-any-return]

    def resume(self, run_id: int) -> dict[str, Any]:
        return self._json("POST", f"/api/runs/{run_id}/resume")  # type: ignore[no-any-return]

    def cancel(self, run_id: int) -> dict[str, Any]:
        return self._json("POST", f"/api/runs/{run_id}/cancel")  # type: ignore[no-any-return]

    def update(self, run_id: int, **changes: Any) -> dict[str, Any]:
        """Change a run's name, tags (the whole set), notes or archived flag (PATCH)."""
        return self._json("PATCH", f"/api/runs/{run_id}", json=changes)  # type: ignore[no-any-return]

    def delete(self, run_id: int) -> None:
        """Delete a run and everything of it (a run still going is cancelled first)."""
        self._request("DELETE", f"/api/runs/{run_id}")

    def storage(self, run_id: int) -> dict[str, Any]:
        return self._json("GET", f"/api/runs/{run_id}/storage")  # type: ignore[no-any-return]

    def clone(self, run_id: int, changes: dict[str, Any] | None = None) -> dict[str, Any]:
        return self._json("POST", f"/api/runs/{run_id}/clone", json=changes or {})  # type: ignore[no-any-return]

    def generations(
        self, run_id: int, since: int = 0, max_points: int | None = None
    ) -> dict[str, Any]:
        params: dict[str, Any] = {"since": since}
        if max_points is not None:
            params["max_points"] = max_points
        return self._json("GET", f"/api/runs/{run_id}/generations", params=params)  # type: ignore[no-any-return]

    def candidates(self, run_id: int, generation: int) -> dict[str, Any]:
        return self._json("GET", f"/api/runs/{run_id}/generations/{generation}/candidates")  # type: ignore[no-any-return]

    def best(self, run_id: int) -> dict[str, Any]:
        return self._json("GET", f"/api/runs/{run_id}/best")  # type: ignore[no-any-return]

    def recordings(self, run_id: int) -> list[dict[str, Any]]:
        return self._json("GET", f"/api/runs/{run_id}/recordings")["items"]  # type: ignore[no-any-return]

    def recording(self, run_id: int, which: int | Literal["latest"] = "latest") -> dict[str, Any]:
        return self._json("GET", f"/api/runs/{run_id}/recordings/{which}")  # type: ignore[no-any-return]

    def export(self, run_id: int, format: Literal["csv", "json"] = "csv") -> bytes:  # noqa: A002
        return self._request("GET", f"/api/runs/{run_id}/export", params={"format": format}).content

    def opensim(
        self,
        run_id: int,
        format: Literal["mot", "sto"] = "mot",  # noqa: A002
        generation: int | None = None,
    ) -> str:
        """A recorded best gait (the latest, or the generation's) as an OpenSim Storage file:
        joint angles (.mot) or muscle activations (.sto)."""
        params = {"generation": generation} if generation is not None else {}
        return self._request("GET", f"/api/runs/{run_id}/export.{format}", params=params).text

    def speeds(self, run_ids: list[int] | None = None) -> dict[str, Any]:
        """The library's gaits and these runs' bests against speed, with a person's relations
        (GET /api/speeds)."""
        params = {"runs": ",".join(str(i) for i in run_ids)} if run_ids else {}
        return self._json("GET", "/api/speeds", params=params)  # type: ignore[no-any-return]

    def model(self, run_id: int) -> str:
        return self._request("GET", f"/api/runs/{run_id}/model").text

    def share(self, run_id: int, label: str = "") -> dict[str, Any]:
        return self._json("POST", f"/api/runs/{run_id}/shares", json={"label": label})  # type: ignore[no-any-return]

    def create_webhook(self, url: str, **fields: Any) -> dict[str, Any]:
        """A webhook of this user's (its `secret` is in this answer only)."""
        return self._json("POST", "/api/webhooks", json={"url": url, **fields})  # type: ignore[no-any-return]

    def webhooks(self) -> list[dict[str, Any]]:
        return self._json("GET", "/api/webhooks")["items"]  # type: ignore[no-any-return]

    def delete_webhook(self, webhook_id: int) -> None:
        self._request("DELETE", f"/api/webhooks/{webhook_id}")

    def test_webhook(self, webhook_id: int) -> dict[str, Any]:
        return self._json("POST", f"/api/webhooks/{webhook_id}/test")  # type: ignore[no-any-return]

    def webhook_deliveries(self, webhook_id: int | None = None) -> list[dict[str, Any]]:
        params = {"webhook": webhook_id} if webhook_id is not None else {}
        return self._json("GET", "/api/webhooks/deliveries", params=params)["items"]  # type: ignore[no-any-return]

    def events(
        self,
        run_id: int,
        last_event_id: int = 0,
        *,
        reconnect: bool = True,
        retry_s: float = 1.0,
        give_up_after_s: float = 300.0,
    ) -> Iterator[Event]:
        """The run's event stream from `last_event_id` on; ends after a terminal state.

        With `reconnect`, a stream that breaks before the terminal state (the API restarted or
        crashed, a proxy cut it, the database was away) is opened again with `Last-Event-ID`
        set to the last event received, so every event is yielded exactly once and in order.
        Attempts are `retry_s` apart, doubling up to 10 s; the last error is raised after
        `give_up_after_s` without an event. A client error (4xx) is raised at once.
        """
        last = last_event_id
        delay = retry_s
        quiet_since = time.monotonic()
        while True:
            try:
                for event in self._event_stream(run_id, last):
                    if event.id is not None:
                        if event.id <= last:
                            continue  # already delivered (never yield an event twice)
                        last = event.id
                    delay, quiet_since = retry_s, time.monotonic()
                    yield event
                    if event.terminal:
                        return
                # the stream ended without a terminal state event: the server went away
                # cleanly (restart), or the run ended before `last_event_id` was delivered
                if not reconnect or self.run(run_id)["state"] in TERMINAL:
                    return
            except (httpx.TransportError, ApiError) as exc:
                retryable = not isinstance(exc, ApiError) or exc.status >= 500
                if not (reconnect and retryable):
                    raise
                if time.monotonic() - quiet_since > give_up_after_s:
                    raise
            time.sleep(delay)
            delay = min(10.0, delay * 2)

    def _event_stream(self, run_id: int, last_event_id: int) -> Iterator[Event]:
        headers = {**self._auth, "Last-Event-ID": str(last_event_id), "Accept": "text/event-stream"}
        with self.http.stream(
            "GET",
            f"/api/runs/{run_id}/events",
            headers=headers,
            timeout=httpx.Timeout(30.0, read=None),
        ) as response:
            if response.status_code >= 400:
                response.read()
                try:
                    body = response.json()
                except ValueError:
                    raise ApiError(response.status_code, response.text[:200]) from None
                raise ApiError(response.status_code, body.get("detail", ""), body.get("errors"))
            yield from read_events(response)
