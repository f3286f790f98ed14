"""The overlay picture: the starting photo with every outline coloured by its occluded fraction.

Drawn back to front (the front-most object last, so its fill covers what it hides),
each object is filled semi-transparently and outlined in
:func:`~cepb_annotate.core.colors.occlusion_color` of
its occluded fraction, and labelled ``#<depth rank> <name> <occluded %>`` on the
largest part of what is visible of it. A legend box in the emptiest corner gives the
scene's numbers (gamma, clutter %, scene difficulty, achievable maximum, the score
when recorded), the colour bar and the hidden objects.

Size: the picture's long side is the photo's, clamped to ``[min_side, max_side]``
(large photos are shrunk, small ones enlarged so the text stays legible); outlines
are scaled from the run's image size to the picture. Every string from a file is
drawn as plain text.
"""

from __future__ import annotations

import math
from functools import lru_cache
from collections.abc import Iterable, Mapping, Sequence

import numpy as np
from PIL import Image as PILImage
from PIL import ImageDraw, ImageFont
from shapely import affinity
from shapely import ops as shapely_ops
from shapely.errors import ShapelyError
from shapely.geometry import Polygon, box
from shapely.geometry.base import BaseGeometry

from cepb_annotate.core.colors import LABEL_COLOR, PREDICTION_COLOR, hatch_mask, occlusion_color, occlusion_colors
from cepb_annotate.core.occlusion import outline_to_geometry
from cepb_annotate.core.model import Instance, Outline, Run, VisionView
from cepb_annotate.core.phases import AttemptReport
from cepb_annotate.core.scoring import ObjectReport, RunReport

Font = ImageFont.FreeTypeFont | ImageFont.ImageFont
Box = tuple[float, float, float, float]
"""x0, y0, x1, y1 in picture pixels."""
Drawn = Sequence[tuple[Instance, ObjectReport]]
"""The objects drawn, with their reports."""

# --- fonts and sizes ------------------------------------------------------------------------

FILL_OPACITY = 0.35
HATCH_OPACITY = 0.8
"""The stripes of an object's hatching (between them the photo shows untouched)."""
"""How much of an object's colour covers the photo inside its outline."""


@lru_cache(maxsize=32)
def _font(size: int, bold: bool = False) -> Font:
    # DejaVu covers Greek and most Latin scripts; Pillow's bundled font is the fallback.
    for name in (("DejaVuSans-Bold.ttf",) if bold else ()) + ("DejaVuSans.ttf",):
        try:
            return ImageFont.truetype(name, size)
        except OSError:
            continue
    return ImageFont.load_default(size=size)


def _shorten(text: str, limit: int) -> str:
    text = " ".join(str(text).split())
    return text if len(text) <= limit else text[: limit - 1] + "…"


def _percent(x: float | None) -> str:
    return "? %" if x is None else f"{round(100 * x):d} %"


# --- the picture ------------------------------------------------------------------------------


def overlay_size(width: int, height: int, *, max_side: int = 2400, min_side: int = 1024) -> tuple[int, int]:
    """(width, height) of the overlay of a photo: the same shape, long side clamped to [min_side, max_side]."""
    long_side = max(width, height)
    scale = min(max_side / long_side, max(1.0, min_side / long_side))
    return max(1, round(width * scale)), max(1, round(height * scale))


def render_overlay(
    photo_pixels: np.ndarray,
    run: Run,
    report: RunReport,
    *,
    max_side: int = 2400,
    min_side: int = 1024,
    note: str | None = None,
) -> np.ndarray:
    """The annotated picture of one run, as an H x W x 3 uint8 RGB array.

    Args:
        photo_pixels: the upright photo (H x W x 3 uint8), or a neutral background of
            the same size when the photo is missing.
        run: the run whose instances are drawn (outlines in ``run.image`` pixels).
        report: its :class:`cepb_annotate.core.scoring.RunReport`.
        max_side, min_side: the long side of the result is the photo's, clamped to this range.
        note: one more line for the legend (e.g. that the photo is missing).
    """
    h0, w0 = photo_pixels.shape[:2]
    size = overlay_size(w0, h0, max_side=max_side, min_side=min_side)
    base = PILImage.fromarray(np.ascontiguousarray(photo_pixels[..., :3]), "RGB")
    if size != (w0, h0):
        base = base.resize(size, PILImage.Resampling.LANCZOS)
    sx, sy = size[0] / max(1, run.image.width), size[1] / max(1, run.image.height)
    unit = max(size) / 1000.0  # one "point" of line width and text size
    by_uid = {o.uid: o for o in report.objects}
    drawn = [
        (inst, by_uid[inst.uid])
        for inst in run.instances
        if inst.uid in by_uid and not by_uid[inst.uid].hidden and inst.outline
    ]
    drawn.sort(key=lambda pair: -pair[0].depth)  # back first, front-most last
    for inst, obj in drawn:
        _fill_and_outline(base, inst.outline, sx, sy, occlusion_color(obj.occlusion), unit)
    layer = PILImage.new("RGBA", size, (0, 0, 0, 0))
    draw = ImageDraw.Draw(layer)
    shapes = _scaled_geometries(drawn, sx, sy)
    legend = _legend_image(report, unit, note)
    lx, ly = _emptiest_corner(legend.width, legend.height, size, shapes, margin=max(4, round(10 * unit)))
    _draw_labels(draw, drawn, shapes, size, unit, avoid=(lx, ly, lx + legend.width, ly + legend.height))
    layer.alpha_composite(legend, dest=(lx, ly))
    return np.asarray(PILImage.alpha_composite(base.convert("RGBA"), layer).convert("RGB"))


def _rings(outline: Outline, sx: float, sy: float) -> Iterable[list[tuple[float, float]]]:
    """Every ring (exteriors and holes) in picture pixels."""
    for part in outline:
        for ring in part:
            yield [(x * sx, y * sy) for x, y in ring]


def _fill_and_outline(base: PILImage.Image, outline: Outline, sx: float, sy: float,
                      color: tuple[int, int, int], unit: float) -> None:
    rings = list(_rings(outline, sx, sy))
    xs = [x for ring in rings for x, _ in ring]
    ys = [y for ring in rings for _, y in ring]
    x0, y0 = max(0, math.floor(min(xs))), max(0, math.floor(min(ys)))
    x1, y1 = min(base.width, math.ceil(max(xs)) + 1), min(base.height, math.ceil(max(ys)) + 1)
    if x1 > x0 and y1 > y0:
        # The fill: a mask over the outline's box (exteriors on, holes off) pasted through the colour.
        # Hatched: the stripes carry the occlusion colour, the object's own colour shows between them.
        mask = PILImage.new("L", (x1 - x0, y1 - y0), 0)
        mdraw = ImageDraw.Draw(mask)
        alpha = round(255 * HATCH_OPACITY)
        for part in outline:
            for k, ring in enumerate(part):
                mdraw.polygon([(x * sx - x0, y * sy - y0) for x, y in ring], fill=alpha if k == 0 else 0)
        stripes = hatch_mask(x1 - x0, y1 - y0, max(6, round(9 * unit)), x0=x0, y0=y0)
        mask = PILImage.fromarray(np.where(stripes, np.asarray(mask), 0).astype(np.uint8), "L")
        base.paste(color, (x0, y0, x1, y1), mask)
    draw = ImageDraw.Draw(base)
    width = max(2, round(2.5 * unit))
    halo = width + 2 * max(1, round(unit))
    for pts in rings:
        closed = pts + pts[:1]
        # A dark halo under the coloured line keeps it visible on any background.
        draw.line(closed, fill=(20, 20, 20), width=halo, joint="curve")
        draw.line(closed, fill=color, width=width, joint="curve")


def _scaled_geometries(drawn: Drawn, sx: float, sy: float) -> dict[str, BaseGeometry]:
    out: dict[str, BaseGeometry] = {}
    for inst, _ in drawn:
        geom = outline_to_geometry(inst.outline)
        out[inst.uid] = affinity.scale(geom, sx, sy, origin=(0, 0)) if not geom.is_empty else geom
    return out


def _visible_anchor(uid: str, depth: int, drawn: Drawn, shapes: Mapping[str, BaseGeometry]) -> tuple[float, float] | None:
    """A point well inside the largest visible piece of an object (or of its outline)."""
    geom = shapes[uid]
    if geom.is_empty:
        return None
    front = [shapes[i.uid] for i, _ in drawn if i.uid != uid and i.depth < depth and not shapes[i.uid].is_empty]
    visible = geom.difference(shapely_ops.unary_union(front)) if front else geom
    target = visible if visible.area > 0.02 * geom.area else geom
    pieces = list(target.geoms) if hasattr(target, "geoms") else [target]
    polys = [p for p in pieces if isinstance(p, Polygon) and p.area > 0]
    if not polys:
        p = geom.representative_point()
        return p.x, p.y
    largest = max(polys, key=lambda p: p.area)
    try:
        p = shapely_ops.polylabel(largest, tolerance=max(1.0, math.sqrt(largest.area) / 50))
    except (ValueError, ShapelyError):  # polylabel rejects some degenerate shapes; any interior point will do
        p = largest.representative_point()
    return p.x, p.y


def _text_size(font: Font, text: str) -> tuple[int, int]:
    left, top, right, bottom = font.getbbox(text)  # whole pixels for a FreeType font
    return int(right - left), int(bottom - top)


def _draw_labels(draw: ImageDraw.ImageDraw, drawn: Drawn, shapes: Mapping[str, BaseGeometry], size: tuple[int, int],
                 unit: float, *, avoid: Box) -> None:
    """One label per drawn object near its visible anchor, off the legend (``avoid``) and each other."""
    # Crowded scenes (the full set has 40 objects) get smaller labels, down to three quarters.
    crowd = min(1.0, max(0.75, math.sqrt(12 / max(1, len(drawn)))))
    font = _font(max(11, round(15 * unit * crowd)), bold=True)
    pad = max(3, round(5 * unit))
    placed: list[Box] = [avoid]
    boxes: dict[str, tuple[tuple[float, float], Box, str, tuple[int, int, int]]] = {}
    # Place the front-most first (it gets the best spot), draw the front-most last.
    for inst, obj in sorted(drawn, key=lambda pair: pair[0].depth):
        anchor = _visible_anchor(inst.uid, inst.depth, drawn, shapes)
        if anchor is None:
            continue
        text = f"#{obj.depth_rank} {_shorten(obj.name or obj.label, 28)} {_percent(obj.occlusion)}"
        tw, th = _text_size(font, text)
        swatch = th
        bw, bh = tw + swatch + 3 * pad, th + 2 * pad
        rect = _free_spot(anchor, bw, bh, size, placed)
        placed.append(rect)
        boxes[inst.uid] = (anchor, rect, text, occlusion_color(obj.occlusion))
    for inst, _ in drawn:
        if inst.uid not in boxes:
            continue
        anchor, (x0, y0, x1, y1), text, color = boxes[inst.uid]
        cx, cy = (x0 + x1) / 2, (y0 + y1) / 2
        if abs(cx - anchor[0]) > (x1 - x0) / 2 or abs(cy - anchor[1]) > (y1 - y0) / 2:
            r = max(2, round(3 * unit))
            lw = max(1, round(1.5 * unit))
            draw.line([anchor, (cx, cy)], fill=(20, 20, 20, 200), width=lw + 2)  # a halo for light photos
            draw.line([anchor, (cx, cy)], fill=(255, 255, 255, 240), width=lw)
            draw.ellipse([anchor[0] - r, anchor[1] - r, anchor[0] + r, anchor[1] + r], fill=color + (255,),
                         outline=(20, 20, 20, 255))
        draw.rounded_rectangle([x0, y0, x1, y1], radius=pad, fill=(15, 18, 22, 200), outline=color + (255,),
                               width=max(1, round(1.5 * unit)))
        side = y1 - y0 - 2 * pad  # the colour swatch
        draw.rectangle([x0 + pad, y0 + pad, x0 + pad + side, y0 + pad + side], fill=color + (255,))
        left, top, _, _ = font.getbbox(text)
        draw.text((x0 + 2 * pad + side - left, y0 + pad - top), text, font=font, fill=(255, 255, 255, 255))


def _free_spot(anchor: tuple[float, float], bw: float, bh: float, size: tuple[int, int], placed: Sequence[Box]) -> Box:
    """A box of the label's size centred near ``anchor``, inside the picture, off other labels."""
    w, h = size

    def at(cx: float, cy: float) -> tuple[float, float, float, float]:
        x0 = min(max(0.0, cx - bw / 2), max(0.0, w - bw))
        y0 = min(max(0.0, cy - bh / 2), max(0.0, h - bh))
        return x0, y0, x0 + bw, y0 + bh

    def clashes(r: Box) -> bool:
        return any(r[0] < q[2] and q[0] < r[2] and r[1] < q[3] and q[1] < r[3] for q in placed)

    ax, ay = anchor
    for dx in (0.0, -0.6, 0.6):  # straight above or below first, then shifted sideways
        for step in range(12):
            for dy in ((0,) if step == 0 else (step, -step)):
                rect = at(ax + dx * bw, ay + dy * bh * 1.1)
                if not clashes(rect):
                    return rect
    return at(ax, ay)


# --- the legend -------------------------------------------------------------------------------


def _num(value: float | None, fmt: str) -> str:
    return "not computed" if value is None else format(value, fmt)


def _legend_rows(report: RunReport) -> list[tuple[str, str]]:
    gamma = _num(report.gamma, ".3f")
    if report.gamma is not None and report.clutter_percentage is not None:
        gamma += f"  ({report.clutter_percentage:.1f} %)"
    rows = [
        ("Clutter factor γ", gamma),
        ("Scene difficulty D", _num(report.scene_difficulty, ".2f")),
        ("Achievable maximum", _num(report.max_score, ".2f")),
    ]
    if report.score is None:
        rows.append(("Score", "not recorded"))
    else:
        share = f"  ({_percent(report.normalized_score)} of max)" if report.normalized_score is not None else ""
        rows.append(("Score", f"{report.score:.2f}{share}"))
    if report.timed_score is not None:
        rows.append(("Timed score", f"{report.timed_score:.2f}"))
    return rows


def _legend_image(report: RunReport, unit: float, note: str | None) -> PILImage.Image:
    """The legend box (RGBA): the numbers of the scene, the colour bar, the hidden objects."""
    font, bold, small = _font(max(11, round(15 * unit))), _font(max(12, round(17 * unit)), True), \
        _font(max(10, round(12 * unit)))
    pad, gap = max(6, round(12 * unit)), max(2, round(5 * unit))
    title = _shorten(report.image, 40)
    rows = _legend_rows(report)
    hidden = [o.name or o.label for o in report.objects if o.hidden]
    footer = f"{len(report.objects)} objects · convention {report.convention.name}"
    if report.warnings:
        footer += f" · {len(report.warnings)} warning{'s' if len(report.warnings) != 1 else ''}"
    label_w = max(_text_size(font, k)[0] for k, _ in rows)
    value_w = max(_text_size(font, v)[0] for _, v in rows)
    inner = max(label_w + 2 * pad + value_w, _text_size(bold, title)[0], _text_size(small, footer)[0],
                round(260 * unit))
    hidden_lines = _wrap("Hidden (100 % occluded): " + ", ".join(hidden), small, inner) if hidden else []
    note_lines = _wrap(note, small, inner) if note else []
    line_h = _text_size(font, "Ag")[1] + gap
    small_h = _text_size(small, "Ag")[1] + gap
    bar_h = max(8, round(14 * unit))
    height = (pad + _text_size(bold, "Ag")[1] + 2 * gap + line_h * len(rows) + gap + small_h + bar_h
              + gap + small_h + small_h * (len(hidden_lines) + len(note_lines)) + gap + small_h + pad)
    width = inner + 2 * pad
    image = PILImage.new("RGBA", (width + 1, height + 1), (0, 0, 0, 0))
    draw = ImageDraw.Draw(image)
    x0, y0 = 0, 0
    draw.rounded_rectangle([x0, y0, x0 + width, y0 + height], radius=pad, fill=(250, 250, 248, 232),
                           outline=(60, 60, 60, 255), width=max(1, round(unit)))
    ink, grey = (25, 25, 25, 255), (90, 90, 90, 255)
    x, y = x0 + pad, y0 + pad
    _text(draw, (x, y), title, bold, ink)
    y += _text_size(bold, "Ag")[1] + 2 * gap
    for key, value in rows:
        _text(draw, (x, y), key, font, grey)
        _text(draw, (x + inner - _text_size(font, value)[0], y), value, font, ink)
        y += line_h
    y += gap
    _text(draw, (x, y), "Occluded fraction of each outline", small, grey)
    y += small_h
    ramp = occlusion_colors(np.linspace(0.0, 1.0, max(2, int(inner))))
    for i, (r, g, b) in enumerate(ramp):
        draw.line([(x + i, y), (x + i, y + bar_h)], fill=(int(r), int(g), int(b), 255))
    draw.rectangle([x - 1, y - 1, x + inner, y + bar_h + 1], outline=(60, 60, 60, 255), width=1)  # framed outside
    y += bar_h + gap
    for k, tick in enumerate(("0 %", "25 %", "50 %", "75 %", "100 %")):
        tw = _text_size(small, tick)[0]
        tx = x + inner * k / 4 - tw * k / 4  # first tick left-aligned, last right-aligned
        _text(draw, (tx, y), tick, small, grey)
    y += small_h
    for line in hidden_lines:
        _text(draw, (x, y), line, small, ink)
        y += small_h
    for line in note_lines:
        _text(draw, (x, y), line, small, (170, 20, 30, 255))
        y += small_h
    y += gap
    _text(draw, (x, y), footer, small, grey)
    return image


def _text(draw: ImageDraw.ImageDraw, xy: tuple[float, float], text: str, font: Font, fill: tuple[int, ...]) -> None:
    left, top, _, _ = font.getbbox(text)
    draw.text((xy[0] - left, xy[1] - top), text, font=font, fill=fill)


def _wrap(text: str, font: Font, width: float) -> list[str]:
    """Greedy word wrap to ``width`` pixels (no wrapping when width is 0)."""
    lines: list[str] = []
    for word in text.split(" "):
        trial = f"{lines[-1]} {word}" if lines else word
        if lines and (width <= 0 or _text_size(font, trial)[0] <= width):
            lines[-1] = trial
        else:
            lines.append(word)
    return lines


def _emptiest_corner(width: int, height: int, size: tuple[int, int], shapes: Mapping[str, BaseGeometry], *,
                     margin: int) -> tuple[int, int]:
    """Where the legend covers no outline: a corner when one is free (top-left first),
    else any free place on a grid over the picture, else the place covering the least."""
    w, h = size
    corners = [(margin, margin), (w - width - margin, margin), (margin, h - height - margin),
               (w - width - margin, h - height - margin)]
    union = shapely_ops.unary_union([g for g in shapes.values() if not g.is_empty]) if shapes else None
    if union is None or union.is_empty:
        return max(0, corners[0][0]), max(0, corners[0][1])
    step = max(8, max(w, h) // 24)
    grid = [(x, y) for y in range(margin, max(margin, h - height - margin) + 1, step)
            for x in range(margin, max(margin, w - width - margin) + 1, step)]
    covered = 0.0
    best, least = corners[0], math.inf
    for c in (*corners, *grid):
        covered = union.intersection(box(c[0], c[1], c[0] + width, c[1] + height)).area
        if covered < least:
            best, least = c, covered
        if covered == 0:
            break
    return max(0, best[0]), max(0, best[1])


# --- Vision photos ----------------------------------------------------------------------------

def render_vision_overlay(
    photo_pixels: np.ndarray,
    view: VisionView,
    attempt: AttemptReport,
    *,
    max_side: int = 2400,
    min_side: int = 1024,
    note: str | None = None,
) -> np.ndarray:
    """A Vision photo with the labelled instance (filled, green) and the prediction (outlined,
    purple: its region, or its box), and a legend: the object, the configuration, the IoU
    and whether it counts as detected."""
    h0, w0 = photo_pixels.shape[:2]
    size = overlay_size(w0, h0, max_side=max_side, min_side=min_side)
    base = PILImage.fromarray(np.ascontiguousarray(photo_pixels[..., :3]), "RGB")
    if size != (w0, h0):
        base = base.resize(size, PILImage.Resampling.LANCZOS)
    sx, sy = size[0] / max(1, view.image.width), size[1] / max(1, view.image.height)
    unit = max(size) / 1000.0
    shapes: dict[str, BaseGeometry] = {}
    if view.instance is not None and view.instance.outline:
        _fill_and_outline(base, view.instance.outline, sx, sy, LABEL_COLOR, unit)
        shapes["label"] = affinity.scale(outline_to_geometry(view.instance.outline), sx, sy, origin=(0, 0))
    pred = view.prediction
    if pred is not None:
        draw = ImageDraw.Draw(base)
        width = max(2, round(2.5 * unit))
        if pred.region:
            rings = list(_rings(pred.region, sx, sy))
        else:
            x, y, w, h = pred.box or (0.0, 0.0, 0.0, 0.0)
            rings = [[(x * sx, y * sy), ((x + w) * sx, y * sy), ((x + w) * sx, (y + h) * sy), (x * sx, (y + h) * sy)]]
        for pts in rings:
            draw.line(pts + pts[:1], fill=(20, 20, 20), width=width + 2 * max(1, round(unit)), joint="curve")
            draw.line(pts + pts[:1], fill=PREDICTION_COLOR, width=width, joint="curve")
    rows = [("Object", attempt.name or attempt.label or "not labelled"),
            ("Configuration", attempt.configuration or "not named")]
    if pred is None:
        rows.append(("Prediction", "none"))
    else:
        score = "" if pred.score is None else f" ({pred.score:.2f})"
        rows.append(("Prediction", f"{pred.label}{score}"))
    rows.append(("IoU", "-" if attempt.iou is None else f"{attempt.iou:.3f} ({attempt.iou_kind})"))
    verdict = {True: "detected", False: "not identified", None: "not scored"}[attempt.success]
    if attempt.cause == "wrong_class" and pred is not None:
        verdict += f": taken for {pred.label}"
    rows.append(("Result", verdict))
    legend = _vision_legend(view.image.file_name, rows, unit, note)
    layer = PILImage.new("RGBA", size, (0, 0, 0, 0))
    lx, ly = _emptiest_corner(legend.width, legend.height, size, shapes, margin=max(4, round(10 * unit)))
    layer.alpha_composite(legend, dest=(lx, ly))
    return np.asarray(PILImage.alpha_composite(base.convert("RGBA"), layer).convert("RGB"))


def _vision_legend(title: str, rows: list[tuple[str, str]], unit: float, note: str | None) -> PILImage.Image:
    font, bold, small = _font(max(11, round(15 * unit))), _font(max(12, round(17 * unit)), True), \
        _font(max(10, round(12 * unit)))
    pad, gap = max(6, round(12 * unit)), max(2, round(5 * unit))
    title = _shorten(title, 40)
    rows = [(k, _shorten(v, 40)) for k, v in rows]
    label_w = max(_text_size(font, k)[0] for k, _ in rows)
    value_w = max(_text_size(font, v)[0] for _, v in rows)
    inner = max(label_w + 2 * pad + value_w, _text_size(bold, title)[0], round(260 * unit))
    key_lines = ["green: the labelled instance, purple: the prediction"]
    note_lines = _wrap(note, small, inner) if note else []
    line_h = _text_size(font, "Ag")[1] + gap
    small_h = _text_size(small, "Ag")[1] + gap
    height = pad + _text_size(bold, "Ag")[1] + 2 * gap + line_h * len(rows) + small_h * (1 + len(note_lines)) + pad
    width = inner + 2 * pad
    image = PILImage.new("RGBA", (width + 1, height + 1), (0, 0, 0, 0))
    draw = ImageDraw.Draw(image)
    draw.rounded_rectangle([0, 0, width, height], radius=pad, fill=(250, 250, 248, 232), outline=(60, 60, 60, 255),
                           width=max(1, round(unit)))
    ink, grey = (25, 25, 25, 255), (90, 90, 90, 255)
    x, y = pad, pad
    _text(draw, (x, y), title, bold, ink)
    y += _text_size(bold, "Ag")[1] + 2 * gap
    for key, value in rows:
        _text(draw, (x, y), key, font, grey)
        _text(draw, (x + inner - _text_size(font, value)[0], y), value, font, ink)
        y += line_h
    for line in key_lines:
        _text(draw, (x, y), _shorten(line, 80), small, grey)
        y += small_h
    for line in note_lines:
        _text(draw, (x, y), line, small, (170, 20, 30, 255))
        y += small_h
    return image
