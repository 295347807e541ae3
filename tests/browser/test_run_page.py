"""The run page draws what the API says: its buttons come from RunOut.allowed_actions, and
normalizeRun maps the documented RunOut only."""

from __future__ import annotations

import json

import pytest

from tests.browser.conftest import create_run
from tests.browser.live import LiveApp

pytestmark = pytest.mark.browser


def test_the_buttons_follow_allowed_actions(admin_page, stack: LiveApp) -> None:  # type: ignore[no-untyped-def]
    page = admin_page
    run = create_run(stack, generations=400, seed=13)
    with stack.client() as c:
        c.post(f"/api/runs/{run['id']}/cancel")
        true = c.get(f"/api/runs/{run['id']}").json()

    def answer(route) -> None:  # type: ignore[no-untyped-def]
        # a running run whose viewer may only cancel it: nothing else is offered
        body = {
            **true,
            "state": "RUNNING",
            "finished_at": None,
            "allowed_actions": ["cancel", "share"],
        }
        route.fulfill(status=200, content_type="application/json", body=json.dumps(body))

    page.route(f"**/api/runs/{run['id']}", answer)
    page.goto(f"/runs/{run['id']}")
    page.wait_for_selector("#run-actions [data-action='cancel']")
    assert page.locator("[data-action='cancel']").is_enabled()
    assert page.locator("[data-action='pause']").is_disabled()  # running, yet not offered
    assert page.locator("[data-action='resume']").is_disabled()
    assert page.locator("[data-action='clone']").count() == 0  # not offered: not shown
    assert page.locator("#share-panel").count() == 1


def test_normalize_run_maps_the_documented_run_only(admin_page, stack: LiveApp) -> None:  # type: ignore[no-untyped-def]
    run = create_run(stack, name="mapped", generations=2)
    with stack.client() as c:
        body = c.get(f"/api/runs/{run['id']}").json()
    mapped = admin_page.evaluate(
        """async (run) => {
          const { normalizeRun } = await import('/static/js/api.js');
          const extra = { ...run, best_speed: 99, best: { metrics: { mean_speed: 98 } } };
          return normalizeRun(extra);
        }""",
        body,
    )
    assert mapped["id"] == body["id"] and mapped["name"] == "mapped"
    assert mapped["state"] == body["state"].lower()
    assert mapped["gait"] == body["sim"]["gait"] and mapped["planar"] == body["sim"]["planar"]
    assert mapped["targetSpeed"] == body["sim"]["target_speed"]
    assert mapped["allowedActions"] == body["allowed_actions"]
    assert mapped["ownerName"] == body["owner"]["name"]
    assert mapped["maxGenerations"] == body["progress"]["max_generations"] == 2
    assert mapped["bestSpeed"] is None  # undocumented fields are not read
    assert "raw" not in mapped
