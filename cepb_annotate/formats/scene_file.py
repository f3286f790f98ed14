"""The project's own scene file: a COCO instances JSON with the CEPB facts in ``cepb`` blocks.

Any COCO tool (CVAT, pycocotools, FiftyOne) reads a scene file as ordinary polygons; the
CEPB facts sit where COCO leaves room for them. ``docs/scene-file.md`` describes every
field with an example; ``cepb_annotate/formats/schemas/scene.schema.json`` is the JSON Schema.

- Top level: ``info``, ``licenses``, ``categories``, ``images``, ``annotations`` and
  ``"cepb": {"version": 2, "convention": {...}, "submission": {...}}``, plus, when the
  file has them, ``"configurations": {"objects": {...}, "imported_from": ...}`` and
  ``"trials": [...]`` (the intermediate phases' trials; Picking attempts sit there).
- Categories are derived from the instances on every write: a catalog object is the
  category with its Table I id and canonical name; other labels get ids 1001, 1002, ...
  in order of first appearance. Unused categories are not kept.
- Per image: ``"cepb": {"outcomes", "elapsed_s", "stage", "subset"}`` (null = not recorded),
  plus ``sequence``, ``placed_order`` and ``sequence_overrides`` for a Sequential trial
  that has them; the photo of a Vision trial instead has ``"cepb": {"phase": "vision",
  "trial", "configuration", "prediction", "time_s"}`` and at most one annotation (its
  labelled instance).
- **Versions.** A file with nothing of the intermediate phases and no pick sequence is
  written as version 1 (what earlier releases read); otherwise version 2. Both are read.
- Per annotation: the COCO fields, ``attributes.depth`` (1 = front) and
  ``attributes.hidden``, plus the instance's other attributes. The instance uid is the
  annotation id as text.
- **Holes.** COCO polygons cannot have holes, so ``segmentation`` holds each part's
  exterior ring and, only when some part has holes, ``cepb_holes`` holds one list of hole
  rings per part (aligned with ``segmentation``). COCO tools see the holes filled; this
  reader restores them exactly.
- Unknown keys are kept: top-level ones in ``SceneFile.extra``, per-image ones in
  ``Run.extra``, unknown annotation attributes in ``Instance.attributes``, and unknown
  annotation-level keys (CVAT's ``score``) in ``Instance.attributes["_coco"]``. Inside the
  ``cepb`` blocks every key must be known (a typo there would silently lose a fact).
- ``area`` (shapely area of the outline) and ``bbox`` are recomputed on every write and
  ignored on reading.

Writing is deterministic (fixed key order, unordered keys sorted, ``repr`` floats, UTF-8,
one record per line, trailing newline) and re-reading a written file gives an equal
:class:`~cepb_annotate.core.model.SceneFile`. Annotation ids follow the model's one rule
(:func:`~cepb_annotate.core.model.annotation_ids`): a uid that is a distinct whole number
is kept, the others are numbered above.
"""

from __future__ import annotations

import dataclasses
import json
from collections import Counter
from typing import Any, Mapping, Sequence

from cepb_annotate.core.catalog import Catalog, load_catalog
from cepb_annotate.core.errors import CatalogError, ExportError, FormatError, GeometryError, InvalidValue
from cepb_annotate.core.occlusion import Repair, clean_outline, outline_area
from cepb_annotate.core.model import (
    SUBMISSION_FIELDS,
    Attempt,
    Configurations,
    Convention,
    Image,
    Instance,
    Outline,
    PhaseTestDetails,
    PhaseTrial,
    PickingTrial,
    Prediction,
    Run,
    SceneFile,
    SubmissionDetails,
    VisionTrial,
    VisionView,
    annotation_ids,
    filed_photos,
    numbered_as_filed,
    thaw,
)
from cepb_annotate.formats.json_docs import check_against_schema, parse_json, unencodable_text

SCENE_FILE_VERSION = 2
"""The newest version written (and read); a file without its additions is written as version 1."""
READ_VERSIONS = (1, 2)
SCHEMA = "scene.schema.json"
UNMATCHED_CATEGORY_BASE = 1000
"""Category ids above this are labels that are not catalog objects."""
MAX_COORDINATE = 1e6
"""Coordinates beyond a million pixels (ten times the largest photo accepted) are typos, and
their areas would overflow."""
MAX_SIDE = 1_000_000
"""The largest photo width or height accepted (the same bound as the coordinates; the scene
schema states it too)."""
MAX_OBJECTS = 1_000
"""The most objects one trial (image) may hold: a CEPB box holds at most 43; far more is a
file that is not a CEPB scene, and the occlusion of N objects costs about N^2."""
MAX_VERTICES = 100_000
"""The most vertices one object's outline may have (all its rings together): a careful
hand outline has a few hundred, a traced mask a few thousand."""
MAX_LABEL = 200
"""The longest label (category name) read, in characters: catalog names are under 40."""
ANNOTATION_EXTRA = "_coco"
"""The attribute that keeps unknown annotation-level keys (e.g. CVAT's ``score``)."""

_DEFAULT_INFO = {"contributor": "", "date_created": "", "description": "", "url": "", "version": "", "year": ""}
_DEFAULT_LICENSES = [{"name": "", "id": 0, "url": ""}]
_TOP_KEYS = ("info", "licenses", "categories", "images", "annotations", "cepb")
_IMAGE_KEYS = ("id", "file_name", "width", "height", "cepb")
_ANNOTATION_KEYS = (
    "id", "image_id", "category_id", "segmentation", "cepb_holes", "area", "bbox", "iscrowd", "attributes",
)  # fmt: skip
_FIELD_ATTRIBUTES = ("depth", "hidden")


def looks_like_scene_file(obj: Mapping[str, Any]) -> bool:
    """Whether a parsed JSON document is a scene file (it has the top-level ``cepb`` block)."""
    return isinstance(obj, Mapping) and isinstance(obj.get("cepb"), Mapping)


def read_scene_file(data: bytes | str, *, source: str = "scene.json") -> SceneFile:
    """Parse and validate a scene file; :class:`FormatError` names file, location and value."""
    return read_scene_file_with_repairs(data, source=source)[0]


def read_scene_file_with_repairs(
    data: bytes | str, *, source: str = "scene.json"
) -> tuple[SceneFile, tuple[Repair, ...]]:
    """Like :func:`read_scene_file`, also returning the outline repairs the validity policy made."""
    return scene_file_from_dict(parse_json(data, source=source), source=source)


def scene_file_from_dict(doc: Any, *, source: str = "scene.json") -> tuple[SceneFile, tuple[Repair, ...]]:
    """A parsed scene file (what :func:`scene_file_to_dict` gives) read and checked as the file
    would be, with the outline repairs made; the session file keeps its scene this way."""
    if not isinstance(doc, dict):
        raise FormatError(source, "", "a scene file is a JSON object", doc)
    if "cepb" not in doc:
        raise FormatError(
            source, "", 'no top-level "cepb" block, so this is not a cepb-annotate scene file '
            "(a CVAT export is read with `cepb-annotate convert`)"
        )  # fmt: skip
    block = doc["cepb"]
    version = block.get("version") if isinstance(block, dict) else None
    if isinstance(version, (int, float)) and not isinstance(version, bool) and version not in READ_VERSIONS:
        raise FormatError(
            source, "cepb.version",
            f"scene file version {version:g} is not supported; this cepb-annotate reads versions "
            f"{' and '.join(map(str, READ_VERSIONS))} (a newer file needs a newer cepb-annotate)",
        )  # fmt: skip
    check_against_schema(doc, SCHEMA, source=source)
    return _Reader(doc, source).scene_file()


def _whole(value: Any) -> Any:
    """JSON ``3.0`` where a whole number is meant is read as ``3`` (the schema accepts both)."""
    if isinstance(value, float) and value.is_integer():
        return int(value)
    return value


class _Reader:
    """Semantic checks and model building for one schema-valid document."""

    def __init__(self, doc: dict[str, Any], source: str):
        self.doc = doc
        self.source = source
        self.repairs: list[Repair] = []
        self.catalog = load_catalog()

    def fail(self, location: str, message: str, *value: Any) -> FormatError:
        return FormatError(self.source, location, message, *value)

    def scene_file(self) -> tuple[SceneFile, tuple[Repair, ...]]:
        labels = self._categories()
        images = self._images()
        instances: dict[int, list[Instance]] = {image_id: [] for image_id in images}
        where: dict[int, list[int]] = {image_id: [] for image_id in images}
        seen: dict[int, int] = {}
        per_image: dict[Any, int] = {}
        for n, ann in enumerate(self.doc["annotations"]):
            per_image[ann["image_id"]] = count = per_image.get(ann["image_id"], 0) + 1
            if count > MAX_OBJECTS:
                raise self.fail(f"annotations[{n}]", f"a trial may hold at most {MAX_OBJECTS:,} objects; image "
                                f"{ann['image_id']} has more")
            ann_id = _whole(ann["id"])
            if ann_id in seen:
                raise self.fail(f"annotations[{n}].id", f"duplicate annotation id (also annotations[{seen[ann_id]}])", ann_id)
            seen[ann_id] = n
            image_id = _whole(ann["image_id"])
            if image_id not in images:
                raise self.fail(f"annotations[{n}].image_id", "no image has this id", image_id)
            if "phase" in images[image_id][1] and where[image_id]:
                raise self.fail(
                    f"annotations[{n}].image_id", f"a Vision photo holds one labelled instance, and image {image_id} "
                    f"already has annotations[{where[image_id][0]}]", image_id,
                )  # fmt: skip
            category_id = _whole(ann["category_id"])
            if category_id not in labels:
                raise self.fail(f"annotations[{n}].category_id", "no category has this id", category_id)
            instances[image_id].append(self._instance(n, ann, labels[category_id]))
            where[image_id].append(n)
        top = self.doc["cepb"]
        trials, trial_index = self._phase_trials(top.get("trials", []))
        views: dict[int, list[VisionView]] = {k: [] for k, t in enumerate(trials) if isinstance(t, VisionTrial)}
        runs = []
        for image_id, (image, block, extra, n) in images.items():
            if "phase" in block:
                trial_id = _whole(block["trial"])
                k = trial_index.get(trial_id)
                if k is None or not isinstance(trials[k], VisionTrial):
                    what = "no Vision trial in cepb.trials has this id" if k is None else "that trial is not a Vision trial"
                    raise self.fail(f"images[{n}].cepb.trial", what, trial_id)
                views[k].append(self._view(n, image, block, extra, instances[image_id]))
            else:
                runs.append(self._run(n, image, block, extra, instances[image_id]))
        phase_trials: list[PhaseTrial] = [
            dataclasses.replace(t, views=tuple(views[k])) if isinstance(t, VisionTrial) else t
            for k, t in enumerate(trials)
        ]
        extra = {k: v for k, v in self.doc.items() if k not in _TOP_KEYS[2:]}
        for key, default in (("info", _DEFAULT_INFO), ("licenses", _DEFAULT_LICENSES)):
            if extra.get(key) == default:
                del extra[key]  # what the writer adds by itself is not an unknown key
        scene = SceneFile(
            runs=tuple(runs),
            convention=self._convention(top.get("convention") or {}),
            details=SubmissionDetails({k: v for k, v in top.get("submission", {}).items() if k != "phases"}),
            extra=extra,
            phase_trials=tuple(phase_trials),
            configurations=self._configurations(top.get("configurations") or {}),
            phase_details=self._phase_details(top.get("submission", {}).get("phases") or {}),
        )
        return scene, tuple(self.repairs)

    def _phase_details(self, block: Mapping[str, Any]) -> PhaseTestDetails:
        """``cepb.submission.phases``: each phase's own video and times (the schema checked
        the phase names and the types)."""
        for phase, fields in block.items():
            video = fields.get("video")
            if isinstance(video, str) and not video.strip():
                raise self.fail(f"cepb.submission.phases.{phase}.video",
                                "a phase's video is a file name or link; leave it out (or null) for the system's", video)
        try:
            return PhaseTestDetails(block)
        except InvalidValue as e:  # pragma: no cover - the schema refuses what the model does
            raise self.fail("cepb.submission.phases", str(e)) from None

    def _categories(self) -> dict[int, tuple[str, int | None]]:
        """Category id -> (label, catalog id or None), checked against the catalog."""
        catalog = self.catalog
        labels: dict[int, tuple[str, int | None]] = {}
        for n, cat in enumerate(self.doc["categories"]):
            cat_id, name = _whole(cat["id"]), cat["name"]
            if cat_id in labels:
                raise self.fail(f"categories[{n}].id", "duplicate category id", cat_id)
            if len(name) > MAX_LABEL:
                raise self.fail(f"categories[{n}].name", f"a label may have at most {MAX_LABEL} characters; this one "
                                f"has {len(name):,}", name)
            if cat_id > UNMATCHED_CATEGORY_BASE:
                labels[cat_id] = (name, None)
                continue
            try:
                obj = catalog.get(cat_id)
            except CatalogError:
                raise self.fail(
                    f"categories[{n}].id",
                    f"not a catalog object id (ids up to {UNMATCHED_CATEGORY_BASE} are Table I ids; "
                    f"labels outside the catalog use ids above {UNMATCHED_CATEGORY_BASE})",
                    cat_id,
                ) from None
            if not catalog.is_name_of(name, cat_id):
                raise self.fail(f"categories[{n}].name", f"category {cat_id} is {obj.name!r} in the catalog", name)
            labels[cat_id] = (obj.name, obj.id)
        return labels

    def _images(self) -> dict[int, tuple[Image, Mapping[str, Any], dict[str, Any], int]]:
        images: dict[int, tuple[Image, Mapping[str, Any], dict[str, Any], int]] = {}
        for n, img in enumerate(self.doc["images"]):
            image_id = _whole(img["id"])
            if image_id in images:
                raise self.fail(f"images[{n}].id", f"duplicate image id (also images[{images[image_id][3]}])", image_id)
            image = Image(id=image_id, file_name=img["file_name"], width=_whole(img["width"]), height=_whole(img["height"]))
            extra = {k: v for k, v in img.items() if k not in _IMAGE_KEYS}
            images[image_id] = (image, img["cepb"], extra, n)
        return images

    def _instance(self, n: int, ann: Mapping[str, Any], label: tuple[str, int | None]) -> Instance:
        uid = str(_whole(ann["id"]))
        where = f"annotations[{n}]"
        exteriors = ann["segmentation"]
        holes = ann.get("cepb_holes", [[] for _ in exteriors])
        if len(holes) != len(exteriors):
            raise self.fail(
                f"{where}.cepb_holes", f"needs one list of holes per segmentation polygon ({len(exteriors)})", len(holes)
            )
        vertices = sum(len(flat) for flat in exteriors) + sum(len(h) for part in holes for h in part)
        if vertices > 2 * MAX_VERTICES:
            raise self.fail(f"{where}.segmentation", f"an outline may have at most {MAX_VERTICES:,} vertices; this one "
                            f"has {vertices // 2:,}")
        parts = []
        for k, flat in enumerate(exteriors):
            rings = [self._ring(f"{where}.segmentation[{k}]", flat)]
            rings += [self._ring(f"{where}.cepb_holes[{k}][{h}]", hole) for h, hole in enumerate(holes[k])]
            parts.append(tuple(rings))
        try:
            outline, repairs = clean_outline(tuple(parts), uid=uid)
        except GeometryError as e:
            # The location already names the annotation; the uid prefix would repeat it.
            raise self.fail(f"{where}.segmentation", str(e).removeprefix(f"{uid}: ")) from None
        self.repairs.extend(repairs)
        attributes = dict(ann["attributes"])
        depth = _whole(attributes.pop("depth"))
        hidden = attributes.pop("hidden", False)
        coco_extra = {k: v for k, v in ann.items() if k not in _ANNOTATION_KEYS}
        if coco_extra:
            attributes[ANNOTATION_EXTRA] = coco_extra
        return Instance(
            uid=uid, label=label[0], outline=outline, depth=depth, hidden=hidden, catalog_id=label[1],
            attributes=attributes,
        )  # fmt: skip

    def _ring(self, location: str, flat: Sequence[float]) -> tuple[tuple[float, float], ...]:
        # Checked here rather than by the schema: per-number schema checks dominate the load time.
        for k, value in enumerate(flat):
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise self.fail(f"{location}[{k}]", "must be a number", value)
            if abs(value) > MAX_COORDINATE:
                raise self.fail(f"{location}[{k}]", f"a photo-pixel coordinate must be within ±{MAX_COORDINATE:.0f}", value)
        if len(flat) % 2:
            raise self.fail(location, "a polygon needs an even number of coordinates (x, y pairs)", len(flat))
        if len(flat) < 6:
            raise self.fail(location, "a polygon needs >= 3 points", len(flat) // 2)
        return tuple((flat[i], flat[i + 1]) for i in range(0, len(flat), 2))

    def _run(self, n: int, image: Image, block: Mapping[str, Any], extra: dict[str, Any], instances: list[Instance]) -> Run:
        outcomes = block.get("outcomes")
        uids = {inst.uid for inst in instances}
        if outcomes is not None:
            for key in outcomes:
                if key not in uids:
                    raise self.fail(f"images[{n}].cepb.outcomes.{key}", "not an annotation of this image", key)
        placed_order = block.get("placed_order")
        if placed_order is not None:
            for k, key in enumerate(placed_order):
                if key not in uids:
                    raise self.fail(f"images[{n}].cepb.placed_order[{k}]", "not an annotation of this image", key)
                if placed_order.index(key) != k:
                    raise self.fail(f"images[{n}].cepb.placed_order[{k}]", "names an object placed already", key)
        overrides = block.get("sequence_overrides") or {}
        for key in overrides:
            if key not in uids:
                raise self.fail(f"images[{n}].cepb.sequence_overrides.{key}", "not an annotation of this image", key)
        sequence = block.get("sequence")
        if sequence is not None:
            sequence = [_whole(v) for v in sequence]
            for k, object_id in enumerate(sequence):
                self._object(f"images[{n}].cepb.sequence[{k}]", object_id)
                if sequence.index(object_id) != k:
                    raise self.fail(f"images[{n}].cepb.sequence[{k}]", "names an object twice in the sequence", object_id)
        corners = block.get("floor_corners")
        if corners is not None:
            for k, point in enumerate(corners):
                for c, value in enumerate(point):
                    if abs(value) > MAX_COORDINATE:
                        raise self.fail(f"images[{n}].cepb.floor_corners[{k}][{c}]",
                                        f"a photo-pixel coordinate must be within ±{MAX_COORDINATE:.0f}", value)
            corners = tuple((float(x), float(y)) for x, y in corners)
        elapsed = block.get("elapsed_s")
        return Run(
            image=image,
            instances=tuple(instances),
            outcomes=outcomes,
            elapsed_s=elapsed,
            stage=block.get("stage"),
            subset=_whole(block.get("subset")),
            extra=extra,
            sequence=None if sequence is None else tuple(sequence),
            placed_order=None if placed_order is None else tuple(placed_order),
            sequence_overrides=overrides,
            floor_corners=corners,
        )

    def _object(self, location: str, value: Any) -> int:
        """A Table I id or catalog name as the id of a (non-equipment) catalog object."""
        value = _whole(value)
        try:
            obj = self.catalog.resolve(value)
        except CatalogError as e:
            raise self.fail(location, str(e), value) from None
        if obj.equipment:
            raise self.fail(location, f"{obj.name} is equipment, not an object of the benchmark", value)
        return obj.id

    def _view(self, n: int, image: Image, block: Mapping[str, Any], extra: dict[str, Any], instances: list[Instance]) -> VisionView:
        prediction = block.get("prediction")
        return VisionView(
            image=image,
            instance=instances[0] if instances else None,
            configuration=block.get("configuration"),
            prediction=None if prediction is None else self._prediction(f"images[{n}].cepb.prediction", prediction),
            time_s=block.get("time_s"),
            extra=extra,
        )

    def _prediction(self, where: str, block: Mapping[str, Any]) -> Prediction:
        catalog_id = block.get("catalog_id")
        if catalog_id is not None:
            catalog_id = self._object(f"{where}.catalog_id", catalog_id)
        bbox = block.get("bbox")
        if bbox is not None and (bbox[2] < 0 or bbox[3] < 0):
            raise self.fail(f"{where}.bbox", "a box cannot have a negative width or height", bbox)
        exteriors = block.get("segmentation", [])
        holes = block.get("cepb_holes", [[] for _ in exteriors])
        if len(holes) != len(exteriors):
            raise self.fail(f"{where}.cepb_holes", f"needs one list of holes per segmentation polygon ({len(exteriors)})",
                            len(holes))
        parts = []
        for k, flat in enumerate(exteriors):
            rings = [self._ring(f"{where}.segmentation[{k}]", flat)]
            rings += [self._ring(f"{where}.cepb_holes[{k}][{h}]", hole) for h, hole in enumerate(holes[k])]
            parts.append(tuple(rings))
        region: Outline = ()
        if parts:
            try:
                region, repairs = clean_outline(tuple(parts), uid=f"prediction ({where})")
            except GeometryError as e:
                raise self.fail(f"{where}.segmentation", str(e)) from None
            self.repairs.extend(repairs)
        if bbox is None and not region:
            raise self.fail(where, "a prediction needs a bbox or a segmentation")
        return Prediction(
            label=block["label"], catalog_id=catalog_id, score=block.get("score"),
            box=None if bbox is None else tuple(bbox), region=region, index=block.get("index"),
        )  # fmt: skip

    def _phase_trials(self, records: Sequence[Mapping[str, Any]]) -> tuple[list[PhaseTrial], dict[int, int]]:
        """The trials of ``cepb.trials`` (Vision trials still without their photos) and id -> position."""
        trials: list[PhaseTrial] = []
        index: dict[int, int] = {}
        for k, rec in enumerate(records):
            where = f"cepb.trials[{k}]"
            trial_id = _whole(rec["id"])
            if trial_id in index:
                raise self.fail(f"{where}.id", f"duplicate trial id (also cepb.trials[{index[trial_id]}])", trial_id)
            index[trial_id] = k
            subset = _whole(rec.get("subset"))
            if rec["phase"] == "vision":
                if "attempts" in rec:
                    raise self.fail(f"{where}.attempts", "a Vision trial's attempts are its photos (images with "
                                    "\"phase\": \"vision\"), not a list of attempts")
                trials.append(VisionTrial(subset=subset, elapsed_s=rec.get("elapsed_s")))
                continue
            attempts = [self._attempt(f"{where}.attempts[{j}]", a) for j, a in enumerate(rec.get("attempts", []))]
            trials.append(PickingTrial(phase=rec["phase"], attempts=tuple(attempts), subset=subset,
                                       elapsed_s=rec.get("elapsed_s")))
        return trials, index

    def _attempt(self, where: str, rec: Mapping[str, Any]) -> Attempt:
        object_id = self._object(f"{where}.object", rec["object"])
        name = rec.get("name")
        if name is not None and not self.catalog.is_name_of(name, object_id):
            raise self.fail(f"{where}.name", f"object {object_id} is {self.catalog.get(object_id).name!r} in the catalog",
                            name)
        return Attempt(
            catalog_id=object_id, position=rec.get("position", "middle"), configuration=rec.get("configuration"),
            outcome=rec.get("outcome"), time_s=rec.get("time_s"), note=rec.get("note", ""),
        )  # fmt: skip

    def _configurations(self, block: Mapping[str, Any]) -> Configurations:
        names: dict[int, tuple[str, ...]] = {}
        for key, values in (block.get("objects") or {}).items():
            object_id = self._object(f"cepb.configurations.objects.{key}", int(key))
            for k, value in enumerate(values):
                if values.index(value) != k:
                    raise self.fail(f"cepb.configurations.objects.{key}[{k}]", "names a configuration twice", value)
            names[object_id] = tuple(values)
        return Configurations(names=names, imported_from=block.get("imported_from"))

    def _convention(self, block: Mapping[str, Any]) -> Convention:
        options = {k: v for k, v in block.items() if k != "name"}
        convention = Convention(**options)
        if "name" in block and block["name"] != convention.name:
            raise self.fail(
                "cepb.convention.name",
                f"does not match the options, which give {convention.name!r}; fix the options or drop the name",
                block["name"],
            )
        return convention


# ---------------------------------------------------------------------------- writing


def as_read_back(scene_file: SceneFile) -> SceneFile:
    """The scene file as reading its written bytes gives it, without writing them: every uid
    its annotation id (:func:`~cepb_annotate.core.model.numbered_as_filed`), catalog objects
    under their catalog name, outlines (and Vision predictions' regions) as the validity
    policy repairs them (an outline it cannot use is kept as drawn: the checks name it)."""
    catalog = load_catalog()

    def repaired(outline: Outline, uid: str) -> Outline:
        if not outline:
            return outline
        try:
            return clean_outline(outline, uid=uid)[0]
        except GeometryError:
            return outline

    def read_back(inst: Instance) -> Instance:
        obj = catalog.object_of(inst)
        outline = repaired(inst.outline, inst.uid)
        if (obj is not None and obj.name != inst.label) or outline != inst.outline:
            inst = dataclasses.replace(inst, label=obj.name if obj is not None else inst.label, outline=outline)
        return inst

    numbered = numbered_as_filed(scene_file)
    runs = tuple(dataclasses.replace(run, instances=tuple(map(read_back, run.instances))) for run in numbered.runs)
    trials: list[PhaseTrial] = []
    for trial in numbered.phase_trials:
        if isinstance(trial, VisionTrial):
            views = []
            for view in trial.views:
                pred = view.prediction
                if pred is not None and pred.region and (region := repaired(pred.region, "prediction")) != pred.region:
                    pred = dataclasses.replace(pred, region=region)
                views.append(dataclasses.replace(view, instance=read_back(view.instance) if view.instance else None,
                                                 prediction=pred))
            trial = dataclasses.replace(trial, views=tuple(views))
        trials.append(trial)
    return dataclasses.replace(numbered, runs=runs, phase_trials=tuple(trials))


def scene_file_to_bytes(scene_file: SceneFile) -> bytes:
    """The scene file as UTF-8 JSON: deterministic, one record per line, trailing newline."""
    doc = scene_file_to_dict(scene_file)
    lines = ["{"]
    for n, (key, value) in enumerate(doc.items()):
        comma = "," if n < len(doc) - 1 else ""
        if isinstance(value, list) and value:
            lines.append(f"  {_json(key)}: [")
            lines += [f"    {_json(item)}{',' if m < len(value) - 1 else ''}" for m, item in enumerate(value)]
            lines.append(f"  ]{comma}")
        else:
            lines.append(f"  {_json(key)}: {_json(value)}{comma}")
    lines.append("}")
    text = "\n".join(lines) + "\n"
    try:
        return text.encode("utf-8")
    except UnicodeEncodeError:
        raise unencodable_error("scene file", doc) from None


def unencodable_error(what: str, doc: Any) -> ExportError:
    """The writers' refusal of text no UTF-8 file can hold (an unpaired surrogate), located."""
    found = unencodable_text(doc)
    where = found[0].encode("utf-8", "backslashreplace").decode("utf-8") if found else "some text"
    return ExportError(f"{what}: cannot be written: {where} holds an unpaired surrogate, which is not valid Unicode")


def _json(value: Any) -> str:
    try:
        return json.dumps(value, ensure_ascii=False, allow_nan=False, separators=(", ", ": "))
    except ValueError:
        raise ExportError("scene file: cannot write a number that is not finite (NaN or infinity)") from None


def scene_file_to_dict(scene_file: SceneFile, *, checked: bool = True) -> dict[str, Any]:
    """The scene file as a JSON-ready dict in the file's key order.

    ``checked=False`` leaves out the check against the schema (a tenth of a second on a
    small scene): for a copy no reader depends on, such as the session file's."""
    catalog = load_catalog()
    _no_clash("the scene file's extra keys", scene_file.extra, _TOP_KEYS[2:])
    views = [(k + 1, view) for k, trial in enumerate(scene_file.phase_trials) if isinstance(trial, VisionTrial)
             for view in trial.views]
    counts = Counter(v.image.id for _, v in views)
    shared = sorted({v.image.file_name for _, v in views if counts[v.image.id] > 1})
    if shared:
        raise ExportError("scene file: a Vision photo holds one labelled instance (each object is photographed alone); "
                          f"these show several: {', '.join(shared)}")
    photos = filed_photos(scene_file)
    ids = annotation_ids(photos)
    categories: dict[int, str] = {}
    unmatched: dict[str, int] = {}
    images, annotations = [], []
    for n, run in enumerate(photos):
        _no_clash(f"image {run.image.id}'s extra keys", run.extra, _IMAGE_KEYS)
        for inst in run.instances:
            if inst.catalog_id is not None:
                category_id = inst.catalog_id
                categories[category_id] = catalog.get(inst.catalog_id).name
            else:
                category_id = unmatched.setdefault(inst.label, UNMATCHED_CATEGORY_BASE + 1 + len(unmatched))
            annotations.append(_annotation(inst, ids[run.image.id, inst.uid], run.image.id, category_id))
        if n < len(scene_file.runs):
            images.append(_image(run, ids))
        else:
            trial_id, view = views[n - len(scene_file.runs)]
            images.append(_view_image(view, trial_id))
    categories.update({cid: label for label, cid in unmatched.items()})
    extra = _sorted_json(thaw(scene_file.extra))
    doc: dict[str, Any] = {
        "info": extra.pop("info", dict(_DEFAULT_INFO)),
        "licenses": extra.pop("licenses", [dict(d) for d in _DEFAULT_LICENSES]),
        "categories": [{"id": cid, "name": categories[cid], "supercategory": ""} for cid in sorted(categories)],
        "images": images,
        "annotations": annotations,
        "cepb": {
            "version": SCENE_FILE_VERSION if uses_version_2(scene_file) else 1,
            "convention": scene_file.convention.as_dict(),
            "submission": {k: thaw(scene_file.details.values[k]) for k in SUBMISSION_FIELDS if k in scene_file.details.values},
        },
    }
    if scene_file.phase_details.values:
        doc["cepb"]["submission"]["phases"] = thaw(scene_file.phase_details.values)
    configurations = scene_file.configurations
    if configurations.names or configurations.imported_from is not None:
        doc["cepb"]["configurations"] = {
            "objects": {str(k): list(configurations.names[k]) for k in sorted(configurations.names)},
            "imported_from": configurations.imported_from,
        }
    if scene_file.phase_trials:
        doc["cepb"]["trials"] = [_phase_trial(k + 1, t, catalog) for k, t in enumerate(scene_file.phase_trials)]
    for key, kind in (("info", dict), ("licenses", list)):
        if not isinstance(doc[key], kind):
            raise ExportError(f"scene file: COCO {key} must be a {'mapping' if kind is dict else 'list'}, got {doc[key]!r}")
    doc.update(extra)
    if not checked:
        return doc
    try:
        # The writer never writes a file its reader refuses (an outcome "picked", a width 0).
        check_against_schema(doc, SCHEMA, source="")
    except FormatError as e:
        raise ExportError(f"scene file: cannot be written: {e}") from None
    return doc


def _no_clash(what: str, extra: Mapping[str, Any], reserved: Sequence[str]) -> None:
    clash = sorted(k for k in extra if k in reserved)
    if clash:
        raise ExportError(f"scene file: {what} {', '.join(clash)} clash with keys the scene file writes itself")


def uses_version_2(scene_file: SceneFile) -> bool:
    """Whether the file holds anything version 1 has no place for (then it is written as version 2)."""
    configurations = scene_file.configurations
    return bool(
        scene_file.phase_trials
        or scene_file.phase_details.values
        or configurations.names
        or configurations.imported_from is not None
        or any(r.sequence is not None or r.placed_order is not None or r.sequence_overrides
               or r.floor_corners is not None for r in scene_file.runs)
    )


def _image(run: Run, ids: Mapping[tuple[int, str], int]) -> dict[str, Any]:
    outcomes = None
    number = {uid: ids[run.image.id, uid] for uid in (i.uid for i in run.instances)}
    if run.outcomes is not None:  # the model guarantees every key is an instance of the run
        numbered = {number[uid]: o for uid, o in run.outcomes.items()}
        outcomes = {str(k): numbered[k] for k in sorted(numbered)}
    image = {"id": run.image.id, "file_name": run.image.file_name, "width": run.image.width, "height": run.image.height}
    image.update(_sorted_json(thaw(run.extra)))
    block: dict[str, Any] = {"outcomes": outcomes, "elapsed_s": run.elapsed_s, "stage": run.stage, "subset": run.subset}
    if run.sequence is not None:
        block["sequence"] = list(run.sequence)
    if run.placed_order is not None:
        block["placed_order"] = [str(number[uid]) for uid in run.placed_order]
    if run.sequence_overrides:
        overrides = {number[uid]: reason for uid, reason in run.sequence_overrides.items()}
        block["sequence_overrides"] = {str(k): overrides[k] for k in sorted(overrides)}
    if run.floor_corners is not None:
        block["floor_corners"] = [[x, y] for x, y in run.floor_corners]
    image["cepb"] = block
    return image


def _view_image(view: VisionView, trial_id: int) -> dict[str, Any]:
    image = {"id": view.image.id, "file_name": view.image.file_name, "width": view.image.width, "height": view.image.height}
    image.update(_sorted_json(thaw(view.extra)))
    image["cepb"] = {
        "phase": "vision", "trial": trial_id, "configuration": view.configuration,
        "prediction": None if view.prediction is None else _prediction(view.prediction),
        "time_s": view.time_s,
    }  # fmt: skip
    return image


def _prediction(pred: Prediction) -> dict[str, Any]:
    out: dict[str, Any] = {
        "label": pred.label, "catalog_id": pred.catalog_id, "score": pred.score,
        "bbox": None if pred.box is None else list(pred.box), "index": pred.index,
    }  # fmt: skip
    if pred.region:
        out["segmentation"] = [_flat(part[0], "prediction") for part in pred.region]
        if any(len(part) > 1 for part in pred.region):
            out["cepb_holes"] = [[_flat(hole, "prediction") for hole in part[1:]] for part in pred.region]
    return out


def _phase_trial(trial_id: int, trial: PhaseTrial, catalog: Catalog) -> dict[str, Any]:
    out: dict[str, Any] = {"id": trial_id, "phase": trial.phase, "subset": trial.subset, "elapsed_s": trial.elapsed_s}
    if isinstance(trial, PickingTrial):
        out["attempts"] = [
            {"object": a.catalog_id, "name": _catalog_name(catalog, a.catalog_id), "position": a.position,
             "configuration": a.configuration, "outcome": a.outcome, "time_s": a.time_s, "note": a.note}
            for a in trial.attempts
        ]  # fmt: skip
    return out


def _catalog_name(catalog: Catalog, object_id: int) -> str:
    try:
        return catalog.get(object_id).name
    except CatalogError:
        raise ExportError(f"scene file: an attempt names Table I id {object_id}, which is not a catalog object") from None


def _annotation(inst: Instance, ann_id: int, image_id: int, category_id: int) -> dict[str, Any]:
    attributes = _sorted_json(thaw(inst.attributes))
    coco_extra = attributes.pop(ANNOTATION_EXTRA, {})
    if not isinstance(coco_extra, dict):
        raise ExportError(f"scene file: instance {inst.uid}: attribute {ANNOTATION_EXTRA!r} must be a mapping of COCO keys")
    _no_clash(f"instance {inst.uid}'s {ANNOTATION_EXTRA!r} keys", coco_extra, _ANNOTATION_KEYS)
    for name in _FIELD_ATTRIBUTES:
        attributes.pop(name, None)  # the Instance fields are the truth
    ann: dict[str, Any] = {
        "id": ann_id,
        "image_id": image_id,
        "category_id": category_id,
        "segmentation": [_flat(part[0], inst.uid) for part in inst.outline],
    }
    if any(len(part) > 1 for part in inst.outline):
        ann["cepb_holes"] = [[_flat(hole, inst.uid) for hole in part[1:]] for part in inst.outline]
    ann["area"] = float(outline_area(inst.outline)) if inst.outline else 0
    ann["bbox"] = _bbox(inst.outline)
    ann["iscrowd"] = 0
    ann["attributes"] = {"depth": inst.depth, "hidden": inst.hidden, **attributes}
    ann.update(coco_extra)
    return ann


def _flat(ring: Sequence[tuple[float, float]], uid: str) -> list[float]:
    if len(ring) < 3:
        raise ExportError(f"scene file: instance {uid}: a polygon needs >= 3 points, got {len(ring)}")
    # Always floats, so a coordinate is written the same way whether it was built as 3 or 3.0.
    return [float(c) for point in ring for c in point]


def _bbox(outline: Outline) -> list[float]:
    points = [p for part in outline for p in part[0]]
    if not points:
        return [0, 0, 0, 0]
    xs, ys = [float(p[0]) for p in points], [float(p[1]) for p in points]
    return [min(xs), min(ys), max(xs) - min(xs), max(ys) - min(ys)]


def _sorted_json(value: Any) -> Any:
    """A copy with every mapping's keys sorted, so equal values are written identically."""
    if isinstance(value, dict):
        return {k: _sorted_json(value[k]) for k in sorted(value, key=str)}
    if isinstance(value, list):
        return [_sorted_json(v) for v in value]
    return value
