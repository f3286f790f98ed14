"""The object labels of the photo view: short, on what can be seen, never on top of each other.

On a crowded pile forty labels ``#rank name occluded %`` at the objects' centres pile up
into an unreadable block. :func:`layout_labels` therefore places each label on the
*visible* part of its object (its outline minus everything in front of it), shortens long
names, and goes front to back: a label that would overlap one already placed moves to
another spot of its object's visible part, and is left out only when no spot there is free.
The selected object's label is always shown (selecting an object is how a left-out label
is read; its full name is also in the panel). Pure geometry, no viser.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from collections.abc import Mapping, Sequence

from shapely import Point, Polygon
from shapely.ops import polylabel

from shapely.geometry.base import BaseGeometry

from cepb_annotate.core.model import Outline
from cepb_annotate.core.occlusion import outline_to_geometry
from cepb_annotate.view.scene import InstanceDrawing

NAME_CHARS = 16
"""Longer names are cut after a whole word (``Cheez-it Cracker…``)."""
CHAR_WIDTH, LABEL_HEIGHT, LABEL_PADDING = 5.6, 15.0, 8.0
"""A label's size on screen in pixels (viser's label at ``font_screen_scale=0.85``): per
character, its height and its horizontal padding; measured on screenshots."""
FIT_SCREEN_SIDE = 1000.0
"""Screen pixels the photo's long side spans when fitted: labels keep a constant screen
size, so their size in photo pixels is judged at that zoom (closer in, they have room)."""


@dataclass(frozen=True)
class PlacedLabel:
    """One object's label: its text, where it goes (photo pixels), and whether it shows."""

    uid: str
    text: str
    at: tuple[float, float]
    shown: bool


def short_name(name: str, limit: int = NAME_CHARS) -> str:
    """``name`` itself when short enough, else its first words up to ``limit`` characters and "…"."""
    if len(name) <= limit:
        return name
    cut = name[: limit + 1].rsplit(" ", 1)[0] if " " in name[: limit + 1] else name[:limit]
    return cut.rstrip(" ,.-") + "…"


def label_text(rank: int, name: str, state: str) -> str:
    """``#3 Mug 34 %``."""
    return f"#{rank} {short_name(name)} {state}"


SPOTS = 24
"""Other spots tried on an object's visible part when its best one is taken."""


Spot = tuple[float, float, float]
"""(x, y, depth): a place for a label and how far inside the visible part it is."""


def _anchors(visible: BaseGeometry, fallback: tuple[float, float]) -> list[Spot]:
    """Where the label may go, best first: the point deepest inside the largest visible
    piece, then points of a grid over every visible piece, deepest first (``fallback``
    alone when nothing shows)."""
    if visible.is_empty or visible.area <= 0:
        return [(*fallback, math.inf)]
    pieces = [g for g in getattr(visible, "geoms", [visible]) if isinstance(g, Polygon) and g.area > 0]
    if not pieces:
        return [(*fallback, math.inf)]
    biggest = max(pieces, key=lambda p: p.area)
    p = polylabel(biggest, max(biggest.area ** 0.5 / 50.0, 0.5))
    out: list[Spot] = [(float(p.x), float(p.y), math.inf)]
    x0, y0, x1, y1 = visible.bounds
    step = max(x1 - x0, y1 - y0) / 12.0
    if step <= 0:
        return out
    grid = [Point(x0 + (i + 0.5) * step, y0 + (j + 0.5) * step)
            for i in range(int((x1 - x0) / step) + 1) for j in range(int((y1 - y0) / step) + 1)]
    inside = [(visible.boundary.distance(q), q) for q in grid if visible.contains(q)]
    inside.sort(key=lambda t: -t[0])
    out += [(float(q.x), float(q.y), depth) for depth, q in inside[:SPOTS]]
    return out


def layout_labels(
    instances: Sequence[InstanceDrawing], outlines: Mapping[str, Outline], photo_side: float
) -> tuple[PlacedLabel, ...]:
    """Labels of :class:`~cepb_annotate.view.scene.InstanceDrawing` s (given back to front, as drawn).

    ``photo_side`` is the photo's long side in pixels. Objects of equal rank are taken
    in drawing order, front-most first.
    """
    scale = max(photo_side, 1.0) / FIT_SCREEN_SIDE  # photo pixels per screen pixel when fitted
    front_first = list(reversed(tuple(instances)))
    covered: BaseGeometry = Polygon()
    anchors: dict[str, list[Spot]] = {}
    for d in front_first:
        geom = outline_to_geometry(outlines.get(d.uid) or ())
        if geom.is_empty:
            anchors[d.uid] = [(*d.label_at, math.inf)]
            continue
        anchors[d.uid] = _anchors(geom.difference(covered), d.label_at)
        covered = covered.union(geom)
    boxes: list[tuple[float, float, float, float]] = []
    placed: dict[str, PlacedLabel] = {}
    order = sorted(front_first, key=lambda d: not d.selected)  # the selected one claims its place first
    for d in order:
        text = label_text(d.rank, d.name, d.state)
        half_w = (len(text) * CHAR_WIDTH + LABEL_PADDING) * scale / 2
        half_h = LABEL_HEIGHT * scale / 2
        # The selected one keeps its best spot (it claims first); the others take the first
        # free one of the spots at least half a label deep in what shows of the object.
        spots = [a for k, a in enumerate(anchors[d.uid]) if k == 0 or a[2] >= half_h]
        for x, y, _ in spots[:1] if d.selected else spots:
            box = (x - half_w, y - half_h, x + half_w, y + half_h)
            if not any(box[0] < b[2] and b[0] < box[2] and box[1] < b[3] and b[1] < box[3] for b in boxes):
                boxes.append(box)
                placed[d.uid] = PlacedLabel(d.uid, text, (x, y), True)
                break
        else:
            x, y, _ = spots[0]
            if d.selected:
                boxes.append((x - half_w, y - half_h, x + half_w, y + half_h))
            placed[d.uid] = PlacedLabel(d.uid, text, (x, y), d.selected)
    return tuple(placed[d.uid] for d in instances)

