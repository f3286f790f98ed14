"""The rules behind the app's friction fixes, without a browser: what an import infers,
what the bundle line says, the objects table's outcome controls."""

from __future__ import annotations

from cepb_annotate.app import files
from cepb_annotate.core.catalog import load_catalog
from cepb_annotate.core.model import Image, Instance, Run, SceneFile
from cepb_annotate.formats.shapes import ImportResult
from cepb_annotate.session.session import Session
from cepb_annotate.view import scene, text

CATALOG = load_catalog()
TRI = ((((0.0, 0.0), (9.0, 0.0), (9.0, 9.0)),),)


def _result(*ids: int) -> ImportResult:
    run = Run(Image(1, "a.jpg", 10, 10), instances=tuple(
        Instance(str(k), CATALOG.get(i).name, TRI, depth=k, catalog_id=i) for k, i in enumerate(ids, start=1)))
    return ImportResult(SceneFile(runs=(run,)), {}, {}, {})


def test_an_import_takes_the_one_subset_of_its_objects_else_the_replaced_trials_else_none() -> None:
    inferred, said = files.with_subsets(_result(3, 8), CATALOG, None)
    assert inferred.scene_file.runs[0].subset == 1 and said == ["a.jpg: subset 1, from its objects"]
    mixed, said = files.with_subsets(_result(3, 11), CATALOG, 4)
    assert mixed.scene_file.runs[0].subset == 4 and "as the trial it replaced" in said[0]
    unknown, said = files.with_subsets(_result(3, 11), CATALOG, None)
    assert unknown.scene_file.runs[0].subset is None and "choose it in the Run tab" in said[0]
    assert scene.trial_warnings(unknown.scene_file.runs[0])[0].startswith("The subset of this trial is not set")


def test_only_an_untouched_single_trial_is_a_placeholder() -> None:
    s = Session(SceneFile(runs=(Run(Image(1, "a.jpg", 100, 100), subset=1),)), catalog=CATALOG)
    assert files.untouched_placeholder(s) == 0
    s.begin_outline(3)
    s.add_draft_point(1, 1)
    assert files.untouched_placeholder(s) is None  # worked on: it has an undo step


def test_the_bundle_line_speaks_of_fields_and_tabs_not_keys() -> None:
    needs = text.bundle_needs([("system.robot_model", "model of the robot"), ("system.time_vision_s", "time"),
                               ("clutter.trials[2].outcomes", "what the robot did with each object in b.jpg")])
    assert needs == ("the details robot model, time vision (s) (Submission details, above)",
                     "what the robot did with each object in b.jpg (Annotate tab, the objects table)")
    line = text.bundle_needs_markdown([("trials[1].stage", "the phase test of <b>.jpg")], timed=False)
    assert "system." not in line and "trials[" not in line and "&lt;b&gt;" in line
    assert text.bundle_needs_markdown([], timed=True).startswith("**Ready:**")


def test_each_row_of_the_objects_table_has_one_outcome_control_showing_the_recorded_outcome() -> None:
    s = Session(SceneFile(runs=(Run(Image(1, "a.jpg", 100, 100), subset=1, instances=(
        Instance("1", "Mug", TRI, depth=1, catalog_id=10), Instance("2", "x' onclick='y", TRI, depth=2)),
        outcomes={"2": "grasp_failed"}),)), catalog=CATALOG)
    html = scene.tables(s, channel="chan").objects_html
    assert html.count("<select") == 2 and html.count("data-uid=") == 4  # each row and its control
    assert "<option value='grasp_failed' selected" in html
    assert "onclick='y" not in html  # a label from a file stays text
    # Every key's outcome is listed, and the keys are the ones the entries show.
    assert [scene.outcome_choice(o).split()[0] for o in scene.OUTCOME_KEYS.values() if o] == list("P123456789")


def test_a_unique_word_or_prefix_chooses_the_object() -> None:
    choices = text.object_choices(CATALOG, 1)
    assert text.chosen_by_typing(choices, "clamp", CATALOG) == "Small Clamp · id 6 · d 2.50"  # a word, not "Clamping"
    assert text.chosen_by_typing(choices, "clamping", CATALOG) == "Clamping Plate · id 24 · d 1.75 · subset 3"
    assert text.chosen_by_typing(choices, "cheez", CATALOG) == "Cheez-it Cracker box · id 1 · d 1.50"  # a prefix
    assert text.chosen_by_typing(choices, "2", CATALOG) == "French's Mustard bottle · id 2 · d 2.25"  # an exact id
    assert text.chosen_by_typing(choices, "can", CATALOG) is None  # several cans: the list stays open
