"""``cepb-annotate vision LABELS --predictions PRED.json``: Stage 1, phase 1 (Vision) scored.

LABELS is anything ``check`` reads: a scene file (its Vision trials, or else every
instance of its photos), a CVAT COCO/XML export or its ZIP; each labelled instance is one
attempt (one object in one configuration). PRED.json is the detector's COCO results file
(:mod:`cepb_annotate.formats.predictions`). Per instance it prints the matched prediction,
the IoU (mask or box) and whether the object counts as detected (IoU > 0.75 and the right
class), then the phase's score: formula 5, the difficulties of the detected attempts
summed and divided by the number of attempts. ``--json`` prints::

    {"instances": [{"image", "label", "catalog_id", "iou", "iou_kind", "detected",
                    "prediction_index"}], "attempts", "detected", "score", "max_score", "warnings"}

``prediction_index`` is the matched prediction's position in PRED.json (0 = the first).
``-o SCENE`` also writes the labels and each photo's prediction as a scene file's
Vision trial, ready for ``score`` and ``export``.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from pathlib import Path
from typing import Any

from cepb_annotate.commands._common import add_mapping_arguments, mapping_from, read_file, write_file
from cepb_annotate.core.catalog import load_catalog
from cepb_annotate.core.errors import FormatError
from cepb_annotate.core.model import SceneFile, VisionTrial
from cepb_annotate.core.phases import AttemptReport, PhaseTrialReport, score_phase_trial
from cepb_annotate.core.vision import prediction_iou
from cepb_annotate.formats.inputs import MAPPING_NOT_APPLIED, read_input
from cepb_annotate.formats.predictions import PredictionMatch, attach_predictions, read_predictions, vision_trials_of
from cepb_annotate.formats.scene_file import scene_file_to_bytes

HELP = (
    "Score Stage 1, phase 1 (Vision): match a detector's COCO results to the labelled instances "
    "(by photo and class, best IoU), detected when IoU > 0.75, and the phase score (formula 5)."
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("labels", metavar="LABELS",
                        help="the labelled photos: a scene file, or a CVAT COCO/XML export or ZIP (one instance per "
                             "object and configuration)")
    parser.add_argument("--predictions", required=True, metavar="PRED.json",
                        help="the detector's COCO results file (detectron2, MMDetection, Ultralytics, BOP)")
    add_mapping_arguments(parser)
    parser.add_argument("--min-score", type=float, metavar="S",
                        help="leave out predictions scored below S (your system's operating threshold; default: all count)")
    parser.add_argument("--json", action="store_true", help="print the result as JSON (the shape in docs/phases.md)")
    parser.add_argument("-o", "--output", metavar="SCENE",
                        help="also write the labels with each photo's prediction as a scene file (a Vision trial)")


def run(args: argparse.Namespace) -> int:
    catalog = load_catalog()
    labels_name = Path(args.labels).name
    pred_name = Path(args.predictions).name
    mapping = mapping_from(args)
    result = read_input(read_file(args.labels), name=labels_name, catalog=catalog, mapping=mapping, unmatched="error")
    trials = vision_trials_of(result)
    if not any(t.views for t in trials):
        raise FormatError(labels_name, "", "holds no labelled instance to score (a Vision attempt is one labelled object "
                          "on its photo)")
    records = read_predictions(read_file(args.predictions), source=pred_name)
    match = attach_predictions(
        trials, records, catalog=catalog, source=pred_name, categories=result.categories, mapping=mapping,
        min_score=args.min_score,
    )  # fmt: skip
    scene = result.scene_file
    reports = [score_phase_trial(t, catalog, scene.convention, scene.configurations) for t in match.trials]
    pooled = reports[0] if len(reports) == 1 else score_phase_trial(
        VisionTrial(views=tuple(v for t in match.trials for v in t.views)), catalog, scene.convention,
        scene.configurations,
    )  # fmt: skip
    if pooled.score is None or pooled.max_score is None:
        raise FormatError(labels_name, "", f"the Vision attempts cannot be scored: {pooled.warnings[0]}")
    # The mapping applies to the predictions' classes even when the labels need none.
    notes = tuple(n for n in result.file_notes if n != MAPPING_NOT_APPLIED)
    report = build_report(match, reports, pooled, notes)
    if args.output:
        _write(args, scene, match, labels_name, set(result.depth_source.values()) == {"scene file"})
    if args.json:
        json.dump(report, sys.stdout, indent=2, ensure_ascii=False)
        sys.stdout.write("\n")
    else:
        sys.stdout.write(render_text(report, pooled, labels_name, pred_name))
    return 0


def build_report(
    match: PredictionMatch, reports: list[PhaseTrialReport], pooled: PhaseTrialReport, notes: tuple[str, ...] = ()
) -> dict[str, Any]:
    """The ``--json`` shape."""
    instances = []
    warnings = list(notes) + list(match.warnings)
    views = [v for t in match.trials for v in t.views]
    matched = [i for ids in match.matched for i in ids]
    for attempt, view, index in zip(pooled.attempts, views, matched):
        own = index is not None
        instances.append({
            "image": attempt.image, "label": attempt.label, "catalog_id": attempt.catalog_id,
            "iou": attempt.iou if own else None, "iou_kind": attempt.iou_kind if own else None,
            "detected": bool(attempt.success), "prediction_index": index,
        })  # fmt: skip
        if attempt.cause == "wrong_class" and view.prediction is not None and view.instance is not None:
            value, kind = prediction_iou(view.instance.outline, view.prediction)
            warnings.append(f"{attempt.image}: {attempt.name} was predicted as {view.prediction.label!r} "
                            f"(prediction {view.prediction.index}, {kind} IoU {value:.3f})")
    if len(reports) == 1:
        warnings += reports[0].warnings
    else:
        warnings.append(f"the labels hold {len(reports)} Vision trials, scored together here "
                        "(`cepb-annotate score` scores each trial)")
        warnings += [f"trial {k}: {w}" for k, r in enumerate(reports, 1) for w in r.warnings]
    return {
        "instances": instances,
        "attempts": len(pooled.attempts),
        "detected": sum(bool(a.success) for a in pooled.attempts),
        "score": pooled.score,
        "max_score": pooled.max_score,
        "warnings": list(dict.fromkeys(warnings)),
    }


def _write(args: argparse.Namespace, scene: SceneFile, match: PredictionMatch, labels_name: str, from_scene_file: bool) -> None:
    if scene.vision_trials:
        matched = iter(match.trials)
        trials = tuple(next(matched) if isinstance(t, VisionTrial) else t for t in scene.phase_trials)
        out = dataclasses.replace(scene, phase_trials=trials)
    else:
        out = SceneFile(phase_trials=match.trials, convention=scene.convention, details=scene.details,
                        configurations=scene.configurations, extra=scene.extra)
        if scene.runs and from_scene_file:
            print(f"note: {args.output} holds the Vision trial made of {labels_name}'s photos, not its other trials",
                  file=sys.stderr)
    write_file(args.output, scene_file_to_bytes(out), inputs=[args.labels, args.predictions])
    print(f"wrote {args.output}", file=sys.stderr)


def _num(value: float | None, digits: int = 2) -> str:
    return "-" if value is None else f"{value:.{digits}f}"


def _printable(text: str) -> str:
    return "".join(c if c.isprintable() else f"\\x{ord(c):02x}" for c in text)


def render_text(report: dict[str, Any], pooled: PhaseTrialReport, labels: str, predictions: str) -> str:
    """The report for a terminal: one line per labelled instance, then the score."""
    rows = [["attempt", "photo", "object", "configuration", "IoU", "prediction", "result"]]
    for k, (inst, attempt) in enumerate(zip(report["instances"], pooled.attempts), 1):
        iou = "-" if inst["iou"] is None else f"{inst['iou']:.3f} {inst['iou_kind']}"
        result = "detected" if inst["detected"] else _why(attempt)
        rows.append([str(k), _printable(inst["image"] or ""), _printable(attempt.name or inst["label"]),
                     _printable(attempt.configuration or "-"), iou,
                     "-" if inst["prediction_index"] is None else str(inst["prediction_index"]), result])
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    right = {0, 4, 5}
    lines = [f"{_printable(labels)} against {_printable(predictions)}: {report['attempts']} attempt(s)", ""]
    for r in rows:
        lines.append("  " + "  ".join(c.rjust(w) if i in right else c.ljust(w) for i, (c, w) in enumerate(zip(r, widths))).rstrip())
    lines += [
        "",
        f"detected {report['detected']} of {report['attempts']} attempts",
        f"score s_I {_num(report['score'])} of {_num(report['max_score'])} (formula 5: the difficulties of the detected "
        "attempts summed, divided by the attempts)",
    ]
    if pooled.timed_score is not None:
        lines.append(f"timed score {_num(pooled.timed_score)} ({_num(pooled.elapsed_s, 1)} s, limit "
                     f"{_num(pooled.time_limit_s, 0)} s)")
    lines += [f"warning: {_printable(w)}" for w in report["warnings"]]
    return "\n".join(lines) + "\n"


def _why(attempt: AttemptReport) -> str:
    return {"no_prediction": "no prediction", "wrong_class": f"wrong class ({_printable(attempt.prediction_label or '')})",
            "low_iou": "IoU <= 0.75"}.get(attempt.cause or "", "not detected")
