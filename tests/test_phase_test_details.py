"""Each phase's own video and times (``cepb.submission.phases``): the scene file and its
errors, the undo steps and the session file, the bundle's entries and gaps, and the
Phases tab's fields."""

from __future__ import annotations

import dataclasses
import json
from typing import Any

import pytest

from cepb_annotate.core.details import detail_gaps, missing_detail_fields, phase_detail
from cepb_annotate.core.editing import EditError
from cepb_annotate.core.errors import FormatError, InvalidValue
from cepb_annotate.core.model import PHASE_TEXT, PhaseTestDetails, SceneFile, SubmissionDetails
from cepb_annotate.formats.scene_file import as_read_back, read_scene_file, scene_file_to_bytes
from cepb_annotate.session import file as session_file
from cepb_annotate.session.session import Session
from cepb_annotate.submission.bundle import build_submission, missing_details, validate_submission
from cepb_annotate.submission.summary import summary_markdown
from cepb_annotate.view.scene import esc
from export_scenes import CATALOG, DETAILS, make_run
from test_app import wait_until

OWN = {"clutter": {"video": "https://example.org/clutter.mp4", "time_overall_s": 410.5, "time_vision_s": 12},
       "sequential": {"video": "seq <take 2>.mp4"}}


def two_phases(details: dict[str, Any] = DETAILS, own: dict[str, Any] | None = None, *, elapsed: float | None = None) -> SceneFile:
    """Three Clutter trials and three Sequential ones (subset 1), with each phase's own details."""
    runs = [make_run(i, stage="clutter", elapsed=elapsed) for i in (1, 2, 3)]
    runs += [dataclasses.replace(make_run(i, stage="sequential", elapsed=elapsed), sequence=(1, 2), placed_order=("1",))
             for i in (4, 5, 6)]
    return SceneFile(runs=tuple(runs), details=SubmissionDetails(details), phase_details=PhaseTestDetails(own or {}))


# --- the scene file ----------------------------------------------------------------------


def test_each_phases_own_details_round_trip_and_make_the_file_version_2() -> None:
    scene = two_phases(own=OWN)
    data = scene_file_to_bytes(scene)
    doc = json.loads(data)
    assert doc["cepb"]["version"] == 2
    assert doc["cepb"]["submission"]["phases"] == OWN
    assert doc["cepb"]["submission"]["video"] == DETAILS["video"]  # the system's stays where it was
    back = read_scene_file(data)
    assert back == as_read_back(scene) and back.phase_details == scene.phase_details
    assert back.phase_details.of("clutter")["time_overall_s"] == 410.5
    assert scene_file_to_bytes(back) == data


def test_a_file_without_them_loads_unchanged_and_is_written_as_before() -> None:
    scene = two_phases()
    data = scene_file_to_bytes(scene)
    doc = json.loads(data)
    assert "phases" not in doc["cepb"]["submission"]
    back = read_scene_file(data)
    assert back.phase_details.values == {} and back == as_read_back(scene)
    # An older file: version 1, a flat submission block.
    plain = SceneFile(runs=(make_run(1),), details=SubmissionDetails(DETAILS))
    old = json.loads(scene_file_to_bytes(plain))
    assert old["cepb"]["version"] == 1
    assert read_scene_file(json.dumps(old)).phase_details.values == {}


@pytest.mark.parametrize("phases, location, words", [
    ({"Clutter": {"video": "a.mp4"}}, "cepb.submission.phases", "a phase is vision, picking, clutter"),
    ({"clutter": {"video": 3}}, "cepb.submission.phases.clutter.video", "must be a string or null"),
    ({"clutter": {"time_overall_s": "long"}}, "cepb.submission.phases.clutter.time_overall_s", "a time in seconds"),
    ({"clutter": {"time_planning_s": -1}}, "cepb.submission.phases.clutter.time_planning_s", ">= 0"),
    ({"clutter": {"robot_model": "UR5"}}, "cepb.submission.phases.clutter", 'unknown key "robot_model"'),
    ({"clutter": {"video": "  "}}, "cepb.submission.phases.clutter.video", "a file name or link"),
    ({"clutter": ["a.mp4"]}, "cepb.submission.phases.clutter", "JSON object"),
])  # fmt: skip
def test_a_bad_phase_detail_is_a_located_error(phases: Any, location: str, words: str) -> None:
    doc = json.loads(scene_file_to_bytes(two_phases()))
    doc["cepb"]["submission"]["phases"] = phases
    with pytest.raises(FormatError) as e:
        read_scene_file(json.dumps(doc), source="s.json")
    assert e.value.location == location and words in str(e.value)
    assert "\n" not in str(e.value) and str(e.value).startswith("s.json: ")


def test_an_unpaired_surrogate_in_a_phases_video_is_a_located_error() -> None:
    text = scene_file_to_bytes(two_phases(own=OWN)).decode().replace("seq <take 2>.mp4", "seq \\ud83d.mp4")
    with pytest.raises(FormatError) as e:
        read_scene_file(text, source="s.json")
    assert e.value.location == "cepb.submission.phases.sequential.video" and "surrogate" in str(e.value)


def test_the_model_refuses_what_the_file_cannot_hold() -> None:
    for values in ({"final": {"video": "a"}}, {"clutter": {"gripper_type": "x"}}, {"clutter": {"time_vision_s": True}},
                   {"clutter": {"video": ""}}, {"clutter": {"time_overall_s": float("nan")}}):
        with pytest.raises(InvalidValue):
            PhaseTestDetails(values)
    assert PhaseTestDetails({"clutter": {"video": None}}).values == {}  # nothing set: no entry


# --- what the bundle submits -------------------------------------------------------------


def _entry(sub: dict[str, Any], phase: str) -> dict[str, Any]:
    (sec,) = [s for s in sub["phases"] if s["phase"] == phase]
    return sec["leaderboard_entry"]


def test_each_entry_uses_its_phases_own_details_else_the_systems() -> None:
    system = {**DETAILS, "time_overall_s": 999.0, "time_planning_s": 7.0}
    sub = build_submission(two_phases(system, OWN), CATALOG, draft=True)
    validate_submission(sub)
    clutter, sequential = _entry(sub, "clutter"), _entry(sub, "sequential")
    assert clutter["video"] == "https://example.org/clutter.mp4" and clutter["time_overall_s"] == 410.5
    assert clutter["time_vision_s"] == 12 and clutter["time_planning_s"] == 7.0  # the system's
    assert clutter["own_details"] == ["video", "time_vision_s", "time_overall_s"]
    assert sequential["video"] == "seq <take 2>.mp4" and sequential["time_overall_s"] == 999.0
    assert sequential["own_details"] == ["video"]
    assert sub["system"]["video"] == DETAILS["video"] and sub["system"]["time_overall_s"] == 999.0
    assert clutter["robot_model"] == sequential["robot_model"] == DETAILS["robot_model"]
    summary = summary_markdown(sub)
    assert "- Video of the entire test: seq &lt;take 2&gt;.mp4" in summary  # escaped, in its own section
    assert "<take 2>" not in summary


def test_each_phase_needs_its_video_from_itself_or_the_system() -> None:
    no_video = {k: v for k, v in DETAILS.items() if k != "video"}
    fields = [m.field for m in missing_details(two_phases(no_video), CATALOG)]
    assert "system.video" in fields and not any(f.endswith(".video") and f != "system.video" for f in fields)
    # One phase gives its own: the other is named, not the system.
    fields = [m.field for m in missing_details(two_phases(no_video, {"clutter": {"video": "c.mp4"}}), CATALOG)]
    assert "sequential.video" in fields and "system.video" not in fields and "clutter.video" not in fields
    assert detail_gaps(two_phases(no_video, {"clutter": {"video": "c.mp4"}})) == (("sequential", "video"),)
    # Both give their own: complete without a system video.
    own = {"clutter": {"video": "c.mp4"}, "sequential": {"video": "s.mp4"}}
    sub = build_submission(two_phases(no_video, own), CATALOG)
    assert sub["missing"] == [] and sub["system"]["video"] is None and _entry(sub, "sequential")["video"] == "s.mp4"


def test_a_phase_with_time_needs_its_times_from_itself_or_the_system() -> None:
    times = {"time_vision_s": 1, "time_planning_s": 2, "time_execution_s": 3, "time_overall_s": 6}
    scene = two_phases(elapsed=300.0)
    assert {f for f in (m.field for m in missing_details(scene, CATALOG)) if "time" in f} == {
        "system.time_vision_s", "system.time_planning_s", "system.time_execution_s", "system.time_overall_s"}
    scene = two_phases(own={"clutter": times}, elapsed=300.0)
    missing = missing_details(scene, CATALOG)
    assert [m.field for m in missing] == [f"sequential.{k}" for k in times]
    assert "Sequential test" in missing[0].description and "category with time" in missing[0].description
    assert missing_detail_fields(scene) == ()  # nothing left for the system's fields alone
    sub = build_submission(two_phases(own={"clutter": times, "sequential": times}, elapsed=300.0), CATALOG)
    assert sub["category"] == "with_time" and _entry(sub, "sequential")["time_overall_s"] == 6
    # Untimed trials need no times, whether or not a phase gives some.
    assert missing_details(two_phases(own={"clutter": {"time_overall_s": 5}}), CATALOG) == ()


def test_phase_detail_falls_back_to_the_system_and_trials_without_a_phase_use_the_systems() -> None:
    scene = two_phases(own=OWN)
    assert phase_detail(scene, "clutter", "video") == OWN["clutter"]["video"]
    assert phase_detail(scene, "picking", "video") == DETAILS["video"]
    assert phase_detail(scene, None, "video") == DETAILS["video"]
    assert phase_detail(scene, "picking", "time_overall_s") is None


# --- editing -----------------------------------------------------------------------------


def test_each_edit_is_one_named_undo_step_of_the_phases_and_goes_in_the_session_file() -> None:
    s = Session(two_phases(), catalog=CATALOG)
    s.phases.set_phase_detail("clutter", "video", "  c.mp4 ")
    s.phases.set_phase_detail("clutter", "time_overall_s", "412.5")
    assert s.scene_file.phase_details.of("clutter") == {"video": "c.mp4", "time_overall_s": 412.5}
    assert s.history_labels["undo"] == "Clutter time overall"
    back = Session.from_state(session_file.decode(session_file.encode_bytes(s.snapshot()), source="x"), catalog=CATALOG)
    assert back.scene_file.phase_details == s.scene_file.phase_details
    assert [st.label for st in back._state.history(-1).undo_steps] == ["Clutter video", "Clutter time overall"]
    assert s.undo() and s.history_labels["undo"] == "Clutter video"
    assert s.undo() and s.scene_file.phase_details.values == {}
    assert s.redo() and s.scene_file.phase_details.of("clutter") == {"video": "c.mp4"}
    s.phases.set_phase_detail("clutter", "video", "")
    assert s.scene_file.phase_details.values == {} and s.history_labels["undo"] == "Clutter video cleared"
    for phase, key, value in (("final", "video", "a"), ("clutter", "robot_model", "UR5"),
                              ("clutter", "time_vision_s", "-3"), ("clutter", "time_vision_s", "soon")):
        with pytest.raises(EditError):
            s.phases.set_phase_detail(phase, key, value)
    assert s.scene_file.phase_details.values == {}


# --- the Phases tab ----------------------------------------------------------------------


@pytest.fixture
def app() -> Any:
    from test_app import running_app

    session = Session(two_phases({k: v for k, v in DETAILS.items() if k != "video"}), catalog=CATALOG)
    with running_app(session, camera_z=5.0) as a:
        yield a


def test_a_phases_video_typed_in_the_phases_tab_is_one_undo_step(app: Any) -> None:
    from test_app import Click

    w, s = app.phase_details.w, app.session
    event = Click((0, 0, 1), (0, 0, -1), app.fake)
    w.phase.value = PHASE_TEXT["sequential"]
    with app.lock:
        app.refresh()
    assert "(needed)" in w.own.content  # no video yet, neither the phase's nor the system's
    for typed in ("seq", "seq <b>take</b>.mp4"):
        w.fields["video"].value = typed
        app.phase_details.typed("video", event, typed)
    wait_until(app.lock, lambda: s.scene_file.phase_details.of("sequential").get("video") == "seq <b>take</b>.mp4")
    with app.lock:
        app.refresh()
        assert s.history_labels["undo"] == "Sequential video"
        assert len(s._state.history(-1).undo_steps) == 1  # one step for the word typed, not per key
        assert "seq &lt;b&gt;take&lt;/b&gt;.mp4" in w.own.content and "<b>take</b>" not in w.own.content
        assert "this phase&#x27;s" in w.own.content or "this phase's" in w.own.content
    # The other phase's fields show that phase's own (none).
    w.phase.value = PHASE_TEXT["clutter"]
    with app.lock:
        app.phase_details.show()
    assert w.fields["video"].value == ""
    w.phase.value = PHASE_TEXT["sequential"]
    with app.lock:
        app.phase_details.show()
    assert w.fields["video"].value == "seq <b>take</b>.mp4"
    app.guard(lambda e: app._undo(e.client))(event)
    with app.lock:
        assert s.scene_file.phase_details.values == {}
        assert w.fields["video"].value == ""
    assert app.fake.notes[-1] == ("Undone", "Sequential video (Y redoes it)")
    # A time with its unit goes in; one that is not a time is a one-line message and changes nothing.
    w.fields["time_overall_s"].value = "soon"
    app.phase_details.typed("time_overall_s", event, "soon")
    w.fields["time_vision_s"].value = "12.5 s"
    app.phase_details.typed("time_vision_s", event, "12.5 s")
    wait_until(app.lock, lambda: s.scene_file.phase_details.of("sequential").get("time_vision_s") == 12.5)
    wait_until(app.lock, lambda: app.fake.notes[-1][0] != "Undone")
    assert app.fake.notes[-1][1] == "the time overall of the Sequential test is a number of seconds (95, 95 s, 1:35 or 1 min 35 s), got 'soon'"
    assert s.scene_file.phase_details.of("sequential") == {"time_vision_s": 12.5}  # the bad time went nowhere


def test_the_phases_entries_show_each_phases_own_video_escaped() -> None:
    from cepb_annotate.view.phase_details import entries_html, own_details_html

    scene = two_phases(own=OWN)
    html = entries_html(build_submission(scene, CATALOG, draft=True))
    assert "seq &lt;take 2&gt;.mp4 <small>(this phase's own)</small>" in html and "<take 2>" not in html
    assert "410.5 s <small>(this phase's own)</small>" in html
    own = own_details_html(scene, "picking")  # no Picking trial: the system's video, nothing needed
    assert esc(DETAILS["video"]) in own and "(needed)" not in own and "the system's" in own


def test_an_imported_files_phase_details_fill_only_what_the_session_lacks() -> None:
    from cepb_annotate.formats.inputs import read_input

    s = Session(two_phases(), catalog=CATALOG)
    s.phases.set_phase_detail("clutter", "video", "mine.mp4")
    data = scene_file_to_bytes(two_phases(own=OWN))
    s.import_result(read_input(data, name="other.json", catalog=CATALOG))
    assert s.scene_file.phase_details.of("clutter") == {"video": "mine.mp4", "time_vision_s": 12, "time_overall_s": 410.5}
    assert s.scene_file.phase_details.of("sequential") == OWN["sequential"]


def test_the_files_tab_names_the_phases_still_without_their_own_video() -> None:
    from cepb_annotate.view.text import details_markdown

    no_video = {k: v for k, v in DETAILS.items() if k != "video"}
    text = details_markdown(two_phases(no_video, {"clutter": {"video": "c.mp4"}}))
    assert text.startswith("All required system details are filled in.")
    assert "these still have none: Sequential video (Phases tab" in text
    assert "Required before a submission: video." in details_markdown(two_phases(no_video))
