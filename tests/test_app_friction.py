"""The app as a new user works it: outcomes, picking objects, undo, the bundle, imports.

Each test drives the page only (clicks and keys at what it shows) and checks the
session and the page afterwards. The servers, tabs and the offline check are those of
:mod:`test_app_browser`.
"""

from __future__ import annotations

from typing import Any

import pytest

import browser_harness as bh
import test_app_browser as base
from test_app_browser import BANANA, FIRST, SECOND, SOUP, Env

browser, offline, start = base.browser, base.offline, base.start
"""The fixtures of the browser tests: one Chromium per module, a fresh server and tab per test."""

pytestmark = [pytest.mark.browser, pytest.mark.slow]


def row(page: Any, name: str) -> Any:
    """The objects table's row of one object."""
    return page.locator("tr[data-uid]", has_text=name).first


def outcome_of(env: Env, uid: str) -> str | None:
    with env.lock:
        return (env.session.run.outcomes or {}).get(uid)


def blur(page: Any) -> None:
    """Leave a text field (keys then go to the app, not into the field)."""
    page.evaluate("() => document.activeElement && document.activeElement.blur()")


def test_outcomes_all_placed_then_the_failures_by_row_and_by_key(start: Any) -> None:
    env, page = start((SOUP, FIRST, 1), (BANANA, SECOND, 2), ("mug", [(1200, 100), (1500, 100), (1500, 400)], 3))
    page.get_by_role("tab", name="Annotate").click()
    row(page, BANANA).wait_for()
    place = [row(page, n).locator("select").bounding_box() for n in (SOUP, BANANA)]
    page.get_by_role("button", name="Every object without an outcome: placed").click()
    env.wait(lambda: outcome_of(env, "1") == outcome_of(env, "2") == outcome_of(env, "3") == "placed")
    # The banana's row: its outcome list, choosing a failure cause.
    row(page, BANANA).locator("select").select_option(label="3 grasp failed")
    env.wait(lambda: outcome_of(env, "2") == "grasp_failed")
    assert env.session.selected == "2"  # the row's object is selected too
    # The soup can by keys: click its row, press 4 (dropped); the next row is then selected.
    row(page, SOUP).locator("td").nth(1).click()
    env.wait(lambda: env.session.selected == "1")
    page.keyboard.press("4")
    env.wait(lambda: outcome_of(env, "1") == "dropped")
    env.wait(lambda: env.session.selected == "2")
    page.wait_for_function("() => [...document.querySelectorAll('tr[data-uid] select')].map(s => s.value).join() "
                           "=== 'dropped,grasp_failed,placed'")
    # Nothing moved under the pointer while the outcomes were recorded.
    after = [row(page, n).locator("select").bounding_box() for n in (SOUP, BANANA)]
    assert [(b["x"], b["y"]) for b in after] == [(b["x"], b["y"]) for b in place]
    env.shot(page, "10_outcomes_recorded")
    # Undo takes back the last outcome and says so.
    page.keyboard.press("z")
    env.wait(lambda: outcome_of(env, "1") == "placed")
    bh.wait_for_text(page, "Undone")


def test_a_click_picks_the_front_most_outline_containing_it_and_again_cycles(start: Any) -> None:
    env, page = start((SOUP, FIRST, 1), (BANANA, SECOND, 2))
    bh.wait_for_text(page, BANANA)
    # Inside the banana (behind), 6 px from the soup can's edge: the banana.
    env.click(page, 806, 600)
    env.wait(lambda: env.session.selected == "2")
    # Where both are: the front-most first, then a click at the same place goes round.
    env.click(page, 700, 600)
    env.wait(lambda: env.session.selected == "1")
    env.click(page, 700, 600)
    env.wait(lambda: env.session.selected == "2")
    bh.wait_for_text(page, "2 of 2 outlines here")
    env.click(page, 700, 600)
    env.wait(lambda: env.session.selected == "1")
    # Rows select their object: the objects table, then the Depth list (and Front moves that one).
    bh.close_notices(page)
    row(page, BANANA).locator("td").nth(1).click()
    env.wait(lambda: env.session.selected == "2")
    row(page, SOUP).locator("td").nth(1).click()
    env.wait(lambda: env.session.selected == "1")
    page.get_by_role("tab", name="Depth").click()
    page.locator("span[data-uid]", has_text=BANANA).click()
    env.wait(lambda: env.session.selected == "2")
    page.get_by_role("button", name="Front").click()
    env.wait(lambda: env.session.run.instance("2").depth == 1)
    env.shot(page, "11_depth_row_selected_and_moved")


def test_every_undo_step_shows_a_change_and_says_what_it_undid(start: Any) -> None:
    env, page = start((SOUP, FIRST, 1), selected="1")
    bh.wait_for_text(page, SOUP)
    page.get_by_role("button", name="Delete the selected object (Del)").click()
    env.wait(lambda: not env.session.run.instances)
    bh.wait_for_text(page, "Z (undo) brings it back")
    box = bh.gui_input(page, "Find object")
    box.fill("padlock")  # one match: chosen, an outline of it starts
    env.wait(lambda: env.session.draft == ())
    page.get_by_role("button", name="Add hidden object").click()
    env.wait(lambda: [i.label for i in env.session.run.instances] == ["Padlock"])
    bh.close_notices(page)
    blur(page)
    seen = []
    for expected in ("add hidden object Padlock", f"delete {SOUP}"):
        table = page.evaluate("() => document.body.innerText")
        page.keyboard.press("z")
        bh.wait_for_text(page, expected)
        page.wait_for_function("t => document.body.innerText !== t", arg=table)
        seen.append(expected)
        bh.close_notices(page)
    env.wait(lambda: [i.label for i in env.session.run.instances] == [SOUP])
    assert env.session.draft is None  # the outline without points left no step of its own
    page.keyboard.press("z")
    bh.wait_for_text(page, "Nothing to undo")
    env.shot(page, "12_undo_said_what", keep_notices=True)
