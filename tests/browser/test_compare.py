"""Comparing runs: ticked in the runs list, the compare page overlays their cost curves and best
gait cycles over the human bands with a legend naming each run, shows their best gaits'
figures side by side and only the configuration fields that differ, and replays the best gaits
synchronized by gait cycle; with no console error."""

from __future__ import annotations

import re

import pytest

from tests.browser.conftest import SLOW, create_run, run_state, wait_for
from tests.browser.live import LiveApp

pytestmark = pytest.mark.browser

# walking gaits with complete strides: the shipped planar walk, re-optimized for two
# generations under two effort models (everything else alike)
WALK = {
    "warm_start": {"controller": "planar-walk-1.25"},
    "duration": 3.0,
    "generations": 2,
    "seed": 5,
}


@pytest.fixture(scope="module")
def two_walks(stack: LiveApp) -> list[dict]:
    runs = [
        create_run(stack, name="walk, metabolic", effort="metabolic", **WALK),
        create_run(stack, name="walk, min. activation", effort="activation", **WALK),
    ]
    for run in runs:
        wait_for(
            lambda run=run: run_state(stack, run["id"]) in {"COMPLETED", "FAILED"},
            SLOW,
            0.5,
            f"run {run['id']} to finish\n{stack.logs()}",
        )
        assert run_state(stack, run["id"]) == "COMPLETED", stack.logs()
    return runs


def test_ticked_runs_open_the_compare_page(admin_page, stack: LiveApp, two_walks) -> None:  # type: ignore[no-untyped-def]
    page = admin_page
    first, second = (r["id"] for r in two_walks)
    page.goto("/")
    compare = page.locator("#compare-runs")
    assert compare.is_disabled()
    # ticked in this order; one run is not a comparison
    page.locator(f"tr[data-run-id='{second}'] input.compare-select").check()
    assert compare.is_disabled() and "one more" in page.locator("#compare-hint").inner_text()
    page.locator(f"tr[data-run-id='{first}'] input.compare-select").check()
    page.wait_for_timeout(3500)  # a refresh of the list keeps the ticks
    assert page.locator(f"tr[data-run-id='{first}'] input.compare-select").is_checked()
    assert compare.is_enabled() and compare.inner_text() == "Compare 2 runs"
    compare.click()
    page.wait_for_url(re.compile(rf"/compare\?runs={second}(,|%2C){first}$"))
    page.wait_for_selector("#compare-cost .main-svg")
    assert page.title() == f"Compare #{second}, #{first} · gaitlab"

    # the legend names each run in the order asked, each with its own dash style
    legend = page.locator("#compare-legend li")
    assert legend.count() == 2
    assert "walk, min. activation" in legend.nth(0).inner_text()
    assert "walk, metabolic" in legend.nth(1).inner_text()
    dashes = [legend.nth(i).get_attribute("data-dash") for i in range(2)]
    assert len(set(dashes)) == 2
    # the cost curves: one trace per run, named as in the legend; a term of the breakdown
    names = page.evaluate("() => document.getElementById('compare-cost').data.map((t) => t.name)")
    assert names == [f"#{second} walk, min. activation", f"#{first} walk, metabolic"]
    page.select_option("#compare-term", "effort")
    page.wait_for_function(
        "() => document.getElementById('compare-cost').layout.title.text.includes('effort')"
    )
    assert page.locator("#compare-sigma .main-svg").count() >= 1
    # each gait cycle over the human band: the band and both runs on every plot, named above
    assert page.locator("#compare-cycle-legend li").count() == 2
    for signal in (
        "hip_flexion_deg",
        "knee_flexion_deg",
        "ankle_dorsiflexion_deg",
        "pelvis_tilt_deg",
        "grf_vertical_bw",
    ):
        plot = page.locator(f"#compare-cycles [data-signal='{signal}']")
        plot.locator(".main-svg").first.wait_for()
        assert plot.get_attribute("data-runs") == "2", signal
        traces = page.evaluate(
            "(s) => document.querySelector(`#compare-cycles [data-signal='${s}']`).data"
            ".map((t) => t.name || '')",
            signal,
        )
        assert any("Bovi" in t for t in traces), traces  # the human band
    # the summary: a column per run, the figures of each best gait, human-likeness included
    summary = page.locator("#compare-summary")
    assert summary.locator("thead th[data-run]").count() == 2
    for quantity in ("Stride length", "Cost of transport", "Human-likeness", "Wall time"):
        cells = summary.locator(f"tr[data-quantity='{quantity}'] td")
        assert cells.count() == 2
        assert all(cells.nth(i).inner_text() not in ("", "–") for i in range(2)), quantity
    # only what differs: the effort model
    diff = page.locator("#compare-diff tbody tr")
    assert [diff.nth(i).get_attribute("data-field") for i in range(diff.count())] == ["effort"]
    assert page.locator("#compare-diff tr[data-field='effort'] td").all_inner_texts() == [
        "activation",
        "metabolic",
    ]
    # the replays, side by side, on one clock in strides
    page.wait_for_selector("#compare-replays .compare-replay-item >> nth=1")
    assert page.locator("#compare-replays canvas").count() == 4  # side and front, each run
    assert page.locator("#replay-scrub").count() == 0  # the players' own controls left out
    before = page.locator("#sync-phase-out").inner_text()
    page.locator("#sync-play").click()
    page.wait_for_function(
        "(t) => document.getElementById('sync-phase-out').textContent !== t", arg=before
    )
    page.locator("#sync-play").click()
    assert page.locator("#sync-play").get_attribute("aria-pressed") == "false"


def test_a_run_the_user_may_not_read_refuses_the_page(
    admin_page, stack: LiveApp, two_walks
) -> None:  # type: ignore[no-untyped-def]
    page = admin_page
    page.goto(f"/compare?runs={two_walks[0]['id']},999999")
    page.wait_for_selector(".error-panel")
    assert "run 999999 not found" in page.locator(".error-panel").inner_text()
    assert page.locator("#compare-legend").count() == 0
