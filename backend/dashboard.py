"""The dashboard: its pages, its static files (compressed, with cache validators), the API docs
with their own copy of Swagger UI, security headers."""

from __future__ import annotations

import gzip
import hashlib
import html
import mimetypes
import re
from dataclasses import dataclass
from email.utils import formatdate
from pathlib import Path

from fastapi import FastAPI, Request, Response
from fastapi.openapi.docs import get_swagger_ui_html
from fastapi.responses import HTMLResponse, PlainTextResponse

FRONTEND = Path(__file__).resolve().parent.parent / "frontend"
INDEX = FRONTEND / "index.html"
STATIC = FRONTEND / "static"
PAGES = ("/", "/new", "/compare", "/library", "/account", "/runs/{run_id}", "/share/{token}")
# the API docs: Swagger UI's bundle vendored under frontend/static/vendor/swagger-ui/ (no CDN)
SWAGGER_JS = "/static/vendor/swagger-ui/swagger-ui-bundle.js"
SWAGGER_CSS = "/static/vendor/swagger-ui/swagger-ui.css"

CSP = (
    "default-src 'self'; script-src 'self'; style-src 'self' 'unsafe-inline'; "
    "img-src 'self' data: blob:; connect-src 'self'; font-src 'self'; object-src 'none'; "
    "base-uri 'none'; form-action 'self'; frame-ancestors 'none'"
)
PAGE_HEADERS = {
    "Content-Security-Policy": CSP,
    "X-Frame-Options": "DENY",
    "X-Content-Type-Options": "nosniff",
    "Referrer-Policy": "no-referrer",
    "Cache-Control": "no-cache",
}
# JSON and event streams: nothing in them is to be rendered, framed or cached on the way
API_HEADERS = {
    "Content-Security-Policy": "default-src 'none'; frame-ancestors 'none'",
    "X-Frame-Options": "DENY",
    "X-Content-Type-Options": "nosniff",
    "Referrer-Policy": "no-referrer",
    "Cache-Control": "no-store",
}
# the interactive API docs start Swagger UI with an inline script of FastAPI's
DOCS_PATHS = ("/docs",)

# Static files: revalidated on every use (an edit shows at once) but answered 304 while they are
# unchanged; the index page preloads every module, so a warm load asks for them all at once
# instead of one import level after the other.
STATIC_CACHE = "no-cache"
COMPRESSIBLE = (".js", ".css", ".svg", ".html", ".json", ".map", ".txt")
TYPES = {".js": "text/javascript; charset=utf-8", ".css": "text/css; charset=utf-8"}
SAFE_PATH = re.compile(r"^[A-Za-z0-9_\-][A-Za-z0-9_.\-/]*$")


@dataclass(frozen=True)
class StaticFile:
    """A static file's bytes as served, read once per (modification time, size)."""

    stamp: tuple[int, int]
    body: bytes
    gzipped: bytes | None
    etag: str
    last_modified: str
    media_type: str


_files: dict[Path, StaticFile] = {}


def static_file(path: Path) -> StaticFile | None:
    """The file under frontend/static at `path`, or None (missing, a folder, outside it)."""
    try:
        resolved = path.resolve()
        resolved.relative_to(STATIC.resolve())
        stat = resolved.stat()
    except (OSError, ValueError):
        return None
    if not resolved.is_file():
        return None
    stamp = (stat.st_mtime_ns, stat.st_size)
    cached = _files.get(resolved)
    if cached is not None and cached.stamp == stamp:
        return cached
    body = resolved.read_bytes()
    suffix = resolved.suffix.lower()
    gzipped = gzip.compress(body, 9, mtime=0) if suffix in COMPRESSIBLE else None
    if gzipped is not None and len(gzipped) >= len(body):
        gzipped = None
    media_type = TYPES.get(suffix) or mimetypes.guess_type(resolved.name)[0]
    entry = StaticFile(
        stamp=stamp,
        body=body,
        gzipped=gzipped,
        etag=hashlib.sha256(body).hexdigest()[:32],
        last_modified=formatdate(stat.st_mtime, usegmt=True),
        media_type=media_type or "application/octet-stream",
    )
    _files[resolved] = entry
    return entry


def accepts_gzip(request: Request) -> bool:
    for part in request.headers.get("accept-encoding", "").split(","):
        name, _, params = part.strip().partition(";")
        if name.strip().lower() in ("gzip", "*") and params.replace(" ", "") != "q=0":
            return True
    return False


def serve_static(request: Request, entry: StaticFile) -> Response:
    """`entry` as a response: gzip when the client takes it, 304 when its validator matches."""
    use_gzip = entry.gzipped is not None and accepts_gzip(request)
    etag = f'"{entry.etag}-gz"' if use_gzip else f'"{entry.etag}"'
    headers = {
        "ETag": etag,
        "Last-Modified": entry.last_modified,
        "Cache-Control": STATIC_CACHE,
    }
    if entry.gzipped is not None:
        headers["Vary"] = "Accept-Encoding"
    match = request.headers.get("if-none-match")
    if match is not None:
        tags = {t.strip().removeprefix("W/") for t in match.split(",")}
        if etag in tags or "*" in tags:
            return Response(status_code=304, headers=headers)
    elif request.headers.get("if-modified-since") == entry.last_modified:
        return Response(status_code=304, headers=headers)
    if use_gzip:
        headers["Content-Encoding"] = "gzip"
        return Response(entry.gzipped, media_type=entry.media_type, headers=headers)
    return Response(entry.body, media_type=entry.media_type, headers=headers)


def modules() -> list[str]:
    """The dashboard's ES modules, as /static/… URLs (every one is imported by app.js)."""
    js = STATIC / "js"
    return sorted(
        "/static/" + p.relative_to(STATIC).as_posix()
        for p in js.rglob("*.js")
        if p.is_file() and p.name != "app.js"
    )


def index_html() -> str:
    """The single page, with a modulepreload link for each module."""
    text = INDEX.read_text()
    links = "\n".join(
        f'  <link rel="modulepreload" href="{html.escape(url)}">' for url in modules()
    )
    return text.replace("  <!-- modulepreload -->", links, 1)


def install(app: FastAPI, *, hsts: bool = False) -> None:
    async def page(request: Request) -> Response:
        if not INDEX.exists():
            return PlainTextResponse("the dashboard is not installed (frontend/index.html)", 404)
        body = index_html().encode()
        if accepts_gzip(request):
            return Response(
                gzip.compress(body, 6, mtime=0),
                media_type="text/html; charset=utf-8",
                headers={"Content-Encoding": "gzip", "Vary": "Accept-Encoding"},
            )
        return HTMLResponse(body)

    for path in PAGES:
        app.add_api_route(path, page, methods=["GET"], include_in_schema=False)

    @app.api_route("/static/{path:path}", methods=["GET", "HEAD"], include_in_schema=False)
    async def static(request: Request, path: str) -> Response:
        if not SAFE_PATH.match(path) or ".." in path.split("/"):
            return PlainTextResponse("Not Found", 404)
        entry = static_file(STATIC / path)
        if entry is None:
            return PlainTextResponse("Not Found", 404)
        return serve_static(request, entry)

    @app.get("/docs", include_in_schema=False)
    async def docs() -> HTMLResponse:
        return get_swagger_ui_html(
            openapi_url=app.openapi_url or "/api/openapi.json",
            title=f"{app.title} API",
            swagger_js_url=SWAGGER_JS,
            swagger_css_url=SWAGGER_CSS,
            swagger_favicon_url="/static/favicon.svg",
        )

    @app.middleware("http")
    async def security_headers(request: Request, call_next):  # type: ignore[no-untyped-def]
        response: Response = await call_next(request)
        path = request.url.path
        response.headers.setdefault("X-Content-Type-Options", "nosniff")
        response.headers.setdefault("Referrer-Policy", "no-referrer")
        response.headers.setdefault("X-Frame-Options", "DENY")
        if hsts:  # served over https (GAITLAB_PUBLIC_URL): browsers keep to https
            response.headers.setdefault("Strict-Transport-Security", "max-age=31536000")
        if path.startswith("/api/"):
            extra = API_HEADERS
        elif path.startswith(DOCS_PATHS):
            extra = {}
        else:
            extra = PAGE_HEADERS
        for key, value in extra.items():
            response.headers.setdefault(key, value)
        return response
