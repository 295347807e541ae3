"""The user's page: the webhook form (a 422 beside its field, the secret shown once), a test
delivery that a receiver on loopback fails once and then accepts, through the real worker's
retrying task, and the delivery log that shows both attempts; no error and no serious axe
violation on the page."""

from __future__ import annotations

import pytest

from backend.client import Client
from backend.webhooks import signing
from tests.browser.conftest import new_page, wait_for
from tests.browser.live import LiveApp
from tests.browser.test_pages import axe_violations
from tests.receiver import receiver

pytestmark = pytest.mark.browser


def test_the_user_page_adds_tests_and_deletes_a_webhook_and_logs_each_attempt(
    browser, stack: LiveApp
) -> None:  # type: ignore[no-untyped-def]
    context, page = new_page(browser, stack, stack.other_token)
    try:
        # the statuses answer the test deliveries only: a run of this user's that an earlier
        # test left going may change state meanwhile, and its delivery must not take the 500
        with receiver([500], event="webhook.test") as rx:
            page.click("#account a.who")
            page.wait_for_selector("#webhook-form")
            assert page.title() == "Your account · gaitlab"
            page.wait_for_selector("#delivery-log-empty")  # no delivery yet
            # a refused URL: the server's reason beside the field
            page.fill("#webhook-url", "ftp://example.org/hook")
            page.click("#create-webhook")
            page.wait_for_selector("#webhook-url-error:not(:empty)")
            assert "http" in page.locator("#webhook-url-error").inner_text()
            assert page.get_attribute("#webhook-url", "aria-invalid") == "true"
            page.fill("#webhook-url", rx.url)
            page.fill("#webhook-description", "lab receiver")
            page.fill("#webhook-stagnation", "5")
            page.uncheck("#webhook-event-stagnated")
            page.click("#create-webhook")
            page.wait_for_selector("#webhook-secret")
            secret = page.input_value("#webhook-secret")
            assert secret.startswith("whsec_")
            item = page.locator("#webhook-list li[data-webhook-id]")
            assert item.count() == 1 and rx.url in item.inner_text()
            assert "stagnation after 5" in item.inner_text()
            with Client(stack.url, stack.other_token) as api:
                [hook] = api.webhooks()
            assert hook["events"] == ["run.state_changed", "run.criteria_met"]
            assert "secret" not in hook
            # the test delivery: 500 first, then 200 after the backoff (GAITLAB_WEBHOOK_RETRY_BASE_S=1)
            item.locator("button[data-action='test']").click()
            row = page.locator("#delivery-log tbody tr", has_text="Test").first
            wait_for(lambda: row.get_attribute("data-state") == "delivered", 90)
            attempts = row.locator("ol.attempts li")
            assert attempts.count() == 2
            assert attempts.nth(0).inner_text().startswith("HTTP 500")
            assert attempts.nth(1).inner_text().startswith("HTTP 200")
            assert "Test" in row.inner_text()
            got = rx.wait_for(2, event="webhook.test")
        for request in got:
            assert request.json["event"] == "webhook.test"
            assert signing.verify(
                secret,
                request.body,
                request.headers["x-gaitlab-timestamp"],
                request.headers["x-gaitlab-signature"],
            )
        assert got[0].body == got[1].body
        assert got[0].headers["x-gaitlab-delivery"] == got[1].headers["x-gaitlab-delivery"]
        assert page.problems.errors == []  # type: ignore[attr-defined]
        # the page, filled, under axe (its CSP refuses an inline script: a context without it)
        axe_context = browser.new_context(base_url=stack.url, bypass_csp=True)
        try:
            axe_context.add_init_script(
                f"localStorage.setItem('gaitlab.token', {stack.other_token!r});"
            )
            axe_page = axe_context.new_page()
            axe_page.goto("/account")
            axe_page.wait_for_selector("#delivery-log tbody tr")
            assert axe_violations(axe_page) == []
        finally:
            axe_context.close()
        # deleted, after a confirmation: its log goes with it
        page.once("dialog", lambda dialog: dialog.accept())
        page.locator("#webhook-list button[data-action='delete']").click()
        page.wait_for_selector("#webhook-list li:text('No webhooks yet.')")
        wait_for(lambda: page.locator("#delivery-log-empty").count() == 1, 30)
    finally:
        context.close()
