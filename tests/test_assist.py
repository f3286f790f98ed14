"""The assist on constructed photos with known answers (tests/assist_scenes.py): a box
partly under another, a can, a rotated object, a tilted one, a deformable one and a
label outside the catalog (visible-only), degraded copies, and bad input."""

from __future__ import annotations

import math

import numpy as np
import pytest
import shapely

from assist_scenes import CAMERA, FLOOR_MM, HEIGHT, WIDTH, Placed, deepest, degrade, iou, render
from cepb_annotate.assist.camera import default_intrinsics, parse_intrinsics
from cepb_annotate.assist.propose import propose, scale_from_accepted, with_candidate
from cepb_annotate.core.errors import CepbError
from cepb_annotate.core.outlines import outline_to_geometry
from cepb_annotate.core.shape_table import load_shape_table

TABLE = load_shape_table()
BOX = Placed(1, "flat", (150, 120), 20, FLOOR_MM, (200, 40, 40))
"""The cracker box lying flat on the floor..."""
COVER = Placed(39, "flat", (200, 130), 10, FLOOR_MM - 60, (40, 60, 200))
"""...and a flat object resting on it (60 mm up), hiding its right part."""


def _propose(photo, depth, target: Placed, in_front=(), **kw):
    visible = target.geometry.difference(shapely.union_all([o.geometry for o in kw.pop("front_objects", ())]))
    return propose(photo, shape=TABLE.shape(target.catalog_id), clicks=[deepest(visible)],
                   in_front=[o.outline for o in in_front], depth=depth, camera=CAMERA, **kw)


@pytest.fixture(scope="module")
def box_under_bar() -> tuple[np.ndarray, np.ndarray]:
    return render([COVER, BOX])


def test_a_box_partly_under_another_gets_its_whole_outline(box_under_bar) -> None:
    photo, depth = box_under_bar
    hidden = BOX.geometry.intersection(COVER.geometry).area / BOX.geometry.area
    assert hidden > 0.15  # the test means something: a good part of the box is hidden
    p = _propose(photo, depth, BOX, in_front=[COVER], front_objects=[COVER])
    got = outline_to_geometry(p.outline)
    assert iou(got, BOX.geometry) >= 0.93
    assert p.pose == "flat" and not p.visible_only
    assert p.agreement >= 0.85 and 0 < p.confidence <= 1
    # The hidden part is there: the outline reaches under the bar.
    assert got.intersection(COVER.geometry).area >= 0.8 * BOX.geometry.intersection(COVER.geometry).area
    # The visible outline is the visible part only.
    assert iou(outline_to_geometry(p.visible), BOX.geometry.difference(COVER.geometry)) >= 0.85
    # The top object itself, nothing in front of it.
    top = _propose(photo, depth, COVER)
    assert iou(outline_to_geometry(top.outline), COVER.geometry) >= 0.88


def test_without_depth_the_scale_comes_from_the_range_given(box_under_bar) -> None:
    photo, _ = box_under_bar
    truth = CAMERA.fx / BOX.base_mm
    p = _propose(photo, None, BOX, in_front=[COVER], front_objects=[COVER], scale=(truth / 1.2, truth * 1.2))
    assert iou(outline_to_geometry(p.outline), BOX.geometry) >= 0.9
    assert p.px_per_mm is not None and abs(p.px_per_mm / truth - 1) < 0.08
    assert scale_from_accepted([1.5]) is None
    assert scale_from_accepted([1.0, 2.0]) == pytest.approx((1 / 1.2, 2.4))


def test_a_degraded_copy_still_fits(box_under_bar) -> None:
    photo, depth = degrade(*box_under_bar)
    p = _propose(photo, depth, BOX, in_front=[COVER], front_objects=[COVER])
    assert iou(outline_to_geometry(p.outline), BOX.geometry) >= 0.88
    assert p.pose == "flat"


def test_a_can_standing_and_a_rotated_object() -> None:
    can = Placed(3, "upright", (90, 90), 0, FLOOR_MM, (220, 200, 60))
    bar = Placed(4, "flat", (220, 150), 35, FLOOR_MM, (40, 160, 60))
    photo, depth = render([can, bar])
    p = _propose(photo, depth, can)
    assert p.pose == "upright" and iou(outline_to_geometry(p.outline), can.geometry) >= 0.9
    q = _propose(photo, depth, bar)
    assert iou(outline_to_geometry(q.outline), bar.geometry) >= 0.9
    turn = math.degrees(q.candidates[0].placement.angle) % 180
    assert min(abs(turn - 35), 180 - abs(turn - 35)) < 4


def test_a_tilted_object_is_foreshortened() -> None:
    tilted = Placed(1, "flat", (160, 120), -15, FLOOR_MM, (200, 120, 40), squash=(0.82, 1.0))
    photo, depth = render([tilted])
    p = _propose(photo, depth, tilted)
    assert iou(outline_to_geometry(p.outline), tilted.geometry) >= 0.9


def test_poses_can_be_cycled(box_under_bar) -> None:
    photo, depth = box_under_bar
    p = _propose(photo, depth, BOX, in_front=[COVER], front_objects=[COVER])
    assert [c.pose for c in p.candidates][:1] == ["flat"] and len({c.pose for c in p.candidates}) == 3
    other = with_candidate(p, 1)
    assert other.pose == p.candidates[1].pose and other.outline == p.candidates[1].outline


def test_a_deformable_object_or_a_free_label_gets_the_visible_outline_completed() -> None:
    shirt = Placed(36, "heap", (140, 120), 10, FLOOR_MM, (60, 150, 200))
    photo, depth = render([COVER, shirt])
    visible = shirt.geometry.difference(COVER.geometry)
    for shape in (TABLE.shape(36), None):
        p = propose(photo, shape=shape, clicks=[deepest(visible)], in_front=[COVER.outline], depth=depth, camera=CAMERA)
        assert p.visible_only and p.pose is None
        assert any("check the hidden part" in w for w in p.warnings)
        got = outline_to_geometry(p.outline)
        assert iou(outline_to_geometry(p.visible), visible) >= 0.85
        # Completed only under what is in front: never onto the floor beside it.
        assert got.area >= outline_to_geometry(p.visible).area
        assert got.difference(outline_to_geometry(p.visible)).difference(COVER.geometry.buffer(1)).area < 5


def test_a_poor_fit_falls_back_to_the_visible_outline() -> None:
    # A long thin object clicked, but the catalog object asked for is a big flat box.
    thin = Placed(27, "flat", (160, 120), 0, FLOOR_MM, (230, 230, 230))
    photo, depth = render([thin])
    p = propose(photo, shape=TABLE.shape(21), clicks=[deepest(thin.geometry)], depth=depth, camera=CAMERA)
    assert p.visible_only and any("no pose's silhouette fits" in w for w in p.warnings)
    assert iou(outline_to_geometry(p.outline), thin.geometry) >= 0.75


def test_bad_input_is_a_located_error(box_under_bar) -> None:
    photo, depth = box_under_bar
    shape = TABLE.shape(1)
    with pytest.raises(CepbError, match=r"click 400,10 is outside the 320x240 photo"):
        propose(photo, shape=shape, clicks=[(400.0, 10.0)])
    with pytest.raises(CepbError, match=r"negative click -1,5 is outside"):
        propose(photo, shape=shape, clicks=[(10.0, 10.0)], negatives=[(-1.0, 5.0)])
    with pytest.raises(CepbError, match=r"the depth image is 160x240, the photo 320x240"):
        propose(photo, shape=shape, clicks=[(10.0, 10.0)], depth=depth[:, :160])
    with pytest.raises(CepbError, match="at least one click"):
        propose(photo, shape=shape, clicks=[])
    with pytest.raises(CepbError, match="H x W x 3 uint8"):
        propose(photo[..., 0], shape=shape, clicks=[(10.0, 10.0)])
    with pytest.raises(CepbError, match="FX,FY,CX,CY"):
        parse_intrinsics("910,910,640")
    with pytest.raises(CepbError, match="focal lengths must be positive"):
        parse_intrinsics("0,910,640,360")
    assert default_intrinsics(WIDTH * 4, HEIGHT * 3).fx == pytest.approx(910.0)


def test_no_depth_reading_at_the_click_is_said(box_under_bar) -> None:
    photo, depth = box_under_bar
    holes = depth.copy()
    holes[:, :] = 0
    p = _propose(photo, holes, BOX, in_front=[COVER], front_objects=[COVER])
    assert any("no reading at the click" in w for w in p.warnings)
