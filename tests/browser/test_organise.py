"""Organising runs in the dashboard: tags and notes on the run page (a note's raw HTML and its
javascript: links neither run nor render as markup or links), rename, archive and delete, and
the runs list filtered by tag and searched; the panel has no serious axe violation."""

from __future__ import annotations

import pytest

from tests.browser.conftest import live_run, wait_for
from tests.browser.live import LiveApp
from tests.browser.test_pages import axe_violations, open_page  # noqa: F401  (a fixture)

pytestmark = pytest.mark.browser

HOSTILE = (
    "Walks **well**.\n\n"
    "<script>window.__pwned = 'script'</script>\n\n"
    "<img src=x onerror=\"window.__pwned = 'img'\">\n\n"
    "[click me](javascript:window.__pwned='link') [the paper](https://example.org/paper)\n"
)


def cancelled_run(stack: LiveApp, **changes) -> dict:  # type: ignore[no-untyped-def]
    run = live_run(stack, **changes)
    with stack.client() as c:
        c.post(f"/api/runs/{run['id']}/cancel")
    return run


def test_tags_and_notes_on_the_run_page(open_page, stack: LiveApp) -> None:  # type: ignore[no-untyped-def]  # noqa: F811
    run = cancelled_run(stack, name="tagged", seed=21)
    # without the CSP (as the axe checks need it): only the page's own care keeps a note inert
    watched = open_page(stack.admin_token)
    page = watched.page
    page.goto(f"/runs/{run['id']}")
    page.wait_for_selector("#organise-panel #tag-form")
    page.fill("#tag-input", "Effort-Study")
    page.click("#add-tag")
    page.wait_for_selector("#run-tags li[data-tag='effort-study']")
    assert page.evaluate("() => document.activeElement.id") == "tag-input"
    page.fill("#tag-input", "seed:21")
    page.press("#tag-input", "Enter")
    page.wait_for_selector("#run-tags li[data-tag='seed:21']")
    with stack.client() as c:
        assert c.get(f"/api/runs/{run['id']}").json()["tags"] == ["effort-study", "seed:21"]
    page.click("button[aria-label='Remove tag seed:21']")
    wait_for(
        lambda: page.locator("#run-tags li[data-tag='seed:21']").count() == 0, 10, what="removed"
    )
    page.fill("#tag-input", "not ok")
    page.click("#add-tag")
    page.wait_for_selector("#toast.error")
    assert "tags.1" in page.text_content("#toast")

    page.click("#edit-notes")
    assert page.evaluate("() => document.activeElement.id") == "notes-input"
    page.fill("#notes-input", HOSTILE)
    page.click("#save-notes")
    page.wait_for_selector("#run-notes strong")
    notes = page.locator("#run-notes")
    assert notes.locator("strong").text_content() == "well"
    assert "<script>window.__pwned = 'script'</script>" in notes.text_content()  # as text
    assert page.locator("#run-notes script, #run-notes img, #run-notes [onerror]").count() == 0
    assert page.locator("a[href^='javascript' i]").count() == 0
    assert "click me" in notes.text_content()  # the text of the refused link stays
    paper = notes.locator("a", has_text="the paper")
    assert paper.get_attribute("href") == "https://example.org/paper"
    assert "noopener" in (paper.get_attribute("rel") or "")
    notes.get_by_text("click me").click()
    page.wait_for_timeout(300)
    assert page.evaluate("() => window.__pwned === undefined")
    problems = axe_violations(page)
    page.click("#edit-notes")  # the editor open, too
    problems += axe_violations(page)
    assert not problems, problems
    assert page.evaluate("() => window.__pwned === undefined")
    # the one error: the refused tag's 422
    assert [e for e in watched.errors if "422" not in e] == [], watched.errors
    assert len(watched.errors) == 2, watched.errors

    # a share link shows the tags and the notes, and no way to change them
    with stack.client() as c:
        token = c.post(f"/api/runs/{run['id']}/shares", json={"label": "notes"}).json()["token"]
    shared = open_page(None).page
    shared.goto(f"/share/{token}")
    shared.wait_for_selector("#run-notes strong")
    assert shared.locator("#run-tags li[data-tag='effort-study']").count() == 1
    assert (
        shared.locator("#tag-form, #edit-notes, #rename-form, #archive-run, #delete-run").count()
        == 0
    )
    assert shared.evaluate("() => window.__pwned === undefined")
    assert shared.text_content("#run-storage").startswith("Storage: ")


def test_rename_archive_and_delete_from_the_run_page(admin_page, stack: LiveApp) -> None:  # type: ignore[no-untyped-def]
    page = admin_page
    run = cancelled_run(stack, name="before", seed=22)
    page.goto(f"/runs/{run['id']}")
    page.wait_for_selector("#rename-form")
    page.fill("#rename-input", "after the rename")
    page.click("#rename-run")
    wait_for(lambda: "after the rename" in page.text_content("#run-name"), 10, what="new name")
    with stack.client() as c:
        assert c.get(f"/api/runs/{run['id']}").json()["name"] == "after the rename"

    page.click("#archive-run")
    page.wait_for_selector("#archived-note")
    assert page.text_content("#archive-run") == "Unarchive"
    assert page.evaluate("() => document.activeElement.id") == "archive-run"
    page.goto("/")
    page.wait_for_selector("#runs-table tbody tr")
    assert page.locator(f"tr[data-run-id='{run['id']}']").count() == 0  # hidden by default
    page.select_option("#filter-archived", "include")
    page.wait_for_selector(f"tr[data-run-id='{run['id']}'] .tag.archived")
    page.goto(f"/runs/{run['id']}")
    page.wait_for_selector("#archive-run")
    page.click("#archive-run")
    wait_for(lambda: page.text_content("#archive-run") == "Archive", 10, what="unarchived")

    # deleting asks first: declined, nothing happens
    page.once("dialog", lambda dialog: dialog.dismiss())
    page.click("#delete-run")
    page.wait_for_timeout(300)
    with stack.client() as c:
        assert c.get(f"/api/runs/{run['id']}").status_code == 200
    messages = []

    def accept(dialog) -> None:  # type: ignore[no-untyped-def]
        messages.append(dialog.message)
        dialog.accept()

    page.once("dialog", accept)
    page.click("#delete-run")
    page.wait_for_url(f"{stack.url}/")
    page.wait_for_selector("#runs-table tbody tr")
    assert "cannot be undone" in messages[0]
    with stack.client() as c:
        assert c.get(f"/api/runs/{run['id']}").status_code == 404


def test_deleting_a_running_run_from_its_page_cancels_it_first(admin_page, stack: LiveApp) -> None:  # type: ignore[no-untyped-def]
    page = admin_page
    run = live_run(stack, seed=23)
    page.goto(f"/runs/{run['id']}")
    page.wait_for_selector("#delete-run")
    messages = []

    def accept(dialog) -> None:  # type: ignore[no-untyped-def]
        messages.append(dialog.message)
        dialog.accept()

    page.once("dialog", accept)
    page.click("#delete-run")
    page.wait_for_url(f"{stack.url}/")
    assert "cancelled first" in messages[0]
    with stack.client() as c:
        assert c.get(f"/api/runs/{run['id']}").status_code == 404


def test_the_runs_list_filters_by_tag_and_searches(admin_page, stack: LiveApp) -> None:  # type: ignore[no-untyped-def]
    page = admin_page
    tagged = cancelled_run(stack, name="list-filter tagged", seed=24)
    other = cancelled_run(stack, name="list-filter other", seed=25)
    with stack.client() as c:
        c.patch(f"/api/runs/{tagged['id']}", json={"tags": ["list-filter"]})
        c.patch(f"/api/runs/{other['id']}", json={"notes": "a quiet zebra note"})
    page.goto("/")
    page.wait_for_selector("#runs-table tbody tr[data-run-id]")
    page.fill("#filter-tag", "list-filter")
    wait_for(
        lambda: page.locator(f"tr[data-run-id='{tagged['id']}']").count() == 1,
        10,
        what=f"the tagged run listed: {page.text_content('#runs-status')} {page.url}",
    )
    wait_for(
        lambda: page.locator(f"tr[data-run-id='{other['id']}']").count() == 0, 10, what="filtered"
    )
    assert "tag=list-filter" in page.url
    assert (
        page.locator(f"tr[data-run-id='{tagged['id']}'] .tag", has_text="list-filter").count() == 1
    )
    page.fill("#filter-tag", "")
    page.fill("#filter-search", "ZEBRA")
    page.wait_for_selector(f"tr[data-run-id='{other['id']}']")
    wait_for(
        lambda: page.locator("#runs-table tbody tr[data-run-id]").count() == 1, 10, what="searched"
    )
    page.fill("#filter-search", "")
    page.select_option("#filter-sort", "-human_likeness")
    wait_for(lambda: "sort=-human_likeness" in page.url, 10, what="sorted")
    page.wait_for_selector("#runs-table tbody tr[data-run-id]")
