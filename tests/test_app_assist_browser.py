"""The Assist mode in headless Chromium, as a user drives it: A, choose the object, one
click on the photo, the proposal drawn and counted, Enter keeps it, Z undoes it.

Screenshots of each step go to ``tests/artifacts/``."""

from __future__ import annotations

import contextlib
import threading
import time
from pathlib import Path
from typing import Any, Iterator

import numpy as np
import pytest

import browser_harness as bh
from assist_scenes import FLOOR_MM, HEIGHT, WIDTH, Placed, deepest, iou, render
from test_app import wait_until

pytestmark = [pytest.mark.browser, pytest.mark.slow]

ARTIFACTS = Path(__file__).parent / "artifacts"
SCALE = 3
"""The constructed photo, enlarged three times (960 x 720, like a camera's)."""
BOX = Placed(1, "flat", (150, 120), 20, FLOOR_MM, (200, 40, 40))
COVER = Placed(4, "flat", (195, 110), 75, FLOOR_MM - 60, (40, 60, 200))
"""The sugar box lying across the cracker box's right end (outlined already, rank 1)."""


def _scaled(geom: Any) -> Any:
    import shapely.affinity

    return shapely.affinity.scale(geom, SCALE, SCALE, origin=(0, 0))


@contextlib.contextmanager
def _started(tmp_path: Path, browser: Any) -> Iterator[Any]:
    """The app on the constructed photo (the sugar box outlined, the cracker box not), a
    browser context and one page on it; the context is yielded to open more pages."""
    import cv2

    from cepb_annotate.app.files import DetailsMemory
    from cepb_annotate.app.shell import AnnotateApp, start_server
    from cepb_annotate.core.catalog import load_catalog
    from cepb_annotate.core.model import Image, Instance, Run, SceneFile
    from cepb_annotate.core.outlines import geometry_to_outline
    from cepb_annotate.formats.images import encode_png
    from cepb_annotate.session.session import Session

    catalog = load_catalog()
    photo, depth = render([COVER, BOX])
    big = cv2.resize(photo, (WIDTH * SCALE, HEIGHT * SCALE), interpolation=cv2.INTER_LINEAR)
    big_depth = cv2.resize(depth, (WIDTH * SCALE, HEIGHT * SCALE), interpolation=cv2.INTER_NEAREST)
    cover = Instance("1", catalog.get(4).name, geometry_to_outline(_scaled(COVER.geometry), digits=2), depth=1,
                     catalog_id=4)
    run = Run(Image(1, "box.png", WIDTH * SCALE, HEIGHT * SCALE), instances=(cover,), subset=1)
    session = Session(SceneFile(runs=(run,)), catalog=catalog, photos={1: encode_png(big)})
    lock = threading.RLock()
    server = start_server("127.0.0.1", 0)
    app = AnnotateApp(server, session, catalog=catalog, lock=lock, details=DetailsMemory(tmp_path / "d.json"))
    app.order.depths[1] = big_depth  # the trial's depth image, as found beside the input or uploaded
    ctx = bh.OfflineContext(browser)
    try:
        page = bh.open_app(ctx.context, f"http://127.0.0.1:{server.get_port()}/")
        time.sleep(1.0)
        bh.close_notices(page)
        yield app, session, lock, server, page, ctx
    finally:
        ctx.close()
        app.close()
        server.stop()
    assert ctx.external == [], "the page requested something outside 127.0.0.1"


@pytest.fixture
def env(tmp_path: Path, browser: Any) -> Iterator[Any]:
    with _started(tmp_path, browser) as (app, session, lock, server, page, _ctx):
        yield app, session, lock, server, page


@pytest.fixture
def two(tmp_path: Path, browser: Any) -> Iterator[Any]:
    """As ``env``, with a second page on the same server: ``(app, session, lock, server, pages)``,
    each page with its viser client id (the first page's tab, then the second's)."""
    with _started(tmp_path, browser) as (app, session, lock, server, page, ctx):
        first = set(server.get_clients())
        second = bh.open_app(ctx.context, f"http://127.0.0.1:{server.get_port()}/")
        wait_until(lock, lambda: len(set(server.get_clients()) - first) == 1 and len(app.tabs) == 2, timeout_s=20.0)
        (new,) = set(server.get_clients()) - first
        (old,) = first
        time.sleep(1.0)  # the software-rendering notice comes a moment after the canvas
        bh.close_notices(second)
        yield app, session, lock, server, ((page, old), (second, new))


def _shot(page: Any, name: str) -> None:
    page.bring_to_front()
    bh.close_notices(page)
    time.sleep(0.6)
    ARTIFACTS.mkdir(exist_ok=True)
    page.screenshot(path=str(ARTIFACTS / f"browser_assist_{name}.png"))


def _occluded(page: Any, name: str) -> str | None:
    return page.evaluate(
        """name => { for (const row of document.querySelectorAll('tr')) {
               const cells = [...row.querySelectorAll('td')].map(c => c.innerText.trim());
               if (cells.length === 6 && cells[1] === name) return cells[3]; }
             return null; }""", name)


def test_a_click_proposes_the_whole_outline_enter_keeps_it_and_undo_removes_it(env: Any) -> None:
    app, session, lock, server, page = env
    name = app.catalog.get(1).name
    page.keyboard.press("a")
    wait_until(lock, lambda: next(iter(app.tabs.values())).widgets.assist.value is True, timeout_s=20.0)
    bh.wait_for_text(page, "Assist on")
    time.sleep(5.0)  # past the time the view is kept after the key (viser flies the camera with A)
    box = bh.gui_input(page, "Find object")
    box.fill("cracker")
    wait_until(lock, lambda: session.draft == () and session.draft_object == 1, timeout_s=20.0)
    camera = bh.settled_camera(server)
    x, y = deepest(BOX.geometry.difference(COVER.geometry))
    sx, sy = bh.pixel_to_screen(camera, app.drawer.frame.to_world([(x * SCALE, y * SCALE)])[0],
                                page.locator("canvas").first.bounding_box())
    page.mouse.click(sx, sy)
    wait_until(lock, lambda: len(session.run.instances) == 2, timeout_s=20.0)
    bh.wait_for_text(page, "Proposal")
    proposed = session.run.instances[1]
    assert proposed.catalog_id == 1 and proposed.depth > 1
    got = iou(_outline_geometry(proposed.outline), _scaled(BOX.geometry))
    assert got >= 0.85, got
    # The numbers count it at once: the box is partly under the sugar box.
    page.wait_for_function("n => document.body.innerText.includes(n)", arg=name, timeout=20_000)
    shown = _occluded(page, name)
    assert shown is not None and shown != "0 %"
    assert page.evaluate("() => window.__viserMutable.nodeRefFromName['/tab/proposal'] != null")
    _shot(page, "01_proposal")
    page.keyboard.press("Enter")
    wait_until(lock, lambda: all(t.cursor.proposal is None for t in app.tabs.values()), timeout_s=20.0)
    assert len(session.run.instances) == 2
    page.wait_for_function("() => window.__viserMutable.nodeRefFromName['/tab/proposal'] == null", timeout=20_000)
    _shot(page, "02_accepted")
    page.keyboard.press("z")
    wait_until(lock, lambda: len(session.run.instances) == 1, timeout_s=20.0)
    _shot(page, "03_undone")


def _outline_geometry(outline: Any) -> Any:
    from cepb_annotate.core.outlines import outline_to_geometry

    return outline_to_geometry(outline)


def test_pressing_a_leaves_the_view_where_it_was(env: Any) -> None:
    """A is the assist's key; viser also flies the camera with W, A, S, D: the view comes back."""
    app, session, lock, server, page = env
    before = np.asarray(bh.settled_camera(server).position, float)
    page.keyboard.down("a")
    time.sleep(0.4)  # held a moment, as a finger does
    page.keyboard.up("a")
    wait_until(lock, lambda: next(iter(app.tabs.values())).widgets.assist.value is True, timeout_s=20.0)
    time.sleep(3.0)  # within the time the view is kept: every move the tab reports is undone
    after = np.asarray(bh.settled_camera(server).position, float)
    assert np.allclose(before, after, atol=1e-3), (before, after)


def test_b_and_four_clicks_mark_the_box_floor_shown_in_cyan(env: Any) -> None:
    app, session, lock, server, page = env
    page.keyboard.press("b")
    bh.wait_for_text(page, "corner 1 of 4")
    camera = bh.settled_camera(server)
    canvas = page.locator("canvas").first.bounding_box()
    f = 910.0 * WIDTH * SCALE / 1280
    a, b = 390 * f / FLOOR_MM / 2, 280 * f / FLOOR_MM / 2  # box 42's floor, 600 mm away
    cx, cy = WIDTH * SCALE / 2, HEIGHT * SCALE / 2
    corners = [(cx - a, cy - b), (cx + a, cy - b), (cx + a, cy + b), (cx - a, cy + b)]
    for k, (x, y) in enumerate(corners):
        sx, sy = bh.pixel_to_screen(camera, app.drawer.frame.to_world([(x, y)])[0], canvas)
        page.mouse.click(sx, sy)
        if k < 3:
            bh.wait_for_text(page, f"corner {k + 2} of 4")
    wait_until(lock, lambda: session.run.floor_corners is not None, timeout_s=20.0)
    got = np.asarray(session.run.floor_corners)
    assert np.abs(got - np.asarray(corners)).max() < 6  # a click lands within a few photo pixels
    page.wait_for_function("() => window.__viserMutable.nodeRefFromName['/floor'] != null", timeout=20_000)
    # The fourth corner is confirmed where the user looks: a notice, and the floor's row of the panel.
    bh.wait_for_text(page, "Box floor marked")
    bh.wait_for_text(page, "Floor marked ✓")
    ARTIFACTS.mkdir(exist_ok=True)
    page.screenshot(path=str(ARTIFACTS / "browser_assist_04_floor_confirmed.png"))
    _shot(page, "04_floor")
    page.keyboard.press("z")
    wait_until(lock, lambda: session.run.floor_corners is None, timeout_s=20.0)
    page.wait_for_function("() => window.__viserMutable.nodeRefFromName['/floor'] == null", timeout=20_000)
    page.wait_for_function("() => !document.body.innerText.includes('Floor marked')", timeout=20_000)


_ROW_JS = ("[...document.querySelectorAll('tr')].some(r => r.querySelectorAll('td').length === 6 "
           "&& r.querySelectorAll('td')[1].innerText.trim() === n)")
"""Whether the page's objects table has a row of the object named ``n``."""


def _click_photo(app: Any, server: Any, page: Any, client_id: int, x: float, y: float) -> None:
    """A click at photo pixel (x, y) of the constructed photo (its own pixels, before scaling) in one page."""
    camera = bh.settled_camera(server, client_id)
    sx, sy = bh.pixel_to_screen(camera, app.drawer.frame.to_world([(x * SCALE, y * SCALE)])[0],
                                page.locator("canvas").first.bounding_box())
    page.mouse.click(sx, sy)


def _key(page: Any, name: str) -> None:
    """A key pressed in a page, with nothing focused there (a focused field would take it)."""
    page.bring_to_front()
    page.evaluate("() => document.activeElement && document.activeElement.blur()")
    page.keyboard.press(name)


def test_two_pages_a_proposal_and_a_floor_marking_stay_in_the_page_that_made_them(two: Any) -> None:
    app, session, lock, server, ((page, a_id), (other, b_id)) = two
    a, b = app.tabs[a_id], app.tabs[b_id]
    name = app.catalog.get(1).name
    _key(page, "a")
    wait_until(lock, lambda: a.widgets.assist.value is True, timeout_s=20.0)
    bh.wait_for_text(page, "Assist on")
    assert b.widgets.assist.value is False  # the mode is the page's own
    time.sleep(5.0)  # past the time the view is kept after the key (viser flies the camera with A)
    bh.gui_input(page, "Find object").fill("cracker")
    wait_until(lock, lambda: a.cursor.draft_object == 1, timeout_s=20.0)
    _click_photo(app, server, page, a_id, *deepest(BOX.geometry.difference(COVER.geometry)))
    wait_until(lock, lambda: len(session.run.instances) == 2 and a.cursor.proposal is not None, timeout_s=30.0)
    bh.wait_for_text(page, "Proposal")
    page.wait_for_function("() => window.__viserMutable.nodeRefFromName['/tab/proposal'] != null", timeout=20_000)
    # The other page lists the proposed object (counted for both) but shows no proposal, and its keys leave it alone.
    other.wait_for_function("n => document.body.innerText.includes(n)", arg=name, timeout=20_000)
    other.wait_for_function(f"n => {_ROW_JS}", arg=name, timeout=20_000)  # a row of its objects table
    assert "Proposal" not in other.inner_text("body")
    assert other.evaluate("() => window.__viserMutable.nodeRefFromName['/tab/proposal'] == null")
    _key(other, "Escape")
    bh.wait_for_text(other, "no outline is being drawn")  # the other page's Escape: its own (empty) outline
    bh.close_notices(other)
    other.wait_for_function("() => !document.body.innerText.includes('no outline is being drawn')", timeout=20_000)
    _key(other, "Enter")
    bh.wait_for_text(other, "no outline is being drawn")  # its Enter, likewise: nothing to close there
    assert a.cursor.proposal is not None and len(session.run.instances) == 2
    # The other page marks the floor: the first page is not put into marking.
    bh.close_notices(other)
    _key(other, "b")
    bh.wait_for_text(other, "corner 1 of 4")
    assert a.cursor.floor is None and "corner 1 of 4" not in page.inner_text("body")
    _shot(other, "05_two_pages_second_marks_the_floor")
    _key(other, "Escape")
    wait_until(lock, lambda: b.cursor.floor is None, timeout_s=20.0)
    assert a.cursor.proposal is not None
    _shot(page, "06_two_pages_first_shows_its_proposal")
    # The first page keeps its proposal: an ordinary object for both, one undo step (Z in the other page).
    _key(page, "Enter")
    wait_until(lock, lambda: a.cursor.proposal is None, timeout_s=20.0)
    page.wait_for_function("() => window.__viserMutable.nodeRefFromName['/tab/proposal'] == null", timeout=20_000)
    assert len(session.run.instances) == 2
    _key(other, "z")
    wait_until(lock, lambda: len(session.run.instances) == 1, timeout_s=20.0)
    page.wait_for_function(f"n => !({_ROW_JS})", arg=name, timeout=20_000)  # gone from the first page's table too


def test_the_clicks_of_a_proposal_are_drawn_and_its_scale_is_said(env: Any) -> None:
    app, session, lock, server, page = env
    own = next(iter(app.tabs.values()))
    page.get_by_text("Assist (A): a click outlines the chosen object").click()  # the checkbox's label
    wait_until(lock, lambda: own.widgets.assist.value is True, timeout_s=20.0)
    bh.wait_for_text(page, "The trial's depth image gives the scale")
    bh.gui_input(page, "Find object").fill("cracker")
    wait_until(lock, lambda: session.draft == () and session.draft_object == 1, timeout_s=20.0)
    _click_photo(app, server, page, own.client.client_id, *deepest(BOX.geometry.difference(COVER.geometry)))
    wait_until(lock, lambda: own.proposal is not None, timeout_s=20.0)
    bh.wait_for_text(page, "the scale from the depth image")
    page.wait_for_function("() => window.__viserMutable.nodeRefFromName['/tab/clicks'] != null", timeout=20_000)
    # A shift-click on the sugar box: a point that is not the object, drawn as a cross.
    made = own.proposal.proposal
    page.keyboard.down("Shift")
    _click_photo(app, server, page, own.client.client_id, *deepest(COVER.geometry.difference(BOX.geometry)))
    page.keyboard.up("Shift")
    # The proposal made again (its outline may be the same: the point lies off the box anyway).
    wait_until(lock, lambda: own.proposal is not None and len(own.proposal.negatives) == 1
               and len(own.proposal.clicks) == 1 and own.proposal.proposal is not made, timeout_s=20.0)
    _shot(page, "05_clicks_shown")
    _key(page, "Escape")
    wait_until(lock, lambda: own.proposal is None, timeout_s=20.0)
    page.wait_for_function("() => window.__viserMutable.nodeRefFromName['/tab/clicks'] == null", timeout=20_000)


def test_choosing_the_next_object_keeps_the_proposal_on_show(env: Any) -> None:
    app, session, lock, server, page = env
    own = next(iter(app.tabs.values()))
    page.get_by_text("Assist (A): a click outlines the chosen object").click()
    wait_until(lock, lambda: own.widgets.assist.value is True, timeout_s=20.0)
    bh.gui_input(page, "Find object").fill("cracker")
    wait_until(lock, lambda: session.draft == () and session.draft_object == 1, timeout_s=20.0)
    _click_photo(app, server, page, own.client.client_id, *deepest(BOX.geometry.difference(COVER.geometry)))
    wait_until(lock, lambda: own.proposal is not None, timeout_s=20.0)
    with lock:
        kept = session.run.instance(own.proposal.uid)
    # The next object typed in Find object, without Enter first: the proposal stays, as kept.
    bh.gui_input(page, "Find object").fill("mug")
    wait_until(lock, lambda: own.proposal is None and session.draft_object == 10, timeout_s=20.0)
    bh.wait_for_text(page, f"Kept the proposal of {app.catalog.get(1).name}")
    bh.wait_for_text(page, "Assist: click the Mug")
    with lock:
        assert session.run.instance(kept.uid).outline == kept.outline and len(session.run.instances) == 2
    page.wait_for_function("() => window.__viserMutable.nodeRefFromName['/tab/proposal'] == null", timeout=20_000)
    ARTIFACTS.mkdir(exist_ok=True)
    page.screenshot(path=str(ARTIFACTS / "browser_assist_06_next_object_keeps.png"))
