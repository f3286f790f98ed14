"""The editing session: every operation, its undo and redo, errors, trials and live numbers."""

from __future__ import annotations

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from cepb_annotate.core.catalog import load_catalog
from cepb_annotate.core.editing import EditError
from cepb_annotate.core.errors import CatalogError, CepbError, GeometryError
from cepb_annotate.session.history import HISTORY_LIMIT
from cepb_annotate.formats.shapes import ImportResult
from cepb_annotate.core.model import Convention, Image, Instance, Run, SceneFile
from cepb_annotate.core.scoring import score_run
from cepb_annotate.session.session import Session
from profiles import examples

CATALOG = load_catalog()
CHEEZIT, MUSTARD, SOUP = 1, 2, 3


def square(x0: float, y0: float, size: float = 100.0):
    return ((x0, y0), (x0 + size, y0), (x0 + size, y0 + size), (x0, y0 + size))


def empty_session(**kw) -> Session:
    return Session(SceneFile(runs=(Run(Image(1, "trial1.jpg", 1000, 800)),)), catalog=CATALOG, **kw)


def outline(s: Session, object_id: int, points) -> str:
    s.begin_outline(object_id)
    for p in points:
        s.add_draft_point(*p)
    return s.close_draft()


def two_squares() -> tuple[Session, str, str]:
    """Cheez-it box in front, mustard behind it shifted by half its width."""
    s = empty_session()
    a = outline(s, CHEEZIT, square(0, 0))
    b = outline(s, MUSTARD, square(50, 0))
    return s, a, b


def state(s: Session):
    return (s.scene_file, s.current, s.selected, s.draft, s.draft_object)


# --- drawing outlines ---------------------------------------------------------------------


def test_closing_a_draft_adds_the_object_behind_the_others_and_selects_it():
    s, a, b = two_squares()
    run = s.run
    assert [(i.uid, i.label, i.catalog_id, i.depth) for i in run.instances] == [
        (a, "Cheez-it Cracker box", CHEEZIT, 1),
        (b, "French's Mustard bottle", MUSTARD, 2),
    ]
    assert s.selected == b and s.draft is None
    assert s.fractions == {a: 0.0, b: 0.5}
    assert s.report.gamma == pytest.approx(0.25, abs=1e-6)


def test_draft_lifecycle():
    s = empty_session()
    s.choose_object(SOUP)
    s.begin_outline()
    assert s.draft == () and s.draft_object == SOUP
    s.add_draft_point(1, 1)
    s.add_draft_point(1, 1)  # a double click adds one point
    s.add_draft_point(50, 1)
    assert s.draft == ((1.0, 1.0), (50.0, 1.0))
    s.remove_last_draft_point()
    assert s.draft == ((1.0, 1.0),)
    s.add_draft_point(50, 1)
    s.add_draft_point(50, 50)
    assert s.draft_closes_at(2, 2, tolerance=3) and not s.draft_closes_at(20, 20, tolerance=3)
    s.cancel_draft()
    assert s.draft is None and s.run.instances == ()


def test_a_self_crossing_draft_is_stored_repaired():
    s = empty_session()
    uid = outline(s, SOUP, [(0, 0), (100, 100), (100, 0), (0, 100)])  # a bow-tie
    assert len(s.run.instance(uid).outline) == 2  # two triangles, the area kept


def test_outlining_an_object_twice_is_allowed_and_warned():
    s = empty_session()
    outline(s, SOUP, square(0, 0))
    outline(s, SOUP, square(300, 300))
    assert any("Tomato Soup can is in the trial 2 times" in w for w in s.warnings)


def test_new_uids_are_never_reused_after_undo():
    s = empty_session()
    first = outline(s, SOUP, square(0, 0))
    for _ in range(6):  # back to before the outline: begin, 4 points, close
        s.undo()
    assert s.run.instances == ()
    assert outline(s, SOUP, square(0, 0)) != first


# --- undo and redo of every operation ---------------------------------------------------------

OPERATIONS = [
    ("move_vertex", lambda s, a, b: s.move_vertex(b, 0, 0, 0, 60, 10)),
    ("insert_vertex", lambda s, a, b: s.insert_vertex(b, 0, 0, 1, 160, 50)),
    ("delete_vertex", lambda s, a, b: s.delete_vertex(b, 0, 0, 0)),
    ("delete_instance", lambda s, a, b: s.delete_instance(a)),
    ("set_object", lambda s, a, b: s.set_object(a, SOUP)),
    ("set_hidden", lambda s, a, b: s.set_hidden(b, True)),
    ("add_hidden", lambda s, a, b: s.add_hidden(SOUP)),
    ("move_depth", lambda s, a, b: s.move_depth(b, "front")),
    ("set_depth", lambda s, a, b: s.set_depth(b, 1)),
    ("set_outcome", lambda s, a, b: s.set_outcome(a, "placed")),
    ("set_elapsed", lambda s, a, b: s.set_elapsed(123.5)),
    ("set_stage", lambda s, a, b: s.set_stage("sequential")),
    ("set_subset", lambda s, a, b: s.set_subset("2")),
    ("set_floor_corners", lambda s, a, b: s.set_floor_corners([(10, 10), (190, 12), (188, 150), (12, 148)])),
    ("set_detail", lambda s, a, b: s.set_detail("team", "  Lab X ")),
    ("set_convention", lambda s, a, b: s.set_convention(Convention(gamma="sum"))),
    ("first draft point", lambda s, a, b: (s.begin_outline(SOUP), s.add_draft_point(3, 4))),
    ("remove_run", lambda s, a, b: (s.add_run(Image(7, "t2.jpg", 10, 10)), s.remove_run(0))),
]


@pytest.mark.parametrize("op", [op for _, op in OPERATIONS], ids=[name for name, _ in OPERATIONS])
def test_every_edit_is_one_undo_step_and_redo_reapplies_it(op):
    s, a, b = two_squares()
    op(s, a, b)
    after = state(s)
    s.undo()
    s_undone = state(s)
    s.redo()
    assert state(s) == after
    s.undo()
    assert state(s) == s_undone and s_undone != after


# Undoing the first draft point leaves the outline open without points; a removed trial comes back elsewhere.
EXACT = [(name, op) for name, op in OPERATIONS if name not in ("first draft point", "remove_run")]


@pytest.mark.parametrize("op", [op for _, op in EXACT], ids=[name for name, _ in EXACT])
def test_undo_restores_exactly_the_state_before_the_edit(op):
    s, a, b = two_squares()
    before = state(s)
    op(s, a, b)
    assert state(s) != before
    version = s.version
    assert s.undo() is True
    assert state(s) == before and s.version > version


def test_starting_or_cancelling_an_outline_without_points_is_no_undo_step():
    s, a, b = two_squares()
    labels = s.history_labels
    s.begin_outline(SOUP)
    s.begin_outline("banana")  # the filter chose another object: still no step
    assert s.draft == () and s.history_labels == labels
    s.cancel_draft()
    assert s.draft is None and s.history_labels == labels


def test_find_add_hidden_then_undo_every_step_shows_a_change_and_says_what():
    """The sequence of the friction report: choosing an object (which starts an
    outline), Add hidden object, then undo repeatedly: each undo changes the objects
    or the outline being drawn, and its label says which."""
    s, a, b = two_squares()
    s.delete_instance(a)
    s.begin_outline("padlock")
    hidden = s.add_hidden("padlock")
    seen = []
    while s.can_undo:
        label = s.history_labels["undo"]
        before = (s.run.instances, s.draft)
        s.undo()
        assert (s.run.instances, s.draft) != before, label
        seen.append(label)
    assert seen[0] == "add hidden object Padlock" and seen[1].startswith("delete ")
    assert hidden not in {i.uid for i in s.run.instances}


def test_undo_right_after_closing_reopens_the_draft():
    s = empty_session()
    outline(s, SOUP, square(0, 0))
    s.undo()
    assert s.run.instances == () and len(s.draft) == 4
    s.undo()
    assert len(s.draft) == 3


def test_a_drag_is_one_undo_step_and_the_fraction_follows_it_live():
    s, a, b = two_squares()
    before = state(s)
    seen = []
    for k in range(20):
        s.move_vertex(b, 0, 0, 0, 50 - k * 2.5, 0, drag_id="drag-1")
        s.move_vertex(b, 0, 0, 3, 50 - k * 2.5, 100, drag_id="drag-1")
        seen.append(s.fractions[b])
    assert seen[0] < seen[-1] and seen[-1] == pytest.approx((100 - 2.5) / (150 - 2.5))
    assert s.history_labels["undo"] == f"move a point of {s.run.instance(b).label}"
    s.undo()
    assert state(s) == before
    s.redo()
    assert s.fractions[b] == pytest.approx(seen[-1])


def test_two_drags_with_different_ids_are_two_steps():
    s, a, b = two_squares()
    s.move_vertex(b, 0, 0, 0, 40, 0, drag_id=1)
    s.move_vertex(b, 0, 0, 0, 30, 0, drag_id=2)
    s.undo()
    assert s.run.instance(b).outline[0][0][0] == (40.0, 0.0)


def test_150_steps_undo_and_redo():
    s, a, b = two_squares()
    start = state(s)
    for k in range(150):
        s.move_vertex(b, 0, 0, 1, 151 + k, 0)  # (150, 0) is where the vertex already is
    end = state(s)
    for _ in range(150):
        assert s.undo()
    assert state(s) == start
    for _ in range(150):
        assert s.redo()
    assert state(s) == end and not s.can_redo


def test_an_edit_that_changes_nothing_records_no_undo_step():
    s, a, b = two_squares()
    s.set_elapsed(120.0)
    version = s.version
    s.set_elapsed(120.0)  # the same time typed again
    s.move_vertex(b, 0, 0, 1, 150, 0)  # a vertex "moved" to where it is
    assert s.version == version
    assert s.undo() and s.run.elapsed_s is None  # the one real step


def test_history_keeps_the_newest_steps_per_trial():
    s, a, b = two_squares()
    for k in range(HISTORY_LIMIT + 20):
        s.move_vertex(b, 0, 0, 1, 150 + k, 0)
    undone = 0
    while s.undo():
        undone += 1
    assert undone == HISTORY_LIMIT
    assert s.run.instance(b).outline[0][0][1] == (150.0 + 19, 0.0)


def test_a_new_edit_clears_redo_and_nothing_left_returns_false():
    s, a, b = two_squares()
    s.set_elapsed(10)
    s.undo()
    s.set_stage("clutter")
    assert not s.can_redo and s.redo() is False
    fresh = empty_session()
    assert fresh.undo() is False and not fresh.can_undo


# --- depth --------------------------------------------------------------------------------------


def test_depth_moves_with_ties_through_the_session():
    s, a, b = two_squares()
    c = outline(s, SOUP, square(400, 400))
    s.set_depth(c, 2)  # tie with b
    assert {i.uid: i.depth for i in s.run.instances} == {a: 1, b: 2, c: 2}
    s.move_depth(c, "forward")  # out of the tie, in front of b
    assert {i.uid: i.depth for i in s.run.instances} == {a: 1, c: 2, b: 3}
    version = s.version
    s.move_depth(a, "forward")  # already front-most: nothing, no undo step
    assert s.version == version and s.history_labels["undo"] == f"move {s.run.instance(c).label} one rank forward"
    s.set_depth(b, 1)  # tie with a: they occlude each other
    assert s.fractions[a] == pytest.approx(0.5) and s.fractions[b] == pytest.approx(0.5)


# --- selection and hits ---------------------------------------------------------------------


def test_select_at_selects_the_front_most_object_and_nothing_clears():
    s, a, b = two_squares()
    assert s.select_at(75, 50, tolerance=2).uid == a
    assert s.selected == a
    # Inside b, 1 px from the edge of a (in front): the outline containing the click wins.
    hit = s.select_at(101, 50, tolerance=2)
    assert (hit.kind, hit.uid) == ("inside", b)
    assert s.select_at(900, 700, tolerance=2).kind is None and s.selected is None
    # Just outside every outline, on an edge: that object.
    hit = s.select_at(25, -1, tolerance=2)
    assert (hit.kind, hit.uid) == ("edge", a)


def test_a_repeated_click_at_the_same_place_cycles_through_the_outlines_there():
    s, a, b = two_squares()
    assert s.select_at(75, 50, tolerance=2).uid == a  # front-most first
    assert s.select_at(75, 50, tolerance=2, again=True).uid == b
    assert s.select_at(75, 50, tolerance=2, again=True).uid == a  # round again
    assert s.select_at(75, 50, tolerance=2).uid == a  # a fresh click: the front-most


def test_selection_is_not_an_undo_step():
    s, a, b = two_squares()
    s.select(a)
    s.undo()  # undoes the outline of b, not the selection
    assert [i.uid for i in s.run.instances] == [a]


# --- user mistakes ---------------------------------------------------------------------------

MISTAKES = [
    (lambda s, a, b: s.add_draft_point(1, 2), EditError, "no outline is being drawn"),
    (lambda s, a, b: s.close_draft(), EditError, "no outline is being drawn"),
    (lambda s, a, b: (s.begin_outline(SOUP), s.add_draft_point(0, 0), s.add_draft_point(1, 1), s.close_draft()),
     EditError, "an outline needs at least 3 points, the draft has 2"),
    (lambda s, a, b: (s.begin_outline(SOUP), s.add_draft_point(0, 0), s.begin_outline(SOUP)),
     EditError, "an outline with 1 point(s) is being drawn"),
    (lambda s, a, b: (s.begin_outline(SOUP), [s.add_draft_point(x, 0) for x in (0, 1, 2)], s.close_draft()),
     GeometryError, "new outline of Tomato Soup can"),
    (lambda s, a, b: (s.choose_object(None), s.begin_outline()), EditError, "choose the object you are outlining first"),
    (lambda s, a, b: s.choose_object(99), CatalogError, "no catalog object has id 99"),
    (lambda s, a, b: s.choose_object(41), EditError, "is equipment"),
    (lambda s, a, b: s.choose_object("cheese"), CatalogError, "is not the id, name or alias"),
    (lambda s, a, b: s.move_vertex("77", 0, 0, 0, 1, 1), EditError, "no object with uid '77'"),
    (lambda s, a, b: s.move_vertex(a, 0, 0, 9, 1, 1), EditError, "the ring has 4 vertices, no vertex 9"),
    (lambda s, a, b: s.move_vertex(a, 0, 0, 0, float("inf"), 1), EditError, "finite coordinates"),
    (lambda s, a, b: (s.delete_vertex(a, 0, 0, 0), s.delete_vertex(a, 0, 0, 0)), EditError,
     "the outline is a triangle and cannot lose a vertex"),
    (lambda s, a, b: s.set_outcome(a, "won"), EditError, "an outcome is one of placed"),
    (lambda s, a, b: s.set_elapsed(-3), EditError, "seconds >= 0, got -3"),
    (lambda s, a, b: s.set_elapsed("soon"), EditError, "a number of seconds (95, 95 s, 1:35 or 1 min 35 s), got 'soon'"),
    (lambda s, a, b: s.set_stage("final"), EditError, "a stage is one of clutter"),
    (lambda s, a, b: s.set_subset(5), EditError, "a subset is 1, 2, 3, 4 or full, got 5"),
    (lambda s, a, b: s.set_detail("colour", "red"), EditError, "a submission detail is one of team"),
    (lambda s, a, b: s.set_detail("time_overall_s", "fast"), EditError, "the time overall is a number of seconds"),
    (lambda s, a, b: s.set_hidden(a, "yes"), EditError, "hidden is true or false"),
    (lambda s, a, b: s.set_depth(a, 0), EditError, "a depth rank is a whole number >= 1"),
    (lambda s, a, b: s.move_depth(a, "up"), EditError, "a depth move is one of"),
    (lambda s, a, b: s.switch_run(3), EditError, "there are 1 trial(s), no trial number 3"),
    (lambda s, a, b: s.remove_run(0), EditError, "a scene file keeps at least one trial"),
    (lambda s, a, b: s.select("nope"), EditError, "no object with uid 'nope'"),
    (lambda s, a, b: s.set_convention("cepb"), EditError, "a convention is a Convention value"),
]


@pytest.mark.parametrize("op,error,message", MISTAKES, ids=[m for _, _, m in MISTAKES])
def test_user_mistakes_raise_a_clear_error_and_change_nothing_more(op, error, message):
    s, a, b = two_squares()
    with pytest.raises(error) as e:
        op(s, a, b)
    assert message in str(e.value)
    assert isinstance(e.value, CepbError)


def test_a_refused_edit_leaves_state_and_version_alone():
    s, a, b = two_squares()
    before, version = state(s), s.version
    with pytest.raises(EditError):
        s.delete_vertex(a, 0, 0, 7)
    assert state(s) == before and s.version == version


# --- fields --------------------------------------------------------------------------------------


def test_outcomes_score_the_run_and_clearing_the_last_one_unrecords_them():
    s, a, b = two_squares()
    assert s.report.score is None
    s.set_outcome(a, "placed")
    assert s.run.outcome_of(b) == "not_attempted"
    assert s.report.score == pytest.approx(score_run(s.run, CATALOG, fractions=s.fractions).score)
    d = {k: CATALOG.get(k).total for k in (CHEEZIT, MUSTARD)}
    assert s.report.normalized_score == pytest.approx(d[CHEEZIT] / (d[CHEEZIT] + d[MUSTARD]))
    s.set_outcome(a, None)
    assert s.run.outcomes is None and s.report.score is None


def test_deleting_an_object_drops_its_outcome_and_closes_the_rank_gap():
    s, a, b = two_squares()
    s.set_outcome(a, "placed")
    s.set_outcome(b, "dropped")
    s.delete_instance(a)
    assert dict(s.run.outcomes) == {b: "dropped"} and s.run.instance(b).depth == 1


def test_details_are_trimmed_numbers_parsed_and_empty_text_clears():
    s, a, b = two_squares()
    s.set_detail("team", "  Lab X ")
    s.set_detail("time_overall_s", "312.5")
    assert dict(s.scene_file.details.values) == {"team": "Lab X", "time_overall_s": 312.5}
    s.set_detail("team", "   ")
    assert "team" not in s.scene_file.details.values


def test_the_convention_changes_every_number_and_is_undoable():
    s, a, b = two_squares()
    s.set_convention(Convention(gamma="sum"))
    assert s.report.gamma == pytest.approx(0.000276 + 0.499724, abs=1e-5)
    assert s.report.convention.name == "cepb-2024+gamma=sum"
    s.undo()
    assert s.report.gamma == pytest.approx(0.25, abs=1e-6)


# --- trials ----------------------------------------------------------------------------------


def test_trials_keep_their_own_history_and_the_summary_averages_them():
    s, a, b = two_squares()
    s.set_outcome(a, "placed")
    index = s.add_run(Image(1, "trial2.jpg", 1000, 800), b"photo-2")
    assert index == 1 and s.run.image.id == 2 and s.photo(2) == b"photo-2"  # id 1 was taken
    c = outline(s, SOUP, square(0, 0))
    s.set_outcome(c, "placed")
    assert s.summary.mean_score == pytest.approx((s.run_report(0).score + s.run_report(1).score) / 2)
    s.switch_run(0)
    s.undo()  # the outcome of trial 1, not anything of trial 2
    assert s.run.outcomes is None and s.scene_file.runs[1].outcome_of(c) == "placed"
    assert s.summary.mean_score is None


def test_switching_trials_cancels_the_draft_undoably():
    s, a, b = two_squares()
    s.add_run(Image(5, "t2.jpg", 10, 10))
    s.switch_run(0)
    s.begin_outline(SOUP)
    s.add_draft_point(1, 1)
    s.switch_run(1)
    assert s.draft is None
    s.switch_run(0)
    s.undo()
    assert s.draft == ((1.0, 1.0),)


def test_removing_a_trial_is_undone_from_the_trial_shown_next():
    s, a, b = two_squares()
    s.add_run(Image(5, "t2.jpg", 10, 10))
    s.remove_run(0)
    assert [r.image.id for r in s.scene_file.runs] == [5] and s.current == 0
    s.undo()
    assert [r.image.id for r in s.scene_file.runs] == [1, 5] and s.run.image.id == 5
    s.switch_run(0)
    assert len(s.run.instances) == 2


def test_a_new_trial_never_takes_the_image_id_of_a_removed_one():
    s, a, b = two_squares()
    s.add_run(Image(2, "t2.jpg", 10, 10))
    s.remove_run(1)  # trial 2 gone; undo from trial 1 may bring it back
    assert s.add_run(Image(2, "t3.jpg", 10, 10)) == 1 and s.run.image.id == 3
    s.switch_run(0)
    s.undo()
    assert [r.image.id for r in s.scene_file.runs] == [1, 2, 3]


def test_redoing_a_removal_then_undoing_it_keeps_edits_made_in_between():
    s, a, b = two_squares()
    s.add_run(Image(2, "t2.jpg", 10, 10))
    s.switch_run(0)
    s.remove_run(1)
    s.undo()  # trial 2 is back
    s.switch_run(1)
    s.set_elapsed(42)
    s.switch_run(0)
    s.redo()  # removed again, with its elapsed time
    s.undo()
    assert s.scene_file.runs[1].elapsed_s == 42


def test_import_renumbers_clashing_images_and_shows_its_notes():
    s, a, b = two_squares()
    run = Run(Image(1, "cvat.jpg", 640, 480), (Instance("1", "Scissors", (((square(0, 0)),),), catalog_id=7),))
    result = ImportResult(
        scene_file=SceneFile(runs=(run,)), depth_source={1: "annotation order"},
        notes={1: ("depth ranks from the annotation order",)}, matches={(1, "1"): "catalog name"},
        photos={"cvat.jpg": b"jpeg"},
    )  # fmt: skip
    index = s.import_result(result)
    assert index == 1 and s.run.image.id == 2 and s.photo(2) == b"jpeg"
    assert "depth ranks from the annotation order" in s.warnings
    taken = {i.uid for r in s.scene_file.runs for i in r.instances}
    assert outline(s, SOUP, square(200, 200)) not in taken


def test_replacing_the_scene_file_starts_afresh():
    s, a, b = two_squares()
    other = SceneFile(runs=(Run(Image(9, "x.jpg", 10, 10)),))
    s.replace_scene_file(other, {"x.jpg": b"px"})
    assert s.scene_file == other and s.photo(9) == b"px" and not s.can_undo and s.selected is None


def test_a_session_without_trials_explains_what_to_do():
    s = Session(SceneFile(), catalog=CATALOG)
    assert s.report is None and s.fractions == {} and s.warnings == ()
    with pytest.raises(EditError, match="open a photo or a scene file first"):
        s.begin_outline(SOUP)
    s.add_run(Image(1, "a.jpg", 10, 10))
    assert s.run.image.file_name == "a.jpg"


# --- properties ------------------------------------------------------------------------------

EDITS = st.sampled_from(["move", "insert", "delete_vertex", "depth", "hidden", "outcome", "add", "delete"])


@settings(max_examples=examples(40), deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(st.tuples(EDITS, st.integers(0, 3), st.integers(0, 150)), min_size=1, max_size=25))
def test_undoing_everything_gives_back_the_start_and_redoing_gives_back_the_end(edits):
    s, a, b = two_squares()
    for kind, k, v in edits:
        uids = [i.uid for i in s.run.instances if i.outline]
        uid = uids[k % len(uids)] if uids else "none"
        try:
            if kind == "move":
                s.move_vertex(uid, 0, 0, k % 3, v, v / 2)
            elif kind == "insert":
                s.insert_vertex(uid, 0, 0, 0, v, 0)
            elif kind == "delete_vertex":
                s.delete_vertex(uid, 0, 0, 0)
            elif kind == "depth":
                s.move_depth(uid, ("forward", "backward", "front", "back")[k])
            elif kind == "hidden":
                s.set_hidden(uid, bool(k % 2))
            elif kind == "outcome":
                s.set_outcome(uid, ("placed", "dropped", None, "grasp_failed")[k])
            elif kind == "add":
                outline(s, SOUP, square(v, v, 20 + k))
            else:
                s.delete_instance(uid)
        except CepbError:
            pass  # refused edits (a triangle's vertex, no object left) change nothing
    end = s.scene_file
    while s.undo():
        pass
    assert s.scene_file == empty_session().scene_file and s.draft is None
    while s.redo():
        pass
    assert s.scene_file == end


def test_every_warning_names_an_object_the_same_way() -> None:
    bowtie = ((((0.0, 0.0), (40.0, 40.0), (40.0, 0.0), (0.0, 40.0)),),)  # crosses itself: repaired
    run = Run(Image(1, "t.jpg", 100, 100), (
        Instance("1", "mug", bowtie, depth=1, catalog_id=10),  # an alias, as a CVAT import keeps it
        Instance("2", "Bowl", (), depth=2, catalog_id=13),  # no outline, not hidden
        Instance("3", "thing", square_outline(50, 50), depth=3),  # not in the catalog
    ))
    s = Session(SceneFile(runs=(run,)), catalog=CATALOG)
    text = "\n".join(s.warnings)
    assert "Mug (uid 1): outline repaired" in text and "Bowl (uid 2) has no outline" in text
    assert "'mug'" not in text
    with pytest.raises(EditError, match=r"^Bowl \(uid 2\) has no outline to edit"):
        s.move_vertex("2", 0, 0, 0, 1, 1)


def square_outline(x0: float, y0: float, size: float = 30.0):
    return ((square(x0, y0, size),),)


# --- one editor's proposal and floor marking, and the one rule that drops them ---------------


def test_a_proposal_and_a_floor_marking_are_one_editors_and_end_with_their_trial_or_object():
    from cepb_annotate.session.session import Cursor

    s = empty_session()
    a, b = Cursor(), Cursor()
    s.use(a)
    uid = s.propose_outline(CHEEZIT, ((square(0, 0),),), uid=None, step=("assist", 1))
    s.mark_floor()
    s.add_floor_corner(10, 10)
    with s.viewing(b):
        assert s.proposal is None and s.floor_marking is None  # the other editor's are empty
        assert s.keep_proposal() is False and s.withdraw_proposal(("assist", 1)) is False
        s.undo()  # the other editor undoes the proposal: its object is gone...
    s.use(a)
    assert s.proposal is None and s.run.instances == ()  # ...so it is no longer proposed
    assert s.floor_marking == ((10.0, 10.0),)  # the marking belongs to the trial, still shown
    s.add_run(Image(2, "b.jpg", 100, 100))
    assert s.floor_marking is None  # another trial: what belonged to the one before goes
    s.switch_run(0)
    uid = s.propose_outline(CHEEZIT, ((square(0, 0),),), uid=None, step=("assist", 2))
    s.propose_outline(CHEEZIT, ((square(5, 0),),), uid=uid, step=("assist", 2))  # a refinement: the same step
    with s.viewing(b):
        s.add_hidden(SOUP)  # another editor's edit comes after it
    s.use(a)
    assert s.withdraw_proposal(("assist", 2)) is True  # not the last edit: deleted, the soup can stays
    assert [i.catalog_id for i in s.run.instances] == [SOUP] and s.proposal is None
    s.undo()
    assert [i.catalog_id for i in s.run.instances] == [CHEEZIT, SOUP]
    uid = s.propose_outline(MUSTARD, ((square(300, 0),),), uid=None, step=("assist", 3))
    assert s.withdraw_proposal(("assist", 3)) is True  # the last edit: undone, nothing left behind
    assert [i.catalog_id for i in s.run.instances] == [CHEEZIT, SOUP] and s.history_labels["redo"] is not None
    uid = s.propose_outline(MUSTARD, ((square(300, 0),),), uid=None, step=("assist", 4))
    assert s.keep_proposal() is True and s.proposal is None and s.run.instance(uid).catalog_id == MUSTARD
