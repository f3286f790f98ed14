"""The submission: what the paper's section VIII asks for, as a dict and as a ZIP bundle.

:func:`build_submission` turns a scene file into the content of ``submission.json``
(validated against the shipped ``schemas/submission.schema.json``);
:func:`build_bundle` packs it with the photos, their overlay pictures, the scene file
and a human-readable ``summary.md``. Layout of the bundle::

    summary.md                 what a reviewer reads first (every string escaped)
    submission.json            the submission; submission.yaml holds the same content
    submission.yaml
    scene.json                 the scene file the numbers were computed from
    <image file_name>          each photo given, bytes unchanged, at the path the
                               scene file names (so the unpacked bundle opens again)
    overlays/overlay_<stem>.png  (.jpg above 2 megapixels) the annotated picture

One bundle may hold several phases: ``phases`` has one section per phase and subset
(one leaderboard each), in the benchmark's order. Each section holds the leaderboard
entry (section VIII's fields for that phase: the system, the subset, the times, the
starting photos of a final phase test, the score with and without time), its trials
(a final test's per-object table; an intermediate phase's per-attempt table) and the
failure causes.

A submission is refused (:class:`ExportError` naming every gap) while anything the
benchmark requires is missing: a required system detail, a trial's phase or subset,
a final trial's outcomes or photo (or, in Stage 3, its pick sequence and placing
order), an object that keeps a trial from being scored (neither outlined nor hidden,
or not matched to the catalog), an intermediate trial's labelled instances, outcomes or
configurations, or, in the category with time, the time details. With ``draft=True``
it is written anyway, says ``"draft": true`` and lists the gaps.
"""

from __future__ import annotations

import io
import json
import posixpath
import zipfile
from dataclasses import dataclass
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import numpy as np
import yaml

from cepb_annotate import __version__
from cepb_annotate.core.catalog import Catalog, named
from cepb_annotate.core.checks import with_checks
from cepb_annotate.core.details import TIME_FIELDS, detail_gaps, phase_detail, time_category
from cepb_annotate.core.errors import ExportError
from cepb_annotate.submission.summary import summary_markdown
from cepb_annotate.formats.images import encode_jpeg, encode_png, read_photo
from cepb_annotate.formats.scene_file import as_read_back, scene_file_to_bytes
from cepb_annotate.core.model import (
    FAILURE_CAUSES,
    OUTCOME_TEXT,
    PHASE_CAUSES,
    PHASE_DETAIL_FIELDS,
    PHASE_NAME,
    PHASE_STAGE,
    PHASE_TEXT,
    SUBMISSION_FIELDS,
    PickingTrial,
    Run,
    SceneFile,
    VisionTrial,
    VisionView,
)
from cepb_annotate.core.phases import CAUSE_TEXT, AttemptReport, PhaseSummary, PhaseTrialReport, expected_objects
from cepb_annotate.submission.overlay import render_overlay, render_vision_overlay
from cepb_annotate.formats.json_docs import check_against_schema
from cepb_annotate.core.scoring import ObjectReport, RunReport, ScoreSummary, score_scene_file

SCHEMA_VERSION = 2
SCHEMA = "submission.schema.json"
JPEG_OVERLAY_PIXELS = 2_000_000
"""Photos with more pixels than this get a JPEG overlay (a PNG of a photo would be many megabytes)."""
NEUTRAL_BACKGROUND = (128, 128, 128)
"""What an overlay is drawn on when its photo is missing (drafts only)."""
_FIXED_ZIP_TIME = (2024, 1, 1, 0, 0, 0)  # the same scene gives byte-identical bundles


@dataclass(frozen=True)
class Missing:
    """One thing a complete submission needs that the scene file (or the photos) lack."""

    field: str
    """Where it goes, e.g. ``system.robot_model``, ``clutter.trials[2].outcomes`` or
    ``picking.trials[1].attempts[4].outcome``."""
    description: str

    def __str__(self) -> str:
        return f"{self.field} ({self.description})"




class IncompleteSubmission(ExportError):
    """The refusal to write a submission that lacks something; ``missing`` lists it all."""

    def __init__(self, missing: tuple[Missing, ...]):
        self.missing = missing
        super().__init__("the submission is incomplete, missing: " + "; ".join(map(str, missing))
                         + " (fill them in, or export a draft)")


def missing_details(
    scene_file: SceneFile, catalog: Catalog, *, photos: Mapping[str, bytes] | None = None
) -> tuple[Missing, ...]:
    """Everything a complete submission needs that is missing, in submission order.

    ``photos`` (file name -> bytes) is checked when given; ``None`` skips the photo check.
    """
    scene_file = as_read_back(scene_file)
    return _missing(scene_file, _scored(scene_file, catalog), photos, catalog)


def _scored(scene_file: SceneFile, catalog: Catalog) -> ScoreSummary:
    """The scores with every warning of the scene checks, as ``score`` and ``check`` show them."""
    return with_checks(score_scene_file(scene_file, catalog), scene_file, catalog)


def _run_key(run: Run, number: int) -> str:
    """How a final trial is named in ``missing``: ``clutter.trials[2]`` (numbered within its
    phase), or ``trials[2]`` while its phase is not recorded."""
    return f"{run.stage}.trials[{number}]" if run.stage else f"trials[{number}]"


def _missing(
    scene_file: SceneFile, summary: ScoreSummary, photos: Mapping[str, bytes] | None, catalog: Catalog
) -> tuple[Missing, ...]:
    out = []
    for phase, k in detail_gaps(scene_file):
        timed = "; required in the category with time" if k in TIME_FIELDS else ""
        if phase is None:
            out.append(Missing(f"system.{k}", SUBMISSION_FIELDS[k] + timed))
        else:
            out.append(Missing(f"{phase}.{k}", f"{SUBMISSION_FIELDS[k]}{timed}, of the {PHASE_NAME[phase]} test "
                               "(its own, or the system's for every phase)"))
    if not scene_file.runs and not scene_file.phase_trials:
        out.append(Missing("trials", "at least one trial (a run with its starting photo, or a phase trial)"))
    numbers = _numbers(scene_file)
    for run, report in zip(scene_file.runs, summary.runs):
        where = _run_key(run, numbers[id(run)])
        if run.stage is None:
            out.append(Missing(f"{where}.stage", f"the phase test of {run.image.file_name}"))
        if run.subset is None:
            out.append(Missing(f"{where}.subset", f"the subset number of {run.image.file_name}"))
        out += _unscorable(where, report)
        if run.outcomes is None:
            out.append(Missing(f"{where}.outcomes", f"what the robot did with each object in {run.image.file_name}"))
        if run.stage == "sequential":
            if run.sequence is None:
                out.append(Missing(f"{where}.sequence", f"the predefined pick sequence of {run.image.file_name}"))
            elif any(o.outcome == "placed" or o.recorded_outcome == "placed" for o in report.objects) and (
                run.placed_order is None
                or any(o.uid not in run.placed_order for o in report.objects if (o.recorded_outcome or o.outcome) == "placed")
            ):
                out.append(Missing(f"{where}.placed_order", f"the order the objects were placed in {run.image.file_name}"))
        if photos is not None and run.image.file_name not in photos:
            out.append(Missing(f"{where}.photo", f"the starting photo {run.image.file_name}"))
    for trial, preport in zip(scene_file.phase_trials, summary.phase_trials):
        out += _phase_missing(f"{trial.phase}.trials[{numbers[id(trial)]}]", trial, preport, scene_file, catalog)
    return tuple(out)


def _numbers(scene_file: SceneFile) -> dict[int, int]:
    """id(trial) -> its number within its phase (1, 2, ...), as the submission numbers it
    (``missing`` names it so, and so does its entry in its phase and subset's section)."""
    counts: dict[Any, int] = {}
    out: dict[int, int] = {}
    for trial in [*scene_file.runs, *scene_file.phase_trials]:
        key = trial.stage if isinstance(trial, Run) else trial.phase
        counts[key] = counts.get(key, 0) + 1
        out[id(trial)] = counts[key]
    return out


def _phase_missing(
    where: str, trial: VisionTrial | PickingTrial, report: PhaseTrialReport, scene_file: SceneFile, catalog: Catalog
) -> list[Missing]:
    out = []
    name = PHASE_NAME[trial.phase]
    if trial.subset is None and trial.phase != "unknown_picking":
        out.append(Missing(f"{where}.subset", f"the subset number of the {name} trial"))
    if not report.attempts:
        out.append(Missing(f"{where}.attempts", f"the attempts of the {name} trial"))
    for a in report.attempts:
        if trial.phase == "vision" and (a.uid is None or a.success is None):
            out.append(Missing(f"{where}.photos[{a.attempt}].instance",
                               f"the labelled instance (a usable outline of a catalog object) on {a.image}"))
        if trial.phase != "vision" and a.outcome is None:
            out.append(Missing(f"{where}.attempts[{a.attempt}].outcome", f"what happened in attempt {a.attempt}"))
        if a.catalog_id is None and trial.phase != "vision":
            out.append(Missing(f"{where}.attempts[{a.attempt}].object", "a catalog object"))
        if trial.phase == "unknown_picking" and a.catalog_id is not None and not catalog.get(a.catalog_id).generalization:
            out.append(Missing(f"{where}.attempts[{a.attempt}].object",
                               f"a generalization item (UnknownPicking), not {a.name}"))
    objects = {o.id: o.name for o in expected_objects(trial, catalog)}
    objects.update({a.catalog_id: a.name or "" for a in report.attempts if a.catalog_id is not None})
    unnamed = [n for object_id, n in objects.items() if not scene_file.configurations.of(object_id)]
    if unnamed:
        out.append(Missing(f"{where}.configurations", "at least one configuration named for " + ", ".join(unnamed)))
    return out


def _unscorable(where: str, report: RunReport) -> list[Missing]:
    """Objects that keep a trial from being scored: unmeasured (no usable outline) or unmatched."""
    def names(objs: Iterable[ObjectReport]) -> str:
        return ", ".join(named(o.name, o.label, o.uid) for o in objs)

    out = []
    if not report.objects:
        out.append(Missing(f"{where}.objects", f"the objects in {report.image}"))
    unmeasured = [o for o in report.objects if o.occlusion is None]
    if unmeasured:
        out.append(Missing(f"{where}.outlines", "an outline, or the hidden mark, for " + names(unmeasured)))
    unmatched = [o for o in report.objects if o.catalog_id is None]
    if unmatched:
        out.append(Missing(f"{where}.catalog", "a catalog object for " + names(unmatched)))
    return out


def _safe_member(file_name: str, image_id: int) -> str:
    """A relative path inside the ZIP for a photo: its file name unless that climbs out or is absolute."""
    norm = posixpath.normpath(file_name.replace("\\", "/"))
    climbs = norm.startswith(("/", "../")) or norm in (".", "..") or ":" in norm.split("/")[0]
    return (posixpath.basename(norm) if climbs else norm) or f"photo_{image_id}"


def _photo_images(scene_file: SceneFile) -> list[Any]:
    """Every photo of the file: the runs' starting photos, then the Vision photos (each once)."""
    seen: dict[int, Any] = {}
    for run in scene_file.runs:
        seen.setdefault(run.image.id, run.image)
    for trial in scene_file.vision_trials:
        for view in trial.views:
            seen.setdefault(view.image.id, view.image)
    return list(seen.values())


def bundle_paths(scene_file: SceneFile) -> dict[int, tuple[str, str]]:
    """Image id -> (photo path, overlay path) inside the bundle, unique and safe."""
    taken = {"summary.md", "submission.json", "submission.yaml", "scene.json"}
    out: dict[int, tuple[str, str]] = {}
    vision = {v.image.id for t in scene_file.vision_trials for v in t.views}
    for image in _photo_images(scene_file):
        photo = _safe_member(image.file_name, image.id)
        if photo in taken or photo.startswith("overlays/"):
            photo = f"photos/{image.id}_{posixpath.basename(photo)}"
        taken.add(photo)
        stem = posixpath.splitext(posixpath.basename(photo))[0] or str(image.id)
        # A Vision photo's overlay is one of many: JPEG keeps the bundle small.
        ext = ".jpg" if image.width * image.height > JPEG_OVERLAY_PIXELS or image.id in vision else ".png"
        overlay = f"overlays/overlay_{stem}{ext}"
        if overlay in taken:
            overlay = f"overlays/overlay_{stem}_{image.id}{ext}"
        taken.add(overlay)
        out[image.id] = (photo, overlay)
    return out


def _trial_warnings(run: Run) -> list[str]:
    """Failure causes recorded in a phase that does not report them."""
    out = []
    causes = set((run.outcomes or {}).values())
    allowed = PHASE_CAUSES.get(run.stage or "", FAILURE_CAUSES)
    if "sequence_not_respected" in causes and "sequence_not_respected" not in allowed:
        out.append(f"{run.image.file_name}: 'sequence not respected' is a Stage 3 (Sequential) failure cause")
    if "wrong_detection" in causes and "wrong_detection" not in allowed:
        out.append(f"{run.image.file_name}: 'wrong detection' is a Stage 2 (UnknownClutter) failure cause")
    return out


def _object_row(obj: ObjectReport) -> dict[str, Any]:
    return {
        "uid": obj.uid, "label": obj.label, "name": obj.name, "catalog_id": obj.catalog_id,
        "difficulty": obj.difficulty, "depth_rank": obj.depth_rank, "hidden": obj.hidden,
        "occlusion": obj.occlusion, "g": obj.g, "outcome": obj.outcome,
        "outcome_text": OUTCOME_TEXT.get(obj.outcome) if obj.outcome else None,
        "recorded_outcome": obj.recorded_outcome, "sequence_position": obj.sequence_position,
        "placed_at": obj.placed_at, "override": obj.override,
    }  # fmt: skip


def _trial(i: int, run: Run, report: RunReport, paths: tuple[str, str]) -> dict[str, Any]:
    objects = [_object_row(o) for o in report.objects]
    failures = [
        {"uid": o.uid, "object": o.name or o.label, "cause": o.outcome, "cause_text": OUTCOME_TEXT[o.outcome]}
        for o in report.objects if o.outcome in FAILURE_CAUSES
    ]
    recorded = run.outcomes is not None
    return {
        "trial": i, "image_id": run.image.id, "image": run.image.file_name,
        "width": run.image.width, "height": run.image.height, "photo": paths[0], "overlay": paths[1],
        "stage": run.stage, "subset": run.subset, "elapsed_s": run.elapsed_s,
        "sequence": None if run.sequence is None else list(run.sequence),
        "scene": {
            "objects": len(report.objects), "gamma": report.gamma,
            "clutter_percentage": report.clutter_percentage,
            "scene_difficulty": report.scene_difficulty, "max_score": report.max_score,
        },
        "result": {
            "outcomes_recorded": recorded,
            "placed": sum(o.outcome == "placed" for o in report.objects) if recorded else None,
            "isolated_score": report.isolated_score, "score": report.score,
            "normalized_score": report.normalized_score, "timed_score": report.timed_score,
            "time_limit_s": report.time_limit_s,
        },
        "objects": objects, "failures": failures,
        "warnings": list(report.warnings) + _trial_warnings(run),
    }  # fmt: skip


def _attempt_row(a: AttemptReport, paths: Mapping[int, tuple[str, str]], photos: Mapping[str, bytes] | None) -> dict[str, Any]:
    row = a.as_dict()
    photo, overlay = paths.get(a.image_id, (None, None)) if a.image_id is not None else (None, None)
    if photos is not None and a.image not in photos:
        photo = None  # a Vision photo is not required; the overlay is drawn without it
    row.update(photo=photo, overlay=overlay)
    return row


def _phase_trial(
    i: int, report: PhaseTrialReport, paths: Mapping[int, tuple[str, str]], photos: Mapping[str, bytes] | None
) -> dict[str, Any]:
    failures = [
        {"attempt": a.attempt, "object": a.name or a.label, "configuration": a.configuration, "position": a.position,
         "image": a.image, "cause": a.cause, "cause_text": CAUSE_TEXT[a.cause]}
        for a in report.attempts if a.success is False and a.cause
    ]  # fmt: skip
    return {
        "trial": i, "subset": report.subset, "elapsed_s": report.elapsed_s, "time_source": report.time_source,
        "result": {
            "attempts": len(report.attempts), "successes": report.successes, "score": report.score,
            "max_score": report.max_score, "normalized_score": report.normalized_score,
            "timed_score": report.timed_score, "time_limit_s": report.time_limit_s,
        },
        "attempts": [_attempt_row(a, paths, photos) for a in report.attempts],
        "failures": failures,
        "warnings": list(report.warnings),
    }  # fmt: skip


def build_submission(
    scene_file: SceneFile,
    catalog: Catalog,
    *,
    draft: bool = False,
    photos: Mapping[str, bytes] | None = None,
) -> dict[str, Any]:
    """The content of ``submission.json``, validated against the shipped schema.

    Raises :class:`ExportError` naming every missing detail (see :func:`missing_details`)
    unless ``draft``; ``photos``, when given, adds missing photos to that list. The
    paper's "at least three consecutive trials" is a warning, not a refusal.
    """
    scene_file = as_read_back(scene_file)
    return _submission(scene_file, _scored(scene_file, catalog), catalog, draft=draft, photos=photos)


def _section(
    group: PhaseSummary,
    scene_file: SceneFile,
    summary: ScoreSummary,
    paths: Mapping[int, tuple[str, str]],
    photos: Mapping[str, bytes] | None,
) -> dict[str, Any]:
    """One phase and subset: its leaderboard entry, trials and means."""
    final = group.phase is None or group.phase in ("clutter", "unknown_clutter", "sequential")
    trials: list[dict[str, Any]] = []
    elapsed: list[float | None] = []
    numbers = _numbers(scene_file)
    if final:
        for n in group.trials:
            run, report = scene_file.runs[n - 1], summary.runs[n - 1]
            trials.append(_trial(numbers[id(run)], run, report, paths[run.image.id]))
            elapsed.append(run.elapsed_s)
    else:
        for n in group.trials:
            preport = summary.phase_trials[n - 1]
            trials.append(_phase_trial(numbers[id(scene_file.phase_trials[n - 1])], preport, paths, photos))
            elapsed.append(preport.elapsed_s)
    values = scene_file.details.values
    times = [t for t in elapsed if t is not None]
    entry: dict[str, Any] = {k: _plain(values.get(k)) for k in SUBMISSION_FIELDS if k not in ("team", "contact")}
    entry.update({k: _plain(phase_detail(scene_file, group.phase, k)) for k in PHASE_DETAIL_FIELDS})
    own = scene_file.phase_details.of(group.phase)
    entry["own_details"] = [k for k in PHASE_DETAIL_FIELDS if k in own]
    entry.update({
        "subset": group.subset,
        "elapsed_s_mean": sum(times) / len(times) if times and len(times) == len(elapsed) else None,
        "clutter_photos": [t["photo"] for t in trials] if final else None,
        "score": group.mean_score, "max_score": group.mean_max_score, "timed_score": group.mean_timed_score,
    })  # fmt: skip
    return {
        "phase": group.phase, "phase_text": PHASE_TEXT.get(group.phase) if group.phase else None,
        "stage": PHASE_STAGE.get(group.phase) if group.phase else None, "subset": group.subset,
        "category": group.category, "leaderboard_entry": entry, "trials": trials,
        "scores": {
            "mean_score": group.mean_score, "mean_max_score": group.mean_max_score,
            "mean_timed_score": group.mean_timed_score,
            "trials_scored": sum((t["result"]["score"] is not None) for t in trials),
        },
        "failure_causes": _cause_counts(trials),
        "warnings": list(group.warnings),
    }  # fmt: skip


def _cause_counts(trials: Sequence[Mapping[str, Any]]) -> dict[str, int]:
    counts: dict[str, int] = {}
    for t in trials:
        for f in t["failures"]:
            counts[f["cause"]] = counts.get(f["cause"], 0) + 1
    return dict(sorted(counts.items()))


def _submission(
    scene_file: SceneFile, summary: ScoreSummary, catalog: Catalog, *, draft: bool, photos: Mapping[str, bytes] | None
) -> dict[str, Any]:
    missing = _missing(scene_file, summary, photos, catalog)
    if missing and not draft:
        raise IncompleteSubmission(missing)
    paths = bundle_paths(scene_file)
    warnings = list(summary.warnings)  # fewer than three trials, a mean left out
    for group in summary.phases:
        final = group.phase is None or group.phase in ("clutter", "unknown_clutter", "sequential")
        timed = [r.timed_score is not None for r in group.reports]
        if any(timed) and not all(timed) and final:
            warnings.append(f"{group.title}: some trials record an elapsed time and some do not: "
                            "submitted in the category without time")
    values = scene_file.details.values
    submission = {
        "schema_version": SCHEMA_VERSION,
        "generator": {"name": "cepb-annotate", "version": __version__},
        "draft": bool(draft),
        "missing": [{"field": m.field, "description": m.description} for m in missing],
        "warnings": list(dict.fromkeys(warnings)),
        "convention": scene_file.convention.as_dict(),
        "category": time_category(scene_file),
        "system": {k: _plain(values.get(k)) for k in SUBMISSION_FIELDS},
        "other_details": {k: _plain(v) for k, v in values.items() if k not in SUBMISSION_FIELDS},
        "phases": [_section(g, scene_file, summary, paths, photos) for g in summary.phases],
    }
    validate_submission(submission)
    return submission


def _plain(value: Any) -> Any:
    """A JSON-ready copy: read-only mappings and tuples become dicts and lists; "" becomes None."""
    if isinstance(value, Mapping):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    return None if value == "" else value


def validate_submission(submission: Mapping[str, Any]) -> None:
    """Check a submission against the shipped schema (a located error for the first bad value)."""
    check_against_schema(submission, SCHEMA, source="submission.json")


def submission_json_bytes(submission: Mapping[str, Any]) -> bytes:
    return (json.dumps(submission, indent=2, ensure_ascii=False, allow_nan=False) + "\n").encode("utf-8")


def submission_yaml_bytes(submission: Mapping[str, Any]) -> bytes:
    return yaml.safe_dump(dict(submission), sort_keys=False, allow_unicode=True, width=100).encode("utf-8")


def _pixels(image: Any, photo: bytes | None) -> tuple[np.ndarray, str | None]:
    """The photo's upright pixels (checked against the recorded size), or a grey stand-in and a note."""
    if photo is None:
        return (np.full((image.height, image.width, 3), NEUTRAL_BACKGROUND, dtype=np.uint8),
                "photo missing: drawn on a grey background")
    pixels = read_photo(photo, name=image.file_name).pixels
    _check_photo_size(image, pixels)
    return pixels, None


def _encoded(picture: np.ndarray, path: str) -> bytes:
    return encode_jpeg(picture, quality=90) if path.endswith(".jpg") else encode_png(picture)


def overlay_bytes(run: Run, report: RunReport, photo: bytes | None, *, path: str) -> bytes:
    """The overlay picture of one run, encoded as its bundle path says (.png or .jpg).

    Without a photo it is drawn on a neutral grey of the image's size and says so.
    """
    pixels, note = _pixels(run.image, photo)
    return _encoded(render_overlay(pixels, run, report, note=note), path)


def vision_overlay_bytes(view: VisionView, attempt: AttemptReport, photo: bytes | None, *, path: str) -> bytes:
    """The overlay picture of one Vision photo: the labelled instance, the prediction, the IoU."""
    pixels, note = _pixels(view.image, photo)
    return _encoded(render_vision_overlay(pixels, view, attempt, note=note), path)


def _check_photo_size(image: Any, pixels: np.ndarray) -> None:
    # Outlines are in the recorded image's pixels; a proportionally scaled photo still fits.
    h, w = pixels.shape[:2]
    W, H = image.width, image.height
    if (w, h) != (W, H) and abs(w / h - W / H) > 0.01 * (W / H):
        raise ExportError(
            f"{image.file_name}: the photo is {w}x{h} (upright) but the scene file records {W}x{H}; "
            "the outlines would not fit it"
        )


def build_bundle(
    scene_file: SceneFile,
    photos: Mapping[str, bytes],
    catalog: Catalog,
    *,
    draft: bool = False,
) -> bytes:
    """The submission ZIP (layout in the module docstring); ``photos`` maps file names to bytes.

    Raises :class:`ExportError` naming every missing detail, missing photos included,
    unless ``draft``.
    """
    scene_bytes = scene_file_to_bytes(scene_file)
    scene_file = as_read_back(scene_file)  # every uid in the submission is the one scene.json has
    summary = _scored(scene_file, catalog)
    submission = _submission(scene_file, summary, catalog, draft=draft, photos=photos)
    paths = bundle_paths(scene_file)
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as zf:
        def add(name: str, data: bytes, *, compress: bool = True) -> None:
            info = zipfile.ZipInfo(name, date_time=_FIXED_ZIP_TIME)
            info.compress_type = zipfile.ZIP_DEFLATED if compress else zipfile.ZIP_STORED
            info.external_attr = 0o644 << 16
            zf.writestr(info, data)

        add("summary.md", summary_markdown(submission).encode("utf-8"))
        add("submission.json", submission_json_bytes(submission))
        add("submission.yaml", submission_yaml_bytes(submission))
        add("scene.json", scene_bytes)
        for run, report in zip(scene_file.runs, summary.runs):
            photo_path, overlay_path = paths[run.image.id]
            photo = photos.get(run.image.file_name)
            if photo is not None:
                add(photo_path, photo, compress=False)
            add(overlay_path, overlay_bytes(run, report, photo, path=overlay_path), compress=False)
        done: set[int] = set()
        for trial, preport in zip(scene_file.phase_trials, summary.phase_trials):
            if not isinstance(trial, VisionTrial):
                continue
            for view, attempt in zip(trial.views, preport.attempts):
                if view.image.id in done:
                    continue
                done.add(view.image.id)
                photo_path, overlay_path = paths[view.image.id]
                photo = photos.get(view.image.file_name)
                if photo is not None:
                    add(photo_path, photo, compress=False)
                add(overlay_path, vision_overlay_bytes(view, attempt, photo, path=overlay_path), compress=False)
    return buf.getvalue()
