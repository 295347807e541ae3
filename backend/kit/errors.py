"""Errors as JSON that name the field and the reason: `{"detail": …, "errors": [{field, reason}]}`."""

from __future__ import annotations

from typing import Any

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from pydantic import BaseModel
from starlette.exceptions import HTTPException as StarletteHTTPException

MAX_ID = 2**31 - 1  # ids and indices are 32-bit INTEGER columns on every backend


class FieldError(BaseModel):
    field: str
    reason: str


class ErrorBody(BaseModel):
    """Every error response: a sentence, and the fields it concerns (empty when none)."""

    detail: str
    errors: list[FieldError]


DESCRIPTIONS = {
    401: "missing, invalid or revoked credential",
    403: "not allowed (a share token, or not the run's owner or an admin)",
    404: "not found (also a run the credential may not read)",
    409: "the run's state forbids the action, or a cap is reached (runs queued or running, "
    "tokens held)",
    422: "invalid input: a field, a query parameter, or a body over the size limit",
    429: "too many created by this user (runs, tokens); retry after Retry-After seconds",
}


def responses(*codes: int, as_json: bool = False) -> dict[int | str, dict[str, Any]]:
    """OpenAPI `responses=` entries for the error codes an endpoint can answer with.

    `as_json` is for endpoints whose success is not JSON (the event stream): FastAPI would
    document their errors under the success's media type, so they name ErrorBody's schema
    under application/json themselves (some other endpoint puts ErrorBody in the components).
    """
    out: dict[int | str, dict[str, Any]] = {}
    for code in codes:
        entry: dict[str, Any] = {"description": DESCRIPTIONS[code]}
        if as_json:
            schema = {"$ref": "#/components/schemas/ErrorBody"}
            entry["content"] = {"application/json": {"schema": schema}}
        else:
            entry["model"] = ErrorBody
        if code == 429:
            entry["headers"] = {
                "Retry-After": {
                    "description": "seconds until one can be created again",
                    "required": True,
                    "schema": {"type": "integer", "minimum": 1},
                }
            }
        if code == 401:
            entry["headers"] = {
                "WWW-Authenticate": {"required": True, "schema": {"type": "string"}}
            }
        out[code] = entry
    return out


# the error codes of the common kinds of endpoint
READ = responses(401, 404, 422)  # a run's data: an API token or its share token
USER = responses(401, 403, 422)  # an API token (a share token gets 403)
OWNER = responses(401, 403, 404, 422)  # a run's owner or an admin


class ApiError(Exception):
    def __init__(
        self,
        status: int,
        detail: str,
        errors: list[dict[str, str]] | None = None,
        headers: dict[str, str] | None = None,
    ):
        super().__init__(detail)
        self.status = status
        self.detail = detail
        self.errors = errors or []
        self.headers = headers


def unauthorized(detail: str) -> ApiError:
    return ApiError(401, detail, headers={"WWW-Authenticate": "Bearer"})


def not_found(what: str = "run") -> ApiError:
    return ApiError(404, f"{what} not found")


def forbidden(detail: str = "not allowed") -> ApiError:
    return ApiError(403, detail)


def conflict(detail: str) -> ApiError:
    return ApiError(409, detail)


def invalid(field: str, reason: str) -> ApiError:
    return ApiError(422, f"{field}: {reason}", [{"field": field, "reason": reason}])


def _field(loc: tuple[Any, ...] | list[Any]) -> str:
    parts = [str(p) for p in loc]
    if parts and parts[0] in {"body", "query", "path", "header", "cookie"}:
        parts = parts[1:]
    return ".".join(parts) or "body"


def _reason(error: dict[str, Any]) -> str:
    message = str(error.get("msg", "invalid"))
    return message.removeprefix("Value error, ")


def body(detail: str, errors: list[dict[str, str]] | None = None) -> dict[str, Any]:
    return {"detail": detail, "errors": errors or []}


def allowed_methods(request: Request) -> list[str] | None:
    """Every method the OpenAPI schema gives the request's path (None for a path it does not
    describe): Starlette's 405 names the methods of only one of the routes of a path."""
    import re

    app = request.app
    table = getattr(app.state, "allowed_methods", None)
    if table is None:
        table = []
        for template, operations in app.openapi().get("paths", {}).items():
            pattern = re.sub(r"\\\{[^}]+\\\}", "[^/]+", re.escape(template))
            names = sorted(m.upper() for m in operations if m != "parameters")
            table.append((re.compile(f"^{pattern}$"), names))
        app.state.allowed_methods = table
    allowed: set[str] = set()
    for compiled, methods in table:
        if compiled.match(request.url.path):
            allowed |= set(methods)
    return sorted(allowed) or None


def install(app: FastAPI) -> None:
    @app.exception_handler(Exception)
    async def _unexpected(request: Request, _exc: Exception) -> JSONResponse:
        """A failure no handler expected: still the JSON error body and the security headers
        (this answer is made outside the middleware that adds them), never the exception's
        text; the server logs the traceback."""
        from backend.dashboard import API_HEADERS, PAGE_HEADERS

        api = request.url.path.startswith("/api/")
        headers = dict(API_HEADERS if api else PAGE_HEADERS)
        return JSONResponse(body("internal server error"), status_code=500, headers=headers)

    @app.exception_handler(ApiError)
    async def _api_error(_request: Request, exc: ApiError) -> JSONResponse:
        return JSONResponse(
            body(exc.detail, exc.errors), status_code=exc.status, headers=exc.headers
        )

    @app.exception_handler(RequestValidationError)
    async def _validation(_request: Request, exc: RequestValidationError) -> JSONResponse:
        errors = [
            {
                "field": "body" if e.get("type") == "json_invalid" else _field(e.get("loc", ())),
                "reason": _reason(e),
            }
            for e in exc.errors()
        ]
        detail = "; ".join(f"{e['field']}: {e['reason']}" for e in errors) or "invalid input"
        return JSONResponse(body(detail, errors), status_code=422)

    @app.exception_handler(StarletteHTTPException)
    async def _http(request: Request, exc: StarletteHTTPException) -> JSONResponse:
        methods = allowed_methods(request) if exc.status_code == 405 else None
        if methods:
            return JSONResponse(
                body(f"method not allowed; allowed: {', '.join(methods)}"),
                status_code=405,
                headers={"Allow": ", ".join(methods)},
            )
        if exc.status_code == 400:  # only FastAPI's own "error parsing the body" (not UTF-8)
            reason = "could not be read as a JSON document"
            errors = [{"field": "body", "reason": reason}]
            return JSONResponse(body(f"body: {reason}", errors), status_code=422)
        detail = exc.detail if isinstance(exc.detail, str) else "error"
        return JSONResponse(
            body(detail, getattr(exc, "errors", None)),
            status_code=exc.status_code,
            headers=exc.headers,
        )
