"""Autosave and restore: atomic writes, timeliness, exact restore, kills, corrupt files."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
import threading
import time
from pathlib import Path

import pytest

from cepb_annotate.session import autosave
from cepb_annotate.session.autosave import Autosaver, default_session_path, photos_dir
from cepb_annotate.core.catalog import load_catalog
from cepb_annotate.core.errors import ExportError, FormatError
from cepb_annotate.core.model import Convention, Image, Run, SceneFile
from cepb_annotate.session.session import Session

CATALOG = load_catalog()


def square(x0, y0, size=100.0):
    return ((x0, y0), (x0 + size, y0), (x0 + size, y0 + size), (x0, y0 + size))


def outline(s, object_id, points):
    s.begin_outline(object_id)
    for p in points:
        s.add_draft_point(*p)
    return s.close_draft()


def busy_session(path: Path) -> Session:
    """Two trials with outlines, a drag, outcomes, details, a convention, a draft in progress."""
    s = Session(SceneFile(runs=(Run(Image(1, "trial 1.jpg", 1000, 800)),)), catalog=CATALOG,
                photos={1: b"photo one"}, path=path)  # fmt: skip
    a = outline(s, 1, square(0, 0))
    b = outline(s, 2, square(50, 0))
    for k in range(10):
        s.move_vertex(b, 0, 0, 0, 50 - k, k, drag_id="d")
    s.set_outcome(a, "placed")
    s.set_detail("team", "Lab <X>")
    s.add_run(Image(2, "trial2.png", 640, 480), b"photo two")
    c = outline(s, 3, square(10, 10, 40))
    s.set_depth(c, 1)
    s.set_convention(Convention(weights="suction"))
    s.set_elapsed(321.0)
    s.begin_outline(4)
    s.add_draft_point(5, 5)
    s.add_draft_point(9, 5)
    s.undo()  # leaves a redo step
    return s


def same_state(x: Session, y: Session) -> None:
    assert x.scene_file == y.scene_file
    assert (x.current, x.selected, x.draft, x.draft_object) == (y.current, y.selected, y.draft, y.draft_object)
    assert x.history_labels == y.history_labels
    a, b = x.snapshot(), y.snapshot()
    assert (a.uid_floor, a.image_floor, a.notes) == (b.uid_floor, b.image_floor, b.notes)


# --- where ---------------------------------------------------------------------------------


def test_the_session_file_lives_in_the_state_folder_never_beside_or_over_the_input(tmp_path, monkeypatch):
    monkeypatch.setenv("XDG_STATE_HOME", str(tmp_path / "state"))
    one, two = tmp_path / "a" / "scene.json", tmp_path / "b" / "scene.json"
    p1, p2 = default_session_path(one), default_session_path(two)
    assert p1.parent == tmp_path / "state" / "cepb-annotate"
    assert p1 != p2 and p1.name.startswith("scene-") and p1.name.endswith(".session.json")
    assert default_session_path(one) == p1
    assert default_session_path(None).name == "untitled.session.json"
    assert photos_dir(p1).name == p1.name[: -len(".json")] + ".photos"


def test_the_session_file_never_overwrites_an_input(tmp_path):
    scene = tmp_path / "scene.json"
    scene.write_text("{}")
    s = Session(SceneFile(runs=(Run(Image(1, "a.jpg", 10, 10)),)), catalog=CATALOG, path=scene, inputs=[scene])
    s.set_elapsed(1)
    with pytest.raises(ExportError, match="refusing to overwrite an input file"):
        s.save()
    saver = Autosaver(s)
    assert saver.flush() is None and isinstance(saver.last_error, ExportError)
    assert scene.read_text() == "{}"


# --- writing ---------------------------------------------------------------------------------


def test_save_is_atomic_and_copies_each_photo_once(tmp_path, monkeypatch):
    path = tmp_path / "x.session.json"
    s = busy_session(path)
    assert s.save() == path and not s.dirty
    photos = sorted(p.name for p in photos_dir(path).iterdir())
    assert photos == ["1-trial_1.jpg", "2-trial2.png"]
    assert (photos_dir(path) / "1-trial_1.jpg").read_bytes() == b"photo one"
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []  # no temp file left
    first = path.read_bytes()

    s.set_elapsed(5)
    written = []
    real_replace = os.replace

    def fail_on_session_file(src, dst):
        written.append(Path(dst).name)
        if Path(dst) == path:
            raise OSError("disk full")
        real_replace(src, dst)

    monkeypatch.setattr(os, "replace", fail_on_session_file)
    saver = Autosaver(s)
    assert saver.flush() is None and "disk full" in str(saver.last_error)
    assert path.read_bytes() == first and s.dirty  # the old file is intact, the change still pending
    assert written == [path.name]  # photos already copied are not written again
    monkeypatch.setattr(os, "replace", real_replace)
    assert saver.flush() == path and Session.restore(path, catalog=CATALOG).run.elapsed_s == 5


def test_the_autosaver_writes_within_a_second_of_a_change_and_coalesces_bursts(tmp_path):
    path = tmp_path / "x.session.json"
    s = busy_session(path)
    lock = threading.Lock()
    saver = Autosaver(s, lock, interval=0.5).start()
    try:
        deadline = time.monotonic() + 2
        while not path.exists() and time.monotonic() < deadline:
            time.sleep(0.02)
        saves = saver.saves
        with lock:
            changed_at = time.monotonic()
            for k in range(50):  # a burst: one drag
                s.move_vertex("3", 0, 0, 1, 100 + k, 0, drag_id="burst")
        while time.monotonic() - changed_at < 1.5:
            if Session.restore(path, catalog=CATALOG).run.instance("3").outline[0][0][1] == (149, 0):
                break
            time.sleep(0.02)
        assert time.monotonic() - changed_at < 1.0
        assert saver.saves - saves <= 2
    finally:
        saver.stop()
    assert not s.dirty


def test_a_save_encodes_only_what_changed_and_writes_what_a_fresh_encoding_writes(tmp_path, monkeypatch):
    from cepb_annotate.session import file as session_file

    s = busy_session(tmp_path / "x.session.json")
    cache = session_file.EncodeCache()
    session_file.encode_bytes(s.snapshot(), cache)
    s.move_vertex("3", 0, 0, 1, 120, 0)  # one instance changes
    made = []
    real = session_file._json
    monkeypatch.setattr(session_file, "_json", lambda value: made.append(value) or real(value))
    warm = session_file.encode_bytes(s.snapshot(), cache)
    assert [v["uid"] for v in made if isinstance(v, dict) and "outline" in v] == ["3"]  # only the moved one
    monkeypatch.setattr(session_file, "_json", real)
    assert warm == session_file.encode_bytes(s.snapshot())  # byte for byte a cold encoding
    restored = Session.from_state(session_file.decode(warm, source="x"), catalog=CATALOG)
    same_state(restored, s)


def test_the_autosaver_saves_an_edit_without_waiting_for_its_retry_interval(tmp_path):
    path = tmp_path / "x.session.json"
    s = busy_session(path)
    lock = threading.Lock()
    saver = Autosaver(s, lock, interval=3600).start()  # retries hourly: a save must not wait for that
    try:
        assert _wait(lambda: saver.saves == 1)
        with lock:
            s.set_detail("team", "Lab Y")
        assert _wait(lambda: saver.saves == 2)
        assert Session.restore(path, catalog=CATALOG).scene_file.details.get("team") == "Lab Y"
    finally:
        saver.stop()


# --- restoring -------------------------------------------------------------------------------


def test_restore_gives_back_the_whole_state_and_its_undo_history(tmp_path):
    path = tmp_path / "x.session.json"
    s = busy_session(path)
    s.save()
    r = Session.restore(path, catalog=CATALOG)
    same_state(s, r)
    assert r.photo(1) == b"photo one" and r.photo(2) == b"photo two" and not r.dirty
    assert r.redo() and s.redo()
    same_state(s, r)
    while s.undo():
        assert r.undo()
        same_state(s, r)
    assert not r.can_undo
    s.switch_run(0)
    r.switch_run(0)
    while s.undo():  # the other trial's history came back too
        assert r.undo()
        same_state(s, r)


def test_other_trials_keep_their_newest_steps(tmp_path):
    path = tmp_path / "x.session.json"
    s = busy_session(path)
    s.switch_run(0)
    for k in range(80):
        s.move_vertex("2", 0, 0, 1, 150 + k, 0)
    s.switch_run(1)
    s.save()
    r = Session.restore(path, catalog=CATALOG)
    r.switch_run(0)
    undone = 0
    while r.undo():
        undone += 1
    assert undone == autosave.OTHER_TRIALS_HISTORY


def test_a_missing_photo_folder_still_opens_with_a_notice(tmp_path):
    path = tmp_path / "x.session.json"
    s = busy_session(path)
    s.save()
    for p in photos_dir(path).iterdir():
        p.unlink()
    photos_dir(path).rmdir()
    r = Session.restore(path, catalog=CATALOG)
    assert r.photo(2) is None and r.scene_file == s.scene_file
    assert any("photo 'trial2.png' is missing" in w for w in r.warnings)
    r.set_photo(2, b"again")
    assert not any("is missing" in w for w in r.warnings)
    r.save()
    assert (photos_dir(path) / "2-trial2.png").read_bytes() == b"again"


def test_the_session_file_carries_a_scene_file_copy(tmp_path):
    from cepb_annotate.formats.scene_file import read_scene_file

    path = tmp_path / "x.session.json"
    s = busy_session(path)
    s.save()
    copy = json.loads(path.read_text())["scene_file"]
    rescued = read_scene_file(json.dumps(copy), source="rescued.json")
    assert [len(r.instances) for r in rescued.runs] == [2, 1]
    assert rescued.details.get("team") == "Lab <X>"


CORRUPT = [
    (b"garbage", "not a session file: not valid JSON: Expecting value"),
    (b'{"cepb_session": 1, "state": {', "line 1 column"),
    (b'{"images": []}', 'not a session file (no "cepb_session" key)'),
    (b'{"cepb_session": 2}', "session file format 1 is supported (got 2)"),
    (b'{"cepb_session": 1, "state": {}}', "not a complete session file (KeyError: 'scene')"),
    (b"\xff\xfe{}", "not a session file: not UTF-8 text"),
    (b'{"cepb_session": NaN}', "not a session file: numbers must be finite (NaN and infinity are not JSON)"),
]


@pytest.mark.parametrize("data,message", CORRUPT, ids=[m for _, m in CORRUPT])
def test_a_corrupt_session_file_is_a_clear_error_and_is_left_untouched(tmp_path, data, message):
    path = tmp_path / "x.session.json"
    path.write_bytes(data)
    with pytest.raises(FormatError) as e:
        Session.restore(path, catalog=CATALOG)
    assert str(e.value).startswith(str(path)) and message in str(e.value)
    assert path.read_bytes() == data


def test_a_damaged_pool_entry_names_where(tmp_path):
    path = tmp_path / "x.session.json"
    busy_session(path).save()
    doc = json.loads(path.read_text())
    doc["instances"][0]["outline"] = "square"
    path.write_text(json.dumps(doc))
    with pytest.raises(FormatError, match=r"instances\[0\]: not a valid instance"):
        Session.restore(path, catalog=CATALOG)


def test_set_aside_moves_a_broken_file_out_of_the_way(tmp_path):
    path = tmp_path / "x.session.json"
    path.write_bytes(b"garbage")
    moved = autosave.set_aside(path)
    assert not path.exists() and moved.read_bytes() == b"garbage" and ".bak-" in moved.name
    path.write_bytes(b"second")
    again = autosave.set_aside(path)  # within the same second: no earlier copy is replaced
    assert again != moved and moved.read_bytes() == b"garbage" and again.read_bytes() == b"second"


def test_a_missing_session_file_is_a_format_error(tmp_path):
    with pytest.raises(FormatError, match="cannot read the session file"):
        Session.restore(tmp_path / "none.session.json", catalog=CATALOG)


# --- a killed process -------------------------------------------------------------------------

CHILD = textwrap.dedent(
    """
    import sys, threading, time
    from cepb_annotate.session.autosave import Autosaver
    from cepb_annotate.core.catalog import load_catalog
    from cepb_annotate.core.model import Image, Run, SceneFile
    from cepb_annotate.session.session import Session

    s = Session(SceneFile(runs=(Run(Image(1, "a.jpg", 1000, 800)),)), catalog=load_catalog(), path=sys.argv[1])
    s.begin_outline(1)
    for p in [(0, 0), (100, 0), (100, 100), (0, 100)]:
        s.add_draft_point(*p)
    uid = s.close_draft()
    lock = threading.Lock()
    Autosaver(s, lock, interval=0.5).start()
    i = 0
    while True:
        with lock:
            s.move_vertex(uid, 0, 0, 1, 1000 + i, 0)
        print(i, time.time(), flush=True)
        i += 1
        time.sleep(0.01)
    """
)


def test_a_killed_process_loses_at_most_the_last_second(tmp_path):
    path = tmp_path / "kill.session.json"
    child = subprocess.Popen([sys.executable, "-c", CHILD, str(path)], stdout=subprocess.PIPE, text=True)
    times: dict[int, float] = {}
    try:
        first = None
        for line in child.stdout:
            i, t = line.split()
            times[int(i)] = float(t)
            first = first or float(t)
            if float(t) - first > 1.7:
                break
        child.send_signal(signal.SIGKILL)
        killed_at = time.time()
    finally:
        child.kill()
        child.wait()
    restored = Session.restore(path, catalog=CATALOG)
    last = int(restored.run.instance("1").outline[0][0][1][0]) - 1000
    assert last in times
    assert killed_at - times[last] <= 1.0
    assert restored.can_undo


def test_a_snapshot_restores_into_an_equal_session_that_edits_on_the_same(tmp_path):
    s = busy_session(tmp_path / "x.session.json")
    r = Session.from_state(s.snapshot(), catalog=CATALOG, photos=s.photos)
    same_state(s, r)
    assert r.photos == s.photos and r.path is None
    for session in (s, r):
        session.undo()
        session.undo()
    same_state(s, r)
    assert s.add_hidden(3) == r.add_hidden(3)  # new uids above the same floor


# --- the intermediate phases ------------------------------------------------------------------

SAMPLES = Path(__file__).resolve().parent.parent / "samples"


@pytest.mark.parametrize("name", ["vision_subset1.json", "picking_subset1.json", "unknown_picking.json",
                                  "sequential_subset1.json"])
def test_the_session_file_keeps_every_phase_the_scene_file_holds(tmp_path, name):
    from cepb_annotate.formats.scene_file import read_scene_file

    scene = read_scene_file((SAMPLES / name).read_bytes(), source=name)
    assert scene.phase_trials or any(r.sequence is not None for r in scene.runs)
    photos = {v.image.id: f"photo {v.image.id}".encode() for t in scene.vision_trials for v in t.views}
    path = tmp_path / "p.session.json"
    s = Session(scene, catalog=CATALOG, photos=photos, path=path)
    s.save()
    restored = Session.restore(path, catalog=CATALOG)
    assert restored.scene_file == scene
    assert restored.photos == s.photos  # the Vision photos are copied beside the session file too
    assert [r.sequence for r in restored.scene_file.runs] == [r.sequence for r in scene.runs]
    assert [r.placed_order for r in restored.scene_file.runs] == [r.placed_order for r in scene.runs]


def test_a_session_file_from_before_the_phases_still_loads(tmp_path):
    path = tmp_path / "old.session.json"
    busy_session(path).save()
    doc = json.loads(path.read_text(encoding="utf-8"))
    del doc["phases"]  # written before the phases were kept: no pool, no run keys
    path.write_text(json.dumps(doc), encoding="utf-8")
    restored = Session.restore(path, catalog=CATALOG)
    assert restored.scene_file.phase_trials == ()
    same_state(busy_session(tmp_path / "again.session.json"), restored)


def test_a_damaged_phases_entry_names_where_in_the_session_file(tmp_path):
    from cepb_annotate.formats.scene_file import read_scene_file

    scene = read_scene_file((SAMPLES / "picking_subset1.json").read_bytes())
    path = tmp_path / "p.session.json"
    Session(scene, catalog=CATALOG, path=path).save()
    doc = json.loads(path.read_text(encoding="utf-8"))
    doc["phases"][0]["cepb"]["trials"][0]["attempts"][0]["outcome"] = "picked"
    path.write_text(json.dumps(doc), encoding="utf-8")
    with pytest.raises(FormatError, match=r"phases\[0\]\.cepb\.trials\[0\]\.attempts\[0\]\.outcome") as e:
        Session.restore(path, catalog=CATALOG)
    assert str(path) in str(e.value)


# --- a failing save is never silent -------------------------------------------------------------


class _Listener:
    def __init__(self):
        self.told: list[Exception | None] = []
        self.event = threading.Event()

    def __call__(self, error):
        self.told.append(error)
        self.event.set()


def _wait(condition, timeout=20.0):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if condition():
            return True
        time.sleep(0.02)
    return False


def test_the_autosave_thread_survives_a_failing_writer_reports_it_and_retries(tmp_path, monkeypatch):
    path = tmp_path / "x.session.json"
    s = busy_session(path)
    real_write = s.writer.write
    failing = {"left": 3}

    def writer_with_a_bug(captured):
        if failing["left"]:
            failing["left"] -= 1
            raise KeyError("a bug in the writer")  # not a user error: the thread used to die of these
        return real_write(captured)

    monkeypatch.setattr(s.writer, "write", writer_with_a_bug)
    listener = _Listener()
    saver = Autosaver(s, threading.Lock(), interval=0.05, on_problem=listener).start()
    try:
        assert _wait(lambda: saver.saves == 1)
        assert saver.alive and saver.failures == 3
        assert isinstance(listener.told[0], KeyError) and listener.told[-1] is None  # told once, then "works again"
        assert len(listener.told) == 2
        assert Session.restore(path, catalog=CATALOG).run.elapsed_s == 321.0
    finally:
        saver.stop()


def test_an_unwritable_state_folder_is_reported_and_saving_resumes_when_it_is_fixed(tmp_path):
    # The folder cannot be written (here: a file stands where it should be, which stops
    # root too, unlike a read-only mode); fixed while the server runs, the next try saves.
    folder = tmp_path / "state"
    path = folder / "x.session.json"
    s = busy_session(path)
    folder.write_text("not a folder")
    listener = _Listener()
    saver = Autosaver(s, threading.Lock(), interval=0.05, on_problem=listener).start()
    try:
        assert listener.event.wait(20) and isinstance(listener.told[0], (OSError, ExportError)), listener.told
        assert saver.alive and s.dirty
        folder.unlink()
        folder.mkdir()
        assert _wait(lambda: saver.saves == 1) and listener.told[-1] is None
    finally:
        saver.stop()
    assert not s.dirty and Session.restore(path, catalog=CATALOG).run.elapsed_s == 321.0
