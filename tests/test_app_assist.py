"""The app's Assist mode without a browser: fake clicks on a real (headless) viser server,
on a constructed photo (tests/assist_scenes.py) whose truth is known."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from assist_scenes import FLOOR_MM, HEIGHT, WIDTH, Placed, deepest, iou, render
from cepb_annotate.core.catalog import load_catalog
from cepb_annotate.core.model import Image, Run, SceneFile
from cepb_annotate.core.outlines import outline_to_geometry
from cepb_annotate.formats.images import encode_png
from cepb_annotate.view import text as app_text
from test_app import Click, _second_tab, running_app, tab, wait_until

CATALOG = load_catalog()
BOX = Placed(1, "flat", (150, 120), 20, FLOOR_MM, (200, 40, 40))
"""The cracker box on the floor (the photo's camera is the app's default for 320 x 240)."""


@pytest.fixture
def app() -> Any:
    from cepb_annotate.session.session import Session

    photo, _ = render([BOX])
    run = Run(Image(1, "box.png", WIDTH, HEIGHT), subset=1)
    session = Session(SceneFile(runs=(run,)), catalog=CATALOG, photos={1: encode_png(photo)})
    with running_app(session) as a:
        yield a


def click(app: Any, x: float, y: float, handler: str = "on_click", client: Any = None) -> None:
    client = client if client is not None else app.fake
    cam = np.asarray(client.camera.position)
    target = app.drawer.frame.to_world([(x, y)])[0]
    app.guard(getattr(app.pointer, handler))(Click(tuple(cam), tuple(target - cam), client))


def key(app: Any, name: str, client: Any = None) -> None:
    """Press a key in a tab (default: ``app.fake``'s): run the command registered for it, as
    the browser's hotkey does."""
    fn = {"Enter": app._enter, "Escape": app._escape, "A": lambda e: app.assist.switch(app._tab(e)),
          "P": app._p_key, "T": lambda e: app.assist.turn(app._tab(e)),
          "B": lambda e: app.assist.mark_floor(app._tab(e))}[name]
    app.guard(fn)(Click((0, 0, 1), (0, 0, -1), client if client is not None else app.fake))


def proposal(app: Any, client: Any = None) -> Any:
    """The assist's proposal a tab shows (its details; None: none)."""
    with app.lock:
        return app.assist.live(tab(app, client))


def drawn(app: Any, part: str, client: Any = None) -> Any:
    """A tab's own assist node as last drawn: ``proposal`` or ``floor`` (the floor being marked)."""
    app._draw_scene_later()  # the scene is drawn from a timer: draw it now
    with app.lock:
        return getattr(tab(app, client).drawer, f"_{part}").node


def test_one_click_proposes_enter_accepts_as_one_undo_step(app: Any) -> None:
    s = app.session
    key(app, "A")
    assert tab(app).widgets.assist.value is True
    tab(app).choose(app_text.choice_label(app._choices, 1))
    click(app, *deepest(BOX.geometry))
    (inst,) = s.run.instances
    assert inst.catalog_id == 1 and iou(outline_to_geometry(inst.outline), BOX.geometry) >= 0.9
    status = tab(app).widgets.assist_status.content
    assert "Proposal" in status and "Enter" in status
    assert inst.uid in s.fractions  # the numbers include it while it is proposed
    assert drawn(app, "proposal") is not None  # drawn in the proposal's style
    # P shows another pose, T turns it; still one object.
    before = inst.outline
    key(app, "P")
    assert s.run.instances[0].outline != before and len(s.run.instances) == 1
    fits = len(proposal(app).made.candidates)
    assert f"(fit 2 of {fits}, chosen with P / T)" in tab(app).widgets.assist_status.content  # a second fit may be the same pose
    key(app, "T")
    key(app, "P")
    key(app, "P")  # back to the first pose (three poses), turned back
    key(app, "Enter")
    assert proposal(app) is None and drawn(app, "proposal") is None and s.draft_object is None
    assert len(s.run.instances) == 1
    s.undo()  # the proposal and all its changes were one step
    assert s.run.instances == () and "assisted" not in (s.history_labels["undo"] or "")


def test_escape_discards_and_plain_clicks_still_draw_without_the_mode(app: Any) -> None:
    s = app.session
    key(app, "A")
    tab(app).choose(app_text.choice_label(app._choices, 1))
    click(app, *deepest(BOX.geometry))
    assert len(s.run.instances) == 1
    key(app, "Escape")
    assert s.run.instances == () and proposal(app) is None
    assert "undo" not in s.history_labels or s.history_labels["undo"] is None  # nothing left behind
    key(app, "A")  # off: a click adds an outline point again
    tab(app).choose(app_text.choice_label(app._choices, 1))
    click(app, 30, 30)
    assert s.draft == ((30.0, 30.0),) or np.allclose(s.draft, [(30, 30)], atol=1e-6)


def test_a_second_click_refines_and_a_click_off_the_photo_object_says_why(app: Any) -> None:
    s = app.session
    key(app, "A")
    tab(app).choose(app_text.choice_label(app._choices, 1))
    x, y = deepest(BOX.geometry)
    click(app, x, y)
    click(app, x - 25, y + 10)  # a second point on the object refines the same proposal
    assert len(s.run.instances) == 1 and len(proposal(app).clicks) == 2
    assert iou(outline_to_geometry(s.run.instances[0].outline), BOX.geometry) >= 0.9
    key(app, "Enter")
    assert s.history_labels["undo"] is not None and len(s.run.instances) == 1


def test_the_trials_depth_image_is_used_when_the_app_has_one(app: Any) -> None:
    _, depth = render([BOX])
    app.order.depths[1] = depth  # as found beside the input, or uploaded in the Depth tab
    key(app, "A")
    tab(app).choose(app_text.choice_label(app._choices, 1))
    click(app, *deepest(BOX.geometry))
    proposed = proposal(app).proposal
    assert not any("no depth image" in w for w in proposed.warnings)
    assert proposed.px_per_mm == pytest.approx(227.5 / FLOOR_MM, rel=0.03)
    assert iou(outline_to_geometry(app.session.run.instances[0].outline), BOX.geometry) >= 0.93


def test_enter_on_a_proposal_clears_the_object_filter_for_the_next_object(app: Any) -> None:
    from cepb_annotate.app.panels import set_value

    s = app.session
    key(app, "A")
    own = tab(app)
    set_value(own.widgets.find, "cracker")  # typed in Find object: one match, chosen
    own.filter_objects("cracker", choose=True)
    assert s.draft_object == 1 and len(own.widgets.object.options) == 2
    click(app, *deepest(BOX.geometry))
    key(app, "Enter")
    assert len(s.run.instances) == 1 and proposal(app) is None
    # The filter is empty and the list whole again: the next object can be typed at once.
    assert own.widgets.find.value == ""
    assert len(own.widgets.object.options) > 10
    own.filter_objects("#4", choose=True)
    assert s.draft_object == 4


def _box_floor() -> list[tuple[float, float]]:
    """Box 42's inner floor (390 x 280 mm) 600 mm from the app's default camera for 320 x 240."""
    a, b = 390 * 227.5 / FLOOR_MM / 2, 280 * 227.5 / FLOOR_MM / 2
    return [(160 - a, 120 - b), (160 + a, 120 - b), (160 + a, 120 + b), (160 - a, 120 + b)]


def test_the_floor_corners_are_marked_kept_drawn_undone_and_give_the_scale(app: Any) -> None:
    from cepb_annotate.app.panels import FLOOR_LABEL, FLOOR_MARKED

    s = app.session
    assert app.panels.floor.label == FLOOR_LABEL
    key(app, "B")
    assert "corner 1 of 4" in tab(app).widgets.assist_status.content
    corners = _box_floor()
    for x, y in corners[:3]:
        click(app, x, y)
    assert "corner 4 of 4" in tab(app).widgets.assist_status.content and s.run.floor_corners is None
    assert drawn(app, "floor") is not None  # the corners so far are shown, in the tab that marks them
    click(app, *corners[3])
    assert s.run.floor_corners is not None
    assert np.allclose(s.run.floor_corners, corners, atol=0.05)
    assert tab(app).cursor.floor is None and s.history_labels["undo"] == "floor corners"
    assert drawn(app, "floor") is None and app.drawer._floor.node is not None  # the trial's floor, shared
    # The fourth corner is confirmed: a notice in the tab, and the floor's row in the panel says so.
    assert app.fake.notes[-1][0] == "Box floor marked" and "Z undoes" in app.fake.notes[-1][1]
    assert app.panels.floor.label == FLOOR_MARKED
    # A proposal without depth takes its scale from the floor.
    key(app, "A")
    tab(app).choose(app_text.choice_label(app._choices, 1))
    click(app, *deepest(BOX.geometry))
    proposed = proposal(app).proposal
    assert proposed.scale_source == "floor" and not any("estimated" in w for w in proposed.warnings)
    assert iou(outline_to_geometry(s.run.instances[0].outline), BOX.geometry) >= 0.9
    key(app, "Enter")
    s.undo()  # the proposal
    app.guard(app._undo)(app.fake)  # the corners: one step (Z)
    assert s.run.floor_corners is None and app.panels.floor.label == FLOOR_LABEL
    app._draw_scene_later()
    with app.lock:
        assert app.drawer._floor.node is None


def test_marking_the_floor_is_stopped_by_escape_and_bad_corners_are_refused(app: Any) -> None:
    s = app.session
    key(app, "B")
    click(app, 40, 40)
    key(app, "Escape")
    assert tab(app).cursor.floor is None and s.run.floor_corners is None
    click(app, 50, 50)  # an ordinary click again (no outline started, says how to start)
    assert tab(app).cursor.floor is None
    key(app, "B")
    for x, y in ((10, 10), (200, 10), (290, 100), (100, 100)):  # no rectangle looks so
        click(app, x, y)
    assert s.run.floor_corners is None and tab(app).cursor.floor is None
    assert app.fake.notes[-1][0] == "Not possible"


# --- two tabs: the proposal, its keys and the floor marking are the tab's own ----------------


def _other(app: Any) -> Any:
    return _second_tab(app)


def test_a_proposal_shows_and_is_kept_only_in_the_tab_that_made_it(app: Any) -> None:
    s, other = app.session, _other(app)
    a, b = tab(app), tab(app, other)
    key(app, "A")
    assert a.widgets.assist.value is True and b.widgets.assist.value is False  # the mode is the tab's
    a.choose(app_text.choice_label(app._choices, 1))
    click(app, *deepest(BOX.geometry))
    (inst,) = s.run.instances
    assert proposal(app) is not None and proposal(app, other) is None
    assert "Proposal" in a.widgets.assist_status.content and "Proposal" not in b.widgets.assist_status.content
    assert drawn(app, "proposal") is not None and drawn(app, "proposal", other) is None
    assert b.widgets.marker.content == ""  # B selected nothing
    assert f"data-uid='{inst.uid}'" in app.panels.objects_table.content  # counted, and listed for both
    # B's Enter, Esc and P do nothing to A's proposal (B has no outline, no selection: each says so).
    for name in ("Enter", "Escape", "P"):
        key(app, name, other)
    assert [title for title, _ in other.notes] == ["Not possible"] * 3
    assert proposal(app) is not None and s.run.instance(inst.uid).outline == inst.outline
    # A click in B (Assist off there) selects the proposed object as any other: it does not refine it.
    click(app, *deepest(BOX.geometry), client=other)
    assert b.cursor.selected == inst.uid and len(proposal(app).clicks) == 1
    key(app, "Enter")  # A keeps it: an ordinary object for both, one undo step
    assert proposal(app) is None and drawn(app, "proposal") is None
    assert len(s.run.instances) == 1
    app.guard(lambda e: app._undo(e.client))(Click((0, 0, 1), (0, 0, -1), other))  # Z in B
    assert s.run.instances == ()


def test_escape_after_another_tabs_edit_deletes_the_proposal_and_keeps_that_edit(app: Any) -> None:
    s, other = app.session, _other(app)
    a, b = tab(app), tab(app, other)
    key(app, "A")
    a.choose(app_text.choice_label(app._choices, 1))
    click(app, *deepest(BOX.geometry))
    app.guard(lambda e: (b.choose(app_text.choice_label(app._choices, 4)), b.add_hidden()))(
        Click((0, 0, 1), (0, 0, -1), other))  # B adds a hidden sugar box meanwhile
    assert len(s.run.instances) == 2
    key(app, "Escape")  # A's proposal goes; B's object (a later edit) stays
    assert [i.catalog_id for i in s.run.instances] == [4] and proposal(app) is None
    assert s.history_labels["undo"] is not None and "delete" in s.history_labels["undo"]


def test_a_proposal_ends_when_another_tab_shows_another_trial_and_its_object_stays(app: Any) -> None:
    from cepb_annotate.app import files as app_files

    s, other = app.session, _other(app)
    a = tab(app)
    key(app, "A")
    a.choose(app_text.choice_label(app._choices, 1))
    click(app, *deepest(BOX.geometry))
    uid = s.run.instances[0].uid
    app_files.open_example(app, Click((0, 0, 1), (0, 0, -1), other))  # B: a new trial, shown to every tab
    app.guard(lambda e: app.session.switch_run(0))(Click((0, 0, 1), (0, 0, -1), other))
    assert proposal(app) is None and a.cursor.proposal is None  # dropped with the trial A left
    assert [i.uid for i in s.run.instances] == [uid]  # the outline is kept, an ordinary object


def test_marking_the_floor_in_one_tab_leaves_the_other_tab_clicking_as_before(app: Any) -> None:
    s, other = app.session, _other(app)
    a, b = tab(app), tab(app, other)
    key(app, "B")
    corners = _box_floor()
    for x, y in corners[:2]:
        click(app, x, y)
    assert "corner 3 of 4" in a.widgets.assist_status.content and b.widgets.assist_status.content == ""
    assert drawn(app, "floor") is not None and drawn(app, "floor", other) is None
    # B outlines as usual: its clicks are outline points, not corners of A's floor.
    app.guard(lambda e: b.choose(app_text.choice_label(app._choices, 4)))(Click((0, 0, 1), (0, 0, -1), other))
    click(app, 30, 30, client=other)
    assert b.cursor.draft == ((30.0, 30.0),) and a.cursor.floor is not None and len(a.cursor.floor) == 2
    key(app, "Escape", other)  # B's Escape cancels B's outline, not A's marking
    assert b.cursor.draft is None and len(a.cursor.floor) == 2
    for x, y in corners[2:]:
        click(app, x, y)
    assert s.run.floor_corners is not None and a.cursor.floor is None  # kept with the trial: shared
    app._draw_scene_later()
    with app.lock:
        assert app.drawer._floor.node is not None


def test_the_tabs_status_line_says_what_a_click_does_while_marking_and_proposing(app: Any) -> None:
    """The line at the top says what the next click does: a corner while the floor is
    marked, a proposal with Assist on, a refinement (and the keys) while a proposal is on
    show; only in that tab."""
    other = _second_tab(app)
    a, b = tab(app), tab(app, other)
    key(app, "B")
    click(app, 40, 40)
    assert "corner 2 of 4" in a.widgets.status.content and "floor" not in b.widgets.status.content
    key(app, "Escape")
    key(app, "A")
    app.guard(lambda e: a.choose(app_text.choice_label(app._choices, 1)))(Click((0, 0, 1), (0, 0, -1), app.fake))
    assert "click the **Cheez-it Cracker box** on the photo" in a.widgets.status.content  # not "3 more points"
    click(app, *deepest(BOX.geometry))
    assert "Proposed outline of **Cheez-it Cracker box**" in a.widgets.status.content
    assert "Proposed" not in b.widgets.status.content
    key(app, "Enter")
    assert "Proposed" not in a.widgets.status.content and "Selected **Cheez-it" in a.widgets.status.content


def test_after_escape_a_click_with_assist_on_selects_as_the_status_line_says(app: Any) -> None:
    """Esc cancels the chosen object's (empty) outline: a click then selects what it hits,
    as the status line says, rather than proposing the object chosen before."""
    s = app.session
    key(app, "A")
    app.guard(lambda e: tab(app).choose(app_text.choice_label(app._choices, 1)))(Click((0, 0, 1), (0, 0, -1), app.fake))
    click(app, *deepest(BOX.geometry))
    key(app, "Enter")
    (inst,) = s.run.instances
    app.guard(lambda e: tab(app).choose(app_text.choice_label(app._choices, 4)))(Click((0, 0, 1), (0, 0, -1), app.fake))
    key(app, "Escape")  # the sugar box's outline is not started after all
    assert "Assist:" not in tab(app).widgets.status.content
    click(app, *deepest(BOX.geometry))
    assert len(s.run.instances) == 1 and proposal(app) is None and s.selected == inst.uid


def test_a_closed_tabs_proposal_stays_as_an_ordinary_object(app: Any) -> None:
    """The tab that showed a proposal closes (or reloads): the outline is kept, never lost,
    and the tab that opens next (given the closed tab's editing state) shows no proposal."""
    s = app.session
    key(app, "A")
    app.guard(lambda e: tab(app).choose(app_text.choice_label(app._choices, 1)))(Click((0, 0, 1), (0, 0, -1), app.fake))
    click(app, *deepest(BOX.geometry))
    (inst,) = s.run.instances
    app._disconnected(app.fake)
    reopened = _second_tab(app)
    assert proposal(app, reopened) is None and tab(app, reopened).cursor.selected == inst.uid
    assert [i.uid for i in s.run.instances] == [inst.uid]
    key(app, "Escape", reopened)  # nothing to discard there: the object stays
    assert [i.uid for i in s.run.instances] == [inst.uid]


def test_the_clicks_of_the_proposal_on_show_are_marked_a_plus_on_it_a_cross_off_it(app: Any) -> None:
    from cepb_annotate.app.draw import CLICK_COLOR, NEGATIVE_COLOR, click_marks

    key(app, "A")
    tab(app).choose(app_text.choice_label(app._choices, 1))
    assert drawn(app, "clicks") is None
    x, y = deepest(BOX.geometry)
    click(app, x, y)
    assert drawn(app, "clicks") is not None and drawn(app, "clicks_edge") is not None
    version = app.session.version
    click(app, 5, 5, handler="on_shift_click")  # the floor's corner: not the object
    assert proposal(app).clicks == [(pytest.approx(x, abs=0.5), pytest.approx(y, abs=0.5))]
    assert len(proposal(app).negatives) == 1
    # The outline stayed as it was, and the cross is drawn all the same (by the app's own timer).
    assert app.session.version == version
    wait_until(app.lock, lambda: tab(app).drawer._clicks.key is not None and len(tab(app).drawer._clicks.key[1]) == 1)
    # The marks: a plus (a level and an upright stroke) at the click, a cross at the shift-click.
    f = app.drawer.frame
    segs, colors = click_marks(f, [(x, y)], [(5.0, 5.0)])
    assert segs.shape == (4, 2, 3) and colors.shape == (4, 2, 3)
    assert [tuple(c[0]) for c in colors] == [CLICK_COLOR, CLICK_COLOR, NEGATIVE_COLOR, NEGATIVE_COLOR]
    world = f.to_world([(x, y), (5.0, 5.0)])
    assert np.allclose(segs[:2].mean(axis=1)[:, :2], world[0][:2]) and np.allclose(segs[2:].mean(axis=1)[:, :2], world[1][:2])
    assert np.isclose(segs[0, 0, 1], segs[0, 1, 1]) and np.isclose(segs[1, 0, 0], segs[1, 1, 0])  # level, upright
    assert not np.isclose(segs[2, 0, 0], segs[2, 1, 0]) and not np.isclose(segs[2, 0, 1], segs[2, 1, 1])  # slanted
    key(app, "Escape")
    assert drawn(app, "clicks") is None and drawn(app, "clicks_edge") is None


def test_a_pose_chosen_with_p_or_t_is_said_as_chosen_with_what_the_proposal_said_as_made(app: Any) -> None:
    import dataclasses

    from cepb_annotate.app.assist import Pending
    from cepb_annotate.assist.propose import Proposal

    made = Proposal((), (), None, True, 0.44, 0.30, 0.7, ("no silhouette fits the visible region",),
                    scale_source="floor")
    shown = dataclasses.replace(made, pose="flat", visible_only=False, agreement=0.38)
    p = Pending("7", ("assist", 1), 1, 6, [(1.0, 1.0)], [], shown, turns=1, made=made)
    said = app.assist._said(p)
    first = said.split("\n\n")[0]
    assert "pose **flat**, turned 90° (chosen with P / T), agreement 0.38" in first  # one fit: no "fit 1 of 1"
    assert "the scale from the box's floor corners" not in first  # the proposal was made visible-only
    assert "As proposed (visible part only, confidence 0.30):" in said
    assert "- no silhouette fits" in said  # said as the proposal's, not as the pose shown
    as_made = app.assist._said(dataclasses.replace(p, proposal=dataclasses.replace(made, visible_only=False,
                                                                                   pose="flat"), made=None, turns=0))
    assert "pose **flat**, confidence 0.30; the scale from the box's floor corners" in as_made
    assert "As proposed" not in as_made


def test_p_with_one_pose_fitted_says_so() -> None:
    from cepb_annotate.session.session import Session

    banana = Placed(8, "flat", (160, 120), 30, FLOOR_MM, (230, 200, 40))  # the banana rests one way only
    photo, _ = render([banana])
    run = Run(Image(1, "banana.png", WIDTH, HEIGHT), subset=1)
    with running_app(Session(SceneFile(runs=(run,)), catalog=CATALOG, photos={1: encode_png(photo)})) as app:
        key(app, "A")
        tab(app).choose(app_text.choice_label(app._choices, 8))
        click(app, *deepest(banana.geometry))
        shown = app.session.run.instances[0].outline
        assert not proposal(app).proposal.visible_only and len(proposal(app).proposal.candidates) == 1
        key(app, "P")
        assert app.fake.notes[-1] == ("Not possible", "the Plastic banana has one pose fitted here: T turns it")
        assert app.session.run.instances[0].outline == shown
        key(app, "T")  # a turn still works
        assert app.session.run.instances[0].outline != shown


def test_choosing_another_object_keeps_the_proposal_and_the_next_click_proposes_that_object(app: Any) -> None:
    s = app.session
    key(app, "A")
    tab(app).choose(app_text.choice_label(app._choices, 1))
    click(app, *deepest(BOX.geometry))
    (proposed,) = s.run.instances
    tab(app).choose(app_text.choice_label(app._choices, 10))  # the Mug, from the list or its picture
    assert proposal(app) is None and [i.uid for i in s.run.instances] == [proposed.uid]
    assert s.run.instances[0].outline == proposed.outline  # kept as it was shown
    assert s.history_labels["undo"] == f"assisted outline of {CATALOG.get(1).name}"
    assert app.fake.notes[-1] == (f"Kept the proposal of {CATALOG.get(1).name}",
                                  "Choosing another object keeps the proposal on show, as Enter does (Z undoes it).")
    assert s.draft_object == 10 and s.draft == ()
    # The next click is the Mug's proposal (a second object), not a refinement of the box's.
    click(app, 40, 40)
    assert proposal(app).catalog_id == 10 and proposal(app).uid != proposed.uid and len(s.run.instances) == 2
    assert s.run.instance(proposed.uid).outline == proposed.outline


def test_without_depth_or_corners_the_box_found_in_the_photo_gives_the_scale() -> None:
    """A photo showing the clear box (its rim, walls and floor, test_assist_boxfind's
    construction): with neither a depth image nor marked corners, the proposal's scale is
    the floor found in the photo, and the panel says so."""
    from cepb_annotate.session.session import Session
    from test_assist_boxfind import BOX_42, CAMERA, FACING, H, W, _photo

    photo, placed = _photo(BOX_42, FACING, np.array([0.0, 0.0, 600.0]))
    run = Run(Image(1, "box.png", W, H), subset=1)
    session = Session(SceneFile(runs=(run,)), catalog=CATALOG, photos={1: encode_png(photo)})
    from cepb_annotate.assist.camera import silhouette

    cid, placement = placed[0]
    truth = silhouette(CAMERA, placement)
    with running_app(session) as app:
        key(app, "A")
        tab(app).choose(app_text.choice_label(app._choices, cid))
        click(app, *deepest_of(truth, W, H))
        p = proposal(app)
        assert p.proposal.scale_source == "box"
        assert p.proposal.px_per_mm == pytest.approx(CAMERA.fx / 600.0, rel=0.06)
        assert iou(outline_to_geometry(app.session.run.instances[0].outline), truth) >= 0.9
        with app.lock:
            said = app.assist._said(p)
        assert "the scale from the box's rim and floor found in the photo" in said


def deepest_of(geom: Any, width: int, height: int) -> tuple[float, float]:
    """The point of a region farthest from its edge, on a photo of this size."""
    import cv2

    from assist_scenes import fill

    mask = np.zeros((height, width), np.uint8)
    fill(mask, geom, 1)
    d = cv2.distanceTransform(np.pad(mask, 1), cv2.DIST_L2, 5)[1:-1, 1:-1]
    i, j = np.unravel_index(int(np.argmax(d)), d.shape)
    return float(j) + 0.5, float(i) + 0.5


def test_the_box_found_in_a_photo_is_looked_for_again_when_the_trial_is_given_another_photo() -> None:
    """The floor found is kept per photo (found once), and a photo given again under the
    same image id (a trial's photo replaced) is searched again, not read from the first."""
    from cepb_annotate.session.session import Session
    from test_assist_boxfind import BOX_42, FACING, H, W, _photo

    photo, _ = _photo(BOX_42, FACING, np.array([0.0, 0.0, 600.0]))
    run = Run(Image(1, "box.png", W, H), subset=1)
    session = Session(SceneFile(runs=(run,)), catalog=CATALOG, photos={1: encode_png(photo)})
    blank = np.full_like(photo, 128)
    with running_app(session) as app, app.lock:
        found = app.assist._found_floor(app.session.run, 1, photo)
        assert found is not None and found.found
        assert app.assist._found_floor(app.session.run, 1, photo) is found  # kept, not searched again
        app.session.set_photo(1, encode_png(blank))
        assert app.assist._found_floor(app.session.run, 1, blank) is None
