"""The run page draws what the API says: its buttons come from RunOut.allowed_actions, and
normalizeRun maps the documented RunOut only."""

from __future__ import annotations

import json
import time

import pytest

from tests.browser.conftest import SLOW, create_run, live_run, run_state, wait_for
from tests.browser.live import LiveApp

pytestmark = pytest.mark.browser


def test_the_buttons_follow_allowed_actions(admin_page, stack: LiveApp) -> None:  # type: ignore[no-untyped-def]
    page = admin_page
    run = live_run(stack, seed=13)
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
    # undocumented fields are not read: the speed is the documented best metrics' (none until
    # the worker has finished a generation, which it may have by the time of the GET)
    documented = (body.get("best_metrics") or {}).get("mean_speed")
    assert mapped["bestSpeed"] == documented and mapped["bestSpeed"] not in (98, 99)
    assert "raw" not in mapped


def recorded_run(stack: LiveApp) -> tuple[int, dict[int, dict]]:
    """A finished run with a recording of each of its three generations' bests: the run's own
    final recording, and two made from it for the generations before, their knee angles moved
    by 10° a generation so that each draws its own curve."""
    from backend.db import Database
    from backend.runs import pipeline
    from backend.settings import Settings

    # near a walking gait, so that each rollout has complete strides
    run = create_run(
        stack,
        generations=3,
        duration=2.5,
        seed=4,
        warm_start={"controller": "planar-walk-1.25"},
        sigma0=0.01,
    )
    wait_for(lambda: run_state(stack, run["id"]) == "COMPLETED", SLOW, 0.5, "the run to finish")
    rid = run["id"]
    with stack.client() as c:

        def recorded() -> tuple[int, ...]:
            items = c.get(f"/api/runs/{rid}/recordings").json()["items"]
            return tuple(sorted(r["generation"] for r in items))

        # a generation's best may still be recorded just after the run completes: wait until
        # the recordings hold the run's best and have not changed for a few seconds
        best = c.get(f"/api/runs/{rid}").json()["best_generation"]
        seen = {"kept": recorded(), "since": time.monotonic()}

        def settled() -> tuple[int, ...] | None:
            now = recorded()
            if now != seen["kept"]:
                seen.update(kept=now, since=time.monotonic())
            rested = time.monotonic() - seen["since"] >= 3.0
            return now if rested and best in now else None

        kept = set(wait_for(settled, SLOW, 0.5, "the run's recordings"))
        final = c.get(f"/api/runs/{rid}/recordings/latest").json()
    db = Database(Settings(_env_file=None, var_dir=stack.var_dir).database_url)
    try:
        for g in sorted({0, 1, 2} - kept):
            doc = json.loads(json.dumps(final))
            doc["generation"] = g
            for side in ("left", "right"):
                knee = doc["gait_cycle"][side]["knee_flexion_deg"]
                knee["mean"] = [v + 10.0 * (g + 1) for v in knee["mean"]]
            with db.write() as session:
                pipeline.store_recording(session, rid, g, doc["cost"], doc, kept=3)
    finally:
        db.dispose()
    with stack.client() as c:
        docs = {g: c.get(f"/api/runs/{rid}/recordings/{g}").json() for g in (0, 1, 2)}
    return rid, docs


def knee_curve(page) -> list[float]:  # type: ignore[no-untyped-def]
    return page.evaluate(
        "() => Array.from(document.querySelector(\"#gait-plots [data-signal='knee_flexion_deg']\")"
        ".data.find((t) => t.name === 'simulation, right').y)"
    )


def test_the_generation_picker_shows_any_recorded_best(admin_page, stack: LiveApp) -> None:  # type: ignore[no-untyped-def]
    page = admin_page
    rid, docs = recorded_run(stack)
    latest = max(docs)
    page.goto(f"/runs/{rid}")
    page.wait_for_selector("#recording-picker:not([disabled])")
    options = page.eval_on_selector(
        "#recording-picker", "el => [...el.options].map(o => [o.value, o.textContent])"
    )
    assert [v for v, _ in options] == ["latest", "2", "1", "0"], options
    assert options[0][1].startswith(f"Latest: Generation {latest}: cost ")
    assert page.input_value("#recording-picker") == "latest"
    wait_for(lambda: "generation 2" in page.locator("#gait-note").inner_text(), 20, what="gait")
    assert knee_curve(page) == docs[2]["gait_cycle"]["right"]["knee_flexion_deg"]["mean"]
    # an older best: every panel shows it
    page.select_option("#recording-picker", "0")
    wait_for(lambda: "generation 0" in page.locator("#gait-note").inner_text(), 20, what="pick")
    assert knee_curve(page) == docs[0]["gait_cycle"]["right"]["knee_flexion_deg"]["mean"]
    assert page.locator("#recording-note").inner_text().startswith("Best of generation 0, cost")
    caption = page.locator("#summary caption").inner_text()
    assert caption.startswith("Best gait (generation 0, cost"), caption
    assert page.locator("#activation-plot .main-svg").count() >= 1
    # and back to the latest, by keyboard
    page.focus("#recording-picker")
    page.keyboard.press("Home")
    wait_for(lambda: "generation 2" in page.locator("#gait-note").inner_text(), 20, what="back")
    assert knee_curve(page) == docs[2]["gait_cycle"]["right"]["knee_flexion_deg"]["mean"]


def test_a_what_if_run_is_compared_with_the_controller_it_started_from(
    admin_page, stack: LiveApp
) -> None:  # type: ignore[no-untyped-def]
    page = admin_page
    run = create_run(
        stack,
        generations=2,
        duration=2.5,
        seed=6,
        warm_start={"controller": "planar-walk-1.25"},
        body={"strength": {"SOL": 0.8}},
        sigma0=0.01,
    )
    rid = run["id"]
    wait_for(lambda: run_state(stack, rid) == "COMPLETED", SLOW, 0.5, "the run to finish")
    with stack.client() as c:
        source = c.get(f"/api/runs/{rid}/source/recording").json()
        best = c.get(f"/api/runs/{rid}/recordings/latest").json()
    assert source["source"] == {"controller": "planar-walk-1.25"}
    page.goto(f"/runs/{rid}")
    page.wait_for_selector("#source-compare table")
    name = "planar-walk-1.25 (gait library)"
    headers = page.eval_on_selector_all(
        "#source-compare thead th", "els => els.map(e => e.textContent)"
    )
    assert headers == ["Quantity", "This run", name, "Change"]
    rows = page.evaluate(
        "() => Object.fromEntries([...document.querySelectorAll('#source-compare tbody tr')]"
        ".map(r => [r.dataset.quantity, [...r.querySelectorAll('td')].map(td => td.textContent)]))"
    )
    assert rows["Speed"][:2] == [
        f"{best['metrics']['mean_speed']:.2f} m/s",
        f"{source['metrics']['mean_speed']:.2f} m/s",
    ]
    assert rows["Human-likeness"][:2] == [
        f"{best['human']['score']:.0f} / 100",
        f"{source['human']['score']:.0f} / 100",
    ]
    # the source's gait cycle drawn under the run's own
    traces = page.evaluate(
        "() => Object.fromEntries(document.querySelector(\"#gait-plots [data-signal='knee_flexion_deg']\")"
        ".data.map(t => [t.name, Array.from(t.y)]))"
    )
    assert traces[f"{name}, right"] == source["gait_cycle"]["right"]["knee_flexion_deg"]["mean"]
    assert traces["simulation, right"] == best["gait_cycle"]["right"]["knee_flexion_deg"]["mean"]
    assert name in page.locator("#gait-note").inner_text()
    # a run from nothing has no comparison
    plain = create_run(stack, generations=1, duration=0.3)
    page.goto(f"/runs/{plain['id']}")
    page.wait_for_selector("#cost-plot .main-svg")
    assert page.locator("#source-title").is_hidden()
