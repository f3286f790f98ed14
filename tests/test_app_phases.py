"""The Phases tab: each phase's score, maximum and timed score, as `score` gives them."""

from __future__ import annotations

from pathlib import Path

from cepb_annotate.core.catalog import load_catalog
from cepb_annotate.core.scoring import score_scene_file
from cepb_annotate.formats.inputs import read_input
from cepb_annotate.formats.scene_file import read_scene_file
from cepb_annotate.session.session import Session
from cepb_annotate.view.phases import EMPTY, phase_groups, phases_html

CATALOG = load_catalog()
SAMPLES = Path(__file__).resolve().parent.parent / "samples"


def _all_phases() -> Session:
    s = Session(read_scene_file((SAMPLES / "sequential_subset1.json").read_bytes()), catalog=CATALOG)
    for name in ("vision_subset1.json", "picking_subset1.json", "unknown_picking.json", "unknown_clutter_subset2.json"):
        s.import_result(read_input((SAMPLES / name).read_bytes(), name=name, catalog=CATALOG))
    return s


def test_every_phase_of_the_file_has_its_row_with_the_numbers_score_prints() -> None:
    s = _all_phases()
    groups = phase_groups(s, CATALOG)
    expected = score_scene_file(s.scene_file, CATALOG).phases
    assert [(g.title, g.mean_score, g.mean_max_score, g.mean_timed_score, g.category) for g in groups] == [
        (g.title, g.mean_score, g.mean_max_score, g.mean_timed_score, g.category) for g in expected]
    assert {g.phase for g in groups} == {"vision", "picking", "unknown_picking", "unknown_clutter", "sequential"}
    table = phases_html(groups)
    for g in groups:
        assert g.title in table
        if g.mean_score is not None:
            assert f"{g.mean_score:.3f}" in table


def test_a_scene_without_trials_says_so() -> None:
    assert phases_html(()) == EMPTY


def test_the_tab_scores_the_phase_trials_again_only_when_they_change(monkeypatch) -> None:
    import viser

    from cepb_annotate.app import phases as app_phases

    s = _all_phases()
    calls = []
    real = app_phases.score_phases
    monkeypatch.setattr(app_phases, "score_phases", lambda *a: calls.append(1) or real(*a))
    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    try:
        panel = app_phases.PhasesPanel(server.gui)
        panel.show(s, CATALOG)
        first = panel.table.content
        s.set_elapsed(500.0)  # a final-test trial changed: its row changes, the phase trials are not scored again
        panel.show(s, CATALOG)
        assert len(calls) == 1 and panel.table.content != first
        assert panel.table.content == phases_html(phase_groups(s, CATALOG))
    finally:
        server.stop()
