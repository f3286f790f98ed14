"""`cepb-annotate serve`: what it opens, where the work is kept, how it continues (no server started)."""

from __future__ import annotations

import argparse
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from cepb_annotate.app.files import DetailsMemory
from cepb_annotate.core.catalog import load_catalog
from cepb_annotate.commands import serve
from cepb_annotate.core.errors import FormatError
from cepb_annotate.formats.images import encode_jpeg
from cepb_annotate.formats.resources import sample

CATALOG = load_catalog()


def args(tmp: Path, *argv: str) -> argparse.Namespace:
    parser = argparse.ArgumentParser()
    serve.add_arguments(parser)
    ns = parser.parse_args(list(argv))
    if ns.session is None:
        ns.session = tmp / "work.session.json"
    return ns


@pytest.fixture
def memory(tmp_path: Path) -> DetailsMemory:
    return DetailsMemory(tmp_path / "details.json")


def test_a_photo_starts_one_empty_trial_of_the_given_subset(tmp_path: Path, memory: DetailsMemory) -> None:
    photo = tmp_path / "trial 3.jpg"
    photo.write_bytes(encode_jpeg(np.zeros((48, 64, 3), np.uint8)))
    session, where = serve.open_session(args(tmp_path, str(photo), "--subset", "2"), CATALOG, memory)
    (run,) = session.scene_file.runs
    assert (run.image.file_name, run.image.width, run.image.height, run.subset) == ("trial 3.jpg", 64, 48, 2)
    assert run.instances == () and session.photo(run.image.id) == photo.read_bytes()
    assert where.startswith("Opened trial 3.jpg")


def test_without_input_the_sample_photo_opens_as_a_subset_1_trial_to_outline(tmp_path: Path,
                                                                              memory: DetailsMemory) -> None:
    session, where = serve.open_session(args(tmp_path), CATALOG, memory)
    (run,) = session.scene_file.runs
    assert (run.image.file_name, run.subset, run.instances) == ("subset1_scene.jpg", 1, ())
    assert session.photo(run.image.id) is not None
    assert where.startswith("Opened subset1_scene.jpg (the sample photo, nothing outlined yet; --example")


def test_example_opens_the_outlined_sample_with_its_photo(tmp_path: Path, memory: DetailsMemory) -> None:
    session, _ = serve.open_session(args(tmp_path, "--example"), CATALOG, memory)
    run = session.scene_file.runs[0]
    assert len(run.instances) == 10 and all(i.outline or i.hidden for i in run.instances)
    assert session.photo(run.image.id) is not None


def test_example_and_an_input_together_are_refused(tmp_path: Path, memory: DetailsMemory) -> None:
    with pytest.raises(FormatError, match="either INPUT or --example"):
        serve.open_session(args(tmp_path, "photo.jpg", "--example"), CATALOG, memory)


def test_a_cvat_export_finds_its_photo_beside_it(tmp_path: Path, memory: DetailsMemory) -> None:
    zip_path = tmp_path / "export.zip"
    shutil.copy(sample("subset1_cvat_coco.zip"), zip_path)
    session, _ = serve.open_session(args(tmp_path, str(zip_path)), CATALOG, memory)
    run = session.scene_file.runs[0]
    assert session.photo(run.image.id) is None  # not beside it yet
    shutil.copy(sample("subset1_scene.jpg"), tmp_path / run.image.file_name)
    session, _ = serve.open_session(args(tmp_path, str(zip_path), "--session", str(tmp_path / "b.json")),
                                    CATALOG, memory)
    assert session.photo(session.scene_file.runs[0].image.id) is not None
    assert [i.label for i in session.run.instances]  # labels matched to catalog objects
    assert all(i.catalog_id is not None for i in session.run.instances)


def test_a_saved_session_continues_and_fresh_sets_it_aside(tmp_path: Path, memory: DetailsMemory) -> None:
    photo = tmp_path / "p.jpg"
    photo.write_bytes(encode_jpeg(np.zeros((30, 40, 3), np.uint8)))
    session, _ = serve.open_session(args(tmp_path, str(photo)), CATALOG, memory)
    session.add_hidden(3)
    session.save()
    again, where = serve.open_session(args(tmp_path, str(photo)), CATALOG, memory)
    assert where.startswith("Continuing") and [i.label for i in again.run.instances] == ["Tomato Soup can"]
    assert again.can_undo
    fresh, where = serve.open_session(args(tmp_path, str(photo), "--fresh"), CATALOG, memory)
    assert fresh.run.instances == () and where.startswith("Opened")
    assert list(tmp_path.glob("work.session.json.?*"))  # the old file is kept, renamed


def test_remembered_details_fill_a_new_session(tmp_path: Path, memory: DetailsMemory) -> None:
    from cepb_annotate.core.model import SubmissionDetails

    memory.remember(SubmissionDetails({"team": "Lab A"}))
    photo = tmp_path / "p.jpg"
    photo.write_bytes(encode_jpeg(np.zeros((30, 40, 3), np.uint8)))
    session, _ = serve.open_session(args(tmp_path, str(photo)), CATALOG, memory)
    assert session.scene_file.details.get("team") == "Lab A"


def test_a_missing_input_is_one_located_error(tmp_path: Path, memory: DetailsMemory) -> None:
    with pytest.raises(FormatError, match=r"nope\.json: cannot be read"):
        serve.open_session(args(tmp_path, str(tmp_path / "nope.json")), CATALOG, memory)


# --- a killed server keeps every phase ----------------------------------------------------------


def _start_serve(args: list[str], tmp: Path) -> tuple[subprocess.Popen[str], list[str]]:
    """Start `serve` with ``args`` (its state and config under ``tmp``) and read its output
    until it says it is running: the process and the lines read."""
    import os
    import sys

    env = dict(os.environ, XDG_STATE_HOME=str(tmp / "state"), XDG_CONFIG_HOME=str(tmp / "config"),
               PYTHONUNBUFFERED="1")
    proc = subprocess.Popen([sys.executable, "-m", "cepb_annotate", "serve", *args, "--port", "0"],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=env)
    out = []
    try:
        assert proc.stdout is not None
        for line in proc.stdout:
            out.append(line)
            if "is running" in line:
                break
    except BaseException:
        proc.kill()
        proc.wait(timeout=10)
        raise
    return proc, out


def _serve_until_saved(scene: Path, session: Path, tmp: Path) -> str:
    """Run `serve` on a scene file until its session file holds the current state, then SIGKILL it."""
    import signal
    import time

    before = session.stat().st_mtime_ns if session.exists() else None
    proc, out = _start_serve([str(scene), "--session", str(session)], tmp)
    try:
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline and (not session.exists() or session.stat().st_mtime_ns == before):
            if before is not None:
                break  # a continued session is written only when something changes
            time.sleep(0.1)
        time.sleep(0.8)
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=10)
    return "".join(out)


@pytest.mark.slow
def test_a_killed_server_restarts_with_every_phase_intact(tmp_path: Path, memory: DetailsMemory) -> None:
    from cepb_annotate.formats.inputs import read_input
    from cepb_annotate.formats.scene_file import read_scene_file, scene_file_to_bytes
    from cepb_annotate.session.session import Session

    here = tmp_path / "work"
    shutil.copytree(sample("vision_subset1"), here / "vision_subset1")
    shutil.copy(sample("subset1_scene.jpg"), here / "subset1_scene.jpg")
    combined = Session(read_scene_file(sample("sequential_subset1.json").read_bytes()), catalog=CATALOG)
    for name in ("vision_subset1.json", "picking_subset1.json"):
        combined.import_result(read_input(sample(name).read_bytes(), name=name, catalog=CATALOG))
    scene_path = here / "all_phases.json"
    scene_path.write_bytes(scene_file_to_bytes(combined.scene_file))
    scene = read_scene_file(scene_path.read_bytes())
    assert scene.vision_trials and scene.picking_trials and scene.runs[0].sequence and scene.configurations.names

    session_path = tmp_path / "all.session.json"
    first = _serve_until_saved(scene_path, session_path, tmp_path)
    assert "warning" not in first, first
    again = _serve_until_saved(scene_path, session_path, tmp_path)
    assert "Continuing" in again, again
    restored = Session.restore(session_path, catalog=CATALOG)
    assert restored.scene_file.phase_trials == scene.phase_trials
    assert restored.scene_file.configurations == scene.configurations
    assert restored.scene_file.runs == scene.runs
    views = [v for t in scene.vision_trials for v in t.views]
    assert all(restored.photo(v.image.id) == (here / v.image.file_name).read_bytes() for v in views)


@pytest.mark.slow
def test_sigterm_stops_the_server_as_ctrl_c_does_with_a_last_save(tmp_path: Path) -> None:
    """``kill`` (or a service manager stopping it) is an orderly stop: the server says it
    stops, saves, and exits 0, rather than dying halfway through an edit."""
    import signal

    session = tmp_path / "s.session.json"
    proc, out = _start_serve(["--session", str(session)], tmp_path)
    try:
        proc.send_signal(signal.SIGTERM)
        rest, _ = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(timeout=10)
    text = "".join(out) + rest
    assert proc.returncode == 0, text
    assert "Stopping..." in text and f"Saved {session}" in text, text
    assert session.exists()
