"""Stage 1, phase 1 (Vision): the IoU between a prediction and the labelled instance, and
which prediction is matched to which instance.

An object counts as **detected** in a configuration when the system's prediction has the
labelled instance's class and an IoU **strictly greater than** :data:`DETECTION_IOU`
(0.75, the paper's "greater than 0.75"). pycocotools matches at IoU >= its threshold;
here exactly 0.75 is not a detection.

Which IoU:

* **mask IoU** when both are regions: the labelled outline and the prediction's region
  (a mask prediction arrives as the exact outline of its pixels, pixel ``i`` spanning
  ``[i, i + 1)``), computed exactly on the vector geometry;
* **box IoU** when either is a box: the prediction is box-only, or the labelled outline
  is one axis-aligned rectangle (a CVAT box, or a polygon drawn as one). The labelled
  instance's box is its outline's bounding box; a prediction's box is its ``bbox`` (or
  its region's bounding box when it has none).

Matching (:func:`match_predictions`): on each image, a prediction can match an instance
of the same Table I object only; the pairs are taken best IoU first (then higher score,
then earlier in the file), each prediction and each instance at most once. When no two
instances want the same prediction this is simply the best-IoU prediction per instance.
An instance whose object was predicted on its image but nowhere near it is matched to
that prediction (the highest score) with IoU 0.

>>> from cepb_annotate.core.model import Instance, Prediction
>>> square = ((((0.0, 0.0), (100.0, 0.0), (100.0, 100.0), (0.0, 100.0)),),)
>>> label = Instance("1", "Mug", square, catalog_id=10)
>>> three_quarters = Prediction("Mug", 10, box=(0.0, 0.0, 100.0, 75.0))
>>> prediction_iou(label.outline, three_quarters), is_detected(0.75)
((0.75, 'box'), False)
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Hashable, Literal, Sequence

from shapely.geometry.base import BaseGeometry

from cepb_annotate.core.model import Box, Outline, Prediction
from cepb_annotate.core.outlines import outline_to_geometry

IouKind = Literal["mask", "box"]
DETECTION_IOU = 0.75
"""An object is detected when the IoU is strictly greater than this."""

IOU_CACHE = 4096
"""(outline, prediction) pairs whose IoU is remembered."""

Corners = tuple[float, float, float, float]
"""A box as (x0, y0, x1, y1)."""


def is_detected(iou: float | None) -> bool:
    """Whether an IoU counts as a detection: strictly greater than 0.75."""
    return iou is not None and iou > DETECTION_IOU


def is_box_outline(outline: Outline) -> bool:
    """Whether an outline is one axis-aligned rectangle (then it is compared as a box)."""
    if len(outline) != 1 or len(outline[0]) != 1:
        return False
    ring = outline[0][0]
    if len(ring) != 4:
        return False
    xs = {p[0] for p in ring}
    ys = {p[1] for p in ring}
    if len(xs) != 2 or len(ys) != 2:
        return False
    # the four corners, each once, walked along the sides (no bow-tie)
    return all(ring[k][0] == ring[k - 1][0] or ring[k][1] == ring[k - 1][1] for k in range(4)) and len(set(ring)) == 4


def outline_corners(outline: Outline) -> Corners | None:
    """The bounding box of an outline's exterior rings, None for an empty outline."""
    points = [p for part in outline for p in part[0]]
    if not points:
        return None
    xs = [p[0] for p in points]
    ys = [p[1] for p in points]
    return min(xs), min(ys), max(xs), max(ys)


def box_corners(box: Box) -> Corners:
    x, y, w, h = box
    return x, y, x + w, y + h


def prediction_corners(prediction: Prediction) -> Corners | None:
    """The prediction's box: its ``bbox``, else its region's bounding box."""
    if prediction.box is not None:
        return box_corners(prediction.box)
    return outline_corners(prediction.region)


def box_iou(a: Corners, b: Corners) -> float:
    """The IoU of two axis-aligned boxes (0 when both are empty)."""
    w = min(a[2], b[2]) - max(a[0], b[0])
    h = min(a[3], b[3]) - max(a[1], b[1])
    inter = w * h if w > 0 and h > 0 else 0.0
    union = (a[2] - a[0]) * (a[3] - a[1]) + (b[2] - b[0]) * (b[3] - b[1]) - inter
    return inter / union if union > 0 else 0.0


def geometry_iou(a: BaseGeometry, b: BaseGeometry) -> float:
    """The IoU of two regions (0 when their union is empty)."""
    if a.is_empty or b.is_empty:
        return 0.0
    inter = a.intersection(b).area
    union = a.area + b.area - inter
    return float(inter / union) if union > 0 else 0.0


def iou_kind(outline: Outline, prediction: Prediction) -> IouKind:
    """``mask`` when both are regions, ``box`` when either is a box."""
    return "box" if prediction.kind == "box" or is_box_outline(outline) else "mask"


@functools.lru_cache(maxsize=IOU_CACHE)
def prediction_iou(outline: Outline, prediction: Prediction) -> tuple[float, IouKind]:
    """The IoU of a labelled outline and a prediction, and which IoU it is.

    Remembered for the last :data:`IOU_CACHE` pairs (by value): while one outline of a
    Vision trial is edited, scoring the trial again measures only that one."""
    kind = iou_kind(outline, prediction)
    if kind == "box":
        a, b = outline_corners(outline), prediction_corners(prediction)
        return (box_iou(a, b) if a is not None and b is not None else 0.0), kind
    return geometry_iou(outline_to_geometry(outline), outline_to_geometry(prediction.region)), kind


@dataclass(frozen=True)
class Labelled:
    """A labelled instance to match: its image (any key the predictions also use), outline and object."""

    image: Hashable
    outline: Outline
    catalog_id: int | None


@dataclass(frozen=True)
class Candidate:
    """A prediction to match, with the image key it names."""

    image: Hashable
    prediction: Prediction


@dataclass(frozen=True)
class Match:
    """What one labelled instance was matched to."""

    prediction: int | None
    """Position in the candidates list of the matched prediction (same object), None for none."""
    iou: float | None
    kind: IouKind | None
    other: int | None = None
    """When nothing of the instance's object matched: the best-overlapping prediction of
    another object on the same image (a wrong class), else None."""
    other_iou: float | None = None


def _overlap(a: Corners | None, b: Corners | None) -> bool:
    return a is not None and b is not None and a[0] < b[2] and b[0] < a[2] and a[1] < b[3] and b[1] < a[3]


def match_predictions(labelled: Sequence[Labelled], candidates: Sequence[Candidate]) -> list[Match]:
    """One :class:`Match` per labelled instance (see the module docs for the rule).

    Only predictions whose box overlaps the instance's are measured (the others have IoU 0
    and are never matched); an instance without a catalog object matches nothing.
    """
    by_image: dict[Hashable, list[int]] = {}
    for k, c in enumerate(candidates):
        by_image.setdefault(c.image, []).append(k)
    label_boxes = [outline_corners(lab.outline) for lab in labelled]
    pred_boxes = [prediction_corners(c.prediction) for c in candidates]
    pairs: list[tuple[float, float, int, int, IouKind]] = []
    others: dict[int, tuple[float, int]] = {}
    for i, lab in enumerate(labelled):
        if lab.catalog_id is None or not lab.outline:
            continue
        for k in by_image.get(lab.image, ()):
            if not _overlap(label_boxes[i], pred_boxes[k]):
                continue
            pred = candidates[k].prediction
            value, kind = prediction_iou(lab.outline, pred)
            if value <= 0:
                continue
            if pred.catalog_id == lab.catalog_id:
                pairs.append((value, pred.score if pred.score is not None else float("-inf"), i, k, kind))
            elif value > others.get(i, (0.0, -1))[0]:
                others[i] = (value, k)
    pairs.sort(key=lambda p: (-p[0], -p[1], p[3], p[2]))
    chosen: dict[int, tuple[int, float, IouKind]] = {}
    used: set[int] = set()
    for value, _, i, k, kind in pairs:
        if i in chosen or k in used:
            continue
        chosen[i] = (k, value, kind)
        used.add(k)
    out = []
    for i, lab in enumerate(labelled):
        if i not in chosen and lab.catalog_id is not None and lab.outline:
            # A prediction of the right object that misses it entirely still is the system's answer: IoU 0.
            missed = [k for k in by_image.get(lab.image, ()) if k not in used
                      and candidates[k].prediction.catalog_id == lab.catalog_id]
            if missed:
                k = min(missed, key=lambda k: (-(candidates[k].prediction.score or 0.0), k))
                chosen[i] = (k, 0.0, iou_kind(lab.outline, candidates[k].prediction))
                used.add(k)
        if i in chosen:
            k, value, kind = chosen[i]
            out.append(Match(k, value, kind))
        else:
            other = others.get(i)
            out.append(Match(None, None, None, other[1] if other else None, other[0] if other else None))
    return out
