"""The replays draw the world a recording tells (recording.world): the 2D views the ground's
profile on a slope and uneven ground and an arrow at the pushed body while its push acts, the
3D view the height-field mesh in the floor's place and a 3D arrow; a recording made before
worlds were recorded still replays on the flat floor; the compare page's synchronized replays
and 3D overlay read each run's own world.

The perturbed recording is the finished run's recorded best re-simulated here with a push, a
slope and uneven ground (the API takes no push schedule for a run), served for the run's
recordings by the page's own request routing."""

from __future__ import annotations

import json
from typing import Any

import pytest

from tests.browser.live import LiveApp

pytestmark = pytest.mark.browser

PUSH = {"time": 0.2, "duration": 0.2, "force": [90.0, 0.0, 0.0]}
WORLD = {"slope_deg": 5.0, "terrain_roughness": 0.02, "terrain_seed": 2}

# Pixels of the push arrows' purple (replay.js PUSH_COLOR, drawn at 90 % over the background).
PURPLE = """(el) => {
  const d = el.getContext('2d').getImageData(0, 0, el.width, el.height).data;
  let n = 0;
  for (let k = 0; k < d.length; k += 4) {
    if (Math.abs(d[k] - 135) + Math.abs(d[k + 1] - 60) + Math.abs(d[k + 2] - 158) < 60) n += 1;
  }
  return n;
}"""

SCRUB = """(el, v) => { el.value = String(v); el.dispatchEvent(new Event('input', { bubbles: true })); }"""


@pytest.fixture(scope="module")
def recorded(stack: LiveApp, finished_run: dict) -> dict[str, Any]:
    """The finished run's latest recording as the API serves it."""
    with stack.client() as c:
        res = c.get(f"/api/runs/{finished_run['id']}/recordings/latest")
        assert res.status_code == 200, res.text
        return res.json()


@pytest.fixture(scope="module")
def perturbed(stack: LiveApp, finished_run: dict, recorded: dict) -> dict[str, Any]:
    """The recorded best re-simulated with PUSH and WORLD, on through a fall (so that the
    frames before, during and after the push are all there)."""
    from worker.optimize.evaluate import json_safe
    from worker.runsetup import run_setup
    from worker.sim import simulate

    with stack.client() as c:
        config = c.get(f"/api/runs/{finished_run['id']}").json()["config"]
    sim = run_setup(config).config.replace(record=True, stop_on_fall=False, pushes=[PUSH], **WORLD)
    result = simulate(recorded["values"], sim)
    keep = {k: recorded[k] for k in ("run_id", "generation", "stage", "values")}
    return {**json_safe(result.to_dict()), **keep}


def serve(page, run_id: int, document: dict) -> None:  # type: ignore[no-untyped-def]
    """The page's requests for the run's recordings answered with `document`."""
    body = json.dumps(document)
    page.route(
        f"**/api/runs/{run_id}/recordings/*",
        lambda route: route.fulfill(status=200, content_type="application/json", body=body),
    )


def frame_at(document: dict, t: float) -> int:
    time = document["trajectories"]["time"]
    return min(range(len(time)), key=lambda k: abs(time[k] - time[0] - t))


def open_run(page, run_id: int) -> None:  # type: ignore[no-untyped-def]
    page.goto(f"/runs/{run_id}")
    page.wait_for_function(
        "() => /Best of generation/.test(document.getElementById('recording-note')?.textContent)"
    )


def test_a_runs_recording_tells_its_level_world(recorded: dict) -> None:
    assert recorded["world"]["pushes"] == [] and recorded["world"]["terrain"] is None
    assert recorded["world"]["slope_deg"] == 0.0


def test_the_2d_replay_draws_the_push_while_it_acts_and_the_ground(
    admin_page, finished_run: dict, perturbed: dict
) -> None:  # type: ignore[no-untyped-def]
    page = admin_page
    serve(page, finished_run["id"], perturbed)
    open_run(page, finished_run["id"])
    box = page.locator("#replay")
    terrain = perturbed["world"]["terrain"]
    assert box.get_attribute("data-pushes") == "1"
    assert box.get_attribute("data-slope-deg") == "5"
    assert int(box.get_attribute("data-terrain-cells")) == terrain["rows"] * terrain["cols"] > 0
    side = page.locator("#replay canvas.replay-canvas").first
    # the ground's profile is drawn cell by cell along the walking line
    assert int(side.get_attribute("data-ground-points")) > 50
    assert "uphill slope" in side.get_attribute("aria-label")
    assert "uneven ground" in page.locator("#replay .replay-note").inner_text()

    counts = {}
    for name, t in (("before", 0.1), ("during", 0.3), ("after", 0.6)):
        page.eval_on_selector("#replay-scrub", SCRUB, frame_at(perturbed, t))
        counts[name] = (box.get_attribute("data-pushes-active"), side.evaluate(PURPLE))
    assert counts["before"][0] == "0" and counts["after"][0] == "0"
    assert counts["during"][0] == "1"
    # the arrow and its label in the push's colour, over the legend's "100 N" arrow
    assert counts["during"][1] > counts["before"][1] + 30, counts
    assert counts["before"][1] > 0  # the legend
    assert abs(counts["after"][1] - counts["before"][1]) < 30, counts


def test_the_3d_replay_draws_the_height_field_and_the_push(
    admin_page, finished_run: dict, perturbed: dict
) -> None:  # type: ignore[no-untyped-def]
    page = admin_page
    serve(page, finished_run["id"], perturbed)
    open_run(page, finished_run["id"])
    page.click(".replay-panel button[data-mode='3d']")
    page.wait_for_function(
        "() => Number(document.getElementById('replay3d-canvas')?.dataset.meshes) > 0"
    )
    canvas = page.locator("#replay3d-canvas")
    terrain = perturbed["world"]["terrain"]
    assert int(canvas.get_attribute("data-terrain-cells")) == terrain["rows"] * terrain["cols"]
    assert canvas.get_attribute("data-slope-deg") == "5"
    assert canvas.get_attribute("data-pushes") == "1"
    assert "uneven ground" in canvas.get_attribute("aria-label")
    assert page.locator(".replay3d-push-legend").is_visible()
    for t, active in ((0.1, "0"), (0.3, "1"), (0.6, "0")):
        page.eval_on_selector("#replay3d-scrub", SCRUB, frame_at(perturbed, t))
        assert canvas.get_attribute("data-pushes-active") == active, t


def test_the_3d_replay_walks_onto_a_slope_ahead(
    admin_page, finished_run: dict, perturbed: dict
) -> None:  # type: ignore[no-untyped-def]
    """A recording whose slope starts ahead (worker/sim/world.py's slope_from): the scene is
    level under the walker before it and on the slope beyond the transition."""
    page = admin_page
    traj = perturbed["trajectories"]
    pelvis = traj["bodies"]["names"].index("pelvis")
    x = [frame[pelvis][0] for frame in traj["bodies"]["pos"]]
    k0, k1 = frame_at(perturbed, 0.1), len(x) - 1
    assert x[k1] - x[k0] > 0.2  # the recording walks on past the slope's start
    world = {
        **perturbed["world"],
        "terrain": None,
        "slope_start_m": 0.5,
        "slope_from": x[k0],
        "slope_transition_m": 0.1,
    }
    serve(page, finished_run["id"], {**perturbed, "world": world})
    open_run(page, finished_run["id"])
    page.click(".replay-panel button[data-mode='3d']")
    page.wait_for_function(
        "() => Number(document.getElementById('replay3d-canvas')?.dataset.meshes) > 0"
    )
    canvas = page.locator("#replay3d-canvas")
    assert "slope from 0.5 m ahead" in canvas.get_attribute("aria-label")
    page.eval_on_selector("#replay3d-scrub", SCRUB, 0)
    assert canvas.get_attribute("data-slope-here-deg") == "0.00"
    page.eval_on_selector("#replay3d-scrub", SCRUB, k1)
    assert canvas.get_attribute("data-slope-here-deg") == "5.00"


def test_an_old_recording_replays_on_the_flat_floor(
    admin_page, finished_run: dict, recorded: dict
) -> None:  # type: ignore[no-untyped-def]
    page = admin_page
    old = {k: v for k, v in recorded.items() if k != "world"}
    serve(page, finished_run["id"], old)
    open_run(page, finished_run["id"])
    box = page.locator("#replay")
    assert box.get_attribute("data-pushes") == "0"
    assert box.get_attribute("data-terrain-cells") == "0"
    assert box.get_attribute("data-slope-deg") == "0"
    side = page.locator("#replay canvas.replay-canvas").first
    assert side.get_attribute("data-ground-points") == "2"  # the level line
    assert side.evaluate(PURPLE) == 0  # no push arrow, no legend
    page.click(".replay-panel button[data-mode='3d']")
    page.wait_for_function(
        "() => Number(document.getElementById('replay3d-canvas')?.dataset.meshes) > 0"
    )
    canvas = page.locator("#replay3d-canvas")
    assert canvas.get_attribute("data-terrain-cells") == "0"
    assert page.locator(".replay3d-push-legend").is_hidden()


def test_the_compare_replays_read_each_runs_world(
    admin_page, finished_run: dict, second_finished_run: dict, perturbed: dict, recorded: dict
) -> None:  # type: ignore[no-untyped-def]
    page = admin_page
    other = second_finished_run
    serve(page, finished_run["id"], perturbed)
    serve(page, other["id"], {k: v for k, v in recorded.items() if k != "world"})
    page.goto(f"/compare?runs={finished_run['id']},{other['id']}")
    first = page.locator(f".compare-replay[data-run='{finished_run['id']}']")
    second = page.locator(f".compare-replay[data-run='{other['id']}']")
    first.wait_for()
    second.wait_for()
    terrain = perturbed["world"]["terrain"]
    assert int(first.get_attribute("data-terrain-cells")) == terrain["rows"] * terrain["cols"]
    assert first.get_attribute("data-pushes") == "1"
    assert second.get_attribute("data-terrain-cells") == "0"
    assert second.get_attribute("data-pushes") == "0"
    page.click("#compare-3d-show")
    page.wait_for_function(
        "() => Number(document.getElementById('compare-3d-canvas')?.dataset.meshes) > 0"
    )
    overlay = page.locator("#compare-3d-canvas")
    # the ground drawn is the first gait's
    assert int(overlay.get_attribute("data-terrain-cells")) == terrain["rows"] * terrain["cols"]
    assert overlay.get_attribute("data-slope-deg") == "5"
    assert "first gait" in page.locator("#compare-3d-note").inner_text()
