"""The library page (/library): cost of transport, stride length and stride frequency against
speed, each chart with a person's walking and running bands and the library's gaits (walking
and running, planar and 3D, told apart by the marker's shape), a ticked run's best among them,
reached from the runs list; no console error, no serious axe violation."""

from __future__ import annotations

import re

import pytest

from tests.browser import test_pages
from tests.browser.live import LiveApp
from tests.browser.test_pages import axe_violations

pytestmark = pytest.mark.browser
open_page = test_pages.open_page  # the fixture: a context that bypasses the CSP, for axe-core

CHARTS = ("speed-cot", "speed-stride", "speed-frequency")


def traces(page, chart: str) -> list[dict]:  # type: ignore[no-untyped-def]
    return page.evaluate(
        """(id) => document.getElementById(id).data.map((t) => ({
             name: t.name || null, meta: t.meta || null, x: Array.from(t.x), y: Array.from(t.y),
             symbols: t.marker && Array.isArray(t.marker.symbol) ? t.marker.symbol : null }))""",
        chart,
    )


def test_the_library_and_a_run_against_speed(open_page, stack: LiveApp, finished_run) -> None:  # type: ignore[no-untyped-def]
    watched = open_page(stack.admin_token)  # its context bypasses the CSP, for axe-core
    page = watched.page
    rid = finished_run["id"]
    with stack.client() as c:
        api = c.get(f"/api/speeds?runs={rid}").json()
    # from the runs list: tick the run, then Against speed
    page.goto("/")
    page.wait_for_selector(f"tr[data-run-id='{rid}']")
    button = page.locator("#speeds-runs")
    assert button.is_disabled()
    page.locator(f"tr[data-run-id='{rid}'] input.compare-select").check()
    assert button.is_enabled()
    button.click()
    page.wait_for_url(re.compile(rf"/library\?runs={rid}$"))
    for chart in CHARTS:
        page.wait_for_selector(f"#{chart} .main-svg")
    assert page.locator("nav.mainnav a[href='/library']").get_attribute("aria-current") == "page"

    library = {p["name"]: p for p in api["controllers"]}
    assert api["runs"][0]["cost_of_transport"] is not None  # the run's best has figures
    drawn_run = 0
    for chart, quantity in zip(
        CHARTS, ("cost_of_transport", "stride_length_m", "stride_frequency_hz"), strict=True
    ):
        drawn = traces(page, chart)
        humans = {t["meta"]["human"]: t for t in drawn if t["meta"] and "human" in t["meta"]}
        assert set(humans) == {"walk", "run"}, chart
        curve = next(c for c in api["human"] if c["gait"] == "walk" and c["quantity"] == quantity)
        assert humans["walk"]["y"] == pytest.approx(curve["mid"])
        # the library's points: every controller once, at its speed and figure
        points = [t for t in drawn if t["meta"] and "library" in t["meta"]]
        assert {t["meta"]["library"] for t in points} == {p["model"] for p in library.values()}
        xs = sorted(x for t in points for x in t["x"])
        assert xs == sorted(p["speed"] for p in library.values())
        ys = sorted(y for t in points for y in t["y"])
        assert ys == pytest.approx(sorted(p[quantity] for p in library.values()))
        symbols = {s for t in points for s in t["symbols"]}
        assert {"circle", "circle-open", "triangle-up", "triangle-up-open"} <= symbols
        run_traces = [t for t in drawn if t["meta"] and t["meta"].get("run") == rid]
        point = api["runs"][0]
        if point[quantity] is not None and point["speed"] is not None:
            drawn_run += 1
            assert len(run_traces) == 1 and run_traces[0]["x"] == [point["speed"]]
            assert f"model revision {point['model']}" in run_traces[0]["name"]
        summary = page.locator(f"#{chart}-summary").inner_text()
        assert "Umberger" in summary or "Roberts" in summary
    assert drawn_run >= 1
    # the figures' table: every gait drawn, the run linked
    rows = page.locator("#speed-table tbody tr")
    assert rows.count() == len(library) + 1
    assert page.locator(f"#speed-table a[href='/runs/{rid}']").count() == 1
    assert "model revision" in page.locator("#speed-key").inner_text()
    page.wait_for_timeout(500)
    assert watched.errors + axe_violations(page) == []


def test_a_bad_list_of_runs_is_said(admin_page) -> None:  # type: ignore[no-untyped-def]
    page = admin_page
    page.on("console", lambda _msg: None)
    page.goto("/library?runs=0")
    page.wait_for_selector(".error-panel")
    assert "run ids are from 1" in page.locator(".error-panel").inner_text()
    page.problems.errors.clear()  # type: ignore[attr-defined]  (the 422 is the point)


def test_the_run_page_downloads_the_best_gait_for_opensim(
    admin_page, stack: LiveApp, finished_run
) -> None:  # type: ignore[no-untyped-def]
    from catalogue import opensim

    page = admin_page
    rid = finished_run["id"]
    page.goto(f"/runs/{rid}")
    for fmt in ("mot", "sto"):
        button = page.locator(f"#run-actions [data-action='download-{fmt}']")
        button.wait_for()
        with page.expect_download() as download:
            button.click()
        got = download.value
        assert re.fullmatch(rf"run-{rid}-generation-\d+\.{fmt}", got.suggested_filename)
        header, columns = opensim.read_storage(open(got.path()).read())  # noqa: PTH123, SIM115
        assert int(header["nColumns"]) == len(columns) and "time" in columns
        assert header["inDegrees"] == ("yes" if fmt == "mot" else "no")
