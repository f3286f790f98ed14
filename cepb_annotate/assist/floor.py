"""The clear box's floor as the assist's scale source when no depth image is given.

The user marks the four corners of the box's inner floor on the photo, once per photo.
The floor's size is known (the shape table's ``boxes``: Table I rows 42 and 43), so the
four corners and the camera's intrinsics fix where the floor is: its plane's distance
and tilt (a planar pose, :func:`cv2.solvePnP` with the IPPE method on the floor's
homography). From the plane:

* the distance along any pixel's ray to the floor, and to a plane parallel to it at any
  height above it: an object resting in the box has its base between the floor and the
  box's rim, which bounds its scale at the click far better than a guessed camera
  distance;
* the floor's tilt, so that silhouettes are projected as lying on the floor seen at
  that angle, not facing the camera (:attr:`~cepb_annotate.assist.camera.Placement.tilt`).

Which of the quadrilateral's sides is the floor's length is not asked: both ways are
tried and the one the camera can see (the smaller reprojection error) is taken.

:func:`table_plane` finds the same kind of plane in a depth image (the surface most
readings lie on), for its tilt: a table seen obliquely.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import cv2
import numpy as np
import shapely

from cepb_annotate.assist.camera import Intrinsics
from cepb_annotate.core.errors import CepbError
from cepb_annotate.core.shape_table import ClearBox

MISFIT_SHARE = 0.03
"""Corners whose best reprojection error is above this share of the floor's size in
pixels do not match a rectangle of the box's proportions (a wrong corner, or other intrinsics)."""
FLAT_DEGREES = 0.5
"""A floor tilted less than this faces the camera: no tilt is applied."""


@dataclass(frozen=True)
class FloorPlane:
    """The box's floor in camera coordinates (mm; x right, y down the photo, z along the optical axis)."""

    centre: tuple[float, float, float]
    """The floor's centre."""
    normal: tuple[float, float, float]
    """Unit normal, pointing up from the floor (towards the camera's side)."""
    x_axis: tuple[float, float, float]
    """Unit vector in the floor: the photo's x direction laid onto the floor."""
    tilt_degrees: float
    """Angle between the floor's normal and the optical axis."""
    misfit_px: float
    """The corners' reprojection error (root mean square, photo pixels)."""
    wall_mm: float
    """The box's inner wall height: objects in the box rest at most this high above the floor."""
    found: bool = False
    """True when found in the photo (:mod:`~cepb_annotate.assist.boxfind`), not from corners the user marked."""

    def distance_at(self, camera: Intrinsics, x: float, y: float, height_mm: float = 0.0) -> float:
        """The distance along the optical axis (mm) where the ray through photo pixel
        (x, y) meets the plane ``height_mm`` above the floor (parallel to it)."""
        ray = np.array([(x - camera.cx) / camera.fx, (y - camera.cy) / camera.fy, 1.0])
        n = np.asarray(self.normal)
        along = float(n @ ray)
        if along >= -1e-6:
            raise CepbError(f"the point {x:g},{y:g} looks past the marked floor's horizon")
        return (height_mm + float(n @ np.asarray(self.centre))) / along

    @property
    def tilt(self) -> tuple[float, ...] | None:
        """The rotation from the floor's frame (x, y in it, z up) to the camera's, row
        major; None when the floor faces the camera (the projection's default)."""
        if self.tilt_degrees < FLAT_DEGREES:
            return None
        n = np.asarray(self.normal)
        x = np.asarray(self.x_axis)
        y = np.cross(x, n)
        return tuple(float(v) for v in np.column_stack((x, y, n)).ravel())


def order_corners(corners: Sequence[tuple[float, float]]) -> np.ndarray:
    """The four corners in order around their centre (clockwise in the photo), the
    first the one nearest the photo's top left; :class:`CepbError` when they do not
    make a convex quadrilateral."""
    pts = np.asarray(corners, float)
    if pts.shape != (4, 2) or not np.isfinite(pts).all():
        raise CepbError(f"the floor needs four corners (x, y photo pixels), got {len(corners)}")
    centre = pts.mean(axis=0)
    order = np.argsort(np.arctan2(pts[:, 1] - centre[1], pts[:, 0] - centre[0]))
    pts = pts[order]
    start = int(np.argmin(pts.sum(axis=1)))
    pts = np.roll(pts, -start, axis=0)
    quad = shapely.Polygon(pts)
    hull = quad.convex_hull
    if not quad.is_valid or quad.area < 0.98 * hull.area or quad.area < 100.0:
        listed = " ".join(f"{x:g},{y:g}" for x, y in np.asarray(corners, float))
        raise CepbError(f"the floor corners {listed} do not make a convex quadrilateral of some size: "
                        "mark the four corners of the box's inner floor")
    return pts


def rectangle_pose(pts: np.ndarray, size: tuple[float, float], camera: Intrinsics, *, refine: bool = False
                   ) -> tuple[float, np.ndarray, np.ndarray] | None:
    """The pose of a ``size`` (mm) rectangle whose corners show at ``pts`` (photo pixels,
    in order around): the corners' reprojection error (px, root mean square), its rotation
    (columns: its length's axis, its width's, its normal up, towards the camera) and its
    centre (camera mm); of the two ways round, the better; None when OpenCV finds none.
    A planar pose (IPPE); ``refine``: then refined by least squares (a rectangle facing the
    camera is where IPPE alone is least certain of the tilt). Photo pixels are continuous
    coordinates, as the intrinsics are (camera.py): no half-pixel shift."""
    k = np.array([[camera.fx, 0.0, camera.cx], [0.0, camera.fy, camera.cy], [0.0, 0.0, 1.0]])
    img = np.ascontiguousarray(pts, dtype=np.float64)
    best: tuple[float, np.ndarray, np.ndarray] | None = None
    for a, b in (size, size[::-1]):
        obj = np.array([[-a / 2, -b / 2, 0.0], [a / 2, -b / 2, 0.0], [a / 2, b / 2, 0.0], [-a / 2, b / 2, 0.0]])
        ok, rvec, tvec = cv2.solvePnP(obj, img, k, None, flags=cv2.SOLVEPNP_IPPE)
        if not ok:
            continue
        if refine:
            rvec, tvec = cv2.solvePnPRefineLM(obj, img, k, None, rvec, tvec)
        back, _ = cv2.projectPoints(obj, rvec, tvec, k, None)
        err = float(np.sqrt(np.mean(np.sum((back.reshape(-1, 2) - img) ** 2, axis=1))))
        rot, _ = cv2.Rodrigues(rvec)
        if a != size[0]:  # the length lay along the second axis: make the first the length's
            rot = np.column_stack((rot[:, 1], -rot[:, 0], rot[:, 2]))
        if best is None or err < best[0]:
            best = (err, rot, tvec.reshape(3))
    if best is None:
        return None
    err, rot, centre = best
    if rot[:, 2] @ centre > 0:  # the normal up, towards the camera
        rot = np.column_stack((rot[:, 0], -rot[:, 1], -rot[:, 2]))
    return err, rot, centre


def floor_plane(corners: Sequence[tuple[float, float]], box: ClearBox, camera: Intrinsics) -> FloorPlane:
    """The floor's plane from its four corners on the photo and the box's inner size."""
    pts = order_corners(corners)
    length, width = box.floor_mm
    pose = rectangle_pose(pts, box.floor_mm, camera)
    if pose is None:
        raise CepbError("the floor corners give no pose of the floor: mark the four corners of the box's inner floor")
    err, rot, centre = pose
    if centre[2] <= 0:
        raise CepbError("the marked floor lies behind the camera: check the corners and the intrinsics")
    size_px = math.sqrt(shapely.Polygon(pts).area)
    if err > MISFIT_SHARE * size_px:
        raise CepbError(f"the floor corners do not fit a {length:g} x {width:g} mm floor seen by this camera "
                        f"(they are off by {err:.0f} px): check the corners, the box and the intrinsics")
    return plane_through(centre, rot[:, 2], err, box.wall_mm)


def plane_through(centre: np.ndarray, normal: np.ndarray, misfit: float, wall_mm: float) -> FloorPlane:
    """The plane through ``centre`` with this upward normal, its axes and tilt."""
    # The photo's x direction laid onto the floor (for turns measured as in the photo).
    ex = np.array([1.0, 0.0, 0.0])
    x_axis = ex - (ex @ normal) * normal
    if np.linalg.norm(x_axis) < 1e-6:
        x_axis = np.array([0.0, 1.0, 0.0]) - normal[1] * normal
    x_axis /= np.linalg.norm(x_axis)
    tilt = math.degrees(math.acos(min(1.0, abs(float(normal[2])))))
    return FloorPlane(tuple(float(v) for v in centre), tuple(float(v) for v in normal),  # type: ignore[arg-type]
                      tuple(float(v) for v in x_axis), tilt, misfit, wall_mm)  # type: ignore[arg-type]


TABLE_SHARE = 0.3
"""A plane found in the depth image is the table (or the box's floor) only when at least
this share of the readings lie on it."""
TABLE_TRIALS = 200
TABLE_POINTS = 4000


def table_plane(depth_mm: np.ndarray, camera: Intrinsics, *, seed: int = 0) -> FloorPlane | None:
    """The surface the objects rest on, from the depth image: the plane most readings lie
    on (RANSAC on a sample of the readings, every trial at once, then twice a
    least-squares fit to the inliers);
    None when no plane holds :data:`TABLE_SHARE` of them. Its tilt is what matters (a
    table seen obliquely); ``wall_mm`` is 0 (no box is known)."""
    h, w = depth_mm.shape
    step = max(1, int(math.sqrt(h * w / (4 * TABLE_POINTS))))
    ys, xs = np.mgrid[0:h:step, 0:w:step]
    z = depth_mm[ys, xs].astype(np.float64)
    ok = z > 0
    if ok.sum() < 50:
        return None
    z, xs, ys = z[ok], xs[ok] + 0.5, ys[ok] + 0.5
    pts = np.column_stack(((xs - camera.cx) * z / camera.fx, (ys - camera.cy) * z / camera.fy, z))
    rng = np.random.default_rng(seed)
    if len(pts) > TABLE_POINTS:
        pts = pts[rng.choice(len(pts), TABLE_POINTS, replace=False)]
    tol = 4.0 + 0.006 * np.median(pts[:, 2])
    # Every trial at once: three readings each, the plane through them, its inliers.
    tri = pts[rng.integers(0, len(pts), (TABLE_TRIALS, 3))]
    normals = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    norms = np.linalg.norm(normals, axis=1)
    good = norms > 1e-9
    if not good.any():
        return None
    normals = normals[good] / norms[good, None]
    offsets = np.einsum("ij,ij->i", normals, tri[good, 0])
    counts = (np.abs(pts @ normals.T - offsets) < tol).sum(axis=0)
    k = int(np.argmax(counts))
    best_count = int(counts[k])
    best = np.abs(pts @ normals[k] - offsets[k]) < tol
    if best_count < TABLE_SHARE * len(pts):
        return None
    for _ in range(2):  # least squares on the inliers, then on the refitted plane's inliers
        on = pts[best]
        centre = on.mean(axis=0)
        _, _, vt = np.linalg.svd(on - centre, full_matrices=False)
        normal = vt[2]
        best = np.abs((pts - centre) @ normal) < tol
    if normal @ centre > 0:
        normal = -normal
    residual = float(np.sqrt(np.mean(((on - centre) @ normal) ** 2)))
    return plane_through(centre, normal, residual, 0.0)


def parse_floor(text: str) -> list[tuple[float, float]]:
    """``X,Y,X,Y,X,Y,X,Y`` (the four corners, photo pixels); :class:`CepbError` saying what is wrong."""
    parts = text.split(",")
    try:
        values = [float(p) for p in parts]
    except ValueError:
        raise CepbError(f"the floor is X,Y,X,Y,X,Y,X,Y (four corners), got {text!r}") from None
    if len(values) != 8 or not all(math.isfinite(v) for v in values):
        raise CepbError(f"the floor is X,Y,X,Y,X,Y,X,Y (four corners, eight numbers), got {text!r}")
    return [(values[i], values[i + 1]) for i in range(0, 8, 2)]
