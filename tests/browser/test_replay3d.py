"""The 3D replay on a finished run's page: drawn with WebGL (Chromium's software renderer) from
the run's own model, one mesh per geom, posed by the slider and the keyboard, saved as video,
and the page still passes axe-core with it open; the compare view overlays two gaits."""

from __future__ import annotations

import xml.etree.ElementTree as ET

import pytest

from tests.browser.live import LiveApp
from tests.browser.test_pages import axe_violations, open_page  # noqa: F401 (the fixture)

pytestmark = pytest.mark.browser

# Pixels that differ from the view's clear colour (#f7f9fc), and a checksum of the whole image.
PIXELS = """(id) => {
  const src = document.getElementById(id);
  const c = document.createElement('canvas');
  c.width = src.width; c.height = src.height;
  const ctx = c.getContext('2d');
  ctx.drawImage(src, 0, 0);
  const d = ctx.getImageData(0, 0, c.width, c.height).data;
  let drawn = 0; let sum = 0;
  for (let k = 0; k < d.length; k += 4) {
    if (Math.abs(d[k] - 247) + Math.abs(d[k + 1] - 249) + Math.abs(d[k + 2] - 252) > 24) drawn += 1;
    sum = (sum * 31 + d[k] + 7 * d[k + 1] + 13 * d[k + 2]) % 1000000007;
  }
  return { drawn, total: d.length / 4, sum };
}"""


def geoms_of(mjcf: str) -> list[str]:
    """The model's geom types, read with Python's own XML parser."""
    return [g.get("type", "sphere") for g in ET.fromstring(mjcf).iter("geom")]


def open_3d(page, run_id: int) -> None:  # type: ignore[no-untyped-def]
    page.goto(f"/runs/{run_id}")
    page.wait_for_function(
        "() => /Best of generation/.test(document.getElementById('recording-note')?.textContent)"
    )
    page.click(".replay-panel button[data-mode='3d']")
    page.wait_for_function(
        "() => Number(document.getElementById('replay3d-canvas')?.dataset.meshes) > 0"
    )


def test_the_3d_replay_draws_the_run_model_and_follows_the_slider(
    admin_page, stack: LiveApp, finished_run: dict
) -> None:  # type: ignore[no-untyped-def]
    page = admin_page
    run_id = finished_run["id"]
    with stack.client() as c:
        mjcf = c.get(f"/api/runs/{run_id}/model").text
        rec = c.get(f"/api/runs/{run_id}/recordings/latest").json()
    types = geoms_of(mjcf)
    assert "plane" in types and "capsule" in types and len(types) > 10
    open_3d(page, run_id)
    assert page.locator("#replay").is_hidden()  # the 2D views give way
    canvas = page.locator("#replay3d-canvas")
    # one mesh per geom of the model, the muscles of the recording beside them
    assert int(canvas.get_attribute("data-meshes")) == len(types)
    assert int(canvas.get_attribute("data-muscles")) == len(rec["trajectories"]["muscles"]["names"])
    # a text alternative, and labelled controls
    assert canvas.get_attribute("role") == "img"
    assert f"{len(types)} geoms" in canvas.get_attribute("aria-label")
    assert page.locator("#replay3d-play").inner_text() == "Play"
    assert page.get_by_label("Replay time (3D)").count() == 1
    assert page.get_by_label("Speed").count() >= 1

    first = page.evaluate(PIXELS, "replay3d-canvas")
    assert first["drawn"] > 0.02 * first["total"], first  # not a blank canvas

    # the slider poses the bodies at another frame: another image
    n = len(rec["trajectories"]["time"])
    page.eval_on_selector(
        "#replay3d-scrub",
        "(el, v) => { el.value = String(v); el.dispatchEvent(new Event('input', { bubbles: true })); }",
        n // 2,
    )
    assert canvas.get_attribute("data-frame") == str(n // 2)
    moved = page.evaluate(PIXELS, "replay3d-canvas")
    assert moved["sum"] != first["sum"] and moved["drawn"] > 0.02 * moved["total"]

    # the keyboard: a frame on with '.', back with ',', space plays and pauses
    canvas.focus()
    page.keyboard.press(".")
    assert canvas.get_attribute("data-frame") == str(n // 2 + 1)
    page.keyboard.press(",")
    page.keyboard.press(",")
    assert canvas.get_attribute("data-frame") == str(n // 2 - 1)
    page.keyboard.press(" ")
    assert page.locator("#replay3d-play").get_attribute("aria-pressed") == "true"
    page.wait_for_function(
        "(k) => document.getElementById('replay3d-canvas').dataset.frame !== String(k)",
        arg=n // 2 - 1,
    )
    page.keyboard.press(" ")
    assert page.locator("#replay3d-play").get_attribute("aria-pressed") == "false"

    # and back to the 2D views
    page.click(".replay-panel button[data-mode='2d']")
    assert page.locator("#replay").is_visible() and page.locator("#replay3d").is_hidden()


def test_the_3d_replay_saves_a_webm_video(admin_page, finished_run: dict) -> None:  # type: ignore[no-untyped-def]
    page = admin_page
    open_3d(page, finished_run["id"])
    with page.expect_download(timeout=60_000) as download:
        page.click("#replay3d-video")  # records from the start to the end of the recording
    saved = download.value
    assert saved.suggested_filename.startswith(f"run-{finished_run['id']}-generation-")
    assert saved.suggested_filename.endswith("-3d.webm")
    path = saved.path()
    with open(path, "rb") as f:
        head = f.read(4)
    assert head == b"\x1a\x45\xdf\xa3"  # EBML, the WebM container
    assert path.stat().st_size > 1000
    assert page.locator("#replay3d-video").inner_text() == "Record video"


def test_the_run_page_with_the_3d_view_has_no_serious_axe_violation(
    open_page,  # noqa: F811
    stack: LiveApp,
    finished_run: dict,
) -> None:  # type: ignore[no-untyped-def]
    watched = open_page(stack.admin_token)
    open_3d(watched.page, finished_run["id"])
    assert axe_violations(watched.page) == []
    assert not watched.errors, watched.errors


def test_the_compare_view_overlays_two_gaits_in_3d(
    admin_page, stack: LiveApp, finished_run: dict, second_finished_run: dict
) -> None:  # type: ignore[no-untyped-def]
    page = admin_page
    other = second_finished_run
    with stack.client() as c:
        types = geoms_of(c.get(f"/api/runs/{finished_run['id']}/model").text)
    page.goto(f"/compare?runs={finished_run['id']},{other['id']}")
    page.click("#compare-3d-show")
    page.wait_for_function(
        "() => Number(document.getElementById('compare-3d-canvas')?.dataset.meshes) > 0"
    )
    canvas = page.locator("#compare-3d-canvas")
    assert int(canvas.get_attribute("data-meshes")) == len(types)
    # the ghost: every geom but the ground, which both share
    assert int(canvas.get_attribute("data-ghost-meshes")) == len(types) - types.count("plane")
    before = page.evaluate(PIXELS, "compare-3d-canvas")
    assert before["drawn"] > 0.02 * before["total"]
    # the shared clock of the synchronized replays poses the overlay
    page.eval_on_selector(
        "#sync-phase",
        "(el) => { el.value = '50'; el.dispatchEvent(new Event('input', { bubbles: true })); }",
    )
    assert page.evaluate(PIXELS, "compare-3d-canvas")["sum"] != before["sum"]
