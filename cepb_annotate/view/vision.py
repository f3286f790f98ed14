"""The Vision tab and overlay, computed (pure, no viser): each configuration's IoU and
result, the phase's score, and the prediction drawn over the photo.

A Vision trial is scored by :func:`cepb_annotate.core.phases.score_phase_trial` (the one
rule: IoU strictly greater than 0.75 with the right class, formula 5), here on the trial
as it is being edited, so the numbers follow every vertex drag. The table has one row
per configuration (a :class:`~cepb_annotate.core.model.VisionView`); the overlay is the
prediction's region (a mask traced to its pixel outline, or polygons) or box, dashed, in
:data:`PREDICTION_COLOR`, which no outline of the app uses.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence

import numpy as np

from cepb_annotate.core.model import Outline, Prediction, Ring, VisionTrial
from cepb_annotate.core.phases import AttemptReport, PhaseTrialReport
from cepb_annotate.core.vision import DETECTION_IOU, box_corners
from cepb_annotate.view.scene import SELECT_VALUE, esc, send_js

PREDICTION_COLOR = (255, 64, 170)
"""The prediction's dashed outline: a pink no outline of the occlusion scale, the selection
(white), the handles (cyan) or the outline being drawn (magenta) has."""
PASS_COLOR, FAIL_COLOR = "#2b8a3e", "#c92a2a"
DASH_FRACTION = 0.008
"""A dash (and the gap after it) as a fraction of the photo's long side."""

_CAUSE_WORDS = {
    "no_prediction": "no prediction",
    "wrong_class": "wrong class",
    "low_iou": f"IoU ≤ {DETECTION_IOU}",
}


def result_words(attempt: AttemptReport) -> str:
    """``pass``, or ``fail: <why>``, or what is missing for a result."""
    if attempt.success:
        return "pass"
    if attempt.success is None:
        return "not labelled" if attempt.uid is None else "no result"
    why = _CAUSE_WORDS.get(attempt.cause or "", "not detected")
    if attempt.cause == "wrong_class" and attempt.prediction_label:
        why = f"wrong class ({attempt.prediction_label})"
    return f"fail: {why}"


def _iou(attempt: AttemptReport) -> str:
    return "—" if attempt.iou is None else f"{attempt.iou:.3f}"


def table_html(report: PhaseTrialReport, shown: int | None, channel: str | None = None) -> str:
    """One row per configuration: #, object, configuration, IoU, its kind, the result; the
    rows of the photo shown (image id ``shown``) stand out; with the app's ``channel``
    (:func:`~cepb_annotate.view.scene.send_js`) a click on a row shows its photo."""
    rows = []
    for a in report.attempts:
        name = a.name if a.name is not None else (a.label or "(not labelled)")
        style = "font-weight:bold;background:rgba(32,110,180,0.18);" if a.image_id == shown else ""
        color = PASS_COLOR if a.success else FAIL_COLOR if a.success is False else "inherit"
        click = ""
        if channel is not None and a.image_id is not None:
            click = (f" data-uid='{a.image_id}' title='{esc(a.image or '')}: click to show' "
                     f"onclick=\"{send_js(channel, 'go', SELECT_VALUE)}\"")
            style += "cursor:pointer;"
        rows.append(
            f"<tr style='{style}height:1.9em'{click}><td>{a.attempt}</td>"
            f"<td style='overflow:hidden;text-overflow:ellipsis'>{esc(name)}</td>"
            f"<td style='overflow:hidden;text-overflow:ellipsis'>{esc(a.configuration or '—')}</td>"
            f"<td style='text-align:right'>{_iou(a)}</td><td>{esc(a.iou_kind or '')}</td>"
            f"<td style='color:{color};overflow:hidden;text-overflow:ellipsis' title='{esc(result_words(a))}'>"
            f"{esc(result_words(a))}</td></tr>")
    if not rows:
        rows.append("<tr><td colspan='6'>This Vision trial has no photo.</td></tr>")
    cols = "".join(f"<col style='width:{w}'>" for w in ("1.7em", "auto", "5.4em", "3.1em", "2.9em", "7.4em"))
    head = ("<tr><th>#</th><th>object</th><th style='text-align:left'>configuration</th>"
            "<th style='text-align:right'>IoU</th><th>kind</th>"
            f"<th title='detected when IoU &gt; {DETECTION_IOU} and the class matches'>result</th></tr>")
    return (f"<table style='width:100%;font-size:0.85em;table-layout:fixed;border-collapse:collapse;"
            f"white-space:nowrap'><colgroup>{cols}</colgroup>{head}{''.join(rows)}</table>")


def _num(value: float | None, digits: int = 2) -> str:
    return "—" if value is None else f"{value:.{digits}f}"


def score_markdown(report: PhaseTrialReport) -> str:
    """The trial's score (formula 5), maximum and timed score, and what keeps them from being computed."""
    n = len(report.attempts)
    detected = sum(1 for a in report.attempts if a.success)
    lines = [
        f"**Score s<sub>I</sub> {_num(report.score)}** of {_num(report.max_score)} "
        f"(detected {detected} of {n}; formula 5: the detected attempts' difficulties summed, divided by {n})",
    ]
    if report.timed_score is not None:
        lines.append(f"Timed score {_num(report.timed_score)} ({_num(report.elapsed_s, 1)} s of "
                     f"{_num(report.time_limit_s, 0)} s)")
    else:
        lines.append("Timed score — (no time recorded)" if report.elapsed_s is None else "Timed score —")
    lines += [f"_{esc(w)}_" for w in report.warnings]
    return "  \n".join(lines)


def photo_attempts(report: PhaseTrialReport, image_id: int) -> tuple[AttemptReport, ...]:
    return tuple(a for a in report.attempts if a.image_id == image_id)


def photo_line(report: PhaseTrialReport, image_id: int) -> str:
    """The result of the photo shown, in one line (plain text, for the label on the photo)."""
    parts = []
    for a in photo_attempts(report, image_id):
        iou = "" if a.iou is None else f"IoU {a.iou:.3f} ({a.iou_kind}) "
        parts.append(f"{iou}{result_words(a)}")
    return " · ".join(parts) or "no configuration"


def trial_options(trials: Sequence[VisionTrial]) -> tuple[str, ...]:
    """One dropdown entry per Vision trial (numbered)."""
    if not trials:
        return ("(no Vision trial)",)
    return tuple(f"Vision trial {k}: {len(t.views)} configuration{'s' if len(t.views) != 1 else ''}"
                 + (f", subset {t.subset}" if t.subset is not None else "") for k, t in enumerate(trials, 1))


# --- the overlay --------------------------------------------------------------------------


def prediction_rings(prediction: Prediction) -> tuple[Ring, ...]:
    """The rings to draw: every ring of the region (holes included), else the box."""
    if prediction.region:
        return tuple(ring for part in prediction.region for ring in part if len(ring) >= 2)
    assert prediction.box is not None
    x0, y0, x1, y1 = box_corners(prediction.box)
    return (((x0, y0), (x1, y0), (x1, y1), (x0, y1)),)


def dashed(rings: Sequence[Ring], dash: float) -> np.ndarray:
    """Closed rings as dashes of length ``dash`` with gaps as long: (N, 2, 2) segments in photo pixels.

    The dashes follow the arc length along each ring, so a mask's outline of one-pixel
    steps is dashed as evenly as a box."""
    if not dash > 0:
        raise ValueError(f"a dash is longer than 0, got {dash!r}")
    out: list[tuple[tuple[float, float], tuple[float, float]]] = []
    for ring in rings:
        pts = np.asarray(ring, dtype=float)
        if len(pts) < 2:
            continue
        pts = np.vstack([pts, pts[:1]])
        travelled = 0.0
        for a, b in itertools.pairwise(pts):
            length = float(math.hypot(*(b - a)))
            if length == 0:
                continue
            start, end = travelled, travelled + length
            # the dashes [2kd, 2kd + d] that meet this edge, clipped to it
            for k in range(math.floor(start / (2 * dash)), math.floor(end / (2 * dash)) + 1):
                lo, hi = max(start, 2 * k * dash), min(end, (2 * k + 1) * dash)
                if hi > lo:
                    p, q = a + (b - a) * ((lo - start) / length), a + (b - a) * ((hi - start) / length)
                    out.append(((float(p[0]), float(p[1])), (float(q[0]), float(q[1]))))
            travelled = end
    return np.asarray(out, dtype=float).reshape(-1, 2, 2)


def label_point(prediction: Prediction | None, outline: Outline, width: int, height: int) -> tuple[float, float]:
    """Where the photo's result line goes: above the prediction and the outline, inside the photo."""
    ys: list[float] = []
    xs: list[float] = []
    for ring in prediction_rings(prediction) if prediction is not None else ():
        xs += [p[0] for p in ring]
        ys += [p[1] for p in ring]
    for part in outline:
        for ring in part:
            xs += [p[0] for p in ring]
            ys += [p[1] for p in ring]
    x = (min(xs) + max(xs)) / 2 if xs else width / 2
    y = min(ys) - 0.04 * height if ys else 0.05 * height
    return (min(max(x, 0.15 * width), 0.85 * width), max(y, 0.04 * height))
