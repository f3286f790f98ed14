"""The scene file: exact round trips, deterministic bytes, COCO compatibility, located errors."""

from __future__ import annotations

import copy
import json
import re
from pathlib import Path
from typing import Any, Callable, get_args

import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from cepb_annotate.core import model
from cepb_annotate.core.errors import ExportError, FormatError
from cepb_annotate.formats.scene_file import (
    looks_like_scene_file,
    read_scene_file,
    read_scene_file_with_repairs,
    scene_file_to_bytes,
    scene_file_to_dict,
)
from cepb_annotate.core.model import Convention, Image, Instance, Run, SceneFile, SubmissionDetails
from cepb_annotate.formats.json_docs import load_schema
from fixture_files import external_bytes
from profiles import examples



def square(x: float, y: float, side: float = 10.0) -> tuple:
    return ((x, y), (x + side, y), (x + side, y + side), (x, y + side))


def roundtrip(scene: SceneFile) -> SceneFile:
    return read_scene_file(scene_file_to_bytes(scene), source="t.json")


def one_run(*instances: Instance, **run_fields: Any) -> SceneFile:
    return SceneFile(runs=(Run(image=Image(1, "p.jpg", 640, 480), instances=instances, **run_fields),))


RING_WITH_HOLE = ((square(0, 0, 40), square(10, 10, 10)),)
TWO_PARTS = ((square(0, 0),), (square(100, 100, 5.5),))
ROUND_TRIPS = [
    ("hole", one_run(Instance("1", "Mug", outline=RING_WITH_HOLE, catalog_id=10))),
    ("two holes, two parts", one_run(Instance("1", "Mug", catalog_id=10, outline=(
        (square(0, 0, 40), square(5, 5, 5), square(20, 20, 10)), (square(60, 0),))))),
    ("floor corners", one_run(Instance("1", "Mug", outline=((square(0, 0),),), catalog_id=10),
                              floor_corners=((10.5, 20.0), (600.0, 22.25), (598.0, 470.0), (12.0, 468.0)))),
    ("multi-part", one_run(Instance("7", "Scissors", outline=TWO_PARTS, depth=3, catalog_id=4))),
    ("hidden without outline", one_run(Instance("1", "Mug", hidden=True, depth=2, catalog_id=10))),
    ("hidden with outline", one_run(Instance("1", "Mug", outline=((square(1, 1),),), hidden=True, catalog_id=10))),
    ("not hidden, outline not drawn yet", one_run(Instance("1", "Mug", catalog_id=10))),
    ("depth ties", one_run(Instance("1", "Mug", outline=((square(0, 0),),), depth=2, catalog_id=10),
                           Instance("2", "Scissors", outline=((square(5, 0),),), depth=2, catalog_id=4))),
    ("attributes kept, nested", one_run(Instance("1", "Mug", outline=((square(0, 0),),), catalog_id=10,
                                                 attributes={"occluded": True, "rotation": 0.0, "note": "ünï",
                                                             "nested": {"b": [1, 2.5, None], "a": "x"}}))),
    ("unknown annotation-level key", one_run(Instance("1", "Mug", outline=((square(0, 0),),), catalog_id=10,
                                                      attributes={"_coco": {"score": 0.93}}))),
    ("unmatched labels", one_run(Instance("1", "widget", outline=((square(0, 0),),)),
                                 Instance("2", "gadget", outline=((square(50, 0),),)),
                                 Instance("3", "widget", outline=((square(90, 0),),)))),
    ("equipment sharing a name", one_run(Instance("1", "Clear Box", catalog_id=42), Instance("2", "Clear Box", catalog_id=43))),
    ("catalog name used as an unmatched label", one_run(Instance("1", "Mug", outline=((square(0, 0),),)))),
    ("outcomes recorded, time, stage, subset", one_run(
        Instance("1", "Mug", outline=((square(0, 0),),), catalog_id=10),
        Instance("2", "Scissors", outline=((square(5, 0),),), catalog_id=4),
        outcomes={"1": "placed", "2": "system_blocked"}, elapsed_s=412.25, stage="sequential", subset="full")),
    ("outcomes recorded but empty", one_run(Instance("1", "Mug", catalog_id=10), outcomes={})),
    ("no instances", one_run()),
    ("unknown image keys", one_run(extra={"license": 0, "flickr_url": "", "date_captured": 0})),
    ("several runs", SceneFile(runs=(
        Run(Image(3, "c.jpg", 10, 10), (Instance("5", "Mug", outline=((square(0, 0, 2),),), catalog_id=10),)),
        Run(Image(1, "a.jpg", 10, 10), (Instance("2", "Mug", outline=((square(0, 0, 3),),), catalog_id=10),),
            elapsed_s=12),
    ))),
    ("convention and details", SceneFile(
        runs=(), convention=Convention(sigmoid="printed", gamma="sum", weights="suction", time_clamp="none"),
        details=SubmissionDetails({"team": "Lab", "robot_model": "UR5e", "time_overall_s": 415.5, "video": None}))),
    ("unknown top-level keys, own info and licenses", SceneFile(extra={
        "info": {"description": "trials of 3 May", "year": 2026}, "licenses": [],
        "x_lab": {"z": 1, "a": [True, False]}})),
]  # fmt: skip


@pytest.mark.parametrize("scene", [s for _, s in ROUND_TRIPS], ids=[i for i, _ in ROUND_TRIPS])
def test_written_scene_file_reads_back_equal(scene: SceneFile) -> None:
    assert roundtrip(scene) == scene


@pytest.mark.parametrize("scene", [s for _, s in ROUND_TRIPS], ids=[i for i, _ in ROUND_TRIPS])
def test_writing_is_deterministic_and_stable(scene: SceneFile) -> None:
    data = scene_file_to_bytes(scene)
    assert data == scene_file_to_bytes(roundtrip(scene))
    assert data.endswith(b"}\n") and not data.endswith(b"\n\n")
    json.loads(data.decode("utf-8"))


def test_holes_are_written_as_exteriors_plus_cepb_holes() -> None:
    ann = scene_file_to_dict(ROUND_TRIPS[0][1])["annotations"][0]
    assert ann["segmentation"] == [[0, 0, 40, 0, 40, 40, 0, 40]]
    assert ann["cepb_holes"] == [[[10, 10, 20, 10, 20, 20, 10, 20]]]
    assert ann["area"] == 1500.0 and ann["bbox"] == [0, 0, 40, 40] and ann["iscrowd"] == 0


def test_outline_without_holes_has_no_cepb_holes_key() -> None:
    ann = scene_file_to_dict(one_run(Instance("1", "Mug", outline=TWO_PARTS, catalog_id=10)))["annotations"][0]
    assert "cepb_holes" not in ann and len(ann["segmentation"]) == 2


def test_hidden_object_without_outline_is_an_empty_coco_annotation() -> None:
    ann = scene_file_to_dict(one_run(Instance("1", "Mug", hidden=True, depth=4, catalog_id=10)))["annotations"][0]
    assert (ann["segmentation"], ann["bbox"], ann["area"]) == ([], [0, 0, 0, 0], 0)
    assert ann["attributes"] == {"depth": 4, "hidden": True}


def test_categories_are_catalog_ids_and_names_then_labels_above_1000() -> None:
    scene = one_run(
        Instance("1", "zeta", outline=((square(0, 0),),)),
        Instance("2", "cheez-it box", outline=((square(0, 0),),), catalog_id=1),
        Instance("3", "alpha", outline=((square(0, 0),),)),
    )
    cats = scene_file_to_dict(scene)["categories"]
    assert [(c["id"], c["name"]) for c in cats] == [(1, "Cheez-it Cracker box"), (1001, "zeta"), (1002, "alpha")]
    assert roundtrip(scene).runs[0].instances[1].label == "Cheez-it Cracker box"


def test_uids_that_are_not_distinct_numbers_are_renumbered_and_outcomes_follow() -> None:
    scene = SceneFile(runs=(
        Run(Image(1, "a.jpg", 9, 9), (Instance("7", "Mug", catalog_id=10), Instance("abc", "Mug", catalog_id=10)),
            outcomes={"7": "placed", "abc": "dropped"}),
        Run(Image(2, "b.jpg", 9, 9), (Instance("7", "Mug", catalog_id=10), Instance("007", "Mug", catalog_id=10))),
    ))  # fmt: skip
    back = roundtrip(scene)
    assert [[i.uid for i in r.instances] for r in back.runs] == [["7", "8"], ["9", "10"]]
    assert dict(back.runs[0].outcomes) == {"7": "placed", "8": "dropped"}


def test_depth_and_hidden_fields_win_over_same_named_attributes() -> None:
    scene = one_run(Instance("1", "Mug", depth=3, catalog_id=10, attributes={"depth": 9, "hidden": True}))
    assert scene_file_to_dict(scene)["annotations"][0]["attributes"] == {"depth": 3, "hidden": False}


def test_non_ascii_text_is_written_as_utf8() -> None:
    data = scene_file_to_bytes(one_run(Instance("1", "Würfel", outline=((square(0, 0),),))))
    assert "Würfel".encode() in data


@pytest.mark.parametrize(
    "scene, message",
    [
        (SceneFile(extra={"images": []}), "scene file: the scene file's extra keys images clash"),
        (one_run(extra={"cepb": 1}), "scene file: image 1's extra keys cepb clash"),
        (one_run(Instance("1", "Mug", attributes={"_coco": {"bbox": 1}})), "scene file: instance 1's '_coco' keys bbox"),
        (one_run(Instance("1", "Mug", attributes={"_coco": 3})), "scene file: instance 1: attribute '_coco' must be a mapping of COCO keys"),
        (SceneFile(extra={"info": None}), "scene file: COCO info must be a mapping, got None"),
        (SceneFile(extra={"licenses": {}}), "scene file: COCO licenses must be a list, got {}"),
        (SceneFile(runs=(Run(Image(1, "p.jpg", 0, 480)),)),
         "scene file: cannot be written: images[0].width: must be >= 1; the photo's width in pixels (got 0)"),
        (one_run(Instance("1", "Mug", outline=((((0, 0), (1, 1)),),))), "scene file: instance 1: a polygon needs >= 3"),
    ],
    ids=["top-level extra clash", "image extra clash", "annotation extra clash", "annotation extra type",
         "info not a mapping", "licenses not a list", "width 0", "two-point ring"],
)
def test_unwritable_values_raise_export_error(scene: SceneFile, message: str) -> None:
    with pytest.raises(ExportError) as caught:
        scene_file_to_bytes(scene)
    assert str(caught.value).startswith(message)


@pytest.mark.filterwarnings("ignore:__array__ implementation:DeprecationWarning")  # inside pycocotools
def test_written_file_loads_in_pycocotools_with_matching_area() -> None:
    from pycocotools.coco import COCO

    coco = COCO()
    coco.dataset = json.loads(scene_file_to_bytes(one_run(Instance("1", "Mug", outline=TWO_PARTS, catalog_id=10))))
    coco.createIndex()
    ann = coco.loadAnns([1])[0]
    assert coco.annToMask(ann).sum() == pytest.approx(ann["area"], rel=0.1)
    assert coco.loadCats([10])[0]["name"] == "Mug"


def test_self_intersecting_polygon_is_repaired_and_reported() -> None:
    doc = scene_file_to_dict(one_run(Instance("4", "Mug", outline=((square(0, 0),),), catalog_id=10)))
    doc["annotations"][0]["segmentation"] = [[0, 0, 10, 10, 10, 0, 0, 10]]  # a bow-tie
    scene, repairs = read_scene_file_with_repairs(json.dumps(doc), source="t.json")
    assert [r.uid for r in repairs] == ["4"]
    assert scene.runs[0].instances[0].outline != ()


def test_looks_like_scene_file_needs_the_cepb_block() -> None:
    assert looks_like_scene_file(scene_file_to_dict(SceneFile()))
    assert not looks_like_scene_file({"images": [], "annotations": [], "categories": []})


def test_cvat_export_is_not_mistaken_for_a_scene_file() -> None:
    data = external_bytes("a0v1_street_image_instances_default.json")
    assert not looks_like_scene_file(json.loads(data))
    with pytest.raises(FormatError, match='no top-level "cepb" block'):
        read_scene_file(data, source="instances_default.json")


def test_documented_example_reads_and_is_written_back_byte_for_byte() -> None:
    page = Path(__file__).resolve().parents[1] / "docs" / "scene-file.md"
    example = re.search(r"```json\n(.*?)```", page.read_text(encoding="utf-8"), re.S).group(1)
    scene = read_scene_file(example, source="scene-file.md")
    assert scene_file_to_bytes(scene).decode("utf-8") == example
    assert [i.outline[0][1:] for i in scene.runs[0].instances[1:2]] == [(square(180, 110, 20),)]


def test_documented_outcomes_are_the_models_vocabulary_and_words() -> None:
    page = (Path(__file__).resolve().parents[1] / "docs" / "scene-file.md").read_text(encoding="utf-8")
    rows = dict(re.findall(r"^\| `([a-z_]+)` \| (.+?) \|$", page, re.M))
    assert {k: v for k, v in rows.items() if k in model.OUTCOMES} == dict(model.OUTCOME_TEXT)


def test_schema_vocabularies_match_the_model() -> None:
    defs = load_schema("scene.schema.json")["$defs"]
    assert tuple(defs["outcome"]["enum"]) == model.OUTCOMES
    assert tuple(defs["runBlock"]["properties"]["stage"]["enum"]) == (*model.STAGES, None)
    assert tuple(defs["runBlock"]["properties"]["subset"]["enum"]) == (*model.SUBSETS, None)
    submission = defs["fileBlock"]["properties"]["submission"]["properties"]
    assert tuple(submission) == (*model.SUBMISSION_FIELDS, "phases")
    assert tuple(submission["phases"]["propertyNames"]["enum"]) == model.PHASES
    assert tuple(submission["phases"]["additionalProperties"]["properties"]) == model.PHASE_DETAIL_FIELDS
    convention = defs["fileBlock"]["properties"]["convention"]["properties"]
    for name, literal in (("sigmoid", model.SigmoidSign), ("gamma", model.GammaAggregation),
                          ("weights", model.Weights), ("time_clamp", model.TimeClamp)):  # fmt: skip
        assert tuple(convention[name]["enum"]) == get_args(literal)


# ------------------------------------------------------------------ malformed files

VALID = scene_file_to_dict(one_run(
    Instance("1", "Mug", outline=RING_WITH_HOLE, depth=1, catalog_id=10),
    Instance("2", "widget", outline=((square(20, 0),),), depth=2),
    Instance("3", "Scissors", hidden=True, depth=3, catalog_id=4),
    outcomes={"1": "placed", "2": "dropped"}, elapsed_s=100, stage="clutter", subset=1,
))  # fmt: skip


def mutate(path: str, value: Any = None, *, delete: bool = False) -> Callable[[dict], Any]:
    """A mutation setting (or deleting) one dotted/indexed location of the valid sample."""

    def apply(doc: dict) -> dict:
        keys = path.split(".")
        target: Any = doc
        for key in keys[:-1]:
            target = target[int(key) if isinstance(target, list) else key]
        last: Any = int(keys[-1]) if isinstance(target, list) else keys[-1]
        if delete:
            del target[last]
        else:
            target[last] = value
        return doc

    return apply


def raw(text: bytes) -> Callable[[dict], bytes]:
    return lambda doc: text


MALFORMED = [
    ("not JSON", raw(b'{"images": [,]}'), "s.json: line 1 column 13: not valid JSON: Expecting value"),
    ("not UTF-8", raw(b'{"a": "\xff"}'), 's.json: byte 7: not UTF-8 text (got "ff227d")'),
    ("NaN", raw(b'{"cepb": NaN}'), 's.json: line 1 column 10: numbers must be finite (NaN and infinity are not JSON) (got "NaN")'),
    ("infinity on line 2", raw(b'{"a": "NaN",\n "b": -Infinity}'),
     's.json: line 2 column 7: numbers must be finite (NaN and infinity are not JSON) (got "-Infinity")'),
    ("nested too deeply", raw(b"[" * 100_000), "s.json: not valid JSON: nested too deeply"),
    ("huge integer", raw(b'{"a": 1' + b"0" * 5000 + b"}"),
     's.json: line 1 column 7: a whole number beyond ±9007199254740992 (2^53) is not exact in JSON'
     ' (got "100000000000... (5001 digits)")'),
    ("integer past 2^53", raw(b'{"a": -9007199254740993}'),
     's.json: line 1 column 7: a whole number beyond ±9007199254740992 (2^53) is not exact in JSON'
     ' (got "-9007199254740993")'),
    ("top level a list", raw(b"[]"), "s.json: a scene file is a JSON object (got [])"),
    ("no cepb block", mutate("cepb", delete=True),
     's.json: no top-level "cepb" block, so this is not a cepb-annotate scene file'
     " (a CVAT export is read with `cepb-annotate convert`)"),
    ("future version", mutate("cepb.version", 3),
     "s.json: cepb.version: scene file version 3 is not supported; this cepb-annotate reads versions 1 and 2 "
     "(a newer file needs a newer cepb-annotate)"),
    ("version text", mutate("cepb.version", "1"), 's.json: cepb.version: must be a whole number (got "1")'),
    ("missing images", mutate("images", delete=True), 's.json: missing required key "images"'),
    ("unknown key in cepb block", mutate("images.0.cepb.elapsed", 3),
     's.json: images[0].cepb: unknown key "elapsed" (did you mean "elapsed_s"?)'),
    ("depth 0", mutate("annotations.1.attributes.depth", 0),
     "s.json: annotations[1].attributes.depth: must be >= 1; a depth rank, 1 = the front-most object (got 0)"),
    ("depth missing", mutate("annotations.1.attributes.depth", delete=True),
     's.json: annotations[1].attributes: missing required key "depth"'),
    ("depth text", mutate("annotations.0.attributes.depth", "front"),
     's.json: annotations[0].attributes.depth: must be a whole number; a depth rank, 1 = the front-most object'
     ' (got "front")'),
    ("hidden not boolean", mutate("annotations.2.attributes.hidden", "yes"),
     's.json: annotations[2].attributes.hidden: must be true or false (got "yes")'),
    ("unknown outcome", mutate("images.0.cepb.outcomes.1", "picked"),
     's.json: images[0].cepb.outcomes.1: must be one of "placed", "not_attempted", "path_planning_failed",'
     ' "path_not_followed", "grasp_failed", "dropped", "fell_or_broke", "system_blocked", "wrong_detection",'
     ' "sequence_not_respected" (got "picked")'),
    ("outcome key not an id", mutate("images.0.cepb.outcomes.Mug", "placed"),
     's.json: images[0].cepb.outcomes: outcomes are keyed by annotation id, e.g. "12" (got "Mug")'),
    ("outcome of another image's annotation", mutate("images.0.cepb.outcomes.9", "placed"),
     's.json: images[0].cepb.outcomes.9: not an annotation of this image (got "9")'),
    ("negative time", mutate("images.0.cepb.elapsed_s", -5),
     "s.json: images[0].cepb.elapsed_s: must be >= 0; the whole task's elapsed time in seconds (got -5)"),
    ("subset 5", mutate("images.0.cepb.subset", 5),
     's.json: images[0].cepb.subset: must be one of 1, 2, 3, 4, "full", null (got 5)'),
    ("unknown stage", mutate("images.0.cepb.stage", "stage1"),
     's.json: images[0].cepb.stage: must be one of "clutter", "unknown_clutter", "sequential", null (got "stage1")'),
    ("duplicate image id", lambda d: d["images"].append(copy.deepcopy(d["images"][0])) or d,
     "s.json: images[1].id: duplicate image id (also images[0]) (got 1)"),
    ("duplicate annotation id", mutate("annotations.2.id", 1),
     "s.json: annotations[2].id: duplicate annotation id (also annotations[0]) (got 1)"),
    ("unknown image id", mutate("annotations.1.image_id", 9),
     "s.json: annotations[1].image_id: no image has this id (got 9)"),
    ("unknown category id", mutate("annotations.1.category_id", 1005),
     "s.json: annotations[1].category_id: no category has this id (got 1005)"),
    ("category id outside the catalog", mutate("categories.0.id", 77),
     "s.json: categories[0].id: not a catalog object id (ids up to 1000 are Table I ids; labels outside the"
     " catalog use ids above 1000) (got 77)"),
    ("category name of another object", mutate("categories.0.name", "Mug"),
     "s.json: categories[0].name: category 4 is 'Scissors' in the catalog (got \"Mug\")"),
    ("duplicate category id", lambda d: d["categories"].append(dict(d["categories"][0])) or d,
     "s.json: categories[3].id: duplicate category id (got 4)"),
    ("two-point polygon", mutate("annotations.1.segmentation.0", [0, 0, 5, 5]),
     "s.json: annotations[1].segmentation[0]: a polygon needs >= 3 points (got 2)"),
    ("odd coordinate count", mutate("annotations.1.segmentation.0", [0, 0, 5, 5, 9, 0, 3]),
     "s.json: annotations[1].segmentation[0]: a polygon needs an even number of coordinates (x, y pairs) (got 7)"),
    ("coordinate not a number", mutate("annotations.1.segmentation.0.3", "5"),
     's.json: annotations[1].segmentation[0][3]: must be a number (got "5")'),
    ("coordinate too large", mutate("annotations.1.segmentation.0.3", 1e300),
     "s.json: annotations[1].segmentation[0][3]: a photo-pixel coordinate must be within ±1000000 (got 1e+300)"),
    ("RLE mask", mutate("annotations.1.segmentation", {"counts": [0, 20], "size": [5, 4]}),
     "s.json: annotations[1].segmentation: must be a list; a list of polygons [x1, y1, x2, y2, ...]; masks (RLE)"
     ' are not part of a scene file, convert the CVAT export instead (got {"counts": [0, 20], "size": [5, 4]})'),
    ("crowd", mutate("annotations.1.iscrowd", 1), "s.json: annotations[1].iscrowd: must be 0; scene files hold"
     " polygons only (got 1)"),
    ("holes not aligned", mutate("annotations.0.cepb_holes", []),
     "s.json: annotations[0].cepb_holes: needs one list of holes per segmentation polygon (1) (got 0)"),
    ("two-point hole", mutate("annotations.0.cepb_holes.0.0", [1, 1, 2, 2]),
     "s.json: annotations[0].cepb_holes[0][0]: a polygon needs >= 3 points (got 2)"),
    ("unknown convention option", mutate("cepb.convention.sigmoid", "plus"),
     's.json: cepb.convention.sigmoid: must be one of "corrected", "printed" (got "plus")'),
    ("stale convention name", mutate("cepb.convention.gamma", "sum"),
     "s.json: cepb.convention.name: does not match the options, which give 'cepb-2024+gamma=sum'; fix the options"
     ' or drop the name (got "cepb-2024")'),
    ("unknown submission field", mutate("cepb.submission.robot", "UR5"),
     's.json: cepb.submission: unknown key "robot" (did you mean "robot_model"?)'),
    ("image width zero", mutate("images.0.width", 0),
     "s.json: images[0].width: must be >= 1; the photo's width in pixels (got 0)"),
    ("image width beyond the coordinate bound", mutate("images.0.width", 10**7),
     "s.json: images[0].width: must be <= 1000000; the photo's width in pixels (got 10000000)"),
    ("image without file name", mutate("images.0.file_name", ""), "s.json: images[0].file_name: must not be empty"
     ' (got "")'),
    ("zero-area polygon", mutate("annotations.1.segmentation.0", [0, 0, 5, 0, 10, 0]),
     "s.json: annotations[1].segmentation: part 1, ring 1 (exterior): the ring encloses no area (its points are"
     " collinear)"),
]  # fmt: skip


@pytest.mark.parametrize("change, message", [(c, m) for _, c, m in MALFORMED], ids=[i for i, _, _ in MALFORMED])
def test_malformed_scene_file_gives_located_error(change: Callable[[dict], Any], message: str) -> None:
    changed = change(copy.deepcopy(VALID))
    data = changed if isinstance(changed, bytes) else json.dumps(changed).encode()
    with pytest.raises(FormatError) as caught:
        read_scene_file(data, source="s.json")
    assert str(caught.value) == message


def test_valid_sample_of_the_mutation_table_reads() -> None:
    scene = read_scene_file(json.dumps(VALID), source="s.json")
    assert [i.uid for i in scene.runs[0].instances] == ["1", "2", "3"]


def test_whole_numbers_written_as_floats_are_read_as_integers() -> None:
    doc = copy.deepcopy(VALID)
    doc["annotations"][1]["attributes"]["depth"] = 2.0
    doc["images"][0]["cepb"]["subset"] = 1.0
    run = read_scene_file(json.dumps(doc), source="s.json").runs[0]
    assert run.instances[1].depth == 2 and isinstance(run.instances[1].depth, int) and run.subset == 1


# ------------------------------------------------------------------ random round trips

_text = st.text(st.characters(codec="utf-8", exclude_categories=("Cs",)), max_size=8)
_json_leaf = st.none() | st.booleans() | st.integers(-(10**6), 10**6) | st.floats(allow_nan=False, allow_infinity=False) | _text
_json_value = st.recursive(_json_leaf, lambda inner: st.lists(inner, max_size=3) | st.dictionaries(_text, inner, max_size=3), max_leaves=6)
_coordinate = st.floats(-1e4, 1e4, allow_nan=False).map(lambda v: round(v, 3))


@st.composite
def _outline(draw: st.DrawFn) -> model.Outline:
    """Disjoint axis-aligned parts (side >= 2) with optional holes strictly inside: valid as drawn."""
    parts = []
    for n in range(draw(st.integers(0, 3))):
        x, y = draw(_coordinate) + n * 30000, draw(_coordinate)
        side = draw(st.floats(8, 1000).map(lambda v: round(v, 2)))
        rings = [square(x, y, side)]
        if draw(st.booleans()):
            rings.append(square(x + side / 4, y + side / 4, side / 2))
        parts.append(tuple(rings))
    return tuple(parts)


@st.composite
def _instance(draw: st.DrawFn, uid: int) -> Instance:
    catalog_id = draw(st.none() | st.integers(1, 40))
    label = draw(_text) if catalog_id is None else _catalog_name(catalog_id)
    attributes = draw(st.dictionaries(_text.filter(lambda k: k not in ("depth", "hidden", "_coco")), _json_value, max_size=3))
    return Instance(
        uid=str(uid), label=label, outline=draw(_outline()), depth=draw(st.integers(1, 50)),
        hidden=draw(st.booleans()), catalog_id=catalog_id, attributes=attributes,
    )  # fmt: skip


def _catalog_name(catalog_id: int) -> str:
    from cepb_annotate.core.catalog import load_catalog

    return load_catalog().get(catalog_id).name


@st.composite
def _scene_file(draw: st.DrawFn) -> SceneFile:
    runs, next_uid = [], 1
    for image_id in draw(st.lists(st.integers(0, 10**6), unique=True, max_size=3)):
        instances = []
        for _ in range(draw(st.integers(0, 4))):
            instances.append(draw(_instance(next_uid)))
            next_uid += draw(st.integers(1, 3))
        uids = [i.uid for i in instances]
        outcomes = draw(st.none() | st.dictionaries(st.sampled_from(uids), st.sampled_from(model.OUTCOMES)) if uids else st.none() | st.just({}))
        runs.append(Run(
            image=Image(image_id, draw(_text.filter(bool)), draw(st.integers(1, 9000)), draw(st.integers(1, 9000))),
            instances=tuple(instances), outcomes=outcomes,
            elapsed_s=draw(st.none() | st.floats(0, 1e5) | st.integers(0, 10**5)),
            stage=draw(st.none() | st.sampled_from(model.STAGES)), subset=draw(st.none() | st.sampled_from(model.SUBSETS)),
            extra=draw(st.dictionaries(st.sampled_from(["license", "coco_url", "x"]), _json_value, max_size=2)),
        ))  # fmt: skip
    details = draw(st.dictionaries(st.sampled_from(list(model.SUBMISSION_FIELDS)), st.none() | _text | st.floats(0, 1e4)))
    convention = Convention(
        sigmoid=draw(st.sampled_from(get_args(model.SigmoidSign))), gamma=draw(st.sampled_from(get_args(model.GammaAggregation))),
        weights=draw(st.sampled_from(get_args(model.Weights))), time_clamp=draw(st.sampled_from(get_args(model.TimeClamp))),
    )  # fmt: skip
    extra = draw(st.fixed_dictionaries({}, optional={
        "info": st.dictionaries(_text, _json_value, max_size=2), "licenses": st.lists(_json_value, max_size=2),
        "x_lab": _json_value}))  # fmt: skip
    return SceneFile(runs=tuple(runs), convention=convention, details=SubmissionDetails(details), extra=extra)


@settings(max_examples=examples(60), deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(_scene_file())
def test_random_scene_files_round_trip_exactly(scene: SceneFile) -> None:
    data = scene_file_to_bytes(scene)
    back = read_scene_file(data, source="random.json")
    assert back == scene
    assert scene_file_to_bytes(back) == data


def _paths(value: Any, prefix: tuple = ()) -> list[tuple]:
    """Every location inside a JSON value, as key/index tuples."""
    found = [prefix] if prefix else []
    if isinstance(value, dict):
        for k, v in value.items():
            found += _paths(v, prefix + (k,))
    elif isinstance(value, list):
        for i, v in enumerate(value):
            found += _paths(v, prefix + (i,))
    return found


VALID_PATHS = _paths(VALID)


@settings(max_examples=examples(150), deadline=None)
@given(st.sampled_from(VALID_PATHS), _json_value | st.integers() | st.floats(allow_nan=False, allow_infinity=False))
# A whole number written as a float past 2^53 (1e17) was read as an int the reader then
# refused when the file was written back: refused at once now, where it stands.
@example(("annotations", 0, "attributes", "depth"), 1e17)
@example(("annotations", 0, "id"), 1e17)
@example(("images", 0, "id"), 2.0**53 + 2)
def test_any_one_changed_value_reads_or_gives_a_located_format_error(path: tuple, value: Any) -> None:
    doc = copy.deepcopy(VALID)
    target = doc
    for key in path[:-1]:
        target = target[key]
    target[path[-1]] = value
    try:
        scene = read_scene_file(json.dumps(doc), source="s.json")
    except FormatError as e:
        assert str(e).startswith("s.json") and "\n" not in str(e)
    else:
        assert read_scene_file(scene_file_to_bytes(scene), source="again.json") == scene


@settings(max_examples=examples(100), deadline=None)
@given(st.binary(max_size=64) | st.builds(lambda t: t.encode(), st.text(alphabet='{}[]":,01 acepbnul', max_size=40)))
def test_arbitrary_bytes_give_a_format_error_or_a_scene_file(data: bytes) -> None:
    try:
        read_scene_file(data, source="junk.json")
    except FormatError as e:
        assert str(e).startswith("junk.json")


@pytest.mark.parametrize("path, value, message", [
    (("annotations", 0, "attributes", "depth"), 1e17, "annotations[0].attributes.depth: must be <= 1000000000"),
    (("annotations", 0, "id"), 1e17, "annotations[0].id: must be <= 9007199254740992"),
    (("images", 0, "id"), 2.0**53 + 2, "images[0].id: must be <= 9007199254740992"),
])
def test_whole_numbers_written_as_huge_floats_are_refused_where_they_stand(path: tuple, value: float, message: str) -> None:
    doc = copy.deepcopy(VALID)
    target = doc
    for key in path[:-1]:
        target = target[key]
    target[path[-1]] = value
    with pytest.raises(FormatError, match=re.escape(f"s.json: {message}")):
        read_scene_file(json.dumps(doc), source="s.json")


def test_the_schema_bounds_are_the_readers_bounds() -> None:
    from cepb_annotate.formats.json_docs import MAX_EXACT_INT
    from cepb_annotate.formats.shapes import MAX_ORDER

    schema = load_schema("scene.schema.json")
    assert schema["$defs"]["id"]["maximum"] == MAX_EXACT_INT
    depth = schema["$defs"]["annotation"]["properties"]["attributes"]["properties"]["depth"]
    assert depth["maximum"] == MAX_ORDER


def test_floor_corners_are_written_as_version_2_and_bad_ones_are_located():
    scene = one_run(floor_corners=((10, 20), (600, 22), (598, 470), (12, 468)))
    doc = scene_file_to_dict(scene)
    assert doc["cepb"]["version"] == 2
    assert doc["images"][0]["cepb"]["floor_corners"] == [[10.0, 20.0], [600.0, 22.0], [598.0, 470.0], [12.0, 468.0]]
    assert roundtrip(scene).runs[0].floor_corners == scene.runs[0].floor_corners
    assert scene_file_to_dict(one_run())["cepb"]["version"] == 1  # none marked: still version 1
    doc["images"][0]["cepb"]["floor_corners"] = [[10, 20], [600, 22], [598, 470]]
    with pytest.raises(FormatError, match=r"images\[0\]\.cepb\.floor_corners"):
        read_scene_file(json.dumps(doc), source="t.json")
    doc["images"][0]["cepb"]["floor_corners"] = [[10, 20], [600, 22], [598, 470], [12, "x"]]
    with pytest.raises(FormatError, match=r"images\[0\]\.cepb\.floor_corners\[3\]\[1\]"):
        read_scene_file(json.dumps(doc), source="t.json")
