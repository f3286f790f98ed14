"""The assist on constructed photos with known answers (tests/assist_scenes.py): a box
partly under another, a can, a rotated object, a tilted one, a deformable one and a
label outside the catalog (visible-only), degraded copies, and bad input."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
import shapely

from assist_scenes import CAMERA, FLOOR_MM, HEIGHT, WIDTH, Placed, deepest, degrade, fill, iou, render
from cepb_annotate.assist.camera import default_intrinsics, parse_intrinsics
from cepb_annotate.assist.fit import contour_field, edge_field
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
    # Without depth every pose is a candidate (with depth, the box lying on the floor
    # could not stand on its side or end: only "flat" is tried, see below).
    photo, _ = box_under_bar
    truth = CAMERA.fx / BOX.base_mm
    p = _propose(photo, None, BOX, in_front=[COVER], front_objects=[COVER], scale=(truth / 1.2, truth * 1.2))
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


# --- the box's floor corners as the scale source -----------------------------------------------

BOX_42 = TABLE.box(42)


def _floor_corners(rotation: np.ndarray, centre: np.ndarray) -> list[tuple[float, float]]:
    """The box 42 floor's corners as CAMERA sees them: the floor's frame turned by
    ``rotation`` (its columns the floor's x, y and up, camera coordinates) about ``centre``."""
    a, b = BOX_42.floor_mm
    local = np.array([[-a / 2, -b / 2, 0], [a / 2, -b / 2, 0], [a / 2, b / 2, 0], [-a / 2, b / 2, 0]])
    cam = centre + local @ rotation.T
    return [(float(CAMERA.cx + CAMERA.fx * x / z), float(CAMERA.cy + CAMERA.fy * y / z)) for x, y, z in cam]


FACING = np.diag([1.0, 1.0, -1.0])
"""The floor's frame when it faces the camera (up is towards it)."""


def _tilted(degrees: float) -> np.ndarray:
    t = math.radians(degrees)
    about_x = np.array([[1, 0, 0], [0, math.cos(t), -math.sin(t)], [0, math.sin(t), math.cos(t)]])
    return about_x @ FACING


def _ray_to_plane(x: float, y: float, rotation: np.ndarray, centre: np.ndarray, height: float = 0.0) -> float:
    n = rotation[:, 2]
    ray = np.array([(x - CAMERA.cx) / CAMERA.fx, (y - CAMERA.cy) / CAMERA.fy, 1.0])
    return float((height + n @ centre) / (n @ ray))


def test_the_floor_corners_give_the_floors_distance_and_tilt() -> None:
    from cepb_annotate.assist.floor import floor_plane

    centre = np.array([0.0, 0.0, FLOOR_MM])
    corners = _floor_corners(FACING, centre)
    for marked in (corners, corners[::-1], corners[2:] + corners[:2]):  # in any order around
        plane = floor_plane(marked, BOX_42, CAMERA)
        assert plane.tilt_degrees < 0.5 and plane.tilt is None and plane.misfit_px < 0.1
        assert plane.distance_at(CAMERA, 160, 120) == pytest.approx(FLOOR_MM, rel=1e-3)
        assert plane.distance_at(CAMERA, 100, 80, 60.0) == pytest.approx(FLOOR_MM - 60, rel=1e-3)
    # The box turned by 90 degrees: its length runs down the photo.
    turned = np.array([[0.0, -1, 0], [1, 0, 0], [0, 0, -1]])
    plane = floor_plane(_floor_corners(turned, centre), BOX_42, CAMERA)
    assert plane.distance_at(CAMERA, 160, 120) == pytest.approx(FLOOR_MM, rel=1e-3)
    # Seen at an angle (a tilted table): the tilt and each pixel's distance.
    rotation, far = _tilted(25.0), np.array([10.0, -20.0, 700.0])
    plane = floor_plane(_floor_corners(rotation, far), BOX_42, CAMERA)
    assert plane.tilt_degrees == pytest.approx(25.0, abs=0.2)
    for x, y in ((160, 120), (60, 200), (250, 40)):
        assert plane.distance_at(CAMERA, x, y) == pytest.approx(_ray_to_plane(x, y, rotation, far), rel=2e-3)


def test_corners_that_are_no_floor_are_a_located_error() -> None:
    from cepb_annotate.assist.floor import floor_plane, parse_floor

    with pytest.raises(CepbError, match="do not make a convex quadrilateral"):
        floor_plane([(10, 10), (200, 10), (200, 200), (120, 60)], BOX_42, CAMERA)  # one corner inside
    with pytest.raises(CepbError, match="do not fit a 390 x 280 mm floor"):
        floor_plane([(10, 10), (200, 10), (290, 100), (100, 100)], BOX_42, CAMERA)  # a sheared parallelogram: no rectangle looks so
    with pytest.raises(CepbError, match="do not make a convex quadrilateral"):
        floor_plane([(10, 10), (12, 10), (12, 12), (10, 12)], BOX_42, CAMERA)
    with pytest.raises(CepbError, match="four corners"):
        parse_floor("1,2,3,4,5,6")
    with pytest.raises(CepbError, match="four corners"):
        parse_floor("1,2,3,4,5,6,7,x")
    assert parse_floor("1,2,3,4,5,6,7,8") == [(1, 2), (3, 4), (5, 6), (7, 8)]


def test_without_depth_the_floor_corners_fix_the_scale(box_under_bar) -> None:
    from cepb_annotate.assist.floor import floor_plane

    photo, _ = box_under_bar
    plane = floor_plane(_floor_corners(FACING, np.array([0.0, 0.0, FLOOR_MM])), BOX_42, CAMERA)
    p = _propose(photo, None, BOX, in_front=[COVER], front_objects=[COVER], floor=plane)
    assert p.scale_source == "floor" and not any("estimated" in w for w in p.warnings)
    assert iou(outline_to_geometry(p.outline), BOX.geometry) >= 0.9
    assert p.px_per_mm is not None and abs(p.px_per_mm / (CAMERA.fx / BOX.base_mm) - 1) < 0.06


def test_on_a_tilted_floor_the_outline_follows_the_tilt() -> None:
    from cepb_annotate.assist.floor import floor_plane

    rotation, centre = _tilted(30.0), np.array([0.0, 0.0, 650.0])
    tilt = tuple(float(v) for v in rotation.ravel())
    at = (150.0, 130.0)
    bar = Placed(4, "flat", at, 20, _ray_to_plane(*at, rotation, centre), (40, 160, 60), tilt=tilt)
    photo, _ = render([bar])
    plane = floor_plane(_floor_corners(rotation, centre), BOX_42, CAMERA)
    p = propose(photo, shape=TABLE.shape(4), clicks=[deepest(bar.geometry)], camera=CAMERA, floor=plane)
    assert p.pose == "flat" and iou(outline_to_geometry(p.outline), bar.geometry) >= 0.9


def test_without_depth_an_object_seen_on_both_sides_of_one_across_it_is_fitted_whole() -> None:
    from cepb_annotate.assist.floor import floor_plane

    across = Placed(27, "flat", (150, 120), 110, FLOOR_MM - 60, (40, 160, 60))
    photo, _ = render([across, BOX])
    pieces = [q for q in shapely.get_parts(BOX.geometry.difference(across.geometry)) if q.area > 50]
    assert len(pieces) == 2  # the box shows on both sides
    plane = floor_plane(_floor_corners(FACING, np.array([0.0, 0.0, FLOOR_MM])), BOX_42, CAMERA)
    p = propose(photo, shape=TABLE.shape(1), clicks=[deepest(max(pieces, key=lambda q: q.area))],
                in_front=[across.outline], camera=CAMERA, floor=plane)
    assert p.pose == "flat" and iou(outline_to_geometry(p.outline), BOX.geometry) >= 0.9


def test_with_depth_a_table_seen_obliquely_tilts_the_silhouettes() -> None:
    from cepb_annotate.assist.floor import table_plane

    rotation, centre = _tilted(35.0), np.array([0.0, 0.0, 650.0])
    tilt = tuple(float(v) for v in rotation.ravel())
    at = (150.0, 130.0)
    bar = Placed(4, "flat", at, 20, _ray_to_plane(*at, rotation, centre), (40, 160, 60), tilt=tilt)
    photo, _ = render([bar])
    # The depth a camera measures: the table, and the bar's top 17 mm above it (its height).
    height = TABLE.shape(4).pose("flat").height
    ys, xs = np.mgrid[0:HEIGHT, 0:WIDTH] + 0.5
    rays = np.stack([(xs - CAMERA.cx) / CAMERA.fx, (ys - CAMERA.cy) / CAMERA.fy, np.ones_like(xs)], axis=-1)
    n = rotation[:, 2]
    on_bar = np.zeros((HEIGHT, WIDTH), np.uint8)
    fill(on_bar, bar.geometry, 1)
    up = np.where(on_bar.astype(bool), height, 0.0)
    depth = np.round((up + n @ centre) / (rays @ n)).astype(np.uint16)
    plane = table_plane(depth, CAMERA)
    assert plane is not None and plane.tilt_degrees == pytest.approx(35.0, abs=1.0)
    p = propose(photo, shape=TABLE.shape(4), clicks=[deepest(bar.geometry)], depth=depth, camera=CAMERA)
    assert iou(outline_to_geometry(p.outline), bar.geometry) >= 0.9
    # A top view's floor does not tilt anything.
    flat = np.full((HEIGHT, WIDTH), FLOOR_MM, np.uint16)
    assert table_plane(flat, CAMERA).tilt_degrees < 0.5  # type: ignore[union-attr]


# --- the visible region with depth: edges, the table, prints ---------------------------------


def _quiet_depth(objects: list[Placed], *, seed: int = 3, noise_mm: float = 0.5) -> np.ndarray:
    """The depth a quieter sensor measures: each object's top (the first listed on top), the floor elsewhere."""
    depth = np.full((HEIGHT, WIDTH), FLOOR_MM, np.float32)
    for obj in reversed(objects):
        mask = np.zeros((HEIGHT, WIDTH), np.uint8)
        fill(mask, obj.geometry, 1)
        depth[mask.astype(bool)] = obj.top_mm
    depth += np.random.default_rng(seed).normal(0, noise_mm, depth.shape).astype(np.float32)
    return np.round(depth).astype(np.uint16)


def _side_by_side(step_mm: float) -> tuple[Placed, Placed]:
    """Two cracker boxes of one colour lying flat, the second ``step_mm`` higher, its edge
    a pixel or two over the first's."""
    low = Placed(1, "flat", (105, 120), 0, FLOOR_MM, (200, 40, 40))
    high = Placed(1, "flat", (192, 120), 0, FLOOR_MM - step_mm, (200, 40, 40))
    gap = low.geometry.bounds[2] - high.geometry.bounds[0]
    high = replace(high, centre=(192 + gap - 1.5, 120))
    assert 0 < low.geometry.intersection(high.geometry).area < 0.03 * low.geometry.area
    return low, high


def test_with_depth_two_boxes_of_one_colour_are_told_apart_by_the_depth_step() -> None:
    # Two cracker boxes of the same colour side by side, one resting on a 30 mm plank
    # (its edge just over the other's): colour has no edge between them, depth has.
    low, high = _side_by_side(30.0)
    photo, depth = render([high, low])
    for target, other in ((low, high), (high, low)):
        p = _propose(photo, depth, target)
        assert iou(outline_to_geometry(p.outline), target.geometry) >= 0.9
        # The higher box's region may take a strip beside it, where its sides could show.
        assert outline_to_geometry(p.visible).intersection(other.geometry).area < 0.2 * other.geometry.area


def test_with_depth_a_small_step_splits_a_surface_too_large_for_the_object() -> None:
    # The same two boxes, the step only 7 mm (a board under one of them): less than the
    # depth edge's step at this distance, so the surface first found is both boxes, too
    # large for one; a finer step splits it.
    low, high = _side_by_side(7.0)
    photo, _ = render([high, low])
    depth = _quiet_depth([high, low])
    for target, other in ((low, high), (high, low)):
        p = _propose(photo, depth, target)
        assert iou(outline_to_geometry(p.visible), target.geometry) >= 0.85
        assert outline_to_geometry(p.visible).intersection(other.geometry).area < 0.2 * other.geometry.area
        assert iou(outline_to_geometry(p.outline), target.geometry) >= 0.9


def _two_colour_box() -> tuple[Placed, np.ndarray, np.ndarray, tuple[float, float]]:
    """The cracker box printed in two colours (its left half yellow, its right half blue),
    its depth image, and the click on the yellow half."""
    box = Placed(1, "flat", (160, 120), 15, FLOOR_MM, (200, 40, 40))
    photo, depth = render([box])
    mask = np.zeros((HEIGHT, WIDTH), np.uint8)
    fill(mask, box.geometry, 1)
    halves = mask.astype(bool) & (np.arange(WIDTH)[None, :] < 160)
    photo[halves] = (230, 200, 40)
    photo[mask.astype(bool) & ~halves] = (40, 60, 200)
    return box, photo, depth, deepest(box.geometry.intersection(shapely.box(0, 0, 160, HEIGHT)))


def test_with_depth_a_printed_object_is_kept_whole(monkeypatch) -> None:
    # A box printed in two colours (its left half yellow, its right half blue): colour
    # alone takes the clicked half, the depth surface holds both.
    box, photo, depth, click = _two_colour_box()
    left = box.geometry.intersection(shapely.box(0, 0, 160, HEIGHT))
    p = propose(photo, shape=TABLE.shape(1), clicks=[click], depth=depth, camera=CAMERA)
    assert iou(outline_to_geometry(p.visible), box.geometry) >= 0.9
    assert iou(outline_to_geometry(p.outline), box.geometry) >= 0.9
    # Without depth, GrabCut on its own (no fitted silhouette guiding it) finds the
    # clicked colour only: the test means something.
    import cepb_annotate.assist.propose as propose_module

    monkeypatch.setattr(propose_module, "GUIDE_AGREEMENT", 2.0)
    truth = CAMERA.fx / box.base_mm
    q = propose(photo, shape=TABLE.shape(1), clicks=[click], camera=CAMERA, scale=(truth / 1.1, truth * 1.1))
    assert outline_to_geometry(q.visible).intersection(box.geometry.difference(left)).area < 0.5 * left.area


def test_without_depth_the_fitted_silhouette_guides_a_second_segmentation(monkeypatch) -> None:
    # Without depth GrabCut, seeded around the click, takes the clicked colour only; the
    # silhouette fitted to that half seeds it again, and the whole box is found.
    import cepb_annotate.assist.propose as propose_module

    box, photo, _, click = _two_colour_box()
    p = propose(photo, shape=TABLE.shape(1), clicks=[click], camera=CAMERA)
    assert iou(outline_to_geometry(p.visible), box.geometry) >= 0.9
    assert p.pose == "flat" and iou(outline_to_geometry(p.outline), box.geometry) >= 0.9
    # The first segmentation alone finds the yellow half: the second one did the work.
    monkeypatch.setattr(propose_module, "GUIDE_AGREEMENT", 2.0)
    q = propose(photo, shape=TABLE.shape(1), clicks=[click], camera=CAMERA)
    assert iou(outline_to_geometry(q.visible), box.geometry) < 0.6
    assert iou(outline_to_geometry(q.outline), box.geometry) < 0.7


def test_without_depth_edges_extend_the_fit_past_a_stripe_of_another_colour(monkeypatch) -> None:
    # The cracker box yellow over 70 % of its length, a blue stripe over the rest, the
    # click on the yellow: GrabCut takes the yellow only, and a smaller, foreshortened
    # box fits that region about as well as the whole box. Along the whole box's contour
    # the photo has edges (its outer outline), along the smaller one's far end only the
    # colour edge: the edges decide, with the scale free or known within 10 %.
    import cepb_annotate.assist.propose as propose_module

    box = Placed(1, "flat", (160, 120), 15, FLOOR_MM, (200, 40, 40))
    photo, _ = render([box])
    mask = np.zeros((HEIGHT, WIDTH), np.uint8)
    fill(mask, box.geometry, 1)
    x0, _, x1, _ = box.geometry.bounds
    cut = x0 + 0.7 * (x1 - x0)
    yellow = mask.astype(bool) & (np.arange(WIDTH)[None, :] < cut)
    photo[yellow] = (230, 200, 40)
    photo[mask.astype(bool) & ~yellow] = (40, 60, 200)
    click = deepest(box.geometry.intersection(shapely.box(0, 0, cut, HEIGHT)))
    truth = CAMERA.fx / box.base_mm
    for scale in (None, (truth / 1.1, truth * 1.1)):
        p = propose(photo, shape=TABLE.shape(1), clicks=[click], camera=CAMERA, scale=scale)
        assert p.pose == "flat" and iou(outline_to_geometry(p.outline), box.geometry) >= 0.9
        assert p.candidates[0].edge_support > 0.3
    # Without the edges the same photo gives a smaller box: they did the work.
    monkeypatch.setattr(propose_module, "EDGE_WEIGHT", 0.0)
    q = propose(photo, shape=TABLE.shape(1), clicks=[click], camera=CAMERA)
    assert iou(outline_to_geometry(q.outline), box.geometry) < 0.8
    assert q.candidates[0].edge_support == 0.0


def test_the_edge_field_follows_contours_whichever_way_their_contrast_runs() -> None:
    # A bright square on a mid-grey floor beside a dark one: the contour of either square
    # placed on it scores about its length (dark-to-light and light-to-dark agree), a
    # square shifted half its size scores far less, and a contour across stripes at
    # right angles to it scores below zero.
    img = np.full((80, 140, 3), 120, np.uint8)
    img[20:50, 20:50] = 230
    img[20:50, 80:110] = 20
    inside = np.ones((80, 140), bool)
    field = edge_field(img, np.zeros((80, 140), bool), inside)
    square = np.zeros((34, 34), np.float32)
    square[2:32, 2:32] = 1.0
    contour = contour_field(square)
    length = float(np.hypot(contour[..., 0], contour[..., 1]).sum())
    assert 100 < length < 140  # about the square's 120 px perimeter

    def score(x: int, y: int, f: np.ndarray = field) -> float:
        return float((f[y : y + 34, x : x + 34] * contour).sum())

    for x in (18, 78):
        assert score(x, 18) > 0.6 * length
        assert score(x + 15, 18) < 0.5 * score(x, 18)
    stripes = np.full((80, 140, 3), 120, np.uint8)
    stripes[:, (np.arange(140) // 4) % 2 == 0] = 200  # vertical stripes
    wide = np.zeros((34, 34), np.float32)
    wide[14:20, 2:32] = 1.0  # a thin bar along x: its long sides lie across the stripes
    across = float((edge_field(stripes, np.zeros((80, 140), bool), inside)[18:52, 18:52] * contour_field(wide)).sum())
    assert across < 0
    # Under what is in front nothing is seen: no edge there counts.
    hidden = np.zeros((80, 140), bool)
    hidden[10:60, 10:60] = True
    assert abs(score(18, 18, edge_field(img, hidden, inside))) < 0.05 * length


def test_with_depth_the_table_is_not_the_object_where_the_object_meets_it_smoothly() -> None:
    # An upside-down bowl that the photo does not show (the floor's speckle everywhere:
    # colour has nothing to go by): its dome comes down to the floor without a step, so
    # the surface under the click runs on over the floor; the floor's plane, found in the
    # depth image, is cut away.
    bowl = Placed(13, "upside_down", (160, 120), 0, FLOOR_MM, (140, 140, 140))
    photo, _ = render([])
    pose = TABLE.shape(13).pose("upside_down")
    ys, xs = np.mgrid[0:HEIGHT, 0:WIDTH] + 0.5
    radius_px = math.sqrt(bowl.geometry.area / math.pi)
    r = np.hypot(xs - 160, ys - 120) / radius_px
    dome = np.where(r < 1, pose.height * (1 - r ** 2), 0.0)
    depth = np.round(FLOOR_MM - dome + np.random.default_rng(4).normal(0, 0.5, r.shape)).astype(np.uint16)
    p = propose(photo, shape=TABLE.shape(13), clicks=[(150.0, 110.0)], depth=depth, camera=CAMERA)
    assert iou(outline_to_geometry(p.visible), bowl.geometry) >= 0.8
    assert iou(outline_to_geometry(p.outline), bowl.geometry) >= 0.9


def test_with_depth_a_clear_object_with_half_its_readings_missing_is_found_whole(monkeypatch) -> None:
    # A wine glass lying on the floor, nearly the floor's colour (colour has little to go
    # by), and the sensor reads only half of its pixels (glass scatters the projector's
    # pattern): the holes lie along the depth surface's edges everywhere and, unless they
    # are taken as the surface they interrupt, cut it into crumbs.
    import cepb_annotate.assist.segment as segment

    glass = Placed(32, "lying", (160, 120), 25, FLOOR_MM, (150, 150, 150))
    photo, _ = render([glass])
    depth = _quiet_depth([glass])
    mask = np.zeros((HEIGHT, WIDTH), np.uint8)
    fill(mask, glass.geometry, 1)
    depth[mask.astype(bool) & (np.random.default_rng(5).random(depth.shape) < 0.5)] = 0
    p = _propose(photo, depth, glass)
    assert iou(outline_to_geometry(p.visible), glass.geometry) >= 0.7
    assert p.pose == "lying" and iou(outline_to_geometry(p.outline), glass.geometry) >= 0.9
    # Without the holes (and the surface's rim) joined, the region is a piece and the fit
    # worse: the test means something.
    monkeypatch.setattr(segment, "RIM_STEPS", 0)
    q = _propose(photo, depth, glass)
    assert iou(outline_to_geometry(q.visible), glass.geometry) < 0.7
    assert iou(outline_to_geometry(q.outline), glass.geometry) < 0.85


def test_with_depth_a_neighbour_a_few_mm_lower_is_not_the_objects_side(monkeypatch) -> None:
    # The higher of two touching boxes of one colour, 7 mm apart in height: the lower
    # box's top lies within the depths the higher box's sides could show at, but it faces
    # the camera (flat), and a side seen from the camera slopes steeply.
    import cepb_annotate.assist.segment as segment

    low, high = _side_by_side(7.0)
    photo, _ = render([high, low])
    depth = _quiet_depth([high, low])
    p = _propose(photo, depth, high)
    assert outline_to_geometry(p.visible).intersection(low.geometry).area < 0.06 * low.geometry.area
    assert iou(outline_to_geometry(p.outline), high.geometry) >= 0.95
    # Every pixel taken as steep (the sides looked for at those depths whatever their slope):
    # the region takes a strip of the lower box.
    monkeypatch.setattr(segment, "steep", lambda depth, valid, pixel_mm, noise_mm: np.ones(depth.shape, bool))
    q = _propose(photo, depth, high)
    assert outline_to_geometry(q.visible).intersection(low.geometry).area > 0.08 * low.geometry.area


def test_with_depth_a_thin_part_continuing_the_surface_is_kept(monkeypatch) -> None:
    # A screwdriver lying on top of the pile (150 mm above the floor), the floor's colour
    # nowhere near its own: its shaft is about three working pixels wide, so no pixel of
    # it has all its neighbours on it (each touches the step down to the floor) and the
    # surface depth finds holds the handle only, unless the pixels that continue it are
    # taken back.
    import cepb_annotate.assist.segment as segment

    driver = Placed(23, "flat", (160, 120), 20, FLOOR_MM - 150, (200, 200, 60))
    photo, _ = render([driver])
    depth = _quiet_depth([driver])
    p = _propose(photo, depth, driver)
    assert iou(outline_to_geometry(p.visible), driver.geometry) >= 0.88
    assert iou(outline_to_geometry(p.outline), driver.geometry) >= 0.9
    rough, noisy = degrade(photo, depth)
    q = _propose(rough, noisy, driver)
    assert iou(outline_to_geometry(q.visible), driver.geometry) >= 0.78
    # Without the rim the shaft is lost: the test means something.
    monkeypatch.setattr(segment, "RIM_STEPS", 0)
    r = _propose(photo, depth, driver)
    assert iou(outline_to_geometry(r.visible), driver.geometry) < 0.8


def test_with_depth_no_pose_taller_than_the_objects_top_above_the_floor_is_fitted(monkeypatch) -> None:
    # The pen box lying flat (15 mm high), all but its end hidden under the cracker box:
    # the square end seen fits the box standing on its end (150 mm) as well as lying flat.
    # The depth image says its top is 15 mm above the floor, so it cannot be standing.
    import cepb_annotate.assist.propose as propose_module

    pen = Placed(30, "flat", (170, 120), 0, FLOOR_MM, (40, 60, 200))
    cover = Placed(1, "flat", (145, 120), 0, FLOOR_MM, (200, 180, 40))
    photo, depth = render([cover, pen])
    assert pen.geometry.difference(cover.geometry).area < 0.25 * pen.geometry.area  # mostly hidden
    p = _propose(photo, depth, pen, in_front=[cover], front_objects=[cover])
    assert p.pose == "flat" and iou(outline_to_geometry(p.outline), pen.geometry) >= 0.9
    assert {c.pose for c in p.candidates} == {"flat"}  # the taller poses are not tried
    rough, noisy = degrade(photo, depth)
    q = _propose(rough, noisy, pen, in_front=[cover], front_objects=[cover])
    assert q.pose == "flat" and iou(outline_to_geometry(q.outline), pen.geometry) >= 0.8
    # Every pose allowed, the box is fitted standing on its end: the test means something.
    monkeypatch.setattr(propose_module, "POSE_HEIGHT_TOLERANCES", 1e6)
    r = _propose(photo, depth, pen, in_front=[cover], front_objects=[cover])
    assert r.pose == "end" and iou(outline_to_geometry(r.outline), pen.geometry) < 0.5


def test_with_depth_the_fit_is_drawn_to_the_objects_pieces_beyond_what_lies_across_it(monkeypatch) -> None:
    # A spoon on a pile (420 mm from the camera), a board lying across its handle and a
    # box over its bowl, both outlined in front: the click is on the handle's piece
    # between them. Its other piece, beyond the board, is at the handle's depth: the
    # spoon is fitted reaching it, not with the handle run under the box.
    import cepb_annotate.assist.segment as segment

    spoon = Placed(27, "flat", (160, 120), 0, 420.0, (190, 190, 200))
    board = Placed(22, "flat", (140, 120), 90, 406.0, (40, 60, 200))
    box = Placed(1, "flat", (250, 120), 0, 406.0, (200, 180, 40))
    photo, depth = render([board, box, spoon])
    seen = spoon.geometry.difference(board.geometry).difference(box.geometry)
    assert len(shapely.get_parts(seen)) == 2  # two pieces of handle, the bowl hidden
    click = deepest(max(shapely.get_parts(seen), key=lambda g: g.area))

    def proposal(rgb: np.ndarray, z: np.ndarray):
        return propose(rgb, shape=TABLE.shape(27), clicks=[click], in_front=[board.outline, box.outline], depth=z,
                       camera=CAMERA)

    end = min(shapely.get_parts(seen), key=lambda g: g.area)  # the handle's end, beyond the board
    for rgb, z in ((photo, depth), degrade(photo, depth)):
        p = proposal(rgb, z)
        assert iou(outline_to_geometry(p.outline), spoon.geometry) >= 0.9
        # The piece beyond is seen: the visible outline holds it too.
        assert outline_to_geometry(p.visible).intersection(end).area >= 0.6 * end.area
    # Without the pieces beyond, the fit leaves the handle's end out: the test means something.
    monkeypatch.setattr(segment, "_beyond", lambda *args: None)
    q = proposal(photo, depth)
    assert iou(outline_to_geometry(q.outline), spoon.geometry) < 0.85
    assert outline_to_geometry(q.visible).intersection(end).area < 0.2 * end.area
