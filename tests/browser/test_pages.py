"""Every page of the dashboard, at desktop and at phone size: no console error and no failed
request, no serious or critical axe-core violation, Plotly only where there are charts; and
what a keyboard, a screen reader or a phone meets on them (focus kept by the live runs list,
each chart's text, contrast, the tab order)."""

from __future__ import annotations

import re
from collections.abc import Iterator
from pathlib import Path

import pytest

from tests.browser.conftest import SLOW, create_run, live_run, run_state, wait_for
from tests.browser.live import LiveApp

pytestmark = pytest.mark.browser

AXE = (Path(__file__).parent / "vendor" / "axe.min.js").read_text()
PHONE = {"width": 390, "height": 844}
DESKTOP = {"width": 1280, "height": 900}


class Watched:
    """A page with everything that went wrong on it: console errors (a failed resource load
    included), page errors, and answers with an error status."""

    def __init__(self, page) -> None:  # type: ignore[no-untyped-def]
        self.page = page
        self.errors: list[str] = []
        page.on("pageerror", lambda exc: self.errors.append(f"page error: {exc}"))
        page.on(
            "console",
            lambda msg: (
                self.errors.append(f"console {msg.type}: {msg.text}")
                if msg.type == "error"
                else None
            ),
        )
        page.on(
            "response",
            lambda res: (
                self.errors.append(f"HTTP {res.status}: {res.url}") if res.status >= 400 else None
            ),
        )
        page.on(
            "requestfailed",
            lambda req: (
                # a page left (or closed) aborts its event stream and what it was still reading
                None
                if "ERR_ABORTED" in (req.failure or "")
                else self.errors.append(f"request failed: {req.url} {req.failure}")
            ),
        )


@pytest.fixture
def open_page(browser, stack: LiveApp) -> Iterator[object]:  # type: ignore[no-untyped-def]
    contexts = []

    def make(token: str | None, viewport: dict[str, int] = DESKTOP) -> Watched:
        # axe-core is injected as an inline script, which the pages' CSP refuses: these contexts
        # bypass it (the other browser tests keep it and report its violations)
        context = browser.new_context(viewport=viewport, base_url=stack.url, bypass_csp=True)
        contexts.append(context)
        if token:
            context.add_init_script(f"localStorage.setItem('gaitlab.token', {token!r});")
        page = context.new_page()
        page.set_default_timeout(30_000)
        return Watched(page)

    yield make
    for context in contexts:
        context.close()


def axe_violations(page) -> list[str]:  # type: ignore[no-untyped-def]
    """The serious and critical violations axe-core finds on the page as it is now."""
    if not page.evaluate("() => Boolean(window.axe)"):
        page.add_script_tag(content=AXE)
    found = page.evaluate(
        """async () => {
          const r = await window.axe.run(document, { resultTypes: ['violations'] });
          return r.violations.filter((v) => v.impact === 'serious' || v.impact === 'critical')
            .map((v) => `${v.id} (${v.impact}): ${v.help}; ` + v.nodes.slice(0, 3).map((n) => n.target.join(' ')).join(' | '));
        }"""
    )
    return list(found)


def plotly_loaded(page) -> bool:  # type: ignore[no-untyped-def]
    return bool(
        page.evaluate(
            "() => Boolean(window.Plotly) || performance.getEntriesByType('resource')"
            ".some((e) => e.name.includes('plotly'))"
        )
    )


@pytest.fixture(scope="module")
def fresh_run(stack: LiveApp) -> dict:
    """A run with no generation and no recording: cancelled before a worker started it (a run
    the worker started first is cancelled too, and another one tried)."""
    for seed in range(21, 26):
        run = live_run(stack, seed=seed, name="fresh")
        with stack.client() as c:
            c.post(f"/api/runs/{run['id']}/cancel")
            if not c.get(f"/api/runs/{run['id']}/recordings").json()["items"]:
                return run
    raise AssertionError("every run was started before it could be cancelled")


@pytest.fixture(scope="module")
def share_url(stack: LiveApp, finished_run: dict) -> str:
    with stack.client() as c:
        res = c.post(f"/api/runs/{finished_run['id']}/shares", json={"label": "pages"})
        assert res.status_code == 201, res.text
        body = res.json()
    return body.get("url") or f"/share/{body['token']}"


def pages(stack: LiveApp, finished: dict, fresh: dict, share: str) -> list[tuple[str, str, bool]]:
    """(name, path, has charts) of every page."""
    return [
        ("runs list", "/", False),
        ("new run", "/new", False),
        ("finished run", f"/runs/{finished['id']}", True),
        ("new run page", f"/runs/{fresh['id']}", True),
        ("share page", share.replace(stack.url, ""), True),
        ("compare", f"/compare?runs={finished['id']},{fresh['id']}", True),
        ("library", f"/library?runs={finished['id']}", True),
        ("account", "/account", False),
    ]


READY = {
    "runs list": "#runs-table tbody tr",
    "new run": "#f-target_speed",
    "finished run": "#gait-plots [data-signal='hip_flexion_deg'] .main-svg",
    "new run page": "#cost-plot .main-svg",
    "share page": "#gait-plots [data-signal='hip_flexion_deg'] .main-svg",
    "compare": "#compare-cycles [data-signal='hip_flexion_deg'] .main-svg",
    "library": "#speed-frequency .main-svg",
    "account": "#webhook-form",
}


@pytest.mark.parametrize("viewport", [DESKTOP, PHONE], ids=["desktop", "phone"])
def test_every_page_has_no_error_and_no_serious_axe_violation(
    open_page, stack: LiveApp, finished_run: dict, fresh_run: dict, share_url: str, viewport
) -> None:  # type: ignore[no-untyped-def]
    problems: dict[str, list[str]] = {}
    # the sign-in page
    signin = open_page(None, viewport)
    signin.page.goto("/")
    signin.page.wait_for_selector("#login-token")
    assert signin.page.title() == "Sign in · gaitlab"
    assert not plotly_loaded(signin.page)
    problems["sign-in"] = signin.errors + axe_violations(signin.page)
    for name, path, charts in pages(stack, finished_run, fresh_run, share_url):
        watched = open_page(None if name == "share page" else stack.admin_token, viewport)
        watched.page.goto(path)
        watched.page.wait_for_selector(READY[name])
        watched.page.wait_for_timeout(1000)  # what the page asks for next (its stream, its charts)
        assert plotly_loaded(watched.page) == charts, name
        problems[name] = watched.errors + axe_violations(watched.page)
        if charts:  # no mode bar, no "share chart"; one image download for the page
            assert watched.page.locator(".modebar-btn").count() == 0
            assert watched.page.get_by_text(re.compile("share chart", re.I)).count() == 0
            assert watched.page.locator("#download-charts").count() == 1
        overflow = watched.page.evaluate(
            "() => document.documentElement.scrollWidth - window.innerWidth"
        )
        assert overflow <= 1, (name, overflow)
    assert all(not v for v in problems.values()), {k: v for k, v in problems.items() if v}


@pytest.mark.parametrize("viewport", [DESKTOP, PHONE], ids=["desktop", "phone"])
def test_the_what_if_fields_open_have_no_serious_axe_violation(
    open_page, stack: LiveApp, viewport
) -> None:  # type: ignore[no-untyped-def]
    watched = open_page(stack.admin_token, viewport)
    page = watched.page
    page.goto("/new")
    page.wait_for_selector("#add-strength")
    page.click("#add-strength")
    page.check("#f-robust")
    page.wait_for_selector("#f-robust-k")
    page.click("#add-push")
    # an error shown, as the form shows one
    page.fill("#f-strength-1-factor", "9")
    page.fill("#f-push-1-force-0", "6000")
    page.get_by_role("button", name="Start run").click()
    page.wait_for_selector("#f-strength-1-error:not(:empty)")
    page.wait_for_selector("#f-push-1-force-error:not(:empty)")
    assert watched.errors + axe_violations(page) == []
    overflow = page.evaluate("() => document.documentElement.scrollWidth - window.innerWidth")
    assert overflow <= 1, overflow


def test_the_api_docs_work_offline(open_page, stack: LiveApp) -> None:  # type: ignore[no-untyped-def]
    watched = open_page(None)
    outside: list[str] = []

    def only_local(route) -> None:  # type: ignore[no-untyped-def]
        if route.request.url.startswith(stack.url):
            route.continue_()
        else:
            outside.append(route.request.url)
            route.abort()

    watched.page.route("**/*", only_local)
    watched.page.goto("/docs")
    watched.page.wait_for_selector(".swagger-ui .info .title")
    assert "gaitlab" in watched.page.locator(".swagger-ui .info .title").inner_text()
    watched.page.wait_for_selector(".opblock-summary-path[data-path='/api/runs']")
    assert outside == []
    assert not watched.errors, watched.errors


def test_a_long_label_never_pushes_the_columns_off_screen(open_page, stack: LiveApp) -> None:  # type: ignore[no-untyped-def]
    label = "x" * 200
    run = create_run(stack, generations=1, name=label)
    # finished, it is offered as a warm start on the new-run form too
    wait_for(lambda: run_state(stack, run["id"]) == "COMPLETED", SLOW, what="the labelled run")
    for viewport in (DESKTOP, PHONE):
        watched = open_page(stack.admin_token, viewport)
        page = watched.page
        page.goto("/")
        row = page.locator(f"#runs-table tr[data-run-id='{run['id']}']")
        row.wait_for()
        width = page.evaluate("() => window.innerWidth")
        # every column of the row is on screen, the label is cut with its whole text on hover
        for col in ("id", "state", "owner", "age"):
            box = row.locator(f"[data-col='{col}']").bounding_box()
            assert box is not None and box["x"] + box["width"] <= width + 1, (viewport, col, box)
        assert row.locator(".run-name").get_attribute("title") == label
        for path in (f"/runs/{run['id']}", "/new"):
            page.goto(path)
            page.wait_for_selector("h1")
            if path == "/new":
                page.wait_for_selector(
                    f"#f-warm_start option[value='run:{run['id']}']", state="attached"
                )

            overflow = page.evaluate(
                "() => document.documentElement.scrollWidth - window.innerWidth"
            )
            assert overflow <= 1, (viewport, path, overflow)
        assert not watched.errors, watched.errors


def test_the_runs_list_updates_in_place(open_page, stack: LiveApp, finished_run: dict) -> None:  # type: ignore[no-untyped-def]
    run = live_run(stack, seed=31)
    watched = open_page(stack.admin_token)
    page = watched.page
    page.goto("/")
    link = page.locator(f"#runs-table tr[data-run-id='{finished_run['id']}'] a")
    link.wait_for()
    link.focus()
    page.evaluate(
        """(id) => { window.__row = document.querySelector(`tr[data-run-id='${id}']`);
          window.__said = []; const live = document.getElementById('runs-status');
          new MutationObserver(() => window.__said.push(live.textContent))
            .observe(live, { childList: true, characterData: true, subtree: true }); }""",
        finished_run["id"],
    )
    # two refreshes (every 3 s) in which nothing changed for that row
    page.wait_for_timeout(7000)
    assert page.evaluate(
        "(id) => document.activeElement.closest('tr')?.dataset.runId", finished_run["id"]
    ) == str(finished_run["id"])
    assert page.evaluate(
        "(id) => window.__row === document.querySelector(`tr[data-run-id='${id}']`)",
        finished_run["id"],
    )
    said = page.evaluate("() => window.__said")
    assert all("Updated" not in s for s in said), said
    # a change is announced, once
    with stack.client() as c:
        c.post(f"/api/runs/{run['id']}/cancel")
    wait_for(lambda: run_state(stack, run["id"]) == "CANCELLED", SLOW, what="the cancel")
    wait_for(
        lambda: any(
            f"Run #{run['id']} is cancelled." in s for s in page.evaluate("() => window.__said")
        ),
        SLOW,  # a loaded machine delays the list's 3 s refresh
        what="the announcement",
    )
    assert page.evaluate("() => document.activeElement.tagName") == "A"
    assert not watched.errors, watched.errors


def contrast_js() -> str:
    return """
      const lum = (c) => { const m = c.match(/\\d+(\\.\\d+)?/g).map(Number);
        const [r, g, b] = m.slice(0, 3).map((v) => { v /= 255; return v <= 0.03928 ? v / 12.92 : ((v + 0.055) / 1.055) ** 2.4; });
        return 0.2126 * r + 0.7152 * g + 0.0722 * b; };
      const ratio = (a, b) => { const [x, y] = [lum(a), lum(b)].sort((p, q) => q - p); return (x + 0.05) / (y + 0.05); };
      const hex = (h) => { const n = parseInt(h.slice(1), 16); return `rgb(${n >> 16}, ${(n >> 8) & 255}, ${n & 255})`; };
    """


def test_charts_have_a_summary_a_data_table_and_distinct_legs(
    open_page, stack: LiveApp, finished_run: dict
) -> None:  # type: ignore[no-untyped-def]
    watched = open_page(stack.admin_token)
    page = watched.page
    page.goto(f"/runs/{finished_run['id']}")
    page.wait_for_selector("#gait-plots [data-signal='knee_flexion_deg'] .main-svg")
    page.wait_for_selector("#metabolic-plot .main-svg")
    summary = page.locator("#cost-plot-text .chart-summary").inner_text()
    assert re.match(r"Best cost (fell|stayed) from \S+ to \S+ over 3 generations\.", summary), (
        summary
    )
    assert page.get_attribute("#cost-plot", "aria-describedby") == "cost-plot-text-summary"
    for chart in ("sigma-plot", "gait-knee_flexion_deg", "activation-plot", "metabolic-plot"):
        assert page.locator(f"#{chart}-text .chart-summary").inner_text().strip(), chart
    # (a 1 s rollout has no complete stride: the band alone is drawn and summed up)
    knee = page.locator("#gait-knee_flexion_deg-text .chart-summary").inner_text()
    assert knee.startswith("Knee flexion (+): ") and "human mean from" in knee, knee
    # one image of every chart of the page
    with page.expect_download() as download:
        page.click("#download-charts")
    assert download.value.suggested_filename == f"run-{finished_run['id']}-charts.png"
    png = Path(download.value.path()).read_bytes()
    assert png.startswith(b"\x89PNG") and len(png) > 10_000
    # the data on demand
    page.locator("#cost-plot-text summary").click()
    table = page.locator("#cost-plot-text table")
    table.locator("tbody tr").first.wait_for()  # built when opened
    assert table.locator("tbody tr").count() == 3
    assert table.locator("thead th").all_inner_texts()[:4] == [
        "generation",
        "best",
        "median",
        "worst",
    ]
    # whole-number generation ticks on a short run
    ticks = page.locator("#cost-plot .xtick text").all_text_contents()
    assert ticks and all(re.fullmatch(r"\d+", t) for t in ticks), ticks
    # left and right differ by dash style (bars: by pattern) too, not by colour only
    legs = page.evaluate(
        """() => ({
          lines: [...new Set(document.querySelector('#activation-plot').data
            .filter((t) => t.legendgroup === 'right' || t.legendgroup === 'left')
            .map((t) => `${t.legendgroup}:${t.line.dash}`))].sort(),
          bars: document.querySelector('#metabolic-plot').data.map((t) => `${t.name}:${t.marker.pattern.shape}`),
        })"""
    )
    assert legs["lines"] == ["left:dot", "right:solid"], legs
    assert legs["bars"] == ["right leg:", "left leg:/"], legs
    # every line colour ≥ 3:1 against the white background
    low = page.evaluate(
        """async () => {"""
        + contrast_js()
        + """
          const { COLORS } = await import('/static/js/plots/common.js');
          const all = [...COLORS.terms, COLORS.best, COLORS.median, COLORS.worst, COLORS.sigma, COLORS.left, COLORS.right];
          return all.filter((c) => ratio(hex(c), 'rgb(255, 255, 255)') < 3);
        }"""
    )
    assert low == []
    assert not watched.errors, watched.errors


def test_focus_borders_and_disabled_buttons(open_page, stack: LiveApp, finished_run: dict) -> None:  # type: ignore[no-untyped-def]
    watched = open_page(stack.admin_token)
    page = watched.page
    page.goto(f"/runs/{finished_run['id']}")
    page.wait_for_selector("#run-actions [data-action='resume']")
    styles = page.evaluate(
        """() => {"""
        + contrast_js()
        + """
          const btn = document.querySelector("[data-action='download-csv']");
          btn.focus({ focusVisible: true });
          const ring = getComputedStyle(btn).outlineColor;
          const input = document.getElementById('share-label');
          const disabled = document.querySelector("[data-action='resume']");
          const primary = document.querySelector('.btn.primary:not(:disabled)') || document.querySelector('.page-head .btn.primary');
          return {
            ring: ratio(ring, 'rgb(255, 255, 255)'),
            input: ratio(getComputedStyle(input).borderTopColor, 'rgb(255, 255, 255)'),
            button: ratio(getComputedStyle(btn).borderTopColor, 'rgb(255, 255, 255)'),
            disabledBg: getComputedStyle(disabled).backgroundColor,
            disabled: disabled.disabled,
          };
        }"""
    )
    assert styles["ring"] >= 3 and styles["input"] >= 3 and styles["button"] >= 3, styles
    # resume is a primary action; disabled, it has no primary fill
    assert styles["disabled"] and styles["disabledBg"] != "rgb(29, 78, 137)", styles
    assert not watched.errors, watched.errors


def test_at_phone_width_the_hidden_sort_buttons_are_out_of_the_tab_order(
    open_page, stack: LiveApp
) -> None:  # type: ignore[no-untyped-def]
    watched = open_page(stack.admin_token, PHONE)
    page = watched.page
    page.goto("/")
    page.wait_for_selector("#runs-table tbody tr")
    reached = []
    for _ in range(40):
        page.keyboard.press("Tab")
        reached.append(page.evaluate("() => document.activeElement.className"))
    assert "sort-btn" not in reached, reached
    assert not watched.errors, watched.errors


@pytest.mark.parametrize("viewport", [DESKTOP, PHONE], ids=["desktop", "phone"])
def test_legends_and_axis_titles_leave_the_titles_clear(
    open_page, stack: LiveApp, finished_run: dict, viewport
) -> None:  # type: ignore[no-untyped-def]
    watched = open_page(stack.admin_token, viewport)
    page = watched.page
    page.goto(f"/runs/{finished_run['id']}")
    page.wait_for_selector("#gait-plots [data-signal='hip_flexion_deg'] .main-svg")
    page.wait_for_selector("#metabolic-plot .main-svg")
    overlaps = page.evaluate(
        """() => {
          const hit = (a, b) => a.left < b.right && b.left < a.right && a.top < b.bottom && b.top < a.bottom;
          const box = (el) => el.getBoundingClientRect();
          const out = [];
          for (const div of document.querySelectorAll('.js-plotly-plot')) {
            const title = div.querySelector('.gtitle');
            for (const y of div.querySelectorAll('.ytitle')) {
              if (title && hit(box(y), box(title))) out.push(`${div.id}: y title over the title`);
            }
            const legend = div.querySelector('.legend');
            if (!legend) continue;
            for (const sel of ['.xtitle', '.gtitle', '.xtick text']) {
              for (const el of div.querySelectorAll(sel)) {
                if (hit(box(legend), box(el))) out.push(`${div.id}: legend over ${sel}`);
              }
            }
          }
          return out;
        }"""
    )
    assert overlaps == [], overlaps
    assert not watched.errors, watched.errors
