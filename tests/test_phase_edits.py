"""Editing the intermediate phases in a session: the Picking grid, outcomes, configurations,
each edit one named undo step of the phases' history, kept by the session file."""

from __future__ import annotations

from pathlib import Path

import pytest

from cepb_annotate.core.catalog import load_catalog
from cepb_annotate.core.editing import EditError
from cepb_annotate.core.model import POSITIONS, Attempt, Configurations, Image, PickingTrial, Run, SceneFile
from cepb_annotate.core.phases import score_phase_trial
from cepb_annotate.core.picking import completed_grid, grid_attempts, missing_cells
from cepb_annotate.formats.scene_file import read_scene_file, scene_file_from_dict, scene_file_to_dict
from cepb_annotate.session.session import Session

CATALOG = load_catalog()
SAMPLES = Path(__file__).resolve().parent.parent / "samples"
MUG = CATALOG.resolve("Mug").id
SOUP = CATALOG.resolve("Tomato Soup can").id


def _session(*, runs: bool = True) -> Session:
    scene = SceneFile(runs=(Run(Image(1, "a.jpg", 40, 30), subset=1),) if runs else ())
    return Session(scene, catalog=CATALOG)


def test_a_new_picking_trial_has_every_object_of_its_subset_in_five_positions_per_configuration() -> None:
    s = _session()
    s.phases.set_configurations(SOUP, "upright, lying")
    k = s.phases.add_trial("picking", 1)
    trial = s.phases.picking(k)
    subset = CATALOG.subset(1)
    assert len(trial.attempts) == 5 * (len(subset) - 1) + 10  # the soup can in two configurations
    soup = [(a.configuration, a.position) for a in trial.attempts if a.catalog_id == SOUP]
    assert soup == [(c, p) for c in ("upright", "lying") for p in POSITIONS]
    assert {a.catalog_id for a in trial.attempts} == {o.id for o in subset}
    assert all(a.outcome is None for a in trial.attempts)
    assert s.history_labels["undo"] == "add Picking trial 1"


def test_unknown_picking_takes_the_generalization_items_only_and_subset_2() -> None:
    s = _session()
    k = s.phases.add_trial("unknown_picking")
    trial = s.phases.picking(k)
    assert trial.subset == 2 and trial.phase == "unknown_picking"
    assert {a.catalog_id for a in trial.attempts} == {o.id for o in CATALOG.scorable if o.generalization}
    with pytest.raises(EditError, match="generalization items, subset 2"):
        s.phases.add_trial("unknown_picking", 1)
    with pytest.raises(EditError, match="subset first"):
        s.phases.add_trial("picking", None)


def test_each_outcome_is_one_named_undo_step_and_a_cause_of_another_phase_is_refused() -> None:
    s = _session()
    k = s.phases.add_trial("picking", 1)
    before = s.phases.picking(k).attempts[2]
    s.phases.set_attempt(k, 0, outcome="placed")
    first = s.phases.describe(k, 0)
    assert s.history_labels["undo"] == f"outcome of {first} (Picking trial 1)"
    s.phases.set_attempt(k, 1, outcome="grasp_failed", time_s="31.5")
    assert s.phases.picking(k).attempts[1].time_s == 31.5
    with pytest.raises(EditError, match="a Picking attempt does not record 'wrong detection"):
        s.phases.set_attempt(k, 2, outcome="wrong_detection")
    with pytest.raises(EditError, match="a number of seconds"):
        s.phases.set_attempt(k, 2, time_s="soon")
    assert s.phases.picking(k).attempts[2] is before  # unchanged
    assert s.undo() and s.phases.picking(k).attempts[1].outcome is None
    assert s.undo() and s.phases.picking(k).attempts[0].outcome is None
    assert s.redo() and s.phases.picking(k).attempts[0].outcome == "placed"
    u = s.phases.add_trial("unknown_picking")
    s.phases.set_attempt(u, 0, outcome="wrong_detection")  # Stage 2 records it
    assert s.phases.picking(u).attempts[0].outcome == "wrong_detection"


def test_undo_follows_the_last_edit_between_the_trials_and_the_phases() -> None:
    s = _session()
    s.set_elapsed(300)
    k = s.phases.add_trial("picking", 1)
    assert s.undo_focus == "phases"
    s.phases.set_attempt(k, 0, outcome="placed")
    s.set_stage("clutter")  # a run edit: undo is the run's again
    assert s.undo_focus == "runs" and s.history_labels["undo"] == "stage"
    assert s.undo() and s.run.stage is None
    assert s.history_labels["undo"] == "elapsed time"
    s.phases.focus()  # the user works on the grid again
    assert s.history_labels["undo"].startswith("outcome of ")
    assert s.undo() and s.phases.picking(k).attempts[0].outcome is None
    assert s.run.elapsed_s == 300  # the phases' undo leaves the run alone
    s.switch_run(0)
    assert s.undo_focus == "runs"


def test_a_session_without_final_trials_undoes_phase_edits() -> None:
    s = _session(runs=False)
    k = s.phases.add_trial("picking", 2)
    s.phases.set_attempt(k, 3, outcome="dropped")
    assert s.can_undo and s.undo() and s.undo()
    assert s.scene_file.phase_trials == () and not s.undo()


def test_the_score_is_formula_5_on_the_recorded_grid() -> None:
    s = _session()
    k = s.phases.add_trial("picking", 1)
    n = len(s.phases.picking(k).attempts)
    s.phases.set_outcomes(k, dict.fromkeys(range(n), "placed"), "every attempt placed")
    s.phases.set_attempt(k, 0, outcome="dropped")
    report = score_phase_trial(s.phases.picking(k), CATALOG, s.scene_file.convention, s.scene_file.configurations)
    weights = [CATALOG.get(a.catalog_id).difficulty("total") for a in s.phases.picking(k).attempts]
    assert report.score == pytest.approx(sum(weights[1:]) / n)
    assert report.max_score == pytest.approx(sum(weights) / n)


def test_naming_configurations_later_completes_the_grid_keeping_what_was_recorded() -> None:
    s = _session()
    k = s.phases.add_trial("picking", 1)
    mug_rows = [i for i, a in enumerate(s.phases.picking(k).attempts) if a.catalog_id == SOUP]
    s.phases.set_attempt(k, mug_rows[0], outcome="placed")  # recorded before its configuration was named
    s.phases.set_configurations(SOUP, ["upright", " lying  down "])
    assert s.scene_file.configurations.of(SOUP) == ("upright", "lying down")
    assert s.history_labels["undo"] == "configurations of Tomato Soup can"
    trial = s.phases.picking(k)
    assert missing_cells(trial, CATALOG, s.scene_file.configurations) == 10
    added = s.phases.complete_grid(k)
    trial = s.phases.picking(k)
    soup = [a for a in trial.attempts if a.catalog_id == SOUP]
    # The four unrecorded attempts without configuration gave way to the named cells; the recorded one stays.
    assert added == 10 and len(soup) == 11
    assert [a for a in soup if a.configuration is None] == [Attempt(SOUP, "middle", None, "placed")]
    assert missing_cells(trial, CATALOG, s.scene_file.configurations) == 0
    assert s.phases.complete_grid(k) == 0
    with pytest.raises(EditError, match="named twice"):
        s.phases.set_configurations(SOUP, "upright, upright")
    s.undo()
    assert len(s.phases.picking(k).attempts) == len(grid_attempts(trial, CATALOG, Configurations()))


def test_completing_keeps_attempts_off_the_grid_after_it() -> None:
    extra = Attempt(MUG, "middle", "upright", "placed")  # the mug is not in subset 1
    trial = PickingTrial(subset=1, attempts=(extra,))
    grid = completed_grid(trial, CATALOG, Configurations())
    assert grid[-1] is extra and len(grid) == 5 * len(CATALOG.subset(1)) + 1


def test_an_attempt_added_to_an_empty_cell_goes_among_its_row_in_position_order() -> None:
    s = _session()
    trial = PickingTrial(subset=1, attempts=(Attempt(SOUP, "middle", "upright"), Attempt(SOUP, "back_right", "upright"),
                                             Attempt(MUG, "middle", "upright")))
    s.replace_scene_file(SceneFile(runs=s.scene_file.runs, phase_trials=(trial,)))
    at = s.phases.add_attempt(0, SOUP, "front_right", "upright", "grasp_failed")
    assert at == 1
    assert [a.position for a in s.phases.picking(0).attempts] == ["middle", "front_right", "back_right", "middle"]
    assert s.history_labels["undo"].startswith("add an attempt: Tomato Soup can at the front-right corner, upright")
    s.phases.remove_attempt(0, 0)
    assert [a.position for a in s.phases.picking(0).attempts] == ["front_right", "back_right", "middle"]
    with pytest.raises(EditError, match="does not record"):
        s.phases.add_attempt(0, SOUP, "middle", "upright", "sequence_not_respected")
    s.undo()
    s.undo()
    assert s.phases.picking(0) == trial


def test_the_session_file_keeps_the_phases_history(tmp_path: Path) -> None:
    path = tmp_path / "s.json"
    s = Session(SceneFile(runs=(Run(Image(1, "a.jpg", 40, 30), subset=1),)), catalog=CATALOG, path=path)
    k = s.phases.add_trial("picking", 1)
    s.phases.set_configurations(MUG, "upright")
    s.phases.set_attempt(k, 4, outcome="fell_or_broke", note="rolled off <b>")
    s.save()
    again = Session.restore(path, catalog=CATALOG)
    assert again.scene_file.phase_trials == s.scene_file.phase_trials
    again.phases.focus()
    labels = []
    while again.can_undo:
        labels.append(again.history_labels["undo"])
        again.undo()
    assert labels == [f"outcome and note of {s.phases.describe(k, 4)} (Picking trial 1)", "configurations of Mug",
                      "add Picking trial 1"]
    assert again.scene_file.phase_trials == () and again.scene_file.configurations == Configurations()
    while again.redo():
        pass
    assert again.scene_file.phase_trials == s.scene_file.phase_trials


def test_a_trial_recorded_in_the_app_is_a_scene_file_trial() -> None:
    s = Session(read_scene_file((SAMPLES / "picking_subset1.json").read_bytes()), catalog=CATALOG)
    k = s.phases.add_trial("picking", 1)
    s.phases.set_attempt(k, 0, outcome="placed", time_s=12)
    back, _ = scene_file_from_dict(scene_file_to_dict(s.scene_file))
    assert back.phase_trials[k] == s.phases.picking(k)
    s.phases.remove_trial(0)
    assert len(s.phases.trials) == 3 and s.history_labels["undo"] == "remove Picking trial 1"


def test_the_session_file_writes_each_attempt_once_however_many_steps_share_it() -> None:
    from cepb_annotate.session import file as session_file

    s = _session()
    k = s.phases.add_trial("picking", 1)
    for n in range(20):
        s.phases.set_attempt(k, n, outcome="placed")
    doc = session_file.encode(s.snapshot())
    # The grid's 50 attempts, plus one per edit: not 21 copies of the trial.
    assert len(doc["attempts"]) == 50 + 20
    assert len(doc["phase_trials"]) == 21 and len(doc["history"]["-1"]["undo"]) == 21
    back = session_file.decode(session_file.to_bytes(doc), source="s.json")
    assert back.scene_file.phase_trials == s.scene_file.phase_trials


def test_a_damaged_phase_step_is_a_located_error() -> None:
    from cepb_annotate.core.errors import FormatError
    from cepb_annotate.session import file as session_file

    s = _session()
    s.phases.add_trial("picking", 1)
    doc = session_file.encode(s.snapshot())
    doc["attempts"][3]["position"] = "under the table"
    with pytest.raises(FormatError, match=r"s\.json: phase_trials\[0\]: not a valid phase trial .*position must be one of"):
        session_file.decode(session_file.to_bytes(doc), source="s.json")
