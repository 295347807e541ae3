"""The dashboard: an HTML shell and ES modules served by the API, with no build step."""

from pathlib import Path

FRONTEND_DIR = Path(__file__).resolve().parent
INDEX_HTML = FRONTEND_DIR / "index.html"
STATIC_DIR = FRONTEND_DIR / "static"

# Paths of the single-page app; the API answers each with INDEX_HTML.
SPA_ROUTES = ("/", "/new", "/runs/{run_id}", "/share/{token}")
