"""Staged runs in the dashboard: a template chosen in the new-run form submits a staged run
(its stages set the per-stage fields, the target speed applies to every stage), and the run
page marks each stage's beginning on the cost curve with the stage's name."""

from __future__ import annotations

import re

from tests.browser.conftest import SLOW, create_run, run_state, wait_for
from tests.browser.live import LiveApp


def test_a_template_chosen_in_the_form_submits_a_staged_run(admin_page, stack: LiveApp) -> None:  # type: ignore[no-untyped-def]
    page = admin_page
    page.goto("/new")
    page.wait_for_selector("#f-template option[value='re-tune']", state="attached")
    assert not page.is_disabled("#f-popsize")
    page.select_option("#f-template", "re-tune")
    # the template's stages set these; its preset fills the form
    for field in ("objective", "duration", "popsize", "generations", "sigma0"):
        assert page.is_disabled(f"#f-{field}"), field
    # and the body: a template's planar stages stay planar, its others take the preset's
    assert page.is_disabled("#f-planar-true") and page.is_disabled("#f-planar-false")
    assert page.input_value("#f-preset") == "walk-1.25"
    assert "paced 10 s" in page.inner_text("#f-template-hint")
    # discover-walk: planar stages first, on the template's model revision
    page.select_option("#f-template", "discover-walk")
    hint = page.inner_text("#f-template-hint")
    assert "planar bootstrap 3 s" in hint and "planar stages stay planar" in hint
    # its discovery stages have their own effort model, which the form's does not replace
    assert "planar bootstrap 3 s, min. activation" in hint
    assert "the effort to the stages without one of their own" in hint
    assert page.inner_text("#f-model option[value='']") == "As the template: revision 3"
    page.select_option("#f-template", "re-tune")
    assert page.inner_text("#f-model option[value='']").startswith("As the start")
    page.fill("#f-target_speed", "1.4")
    page.fill("#f-seed", "8")
    page.get_by_role("button", name="Start run").click()
    page.wait_for_url(re.compile(r"/runs/\d+$"))
    run_id = int(page.url.rsplit("/", 1)[1])
    with stack.client() as c:
        run = c.get(f"/api/runs/{run_id}").json()
        c.post(f"/api/runs/{run_id}/cancel")  # 20 s rollouts: not for a test to wait for
    assert run["config"]["template"] == "re-tune" and run["config"]["seed"] == 8
    assert [(s["name"], s["target_speed"], s["popsize"]) for s in run["stages"]] == [
        ("paced 10 s", 1.4, 16),
        ("paced 20 s", 1.4, 16),
    ]
    assert run["config"]["warm_start"] == {"controller": "walk-1.25"}  # the template's start
    # back to one stage: the fields are the form's again
    page.goto("/new")
    page.wait_for_selector("#f-template option[value='re-tune']", state="attached")
    page.select_option("#f-template", "re-tune")
    page.select_option("#f-template", "")
    assert not page.is_disabled("#f-popsize") and not page.is_disabled("#f-duration")
    assert not page.is_disabled("#f-planar-true")


def test_the_cost_curve_marks_the_stages(admin_page, stack: LiveApp) -> None:  # type: ignore[no-untyped-def]
    # two planar stages, then the 3D walker (the preset's body): a planar stage's default name
    # says so on the curve
    run = create_run(
        stack,
        preset="walk-1.25",
        stages=[
            {"name": "first", "planar": True, "duration": 0.3, "generations": 2},
            {
                "planar": True,
                "objective": "paced",
                "duration": 0.5,
                "generations": 2,
                "sigma0": 0.1,
            },
            {"duration": 0.3, "generations": 1, "sigma0": 0.1},
        ],
    )
    page = admin_page
    page.goto(f"/runs/{run['id']}")
    wait_for(
        lambda: run_state(stack, run["id"]) == "COMPLETED", SLOW, 0.5, f"run {run['id']} to end"
    )
    page.wait_for_selector("#run-state .badge:text('completed')", timeout=SLOW * 1000)
    page.wait_for_function(
        "() => (document.querySelector('#cost-plot').layout.shapes || []).length === 2",
        timeout=30_000,
    )
    shapes = page.evaluate("() => document.querySelector('#cost-plot').layout.shapes")
    notes = page.evaluate("() => document.querySelector('#cost-plot').layout.annotations")
    assert [(s["x0"], s["x1"]) for s in shapes] == [(1.5, 1.5), (3.5, 3.5)]
    assert [n["text"] for n in notes] == ["planar paced 0.5 s", "paper 0.3 s"]
    meta = page.evaluate(
        "() => Object.fromEntries([...document.querySelectorAll('dl.meta > div')]"
        ".map(d => [d.querySelector('dt').textContent, d.querySelector('dd').textContent]))"
    )
    assert meta["Stage"] == "3 of 3: paper 0.3 s"
    # a fresh page on the finished run draws them from the run's stages
    page.reload()
    page.wait_for_function(
        "() => (document.querySelector('#cost-plot')?.layout?.shapes || []).length === 2",
        timeout=30_000,
    )
