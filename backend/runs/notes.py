"""A run's notes: Markdown, rendered on the server with markdown-it-py (CommonMark).

Raw HTML in a note is text, never markup (`html: False` escapes it), and a link or an image
keeps its target only for http, https and mailto: any other scheme (javascript:, data:,
vbscript:, file:) or a relative target leaves the link's text alone. Images are not rendered
(the page's Content-Security-Policy would refuse a remote one anyway): their text stays. The
dashboard inserts the result after checking it once more against the same few tags.
"""

from __future__ import annotations

import functools
import re

from markdown_it import MarkdownIt

#: the schemes a note's link may have; anything else is not a link
LINK_SCHEMES = ("http", "https", "mailto")
_SCHEME = re.compile(r"^([A-Za-z][A-Za-z0-9+.-]*):")


def safe_link(url: str) -> bool:
    """True for an absolute http, https or mailto URL (markdown-it has normalized it: its
    characters are percent-encoded, so no entity or control character hides a scheme)."""
    match = _SCHEME.match(url.strip())
    return match is not None and match.group(1).lower() in LINK_SCHEMES


def _parser() -> MarkdownIt:
    md = MarkdownIt("commonmark", {"html": False, "linkify": False, "typographer": False})
    md.disable("image")
    md.validateLink = safe_link  # type: ignore[method-assign]
    md.add_render_rule("link_open", _link_open)
    return md


def _link_open(self, tokens, idx, options, env):  # type: ignore[no-untyped-def]
    token = tokens[idx]
    token.attrSet("rel", "noopener noreferrer nofollow")
    return self.renderToken(tokens, idx, options, env)


_MD = _parser()


@functools.lru_cache(maxsize=512)
def render(text: str) -> str:
    """The HTML of a note (empty for an empty note)."""
    return _MD.render(text) if text.strip() else ""
