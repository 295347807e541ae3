"""Starting from a working gait (a run's best or a library controller) and seeing the true best:
the form takes the source run's preset, model, duration and population and a small step size,
the API refuses a seed from the other model beside the field, the run page names the
generation it shows, and a finished run no longer says "live"."""

from __future__ import annotations

import re

import pytest

from tests.browser.conftest import SLOW, create_run, run_state, wait_for
from tests.browser.live import LiveApp

pytestmark = pytest.mark.browser


def choose_run(page, run_id: int) -> None:  # type: ignore[no-untyped-def]
    page.wait_for_selector(f"#f-warm_start option[value='run:{run_id}']", state="attached")
    page.select_option("#f-warm_start", f"run:{run_id}")


def test_starting_from_a_runs_best_takes_its_preset_duration_and_population(
    admin_page, stack: LiveApp, finished_run: dict
) -> None:  # type: ignore[no-untyped-def]
    page = admin_page
    with stack.client() as c:
        served = c.get("/api/catalogue").json()["run_options"]["sigma0"]
        source = c.get(f"/api/runs/{finished_run['id']}").json()
    assert source["preset"] == "planar-walk-1.25" and source["sim"]["planar"]
    page.goto("/new")
    page.wait_for_selector("#f-sigma0")
    assert page.input_value("#f-preset") == "walk-1.25"  # a 3D preset before the choice
    assert float(page.input_value("#f-sigma0")) == served["default"] == 0.3
    choose_run(page, finished_run["id"])
    wait_for(lambda: page.input_value("#f-preset") == "planar-walk-1.25", 10, what="the preset")
    assert page.is_checked("#f-planar-true")
    assert float(page.input_value("#f-duration")) == source["sim"]["duration"] == 1.0
    assert int(page.input_value("#f-popsize")) == source["config"]["popsize"] == 4
    assert float(page.input_value("#f-target_speed")) == source["sim"]["target_speed"]
    # a small step size around a working gait, and the one-line hint that says why
    assert float(page.input_value("#f-sigma0")) == served["warm_start_default"] == 0.05
    assert "0.05" in page.locator("#f-sigma0-hint").inner_text()
    # back to the preset's initial values: back to the default step size
    page.select_option("#f-warm_start", "")
    assert float(page.input_value("#f-sigma0")) == 0.3
    # a 3D preset with a planar run's best: the API refuses, beside the field
    choose_run(page, finished_run["id"])
    wait_for(lambda: page.input_value("#f-preset") == "planar-walk-1.25", 10, what="the preset")
    page.select_option("#f-preset", "walk-1.25")
    assert page.is_checked("#f-planar-false")
    page.fill("#f-generations", "1")
    page.get_by_role("button", name="Start run").click()
    page.wait_for_selector("#f-warm_start-error:not(:empty)")
    error = page.locator("#f-warm_start-error").inner_text()
    assert "planar" in error and "3D" in error, error
    assert page.url.endswith("/new")
    # the source's own model: accepted, with the source's values and the small step size
    choose_run(page, finished_run["id"])
    wait_for(lambda: page.input_value("#f-preset") == "planar-walk-1.25", 10, what="the preset")
    page.get_by_role("button", name="Start run").click()
    page.wait_for_url(re.compile(r"/runs/\d+$"))
    run_id = int(page.url.rsplit("/", 1)[1])
    with stack.client() as c:
        run = c.get(f"/api/runs/{run_id}").json()
        c.post(f"/api/runs/{run_id}/cancel")
    assert run["config"]["warm_start"] == {"run_id": finished_run["id"]}
    assert (run["preset"], run["sim"]["planar"], run["sim"]["duration"]) == (
        "planar-walk-1.25",
        True,
        1.0,
    )
    assert (run["config"]["popsize"], run["config"]["sigma0"]) == (4, 0.05)


def test_a_library_controller_starts_with_a_small_step_size(admin_page, stack: LiveApp) -> None:  # type: ignore[no-untyped-def]
    page = admin_page
    page.goto("/new")
    page.wait_for_selector(
        "#f-warm_start option[value='controller:planar-walk-1.25']", state="attached"
    )
    page.select_option("#f-warm_start", "controller:planar-walk-1.25")
    assert float(page.input_value("#f-sigma0")) == 0.05
    assert "0.05" in page.locator("#f-sigma0-hint").inner_text()
    # a step size typed in is the user's: another choice keeps it
    page.fill("#f-sigma0", "0.12")
    page.select_option("#f-warm_start", "")
    assert float(page.input_value("#f-sigma0")) == 0.12
    page.goto("/new?controller=planar-walk-1.25")  # a link to a controller too
    wait_for(lambda: page.input_value("#f-sigma0") == "0.05", 10, what="the step size")


def test_the_run_page_names_the_best_generation_it_shows(
    admin_page, stack: LiveApp, finished_run: dict
) -> None:  # type: ignore[no-untyped-def]
    page = admin_page
    with stack.client() as c:
        run = c.get(f"/api/runs/{finished_run['id']}").json()
    best = run["best_generation"]
    page.goto(f"/runs/{finished_run['id']}")
    page.wait_for_selector("#summary caption")
    wait_for(
        lambda: "Best gait (generation" in page.locator("#summary caption").inner_text(),
        20,
        what="the recording's summary",
    )
    caption = page.locator("#summary caption").inner_text()
    assert caption.startswith(f"Best gait (generation {best}, cost "), caption
    note = page.locator("#recording-note").inner_text()
    assert note.startswith(f"Best of generation {best}, cost "), note
    assert "follows" not in note


def test_a_finished_run_no_longer_says_live(admin_page, stack: LiveApp) -> None:  # type: ignore[no-untyped-def]
    page = admin_page
    # a warm worker tells a tiny run's generations faster than a page loads: the run is paused
    # as soon as it starts, and resumed once the page is open
    run = create_run(stack, generations=20, duration=2.0)
    wait_for(lambda: run_state(stack, run["id"]) != "QUEUED", SLOW, 0.02, what="the start")
    with stack.client() as c:
        paused = c.post(f"/api/runs/{run['id']}/pause")
    assert paused.status_code == 200, paused.text
    page.goto(f"/runs/{run['id']}")
    page.wait_for_selector("#cost-plot")
    page.wait_for_selector("#run-state .badge:text('paused')")
    page.locator("[data-action='resume']").click()
    # the generations arrive live ...
    wait_for(
        lambda: "live" in page.locator("#history-note").inner_text(),
        SLOW,
        0.25,
        what=f"a live generation\n{stack.logs()}",
    )
    page.wait_for_selector("#run-state .badge:text('completed')", timeout=SLOW * 1000)
    # ... and once the run has ended, the note says how many there are, not "live"
    with stack.client() as c:
        told = c.get(f"/api/runs/{run['id']}/generations").json()["total"]
    wait_for(
        lambda: page.locator("#history-note").inner_text() == f"{told} generations.",
        10,
        what="the note of a finished run",
    )
    assert "live" not in page.locator("#history-note").inner_text()
