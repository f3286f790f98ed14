"""Stage 3 in the app: the pick sequence typed or imported, the placing order recorded,
overrides with their reasons; each edit one undo step, the outcomes checked as `score` does."""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest

from cepb_annotate.core.catalog import load_catalog
from cepb_annotate.core.editing import EditError
from cepb_annotate.core.model import Image, Instance, Run, SceneFile
from cepb_annotate.core.scoring import score_run
from cepb_annotate.formats.scene_file import read_scene_file
from cepb_annotate.session.session import Session
from cepb_annotate.view.sequence import sequence_html
from test_app import Click, running_app, tab

CATALOG = load_catalog()
SAMPLES = Path(__file__).resolve().parent.parent / "samples"


def _session() -> Session:
    """Three objects, outlined apart: the box (1), the mustard (2), the soup can (3); all placed."""
    objects = [Instance(str(i), CATALOG.get(i).name, ((((10.0 * i, 0.0), (10.0 * i + 5, 0.0), (10.0 * i + 5, 5.0)),),),
                        depth=i, catalog_id=i) for i in (1, 2, 3)]
    run = Run(Image(1, "t.jpg", 60, 20), tuple(objects), subset=1, stage="sequential",
              outcomes={"1": "placed", "2": "placed", "3": "placed"})
    return Session(SceneFile(runs=(run,)), catalog=CATALOG)


def test_the_sequence_is_typed_by_names_aliases_and_ids_and_a_typo_is_located() -> None:
    s = _session()
    s.sequence.set_sequence("Cheez-it Cracker box; #2, 3")
    assert s.run.sequence == (1, 2, 3) and s.history_labels["undo"] == "pick sequence"
    with pytest.raises(EditError, match=r"object 2 \('mustart'\).*did you mean"):
        s.sequence.set_sequence("1, mustart")
    with pytest.raises(EditError, match="object 3: Cheez-it Cracker box is already number 1"):
        s.sequence.set_sequence("1, 2, 1")
    assert s.run.sequence == (1, 2, 3)
    s.sequence.set_sequence("")
    assert s.run.sequence is None


def test_placed_out_of_order_is_sequence_not_respected_unless_overridden_with_its_reason() -> None:
    s = _session()
    s.sequence.set_sequence([1, 2, 3])
    for uid in ("1", "3", "2"):  # the soup can before the mustard
        s.sequence.place_next(uid)
    assert s.run.placed_order == ("1", "3", "2") and s.history_labels["undo"].startswith("French")
    by_uid = {o.uid: o for o in s.report.objects}
    assert by_uid["3"].outcome == "sequence_not_respected" and by_uid["3"].recorded_outcome == "placed"
    assert "out of order" in sequence_html(s.run, s.report)
    s.sequence.set_override("3", "  the mustard was   out of reach ")
    assert s.run.sequence_overrides == {"3": "the mustard was out of reach"}
    by_uid = {o.uid: o for o in s.report.objects}
    assert by_uid["3"].outcome == "placed" and by_uid["3"].override == "the mustard was out of reach"
    assert "kept: the mustard was out of reach" in sequence_html(s.run, s.report)
    assert s.report.score == score_run(s.run, CATALOG).score  # the numbers score prints
    s.sequence.set_sequence([1, 3, 2])  # now the soup can was in order: its override changes nothing
    assert "in order (its override changes nothing)" in sequence_html(s.run, s.report)
    s.undo()
    s.sequence.set_override("3", "")
    assert s.run.sequence_overrides == {}
    s.undo()
    assert s.run.sequence_overrides == {"3": "the mustard was out of reach"}


def test_the_placing_order_as_the_sequence_and_taking_one_out() -> None:
    s = _session()
    with pytest.raises(EditError, match="record the pick sequence first"):
        s.sequence.order_as_sequence()
    s.sequence.set_sequence("3, 1, 2")
    s.sequence.order_as_sequence()
    assert s.run.placed_order == ("3", "1", "2")
    s.sequence.unplace("1")
    assert s.run.placed_order == ("3", "2") and s.history_labels["undo"].startswith("Cheez-it")
    with pytest.raises(EditError, match="is not in the placing order"):
        s.sequence.unplace("1")
    # An object placed next is placed, whatever it was recorded as.
    s.set_outcome("1", "dropped")
    s.sequence.place_next("1")
    assert s.run.outcomes["1"] == "placed" and s.run.placed_order == ("3", "2", "1")


@pytest.fixture
def app() -> Any:

    scene = read_scene_file((SAMPLES / "sequential_subset1.json").read_bytes())
    with running_app(Session(scene, catalog=CATALOG), camera_z=5.0) as a:
        yield a


def test_the_run_tab_shows_the_samples_check_and_imports_a_list(app: Any) -> None:
    w = app.sequence.w
    assert w.sequence.value.startswith("Foam Brick, Cheez-it Cracker box, Plastic banana")
    assert "out of order</b>: counts as sequence not respected" in w.check.content
    assert "kept: the meat can was out of reach" in w.check.content

    @dataclass
    class Upload:
        name: str
        content: bytes

    event = Click((0, 0, 1), (0, 0, -1), app.fake)
    app.guard(lambda e: app.sequence._import(e.client, Upload("seq.yaml", b"1: [3, 1, 8, 5]\n2: [11]\n")))(event)
    assert app.session.run.sequence == (3, 1, 8, 5)
    assert app.fake.notes[-1] == ("Pick sequence imported", "4 objects, from seq.yaml")
    assert w.sequence.value.startswith("Tomato Soup can, Cheez-it Cracker box")
    app.guard(lambda e: app.sequence._import(e.client, Upload("seq.yaml", b"2: [11]\n")))(event)
    assert app.fake.notes[-1] == ("Not possible", "seq.yaml has no pick sequence for subset 1")


def test_the_override_typed_goes_to_the_object_selected_when_it_was_typed(app: Any) -> None:
    own = tab(app)
    w = own.widgets.sequence  # the tab's own: it acts on the tab's selection
    event = Click((0, 0, 1), (0, 0, -1), app.fake)
    with app.lock:
        app.session.select("8")  # the soup can, placed out of order
        app.refresh()
    assert not w.override.disabled and w.override.value == ""
    w.override.value = "the banana had rolled under the box"
    own.type_override(event)
    with app.lock:
        app.session.select("3")  # selected after the typing: the override stays the soup can's
    deadline = time.monotonic() + 5
    while time.monotonic() < deadline and "8" not in app.session.run.sequence_overrides:
        time.sleep(0.05)
    with app.lock:
        assert app.session.run.sequence_overrides["8"] == "the banana had rolled under the box"
        assert "kept: the banana had rolled under the box" in app.sequence.w.check.content
    with app.lock:  # a button press without a selection is refused
        app.session.select(None)
        app.refresh()
    assert w.place_next.disabled
    app.guard(lambda e: own.session().sequence.place_next(own.need_selected()))(event)
    assert app.fake.notes[-1][0] == "Not possible" and "select an object first" in app.fake.notes[-1][1]
