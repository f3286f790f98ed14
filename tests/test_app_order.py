"""The Depth tab's "Suggest order" without a browser: a real (headless) viser server and
the app, driven through its event handlers as the widgets call them."""

from __future__ import annotations

import dataclasses
import io
import re
from pathlib import Path
from typing import Any, Iterator

import numpy as np
import pytest
from PIL import Image as PILImage

from cepb_annotate.core.catalog import load_catalog
from cepb_annotate.core.errors import CepbError
from cepb_annotate.core.model import Image, Run, SceneFile
from cepb_annotate.formats.images import encode_png
from cepb_annotate.session.session import Session
from order_scenes import H, W, two_objects
from test_app import Click, running_app

CATALOG = load_catalog()


def depth_png(depth: np.ndarray) -> bytes:
    buf = io.BytesIO()
    PILImage.fromarray(depth.astype(np.uint16)).save(buf, format="PNG")
    return buf.getvalue()


@pytest.fixture
def app(tmp_path: Path) -> Iterator[Any]:
    """The photo and the depth image show a (the Mug) in front; the trial says b (the Bowl) is."""

    instances, rgb, dep = two_objects("a")
    assert rgb is not None and dep is not None
    run = Run(Image(1, "trial.png", W, H), (dataclasses.replace(instances[0], depth=2, catalog_id=10),
                                            dataclasses.replace(instances[1], depth=1, catalog_id=13)))
    scene = tmp_path / "trial.json"
    (tmp_path / "trial_depth.png").write_bytes(depth_png(dep))
    session = Session(SceneFile(runs=(run,)), catalog=CATALOG, photos={1: encode_png(rgb)}, inputs=[scene],
                      path=tmp_path / "session.json")
    # Each test calls the panel's callbacks directly, as viser's handler threads would: under
    # the app's lock (a timer's redraw may otherwise run halfway through one).
    with running_app(session, details=tmp_path / "details.json") as a, a.lock:
        yield a


def ranks(app: Any) -> dict[str, int]:
    return {i.uid: i.depth for i in app.session.run.instances}


def test_suggest_lists_the_disagreeing_pair_and_highlights_its_overlap(app: Any) -> None:
    assert "Suggest order" in app.panels.order_range.content  # before: how to get the range
    app.order._suggest(app.fake)
    report = app.order.report
    assert report is not None and report.suggestion.cues_available == ("depth", "appearance", "edges")
    w = app.order.w
    assert "**1 disagree**" in w.summary.content
    assert "opposite" in w.pairs.content and "Mug (uid a)" in w.pairs.content
    assert not w.apply.disabled and w.flip.disabled  # nothing to flip until a pair is shown
    app.order._row("show a\tb ")  # a click on the pair's row
    assert app.order.shown == frozenset({"a", "b"}) and not w.flip.disabled
    app.draw_scene()
    assert app.order._highlight.node is not None  # its overlap, drawn on the photo
    assert app.panels.order_range.content.startswith("**Order:** γ ")
    app.order._row("show a\tb ")  # a second click on the row hides it again
    assert app.order.shown is None
    app.draw_scene()
    assert app.order._highlight.node is None


def test_apply_is_one_undo_step(app: Any) -> None:
    app.order._suggest(app.fake)
    before = ranks(app)
    app.guard(lambda e: app.order._apply())(Click((0, 0, 1), (0, 0, -1), app.fake))
    assert ranks(app) == {"a": 1, "b": 2}
    assert app.session.history_labels["undo"] == "apply the suggested order"
    assert "Every pair that matters is sure and agrees" in app.order.w.pairs.content
    assert app.session.undo()
    assert ranks(app) == before


def test_flip_a_pair_by_the_button_or_by_alt_shift_clicking_its_overlap(app: Any) -> None:
    app.order._suggest(app.fake)
    app.order._row("show a\tb ")
    app.guard(lambda e: app.order._flip_shown())(Click((0, 0, 1), (0, 0, -1), app.fake))
    assert ranks(app) == {"a": 1, "b": 2}
    cam = np.asarray(app.fake.camera.position)
    target = app.drawer.frame.to_world([(75.0, 60.0)])[0]  # inside both outlines
    app.guard(app.order._flip_click)(Click(tuple(cam), tuple(target - cam), app.fake, "alt+shift"))
    assert ranks(app) == {"a": 2, "b": 1}
    assert app.session.history_labels["undo"] == "object b in front of object a"
    outside = app.drawer.frame.to_world([(30.0, 30.0)])[0]  # a alone
    app.guard(app.order._flip_click)(Click(tuple(cam), tuple(outside - cam), app.fake, "alt+shift"))
    assert app.fake.notes[-1][0] == "Not possible" and "where two outlines overlap" in app.fake.notes[-1][1]


def test_marking_a_pair_unsure_widens_the_range_beside_the_numbers(app: Any) -> None:
    app.order._suggest(app.fake)
    app.order._row("show a\tb ")
    assert "(no unsure pairs)" in app.panels.order_range.content
    app.guard(lambda e: app.order._toggle_mark())(Click((0, 0, 1), (0, 0, -1), app.fake))
    text = app.panels.order_range.content
    assert "if the unsure pair flips" in text and "D " in text and "maximum" in text
    assert app.order.w.mark.label == "Unmark the highlighted pair"


def test_an_edited_outline_makes_the_suggestion_stale(app: Any) -> None:
    app.order._suggest(app.fake)
    app.session.move_vertex("a", 0, 0, 0, 15.0, 15.0)
    app.refresh()
    assert "The outlines changed since" in app.order.w.summary.content
    assert app.order.w.apply.disabled
    with pytest.raises(CepbError, match="press Suggest order first"):
        app.order._apply()


def test_a_depth_image_of_another_size_is_refused(app: Any) -> None:
    class Upload:
        name = "small_depth.png"
        content = depth_png(np.full((10, 20), 500.0))

    app.order.w.depth_upload._impl.value = Upload()  # what viser sets before calling on_upload
    with pytest.raises(CepbError, match=re.escape("small_depth.png: the depth image is 20 x 10 px, the photo 160 x 120")):
        app.order._upload_depth(app.fake)
