"""The new-run form's what-if body and robust objective: built from the catalogue's ranges,
submitted as the run's `body` and `robust`, the API's 422s shown beside the field they name,
and a clone's form filled from its source."""

from __future__ import annotations

import re

import pytest

from tests.browser.live import LiveApp
from tests.browser.test_dashboard import run_meta

pytestmark = pytest.mark.browser


def error_of(page, field_id: str) -> str:  # type: ignore[no-untyped-def]
    return page.locator(f"#{field_id}-error").inner_text()


def test_a_what_if_run_with_a_weaker_soleus_and_a_robust_objective(
    admin_page, stack: LiveApp
) -> None:  # type: ignore[no-untyped-def]
    page = admin_page
    with stack.client() as c:
        served = c.get("/api/catalogue").json()
        before = c.get("/api/runs").json()["total"]
    page.goto("/new")
    page.wait_for_selector("#f-body-stature")
    # the limits are the catalogue's
    for f in served["body"]["fields"]:
        el = page.locator(f"#f-body-{f['name']}")
        assert (float(el.get_attribute("min")), float(el.get_attribute("max"))) == (
            f["minimum"],
            f["maximum"],
        ), f["name"]
    assert page.is_hidden("#f-robust-k")  # until the robust objective is chosen
    page.select_option("#f-preset", "planar-walk-1.25")
    page.fill("#f-duration", "0.3")
    page.fill("#f-popsize", "4")
    page.fill("#f-generations", "1")
    page.fill("#f-seed", "5")
    page.click("#add-strength")
    assert page.evaluate("() => document.activeElement.id") == "f-strength-1-name"
    strength = served["body"]["strength"]
    factor = page.locator("#f-strength-1-factor")
    assert (float(factor.get_attribute("min")), float(factor.get_attribute("max"))) == (
        strength["minimum"],
        strength["maximum"],
    )
    page.select_option("#f-strength-1-name", "SOL")
    page.fill("#f-body-extra_mass_torso", "5")
    page.check("#f-robust")
    page.fill("#f-robust-k", "2")
    page.fill("#f-robust-mix-push_force_n-0", "50")
    page.fill("#f-robust-mix-push_force_n-1", "100")
    page.fill("#f-robust-mix-slope_deg", "5")
    page.check("#f-robust-stratified")

    # In the browser: a factor is required, a stature past the catalogue's range is refused.
    page.fill("#f-body-stature", "3")
    page.get_by_role("button", name="Start run").click()
    assert error_of(page, "f-body-stature")
    assert page.get_attribute("#f-body-stature", "aria-invalid") == "true"
    assert page.evaluate("() => document.activeElement.id") == "f-body-stature"
    assert error_of(page, "f-strength-1")
    page.fill("#f-body-stature", "")

    # By the server: with the browser's limits lifted, each 422 stands beside its field.
    page.evaluate(
        """() => { document.querySelector('#f-strength-1-factor').removeAttribute('min');
                   document.querySelector('#f-robust-mix-slope_deg').removeAttribute('max'); }"""
    )
    page.fill("#f-strength-1-factor", "0")
    page.fill("#f-robust-mix-slope_deg", "40")
    page.get_by_role("button", name="Start run").click()
    page.wait_for_selector("#f-robust-mix-slope_deg-error:not(:empty)")
    assert error_of(page, "f-robust-mix-slope_deg") == "40 is outside [0.0, 20.0]"
    assert error_of(page, "f-strength-1") == "0.0 is outside [0.01, 5.0]"
    assert page.locator("#form-error").inner_text() == ""  # nothing left unplaced
    assert page.url.endswith("/new")
    with stack.client() as c:
        assert c.get("/api/runs").json()["total"] == before

    page.fill("#f-strength-1-factor", "0.8")
    page.fill("#f-robust-mix-slope_deg", "5")
    page.get_by_role("button", name="Start run").click()
    page.wait_for_url(re.compile(r"/runs/\d+$"))
    run_id = int(page.url.rsplit("/", 1)[1])
    with stack.client() as c:
        config = c.get(f"/api/runs/{run_id}").json()["config"]
    assert config["body"] == {"strength": {"SOL": 0.8}, "extra_mass_torso": 5.0}
    assert config["robust"]["k"] == 2 and config["robust"]["mix"] == {
        "push_force_n": [50.0, 100.0],
        "slope_deg": 5.0,
    }
    assert config["robust"]["stratified"] is True
    page.wait_for_selector("dl.meta dt:text('Robust objective')")
    meta = run_meta(page)
    assert meta["Body"] == "changed: SOL at 80 %, +5 kg on the torso"
    assert meta["Robust objective"] == (
        "2 rollouts a candidate (mean, one unperturbed, stratified): pushes 50–100 N, slopes ±5°"
    )

    # A clone's form starts from its source's body and robust objective.
    page.goto(f"/new?clone={run_id}")
    page.wait_for_selector("#f-strength-1-factor")
    assert page.input_value("#f-strength-1-name") == "SOL"
    assert page.input_value("#f-strength-1-side") == ""
    assert page.input_value("#f-strength-1-factor") == "0.8"
    assert page.input_value("#f-body-extra_mass_torso") == "5"
    assert page.is_checked("#f-robust") and page.input_value("#f-robust-k") == "2"
    assert page.input_value("#f-robust-mix-slope_deg") == "5"
    assert page.is_checked("#f-robust-stratified")
    # removing the factor and the robust objective: the clone has neither
    page.get_by_role("button", name="Remove strength factor 1").click()
    page.fill("#f-body-extra_mass_torso", "")
    page.uncheck("#f-robust")
    page.get_by_role("button", name=re.compile("Start clone")).click()
    page.wait_for_url(re.compile(r"/runs/\d+$"))
    clone_id = int(page.url.rsplit("/", 1)[1])
    assert clone_id != run_id
    with stack.client() as c:
        clone = c.get(f"/api/runs/{clone_id}").json()["config"]
    assert clone["body"] is None and clone["robust"] is None


def test_the_model_revision_is_chosen_in_the_form(admin_page, stack: LiveApp) -> None:  # type: ignore[no-untyped-def]
    """The form offers the catalogue's model revisions; the chosen one is the run's, shown on its
    page, and a clone's form starts from it."""
    page = admin_page
    with stack.client() as c:
        served = c.get("/api/catalogue").json()
    page.goto("/new")
    page.wait_for_selector("#f-model")
    offered = page.eval_on_selector_all("#f-model option", "els => els.map(e => e.value)")
    assert offered == [""] + [str(m["revision"]) for m in served["models"]]
    newest = str(served["models"][-1]["revision"])
    page.select_option("#f-preset", "planar-walk-1.25")
    page.fill("#f-duration", "0.3")
    page.fill("#f-popsize", "4")
    page.fill("#f-generations", "1")
    page.select_option("#f-model", newest)
    page.get_by_role("button", name="Start run").click()
    page.wait_for_url(re.compile(r"/runs/\d+$"))
    run_id = int(page.url.rsplit("/", 1)[1])
    with stack.client() as c:
        assert str(c.get(f"/api/runs/{run_id}").json()["config"]["model"]) == newest
    page.wait_for_selector("dl.meta dt:text('Model revision')")
    assert run_meta(page)["Model revision"] == newest
    page.goto(f"/new?clone={run_id}")
    page.wait_for_selector("#f-model")
    assert page.input_value("#f-model") == newest
