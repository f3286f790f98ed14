"""``cepb-annotate check INPUT``: what the tool makes of a file, before anything is scored.

Per image: the objects found, how each label was matched to the catalog, the depth
order and where it came from, each object's occluded fraction, the scene numbers, and
every warning (import notes, the checks of :mod:`cepb_annotate.core.checks`, scoring
warnings). Files whose labels are not catalog objects are still measured; the report
says what cannot be scored and how to map the labels.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
from pathlib import Path
from typing import Any

from cepb_annotate.commands._common import add_mapping_arguments, emit, mapping_from, read_file
from cepb_annotate.commands._lists import add_list_arguments, apply_lists
from cepb_annotate.core.catalog import Catalog, load_catalog
from cepb_annotate.core.checks import with_checks
from cepb_annotate.formats.images import photo_size
from cepb_annotate.formats.inputs import (
    ImportResult,
    check_photo_sizes,
    match_photos,
    read_input,
)
from cepb_annotate.core.model import PHASE_NAME, PHASE_TEXT
from cepb_annotate.core.scoring import score_scene_file

HELP = "Report what a CVAT export or scene file holds: objects, catalog matches, depth order, occlusion, warnings."


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("input", metavar="INPUT", help="a CVAT ZIP, COCO JSON, CVAT XML or scene file")
    add_mapping_arguments(parser)
    parser.add_argument("--photo", action="append", default=[], metavar="PATH",
                        help="the run's photo, to check the size the file records (repeatable)")
    parser.add_argument("--depth", action="append", default=[], metavar="PATH",
                        help="the run's aligned depth image; with --photo or alone, the depth order is checked "
                             "against the pictures (repeatable; see `cepb-annotate order`)")
    parser.add_argument("--json", action="store_true", help="print the report as JSON (the `score --json` trial shape)")
    add_list_arguments(parser)


def run(args: argparse.Namespace) -> int:
    catalog = load_catalog()
    name = Path(args.input).name
    result = read_input(read_file(args.input), name=name, catalog=catalog, mapping=mapping_from(args), unmatched="keep")
    scene_file, list_notes = apply_lists(result.scene_file, args, catalog)
    result = dataclasses.replace(result, scene_file=scene_file, file_notes=result.file_notes + list_notes)
    if args.photo:
        named = {p: read_file(p) for p in args.photo}
        for path, data in named.items():
            photo_size(data, name=path)  # an unreadable photo is named by its own path
        photos = match_photos(result.scene_file, named, source=name)
        check_photo_sizes(result.scene_file, photos, source=name)
    report = build_report(result, catalog)
    if args.photo or args.depth:
        _order_warnings(result, catalog, args, report, name)
    if args.json:
        emit(json.dumps(report, indent=2, ensure_ascii=False) + "\n")
    else:
        emit(render_text(report, name))
    return 0


def _order_warnings(result: ImportResult, catalog: Catalog, args: argparse.Namespace, report: dict[str, Any],
                    name: str) -> None:
    """A warning per pair whose order in the file disagrees with confident evidence of the pictures."""
    from cepb_annotate.commands.order import pictures_of  # the order command's rules for finding pictures
    from cepb_annotate.core.order import CONFIDENT
    from cepb_annotate.core.order_report import order_report

    for run, trial, (rgb, depth) in zip(result.scene_file.runs, report["trials"],
                                        pictures_of(result.scene_file, args, name, beside_too=False)):
        if rgb is None and depth is None:
            continue
        rep = order_report(run, catalog, rgb, depth, convention=result.scene_file.convention)
        for p in rep.disagreeing:
            if p.confidence >= CONFIDENT:
                trial["warnings"].append(
                    f"the depth order disagrees with the pictures: {catalog.describe(run.instance(p.front))} is in "
                    f"front of {catalog.describe(run.instance(p.back))} (confidence {p.confidence:.2f}, {p.cue}); "
                    "`cepb-annotate order` suggests an order")


def build_report(result: ImportResult, catalog: Catalog) -> dict[str, Any]:
    """The ``score --json`` shape, each trial extended with its depth source and import notes,
    each object with its ``label`` exactly as written and how it was matched."""
    summary = with_checks(score_scene_file(result.scene_file, catalog), result.scene_file, catalog)
    report = summary.as_dict()
    for run, trial in zip(result.scene_file.runs, report["trials"]):
        image_id = run.image.id
        trial["warnings"] = list(dict.fromkeys([*result.notes.get(image_id, ()), *trial["warnings"]]))
        trial["depth_source"] = result.depth_source.get(image_id)
        trial["image_size"] = [run.image.width, run.image.height]
        by_uid = {inst.uid: inst for inst in run.instances}
        for obj in trial["objects"]:
            inst = by_uid.get(str(obj.get("uid")))
            if inst is not None:
                obj["label"] = inst.label
                obj["matched_by"] = result.matches.get((image_id, inst.uid))
    report["file_notes"] = list(result.file_notes)
    return report


def _num(value: Any, digits: int = 2) -> str:
    return "n/a" if value is None else f"{value:.{digits}f}"


def render_text(report: dict[str, Any], name: str) -> str:
    """The report for a terminal: one block per image."""
    phase_trials = report.get("phase_trials", [])
    held = f", {len(phase_trials)} phase trial(s)" if phase_trials else ""
    lines = [f"{name}: {len(report['trials'])} image(s){held}, convention {report['convention']['name']}"]
    lines += [f"  note: {n}" for n in report.get("file_notes", [])]
    for trial in report["trials"]:
        objects = trial["objects"]
        w, h = trial.get("image_size", ("?", "?"))
        lines.append("")
        lines.append(f"{trial['image']} ({w} x {h}): {len(objects)} object(s), depth order from {trial.get('depth_source')}")
        if objects:
            lines.append(f"  {'rank':>4}  {'occluded':>8}  {'g':>6}  label -> catalog object (matched by)")
        for obj in sorted(objects, key=lambda o: (o.get("depth_rank") or 0, str(o.get("label")))):
            occ = "hidden" if obj.get("hidden") else ("n/a" if obj.get("occlusion") is None else f"{100 * obj['occlusion']:.1f} %")
            target = obj.get("name") or "(not a catalog object)"
            lines.append(f"  {obj.get('depth_rank', ''):>4}  {occ:>8}  {_num(obj.get('g'), 3):>6}  "
                         f"{obj.get('label')!r} -> {target} ({obj.get('matched_by')})")
        gamma = trial.get("gamma")
        pct = trial.get("clutter_percentage")
        lines.append(f"  clutter factor gamma {_num(gamma, 4)} (clutter {_num(pct, 1)} %), scene difficulty "
                     f"{_num(trial.get('scene_difficulty'))}, achievable maximum {_num(trial.get('max_score'))}")
        if any(o.get("catalog_id") is None for o in objects):
            lines.append("  to score it, map the labels to catalog objects: --map LABEL=OBJECT (repeatable) or --map-file FILE")
        if trial.get("score") is None:
            recorded = any(o.get("outcome") is not None for o in objects)
            lines.append(f"  score: not computed ({'see the warnings' if recorded else 'no outcomes recorded'})")
        else:
            lines.append(f"  score {_num(trial['score'])} of {_num(trial.get('max_score'))}, "
                         f"normalised {_num(trial.get('normalized_score'), 3)}, timed {_num(trial.get('timed_score'))}")
        for warning in trial.get("warnings", []):
            lines.append(f"  warning: {warning}")
    for n, trial in enumerate(report.get("phase_trials", []), 1):
        lines += [""] + _phase_trial_lines(n, trial)
    lines.append("")
    if report["trials"] or not phase_trials:
        lines.append(f"over {len(report['trials'])} trial(s): mean score {_num(report.get('mean_score'))}, "
                     f"mean achievable maximum {_num(report.get('mean_max_score'))}")
    if phase_trials:
        lines.append("per phase and subset:")
        for group in report.get("phases", []):
            name = PHASE_NAME.get(group["phase"], "stage not recorded")
            lines.append(f"  {name}, subset {group['subset']}: mean score {_num(group['mean_score'])} "
                         f"of {_num(group['mean_max_score'])} over trial(s) {', '.join(map(str, group['trials']))}")
    lines += [f"  warning: {w}" for w in report.get("warnings", [])]
    return "\n".join(lines) + "\n"


def _phase_trial_lines(n: int, trial: dict[str, Any]) -> list[str]:
    """One intermediate-phase trial, briefly: what it holds and what keeps it from a score."""
    attempts = trial["attempts"]
    objects = sorted({a["name"] or a["label"] for a in attempts})
    lines = [f"phase trial {n}: {PHASE_TEXT[trial['phase']]}, subset {trial['subset']}: {len(attempts)} attempt(s) "
             f"of {len(objects)} object(s)"]
    if trial["phase"] == "vision":
        kinds = sorted({a["iou_kind"] for a in attempts if a["iou_kind"]})
        predicted = sum(a["prediction_label"] is not None for a in attempts)
        lines.append(f"  {predicted} photo(s) with a prediction" + (f" ({', '.join(kinds)} IoU)" if kinds else ""))
    else:
        recorded = sum(a["outcome"] is not None for a in attempts)
        lines.append(f"  {recorded} of {len(attempts)} outcome(s) recorded")
    score = "not computed (see the warnings)" if trial["score"] is None else \
        f"{_num(trial['score'])} of {_num(trial['max_score'])}, timed {_num(trial['timed_score'])}"
    lines.append(f"  isolated score {score}")
    lines += [f"  warning: {w}" for w in trial["warnings"]]
    return lines
