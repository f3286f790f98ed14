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

offline, start = base.offline, base.start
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
    def where() -> list[tuple[float, float]]:
        """The rows' outcome lists, relative to the panel's top (the panel may be scrolled)."""
        top = bh.gui_input(page, "Find object").bounding_box()
        boxes = [row(page, n).locator("select").bounding_box() for n in (SOUP, BANANA)]
        return [(b["x"] - top["x"], b["y"] - top["y"]) for b in boxes]

    place = where()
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
    assert where() == place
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


def test_the_bundle_button_shows_what_is_missing_in_words_before_the_click(start: Any) -> None:
    import io
    import json
    import zipfile
    from pathlib import Path

    from cepb_annotate.core.model import REQUIRED_SUBMISSION_FIELDS
    from cepb_annotate.submission.bundle import validate_submission

    env, page = start((SOUP, FIRST, 1), (BANANA, SECOND, 2))
    page.get_by_role("tab", name="Files").click()
    button = page.get_by_role("button", name="Submission bundle: 12 things missing")
    button.wait_for()
    text = page.evaluate("() => document.body.innerText")
    assert "Still needed for the submission bundle" in text and "robot model" in text
    assert "system." not in text and "trials[" not in text  # no internal keys
    assert "the phase test of trial1.jpg (Run tab, Stage)" in text
    bh.gui_input(page, "robot model (needed)").wait_for()  # each field still needed says so
    button.click()
    bh.wait_for_text(page, "Bundle not ready")
    bh.wait_for_text(page, "Still needed: the details robot model")
    env.shot(page, "13_bundle_state", keep_notices=True)
    bh.close_notices(page)
    # Fill in what it asks for, as a user does: the fields, the stage, the outcomes.
    for key in REQUIRED_SUBMISSION_FIELDS:
        label = key.replace("_", " ")
        value = "https://example.org/video.mp4" if key == "video" else f"our {label}"
        bh.gui_input(page, f"{label} (needed)").fill(value)
        # The panel redraws when a value arrives (its label drops "(needed)"); a field filled
        # during that redraw can lose its text, so the next is filled once this one is in.
        env.wait(lambda key=key: bool(env.session.scene_file.details.get(key)))
    env.wait(lambda: all(env.session.scene_file.details.get(k) for k in REQUIRED_SUBMISSION_FIELDS))
    page.get_by_role("tab", name="Run").click()
    bh.gui_input(page, "Stage").click()
    page.get_by_role("option", name="Stage 1, final phase test (Clutter)").click()
    env.wait(lambda: env.session.run.stage == "clutter")
    page.get_by_role("tab", name="Annotate").click()
    page.get_by_role("button", name="Every object without an outcome: placed").click()
    env.wait(lambda: env.session.run.outcomes is not None)
    page.get_by_role("tab", name="Files").click()
    bh.wait_for_text(page, "Ready:")
    with page.expect_download() as download:
        page.get_by_role("button", name="Download submission bundle").click()
    with zipfile.ZipFile(io.BytesIO(Path(download.value.path()).read_bytes())) as zf:
        validate_submission(json.loads(zf.read("submission.json")))
    env.shot(page, "14_bundle_ready")


def _coco_of(env: Env, *objects: tuple[str, list[tuple[int, int]]]) -> bytes:
    """A CVAT COCO export of the env's photo with these objects (as CVAT writes one)."""
    from cepb_annotate.core.model import Image, Instance, Run, SceneFile
    from cepb_annotate.formats.coco import coco_bytes

    run = Run(Image(1, "trial1.jpg", 1600, 1200), instances=tuple(
        Instance(str(k), name, ((tuple((float(x), float(y)) for x, y in pts),),), depth=k)
        for k, (name, pts) in enumerate(objects, start=1)))
    return coco_bytes(SceneFile(runs=(run,)))


def _upload(page: Any, name: str, data: bytes, mime: str = "application/json") -> None:
    """Through the file picker, as a user does: click the button, choose the file."""
    with page.expect_file_chooser() as chooser:
        page.get_by_role("button", name="Open photo, scene file or CVAT export").click()
    chooser.value.set_files(files=[{"name": name, "mimeType": mime, "buffer": data}])


def test_a_cvat_import_into_the_starting_trial_takes_its_place_with_its_photo_and_subset(start: Any) -> None:
    env, page = start()  # the starting state: one trial, its photo, nothing outlined
    page.get_by_role("tab", name="Files").click()
    _upload(page, "instances_default.json", _coco_of(env, ("Tomato Soup can", FIRST), ("Plastic banana", SECOND)))
    bh.wait_for_text(page, "Opened instances_default.json")
    env.wait(lambda: len(env.session.scene_file.runs) == 1 and len(env.session.run.instances) == 2)
    run = env.session.run
    assert env.session.photo(run.image.id) is not None  # the photo of that name, already open
    assert run.subset == 1  # both objects are of subset 1
    bh.wait_for_text(page, "the empty starting trial was replaced")
    page.get_by_role("tab", name="Run").click()
    page.wait_for_function("() => !document.body.innerText.includes('(not set)')")
    assert "missing" not in env.app.tabs[env.clients[id(page)]].widgets.status.content
    env.shot(page, "15_cvat_into_default", keep_notices=True)


def test_an_import_whose_subset_cannot_be_told_warns_until_it_is_set(start: Any) -> None:
    env, page = start(subset=None)
    page.get_by_role("tab", name="Files").click()
    # A subset-1 and a subset-2 object: no single subset.
    _upload(page, "mixed.json", _coco_of(env, ("Tomato Soup can", FIRST), ("Padlock", SECOND)))
    bh.wait_for_text(page, "subset not set, choose it in the Run tab")
    env.wait(lambda: len(env.session.scene_file.runs) == 1 and env.session.run.subset is None)
    page.get_by_role("tab", name="Annotate").click()
    bh.wait_for_text(page, "The subset of this trial is not set")
    page.get_by_role("tab", name="Run").click()
    bh.gui_input(page, "Subset").click()
    page.get_by_role("option", name="2", exact=True).click()
    env.wait(lambda: env.session.run.subset == 2)
    page.get_by_role("tab", name="Annotate").click()
    page.wait_for_function("() => !document.body.innerText.includes('The subset of this trial is not set')")


def test_the_file_picker_opens_for_every_upload(start: Any) -> None:
    from cepb_annotate.formats.images import encode_jpeg
    import numpy as np

    env, page = start()
    page.get_by_role("tab", name="Files").click()
    photo = encode_jpeg(np.full((300, 400, 3), 128, np.uint8))
    for k in range(4):
        _upload(page, f"photo{k}.jpg", photo, "image/jpeg")
        env.wait(lambda k=k: len(env.session.scene_file.runs) == k + 2)
        bh.wait_for_text(page, f"photo{k}.jpg (400 x 300 px)")  # its notice, shown after the trial is added
    assert [r.image.file_name for r in env.session.scene_file.runs[1:]] == [f"photo{k}.jpg" for k in range(4)]


def test_the_chooser_shows_pictures_and_a_word_or_a_picture_chooses(start: Any) -> None:
    env, page = start()
    page.get_by_role("tab", name="Annotate").click()
    page.locator("img[alt='Mug']").first.wait_for()  # every object of the list as a picture
    assert page.locator("div[data-uid] img").count() == 40
    bh.gui_input(page, "Find object").fill("clamp")  # a whole word: the Small Clamp, not the Clamping Plate
    env.wait(lambda: env.session.draft == () and env.session.draft_object == 6)
    page.wait_for_function("() => document.querySelectorAll('div[data-uid] img').length === 2")
    bh.gui_input(page, "Find object").fill("")
    page.locator("div[data-uid]", has=page.locator("img[alt='Mug']")).first.click()
    env.wait(lambda: env.session.draft_object == 10)
    env.shot(page, "16_chooser_pictures")


def test_every_time_field_takes_a_stopwatch_time_or_units(start: Any) -> None:
    env, page = start((SOUP, FIRST, 1))
    # The trial's elapsed time as a stopwatch shows it, then with units.
    page.get_by_role("tab", name="Run").click()
    field = bh.gui_input(page, "Elapsed time (s)")
    field.click()
    page.keyboard.type("1:35")
    env.wait(lambda: env.session.run.elapsed_s == 95.0)
    field.fill("")
    field.click()
    page.keyboard.type("2 min 5 s")
    env.wait(lambda: env.session.run.elapsed_s == 125.0)
    # The system's times in the Files tab: with a unit and as a stopwatch shows it.
    page.get_by_role("tab", name="Files").click()
    for label, typed, expected in (("time planning (s) (needed)", "20 s", 20.0), ("time overall (s) (needed)", "6:52", 412.0)):
        bh.gui_input(page, label).click()
        page.keyboard.type(typed)
        key = "time_" + label.split()[1] + "_s"
        env.wait(lambda key=key, expected=expected: env.session.scene_file.details.get(key) == expected)
    # Once taken (the label no longer says needed), each field still shows the time as typed.
    page.wait_for_function("() => ![...document.querySelectorAll('label')].some(l => l.innerText.trim() === "
                           "'time overall (s) (needed)')")
    shown = page.evaluate("() => [...document.querySelectorAll('input')].map(i => i.value)")
    assert "6:52" in shown and "20 s" in shown and "412.0" not in shown and "20.0" not in shown
    # A time it cannot read is refused in words, with the label's name and the forms it takes.
    bh.gui_input(page, "time vision (s) (needed)").click()
    page.keyboard.type("a minute")
    bh.wait_for_text(page, "the time vision is a number of seconds (95, 95 s, 1:35 or 1 min 35 s), got 'a minute'")
    assert env.session.scene_file.details.get("time_vision_s") is None
    env.shot(page, "17_time_fields", keep_notices=True)


def test_undo_pressed_again_and_again_leaves_one_notice_of_the_last_step(start: Any) -> None:
    env, page = start((SOUP, FIRST, 1), (BANANA, SECOND, 2), selected="1")
    page.get_by_role("tab", name="Annotate").click()
    row(page, BANANA).wait_for()
    bh.close_notices(page)
    blur(page)
    page.keyboard.press("p")  # the soup can placed, then the banana is selected
    env.wait(lambda: outcome_of(env, "1") == "placed" and env.session.selected == "2")
    page.keyboard.press("3")
    env.wait(lambda: outcome_of(env, "2") == "grasp_failed")
    tab = env.app.tabs[env.clients[id(page)]]
    page.keyboard.press("z")
    bh.wait_for_text(page, f"outcome of {BANANA}")
    with env.lock:
        first = tab.history_note
    page.keyboard.press("z")
    bh.wait_for_text(page, f"outcome of {SOUP}")
    env.wait(lambda: env.session.run.outcomes is None and tab.history_note is not first)
    # The second notice took the first one's place: the first was taken off the page (it
    # would otherwise stay for its seconds, stacked over the photo with every further Z).
    assert first is not None and first._impl.removed
    page.wait_for_function(
        "() => [...document.querySelectorAll('.mantine-Notification-root')].filter(n => n.innerText.includes('Undone'))"
        ".map(n => n.innerText).join() .includes('Tomato Soup can') && ![...document.querySelectorAll("
        "'.mantine-Notification-root')].some(n => n.innerText.includes('Plastic banana'))")
    env.shot(page, "18_one_undo_notice", keep_notices=True)
