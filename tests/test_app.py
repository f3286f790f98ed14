"""The browser app without a browser: pixel mapping, panel text, files, the fill picture,
and the event glue driven by fake viser events on a real (headless) viser server."""

from __future__ import annotations

import contextlib
import dataclasses
import json
import logging
import re
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterator

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from cepb_annotate.app import files as app_files

from cepb_annotate.view import text as app_text
from cepb_annotate.app.canvas import MAX_TEXTURE_SIDE, PhotoFrame, display_pixels
from cepb_annotate.app.draw import fill_picture
from cepb_annotate.core.catalog import load_catalog
from cepb_annotate.core.errors import CepbError, FormatError
from cepb_annotate.core.model import REQUIRED_SUBMISSION_FIELDS, Image, Instance, Run, SceneFile, SubmissionDetails

CATALOG = load_catalog()


# --- the photo in the world ---------------------------------------------------------------


@given(st.integers(1, 8000), st.integers(1, 8000), st.floats(0, 1), st.floats(0, 1))
def test_pixels_go_to_the_world_and_back(w: int, h: int, fx: float, fy: float) -> None:
    frame = PhotoFrame(w, h)
    x, y = fx * w, fy * h
    wx, wy, wz = frame.to_world([(x, y)])[0]
    assert wz == 0.0
    assert frame.to_pixel(wx, wy) == pytest.approx((x, y), abs=1e-6 * max(w, h))


@given(st.floats(0, 4000), st.floats(0, 3000), st.floats(-0.3, 0.3), st.floats(-0.3, 0.3))
def test_a_click_ray_lands_on_the_pixel_it_points_at(x: float, y: float, dx: float, dy: float) -> None:
    frame = PhotoFrame(4000, 3000)
    target = frame.to_world([(x, y)])[0]
    camera = np.array([dx, dy, 8.0])
    assert frame.ray_to_pixel(camera, target - camera) == pytest.approx((x, y), abs=1e-6)
    # A dragged point is reported on a camera-facing plane above the photo: cast back.
    lifted = camera + 0.9 * (target - camera)
    assert frame.drag_to_pixel(camera, lifted) == pytest.approx((x, y), abs=1e-6)


@pytest.mark.parametrize("direction", [(0.0, 0.0, 1.0), (1.0, 0.0, 0.0)], ids=["away", "parallel"])
def test_a_ray_that_misses_the_photo_plane_gives_no_pixel(direction: tuple[float, float, float]) -> None:
    assert PhotoFrame(100, 100).ray_to_pixel((0.0, 0.0, 5.0), direction) is None


@dataclass
class Camera:
    aspect: float
    position: tuple[float, float, float] = (1.0, 1.0, 1.0)
    look_at: tuple[float, float, float] = (0.0, 0.0, 0.0)
    up_direction: tuple[float, float, float] = (0.0, 0.0, 1.0)
    fov: float = 1.0
    near: float = 0.0
    far: float = 0.0
    image_height: int = 800


@pytest.mark.parametrize("w,h,aspect", [(4000, 3000, 1.6), (450, 60, 1.2), (720, 1280, 1.6), (1000, 1000, 0.5)],
                         ids=["landscape", "strip", "portrait", "narrow-view"])
def test_fit_shows_the_whole_photo(w: int, h: int, aspect: float) -> None:
    frame, cam = PhotoFrame(w, h), Camera(aspect)
    frame.fit(cam)
    visible_h = 2 * cam.position[2] * np.tan(cam.fov / 2)
    assert cam.look_at == (0.0, 0.0, 0.0) and cam.up_direction == (0.0, 1.0, 0.0)
    assert h / frame.scale <= visible_h and w / frame.scale <= visible_h * aspect
    assert max(h / frame.scale / visible_h, w / frame.scale / (visible_h * aspect)) > 0.9  # and fills it


def test_a_large_photo_is_shown_downscaled_but_measured_in_full_pixels() -> None:
    pixels = np.zeros((3000, 5000, 3), np.uint8)
    shown = display_pixels(pixels)
    assert max(shown.shape[:2]) == MAX_TEXTURE_SIDE
    frame = PhotoFrame(5000, 3000)
    assert frame.to_pixel(*frame.to_world([(4999.0, 2999.0)])[0][:2]) == pytest.approx((4999.0, 2999.0))


# --- panel text -------------------------------------------------------------------------


def test_the_object_list_puts_the_runs_subset_first_with_difficulties() -> None:
    choices = app_text.object_choices(CATALOG, 2)
    labels = list(choices)
    assert [choices[label] for label in labels[:10]] == [o.id for o in CATALOG.subset(2)]
    assert labels[0].startswith(f"{CATALOG.subset(2)[0].name} · id {CATALOG.subset(2)[0].id} ") and " · d " in labels[0]
    assert "· subset 1" in labels[10]
    assert len(choices) == len(CATALOG.scorable)


@pytest.mark.parametrize("text,expected", [
    ("tomato", ["Tomato Soup can"]),
    ("#12", None),
    ("highlighters", ["Stabilo OHPen"]),  # an alias finds its object
    ("", "all"),
], ids=["name", "id", "alias", "empty"])
def test_the_filter_finds_names_ids_and_aliases(text: str, expected: Any) -> None:
    choices = app_text.object_choices(CATALOG, None)
    found = app_text.filter_choices(choices, text, CATALOG)
    if expected == "all":
        assert found == tuple(choices)
    elif expected is None:
        assert [choices[f] for f in found] == [12]
    else:
        assert [CATALOG.get(choices[f]).name for f in found] == expected


def _session(instances: tuple[Instance, ...] = (), file_name: str = "t.jpg") -> Any:
    from cepb_annotate.session.session import Session

    run = Run(Image(1, file_name, 400, 300), instances=instances, subset=1)
    return Session(SceneFile(runs=(run,)), catalog=CATALOG)


SQUARE = (((10.0, 10.0), (110.0, 10.0), (110.0, 110.0), (10.0, 110.0)),)


def test_text_from_files_is_escaped_in_every_panel() -> None:
    s = _session((Instance("1", "<img src=x onerror=alert(1)>", (SQUARE,)),), file_name="<b>x</b>.jpg")
    s.select("1")
    assert "<img" not in app_text.selected_markdown(s) and "&lt;img" in app_text.selected_markdown(s)
    assert "<b>x</b>" not in app_text.trials_html(s.summary, 0)
    assert "&lt;b&gt;" in app_text.trials_html(s.summary, 0)
    assert "<img" not in app_text.status_markdown(s, CATALOG)


@pytest.mark.parametrize("points,expected", [
    (0, "click 3 more points"), (2, "click 1 more point."), (3, "click the first point"),
], ids=["empty", "two", "three"])
def test_the_status_line_says_what_the_next_click_does(points: int, expected: str) -> None:
    s = _session()
    s.begin_outline(3)
    for k in range(points):
        s.add_draft_point(10 + 50 * k, 10 + 7 * k)
    assert expected in app_text.status_markdown(s, CATALOG)
    assert "Tomato Soup can" in app_text.status_markdown(s, CATALOG)



def test_a_trial_with_nothing_outlined_says_where_to_start() -> None:
    fresh = app_text.status_markdown(_session(), CATALOG)
    assert "Start here" in fresh and "Open the outlined example" in fresh
    assert "Start here" not in app_text.status_markdown(_session((Instance("1", "Mug", (SQUARE,)),)), CATALOG)

def test_trial_options_name_each_trial_and_come_back_to_its_index() -> None:
    s = _session()
    s.add_run(Image(7, "second.jpg", 10, 10))
    options = app_text.trial_options(s)
    assert options == ("1: t.jpg", "2: second.jpg")
    assert [app_text.trial_index(o) for o in options] == [0, 1]


def test_subset_options_round_trip() -> None:
    assert [app_text.subset_from_option(app_text.subset_option(k)) for k in (None, 1, 4, "full")] == [None, 1, 4, "full"]


def test_details_text_lists_what_a_submission_still_needs() -> None:
    untimed = SceneFile(runs=(Run(Image(1, "a.jpg", 10, 10)),))
    timed = SceneFile(runs=(Run(Image(1, "a.jpg", 10, 10), elapsed_s=300.0),))
    assert "robot model" in app_text.details_markdown(untimed)
    required = dict.fromkeys(REQUIRED_SUBMISSION_FIELDS, "x")
    text = app_text.details_markdown(dataclasses.replace(timed, details=SubmissionDetails(required)))
    assert "time vision, time planning, time execution, time overall" in text and "timed" in text
    untimed_done = dataclasses.replace(untimed, details=SubmissionDetails(required))
    assert "All required details are filled in" in app_text.details_markdown(untimed_done)
    full = SubmissionDetails(dict.fromkeys(app_files.SUBMISSION_FIELDS, "x"))
    assert "All required details are filled in" in app_text.details_markdown(dataclasses.replace(timed, details=full))



def test_the_run_tab_says_which_objects_have_no_outcome_yet() -> None:
    mug = Instance("1", "Mug", ((((0, 0), (9, 0), (9, 9)),),), depth=1)
    clamp = Instance("2", "Small Clamp", ((((0, 0), (5, 0), (5, 5)),),), depth=2)
    run = Run(Image(1, "a.jpg", 10, 10), instances=(mug, clamp))
    none_yet = app_text.outcomes_markdown(run)
    assert "No outcome recorded yet" in none_yet
    # It points at what the panel shows: the rows' lists and the keys (no Outcome field exists).
    assert "row's list" in none_yet and "**P** placed" in none_yet and "**Outcome** below" not in none_yet
    partly = dataclasses.replace(run, outcomes={"1": "placed"})
    assert app_text.outcomes_markdown(partly) == (
        "Outcomes recorded for 1 of 2 objects (1 placed). Not attempted (nothing recorded): #2 Small Clamp.")
    assert app_text.outcomes_markdown(Run(Image(1, "a.jpg", 10, 10))) == ""

# --- files ----------------------------------------------------------------------------------


@pytest.mark.parametrize("head,photo", [
    (b"\xff\xd8\xff\xe0", True), (b"\x89PNG\r\n\x1a\n", True), (b"RIFF\0\0\0\0WEBP", True),
    (b"RIFF\0\0\0\0WAVE", False), (b"{\"images\": []}", False), (b"PK\x03\x04", False), (b"<annotations>", False),
], ids=["jpeg", "png", "webp", "wav", "json", "zip", "xml"])
def test_photos_are_told_apart_by_content(head: bytes, photo: bool) -> None:
    assert app_files.looks_like_photo(head + b"\0" * 16) is photo


def test_uploads_over_the_limit_or_empty_are_refused(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(app_files, "MAX_UPLOAD_BYTES", 10)
    with pytest.raises(FormatError, match=r"big\.zip: the upload is 0 MB, more than the limit of 0 MB"):
        app_files.check_upload("big.zip", b"x" * 11)
    with pytest.raises(FormatError, match="the upload is empty"):
        app_files.check_upload("e.json", b"")


@pytest.mark.parametrize("text,expected", [("", None), (" 412 ", 412.0), ("12.5s", 12.5), ("0", 0.0), ("1:35", 95.0)],
                         ids=["empty", "spaces", "suffix", "zero", "stopwatch"])
def test_elapsed_time_text(text: str, expected: float | None) -> None:
    assert app_files.parse_seconds(text) == expected


@pytest.mark.parametrize("text,message", [
    ("abc", "a number of seconds (95, 95 s, 1:35 or 1 min 35 s), got 'abc'"), ("-3", ">= 0, got '-3'"), ("inf", ">= 0, got 'inf'"),
], ids=["words", "negative", "infinite"])
def test_bad_elapsed_times_say_why(text: str, message: str) -> None:
    with pytest.raises(CepbError, match=re.escape(message)):
        app_files.parse_seconds(text)
    assert app_files.parse_seconds_or_none(text) is None


def test_a_detail_field_keeps_a_time_as_typed_when_it_reads_as_the_stored_value() -> None:
    from cepb_annotate.app.panels import _as_text, _same_number

    assert _same_number("6:52", 412.0) and _same_number("20 s", 20.0) and _same_number("12", 12.0)
    assert not _same_number("6:53", 412.0) and not _same_number("UR5", 412.0) and not _same_number("x", "x")
    assert _as_text(412.0) == "412" and _as_text(12.5) == "12.5" and _as_text("UR5e") == "UR5e"


def test_details_are_remembered_and_fill_only_empty_fields(tmp_path: Path) -> None:
    memory = app_files.DetailsMemory(tmp_path / "cfg" / "details.json")
    memory.remember(SubmissionDetails({"team": "Lab A", "robot_model": "UR5", "video": ""}))
    assert json.loads(memory.path.read_text()) == {"robot_model": "UR5", "team": "Lab A"}
    scene = SceneFile(details=SubmissionDetails({"team": "Lab B"}))
    filled = memory.fill(scene)
    assert filled.details.values == {"team": "Lab B", "robot_model": "UR5"}


@pytest.mark.parametrize("content", ["not json", "[1, 2]", '{"team": {"nested": 1}, "unknown": "x"}'],
                         ids=["garbage", "list", "wrong-types"])
def test_a_damaged_details_file_is_ignored(tmp_path: Path, content: str) -> None:
    path = tmp_path / "details.json"
    path.write_text(content)
    assert app_files.DetailsMemory(path).load() == {}


def test_the_photo_record_of_an_upload_has_its_upright_size() -> None:
    from cepb_annotate.formats.images import encode_png

    image = app_files.photo_image("dir/p.png", encode_png(np.zeros((30, 40, 3), np.uint8)), 5)
    assert (image.id, image.file_name, image.width, image.height) == (5, "p.png", 40, 30)


def test_an_upload_named_like_another_trials_photo_gets_its_own_file_name() -> None:
    from cepb_annotate.formats.images import encode_png

    data = encode_png(np.zeros((30, 40, 3), np.uint8))
    assert app_files.photo_image("image.jpg", data, 2, taken={"image.jpg"}).file_name == "image-2.jpg"
    assert app_files.photo_image("image.jpg", data, 3, taken={"image.jpg", "image-2.jpg"}).file_name == "image-3.jpg"


# --- the fill picture -------------------------------------------------------------------------


@dataclass
class Fill:
    uid: str
    color: tuple[int, int, int]
    opacity: float = 0.4


def test_the_front_object_colours_the_overlap_and_holes_stay_clear() -> None:
    back = (((0.0, 0.0), (60.0, 0.0), (60.0, 60.0), (0.0, 60.0)), ((20.0, 20.0), (40.0, 20.0), (40.0, 40.0), (20.0, 40.0)))
    front = (((50.0, 50.0), (90.0, 50.0), (90.0, 90.0), (50.0, 90.0)),)
    rgba = fill_picture([Fill("b", (255, 0, 0)), Fill("f", (0, 0, 255))], {"b": (back,), "f": (front,)}, 100, 100)
    # Hatched: on the stripes the object's scale colour, between them nothing (the photo shows).
    on, off = (10, 14), (10, 12)  # (x + y) % 6 < 2: a stripe
    assert tuple(rgba[on]) == (255, 0, 0, 204)  # back only: its colour, twice its fill opacity
    assert rgba[off][3] == 0
    assert rgba[30, 30, 3] == 0  # the hole
    assert tuple(rgba[55, 59, :3]) == (0, 0, 255)  # the overlap: the front object's colour...
    assert rgba[55, 59, 3] > rgba[70, 74, 3] == 204  # ...and more opaque than one layer
    assert rgba[95, 95, 3] == 0


def test_the_fill_picture_of_a_large_photo_is_capped() -> None:
    rgba = fill_picture([], {}, 6000, 4000, max_side=1000)
    assert rgba.shape == (667, 1000, 4)


# --- the event glue --------------------------------------------------------------------------


class OwnScene:
    """A fake tab's scene: the server's, with the tab's node names under ``/fake<id>``, so
    that two fake tabs' own nodes never replace each other (a real tab's nodes are on a
    scene of its own; two fake tabs adding ``/tab/selected`` to one scene made viser warn
    that a node replaced by the other tab's was removed again)."""

    def __init__(self, scene: Any, client_id: int) -> None:
        self._scene = scene
        self._prefix = f"/fake{client_id}"

    def __getattr__(self, name: str) -> Any:
        attr = getattr(self._scene, name)
        if not name.startswith("add_"):
            return attr
        return lambda node_name, *args, **kwargs: attr(f"{self._prefix}{node_name}", *args, **kwargs)


@dataclass
class FakeClient:
    """Stands in for a viser ClientHandle: a camera straight above the photo, notifications
    kept; its own widgets go on the server's, its scene nodes too, under a name of its own
    (see :meth:`of`)."""

    camera: Any
    client_id: int = 999
    notes: list[tuple[str, str]] = field(default_factory=list)
    gui: Any = None
    scene: Any = None

    @classmethod
    def of(cls, app: Any, camera: Any, client_id: int = 999) -> FakeClient:
        """A tab of ``app``'s server (its widgets and nodes are real, on ``server.gui`` / ``server.scene``)."""
        return cls(camera, client_id, gui=app.server.gui, scene=OwnScene(app.server.scene, client_id))

    def add_notification(self, title: str, body: str, **_: Any) -> Any:
        self.notes.append((title, body))
        return None


@dataclass
class Click:
    ray_origin: tuple[float, float, float]
    ray_direction: tuple[float, float, float]
    client: Any
    modifier: str | None = None


def wait_until(lock: Any, condition: Any, timeout_s: float = 20.0) -> None:
    """Poll ``condition`` under the app's ``lock`` until it holds (the app applies some edits
    from timers and callback threads); fail after ``timeout_s``."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        with lock:
            if condition():
                return
        time.sleep(0.05)
    raise AssertionError("the app did not react in time")


@contextlib.contextmanager
def running_app(session: Any, *, details: Path | None = None, camera_z: float | None = None) -> Iterator[Any]:
    """An ``AnnotateApp`` around ``session`` on a real viser server, with one fake tab
    (``.fake``) whose camera sees the whole photo (or stands at ``camera_z``); stopped on exit."""
    import threading

    from cepb_annotate.app.shell import AnnotateApp, start_server

    server = start_server("127.0.0.1", 0)
    a = AnnotateApp(server, session, catalog=CATALOG, lock=threading.RLock(),
                    details=app_files.DetailsMemory(details or Path("/nonexistent-cepb-test/details.json")))
    try:
        z = a.drawer.frame.fit_distance(1.6) if camera_z is None else camera_z
        a.fake = FakeClient.of(a, Camera(1.6, position=(0.0, 0.0, z), fov=float(np.deg2rad(20))))
        yield a
    finally:
        a.close()
        server.stop()


@pytest.fixture
def app() -> Iterator[Any]:
    with running_app(_session()) as a:
        yield a


def click(app: Any, x: float, y: float, handler: str = "on_click", client: Any = None) -> None:
    client = client if client is not None else app.fake
    cam = np.asarray(client.camera.position)
    target = app.drawer.frame.to_world([(x, y)])[0]
    app.guard(getattr(app.pointer, handler))(Click(tuple(cam), tuple(target - cam), client))


def tab(app: Any, client: Any = None) -> Any:
    """The app's tab of a fake client (default: ``app.fake``), its calls the session's next."""
    with app.lock:
        t = app.tab_of(client if client is not None else app.fake)
        app.session.use(t.cursor)
        return t


def test_clicks_draw_an_outline_and_closing_on_the_first_point_makes_the_object(app: Any) -> None:
    tab(app).choose(app_text.choice_label(app._choices, 3))
    for x, y in [(50, 50), (200, 50), (200, 150), (50, 150), (51, 51)]:
        click(app, x, y)
    (inst,) = app.session.run.instances
    assert inst.label == "Tomato Soup can" and app.session.draft is None
    assert np.allclose(inst.outline[0][0], [(50, 50), (200, 50), (200, 150), (50, 150)], atol=1e-6)
    assert app.session.selected == inst.uid
    assert "Tomato Soup can" in app.panels.objects_table.content


def test_shift_click_inserts_and_alt_click_deletes_a_vertex(app: Any) -> None:
    app.session.add_hidden(3)  # unrelated object: hit tests must skip it
    tab(app).choose(app_text.choice_label(app._choices, 8))
    for x, y in [(50, 50), (200, 50), (200, 150), (50, 150), (50, 50)]:
        click(app, x, y)
    uid = app.session.selected
    click(app, 120, 51, "on_shift_click")
    assert len(app.session.run.instance(uid).outline[0][0]) == 5
    click(app, 120, 50, "on_delete_click")
    assert len(app.session.run.instance(uid).outline[0][0]) == 4


def test_a_user_mistake_becomes_a_notification_and_changes_nothing(app: Any) -> None:
    version = app.session.version
    app.guard(lambda e: app.session.close_draft())(Click((0, 0, 1), (0, 0, -1), app.fake))
    assert app.fake.notes == [("Not possible", "no outline is being drawn: start one first")]
    assert app.session.version == version


def test_a_bug_in_a_callback_is_logged_and_shown(app: Any, caplog: pytest.LogCaptureFixture) -> None:
    def broken(event: Any) -> None:
        raise KeyError("boom")

    with caplog.at_level(logging.ERROR, logger="cepb_annotate.app.shell"):
        app.guard(broken)(Click((0, 0, 1), (0, 0, -1), app.fake))
    assert app.fake.notes[0][0] == "Internal error" and "KeyError" in app.fake.notes[0][1]
    assert "error in broken" in caplog.text


def test_widgets_set_by_the_app_do_not_trigger_edits(app: Any) -> None:
    version = app.session.version
    with app.lock:
        app.panels.elapsed.value = "42"  # as a redraw would: no session call may follow
        app.panels.stage.value = app.panels.stage.options[1]
    assert app.session.version == version and app.session.run.elapsed_s is None


def test_typed_text_goes_in_once_the_typing_pauses(app: Any, tmp_path: Path) -> None:
    import time

    app.details = app_files.DetailsMemory(tmp_path / "details.json")
    field_handle = app.panels.details["team"]
    event = Click((0, 0, 1), (0, 0, -1), app.fake)
    for text in ("L", "La", "Lab A"):
        field_handle.value = text  # as the browser would set it, then the update callback
        app._type_detail("team", field_handle, event)
    assert app.session.scene_file.details.get("team") is None  # still typing
    deadline = time.monotonic() + 5
    while not (tmp_path / "details.json").exists() and time.monotonic() < deadline:
        time.sleep(0.05)
    with app.lock:  # the typed text is applied under the app's lock, remembered within it
        assert app.session.scene_file.details.get("team") == "Lab A"
    assert json.loads((tmp_path / "details.json").read_text()) == {"team": "Lab A"}
    app.session.undo()  # one undo step for the word, not one per key
    assert app.session.scene_file.details.get("team") is None


def test_a_typed_fields_needed_mark_stays_until_its_typing_is_quiet(app: Any, monkeypatch: Any) -> None:
    """A label changed under the typing cursor re-renders the field, and a key pressed then
    could be lost: the field's "(needed)" goes once its typing has been quiet a while, and
    the chart, unchanged by a detail, is not sent again."""
    import time

    import cepb_annotate.app.shell as shell

    monkeypatch.setattr(shell, "LABEL_QUIET", 4.0)
    field_handle = app.panels.details["robot_model"]
    assert field_handle.label == "robot model (needed)"
    chart = app.panels.chart.data
    event = Click((0, 0, 1), (0, 0, -1), app.fake)
    typed_at = time.monotonic()
    for text in ("o", "ou", "our arm"):
        field_handle.value = text  # as the browser would set it, then the update callback
        app._type_detail("robot_model", field_handle, event)
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline:
        with app.lock:
            if app.session.scene_file.details.get("robot_model") == "our arm":
                # The value is in, the panels redrawn: the typed field keeps its label for now,
                # what the bundle needs already says it has the field.
                assert field_handle.label == "robot model (needed)" or time.monotonic() - typed_at >= 4.0
                assert "robot model" not in app.panels.details_missing.content
                break
        time.sleep(0.02)
    else:
        raise AssertionError("the typed text never went in")
    assert app.panels.chart.data is chart
    while field_handle.label != "robot model" and time.monotonic() < deadline:
        time.sleep(0.05)
    assert field_handle.label == "robot model"  # quiet now: the mark has gone by itself
    assert app.panels.details["robot_position"].label == "robot position (needed)"


def test_a_bad_elapsed_time_is_reported_once_typing_stops(app: Any) -> None:
    import time

    event = Click((0, 0, 1), (0, 0, -1), app.fake)
    app.panels.elapsed.value = "ten"
    app._after_typing("elapsed", event, lambda: app.session.set_elapsed(app_files.parse_seconds("ten")))
    deadline = time.monotonic() + 5
    while not app.fake.notes and time.monotonic() < deadline:
        time.sleep(0.05)
    assert app.fake.notes == [("Not possible", "the elapsed time is a number of seconds (95, 95 s, 1:35 or 1 min 35 s), got 'ten'")]


def test_a_photo_upload_completes_the_trial_waiting_for_it(app: Any) -> None:
    from cepb_annotate.formats.images import encode_png

    @dataclass
    class Upload:
        name: str
        content: bytes

    event = Click((0, 0, 1), (0, 0, -1), app.fake)
    with app.lock:  # the trial of the fixture has no photo: 400 x 300, "t.jpg"
        assert app.session.photo(1) is None
    wrong = Upload("t.jpg", encode_png(np.zeros((10, 10, 3), np.uint8)))
    with pytest.raises(FormatError, match=r"the photo is 10 x 10 px, but trial 't.jpg' records 400 x 300"):
        app_files.add_trial_photo(app, event, wrong)
    right = Upload("dir/t.jpg", encode_png(np.zeros((300, 400, 3), np.uint8)))
    app_files.add_trial_photo(app, event, right)
    assert app.session.photo(1) == right.content and len(app.session.scene_file.runs) == 1
    other = Upload("other.png", encode_png(np.zeros((20, 30, 3), np.uint8)))
    app_files.add_trial_photo(app, event, other)
    assert [r.image.file_name for r in app.session.scene_file.runs] == ["t.jpg", "other.png"]
    assert app.fake.notes[-2:] == [("Photo added", "to trial t.jpg (400 x 300 px)"), ("New trial", "other.png (30 x 20 px)")]


def test_a_photo_of_another_size_is_shown_with_a_warning(app: Any) -> None:
    from cepb_annotate.formats.images import encode_png

    with app.lock:
        app.session.set_photo(1, encode_png(np.zeros((30, 40, 3), np.uint8)))
        app.refresh()
    assert "the photo is 40 x 30 px but the trial records 400 x 300" in tab(app).widgets.status.content


def test_switching_trials_decodes_each_photo_once(app: Any, monkeypatch: pytest.MonkeyPatch) -> None:
    from cepb_annotate.app import draw as app_draw
    from cepb_annotate.formats.images import encode_png

    decoded = []
    real = app_draw.read_photo
    monkeypatch.setattr(app_draw, "read_photo", lambda data, **k: decoded.append(k["name"]) or real(data, **k))
    with app.lock:
        app.session.set_photo(1, encode_png(np.zeros((300, 400, 3), np.uint8)))
        app.session.add_run(Image(2, "b.png", 40, 30), encode_png(np.zeros((30, 40, 3), np.uint8)))
        for index in (0, 1, 0, 1):
            app.session.switch_run(index)
            app.refresh()
    assert sorted(decoded) == ["b.png", "t.jpg"]


def test_a_click_before_choosing_an_object_says_how_to_start(app: Any) -> None:
    click(app, 50, 50)
    assert app.session.run.instances == () and app.session.draft is None
    assert [title for title, _ in app.fake.notes] == ["No outline started"]


@pytest.mark.parametrize("typed, object_id", [("2", 2), ("#12", 12), ("mug", None)],
                         ids=["id-also-inside-other-ids", "hash-id", "name"])
def test_typing_an_exact_id_or_name_in_find_chooses_that_object(app: Any, typed: str, object_id: Any) -> None:
    expected = object_id if object_id is not None else CATALOG.match(typed).id
    tab(app).filter_objects(typed, choose=True)
    assert app.session.draft == () and app.session.draft_object == expected


def test_the_outlined_example_is_added_as_another_trial(app: Any) -> None:
    app_files.open_example(app, Click((0, 0, 1), (0, 0, -1), app.fake))
    runs = app.session.scene_file.runs
    assert len(runs) == 2 and app.session.current == 1
    assert len(runs[1].instances) == 10 and app.session.photo(runs[1].image.id) is not None
    assert app.fake.notes[-1][0] == "Outlined example added"


# --- the upload limit, while the upload arrives ----------------------------------------------------


def _deliver(app: Any, message: Any) -> None:
    """Hand a message from a tab to the server as its websocket would (every handler, in order)."""
    import asyncio

    asyncio.run(app.server.gui._websock_interface._handle_incoming_message(7, message))


def _upload_button(app: Any) -> str:
    return next(uuid for uuid, h in app.server.gui._gui_input_handle_from_uuid.items() if h is app.panels.upload)


@pytest.mark.parametrize("lie", [False, True], ids=["declared size", "received bytes (the size lied)"])
def test_an_upload_past_the_limit_is_dropped_while_it_arrives(app: Any, lie: bool) -> None:
    from viser import _messages

    app.upload_limit.limit = 1000
    refused: list[tuple[str, int]] = []
    app.upload_limit.refused = lambda client, name, size: refused.append((name, size))
    states = app.server.gui._current_file_upload_states
    button = _upload_button(app)
    _deliver(app, _messages.FileTransferStartUpload(button, "t1", "big.zip", "application/zip", part_count=10,
                                                    size_bytes=900 if lie else 5000))
    if not lie:
        assert refused == [("big.zip", 5000)] and "t1" not in states  # refused before a single byte arrived
    else:
        assert refused == [] and "t1" in states
        for k in range(3):
            _deliver(app, _messages.FileTransferPart(button, "t1", k, b"x" * 400))
        assert refused == [("big.zip", 1200)] and "t1" not in states  # dropped at the part that passed the limit
    _deliver(app, _messages.FileTransferPart(button, "t1", 5, b"x" * 400))  # later parts are ignored
    assert "t1" not in states and app.upload_limit.dropped == 1
    assert app.panels.upload.value is None or app.panels.upload.value.name != "big.zip"


def test_an_upload_under_the_limit_still_arrives(app: Any) -> None:
    from viser import _messages

    app.upload_limit.limit = 1000
    button = _upload_button(app)
    _deliver(app, _messages.FileTransferStartUpload(button, "t2", "small.json", "application/json", part_count=2,
                                                    size_bytes=800))
    for k in range(2):
        _deliver(app, _messages.FileTransferPart(button, "t2", k, b"y" * 400))
    assert app.panels.upload.value.name == "small.json" and app.upload_limit.dropped == 0


# --- two tabs: one scene, each its own selection, chosen object and outline -------------------------


def _second_tab(app: Any) -> Any:
    return FakeClient.of(app, Camera(1.6, position=app.fake.camera.position, fov=app.fake.camera.fov), client_id=998)


def _in(app: Any, client: Any, fn: Any) -> None:
    """Run ``fn`` as an event of ``client``'s tab (as the widgets' callbacks do)."""
    app.guard(lambda e: fn())(Click((0, 0, 1), (0, 0, -1), client))


def test_each_tab_has_its_own_chosen_object_and_adds_that_object(app: Any) -> None:
    other = _second_tab(app)
    a, b = tab(app), tab(app, other)
    _in(app, app.fake, lambda: a.filter_objects("tomato", choose=True))
    _in(app, other, lambda: b.filter_objects("mug", choose=True))
    assert "Outlining **Tomato Soup can**" in a.widgets.status.content
    assert "Outlining **Mug**" in b.widgets.status.content
    _in(app, app.fake, a.add_hidden)
    _in(app, other, b.add_hidden)
    _in(app, app.fake, lambda: (a.choose(app_text.choice_label(app._choices, 3)), a.add_hidden()))
    assert [i.label for i in app.session.run.instances] == ["Tomato Soup can", "Mug", "Tomato Soup can"]
    # One scene: both tabs' tables list every object; each tab marks its own selection.
    table = app.panels.objects_table.content
    assert all(f"<tr data-uid='{uid}'" in table for uid in "123") and "font-weight:bold" not in table
    with app.lock:
        with app.session.viewing(a.cursor) as s:
            assert s.selected_instance is not None and s.selected_instance.uid == "3"
        with app.session.viewing(b.cursor) as s:
            assert s.selected_instance is not None and s.selected_instance.label == "Mug"
    assert "tr[data-uid='3']" in a.widgets.marker.content and "tr[data-uid='2']" in b.widgets.marker.content


def test_the_selection_marker_escapes_the_uid() -> None:
    from cepb_annotate.view.scene import selection_style

    css = selection_style("x'],*{display:none}</style><script>")
    assert "<" not in css.removeprefix("<style>").removesuffix("</style>")
    assert css.count(r"[data-uid='x\27 \5d \2c \2a \7b display\3a none\7d ") == 2


def test_an_outline_drawn_in_one_tab_is_not_the_other_tabs(app: Any) -> None:
    other = _second_tab(app)
    a, b = tab(app), tab(app, other)
    _in(app, app.fake, lambda: a.choose(app_text.choice_label(app._choices, 3)))
    for x, y in [(50, 50), (200, 50), (200, 150)]:
        click(app, x, y)
    _in(app, other, lambda: b.choose(app_text.choice_label(app._choices, 8)))
    click(app, 300, 200, client=other)  # B's first point: B's outline, not a fourth point of A's
    with app.lock:
        with app.session.viewing(a.cursor) as s:
            assert s.draft is not None and len(s.draft) == 3 and s.draft_object == 3
        with app.session.viewing(b.cursor) as s:
            assert s.draft == ((300.0, 200.0),) and s.draft_object == 8
    assert "3 points" in a.widgets.status.content and "1 point;" in b.widgets.status.content
    click(app, 50, 150)
    click(app, 50.5, 50.5)  # A closes its outline on its first point
    (inst,) = app.session.run.instances
    assert inst.label == "Tomato Soup can" and inst.outline[0][0][0] == (50.0, 50.0)
    with app.lock, app.session.viewing(b.cursor) as s:
        assert s.draft == ((300.0, 200.0),) and s.selected is None  # B's state is untouched
    # A click in B (drawing its outline) adds to B's outline; A's selection stays A's.
    click(app, 350, 200, client=other)
    with app.lock, app.session.viewing(a.cursor) as s:
        assert s.selected == inst.uid and s.draft is None


def test_an_object_another_tab_deleted_is_no_longer_selected(app: Any) -> None:
    other = _second_tab(app)
    a, b = tab(app), tab(app, other)
    _in(app, app.fake, lambda: (a.choose(app_text.choice_label(app._choices, 3)), a.add_hidden()))
    uid = app.session.run.instances[0].uid
    _in(app, other, lambda: app.session.select(uid))
    _in(app, app.fake, a.delete_selected)
    assert app.session.run.instances == ()
    assert "Nothing selected" in b.widgets.selected.content and b.widgets.marker.content == ""
    _in(app, other, lambda: None)
    with app.lock, app.session.viewing(b.cursor) as s:
        assert s.selected is None


def test_an_outline_left_on_a_trial_another_tab_switched_from_comes_back_by_undo(app: Any) -> None:
    other = _second_tab(app)
    b = tab(app, other)
    _in(app, other, lambda: b.choose(app_text.choice_label(app._choices, 8)))
    click(app, 20, 20, client=other)
    click(app, 80, 20, client=other)
    app_files.open_example(app, Click((0, 0, 1), (0, 0, -1), app.fake))  # A: a new trial, shown to every tab
    assert app.session.current == 1
    with app.lock, app.session.viewing(b.cursor) as s:
        assert s.draft is None  # B's outline was on trial 1
    _in(app, other, lambda: app.session.switch_run(0))
    _in(app, other, lambda: app.session.undo())
    with app.lock, app.session.viewing(b.cursor) as s:
        assert s.draft == ((20.0, 20.0), (80.0, 20.0)) and s.draft_object == 8


def _press(app: Any, handle: Any, client: Any) -> None:
    """A click on (or a change of) a widget in ``client``'s tab, as its websocket delivers it."""
    for callback in list(handle._impl.update_cb):
        callback(Click((0, 0, 1), (0, 0, -1), client))


def test_the_stage_3_buttons_and_override_act_on_and_show_each_tabs_own_selection() -> None:
    from cepb_annotate.session.session import Session

    soup = Instance("1", "Tomato Soup can", (SQUARE,), depth=1, catalog_id=3)
    mug = Instance("2", "Mug", ((((200.0, 10.0), (300.0, 10.0), (300.0, 110.0)),),), depth=2, catalog_id=8)
    run = Run(Image(1, "t.jpg", 400, 300), instances=(soup, mug), subset=1, stage="sequential", sequence=(8, 3),
              sequence_overrides={"1": "the mug was stuck"})
    with running_app(Session(SceneFile(runs=(run,)), catalog=CATALOG)) as app:
        other = _second_tab(app)
        a, b = tab(app), tab(app, other)
        _in(app, app.fake, lambda: app.session.select("1"))
        _in(app, other, lambda: app.session.select("2"))
        assert a.widgets.sequence.override.value == "the mug was stuck" and b.widgets.sequence.override.value == ""
        assert not a.widgets.sequence.place_next.disabled and not b.widgets.sequence.place_next.disabled
        _press(app, b.widgets.sequence.place_next, other)  # B places its selection, the mug
        _press(app, a.widgets.sequence.place_next, app.fake)  # A its own, the soup can
        assert app.session.run.placed_order == ("2", "1")
        # A types an override for its soup can while B selects nothing: it goes to the soup can.
        a.widgets.sequence.override.value = "asked for"
        _press(app, a.widgets.sequence.override, app.fake)
        _in(app, other, lambda: app.session.select(None))
        wait_until(app.lock, lambda: app.session.run.sequence_overrides.get("1") == "asked for")
        assert "2" not in app.session.run.sequence_overrides
        assert b.widgets.sequence.place_next.disabled and b.widgets.sequence.override.disabled
        assert a.widgets.sequence.override.value == "asked for"


def test_a_scene_update_due_when_the_app_closes_never_reaches_the_stopped_server(app: Any) -> None:
    """A timer that fired while the app was being closed waited for the lock and then drew
    on a stopped server (viser warned of a message queued on a closed connection): closing
    stops every timer, and one already waiting for the lock does nothing once it has it."""
    from cepb_annotate.app import shell

    drawn_after: list[bool] = []
    app.draw_scene = lambda: drawn_after.append(True)
    with app.lock:
        app.session.add_hidden(3)
        app.refresh()  # the scene update is due SCENE_DELAY later, from a timer
        deadline = time.monotonic() + 5
        while app._scene_timer is not None and not app._scene_timer.finished.is_set() and time.monotonic() < deadline:
            time.sleep(0.01)  # the timer has fired: it now waits for the lock held here
        timer = app._scene_timer
        app.close()
    assert timer is not None
    timer.join(timeout=5)  # it gets the lock now, and finds the app closed
    assert not timer.is_alive() and drawn_after == []  # it ended without drawing
    assert app.later(shell.SCENE_DELAY, lambda: drawn_after.append(True)) is None  # none starts once closed


def test_without_a_vision_trial_the_vision_tab_says_where_to_add_one(app: Any) -> None:
    with app.lock:
        app.refresh(force=True)
        said = app.panels.vision.score.content
    assert said.startswith("No Vision trial in this scene file: add one in the **Phases** tab (**Add a trial**")
