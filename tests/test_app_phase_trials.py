"""The Phases tab's trials without a browser: adding a trial of any phase, the Picking grid's
messages, the fields under it, undo with its notice; and the grid's HTML."""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from cepb_annotate.app.phase_trials import phase_options
from cepb_annotate.core.catalog import load_catalog
from cepb_annotate.core.model import PHASE_TEXT, Attempt, Image, PickingTrial, Run, SceneFile
from cepb_annotate.formats.images import encode_png
from cepb_annotate.formats.scene_file import read_scene_file
from cepb_annotate.view import picking as view
from cepb_annotate.view.scene import esc
from test_app import Click, running_app, wait_until

CATALOG = load_catalog()
SAMPLES = Path(__file__).resolve().parent.parent / "samples"
SOUP = CATALOG.resolve("Tomato Soup can").id


@pytest.fixture
def app() -> Any:
    from cepb_annotate.session.session import Session

    scene = SceneFile(runs=(Run(Image(1, "t.jpg", 400, 300), subset=1),))
    session = Session(scene, catalog=CATALOG)
    with running_app(session, camera_z=5.0) as a:
        yield a


def _event(app: Any) -> Click:
    return Click((0, 0, 1), (0, 0, -1), app.fake)


def _send(app: Any, message: str) -> None:
    """What a cell of the grid sends (see cepb_annotate.view.picking)."""
    app.guard(lambda e: app.phase_trials._message(message))(_event(app))


def _add(app: Any, phase: str, subset: str = "1") -> None:
    w = app.phase_trials.w
    w.add_phase.value = PHASE_TEXT[phase]
    w.add_subset.value = subset
    app.guard(lambda e: app.phase_trials._add(e.client))(_event(app))


def test_the_phase_chooser_offers_every_phase_and_a_picking_trial_comes_with_its_grid(app: Any) -> None:
    assert phase_options() == tuple(PHASE_TEXT[p] for p in
                                    ("vision", "picking", "clutter", "unknown_picking", "unknown_clutter", "sequential"))
    _add(app, "picking")
    s = app.session
    (trial,) = s.scene_file.phase_trials
    assert isinstance(trial, PickingTrial) and len(trial.attempts) == 5 * len(CATALOG.subset(1))
    assert app.fake.notes[-1] == ("Picking trial 1 added", f"{len(trial.attempts)} attempts; Z takes it back")
    w = app.phase_trials.w
    assert w.trial.value.startswith("1: Picking trial 1 · subset 1 ·")
    assert w.grid.content.count("data-cell='") == len(trial.attempts)
    assert "score s<sub>I</sub>" in w.numbers.content
    assert "no outcome recorded for attempt" in w.numbers.content
    _add(app, "vision")
    assert s.scene_file.phase_trials[1].phase == "vision" and w.grid.content == ""
    # Choosing a Stage 2 phase chooses its subset, 2.
    w.add_phase.value = PHASE_TEXT["unknown_picking"]
    w.add_subset.value = "1"
    app.phase_trials._phase_chosen()
    assert w.add_subset.value == "2"
    # A final phase test needs its photo: the button is off, the upload is on.
    w.add_phase.value = PHASE_TEXT["sequential"]
    app.phase_trials.show()
    assert w.add.disabled and not w.add_photo.disabled


def test_a_final_test_trial_starts_from_its_uploaded_photo_with_its_stage_and_subset(app: Any) -> None:
    @dataclass
    class Upload:
        name: str
        content: bytes

    w = app.phase_trials.w
    w.add_phase.value = PHASE_TEXT["unknown_clutter"]
    w.add_subset.value = "2"
    app.phase_trials._add_photo(_event(app), Upload("box.png", encode_png(np.zeros((30, 40, 3), np.uint8))))
    run = app.session.run
    assert (run.image.file_name, run.stage, run.subset) == ("box.png", "unknown_clutter", 2)
    assert len(app.session.scene_file.runs) == 2 and app.session.current == 1
    assert app.fake.notes[-1][0] == "UnknownClutter trial added"


def test_grid_messages_record_add_and_remove_attempts_and_undo_says_what(app: Any) -> None:
    _add(app, "picking")
    s = app.session
    rows = view.grid_rows(s.phases.picking(0).attempts)
    _send(app, "focus 0:0.0 ")
    assert app.phase_trials.cursor == (0, 0) and s.undo_focus == "phases"
    assert "**Attempt 1** of 50" in app.phase_trials.w.attempt.content
    _send(app, "outcome 0:0.0 placed")
    _send(app, "outcome 0:0.1 grasp_failed")
    _send(app, "outcome 0:0.2 wrong_detection")  # not a Picking cause: refused, said so
    assert app.fake.notes[-1] == ("Not possible", "a Picking attempt does not record "
                                  "'wrong detection: the vision part could not find the pose (Stage 2)'")
    attempts = s.phases.picking(0).attempts
    assert [attempts[k].outcome for k in rows[0].cells[:3]] == ["placed", "grasp_failed", None]
    _send(app, "delete 0:0.4 ")
    assert len(s.phases.picking(0).attempts) == 49
    assert view.grid_rows(s.phases.picking(0).attempts)[0].cells[4] is None
    _send(app, "outcome 0:0.4 dropped")  # a key on the empty cell records the attempt again
    back = s.phases.picking(0).attempts
    assert len(back) == 50 and back[4] == Attempt(rows[0].catalog_id, "back_right", None, "dropped")
    app.fake.notes.clear()
    app.guard(lambda e: app._undo(e.client))(_event(app))
    assert app.fake.notes[-1][0] == "Undone" and "add an attempt" in app.fake.notes[-1][1]
    app.guard(lambda e: app._undo(e.client))(_event(app))
    app.guard(lambda e: app._undo(e.client))(_event(app))
    assert s.phases.picking(0).attempts[rows[0].cells[1]].outcome is None
    assert "outcome of" in app.fake.notes[-1][1]


def test_the_attempts_time_and_note_and_the_trials_time_go_in_once_the_typing_pauses(app: Any) -> None:
    _add(app, "picking")
    s, w = app.session, app.phase_trials.w
    _send(app, "focus 0:1.2 ")
    k = view.grid_rows(s.phases.picking(0).attempts)[1].cells[2]
    for typed in ("4", "42", "42.5"):
        w.time.value = typed
        app.phase_trials._typed("time", _event(app), typed)
    w.note.value = "slipped"
    app.phase_trials._typed("note", _event(app), "slipped")
    w.elapsed.value = "600"
    app.phase_trials._typed("elapsed", _event(app), "600")
    wait_until(app.lock, lambda: s.phases.picking(0).attempts[k].note == "slipped" and s.phases.picking(0).elapsed_s == 600)
    assert s.phases.picking(0).attempts[k].time_s == 42.5
    assert "600 s (the trial&#x27;s time), limit 4000 s" in w.numbers.content
    labels = [st.label for st in s._state.history(-1).undo_steps]
    # One step per field (not per key typed); the three fields' pauses end in any order.
    assert sorted(labels[1:]) == sorted([f"time of {s.phases.describe(0, k)} (Picking trial 1)",
                                         f"note of {s.phases.describe(0, k)} (Picking trial 1)",
                                         "elapsed time (Picking trial 1)"])


def test_configurations_named_in_the_tab_complete_the_grid(app: Any) -> None:
    _add(app, "picking")
    s, w = app.session, app.phase_trials.w
    label = next(o for o in w.conf_object.options if o.startswith("Tomato Soup can"))
    w.conf_object.value = label
    app.phase_trials.show()
    w.conf_names.value = "upright, lying"
    app.phase_trials._typed("configurations", _event(app), "upright, lying")
    wait_until(app.lock, lambda: s.scene_file.configurations.of(SOUP) == ("upright", "lying"))
    with app.lock:
        app.refresh(force=True)
    assert w.complete.label == "Complete the grid (10 missing)"
    app.guard(lambda e: app.phase_trials._complete(e.client))(_event(app))
    assert len(s.phases.picking(0).attempts) == 55 and app.fake.notes[-1] == ("Grid completed", "10 attempt(s) added")
    assert "upright" in w.grid.content and w.complete.label == "Complete the grid"


def test_the_sample_opens_in_the_grid_with_the_numbers_score_prints(app: Any) -> None:
    from cepb_annotate.core.phases import score_phase_trial

    scene = read_scene_file((SAMPLES / "picking_subset1.json").read_bytes())
    with app.lock:
        app.session.replace_scene_file(scene)
        app.refresh(force=True)
    w = app.phase_trials.w
    last = len(scene.phase_trials) - 1
    report = score_phase_trial(scene.phase_trials[last], CATALOG, scene.convention, scene.configurations)
    assert f"{report.max_score:.3f}" in w.numbers.content
    cells = re.findall(r"<td [^>]*data-k='(\d+)'", w.grid.content)
    assert sorted(map(int, cells)) == list(range(len(scene.phase_trials[last].attempts)))


def test_the_grid_escapes_names_and_keeps_file_text_out_of_its_scripts() -> None:
    trial = PickingTrial(subset=1, attempts=(Attempt(SOUP, "middle", "<img src=x onerror=alert(1)>'\""),
                                             Attempt(SOUP, "middle", "<img src=x onerror=alert(1)>'\"", "placed")))
    html = view.grid_html(trial, 0, CATALOG, "chan")
    assert "<img" not in html and "&lt;img" in html
    rows = view.grid_rows(trial.attempts)
    assert [r.again for r in rows] == [0, 1] and rows[1].cells[0] == 1  # the cell tried again: a row below
    scripts = re.findall(r'on\w+="([^"]*)"', html)
    assert scripts and all("img" not in s and "onerror" not in s for s in scripts)


def test_every_attempt_without_an_outcome_placed_is_one_step(app: Any) -> None:
    _add(app, "picking")
    s = app.session
    _send(app, "outcome 0:0.0 dropped")
    app.guard(lambda e: app.phase_trials._all_placed())(_event(app))
    outcomes = [a.outcome for a in s.phases.picking(0).attempts]
    assert outcomes[0] == "dropped" and outcomes[1:] == ["placed"] * 49
    assert s.history_labels["undo"] == "49 attempts placed (Picking trial 1)"
    assert "50 (50 recorded)" in app.phase_trials.w.numbers.content


def test_each_phases_submission_entry_as_the_bundle_writes_it(app: Any) -> None:
    from cepb_annotate.formats.inputs import read_input
    from cepb_annotate.submission.bundle import build_submission

    with app.lock:
        for name in ("picking_subset1.json", "sequential_subset1.json", "vision_subset1.json"):
            app.session.import_result(read_input((SAMPLES / name).read_bytes(), name=name, catalog=CATALOG))
        app.session.set_detail("robot_model", "UR5 <e-series>")
        app.refresh()
    w = app.phase_details.w
    app.guard(lambda e: app.phase_details.build())(_event(app))
    html = w.entries.content
    expected = build_submission(app.session.scene_file, CATALOG, draft=True)
    assert len(expected["phases"]) == 4  # Vision, Picking, Sequential, and the fixture's trial without a stage
    for sec in expected["phases"]:
        assert esc(sec["phase_text"] or "trials without a stage") in html
        if sec["leaderboard_entry"]["score"] is not None:
            assert f"{sec['leaderboard_entry']['score']:.3f}" in html
    assert "— (an intermediate phase has none)" in html and "1 in the bundle" in html
    assert "UR5 &lt;e-series&gt;" in html and "<e-series>" not in html
    assert "(needed)" in html  # the other system details
    assert "the phase test of t.jpg" in html  # the fixture's trial has no stage: its entry says so
    assert w.stale.content == ""
    with app.lock:
        app.session.set_detail("video", "run.mp4")
        app.refresh()
    assert "changed since this check" in w.stale.content


def test_the_shown_trial_is_scored_and_drawn_again_only_when_it_changes(app: Any, monkeypatch: pytest.MonkeyPatch) -> None:
    from cepb_annotate.app import phase_trials

    _add(app, "picking")
    calls: list[int] = []
    real = phase_trials.score_phase_trial
    monkeypatch.setattr(phase_trials, "score_phase_trial", lambda *a: calls.append(1) or real(*a))
    with app.lock:
        for seconds in (10, 20, 30):  # edits of the final-test trial: the grid's trial is as it was
            app.session.set_elapsed(seconds)
            app.refresh()
    assert calls == []
    _send(app, "outcome 0:0.0 placed")
    assert calls == [1] and "50 (1 recorded)" in app.phase_trials.w.numbers.content
