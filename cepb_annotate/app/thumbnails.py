"""Small pictures of the catalog objects for the object chooser, drawn, never downloaded.

Each picture is the object's most common resting pose seen from above, from the shape
table (:mod:`cepb_annotate.core.shape_table`: the parts' convex silhouettes, to scale
within the picture) in the colours of the synthetic scenes' looks
(:mod:`cepb_annotate.synth.looks`), as a small PNG. :func:`chooser_html` lays the pictures
of the objects the filter lists out as a grid of fixed height (it never moves what is
below it); a click on one sends ``choose <id>`` through the app's row channel.
"""

from __future__ import annotations

import base64
import functools
import html
import io
from collections.abc import Mapping

import numpy as np
import shapely
from PIL import Image as PILImage
from PIL import ImageDraw

from cepb_annotate.core.catalog import Catalog
from cepb_annotate.core.shape_table import load_shape_table
from cepb_annotate.synth.looks import look_of
from cepb_annotate.view.scene import SELECT_VALUE, send_js

SIZE = (60, 44)
"""A picture's size in pixels."""
BACKGROUND = (236, 238, 240)


@functools.lru_cache(maxsize=64)
def thumbnail_png(catalog_id: int) -> bytes | None:
    """The picture of one catalog object (None for an object without a shape: equipment)."""
    table = load_shape_table()
    try:
        shape = table.shape(catalog_id)
    except Exception:  # equipment and unknown ids have no row
        return None
    pose = max(shape.poses, key=lambda p: p.weight)
    look = look_of(catalog_id)
    hulls = [shapely.MultiPoint(part.solid_points[:, :, :2].reshape(-1, 2)).convex_hull for part in pose.parts]
    x0, y0, x1, y1 = shapely.union_all(hulls).bounds
    w, h = SIZE
    scale = min((w - 6) / max(x1 - x0, 1e-6), (h - 6) / max(y1 - y0, 1e-6))
    img = PILImage.new("RGB", SIZE, BACKGROUND)
    draw = ImageDraw.Draw(img)
    # Taller parts last (on top), as seen from above.
    for k in sorted(range(len(pose.parts)), key=lambda k: pose.parts[k].top):
        hull = hulls[k]
        if not isinstance(hull, shapely.Polygon):
            continue
        pts = [((x - x0) * scale + (w - (x1 - x0) * scale) / 2, (y - y0) * scale + (h - (y1 - y0) * scale) / 2)
               for x, y in np.asarray(hull.exterior.coords)]
        part_look = look.part(k)
        draw.polygon(pts, fill=part_look.color, outline=(40, 40, 40))
        if part_look.text and k == 0:  # a printed label: a band in its accent colour
            cx, cy = np.mean(pts, axis=0)
            draw.rectangle((cx - 8, cy - 2, cx + 8, cy + 2), fill=part_look.accent)
    out = io.BytesIO()
    img.save(out, format="PNG", optimize=True)
    return out.getvalue()


def chooser_html(options: Mapping[str, int], catalog: Catalog, channel: str, chosen: int | None = None,
                 *, rows: int = 2) -> str:
    """The pictures of the listed objects (entry -> catalog id), in a grid ``rows`` pictures
    high that scrolls; each picture chooses its object when clicked."""
    cells = []
    for label, object_id in options.items():
        png = thumbnail_png(object_id)
        if png is None:
            continue
        name = html.escape(catalog.get(object_id).name, quote=True)
        ring = "outline:2px solid #206eb4;" if object_id == chosen else ""
        cells.append(
            f"<div data-uid='{object_id}' title='{html.escape(label, quote=True)}' "
            f"style='width:64px;cursor:pointer;text-align:center;font-size:0.68em;line-height:1.1;{ring}' "
            f"onclick=\"{send_js(channel, 'choose', SELECT_VALUE)}\">"
            f"<img alt='{name}' src='data:image/png;base64,{base64.b64encode(png).decode()}' "
            f"width='{SIZE[0]}' height='{SIZE[1]}'><div style='height:2.2em;overflow:hidden'>{name}</div></div>"
        )
    if not cells:
        cells.append("<small>No object matches what is typed.</small>")
    height = rows * (SIZE[1] + 34)
    return (f"<div style='height:{height}px;overflow-y:auto;display:flex;flex-wrap:wrap;gap:4px;"
            f"align-content:flex-start'>{''.join(cells)}</div>")
