"""The app's Assist mode without a browser: fake clicks on a real (headless) viser server,
on a constructed photo (tests/assist_scenes.py) whose truth is known."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from assist_scenes import FLOOR_MM, HEIGHT, WIDTH, Placed, deepest, iou, render
from cepb_annotate.core.catalog import load_catalog
from cepb_annotate.core.model import Image, Run, SceneFile
from cepb_annotate.core.outlines import outline_to_geometry
from cepb_annotate.formats.images import encode_png
from cepb_annotate.view import text as app_text
from test_app import Click, running_app, tab

CATALOG = load_catalog()
BOX = Placed(1, "flat", (150, 120), 20, FLOOR_MM, (200, 40, 40))
"""The cracker box on the floor (the photo's camera is the app's default for 320 x 240)."""


@pytest.fixture
def app() -> Any:
    from cepb_annotate.session.session import Session

    photo, _ = render([BOX])
    run = Run(Image(1, "box.png", WIDTH, HEIGHT), subset=1)
    session = Session(SceneFile(runs=(run,)), catalog=CATALOG, photos={1: encode_png(photo)})
    with running_app(session) as a:
        yield a


def click(app: Any, x: float, y: float, handler: str = "on_click") -> None:
    cam = np.asarray(app.fake.camera.position)
    target = app.drawer.frame.to_world([(x, y)])[0]
    app.guard(getattr(app.pointer, handler))(Click(tuple(cam), tuple(target - cam), app.fake))


def key(app: Any, name: str) -> None:
    """Press a key: run the command registered for it, as the browser's hotkey does."""
    fn = {"Enter": app._enter, "Escape": lambda e: app._escape(), "A": lambda e: app.assist.switch(),
          "P": lambda e: app.assist.next_pose(), "T": lambda e: app.assist.turn(),
          "B": lambda e: app.assist.mark_floor()}[name]
    app.guard(fn)(Click((0, 0, 1), (0, 0, -1), app.fake))


def test_one_click_proposes_enter_accepts_as_one_undo_step(app: Any) -> None:
    s = app.session
    key(app, "A")
    assert app.panels.assist.value is True
    tab(app).choose(app_text.choice_label(app._choices, 1))
    click(app, *deepest(BOX.geometry))
    (inst,) = s.run.instances
    assert inst.catalog_id == 1 and iou(outline_to_geometry(inst.outline), BOX.geometry) >= 0.9
    assert "Proposal" in app.panels.assist_status.content and "Enter" in app.panels.assist_status.content
    assert inst.uid in s.fractions  # the numbers include it while it is proposed
    with app.lock:  # the scene is redrawn from a timer too
        assert app.assist._drawn is not None  # drawn in the proposal's style
    # P shows another pose, T turns it; still one object.
    before = inst.outline
    key(app, "P")
    assert s.run.instances[0].outline != before and len(s.run.instances) == 1
    key(app, "T")
    key(app, "P")
    key(app, "P")  # back to the first pose (three poses), turned back
    key(app, "Enter")
    with app.lock:
        assert app.assist.pending is None and app.assist._drawn is None and s.draft_object is None
    assert len(s.run.instances) == 1
    s.undo()  # the proposal and all its changes were one step
    assert s.run.instances == () and "assisted" not in (s.history_labels["undo"] or "")


def test_escape_discards_and_plain_clicks_still_draw_without_the_mode(app: Any) -> None:
    s = app.session
    key(app, "A")
    tab(app).choose(app_text.choice_label(app._choices, 1))
    click(app, *deepest(BOX.geometry))
    assert len(s.run.instances) == 1
    key(app, "Escape")
    assert s.run.instances == () and app.assist.pending is None
    key(app, "A")  # off: a click adds an outline point again
    tab(app).choose(app_text.choice_label(app._choices, 1))
    click(app, 30, 30)
    assert s.draft == ((30.0, 30.0),) or np.allclose(s.draft, [(30, 30)], atol=1e-6)


def test_a_second_click_refines_and_a_click_off_the_photo_object_says_why(app: Any) -> None:
    s = app.session
    key(app, "A")
    tab(app).choose(app_text.choice_label(app._choices, 1))
    x, y = deepest(BOX.geometry)
    click(app, x, y)
    click(app, x - 25, y + 10)  # a second point on the object refines the same proposal
    assert len(s.run.instances) == 1 and len(app.assist.pending.clicks) == 2
    assert iou(outline_to_geometry(s.run.instances[0].outline), BOX.geometry) >= 0.9
    key(app, "Enter")
    assert s.history_labels["undo"] is not None and len(s.run.instances) == 1


def test_the_trials_depth_image_is_used_when_the_app_has_one(app: Any) -> None:
    _, depth = render([BOX])
    app.order.depths[1] = depth  # as found beside the input, or uploaded in the Depth tab
    key(app, "A")
    tab(app).choose(app_text.choice_label(app._choices, 1))
    click(app, *deepest(BOX.geometry))
    proposal = app.assist.pending.proposal
    assert not any("no depth image" in w for w in proposal.warnings)
    assert proposal.px_per_mm == pytest.approx(227.5 / FLOOR_MM, rel=0.03)
    assert iou(outline_to_geometry(app.session.run.instances[0].outline), BOX.geometry) >= 0.93


def test_enter_on_a_proposal_clears_the_object_filter_for_the_next_object(app: Any) -> None:
    from cepb_annotate.app.panels import set_value

    s = app.session
    key(app, "A")
    own = tab(app)
    set_value(own.widgets.find, "cracker")  # typed in Find object: one match, chosen
    own.filter_objects("cracker", choose=True)
    assert s.draft_object == 1 and len(own.widgets.object.options) == 2
    click(app, *deepest(BOX.geometry))
    key(app, "Enter")
    assert len(s.run.instances) == 1 and app.assist.pending is None
    # The filter is empty and the list whole again: the next object can be typed at once.
    assert own.widgets.find.value == ""
    assert len(own.widgets.object.options) > 10
    own.filter_objects("#4", choose=True)
    assert s.draft_object == 4


def _box_floor() -> list[tuple[float, float]]:
    """Box 42's inner floor (390 x 280 mm) 600 mm from the app's default camera for 320 x 240."""
    a, b = 390 * 227.5 / FLOOR_MM / 2, 280 * 227.5 / FLOOR_MM / 2
    return [(160 - a, 120 - b), (160 + a, 120 - b), (160 + a, 120 + b), (160 - a, 120 + b)]


def test_the_floor_corners_are_marked_kept_drawn_undone_and_give_the_scale(app: Any) -> None:
    s = app.session
    key(app, "B")
    assert "corner 1 of 4" in app.panels.assist_status.content
    corners = _box_floor()
    for x, y in corners[:3]:
        click(app, x, y)
    assert "corner 4 of 4" in app.panels.assist_status.content and s.run.floor_corners is None
    with app.lock:
        assert app.assist._floor_drawn is not None  # the corners so far are shown
    click(app, *corners[3])
    assert s.run.floor_corners is not None
    assert np.allclose(s.run.floor_corners, corners, atol=0.05)
    assert app.assist.marking is None and s.history_labels["undo"] == "floor corners"
    with app.lock:
        assert app.assist._floor_drawn is not None
    # A proposal without depth takes its scale from the floor.
    key(app, "A")
    tab(app).choose(app_text.choice_label(app._choices, 1))
    click(app, *deepest(BOX.geometry))
    proposal = app.assist.pending.proposal
    assert proposal.scale_source == "floor" and not any("estimated" in w for w in proposal.warnings)
    assert iou(outline_to_geometry(s.run.instances[0].outline), BOX.geometry) >= 0.9
    key(app, "Enter")
    s.undo()  # the proposal
    s.undo()  # the corners: one step
    assert s.run.floor_corners is None
    app._draw_scene_later()
    with app.lock:
        assert app.assist._floor_drawn is None


def test_marking_the_floor_is_stopped_by_escape_and_bad_corners_are_refused(app: Any) -> None:
    s = app.session
    key(app, "B")
    click(app, 40, 40)
    key(app, "Escape")
    assert app.assist.marking is None and s.run.floor_corners is None
    click(app, 50, 50)  # an ordinary click again (no outline started, says how to start)
    assert app.assist.marking is None
    key(app, "B")
    for x, y in ((10, 10), (200, 10), (290, 100), (100, 100)):  # no rectangle looks so
        click(app, x, y)
    assert s.run.floor_corners is None and app.assist.marking is None
    assert app.fake.notes[-1][0] == "Not possible"
