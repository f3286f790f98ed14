"""The clear box found in a constructed photo (cepb_annotate/assist/boxfind.py): a box
drawn as a pinhole camera sees it (the rim's lip, the walls, their corners, the floor,
objects on it), found facing the camera and turned and tilted, on a degraded copy, and
not found where there is no box, where only a rectangle of the rim's proportions is,
or when the photo's box is not the one named."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest
import shapely

from assist_scenes import deepest, fill, iou
from cepb_annotate.assist.boxfind import find_floor
from cepb_annotate.assist.camera import Intrinsics, Placement, default_intrinsics, silhouette
from cepb_annotate.assist.propose import propose
from cepb_annotate.core.outlines import outline_to_geometry
from cepb_annotate.core.shape_table import ClearBox, load_shape_table

TABLE = load_shape_table()
W, H = 640, 480
CAMERA = default_intrinsics(W, H)
FACING = np.diag([1.0, 1.0, -1.0])
"""The floor's frame facing the camera (its x, y in the floor, up towards the camera)."""


def _turned(turn: float, tilt: float) -> np.ndarray:
    """The floor's frame turned by ``turn`` degrees in the photo and tilted ``tilt`` about the photo's x."""
    a, t = math.radians(turn), math.radians(tilt)
    about_z = np.array([[math.cos(a), -math.sin(a), 0], [math.sin(a), math.cos(a), 0], [0, 0, 1]])
    about_x = np.array([[1, 0, 0], [0, math.cos(t), -math.sin(t)], [0, math.sin(t), math.cos(t)]])
    return about_x @ about_z @ FACING


def _corners(rotation: np.ndarray, centre: np.ndarray, size: tuple[float, float], height: float = 0.0) -> np.ndarray:
    a, b = size
    local = np.array([[-a / 2, -b / 2, height], [a / 2, -b / 2, height], [a / 2, b / 2, height], [-a / 2, b / 2, height]])
    cam = centre + local @ rotation.T
    return np.column_stack((CAMERA.cx + CAMERA.fx * cam[:, 0] / cam[:, 2], CAMERA.cy + CAMERA.fy * cam[:, 1] / cam[:, 2]))


def _poly(pts: np.ndarray) -> shapely.Polygon:
    return shapely.Polygon(pts)


def _photo(box: ClearBox | None, rotation: np.ndarray, centre: np.ndarray, *, seed: int = 0,
           objects: bool = True) -> tuple[np.ndarray, list[tuple[int, Placement]]]:
    """The box (None: none) on a table, objects on its floor; the objects' placements."""
    rng = np.random.default_rng(seed)
    img = np.full((H, W, 3), 118.0, np.float32)
    placed: list[tuple[int, Placement]] = []
    if box is not None:
        lip = (box.rim_mm[0] + 24, box.rim_mm[1] + 24)
        floor = _corners(rotation, centre, box.floor_mm)
        rim = _corners(rotation, centre, box.rim_mm, box.wall_mm)
        fill(img, _poly(_corners(rotation, centre, lip, box.wall_mm)), (205, 205, 208))  # the lip, seen from above
        fill(img, _poly(rim), (150, 152, 155))  # the walls, through the opening
        for m, shade in enumerate((146, 156, 143, 153)):  # each wall a little differently lit
            fill(img, _poly(np.array([floor[m], floor[(m + 1) % 4], rim[(m + 1) % 4], rim[m]])), (shade,) * 3)
        fill(img, _poly(floor), (136, 137, 140))
        for m in range(4):  # the walls' corners, a faint crease
            p, q = np.round(floor[m] * 16).astype(int), np.round(rim[m] * 16).astype(int)
            cv2.line(img, tuple(p), tuple(q), (165, 165, 168), 1, cv2.LINE_AA, shift=4)
    if objects:
        n = rotation[:, 2]
        for cid, pose, along, turn, colour in (
                (1, "flat", (-70.0, -20.0), 30.0, (200, 40, 40)),
                (4, "flat", (110.0, 95.0), 10.0, (40, 160, 60)),  # over the floor's edges
                (39, "flat", (150.0, -40.0), 80.0, (40, 60, 200)),
                (2, "lying", (-100.0, 110.0), 5.0, (220, 200, 40))):
            spot = centre + along[0] * rotation[:, 0] + along[1] * rotation[:, 1]
            px = (CAMERA.cx + CAMERA.fx * spot[0] / spot[2], CAMERA.cy + CAMERA.fy * spot[1] / spot[2])
            tilt = None if abs(n[2] + 1) < 1e-9 else tuple(float(v) for v in rotation.ravel())
            placement = Placement(TABLE.shape(cid).pose(pose), px, math.radians(turn), float(spot[2]), tilt=tilt)
            fill(img, silhouette(CAMERA, placement), colour)
            placed.append((cid, placement))
    img += rng.normal(0, 3.0, img.shape).astype(np.float32)
    return np.clip(cv2.GaussianBlur(img, (0, 0), 0.7), 0, 255).astype(np.uint8), placed


def _degraded(rgb: np.ndarray) -> np.ndarray:
    """Uneven light, blur and a little motion blur, sensor noise, JPEG at quality 60."""
    rng = np.random.default_rng(5)
    img = rgb.astype(np.float32) / 255 * np.linspace(0.75, 1.2, W, dtype=np.float32)[None, :, None]
    img = cv2.GaussianBlur(img, (0, 0), 1.3)
    k = np.zeros((5, 5), np.float32)
    k[2, :] = 1 / 5
    img = cv2.filter2D(img, -1, k) + rng.normal(0, 0.03, img.shape).astype(np.float32)
    out = np.clip(img * 255 + 0.5, 0, 255).astype(np.uint8)
    ok, buf = cv2.imencode(".jpg", out, [cv2.IMWRITE_JPEG_QUALITY, 60])
    assert ok
    return cv2.imdecode(buf, cv2.IMREAD_UNCHANGED)


def _floor_distance(found_floor, x: float, y: float) -> float:
    return found_floor.distance_at(CAMERA, x, y)


def _true_distance(rotation: np.ndarray, centre: np.ndarray, x: float, y: float) -> float:
    n = rotation[:, 2]
    ray = np.array([(x - CAMERA.cx) / CAMERA.fx, (y - CAMERA.cy) / CAMERA.fy, 1.0])
    return float((n @ centre) / (n @ ray))


BOX_42, BOX_43 = TABLE.box(42), TABLE.box(43)


def test_the_box_facing_the_camera_is_found_and_gives_the_scale() -> None:
    centre = np.array([0.0, 0.0, 600.0])
    photo, placed = _photo(BOX_42, FACING, centre)
    found = find_floor(photo, BOX_42, CAMERA)
    assert found is not None and found.floor.found and found.floor.wall_mm == BOX_42.wall_mm
    assert found.floor.tilt_degrees < 2.0
    for x, y in ((320, 240), (250, 200), (400, 300)):
        assert _floor_distance(found.floor, x, y) == pytest.approx(600.0, rel=0.03)
    true_floor = _corners(FACING, centre, BOX_42.floor_mm)
    assert iou(shapely.Polygon(found.floor_corners), shapely.Polygon(true_floor)) > 0.95
    # The scale it gives: the cracker box on the floor, clicked, fitted at its size.
    cid, placement = placed[0]
    truth = silhouette(CAMERA, placement)
    others = shapely.union_all([silhouette(CAMERA, p) for _, p in placed[1:]])
    p = propose(photo, shape=TABLE.shape(cid), clicks=[deepest(truth.difference(others))], camera=CAMERA,
                floor=found.floor)
    assert p.scale_source == "box" and any("found in the photo" in w for w in p.warnings)
    assert iou(outline_to_geometry(p.outline), truth) >= 0.9
    assert p.px_per_mm is not None and p.px_per_mm == pytest.approx(CAMERA.fx / 600.0, rel=0.06)


def test_a_box_turned_and_seen_at_an_angle_is_found() -> None:
    rotation, centre = _turned(20.0, 15.0), np.array([0.0, 10.0, 800.0])
    photo, _ = _photo(BOX_43, rotation, centre, seed=1)
    found = find_floor(photo, BOX_43, CAMERA)
    assert found is not None
    assert found.floor.tilt_degrees == pytest.approx(15.0, abs=3.0)
    for x, y in ((320, 240), (230, 200), (420, 290)):
        assert _floor_distance(found.floor, x, y) == pytest.approx(_true_distance(rotation, centre, x, y), rel=0.03)


def test_a_degraded_copy_of_the_box_is_found() -> None:
    photo, _ = _photo(BOX_42, FACING, np.array([0.0, 0.0, 600.0]), seed=2)
    found = find_floor(_degraded(photo), BOX_42, CAMERA)
    assert found is not None and _floor_distance(found.floor, 320, 240) == pytest.approx(600.0, rel=0.03)


def test_no_box_no_floor() -> None:
    """Objects on a table without the box, or a lone rectangle of the rim's proportions
    (a tray, a printed lid): nothing is found, and the caller keeps its own scale."""
    photo, _ = _photo(None, FACING, np.array([0.0, 0.0, 600.0]))
    assert find_floor(photo, BOX_42, CAMERA) is None
    lone = photo.copy()
    fill(lone, _poly(_corners(FACING, np.array([0.0, 0.0, 400.0]), BOX_42.rim_mm)), (205, 205, 208))
    fill(lone, _poly(_corners(FACING, np.array([0.0, 0.0, 400.0]), (BOX_42.rim_mm[0] - 24, BOX_42.rim_mm[1] - 24))),
         (118, 118, 118))
    assert find_floor(lone, BOX_42, CAMERA) is None


def test_with_another_lens_the_floors_scale_is_still_right() -> None:
    """The photo was taken with a wider lens than the intrinsics say: the distances found
    are off, but the floor's pixels per mm, which the fit uses, are what the photo shows."""
    photo, _ = _photo(BOX_42, FACING, np.array([0.0, 0.0, 600.0]))
    wider = Intrinsics(CAMERA.fx * 0.8, CAMERA.fy * 0.8, CAMERA.cx, CAMERA.cy)
    found = find_floor(photo, BOX_42, wider)
    assert found is not None
    assert wider.fx / found.floor.distance_at(wider, 320, 240) == pytest.approx(CAMERA.fx / 600.0, rel=0.04)
