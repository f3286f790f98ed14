"""A Picking trial added and filled from the keyboard in headless Chromium, as a user does it.

The servers, tabs and the offline check are those of :mod:`test_app_browser` (each test
its own server and tab, so each passes alone).
"""

from __future__ import annotations

from typing import Any

import pytest

import browser_harness as bh
import test_app_browser as base
from cepb_annotate.core.model import POSITIONS
from cepb_annotate.view.picking import grid_rows

offline, start = base.offline, base.start
"""The fixtures of the browser tests: one Chromium per module, a fresh server and tab per test."""

pytestmark = [pytest.mark.browser, pytest.mark.slow]


def outcomes(env: Any) -> list[list[str | None]]:
    """The first trial's outcomes as the grid lays them out (rows of five positions)."""
    with env.lock:
        trial = env.session.scene_file.phase_trials[0]
        return [[None if k is None else trial.attempts[k].outcome for k in row.cells] for row in grid_rows(trial.attempts)]


def focused(page: Any) -> str | None:
    return page.evaluate("() => document.activeElement && document.activeElement.dataset.cell || null")


def test_a_picking_grid_is_filled_from_the_keyboard_and_undone(start: Any) -> None:
    env, page = start()
    page.get_by_role("tab", name="Phases").click()
    # The phase chooser offers Picking and subset 1 first: add the trial, its grid appears.
    page.get_by_role("button", name="Add the trial").click()
    env.wait(lambda: len(env.session.scene_file.phase_trials) == 1)
    cell = page.locator("td[data-cell='0.0']")
    cell.wait_for()
    assert len(outcomes(env)) == 10 and all(len(r) == len(POSITIONS) for r in outcomes(env))
    cell.click()
    env.wait(lambda: env.app.phase_trials.cursor == (0, 0))
    # P, 3 (grasp failed), then 9 (not attempted): each records its cell and moves on along the row.
    for key in ("p", "3", "9"):
        page.keyboard.press(key)
    env.wait(lambda: outcomes(env)[0][:3] == ["placed", "grasp_failed", "not_attempted"])
    page.wait_for_function("() => document.activeElement && document.activeElement.dataset.cell === '0.3'")
    # Arrows move without recording (and never move the camera): down two rows, left one.
    page.keyboard.press("ArrowDown")
    page.keyboard.press("ArrowDown")
    page.keyboard.press("ArrowLeft")
    assert focused(page) == "2.2"
    page.keyboard.press("4")  # dropped
    env.wait(lambda: outcomes(env)[2][2] == "dropped")
    page.wait_for_function("() => document.activeElement && document.activeElement.dataset.cell === '2.3'")
    # Tab moves on too; 7 (wrong detection) is refused in Picking, said so, and the focus stays.
    page.keyboard.press("Tab")
    assert focused(page) == "2.4"
    page.keyboard.press("7")
    bh.wait_for_text(page, "a Picking attempt does not record")
    assert outcomes(env)[2][4] is None and focused(page) == "2.4"
    page.keyboard.press("n")  # the app's other keys stay out of the grid: no outline starts
    assert focused(page) == "2.4"
    page.keyboard.press("p")
    env.wait(lambda: outcomes(env)[2][4] == "placed")
    # The numbers follow: 5 of 50 recorded.
    bh.wait_for_text(page, "50 (5 recorded)")
    env.shot(page, "30_picking_grid_keys")
    # Z (still in the grid) undoes the last cell, and says so; the focus stays in the grid.
    bh.close_notices(page)
    page.locator("td[data-cell='2.3']").click()
    page.keyboard.press("z")
    env.wait(lambda: outcomes(env)[2][4] is None)
    bh.wait_for_text(page, "Undone")
    assert outcomes(env)[0][:3] == ["placed", "grasp_failed", "not_attempted"]
    assert focused(page) == "2.3"
    with env.lock:
        assert env.session.draft is None


def test_stage_3_sequence_typed_and_an_override_kept_from_the_run_tab(tmp_path: Any, offline: Any) -> None:
    from pathlib import Path

    from cepb_annotate.formats.scene_file import read_scene_file

    samples = Path(__file__).resolve().parent.parent / "samples"
    scene = read_scene_file((samples / "sequential_subset1.json").read_bytes())
    env = base.Env(tmp_path, scene=scene, photos={scene.runs[0].image.id: (samples / "subset1_scene.jpg").read_bytes()})
    try:
        page = env.open(offline.context)
        # Select the soup can (placed before the banana, which comes first in the sequence) by its row.
        page.get_by_role("tab", name="Annotate").click()
        page.locator("tr[data-uid='8'] td").nth(1).click()
        env.wait(lambda: env.session.selected == "8")
        page.get_by_role("tab", name="Run").click()
        page.get_by_text("Stage 3: pick sequence").click()
        bh.wait_for_text(page, "counts as sequence not respected")
        box = bh.gui_input(page, "Override for the selected object")
        box.fill("the banana had rolled under the box")
        env.wait(lambda: env.session.run.sequence_overrides.get("8") == "the banana had rolled under the box")
        bh.wait_for_text(page, "kept: the banana had rolled under the box")
        # The sequence typed anew: the soup can first, so it is in order, its override now needless.
        seq = bh.gui_input(page, "Pick sequence")
        seq.fill("Tomato Soup can, Foam Brick, Cheez-it Cracker box, banana")
        env.wait(lambda: env.session.run.sequence is not None and env.session.run.sequence[0] == 3)
        bh.wait_for_text(page, "in order (its override changes nothing)")
        env.shot(page, "31_sequence_override")
        page.evaluate("() => document.activeElement && document.activeElement.blur()")
        page.keyboard.press("z")  # one undo step: the sequence as it was
        env.wait(lambda: env.session.run.sequence == scene.runs[0].sequence)
    finally:
        env.stop()


def test_a_phases_own_video_typed_in_the_phases_tab_and_undone(start: Any) -> None:
    env, page = start()
    page.get_by_role("tab", name="Phases").click()
    page.get_by_text("Submission, per phase").click()
    # The phase chooser starts at Clutter (choosing another is in test_phase_test_details).
    bh.wait_for_text(page, "The Clutter entry submits:")
    bh.gui_input(page, "Video of the entire test").fill("https://example.org/seq <take 2>.mp4")
    env.wait(lambda: env.session.scene_file.phase_details.of("clutter").get("video")
             == "https://example.org/seq <take 2>.mp4")
    bh.wait_for_text(page, "https://example.org/seq <take 2>.mp4")  # shown as text, escaped
    assert page.locator("take").count() == 0
    bh.gui_input(page, "Overall time (s)").fill("412 s")
    env.wait(lambda: env.session.scene_file.phase_details.of("clutter").get("time_overall_s") == 412)
    env.shot(page, "32_phase_own_details")
    page.evaluate("() => document.activeElement && document.activeElement.blur()")
    page.keyboard.press("z")  # one undo step: the time typed
    env.wait(lambda: "time_overall_s" not in env.session.scene_file.phase_details.of("clutter"))
    bh.wait_for_text(page, "Undone")
    with env.lock:
        assert env.session.scene_file.phase_details.of("clutter") == {"video": "https://example.org/seq <take 2>.mp4"}
