"""The browser app in headless Chromium, as a user drives it.

One Chromium for the module (starting it is the slow part); every test gets its own
server, session and tab, built with the state it needs, so each test passes run alone
and in any order. Every request leaving 127.0.0.1 is aborted and recorded, and each
test ends by checking there was none. A screenshot of each step goes to
``tests/artifacts/``.
"""

from __future__ import annotations

import io
import json
import threading
import time
import zipfile
from pathlib import Path
from typing import Any, Iterator

import numpy as np
import pytest

import browser_harness as bh
from fixture_files import external
from test_app import wait_until

pytestmark = [pytest.mark.browser, pytest.mark.slow]

ARTIFACTS = Path(__file__).parent / "artifacts"
W, H = 1600, 1200
FIRST = [(300, 300), (800, 300), (800, 700), (300, 700)]
SECOND = [(600, 500), (1100, 500), (1100, 900), (600, 900)]
SOUP, BANANA = "Tomato Soup can", "Plastic banana"

Drawn = tuple[str, list[tuple[int, int]], int]
"""An object already outlined when a test starts: catalog name, corners, depth rank."""


class Env:
    """One server and session, started with the objects a test needs, and helpers to act on a page."""

    def __init__(self, tmp: Path, drawn: tuple[Drawn, ...] = (), *, selected: str | None = None,
                 subset: int | None = 1, scene: Any = None, photos: dict[int, bytes] | None = None) -> None:
        from cepb_annotate.app.shell import AnnotateApp, start_server
        from cepb_annotate.app.files import DetailsMemory
        from cepb_annotate.core.catalog import load_catalog
        from cepb_annotate.formats.images import encode_jpeg
        from cepb_annotate.core.model import Image, Instance, Run, SceneFile
        from cepb_annotate.session.session import Session

        self.catalog = load_catalog()
        pixels = np.full((H, W, 3), 185, np.uint8)
        pixels[::50, :] = 120
        pixels[:, ::50] = 120
        instances = tuple(
            Instance(uid=str(n), label=name, outline=((tuple((float(x), float(y)) for x, y in corners),),),
                     depth=depth, catalog_id=self.catalog.resolve(name).id)
            for n, (name, corners, depth) in enumerate(drawn, start=1)
        )
        if scene is None:  # else the scene file and photos the test gives
            scene = SceneFile(runs=(Run(Image(1, "trial1.jpg", W, H), instances=instances, subset=subset),))
            photos = {1: encode_jpeg(pixels)}
        self.session = Session(scene, catalog=self.catalog, photos=photos)
        if selected is not None:
            self.session.select(selected)
        self.lock = threading.RLock()
        self.server = start_server("127.0.0.1", 0)
        self.app = AnnotateApp(self.server, self.session, catalog=self.catalog, lock=self.lock,
                               details=DetailsMemory(tmp / "details.json"))
        self.url = f"http://127.0.0.1:{self.server.get_port()}/"
        self.clients: dict[int, int] = {}

    def open(self, context: Any) -> Any:
        """A new tab on the app; remembers which viser client it is."""
        before = set(self.server.get_clients())
        page = bh.open_app(context, self.url)
        deadline = time.monotonic() + 10
        while not set(self.server.get_clients()) - before and time.monotonic() < deadline:
            time.sleep(0.1)
        self.clients[id(page)] = max(set(self.server.get_clients()) - before)
        time.sleep(1.0)  # the software-rendering notice comes a moment after the canvas
        bh.close_notices(page)
        return page

    def screen(self, page: Any, x: float, y: float) -> tuple[float, float]:
        """Where photo pixel (x, y) is on this page."""
        camera = bh.settled_camera(self.server, self.clients[id(page)])
        box = page.locator("canvas").first.bounding_box()
        return bh.pixel_to_screen(camera, self.app.drawer.frame.to_world([(x, y)])[0], box)

    def click(self, page: Any, x: float, y: float, *, modifier: str | None = None) -> None:
        version = self.session.version
        sx, sy = self.screen(page, x, y)
        if modifier:
            page.keyboard.down(modifier)
        page.mouse.click(sx, sy)
        if modifier:
            page.keyboard.up(modifier)
        self.wait(lambda: self.session.version != version)

    def wait(self, condition: Any, timeout_s: float = 10.0) -> None:
        wait_until(self.lock, condition, timeout_s)

    def occluded(self, page: Any, name: str, expect: str | None = None, timeout_s: float = 20.0) -> str | None:
        """The occluded column of one object in the page's objects table. With ``expect``:
        once it reads so (the page shows an edit a moment after the server has it), or
        the last value read after ``timeout_s``."""
        def read() -> str | None:
            return page.evaluate(
                """name => { for (const row of document.querySelectorAll('tr')) {
                       const cells = [...row.querySelectorAll('td')].map(c => c.innerText.trim());
                       if (cells.length === 6 && cells[1] === name) return cells[3]; }
                     return null; }""", name)

        value = read()
        deadline = time.monotonic() + timeout_s
        while expect is not None and value != expect and time.monotonic() < deadline:
            time.sleep(0.1)
            value = read()
        return value

    def shot(self, page: Any, name: str, *, keep_notices: bool = False) -> None:
        """Save a screenshot (a background tab renders no frames: bring it to the front first)."""
        page.bring_to_front()
        if not keep_notices:
            bh.close_notices(page)
        time.sleep(0.5)
        ARTIFACTS.mkdir(exist_ok=True)
        page.screenshot(path=str(ARTIFACTS / f"browser_{name}.png"))


    def stop(self) -> None:
        self.app.close()
        self.server.stop()


@pytest.fixture
def offline(browser: Any) -> Iterator[Any]:
    """A fresh browser context (no cookies or storage from another test); checked offline at the end."""
    ctx = bh.OfflineContext(browser)
    yield ctx
    ctx.close()
    assert ctx.external == [], "the page requested something outside 127.0.0.1"


@pytest.fixture
def start(tmp_path: Path, offline: Any) -> Iterator[Any]:
    """``start(*drawn, selected=uid)``: a server with those objects outlined, and a tab on it."""
    started: list[Env] = []

    def make(*drawn: Drawn, selected: str | None = None, subset: int | None = 1) -> tuple[Env, Any]:
        env = Env(tmp_path, drawn, selected=selected, subset=subset)
        started.append(env)
        return env, env.open(offline.context)

    yield make
    for env in started:
        env.stop()


def outline(env: Env, page: Any, find: str, points: list[tuple[int, int]]) -> None:
    """Pick an object by typing in the filter, click its points, close on the first one."""
    box = bh.gui_input(page, "Find object")
    box.fill("")
    box.fill(find)
    env.wait(lambda: env.session.draft == ())
    for x, y in points:
        env.click(page, x, y)
    env.click(page, *points[0])
    env.wait(lambda: env.session.draft is None)


def test_page_opens_with_the_photo_and_the_panel(start: Any) -> None:
    env, page = start()
    bh.wait_for_text(page, "Start here: choose the object on top of the pile")
    assert page.evaluate("() => window.__viserMutable.nodeRefFromName['/photo'] != null")
    env.shot(page, "01_open")


def test_four_clicks_outline_an_object_listed_with_its_numbers(start: Any) -> None:
    env, page = start()
    outline(env, page, "tomato", FIRST)
    bh.wait_for_text(page, SOUP)
    assert env.occluded(page, SOUP, "0 %") == "0 %"
    assert [i.label for i in env.session.run.instances] == [SOUP]
    (ring,) = env.session.run.instances[0].outline[0]
    assert np.allclose(ring, FIRST, atol=3.0)  # clicks land within a few photo pixels
    env.shot(page, "02_first_outline")


def test_second_overlapping_outline_goes_behind_and_is_occluded(start: Any) -> None:
    env, page = start((SOUP, FIRST, 1))
    bh.wait_for_text(page, SOUP)
    outline(env, page, "banana", SECOND)
    # New objects go behind the others: the banana is a quarter under the soup can.
    bh.wait_for_text(page, BANANA)
    env.wait(lambda: len(env.session.run.instances) == 2)
    assert env.session.run.instance("2").depth > env.session.run.instance("1").depth
    assert env.occluded(page, BANANA, "20 %") == "20 %"  # 200 x 200 of 500 x 400
    assert env.occluded(page, SOUP, "0 %") == "0 %"
    env.shot(page, "03_second_outline")


def test_reordering_depth_flips_the_order_and_the_first_objects_fraction(start: Any) -> None:
    env, page = start((SOUP, FIRST, 1), (BANANA, SECOND, 2), selected="2")
    bh.wait_for_text(page, BANANA)
    assert env.occluded(page, SOUP, "0 %") == "0 %"
    page.get_by_role("tab", name="Depth").click()
    page.get_by_role("button", name="Front").click()  # moves the selected object, the banana
    env.wait(lambda: env.session.run.instance("2").depth == 1)
    page.wait_for_function(
        "() => { const t = document.body.innerText; return t.indexOf('Plastic banana') < t.indexOf('Tomato Soup can'); }")
    page.get_by_role("tab", name="Annotate").click()
    page.wait_for_function("() => document.body.innerText.includes('20 %')")
    assert env.occluded(page, SOUP, "20 %") == "20 %"  # 200 x 200 of 500 x 400
    assert env.occluded(page, BANANA, "0 %") == "0 %"
    env.shot(page, "04_depth_flipped")


def test_dragging_a_vertex_changes_the_numbers_live(start: Any) -> None:
    env, page = start((SOUP, FIRST, 2), (BANANA, SECOND, 1))
    page.wait_for_function("() => document.body.innerText.includes('20 %')")
    env.click(page, 500, 400)  # inside the soup can only: select it
    assert env.session.selected_instance.label == SOUP
    sx, sy = env.screen(page, 800, 700)
    tx, ty = env.screen(page, 1000, 900)
    page.mouse.move(sx, sy)
    page.mouse.down()
    page.mouse.move(tx, ty, steps=10)
    page.mouse.up()
    env.wait(lambda: env.session.run.instance("1").outline[0][0][2][0] > 950)
    corner = env.session.run.instance("1").outline[0][0][2]
    assert np.allclose(corner, (1000, 900), atol=6.0)
    page.wait_for_function("() => !document.body.innerText.includes('20 %')")
    assert env.occluded(page, SOUP) != "20 %"
    assert env.session.can_undo
    env.shot(page, "05_dragged")


def test_shift_click_inserts_and_alt_click_deletes_a_vertex_in_the_browser(start: Any) -> None:
    env, page = start((SOUP, FIRST, 1), selected="1")
    bh.wait_for_text(page, SOUP)

    def ring() -> tuple[tuple[float, float], ...]:
        return env.session.run.instance("1").outline[0][0]

    assert env.session.selected == "1" and len(ring()) == 4
    env.click(page, 550, 300, modifier="Shift")  # the middle of the top edge
    env.wait(lambda: len(ring()) == 5)
    assert np.allclose(ring()[1], (550, 300), atol=3.0)
    env.click(page, *ring()[1], modifier="Alt")
    env.wait(lambda: len(ring()) == 4)
    env.shot(page, "05b_vertex_inserted_and_deleted")


def test_uploading_a_cvat_export_shows_its_objects(start: Any) -> None:
    env, page = start()
    path = external("a0v1_street_image_instances_default.json")
    page.get_by_role("tab", name="Files").click()
    page.locator("input[type=file]").first.set_input_files(
        files=[{"name": path.name, "mimeType": "application/json", "buffer": path.read_bytes()}])
    # The starting trial was untouched: the import takes its place.
    env.wait(lambda: len(env.session.scene_file.runs) == 1 and env.session.run.image.file_name != "trial1.jpg")
    bh.wait_for_text(page, "Opened " + path.name)
    page.get_by_role("tab", name="Annotate").click()
    page.wait_for_function("() => document.body.innerText.includes('person (not in the catalog)')")
    assert len(env.session.run.instances) == 16
    assert env.session.draft is None  # opening a file starts no outline by itself
    env.shot(page, "06_cvat_upload", keep_notices=True)


def test_downloading_the_bundle_refuses_gaps_then_validates(start: Any) -> None:
    from cepb_annotate.submission.bundle import validate_submission
    from cepb_annotate.core.model import REQUIRED_SUBMISSION_FIELDS

    env, page = start((SOUP, FIRST, 1), (BANANA, SECOND, 2))
    page.get_by_role("tab", name="Files").click()
    page.get_by_role("button", name="Submission bundle: 12 things missing").click()
    bh.wait_for_text(page, "Bundle not ready")
    env.shot(page, "07_bundle_refused", keep_notices=True)
    bh.close_notices(page)
    with env.lock:
        for key in REQUIRED_SUBMISSION_FIELDS:
            env.session.set_detail(key, "https://example.org/video.mp4" if key == "video" else f"our {key}")
        env.session.set_stage("clutter")
        for inst in env.session.run.instances:
            env.session.set_outcome(inst.uid, "placed")
        env.app.refresh()
    with page.expect_download() as download:
        page.get_by_role("button", name="Download submission bundle").click()
    data = Path(download.value.path()).read_bytes()
    with zipfile.ZipFile(io.BytesIO(data)) as zf:
        names = zf.namelist()
        submission = json.loads(zf.read("submission.json"))
    validate_submission(submission)
    assert "trial1.jpg" in names and "scene.json" in names
    assert submission["system"]["robot_model"] == "our robot_model"
    env.shot(page, "08_bundle_downloaded")


def test_two_tabs_show_and_edit_the_same_session(start: Any, offline: Any) -> None:
    env, page = start((SOUP, FIRST, 2), (BANANA, SECOND, 1))
    other = env.open(offline.context)
    other.get_by_role("tab", name="Annotate").click()
    page.get_by_role("tab", name="Annotate").click()
    bh.wait_for_text(other, BANANA)
    assert env.occluded(other, SOUP, "20 %") == env.occluded(page, SOUP, "20 %") == "20 %"
    outline(env, other, "scissors", [(1200, 200), (1500, 200), (1500, 450), (1200, 450)])
    bh.wait_for_text(page, "Scissors")  # drawn in the second tab, listed in the first
    env.shot(page, "09_first_tab_sees_second")
    env.shot(other, "09_second_tab")
    other.close()


def test_a_failing_autosave_is_shown_in_the_page_and_cleared_when_it_works_again(start: Any, tmp_path: Path) -> None:
    from cepb_annotate.commands.serve import saving_problem_listener
    from cepb_annotate.session.autosave import Autosaver, SessionWriter

    env, page = start((SOUP, FIRST, 1))
    writer = SessionWriter(tmp_path / "work.session.json")
    real_write = writer.write
    broken = threading.Event()
    broken.set()

    def write(captured: Any) -> Path:
        if broken.is_set():
            raise OSError(28, "No space left on device")
        return real_write(captured)

    writer.write = write  # type: ignore[method-assign]
    env.session.writer = writer
    saver = Autosaver(env.session, env.lock, interval=0.1,
                      on_problem=saving_problem_listener(env.app, env.session)).start()
    try:
        bh.wait_for_text(page, "Your work is NOT being saved")
        bh.wait_for_text(page, "No space left on device")
        assert saver.alive and env.session.dirty
        env.shot(page, "autosave_failing", keep_notices=True)
        broken.clear()
        env.wait(lambda: not env.session.dirty)
        page.wait_for_function("() => !document.body.innerText.includes('Your work is NOT being saved')")
    finally:
        saver.stop()


def test_two_tabs_each_keep_their_own_object_outline_and_selection(start: Any, offline: Any) -> None:
    env, page = start((SOUP, FIRST, 2), (BANANA, SECOND, 1))
    other = env.open(offline.context)
    a, b = (env.app.tabs[env.clients[id(p)]] for p in (page, other))
    mug = env.catalog.resolve("mug").id
    soup = env.catalog.resolve(SOUP).id
    bh.gui_input(page, "Find object").fill("tomato")
    env.wait(lambda: a.cursor.draft_object == soup)
    bh.gui_input(other, "Find object").fill("mug")
    env.wait(lambda: b.cursor.draft_object == mug)
    bh.wait_for_text(page, f"Outlining {SOUP}")
    bh.wait_for_text(other, "Outlining Mug")
    assert "Outlining Mug" not in page.inner_text("body")
    assert bh.gui_input(page, "Find object").input_value() == "tomato"  # each tab keeps what it typed
    page.get_by_role("button", name="Add hidden object").click()
    env.wait(lambda: len(env.session.run.instances) == 3)
    assert env.session.run.instances[-1].label == SOUP and env.session.run.instances[-1].hidden
    # The edit in the first tab shows in the second at once: its objects table lists the new soup can.
    other.wait_for_function("n => [...document.querySelectorAll('tr')].filter(r => r.innerText.includes(n)).length === 2",
                            arg=SOUP)
    # The first tab draws an outline: its points are on its page only, and the second's outline stays its own.
    bh.gui_input(page, "Find object").fill("banana")
    env.wait(lambda: a.cursor.draft == () and a.cursor.draft_object == env.catalog.resolve(BANANA).id)
    for x, y in [(1200, 150), (1500, 150)]:
        env.click(page, x, y)
    env.wait(lambda: a.cursor.draft is not None and len(a.cursor.draft) == 2)
    page.wait_for_function("() => window.__viserMutable.nodeRefFromName['/draft/points'] != null")
    assert b.cursor.draft == () and b.cursor.draft_object == mug
    assert other.evaluate("() => window.__viserMutable.nodeRefFromName['/draft/points'] == null")
    env.shot(page, "10_first_tab_draws")
    env.shot(other, "10_second_tab_sees_no_draft")
    # The second tab stops its (empty) Mug outline and selects the banana (a click inside it
    # only): the first tab's outline and empty selection stay as they are.
    other.evaluate("() => document.activeElement && document.activeElement.blur()")
    other.keyboard.press("Escape")
    env.wait(lambda: b.cursor.draft is None)
    env.click(other, 1000, 850)
    env.wait(lambda: b.cursor.selected == "2")
    assert a.cursor.selected is None and a.cursor.draft is not None and len(a.cursor.draft) == 2
    other.wait_for_function("() => window.__viserMutable.nodeRefFromName['/handles'] != null")
    assert page.evaluate("() => window.__viserMutable.nodeRefFromName['/handles'] == null")
    bh.wait_for_text(page, "Nothing selected")
    assert "Nothing selected" not in other.inner_text("body")
    # Its row in the objects table is marked in the second tab only.
    other.wait_for_function("() => getComputedStyle(document.querySelector(\"tr[data-uid='2']\")).fontWeight === '700'")
    assert page.evaluate("() => getComputedStyle(document.querySelector(\"tr[data-uid='2']\")).fontWeight") != "700"
    env.shot(other, "10_second_tab_selects")
    other.close()
