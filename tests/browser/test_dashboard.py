"""The dashboard in a real browser against the real stack: submit through the form and watch the
cost curve grow live, read the gait plots against the human bands, pause and resume, share
read-only, and see the form's errors beside the fields."""

from __future__ import annotations

import re
import time

import pytest

from tests.browser.conftest import SLOW, create_run, live_run, new_page, run_state, wait_for
from tests.browser.live import LiveApp

pytestmark = pytest.mark.browser


def cost_x(page) -> list[int]:  # type: ignore[no-untyped-def]
    return page.evaluate(
        "() => { const d = document.querySelector('#cost-plot');"
        " return d && d.data && d.data.length ? Array.from(d.data[0].x) : []; }"
    )


def wait_for_points(
    page, stack: LiveApp, run_id: int, more_than: int, timeout: float = SLOW
) -> int:  # type: ignore[no-untyped-def]
    """Waits until the page's cost curve has more than `more_than` points; fails at once when
    the run fails."""

    def points() -> int:
        n = len(cost_x(page))
        if n > more_than:
            return n
        with stack.client() as c:
            run = c.get(f"/api/runs/{run_id}").json()
        if run["state"] == "FAILED":
            raise AssertionError(f"run {run_id} failed: {run['error']}\n{stack.logs()}")
        return 0

    return wait_for(points, timeout, 0.5, what=f"more than {more_than} points\n{stack.logs()}")


def test_a_page_without_a_token_asks_for_one_and_refuses_a_wrong_one(
    browser, stack: LiveApp
) -> None:
    context, page = new_page(browser, stack, None)
    try:
        page.goto("/")
        page.get_by_label("API token").fill("gla_not-a-valid-token-at-all-000000000")
        page.get_by_role("button", name="Sign in").click()
        page.wait_for_selector("#login-token-error:text('not valid')")
        page.get_by_label("API token").fill(stack.admin_token)
        page.get_by_role("button", name="Sign in").click()
        page.wait_for_selector("#runs-table")
        assert page.locator("#account").inner_text().startswith("admin")
    finally:
        context.close()


def test_the_token_in_the_address_is_stored_and_removed_from_it(admin_page) -> None:  # type: ignore[no-untyped-def]
    assert "token=" not in admin_page.url
    stored = admin_page.evaluate("() => localStorage.getItem('gaitlab.token')")
    assert stored and stored.startswith("gla_")


def test_invalid_input_shows_the_error_beside_the_field(admin_page, stack: LiveApp) -> None:  # type: ignore[no-untyped-def]
    page = admin_page
    with stack.client() as c:
        before = c.get("/api/runs").json()["total"]
    page.goto("/new")
    page.wait_for_selector("#f-target_speed")
    # In the browser: a walk preset takes 0.5–2.2 m/s.
    page.check("#f-gait-walk")
    page.fill("#f-target_speed", "3.2")
    page.get_by_role("button", name="Start run").click()
    error = page.locator("#f-target_speed-error")
    assert re.search(r"0\.5.*2\.2", error.inner_text()), error.inner_text()
    assert page.get_attribute("#f-target_speed", "aria-invalid") == "true"
    assert page.evaluate("() => document.activeElement.id") == "f-target_speed"
    # By the server: with the browser's limit lifted, the 422 names the field.
    page.fill("#f-target_speed", "1.3")
    page.evaluate("() => document.querySelector('#f-popsize').removeAttribute('min')")
    page.fill("#f-popsize", "1")
    page.get_by_role("button", name="Start run").click()
    page.wait_for_selector("#f-popsize-error:not(:empty)")
    assert "greater than or equal to 2" in page.locator("#f-popsize-error").inner_text()
    assert page.url.endswith("/new")
    with stack.client() as c:
        assert c.get("/api/runs").json()["total"] == before


FORM_RANGED = ("duration", "popsize", "generations", "sigma0", "seed")


def form_takes(page, field: str, value: float) -> bool:  # type: ignore[no-untyped-def]
    """Whether the new-run form finds `value` valid in `field` (the browser's own check of the
    input's limits, which the form sets from the catalogue)."""
    page.fill(f"#f-{field}", repr(value) if isinstance(value, float) else str(value))
    return bool(page.eval_on_selector(f"#f-{field}", "el => el.checkValidity()"))


def api_takes(stack: LiveApp, preset: str, field: str, value: float, gait: str) -> bool:
    """Whether the API takes `value` for `field`, without creating a run: the body names a
    controller that does not exist, refused only after the whole configuration passed."""
    body = {
        "preset": preset,
        "gait": gait,
        field: value,
        "warm_start": {"controller": "no-such-controller"},
    }
    with stack.client(stack.other_token) as c:
        res = c.post("/api/runs", json=body)
    assert res.status_code == 422, res.text
    fields = [e["field"] for e in res.json()["errors"]]
    assert fields in (["warm_start.controller"], [field]), fields
    return fields == ["warm_start.controller"]


def test_the_form_and_the_api_take_the_same_ranges_and_defaults(admin_page, stack: LiveApp) -> None:  # type: ignore[no-untyped-def]
    """The form's limits and defaults are the catalogue the API serves; at each end of every
    range and just past it, the form and the API agree on what is valid."""
    page = admin_page
    with stack.client() as c:
        served = c.get("/api/catalogue").json()
    page.goto("/new")
    page.wait_for_selector("#f-target_speed")
    options = served["run_options"]
    assert page.input_value("#f-preset") == served["default_preset"]
    assert page.input_value("#f-objective") == served["default_objective"]
    select_values = "el => [...el.options].map(o => o.value)"
    assert page.eval_on_selector("#f-effort", select_values) == [
        e["name"] for e in served["efforts"]
    ]
    assert page.eval_on_selector("#f-objective", select_values) == [
        o["name"] for o in served["objectives"]
    ]
    assert page.eval_on_selector("#f-preset", select_values) == [
        p["name"] for p in served["presets"]
    ]
    for name in ("popsize", "generations", "sigma0"):
        assert float(page.input_value(f"#f-{name}")) == options[name]["default"], name
    preset = next(p for p in served["presets"] if p["name"] == served["default_preset"])
    assert float(page.input_value("#f-duration")) == preset["duration"]
    assert float(page.input_value("#f-target_speed")) == preset["target_speed"]

    def ends(lo: float, hi: float, integer: bool) -> list[float]:
        step = 1 if integer else round(max(1e-3, 1e-3 * (hi - lo)), 6)
        out = [lo, hi, lo - step, hi + step]
        if integer:
            out.append(lo + 0.5)
        return [int(v) if integer and v == int(v) else v for v in out]

    checked = 0
    for name in FORM_RANGED:
        o = options[name]
        el = page.locator(f"#f-{name}")
        assert (float(el.get_attribute("min")), float(el.get_attribute("max"))) == (
            o["minimum"],
            o["maximum"],
        ), name
        for value in ends(o["minimum"], o["maximum"], o["integer"]):
            form = form_takes(page, name, value)
            assert form == api_takes(stack, "walk-1.25", name, value, "walk"), (name, value, form)
            checked += 1
        page.fill(f"#f-{name}", str(o["default"] if o["default"] is not None else ""))
    for gait in served["gaits"]:
        page.check(f"#f-gait-{gait['name']}")
        lo, hi = gait["target_speed"]["minimum"], gait["target_speed"]["maximum"]
        el = page.locator("#f-target_speed")
        assert (float(el.get_attribute("min")), float(el.get_attribute("max"))) == (lo, hi)
        for value in (lo, hi, round(lo - 0.01, 6), round(hi + 0.01, 6)):
            form = form_takes(page, "target_speed", value)
            api = api_takes(stack, "walk-1.25", "target_speed", value, gait["name"])
            assert form == api, (gait["name"], value, form)
            checked += 1
    assert checked >= 30
    # the case: walk at 3.0 m/s is refused by both, with the same range in the message
    page.check("#f-gait-walk")
    assert not form_takes(page, "target_speed", 3.0)
    assert not api_takes(stack, "walk-1.25", "target_speed", 3.0, "walk")
    page.get_by_role("button", name="Start run").click()
    assert "from 0.5 to 2.2 m/s" in page.locator("#f-target_speed-error").inner_text()


def test_a_run_submitted_through_the_form_gains_points_live(admin_page, stack: LiveApp) -> None:  # type: ignore[no-untyped-def]
    page = admin_page
    page.goto("/new")
    page.wait_for_selector("#f-preset option[value='planar-walk-1.25']", state="attached")
    page.select_option("#f-preset", "planar-walk-1.25")
    assert page.is_checked("#f-planar-true")
    page.fill("#f-duration", "0.5")
    page.fill("#f-popsize", "4")
    page.fill("#f-generations", "5")
    page.fill("#f-seed", "11")
    page.get_by_role("button", name="Start run").click()
    page.wait_for_url(re.compile(r"/runs/\d+$"))
    run_id = int(page.url.rsplit("/", 1)[1])
    with stack.client() as c:
        config = c.get(f"/api/runs/{run_id}").json()["config"]
    assert (config["popsize"], config["generations"], config["seed"], config["duration"]) == (
        4,
        5,
        11,
        0.5,
    )
    # The page was drawn once; the generations arrive through the event stream.
    page.evaluate("() => { window.__samePage = true; }")
    first = wait_for_points(page, stack, run_id, 0)
    wait_for_points(page, stack, run_id, first)
    page.wait_for_selector("#run-state .badge:text('completed')", timeout=SLOW * 1000)
    assert page.evaluate("() => window.__samePage === true")
    xs = cost_x(page)
    assert xs == list(range(5)), xs  # every generation once, in order
    assert page.locator("#run-progress-text").inner_text() == "generation 5 of 5"
    # best ≤ median ≤ worst on the drawn curves, and a log axis
    data = page.evaluate(
        "() => document.querySelector('#cost-plot').data.map(t => [t.name, Array.from(t.y)])"
    )
    by_name = dict(data)
    assert all(
        b <= m <= w
        for b, m, w in zip(by_name["best"], by_name["median"], by_name["worst"], strict=True)
    )
    assert page.evaluate("() => document.querySelector('#cost-plot').layout.yaxis.type") == "log"
    assert any(name.startswith("best: ") for name in by_name)  # the best's breakdown
    sigma = page.evaluate("() => Array.from(document.querySelector('#sigma-plot').data[0].y)")
    assert len(sigma) == 5


def run_meta(page) -> dict[str, str]:  # type: ignore[no-untyped-def]
    """The run page's header facts, {label: text}."""
    return page.evaluate(
        "() => Object.fromEntries([...document.querySelectorAll('dl.meta > div')]"
        ".map(d => [d.querySelector('dt').textContent, d.querySelector('dd').textContent]))"
    )


def test_a_run_started_from_a_library_controller(admin_page, stack: LiveApp) -> None:  # type: ignore[no-untyped-def]
    page = admin_page
    with stack.client() as c:
        controller = c.get("/api/controllers/planar-walk-1.25").json()
    page.goto("/new")
    page.wait_for_selector(
        "#f-warm_start option[value='controller:planar-walk-1.25']", state="attached"
    )
    assert page.input_value("#f-preset") == "walk-1.25"  # the default, before a choice
    # Choosing a controller fills its preset, model, speed and objective
    page.select_option("#f-warm_start", "controller:planar-walk-1.25")
    assert page.input_value("#f-preset") == "planar-walk-1.25"
    assert page.is_checked("#f-planar-true")
    assert float(page.input_value("#f-target_speed")) == controller["target_speed"]
    assert page.input_value("#f-objective") == controller["objective"] == "paper"
    # ... which stay editable; the objective from the keyboard, its help text follows
    page.fill("#f-target_speed", "1.3")
    page.focus("#f-objective")
    page.keyboard.press("End")  # the last option: paced
    assert page.input_value("#f-objective") == "paced"
    assert "target speed" in page.locator("#f-objective-hint").inner_text()
    assert page.get_attribute("#f-objective", "aria-describedby").startswith("f-objective-hint")
    page.fill("#f-duration", "0.5")
    page.fill("#f-popsize", "4")
    page.fill("#f-generations", "1")
    page.get_by_role("button", name="Start run").click()
    page.wait_for_url(re.compile(r"/runs/\d+$"))
    run_id = int(page.url.rsplit("/", 1)[1])
    with stack.client() as c:
        run = c.get(f"/api/runs/{run_id}").json()
    assert run["config"]["warm_start"]["controller"] == "planar-walk-1.25"
    assert run["config"]["start_values"] == controller["values"]
    assert (run["preset"], run["sim"]["target_speed"], run["sim"]["objective"]) == (
        "planar-walk-1.25",
        1.3,
        "paced",
    )
    page.wait_for_selector("dl.meta dt:text('Objective')")
    meta = run_meta(page)
    assert meta["Objective"] == "Paced"
    assert meta["Warm start"] == "gait library: planar-walk-1.25"
    page.wait_for_selector("#run-state .badge:text('completed')", timeout=SLOW * 1000)
    page.goto("/")
    row = page.locator(f"#runs-table tr[data-run-id='{run_id}']")
    row.wait_for()
    assert row.locator("[data-col='state']").inner_text() == "completed"


def test_an_unknown_library_controller_is_shown_beside_the_field(
    admin_page, stack: LiveApp
) -> None:  # type: ignore[no-untyped-def]
    page = admin_page
    page.goto("/new?controller=planar-walk-1.25")  # a link to a controller fills the form too
    page.wait_for_selector(
        "#f-warm_start option[value='controller:planar-walk-1.25']", state="attached"
    )
    wait_for(lambda: page.input_value("#f-preset") == "planar-walk-1.25", 10, what="the preset")
    assert page.is_checked("#f-planar-true")
    page.goto("/new?controller=walk-9.9")
    page.wait_for_selector("#f-warm_start option[value='controller:walk-9.9']", state="attached")
    assert page.input_value("#f-warm_start") == "controller:walk-9.9"
    page.get_by_role("button", name="Start run").click()
    page.wait_for_selector("#f-warm_start-error:not(:empty)")
    assert "walk-9.9" in page.locator("#f-warm_start-error").inner_text()
    assert page.get_attribute("#f-warm_start", "aria-invalid") == "true"
    assert page.evaluate("() => document.activeElement.id") == "f-warm_start"
    assert page.url.endswith("/new?controller=walk-9.9")


def test_the_gait_plots_show_the_best_against_the_human_bands(
    admin_page, finished_run: dict
) -> None:  # type: ignore[no-untyped-def]
    page = admin_page
    page.goto(f"/runs/{finished_run['id']}")
    page.wait_for_selector("#gait-plots [data-signal='knee_flexion_deg'] .main-svg")
    for signal in (
        "hip_flexion_deg",
        "knee_flexion_deg",
        "ankle_dorsiflexion_deg",
        "pelvis_tilt_deg",
        "grf_vertical_bw",
    ):
        traces = page.evaluate(
            "s => document.querySelector(`[data-signal='${s}']`).data.map(t => ({name: t.name, fill: t.fill || null, n: (t.y || []).length}))",
            signal,
        )
        band = [t for t in traces if t["fill"] == "tonexty"]
        assert band and band[0]["n"] == 101, (signal, traces)
        assert "Bovi et al. 2011" in band[0]["name"]
    # The legend cites the source, and the axes carry units.
    assert (
        page.locator(
            "[data-signal='hip_flexion_deg'] .legendtext", has_text="Bovi et al. 2011"
        ).count()
        == 1
    )
    assert "deg" in page.locator("[data-signal='knee_flexion_deg'] .ytitle").text_content()
    assert "body weights" in page.locator("[data-signal='grf_vertical_bw'] .ytitle").text_content()
    assert (
        page.locator("[data-signal='knee_flexion_deg'] .xtitle").text_content() == "gait cycle (%)"
    )
    # A planar run has no pelvis list or rotation.
    assert page.locator("[data-signal='pelvis_list_deg']").count() == 0


def test_the_best_gait_is_summarised_and_replayed(
    admin_page, stack: LiveApp, finished_run: dict
) -> None:  # type: ignore[no-untyped-def]
    page = admin_page
    with stack.client() as c:
        recording = c.get(f"/api/runs/{finished_run['id']}/recordings/latest")
    assert recording.status_code == 200, recording.text
    rec = recording.json()
    page.goto(f"/runs/{finished_run['id']}")
    page.wait_for_selector("#gait-plots [data-signal='hip_flexion_deg'] .main-svg")
    page.wait_for_selector("#summary tr[data-quantity='Speed'] .value")
    speed = page.locator("#summary tr[data-quantity='Speed'] .value").inner_text()
    assert speed == f"{rec['metrics']['mean_speed']:.2f} m/s"
    assert "Kowalsky" in page.locator("#summary").inner_text()
    # Simulation traces on the gait plots when the recording has complete strides.
    cycle = rec.get("gait_cycle") or {}
    strides = max((cycle.get(side) or {}).get("strides", 0) for side in ("left", "right"))
    names = page.evaluate(
        "() => document.querySelector(\"[data-signal='hip_flexion_deg']\").data.map(t => t.name)"
    )
    assert any((n or "").startswith("simulation") for n in names) == (strides > 0)
    if strides > 0:
        # the hip and pelvis are drawn in the lab's pelvis frame, as the bands were measured
        for key, lab in (
            ("hip_flexion_deg", "hip_flexion_lab_deg"),
            ("pelvis_tilt_deg", "pelvis_tilt_lab_deg"),
        ):
            drawn = page.evaluate(
                "k => document.querySelector(`[data-signal='${k}']`).data"
                ".find(t => t.name === 'simulation, right').y",
                key,
            )
            assert drawn == cycle["right"][lab]["mean"]
            assert drawn != cycle["right"][key]["mean"]
    # Each muscle's activation (both legs), over the gait cycle or, without a stride, over time;
    # and each muscle's metabolic power.
    act = page.evaluate(
        "() => { const d = document.querySelector('#activation-plot');"
        " return {n: d.data.length, x: d.layout.xaxis5 ? d.layout.xaxis5.title.text : d.layout.xaxis.title.text}; }"
    )
    assert act["n"] == 16, act
    assert act["x"] == ("gait cycle (%)" if strides > 0 else "time (s)")
    bars = page.evaluate(
        "() => document.querySelector('#metabolic-plot').data.map(t => t.x.length)"
    )
    assert bars == [8, 8]
    assert "metabolic power (W)" in page.locator("#metabolic-plot .ytitle").text_content()
    # The replay draws the body and plays, pauses and scrubs.
    n_poses = len(rec["trajectories"]["bodies"]["pos"])
    assert page.get_attribute("#replay-scrub", "max") == str(n_poses - 1)
    colours = page.evaluate(
        "() => { const c = document.querySelector('.replay-canvas'); const d = c.getContext('2d')"
        ".getImageData(0, 0, c.width, c.height).data; const s = new Set();"
        " for (let i = 0; i < d.length; i += 16) s.add(d[i] * 65536 + d[i+1] * 256 + d[i+2]); return s.size; }"
    )
    assert colours > 5  # more than background and ground
    play = page.locator(".replay-controls button")
    play.click()
    assert play.get_attribute("aria-pressed") == "true"
    wait_for(
        lambda: page.locator(".replay-time").inner_text() != "0.00 s",
        10,
        what="the replay to advance",
    )
    play.click()
    assert play.get_attribute("aria-pressed") == "false"
    page.locator("#replay-scrub").focus()
    page.keyboard.press("End")
    last = rec["trajectories"]["time"][-1] - rec["trajectories"]["time"][0]
    assert page.locator(".replay-time").inner_text() == f"{last:.2f} s"


QUIET = 8.0  # s without a new generation that counts as none in flight [the test's]


def test_pause_and_resume(admin_page, stack: LiveApp) -> None:  # type: ignore[no-untyped-def]
    page = admin_page
    run = live_run(stack, seed=5)
    page.goto(f"/runs/{run['id']}")
    wait_for_points(page, stack, run["id"], 0)
    page.locator("[data-action='pause']").click()
    page.wait_for_selector("#run-state .badge:text('paused')")
    assert run_state(stack, run["id"]) == "PAUSED"
    assert page.locator("[data-action='pause']").is_disabled()
    # Paused: the generation in flight may still land, then nothing more.
    with stack.client() as c:

        def stored() -> int:
            return c.get(f"/api/runs/{run['id']}/generations").json()["total"]

        at_pause = stored()
        seen = {"total": at_pause, "since": time.monotonic()}

        def settled_and_shown() -> tuple[int] | None:
            # the total has not moved for QUIET s (the generation in flight, if any, has
            # landed: on a loaded machine that can take a while) and the page shows all of it
            total = stored()
            if total != seen["total"]:
                seen.update(total=total, since=time.monotonic())
            quiet = time.monotonic() - seen["since"] >= QUIET
            return (total,) if quiet and len(cost_x(page)) == total else None

        (settled,) = wait_for(settled_and_shown, SLOW, what="the page to show every generation")
        assert settled - at_pause <= 1  # at most the one in flight
    page.locator("[data-action='resume']").click()
    page.wait_for_selector("#run-state .badge:text('running')")
    wait_for_points(page, stack, run["id"], settled)
    page.once("dialog", lambda d: d.accept())
    page.locator("[data-action='cancel']").click()
    page.wait_for_selector("#run-state .badge:text('cancelled')")
    assert run_state(stack, run["id"]) == "CANCELLED"
    assert page.locator("[data-action='resume']").is_disabled()
    # the final best was recorded before the terminal event: the page shows it, unasked
    with stack.client() as c:
        best = c.get(f"/api/runs/{run['id']}").json()["best_generation"]
        latest = c.get(f"/api/runs/{run['id']}/recordings/latest").json()["generation"]
    assert latest == best
    wait_for(
        lambda: (
            page.locator("#recording-note")
            .inner_text()
            .startswith(f"Best of generation {best}, cost ")
        ),
        20,
        what="the final best's recording on the page",
    )


def test_a_share_link_shows_the_run_read_only_until_revoked(
    admin_page, browser, stack: LiveApp, finished_run: dict
) -> None:  # type: ignore[no-untyped-def]
    page = admin_page
    page.goto(f"/runs/{finished_run['id']}")
    page.fill("#share-label", "for a colleague")
    page.click("#create-share")
    url = page.locator("#share-url").input_value()
    assert re.search(r"/share/gls_", url)
    guest_ctx, guest = new_page(browser, stack, None)
    try:
        guest.goto(url)
        guest.wait_for_selector(f"h1:text('Run #{finished_run['id']}')")
        wait_for(lambda: len(cost_x(guest)) == 3, 30, what="the shared cost curve")
        guest.wait_for_selector("#gait-plots [data-signal='hip_flexion_deg'] .main-svg")
        assert guest.locator("[data-action]").count() == 0
        assert guest.locator("#run-actions, #share-panel").count() == 0
        assert guest.locator("nav.mainnav").is_hidden()
        assert guest.evaluate("() => localStorage.getItem('gaitlab.token')") is None
        assert not guest.problems.errors, guest.problems.errors  # type: ignore[attr-defined]
        # Revoking asks first (as cancelling a run does): dismissed, nothing is revoked
        asked: list[str] = []
        page.once("dialog", lambda d: (asked.append(d.message), d.dismiss()))
        page.locator("#share-list [data-action='revoke']").first.click()
        wait_for(lambda: asked, 10, what="the confirmation")
        assert "Revoke the share link" in asked[0] and "cannot be undone" in asked[0]
        assert page.locator("#share-list li[data-revoked='true']").count() == 0
        guest.reload()
        guest.wait_for_selector(f"h1:text('Run #{finished_run['id']}')")
        # Revoked: the same link is refused at once.
        page.once("dialog", lambda d: d.accept())
        page.locator("#share-list [data-action='revoke']").first.click()
        page.wait_for_selector("#share-list li[data-revoked='true']")
        guest.reload()
        guest.wait_for_selector(".error-panel")
        assert guest.locator("[data-action]").count() == 0
    finally:
        guest_ctx.close()


def test_another_user_sees_no_owner_actions(browser, stack: LiveApp, finished_run: dict) -> None:  # type: ignore[no-untyped-def]
    context, page = new_page(browser, stack, stack.other_token)
    try:
        page.goto(f"/runs/{finished_run['id']}")
        page.wait_for_selector("#run-actions [data-action='clone']")
        for action in ("pause", "resume", "cancel"):
            assert page.locator(f"[data-action='{action}']").count() == 0
        assert page.locator("#share-panel").count() == 0
        assert page.locator("[data-action='download-csv']").is_enabled()
    finally:
        context.close()


def test_the_runs_list_filters_and_sorts(admin_page, stack: LiveApp, finished_run: dict) -> None:  # type: ignore[no-untyped-def]
    page = admin_page
    page.goto("/")
    page.wait_for_selector(f"#runs-table tr[data-run-id='{finished_run['id']}']")
    row = page.locator(f"#runs-table tr[data-run-id='{finished_run['id']}']")
    assert row.locator("[data-col='state']").inner_text() == "completed"
    assert row.locator("[data-col='generation']").inner_text() == "3 / 3"
    with stack.client() as c:
        run = c.get(f"/api/runs/{finished_run['id']}").json()
        gens = c.get(f"/api/runs/{finished_run['id']}/generations").json()["items"]
    best = next(g for g in gens if g["index"] == run["best_generation"])
    speed = f"{best['best_metrics']['mean_speed']:.2f} m/s"
    wait_for(
        lambda: row.locator("[data-col='speed']").inner_text() == speed, 20, what="the best's speed"
    )
    assert row.locator("[data-col='best']").inner_text() == page.evaluate(
        "async (v) => (await import('/static/js/format.js')).cost(v)", run["best_cost"]
    )
    page.select_option("#filter-state", "completed")
    wait_for(
        lambda: (
            page.locator("#runs-table tbody tr").count() > 0
            and all(
                s == "completed"
                for s in page.locator("#runs-table tbody [data-col='state']").all_inner_texts()
            )
        ),
        20,
        what="only completed runs",
    )
    assert "state=completed" in page.url
    page.select_option("#filter-sort", "best_cost")
    page.wait_for_url(re.compile("sort=best_cost"))
    with stack.client() as c:
        expected = [
            r["id"]
            for r in c.get("/api/runs", params={"state": "COMPLETED", "sort": "best_cost"}).json()[
                "items"
            ]
        ]
    wait_for(
        lambda: (
            [
                int(x)
                for x in page.locator("#runs-table tbody tr").evaluate_all(
                    "rs => rs.map(r => r.dataset.runId)"
                )
            ]
            == expected
        ),
        20,
        what="the list in the API's order",
    )


def test_the_run_page_fits_a_phone(browser, stack: LiveApp, finished_run: dict) -> None:  # type: ignore[no-untyped-def]
    context, page = new_page(browser, stack, stack.admin_token, width=390, height=844)
    try:
        page.goto(f"/runs/{finished_run['id']}")
        page.wait_for_selector("#gait-plots [data-signal='hip_flexion_deg'] .main-svg")
        overflow = page.evaluate("() => document.documentElement.scrollWidth - window.innerWidth")
        assert overflow <= 1, overflow
        # Keyboard: the first action is reachable with Tab and has a visible name.
        page.keyboard.press("Tab")
        assert page.evaluate("() => document.activeElement.textContent") == "Skip to content"
    finally:
        context.close()


def _generation_event_ids(stack: LiveApp, run_id: int) -> dict[int, int]:
    """{generation index: SSE id} read from the run's (finished) event stream."""
    ids: dict[int, int] = {}
    with stack.client() as c, c.stream("GET", f"/api/runs/{run_id}/events") as res:
        event_id, name = None, None
        for line in res.iter_lines():
            if line.startswith("id:"):
                event_id = int(line[3:].strip())
            elif line.startswith("event:"):
                name = line[6:].strip()
            elif line.startswith("data:") and name == "generation":
                import json

                ids[json.loads(line[5:])["generation"]["index"]] = event_id  # type: ignore[assignment]
            elif line.startswith("data:") and name == "state" and '"COMPLETED"' in line:
                break
    return ids


STREAM_JS = """async ({runId, lastIndex, lastEventId}) => {
  const { RunStream } = await import('/static/js/stream.js');
  const got = [];
  await new Promise((resolve) => {
    const s = new RunStream(runId, {
      onGenerations: (batch) => got.push(...batch.map((g) => g.index)),
      onStatus: (st) => { if (st === 'closed') resolve(); },
    }, { lastIndex, lastEventId });
    s.start();
  });
  return got;
}"""


def test_the_event_stream_drops_duplicates_and_fills_gaps(
    admin_page, stack: LiveApp, finished_run: dict
) -> None:  # type: ignore[no-untyped-def]
    page = admin_page
    run_id = finished_run["id"]
    ids = _generation_event_ids(stack, run_id)
    assert sorted(ids) == [0, 1, 2]
    page.goto(f"/runs/{run_id}")
    page.wait_for_selector("#cost-plot .main-svg")
    # Everything replayed while the page already has generations 0 and 1: only 2 is new.
    assert page.evaluate(STREAM_JS, {"runId": run_id, "lastIndex": 1, "lastEventId": 0}) == [2]
    # Reconnecting after generation 1's event while the page has nothing: 0 and 1 come from the
    # history, 2 from the stream, each once and in order.
    assert page.evaluate(STREAM_JS, {"runId": run_id, "lastIndex": -1, "lastEventId": ids[1]}) == [
        0,
        1,
        2,
    ]


def test_a_what_if_run_shows_its_body_model_and_robust_objective(
    admin_page, stack: LiveApp
) -> None:  # type: ignore[no-untyped-def]
    run = create_run(
        stack,
        model=2,
        body={"strength": {"plantarflexors": 0.6}, "extra_mass_torso": 5},
        robust={"k": 2, "mix": {"push_force_n": [50, 100], "slope_deg": 5}},
        generations=1,
        duration=0.3,
    )
    page = admin_page
    page.goto(f"/runs/{run['id']}")
    page.wait_for_selector("dl.meta dt:text('Body')")
    meta = run_meta(page)
    assert meta["Model revision"] == "2"
    assert meta["Body"] == "changed: plantarflexors at 60 %, +5 kg on the torso"
    assert meta["Robust objective"] == (
        "2 rollouts a candidate (mean, one unperturbed): pushes 50–100 N, slopes ±5°"
    )
    plain = create_run(stack, generations=1, duration=0.3)
    page.goto(f"/runs/{plain['id']}")
    page.wait_for_selector("dl.meta dt:text('Body')")
    meta = run_meta(page)
    assert meta["Body"] == "the preset’s" and "Robust objective" not in meta
