"""Vision (Stage 1, phase 1) in the app without a browser: a Vision photo edited with the
outline tools, its IoU and pass/fail following every drag step, and the Vision tab."""

from __future__ import annotations

import asyncio
import dataclasses
import re
import threading
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from cepb_annotate.app import files as app_files
from cepb_annotate.core.catalog import load_catalog
from cepb_annotate.core.editing import EditError
from cepb_annotate.core.model import Image, Instance, Prediction, Run, SceneFile, VisionTrial, VisionView
from cepb_annotate.core.phases import score_phase_trial
from cepb_annotate.core.vision_photos import photo_run, with_photo_run
from cepb_annotate.formats.scene_file import read_scene_file
from cepb_annotate.session.session import Session
from cepb_annotate.view import vision as vision_view
from test_app import Camera, Click, FakeClient, running_app, tab

CATALOG = load_catalog()
SAMPLES = Path(__file__).resolve().parent.parent / "samples"
MUG = CATALOG.resolve("Mug")
W, H = 400, 300
# A square of 100 px with a fifth, collinear point in the middle of its bottom edge: not a
# box outline, so the IoU is the mask IoU; against the top three quarters it is exactly 0.75.
SQUARE = ((((100.0, 100.0), (200.0, 100.0), (200.0, 200.0), (150.0, 200.0), (100.0, 200.0)),),)
TOP = ((((100.0, 100.0), (200.0, 100.0), (200.0, 175.0), (100.0, 175.0)),),)


def _views(outline: Any = SQUARE) -> tuple[VisionView, ...]:
    labelled = Instance("1", "Mug", outline, catalog_id=MUG.id)
    return (
        VisionView(Image(11, "mug_upright.jpg", W, H), labelled, "upright",
                   Prediction("Mug", MUG.id, 0.9, region=TOP, index=0)),
        VisionView(Image(12, "mug_lying.jpg", W, H), None, "lying",
                   Prediction("Mug", MUG.id, 0.8, box=(100.0, 100.0, 100.0, 100.0), index=1)),
    )


def _scene(*, with_run: bool = False) -> SceneFile:
    runs = (Run(Image(1, "clutter.jpg", W, H), subset=1),) if with_run else ()
    return SceneFile(runs=runs, phase_trials=(VisionTrial(_views(), subset=1),))


# --- the rule: a Vision photo as a run, and back ------------------------------------------------


def test_a_photo_run_written_back_keeps_each_configuration_and_its_prediction() -> None:
    trial = VisionTrial(_views(), subset=1)
    run = photo_run(trial, 11)
    assert [i.uid for i in run.instances] == ["1"] and run.subset == 1
    moved = dataclasses.replace(run.instances[0], outline=TOP)
    back = with_photo_run(trial, dataclasses.replace(run, instances=(moved,)))
    assert back.views[0].instance is moved and back.views[0].prediction is trial.views[0].prediction
    assert back.views[0].configuration == "upright" and back.views[1] is trial.views[1]
    # deleting the outline leaves the configuration, unlabelled; a new outline labels it again
    emptied = with_photo_run(trial, dataclasses.replace(run, instances=()))
    assert emptied.views[0].instance is None and emptied.views[0].configuration == "upright"
    again = with_photo_run(emptied, dataclasses.replace(run, instances=(moved,)))
    assert again.views[0].instance is moved
    # a second outline on a photo whose configuration is labelled is refused
    with pytest.raises(EditError, match="each labelled already"):
        with_photo_run(trial, dataclasses.replace(run, instances=(run.instances[0], dataclasses.replace(moved, uid="2"))))


def test_editing_a_vision_photo_changes_its_trial_and_undo_brings_it_back() -> None:
    s = Session(_scene(with_run=True), catalog=CATALOG)
    s.show_vision(11)
    assert s.vision_photo == 11 and s.run.image.file_name == "mug_upright.jpg"
    s.move_vertex("1", 0, 0, 3, 150.0, 190.0, drag_id=1)
    s.move_vertex("1", 0, 0, 3, 150.0, 180.0, drag_id=1)  # one drag: one undo step
    view = s.scene_file.vision_trials[0].views[0]
    assert view.instance is not None and view.instance.outline[0][0][3] == (150.0, 180.0)
    assert s.scene_file.runs[0].instances == ()  # the clutter trial is untouched
    assert s.undo() and s.scene_file.vision_trials[0].views[0].instance.outline == SQUARE
    assert not s.undo()
    with pytest.raises(EditError, match="Vision photo"):
        s.set_outcome("1", "placed")
    s.switch_run(0)  # the trial list leaves the photo
    assert s.vision_photo is None and s.run.image.file_name == "clutter.jpg"


def test_a_new_outline_labels_the_configuration_that_has_none() -> None:
    s = Session(_scene(), catalog=CATALOG)
    s.show_vision(12)
    assert s.run.instances == ()
    s.begin_outline(MUG.id)
    for x, y in [(100, 100), (200, 100), (200, 200), (100, 200)]:
        s.add_draft_point(x, y)
    s.close_draft()
    view = s.scene_file.vision_trials[0].views[1]
    assert view.instance is not None and view.instance.catalog_id == MUG.id and view.configuration == "lying"
    s.begin_outline(MUG.id)
    for x, y in [(10, 10), (50, 10), (50, 50)]:
        s.add_draft_point(x, y)
    with pytest.raises(EditError, match="each labelled already"):
        s.close_draft()
    assert s.draft is not None and len(s.draft) == 3  # the draft is kept, nothing changed
    assert len([v for v in s.scene_file.vision_trials[0].views if v.image.id == 12]) == 1


# --- the app, driven by fake events ------------------------------------------------------------


@dataclass
class Drag:
    phase: str
    instance_index: int | None
    end_position: tuple[float, float, float]
    client: Any


@pytest.fixture
def app() -> Any:

    session = Session(_scene(), catalog=CATALOG)
    with running_app(session) as a:
        yield a


def _drag(app: Any, vertex: tuple[int, int, int], to: list[tuple[float, float]]) -> None:
    with app.lock:
        app.draw_scene()  # the handles of the selected outline
        index = tab(app).drawer.handle_map.index(vertex)
    phases = ["start"] + ["update"] * (len(to) - 2) + ["end"]
    for phase, (x, y) in zip(phases, to):
        world = tuple(float(v) for v in app.drawer.frame.to_world([(x, y)])[0])
        asyncio.run(app.pointer.on_drag(Drag(phase, index, world, app.fake)))


def _row(app: Any, attempt: int) -> list[str]:
    """The cells of one row of the Vision table."""
    for row in re.findall(r"<tr[^>]*>(.*?)</tr>", app.panels.vision.table.content):
        cells = [re.sub(r"<[^>]+>", "", c) for c in re.findall(r"<td[^>]*>(.*?)</td>", row)]
        if cells and cells[0] == str(attempt):
            return cells
    raise AssertionError(f"no row {attempt}")


def test_the_app_opens_a_vision_scene_on_its_first_photo_with_the_prediction_drawn(app: Any) -> None:
    s = app.session
    assert s.vision_photo == 11 and s.selected == "1"  # the labelled outline is selected: its handles show
    with app.lock:
        app.draw_scene()
    assert len(tab(app).drawer.handle_map) == 5
    assert app.vision._prediction.node.colors.tolist() == list(vision_view.PREDICTION_COLOR)
    assert _row(app, 1)[1:] == ["Mug", "upright", "0.750", "mask", "fail: IoU ≤ 0.75"]
    assert _row(app, 2)[1:] == ["(not labelled)", "lying", "—", "", "not labelled"]
    assert app.vision._label.text == "IoU 0.750 (mask) fail: IoU ≤ 0.75"
    assert "Score s<sub>I</sub> —" in app.panels.vision.score.content  # an unlabelled photo: no score


def test_the_iou_and_the_result_follow_a_vertex_drag_and_flip_just_past_the_threshold(app: Any) -> None:
    # The fifth point (150, 200) moved up by h cuts a triangle of 50 h off the square:
    # IoU = 7500 / (10000 - 50 h): 0.75 exactly at h = 0 (not detected: strictly greater is).
    steps = [(150.0, 200.0), (150.0, 199.0), (150.0, 198.0), (150.0, 196.0)]
    seen = []
    with app.lock:
        trial_before = app.session.scene_file.vision_trials[0]
    for k in range(2, len(steps) + 1):
        _drag(app, (0, 0, 3), steps[:k] if k == 2 else [steps[k - 2], steps[k - 1]])
        seen.append(_row(app, 1)[3:])
    expected = [7500 / (10000 - 50 * h) for h in (1, 2, 4)]
    assert [cells[0] for cells in seen] == [f"{v:.3f}" for v in expected]
    assert all(cells[2] == "pass" for cells in seen)
    # the numbers in the tab are those of the scoring rule on the edited trial
    report = score_phase_trial(app.session.scene_file.vision_trials[0], CATALOG)
    assert report.attempts[0].iou == pytest.approx(expected[-1]) and report.attempts[0].success
    assert app.session.scene_file.vision_trials[0] is not trial_before
    # back to the square by undo: exactly 0.75 again, not detected
    with app.lock:
        app._undo(app.fake)
        app._undo(app.fake)
        app._undo(app.fake)
        app.refresh()
    assert _row(app, 1)[3:] == ["0.750", "mask", "fail: IoU ≤ 0.75"]


def test_the_result_changes_during_a_drag_not_only_at_its_end(app: Any) -> None:
    with app.lock:
        app.draw_scene()
        index = tab(app).drawer.handle_map.index((0, 0, 3))
    world = [tuple(float(v) for v in app.drawer.frame.to_world([p])[0]) for p in [(150.0, 200.0), (150.0, 190.0)]]
    asyncio.run(app.pointer.on_drag(Drag("start", index, world[0], app.fake)))
    asyncio.run(app.pointer.on_drag(Drag("update", index, world[1], app.fake)))
    assert app.dragging
    assert _row(app, 1)[3:] == [f"{7500 / (10000 - 50 * 10):.3f}", "mask", "pass"]
    asyncio.run(app.pointer.on_drag(Drag("end", index, world[1], app.fake)))


def test_a_class_mismatch_fails_whatever_the_iou(app: Any) -> None:
    with app.lock:
        app.session.set_object("1", "Bowl")
        app.refresh()
    assert _row(app, 1)[3:] == ["—", "", "fail: wrong class (Mug)"]


def test_keys_and_rows_move_between_configurations(app: Any) -> None:
    with app.lock:
        app.vision.step(1)
        app.refresh()
    assert app.session.vision_photo == 12 and "mug&#95;lying.jpg" in app.panels.vision.shown.content
    with app.lock:
        app.draw_scene()
    assert app.vision._prediction.node is not None  # the box prediction of the unlabelled photo
    app.guard(lambda e: app.vision.step(1))(Click((0, 0, 1), (0, 0, -1), app.fake))
    assert app.fake.notes[-1][0] == "Not possible" and "last configuration" in app.fake.notes[-1][1]
    with app.lock:
        app.vision._row("go 11 ")
        app.refresh()
    assert app.session.vision_photo == 11


def test_the_sample_vision_trial_shows_the_numbers_score_prints() -> None:
    from cepb_annotate.app.shell import AnnotateApp, start_server

    scene = read_scene_file((SAMPLES / "vision_subset1.json").read_bytes())
    session = Session(scene, catalog=CATALOG)
    server = start_server("127.0.0.1", 0)
    try:
        a = AnnotateApp(server, session, catalog=CATALOG, lock=threading.RLock(),
                        details=app_files.DetailsMemory(Path("/nonexistent-cepb-test/details.json")))
        report = score_phase_trial(scene.vision_trials[0], CATALOG, scene.convention, scene.configurations)
        content = a.panels.vision.score.content
        assert f"{report.score:.2f}" in content and f"{report.max_score:.2f}" in content
        assert f"{report.timed_score:.2f}" in content
        assert f"detected {report.successes} of {len(report.attempts)}" in content
        for attempt in report.attempts:
            assert _row(a, attempt.attempt)[5] == vision_view.result_words(attempt)
        a.close()
    finally:
        server.stop()


@pytest.mark.parametrize("dash", [3.2, 1.0, 0.1, 7.0 / 3.0], ids=["sample", "pixel", "fine", "inexact"])
def test_the_prediction_is_dashed_along_its_outline_half_on_half_off(dash: float) -> None:
    # a mask's outline of one-pixel steps, and a box: the dashes cover half of each ring
    steps = tuple((float(x), float(y)) for k in range(20) for x, y in ((k, k), (k + 1, k)))
    ring = (*steps, (20.0, 20.0), (0.0, 20.0))
    for rings in ((ring,), vision_view.prediction_rings(Prediction("Mug", 10, box=(5.0, 5.0, 40.0, 30.0)))):
        segments = vision_view.dashed(rings, dash)
        total = sum(np.hypot(*np.diff(np.vstack([r, r[:1]]), axis=0).T).sum() for r in map(np.asarray, rings))
        drawn = np.hypot(*(segments[:, 1] - segments[:, 0]).T).sum()
        assert drawn == pytest.approx(total / 2, abs=2 * dash)


def test_the_assist_labels_a_vision_photo_in_one_click_and_enter_keeps_it() -> None:
    """A photo whose configuration has no outline: the object chosen, Assist on, one click
    on it and Enter; the proposal becomes the configuration's labelled instance and its IoU
    shows. (The sample's photos have no depth image: the scale is the assist's guess, so
    the outline is only checked to lie on the object.)"""
    from cepb_annotate.app.shell import AnnotateApp, start_server
    from cepb_annotate.core.model import filed_photos
    from cepb_annotate.core.outlines import outline_to_geometry
    from cepb_annotate.view import text as app_text

    scene = read_scene_file((SAMPLES / "vision_subset1.json").read_bytes())
    photos = {r.image.id: (SAMPLES / r.image.file_name).read_bytes() for r in filed_photos(scene)}
    session = Session(scene, catalog=CATALOG, photos=photos)
    server = start_server("127.0.0.1", 0)
    a = AnnotateApp(server, session, catalog=CATALOG, lock=threading.RLock(),
                    details=app_files.DetailsMemory(Path("/nonexistent-cepb-test/details.json")))
    try:
        a.fake = FakeClient.of(a, Camera(1.6, position=(0.0, 0.0, a.drawer.frame.fit_distance(1.6)), fov=float(np.deg2rad(20))))
        k = next(n for n, v in enumerate(scene.vision_trials[0].views) if v.image.file_name.endswith("03_upright.jpg"))
        truth = scene.vision_trials[0].views[k].instance
        with a.lock:
            a.vision.go(scene.vision_trials[0].views[k].image.id)
            session.delete_instance(truth.uid)
            a.refresh()
        assert _row(a, k + 1)[1:4] == ["(not labelled)", "upright", "—"]
        with a.lock:
            tab(a).choose(app_text.choice_label(a._choices, truth.catalog_id))
            a.assist.switch(tab(a))
        centre = outline_to_geometry(truth.outline).centroid
        cam = np.asarray(a.fake.camera.position)
        target = a.drawer.frame.to_world([(centre.x, centre.y)])[0]
        a.guard(a.pointer.on_click)(Click(tuple(cam), tuple(target - cam), a.fake))
        with a.lock:
            assert a.assist.accept(tab(a))
            a.refresh()
        view = session.scene_file.vision_trials[0].views[k]
        assert view.instance is not None and view.instance.catalog_id == truth.catalog_id
        assert outline_to_geometry(view.instance.outline).contains(centre)
        assert _row(a, k + 1)[1] == "Tomato Soup can" and _row(a, k + 1)[3] != "—"
        with a.lock:
            a._undo(a.fake)
            a.refresh()
        assert session.scene_file.vision_trials[0].views[k].instance is None  # one undo step
    finally:
        a.close()
        server.stop()


# --- predictions in ---------------------------------------------------------------------------


def _sample_trial_without_predictions() -> tuple[SceneFile, VisionTrial]:
    scene = read_scene_file((SAMPLES / "vision_subset1.json").read_bytes())
    bare = dataclasses.replace(scene.vision_trials[0], views=tuple(
        dataclasses.replace(v, prediction=None) for v in scene.vision_trials[0].views))
    return scene, bare


def test_loading_the_sample_predictions_matches_them_as_the_vision_command_does() -> None:
    from cepb_annotate.app.vision_panel import load_predictions, loaded_markdown

    scene, bare = _sample_trial_without_predictions()
    data = (SAMPLES / "vision_subset1_predictions.json").read_bytes()
    loaded = load_predictions(bare, data, name="vision_subset1_predictions.json", catalog=CATALOG)
    assert [v.prediction for v in loaded.trial.views] == [v.prediction for v in scene.vision_trials[0].views]
    report = score_phase_trial(loaded.trial, CATALOG, scene.convention, scene.configurations)
    assert (report.successes, len(report.attempts)) == (16, 20)
    assert loaded.read == len(__import__("json").loads(data)) and loaded.matched == 17 and loaded.other == 2
    text = loaded_markdown("<b>p</b>.json", loaded, unlabelled=0)
    assert "&lt;b&gt;" in text and "17 of 20 configurations" in text and "2 only one of another object" in text


@pytest.mark.parametrize("data,where", [
    (b'[{"image_id": 101, "category_id": 1, "bbox": [0, 0, 5], "score": 0.9}]', "p.json: [0].bbox"),
    (b'{"images": []}', "p.json"),
    (b"[1, 2", "p.json"),
], ids=["short-box", "not-results", "broken-json"])
def test_a_bad_predictions_file_is_a_located_error(data: bytes, where: str) -> None:
    from cepb_annotate.app.vision_panel import load_predictions
    from cepb_annotate.core.errors import FormatError

    _, bare = _sample_trial_without_predictions()
    with pytest.raises(FormatError) as e:
        load_predictions(bare, data, name="p.json", catalog=CATALOG)
    assert str(e.value).startswith(where) and "\n" not in str(e.value)


def test_a_minimum_score_leaves_the_weaker_predictions_out() -> None:
    from cepb_annotate.app.vision_panel import load_predictions, read_min_score

    _, bare = _sample_trial_without_predictions()
    data = (SAMPLES / "vision_subset1_predictions.json").read_bytes()
    everything = load_predictions(bare, data, name="p.json", catalog=CATALOG)
    strict = load_predictions(bare, data, name="p.json", catalog=CATALOG, min_score=read_min_score(" 0.95 "))
    assert strict.matched < everything.matched and any("below 0.95" in w for w in strict.warnings)
    assert read_min_score("") is None
    with pytest.raises(Exception, match="the minimum score is a number"):
        read_min_score("high")


def test_a_vision_outline_edit_survives_a_restart_with_its_photo_shown_and_its_undo(tmp_path: Path) -> None:
    path = tmp_path / "session.json"
    s = Session(_scene(), catalog=CATALOG, path=path)
    s.show_vision(11)
    s.move_vertex("1", 0, 0, 3, 150.0, 190.0, drag_id=1)
    s.save()
    back = Session.restore(path, catalog=CATALOG)
    assert back.scene_file.vision_trials[0].views[0].instance.outline[0][0][3] == (150.0, 190.0)
    assert back.vision_photo == 11 and back.run.image.file_name == "mug_upright.jpg"  # shown again
    assert back.history_labels["undo"] == "move a point of Mug"
    assert back.undo() and back.scene_file.vision_trials[0].views[0].instance.outline == SQUARE


@dataclass
class Upload:
    name: str
    content: bytes


@pytest.fixture
def sample_app() -> Any:
    """The app on the Vision sample with every prediction taken out (photos not needed)."""

    _, bare = _sample_trial_without_predictions()
    scene = read_scene_file((SAMPLES / "vision_subset1.json").read_bytes())
    session = Session(dataclasses.replace(scene, phase_trials=(bare,)), catalog=CATALOG)
    with running_app(session) as a:
        yield a


def test_an_uploaded_predictions_file_fills_the_tab_and_z_takes_it_back(sample_app: Any) -> None:
    a = sample_app
    event = Click((0, 0, 1), (0, 0, -1), a.fake)
    assert _row(a, 1)[3:] == ["—", "", "fail: no prediction"]
    with a.lock:
        a.draw_scene()
    assert a.vision._prediction.node is None  # nothing predicted yet: nothing drawn
    data = (SAMPLES / "vision_subset1_predictions.json").read_bytes()
    a.guard(lambda e: a.vision.upload(e, Upload("pred.json", data)), locked=False)(event)
    assert _row(a, 1)[3:] == ["0.900", "mask", "pass"] and _row(a, 19)[5] == "fail: wrong class (Bowl)"
    assert "detected 16 of 20" in a.panels.vision.score.content
    assert "**pred.json**" in a.panels.vision.messages.content and "17 of 20 configurations" in a.panels.vision.messages.content
    assert a.fake.notes[-1][0] == "Predictions from pred.json"
    with a.lock:
        a.draw_scene()
    assert a.vision._prediction.node is not None
    # one undo step of the phases: Z takes the predictions back, Y brings them again
    with a.lock:
        a._undo(a.fake)
        a.refresh()
    assert a.fake.notes[-1] == ("Undone", "predictions from pred.json (Vision trial 1) (Y redoes it)")
    assert _row(a, 1)[3:] == ["—", "", "fail: no prediction"]
    with a.lock:
        a._redo(a.fake)
        a.refresh()
    assert _row(a, 1)[3:] == ["0.900", "mask", "pass"]


def test_an_outline_edit_after_the_predictions_keeps_them_and_undo_keeps_both_apart(sample_app: Any) -> None:
    a = sample_app
    event = Click((0, 0, 1), (0, 0, -1), a.fake)
    data = (SAMPLES / "vision_subset1_predictions.json").read_bytes()
    a.guard(lambda e: a.vision.upload(e, Upload("pred.json", data)), locked=False)(event)
    s = a.session
    uid = s.run.instances[0].uid
    x, y = s.run.instances[0].outline[0][0][0]
    with a.lock:
        s.move_vertex(uid, 0, 0, 0, x - 80, y - 80, drag_id="d")
        a.refresh()
    moved = _row(a, 1)[3]
    assert moved != "0.900"
    with a.lock:
        a._undo(a.fake)  # the outline's step: the predictions stay
        a.refresh()
    assert _row(a, 1)[3:] == ["0.900", "mask", "pass"]
    assert s.scene_file.vision_trials[0].views[0].prediction is not None


@pytest.mark.parametrize("content,message", [
    (b'[{"image_id": 101, "category_id": 1, "bbox": [0, 0, 5], "score": 0.9}]', "p.json: [0].bbox: must be"),
    (b"", "p.json: the upload is empty"),
], ids=["short-box", "empty"])
def test_a_bad_predictions_upload_says_where_in_the_tab_and_changes_nothing(
        sample_app: Any, content: bytes, message: str) -> None:
    a = sample_app
    before = a.session.scene_file
    a.guard(lambda e: a.vision.upload(e, Upload("p.json", content)), locked=False)(Click((0, 0, 1), (0, 0, -1), a.fake))
    assert a.fake.notes[-1][0] == "Not possible" and a.fake.notes[-1][1].startswith(message)
    assert "was not loaded" in a.panels.vision.messages.content and message.split(":")[-1].strip() in a.panels.vision.messages.content
    assert a.session.scene_file is before


# --- a Vision trial made in the app -----------------------------------------------------------


def test_an_empty_vision_trial_gets_photos_outlines_and_configuration_names_in_the_app() -> None:
    """The Phases tab adds an empty Vision trial; the Vision tab adds a photo, which is then
    outlined and its configuration named; the table and the score follow, and Z takes the
    steps back one by one."""
    from cepb_annotate.app.shell import AnnotateApp, start_server
    from cepb_annotate.app.vision_panel import NOT_NAMED
    from cepb_annotate.formats.images import encode_png

    session = Session(SceneFile(runs=(Run(Image(1, "clutter.jpg", W, H), subset=1),)), catalog=CATALOG)
    server = start_server("127.0.0.1", 0)
    a = AnnotateApp(server, session, catalog=CATALOG, lock=threading.RLock(),
                    details=app_files.DetailsMemory(Path("/nonexistent-cepb-test/details.json")))
    try:
        a.fake = FakeClient.of(a, Camera(1.6, position=(0.0, 0.0, a.drawer.frame.fit_distance(1.6)), fov=float(np.deg2rad(20))))
        event = Click((0, 0, 1), (0, 0, -1), a.fake)
        with a.lock:
            index = session.phases.add_trial("vision", 1)
            a.refresh()
        assert "This Vision trial has no photo" in a.panels.vision.table.content
        photo = encode_png(np.full((H, W, 3), 90, np.uint8))
        a.guard(lambda e: a.vision.add_photo(e, Upload("mug_upright.png", photo)), locked=False)(event)
        assert session.vision_photo is not None and session.run.image.file_name == "mug_upright.png"
        assert session.photo(session.vision_photo) == photo and session.run.image.width == W
        assert _row(a, 1)[1:] == ["(not labelled)", "—", "—", "", "not labelled"]
        assert a.panels.vision.configuration.disabled  # nothing to name before the object is outlined
        # the same file name again is numbered, as a trial's photo is
        a.guard(lambda e: a.vision.add_photo(e, Upload("mug_upright.png", photo)), locked=False)(event)
        assert session.run.image.file_name == "mug_upright-2.png"
        with a.lock:
            a.vision.step(-1)
            tab(a).choose(next(label for label, i in a._choices.items() if i == MUG.id))
        for x, y in [(100, 100), (200, 100), (200, 200), (100, 200), (100, 100)]:
            cam = np.asarray(a.fake.camera.position)
            target = a.drawer.frame.to_world([(x, y)])[0]
            a.guard(a.pointer.on_click)(Click(tuple(cam), tuple(target - cam), a.fake))
        assert _row(a, 1)[1:3] == ["Mug", "—"] and not a.panels.vision.configuration.disabled
        with a.lock:
            a.vision.name_configuration("  upright ")
            a.refresh()
        assert session.scene_file.configurations.names[MUG.id] == ("upright",)
        assert _row(a, 1)[1:3] == ["Mug", "upright"] and a.panels.vision.configuration.value == "upright"
        with a.lock:
            session.phases.set_configurations(MUG.id, ("upright", "lying"))
            a.vision.set_configuration("lying")
            a.refresh()
        assert _row(a, 1)[2] == "lying" and a.panels.vision.configuration.options == (NOT_NAMED, "upright", "lying")
        with pytest.raises(EditError, match="not a configuration of Mug"):
            session.phases.set_view_configuration(index, session.vision_photo, "sideways")
        with a.lock:
            a._undo(a.fake)  # the photo's configuration back to "upright"
            a.refresh()
        assert _row(a, 1)[2] == "upright"
        report = score_phase_trial(session.scene_file.phase_trials[index], CATALOG)
        assert len(report.attempts) == 2 and report.attempts[0].cause == "no_prediction"
    finally:
        a.close()
        server.stop()


def test_undoing_an_added_photo_takes_it_out_of_the_trial() -> None:
    s = Session(SceneFile(), catalog=CATALOG)
    index = s.phases.add_trial("vision", 1)
    image_id = s.add_vision_photo(index, Image(1, "a.jpg", W, H), b"photo")
    assert s.vision_photo == image_id and [v.image.file_name for v in s.scene_file.phase_trials[index].views] == ["a.jpg"]
    with pytest.raises(EditError, match=r"named 'a\.jpg' already"):
        s.phases.add_photo(index, VisionView(Image(99, "a.jpg", W, H)))
    assert s.undo() and s.scene_file.phase_trials[index].views == ()
    assert s.vision_photo is None
    assert s.redo() and s.scene_file.phase_trials[index].views[0].image.id == image_id


def test_with_final_trials_too_the_run_tab_says_a_vision_photo_is_shown_and_leads_back() -> None:
    from cepb_annotate.app.panels import VISION_SHOWN
    from cepb_annotate.app.shell import AnnotateApp, start_server

    session = Session(_scene(with_run=True), catalog=CATALOG)
    server = start_server("127.0.0.1", 0)
    a = AnnotateApp(server, session, catalog=CATALOG, lock=threading.RLock(),
                    details=app_files.DetailsMemory(Path("/nonexistent-cepb-test/details.json")))
    try:
        assert session.vision_photo is None and a.panels.trial.value == "1: clutter.jpg"  # the final trial first
        with a.lock:
            a.vision.step(1)
            a.refresh()
        assert session.vision_photo == 11
        assert a.panels.trial.value == VISION_SHOWN and a.panels.trial.options == (VISION_SHOWN, "1: clutter.jpg")
        assert a.panels.stage.disabled and a.panels.remove_trial.disabled and a.panels.objects_table.content == ""
        with a.lock:
            a._switch_run(0)
            a.refresh()
        assert session.vision_photo is None and a.panels.trial.value == "1: clutter.jpg"
        assert not a.panels.stage.disabled and "Mug" not in a.panels.objects_table.content
    finally:
        a.close()
        server.stop()
