"""Pictures of a synthetic clutter scene: an RGB photo, a D435-style depth image, masks.

The renderer is a z-buffer: per pixel the surface nearest the camera wins
(:func:`cepb_annotate.synth.visibility.object_depth`, the same surfaces and the same tie
rule the geometry-only path uses for the depth ranks), so the photo, the depth image and
the label image agree with each other and with the ranks. It fills four buffers: the
nearest surface's distance, its colour (printed textures included; a glass object tints
the opaque surface behind it), its shininess and the label image (which object is seen
where). Shading then comes from the height map alone: normals from its gradient
(Lambert light from the upper left, a specular term for shiny materials), soft shadows
marched along the light direction, and a little ambient occlusion in the crevices. The
clear box's walls and rim are drawn as faint tints and highlights, then the camera's
vignetting, blur and sensor noise are applied.

Every object's region in the label image lies within its amodal silhouette
(:attr:`synth.SynthScene.silhouettes`, rasterised by the pixel-centre rule as
:attr:`Rendering.masks`). Where the single-rank model cannot say who shows (a pair seen
both ways, a broken cycle), the scene's visibility report counts the pixels.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from shapely.geometry.base import BaseGeometry

from cepb_annotate.synth.generator import PlacedObject, SynthScene
from cepb_annotate.synth.looks import PartLook, look_of, texture
from cepb_annotate.synth.shapes import Part
from cepb_annotate.synth.visibility import object_depth, open_top_inside, raster_mask

LIGHT = np.array([-0.38, -0.48, 0.79]) / np.linalg.norm([-0.38, -0.48, 0.79])
"""Direction towards the light (x right, y down the photo, z up to the camera)."""

_SHIFT = 4  # cv2 fixed-point bits: sub-pixel polygon filling


@dataclass(frozen=True)
class Rendering:
    """The pictures of one scene (all photo-sized)."""

    rgb: np.ndarray
    """(H, W, 3) uint8, RGB."""
    depth_mm: np.ndarray
    """(H, W) uint16: distance along the optical axis in mm; 0 = no reading (as the D435)."""
    masks: tuple[np.ndarray, ...]
    """Per object (in the scene's drop order): its amodal silhouette, (H, W) bool."""
    visible: np.ndarray
    """(H, W) int16: the index of the object seen at each pixel, -1 for none."""


def _fixed(pts: np.ndarray, offset: tuple[int, int] = (0, 0)) -> np.ndarray:
    # Pixel i spans [i, i + 1): cv2 puts pixel centres on integers, hence the 0.5.
    return np.round((pts - 0.5 - offset) * (1 << _SHIFT)).astype(np.int32)


def _fill(img: np.ndarray, polys: list[np.ndarray], value: float | list[float], offset: tuple[int, int] = (0, 0)) -> None:
    cv2.fillPoly(img, [_fixed(p, offset) for p in polys], value, lineType=cv2.LINE_8, shift=_SHIFT)


def _hull(pts: np.ndarray) -> np.ndarray:
    return cv2.convexHull(pts.astype(np.float32)).reshape(-1, 2).astype(float)


def geometry_mask(geom: BaseGeometry, shape: tuple[int, int]) -> np.ndarray:
    """A shapely (Multi)Polygon rasterised by the pixel-centre rule over the whole photo
    (:func:`cepb_annotate.synth.visibility.raster_mask`)."""
    return raster_mask(geom, shape)


def _table(h: int, w: int, rng: np.random.Generator) -> np.ndarray:
    """A grey laminate worktop: fine speckle, a faint mottle, brighter towards the light."""
    mottle = cv2.GaussianBlur(rng.normal(0, 1, (h // 8, w // 8)).astype(np.float32), (0, 0), 3)
    mottle = cv2.resize(mottle / (mottle.std() + 1e-6), (w, h))
    speckle = cv2.GaussianBlur(rng.normal(0, 1, (h, w)).astype(np.float32), (0, 0), 0.8)
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
    falloff = 1.06 - 0.12 * (xx / w + yy / h) / 2
    img = np.empty((h, w, 3), np.float32)
    img[:] = np.array([0.60, 0.61, 0.60], np.float32)
    return img * (falloff * (1 + 0.012 * mottle + 0.025 * speckle))[..., None]


def _box_outline(scene: SynthScene, size: tuple[float, float], z: float) -> np.ndarray:
    w, h = size
    pts = np.array([[-w / 2, -h / 2, z], [w / 2, -h / 2, z], [w / 2, h / 2, z], [-w / 2, h / 2, z]])
    return scene.setup.camera.project(pts)


@dataclass
class _Buffers:
    """The z-buffer the objects are painted into (photo-sized)."""

    depth: np.ndarray
    """Distance of the nearest surface so far (inf: the floor or the table)."""
    visible: np.ndarray
    albedo: np.ndarray
    """The colour of the nearest surface."""
    behind: np.ndarray
    """The colour of the nearest opaque surface (seen through a glass in front of it)."""
    opaque_depth: np.ndarray
    shiny: np.ndarray


def _paint_object(scene: SynthScene, index: int, mask: np.ndarray, roi: tuple[int, int, int, int],
                  bufs: _Buffers, rng: np.random.Generator) -> None:
    """Paint one object where it is the nearest surface: depth, colour, shininess."""
    x0, y0, x1, y1 = roi
    obj = scene.objects[index]
    cam = scene.setup.camera
    ta = bufs.albedo[y0:y1, x0:x1].copy()
    ts = np.zeros((y1 - y0, x1 - x0), np.float32)
    look = look_of(obj.catalog_id)
    for k, part in enumerate(obj.pose.parts):
        pl = look.part(k)
        layers = obj.part_points(part)
        px = [cam.project(layer) for layer in layers]
        color = np.array(pl.color, np.float32) / 255
        side = cv2.convexHull(np.concatenate(px).astype(np.float32)).reshape(-1, 2)
        _fill(ta, [side], (color * 0.8).tolist(), (x0, y0))
        _fill(ts, [side], pl.shiny, (x0, y0))
        _texture_part(obj, part, pl, layers, px, ta, (x0, y0), rng)
        if part.open_top:
            # Looking into a cup or bowl: a darker inside, down to near its bottom.
            _fill(ta, [open_top_inside(cam, obj, part)], (color * 0.62).tolist(), (x0, y0))
    rr, cc = np.nonzero(mask[y0:y1, x0:x1])
    depth = object_depth(cam, obj, cc + x0, rr + y0)
    colour = ta[rr, cc]
    glass = look.part(0).material == "glass"
    # Drop order: a later object wins a tie, as in the geometry-only path.
    win = depth <= bufs.depth[rr + y0, cc + x0]
    wr, wc = rr[win] + y0, cc[win] + x0
    bufs.depth[wr, wc] = depth[win]
    bufs.visible[wr, wc] = index
    bufs.albedo[wr, wc] = colour[win]
    bufs.shiny[wr, wc] = ts[rr[win], cc[win]]
    if not glass:
        front = depth <= bufs.opaque_depth[rr + y0, cc + x0]
        fr, fc = rr[front] + y0, cc[front] + x0
        bufs.opaque_depth[fr, fc] = depth[front]
        bufs.behind[fr, fc] = colour[front]


def _texture_part(obj: PlacedObject, part: Part, pl: PartLook, layers: np.ndarray, px: list[np.ndarray], ta: np.ndarray,
                  offset: tuple[int, int], rng: np.random.Generator) -> None:
    """Map the part's texture onto its widest (then highest) layer."""
    scales = [sx * sy for _, sx, sy in part.layers]
    best = max(range(len(scales)), key=lambda i: (round(scales[i], 3), i))
    fp = np.asarray(part.footprint, float)
    lo, hi = fp.min(axis=0), fp.max(axis=0)
    size = hi - lo
    if size.min() < 3:
        return
    pl_top = pl
    if obj.pose.name == "upright" and pl.material in ("bands", "print", "glass"):
        # Seen from above a standing can or bottle shows its lid, not its label.
        pl_top = PartLook((174, 176, 178), "lid", shiny=0.7)
    tex = texture(pl_top, (float(size[0]), float(size[1])), rng)
    th_, tw_ = tex.shape[:2]
    # The footprint's bounding rectangle at the chosen layer, through the camera.
    z, sx, sy = part.layers[best]
    centre = fp.mean(axis=0)
    corners = np.array([[lo[0], lo[1]], [hi[0], lo[1]], [hi[0], hi[1]], [lo[0], hi[1]]])
    corners = (corners - centre) * (sx, sy) + centre
    world = np.column_stack((obj.footprint_world(corners), np.full(4, obj.base + z)))
    dst = _project_like(px, layers, best, world)
    src = np.array([[0, 0], [tw_, 0], [tw_, th_], [0, th_]], np.float32)
    hmat = cv2.getPerspectiveTransform(src, (dst - 0.5 - offset).astype(np.float32))
    h, w = ta.shape[:2]
    warped = cv2.warpPerspective(tex, hmat, (w, h), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_TRANSPARENT,
                                 dst=np.zeros((h, w, 3), np.float32))
    region = np.zeros((h, w), np.uint8)
    _fill(region, [px[best]], 1, offset)
    sel = region.astype(bool)
    ta[sel] = warped[sel]


def _project_like(px: list[np.ndarray], layers: np.ndarray, k: int, world: np.ndarray) -> np.ndarray:
    """Project world points with the affine-in-depth map the layer ``k`` used.

    All points of one layer share a height, so its projection is a fixed scale and shift
    of x, y; fitting it from the layer's own points avoids passing the camera around.
    """
    src = layers[k][:, :2]
    dst = px[k]
    a = np.column_stack((src, np.ones(len(src))))
    coef, *_ = np.linalg.lstsq(a, dst, rcond=None)
    return np.column_stack((world[:, :2], np.ones(len(world)))) @ coef


def _shade(scene: SynthScene, height: np.ndarray, albedo: np.ndarray, shiny: np.ndarray) -> np.ndarray:
    cam = scene.setup.camera
    mm_per_px = (cam.above_floor_mm - height) / cam.fx
    hs = cv2.GaussianBlur(height, (0, 0), 1.5)
    gx = cv2.Sobel(hs, cv2.CV_32F, 1, 0, ksize=3) / 8 / mm_per_px
    gy = cv2.Sobel(hs, cv2.CV_32F, 0, 1, ksize=3) / 8 / mm_per_px
    gx, gy = np.clip(gx, -3, 3), np.clip(gy, -3, 3)
    norm = np.sqrt(gx * gx + gy * gy + 1)
    nx, ny, nz = -gx / norm, -gy / norm, 1 / norm
    lambert = np.clip(nx * LIGHT[0] + ny * LIGHT[1] + nz * LIGHT[2], 0, 1)
    half = LIGHT + np.array([0, 0, 1.0])
    half /= np.linalg.norm(half)
    spec = np.clip(nx * half[0] + ny * half[1] + nz * half[2], 0, 1) ** 60 * shiny
    # Soft shadows: march towards the light; a pixel is shadowed when the pile rises above the ray.
    dx, dy = -LIGHT[0], -LIGHT[1]
    step = 3.0
    tan_elev = LIGHT[2] / np.hypot(LIGHT[0], LIGHT[1])
    h, w = height.shape
    shadow = np.zeros_like(height)
    for s in range(1, 40):
        ox, oy = int(round(-dx * s * step)), int(round(-dy * s * step))
        shifted = np.full_like(height, 0.0)
        ys, yd = (slice(oy, h), slice(0, h - oy)) if oy >= 0 else (slice(0, h + oy), slice(-oy, h))
        xs, xd = (slice(ox, w), slice(0, w - ox)) if ox >= 0 else (slice(0, w + ox), slice(-ox, w))
        shifted[yd, xd] = height[ys, xs]
        rise = shifted - height - s * step * mm_per_px * tan_elev
        shadow = np.maximum(shadow, np.clip(rise / 6.0, 0, 1))
    shadow = cv2.GaussianBlur(shadow, (0, 0), 5)
    ao = np.clip((cv2.GaussianBlur(height, (0, 0), 18) - height) / 50.0, 0, 1)
    light = (0.42 + 0.7 * lambert * (1 - 0.55 * shadow)) * (1 - 0.45 * ao)
    return albedo * light[..., None] + (spec * (1 - shadow))[..., None]


def _box_overlay(scene: SynthScene, img: np.ndarray, height: np.ndarray, visible: np.ndarray) -> None:
    """The clear box: faintly tinted walls, a bright rim, highlights on the edges.

    Objects are inside the box, so they hide its walls; the rim hides what lies lower
    than the rim."""
    box = scene.setup.box
    floor = _box_outline(scene, box.floor, 0.0)
    rim = _box_outline(scene, box.rim, box.wall_mm)
    inner_rim = _box_outline(scene, (box.rim[0] - 16, box.rim[1] - 16), box.wall_mm)
    walls = np.zeros(img.shape[:2], np.uint8)
    for k in range(4):
        quad = np.array([floor[k], floor[(k + 1) % 4], rim[(k + 1) % 4], rim[k]])
        _fill(walls, [quad], 1)
    _fill(walls, [floor], 0)
    free = visible < 0
    below_rim = height < box.wall_mm
    wall = walls.astype(bool) & free
    img[wall] = img[wall] * 0.9 + np.array([0.86, 0.9, 0.94], np.float32) * 0.1
    lip = np.zeros(img.shape[:2], np.uint8)
    _fill(lip, [rim], 1)
    _fill(lip, [inner_rim], 0)
    band = lip.astype(bool) & below_rim
    img[band] = img[band] * 0.55 + np.array([0.93, 0.95, 0.97], np.float32) * 0.45
    lines = np.zeros(img.shape[:2], np.float32)
    cv2.polylines(lines, [_fixed(floor)], True, 1.0, 1, cv2.LINE_AA, _SHIFT)
    for k in range(4):
        cv2.line(lines, tuple(_fixed(floor[k])), tuple(_fixed(rim[k])), 0.6, 2, cv2.LINE_AA, _SHIFT)
    lines *= free
    rim_lines = np.zeros(img.shape[:2], np.float32)
    cv2.polylines(rim_lines, [_fixed(rim)], True, 1.0, 2, cv2.LINE_AA, _SHIFT)
    cv2.polylines(rim_lines, [_fixed(inner_rim)], True, 1.0, 1, cv2.LINE_AA, _SHIFT)
    lines = np.asarray(cv2.GaussianBlur(lines + rim_lines * below_rim, (0, 0), 1.6))
    # Reflections on the walls: brightest near the rim, fading towards the floor.
    glow = cv2.GaussianBlur(lip.astype(np.float32), (0, 0), 14) * wall
    img += (lines * 0.16 + glow * 0.10)[..., None]


def render_scene(scene: SynthScene, *, seed: int | None = None) -> Rendering:
    """Render a scene; the same scene (and seed) always gives the same pictures."""
    cam = scene.setup.camera
    h, w = cam.height, cam.width
    rng = np.random.default_rng([scene.seed, scene.index, 7 if seed is None else seed])
    albedo = _table(h, w, rng)
    floor = _box_outline(scene, scene.setup.box.floor, 0.0)
    floor_mask = np.zeros((h, w), np.uint8)
    _fill(floor_mask, [floor], 1)
    fm = floor_mask.astype(bool)
    albedo[fm] = albedo[fm] * 0.85 + np.array([0.86, 0.88, 0.9], np.float32) * 0.15
    masks = tuple(raster_mask(g, (h, w)) for g in scene.silhouettes)
    bufs = _Buffers(depth=np.full((h, w), np.inf), visible=np.full((h, w), -1, np.int16), albedo=albedo,
                    behind=albedo.copy(), opaque_depth=np.full((h, w), np.inf), shiny=np.zeros((h, w), np.float32))
    for i, geom in enumerate(scene.silhouettes):
        if geom.is_empty:
            continue
        bx0, by0, bx1, by1 = geom.bounds
        roi = (max(int(bx0) - 1, 0), max(int(by0) - 1, 0), min(int(bx1) + 2, w), min(int(by1) + 2, h))
        _paint_object(scene, i, masks[i], roi, bufs, rng)
    visible = bufs.visible
    glass = np.zeros((h, w), bool)
    for i, obj in enumerate(scene.objects):
        if look_of(obj.catalog_id).part(0).material == "glass":
            glass |= visible == i
    # A glass object shows what lies behind it, tinted.
    albedo[glass] = 0.55 * bufs.behind[glass] + 0.45 * albedo[glass]
    seen = visible >= 0
    height = np.zeros((h, w), np.float32)
    height[seen] = (cam.above_floor_mm - bufs.depth[seen]).astype(np.float32)
    shiny = bufs.shiny
    img = _shade(scene, height, albedo, shiny)
    _box_overlay(scene, img, height, visible)
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
    r2 = ((xx - w / 2) ** 2 + (yy - h / 2) ** 2) / ((w / 2) ** 2 + (h / 2) ** 2)
    img *= (1 - 0.28 * r2)[..., None]
    img = cv2.GaussianBlur(img, (0, 0), 0.6)
    img += rng.normal(0, 0.012, img.shape).astype(np.float32)
    rgb = np.clip(img * 255 + 0.5, 0, 255).astype(np.uint8)
    return Rendering(rgb, _depth(scene, height, visible, rng), masks, visible)


def _depth(scene: SynthScene, height: np.ndarray, visible: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Depth in mm with the D435's habits: noise growing with range, holes at steep edges."""
    z = scene.setup.camera.above_floor_mm - height
    z = z + rng.normal(0, 1, z.shape) * (0.6 + 0.002 * z)
    k = np.ones((5, 5), np.uint8)
    edge = (cv2.dilate(height, k) - cv2.erode(height, k)) > 25
    holes = edge & (rng.random(z.shape) < 0.6)
    glass = np.zeros_like(holes)
    for i, obj in enumerate(scene.objects):
        if look_of(obj.catalog_id).part(0).material == "glass":
            glass |= (visible == i) & (rng.random(z.shape) < 0.5)
    out = np.clip(np.round(z), 0, 65535).astype(np.uint16)
    out[holes | glass] = 0
    return out


def depth_png(depth_mm: np.ndarray) -> bytes:
    """A 16-bit greyscale PNG of a depth image (mm), the D435's file format."""
    ok, buf = cv2.imencode(".png", depth_mm)
    if not ok:  # cv2 only fails on impossible arrays (wrong dtype/shape)
        raise ValueError("could not encode the depth image")
    return buf.tobytes()
