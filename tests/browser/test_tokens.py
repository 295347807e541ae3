"""Credentials in the browser: no token travels in a URL (the event stream is read with fetch
and an Authorization header), and a sign-in link does not replace the signed-in account
without asking."""

from __future__ import annotations

import pytest

from tests.browser.conftest import live_run, new_page, wait_for
from tests.browser.live import LiveApp

pytestmark = pytest.mark.browser


def test_the_event_stream_carries_its_token_in_a_header(admin_page, stack: LiveApp) -> None:  # type: ignore[no-untyped-def]
    page = admin_page
    run = live_run(stack, seed=11)
    requests: list[tuple[str, dict[str, str]]] = []
    page.on("request", lambda r: requests.append((r.url, r.headers)))
    page.goto(f"/runs/{run['id']}")
    wait_for(lambda: page.locator("#live-status").get_attribute("data-status") == "live", 60)
    with stack.client() as c:  # the run ends: the stream delivers its state and closes
        assert c.post(f"/api/runs/{run['id']}/cancel").status_code == 200
    page.wait_for_selector("#run-state .badge:text('cancelled')")
    wait_for(lambda: page.locator("#live-status").get_attribute("data-status") == "closed", 60)
    streams = [h for u, h in requests if u.split("?")[0].endswith(f"/runs/{run['id']}/events")]
    assert streams, [u for u, _ in requests]
    for headers in streams:
        assert headers.get("authorization") == f"Bearer {stack.admin_token}"
        assert headers.get("accept") == "text/event-stream"
    for url, _ in requests:
        assert "token" not in url.lower() and stack.admin_token[4:] not in url, url


def test_a_sign_in_link_does_not_replace_the_signed_in_account_unasked(
    admin_page, stack: LiveApp
) -> None:  # type: ignore[no-untyped-def]
    page = admin_page
    page.goto(f"/new?token={stack.other_token}")
    page.wait_for_selector("#switch-account")
    assert "token=" not in page.url
    assert page.evaluate("() => localStorage.getItem('gaitlab.token')") == stack.admin_token
    assert page.locator("#account .who").inner_text().startswith("admin")
    page.click("#switch-keep")
    assert page.locator("#switch-account").count() == 0
    assert page.evaluate("() => localStorage.getItem('gaitlab.token')") == stack.admin_token
    # asked, and confirmed: the link's account
    page.goto(f"/?token={stack.other_token}")
    page.click("#switch-accept")
    wait_for(lambda: not page.locator("#account .who").inner_text().startswith("admin"), 30)
    assert page.evaluate("() => localStorage.getItem('gaitlab.token')") == stack.other_token


def test_the_sign_in_page_shows_the_command_as_code(browser, stack: LiveApp) -> None:  # type: ignore[no-untyped-def]
    context, page = new_page(browser, stack, None)
    try:
        page.goto("/")
        hint = page.locator("#login-token-hint")
        assert "`" not in hint.inner_text()
        assert hint.locator("code").inner_text() == "gaitlab up"
    finally:
        context.close()
