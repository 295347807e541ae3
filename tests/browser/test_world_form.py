"""The new-run form's World section: its limits the catalogue's, a push schedule of rows, the
slope, uneven ground and noise submitted as the run's `world`, the browser's and the API's
errors beside the field they name, the world summed up on the run page, and a clone's form
filled from its source."""

from __future__ import annotations

import re

import pytest

from tests.browser.live import LiveApp
from tests.browser.test_dashboard import run_meta

pytestmark = pytest.mark.browser


def error_of(page, field_id: str) -> str:  # type: ignore[no-untyped-def]
    return page.locator(f"#{field_id}-error").inner_text()


def limits(page, selector: str) -> tuple[float, float]:  # type: ignore[no-untyped-def]
    el = page.locator(selector)
    return float(el.get_attribute("min")), float(el.get_attribute("max"))


def test_a_run_in_a_pushed_sloped_rough_noisy_world(admin_page, stack: LiveApp) -> None:  # type: ignore[no-untyped-def]
    page = admin_page
    with stack.client() as c:
        served = c.get("/api/catalogue").json()["world"]
        before = c.get("/api/runs").json()["total"]
    page.goto("/new")
    page.wait_for_selector("#add-push")
    for f in served["fields"]:
        assert limits(page, f"#f-world-{f['name']}") == (f["minimum"], f["maximum"]), f["name"]
    for f in served["terrain"]:
        assert limits(page, f"#f-world-terrain-{f['name']}") == (f["minimum"], f["maximum"])
    page.select_option("#f-preset", "planar-walk-1.25")
    page.fill("#f-duration", "0.3")
    page.fill("#f-popsize", "4")
    page.fill("#f-generations", "1")
    page.fill("#f-seed", "5")

    # a push row: added, focused, its limits the catalogue's, its force labelled by its frame
    page.click("#add-push")
    assert page.evaluate("() => document.activeElement.id") == "f-push-1-time"
    push = served["push"]
    assert limits(page, "#f-push-1-duration") == (
        push["duration"]["minimum"],
        push["duration"]["maximum"],
    )
    assert page.locator("label[for='f-push-1-force-0']").inner_text() == "Force forward (N)"
    page.select_option("#f-push-1-frame", "world")
    assert page.locator("label[for='f-push-1-force-0']").inner_text() == "Force x (N)"
    page.select_option("#f-push-1-frame", "heading")
    offered = page.eval_on_selector_all("#f-push-1-body option", "els => els.map(e => e.value)")
    assert offered == push["bodies"]
    # a second row, removed again
    page.click("#add-push")
    page.get_by_role("button", name="Remove push 2").click()
    assert page.locator(".push-row").count() == 1

    page.fill("#f-push-1-duration", "0.05")
    page.fill("#f-push-1-force-0", "60")
    page.select_option("#f-push-1-body", "pelvis")
    page.fill("#f-world-slope_deg", "3")
    page.fill("#f-world-slope_start_m", "4")
    page.fill("#f-world-terrain-roughness", "0.005")
    page.fill("#f-world-terrain-seed", "2")
    page.fill("#f-world-sensor_noise", "0.01")

    # In the browser: a push after the rollout's end, a force past the cap
    page.fill("#f-push-1-time", "0.5")
    page.fill("#f-push-1-force-2", "5000")
    page.get_by_role("button", name="Start run").click()
    page.wait_for_selector("#f-push-1-time-error:not(:empty)")
    assert error_of(page, "f-push-1-time") == "Starts at or after the end of the rollout (0.3 s)."
    assert page.get_attribute("#f-push-1-time", "aria-invalid") == "true"
    assert page.evaluate("() => document.activeElement.id") == "f-push-1-time"
    assert "At most 5000 N in all" in error_of(page, "f-push-1-force")
    page.fill("#f-push-1-time", "0.1")
    page.fill("#f-push-1-force-2", "")

    # By the server: with the browser's limits lifted, each 422 stands beside its field (the
    # ground's seed beside the ground's seed, not the run's)
    page.evaluate(
        """() => { document.querySelector('#f-world-slope_deg').removeAttribute('max');
                   document.querySelector('#f-world-terrain-seed').removeAttribute('min'); }"""
    )
    page.fill("#f-world-slope_deg", "40")
    page.get_by_role("button", name="Start run").click()
    page.wait_for_selector("#f-world-slope_deg-error:not(:empty)")
    assert error_of(page, "f-world-slope_deg") == "40 is outside [-20, 20]"
    page.fill("#f-world-slope_deg", "3")
    page.fill("#f-world-terrain-seed", "-1")
    page.get_by_role("button", name="Start run").click()
    page.wait_for_selector("#f-world-terrain-seed-error:not(:empty)")
    assert error_of(page, "f-world-terrain-seed") == "-1 is outside [0, 2147483647]"
    assert error_of(page, "f-seed") == ""
    assert page.locator("#form-error").inner_text() == ""  # nothing left unplaced
    assert page.url.endswith("/new")
    with stack.client() as c:
        assert c.get("/api/runs").json()["total"] == before

    page.fill("#f-world-terrain-seed", "2")
    page.get_by_role("button", name="Start run").click()
    page.wait_for_url(re.compile(r"/runs/\d+$"))
    run_id = int(page.url.rsplit("/", 1)[1])
    with stack.client() as c:
        config = c.get(f"/api/runs/{run_id}").json()["config"]
    assert config["world"] == {
        "pushes": [
            {
                "time": 0.1,
                "duration": 0.05,
                "force": [60.0, 0.0, 0.0],
                "body": "pelvis",
                "frame": "heading",
            }
        ],
        "slope_deg": 3.0,
        "slope_start_m": 4.0,
        "terrain": {"roughness": 0.005, "seed": 2},
        "sensor_noise": 0.01,
    }
    page.wait_for_selector("dl.meta dt:text('World')")
    assert run_meta(page)["World"] == (
        "a push: 60 N forward at 0.1 s for 0.05 s on the pelvis; 3° uphill from 4 m ahead; "
        "uneven ground, SD 0.005 m (seed 2); sensor noise 0.01 (seed 0)"
    )

    # A clone's form starts from its source's world; without it the clone has none
    page.goto(f"/new?clone={run_id}")
    page.wait_for_selector("#f-push-1-time")
    assert page.input_value("#f-push-1-time") == "0.1"
    assert page.input_value("#f-push-1-force-0") == "60"
    assert page.input_value("#f-push-1-body") == "pelvis"
    assert page.input_value("#f-world-slope_deg") == "3"
    assert page.input_value("#f-world-slope_start_m") == "4"
    assert page.input_value("#f-world-terrain-roughness") == "0.005"
    page.get_by_role("button", name="Remove push 1").click()
    for field in (
        "slope_deg",
        "slope_start_m",
        "terrain-roughness",
        "terrain-seed",
        "sensor_noise",
    ):
        page.fill(f"#f-world-{field}", "")
    page.get_by_role("button", name=re.compile("Start clone")).click()
    page.wait_for_url(re.compile(r"/runs/\d+$"))
    clone_id = int(page.url.rsplit("/", 1)[1])
    assert clone_id != run_id
    with stack.client() as c:
        assert c.get(f"/api/runs/{clone_id}").json()["config"]["world"] is None
    page.wait_for_selector("dl.meta dt:text('World')")
    assert run_meta(page)["World"] == "level floor, no pushes or noise"
