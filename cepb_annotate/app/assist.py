"""The app's Assist mode: one click on the photo proposes the chosen object's whole outline.

:class:`AssistMode` is one part of :class:`cepb_annotate.app.shell.AnnotateApp` and sees
the shell only as an :class:`~cepb_annotate.app.host.AppHost`. Everything it does is one
tab's: the mode is the tab's **Assist** checkbox (or its **A** key), and the proposal on
show, its keys and the floor being marked belong to the tab that made them (the
tab's :class:`~cepb_annotate.session.state.Cursor` holds the proposal's uid and the
corners marked so far, dropped by the cursor's one rule when the trial changes or the
object goes; the tab holds the proposal's details, :class:`Pending`). With the mode on
and an object chosen, a click on the photo (no outline points placed yet) runs
:func:`cepb_annotate.assist.propose.propose` on the trial's photo, with every object
outlined so far taken as in front, and puts the proposal into the trial at once as the
chosen object's outline behind all others, so the numbers update in every tab; the tab
that made it draws it with a thick orange edge while it is a proposal, and marks the clicks
it was made from (other tabs see an ordinary object). The panel says where its scale came
from, and, after P or T, the pose shown as chosen beside what the proposal said as made.

* **Enter** accepts it: it stays as an ordinary outline (adding it and every change to
  it while proposed are one undo step).
* **Escape** discards it.
* More clicks refine it (shift + click: a point that is not the object).
* **P** shows the next pose's fit, **T** turns the proposal by 90 degrees.

**B** (or the Box floor corners button) marks the clear box's inner floor: the next four
clicks on the photo are its corners, kept with the trial (one undo step) and drawn in
cyan; without a depth image they give the proposals' scale and the floor's tilt
(:mod:`cepb_annotate.assist.floor`). Escape while marking stops it.

The mode is off by default: a plain click keeps adding outline points, as without the
assist. The trial's depth image, when the app has one (found beside the input or
uploaded in the Depth tab), is used; without one the scale comes from the marked floor
corners, else from the box's rim and floor found in the photo
(:func:`~cepb_annotate.assist.boxfind.find_floor`, once per photo), narrowed by the
proposals accepted before on the same photo
(:func:`~cepb_annotate.assist.propose.scale_from_accepted`), or from those alone.
"""

from __future__ import annotations

import contextlib
import html
import itertools
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING

import numpy as np
import shapely
import viser

from cepb_annotate.app.host import AppHost
from cepb_annotate.app.widgets import set_value
from cepb_annotate.assist.boxfind import find_floor
from cepb_annotate.assist.camera import default_intrinsics, silhouette
from cepb_annotate.assist.floor import FloorPlane, floor_plane
from cepb_annotate.assist.propose import Proposal, propose, scale_from_accepted
from cepb_annotate.core.errors import CepbError
from cepb_annotate.core.model import Outline, Run
from cepb_annotate.core.outlines import geometry_to_outline, polygonal
from cepb_annotate.core.shape_table import load_shape_table
from cepb_annotate.formats.images import read_photo

if TYPE_CHECKING:
    from cepb_annotate.app.tab import Tab

KEEP_VIEW_S = 4.0
"""After A, for this long the view is kept (viser moves the camera while the key is held)."""
SLOW_SECONDS = 0.5
"""The time to a proposal is shown when it took longer than this."""
KEYS = "**Enter** accepts, **Esc** discards, a click refines (shift + click: not the object), **P** next pose, **T** turn 90°"
SCALE_FROM = {
    "depth": "the scale from the depth image",
    "floor": "the scale from the box's floor corners",
    "box": "the scale from the box's rim and floor found in the photo (**B** marks the floor's corners if it is wrong)",
    "accepted": "the scale from the objects kept before on this photo",
    "estimated": "the scale estimated (no depth image, no floor corners: **B** marks them)",
}
"""Where a proposal's scale came from (:attr:`Proposal.scale_source`), as the panel says it."""


@dataclass
class Pending:
    """The details of one tab's proposal on show (the tab's cursor names its object)."""

    uid: str
    step: tuple[str, int]
    """The step id of the proposal's edits: while proposed, they make one undo step."""
    image_id: int
    catalog_id: int
    clicks: list[tuple[float, float]]
    negatives: list[tuple[float, float]]
    proposal: Proposal
    """The proposal as shown (after P or T: the pose chosen)."""
    candidate: int = 0
    turns: int = 0
    outline: Outline = field(default=())
    made: Proposal | None = None
    """The proposal as the last click made it (its pose, confidence and warnings), once P or
    T has shown another pose; None while it is shown as made."""


class AssistMode:
    """The assist's actions, each on one tab (see the module docstring); what the tabs
    share: the decoded photo, the depth images, the scales of accepted proposals per photo."""

    _steps = itertools.count(1)

    def __init__(self, app: AppHost, *, depth_of: Callable[[Run], np.ndarray | None] | None = None) -> None:
        self.app = app
        self._depth_of = depth_of
        """The trial's depth image, when the app has one (the Depth tab's, found or uploaded)."""
        self._photos: dict[int, tuple[bytes, np.ndarray]] = {}
        self._scales: dict[int, list[float]] = {}
        self._found: dict[tuple[int, int], tuple[bytes, FloorPlane | None]] = {}
        """The box's floor found in each photo (photo id, box id), with the photo's bytes it
        was found in (a photo given again under the same id is searched again); None where
        it was not found."""
        self._held: dict[int, tuple[float, np.ndarray, np.ndarray]] = {}
        self._watched: set[int] = set()

    @staticmethod
    def on(tab: Tab) -> bool:
        """Whether the tab's Assist mode is on (its checkbox)."""
        return bool(tab.widgets.assist.value)

    def switch(self, tab: Tab) -> None:
        """The A key: the tab's mode on or off."""
        set_value(tab.widgets.assist, not self.on(tab))
        tab.show(photo_problem=self.app.drawer.photo_problem)
        if isinstance(tab.client, viser.ClientHandle):
            self._keep_view(tab.client)

    def _keep_view(self, client: viser.ClientHandle) -> None:
        """viser flies the camera while A is held (W, A, S, D move it): for a moment after
        the key, every camera move the tab reports is put back to the view it had."""
        cam = client.camera
        self._held[client.client_id] = (time.monotonic() + KEEP_VIEW_S, np.array(cam.position, float),
                                        np.array(cam.look_at, float))
        if client.client_id not in self._watched:
            self._watched.add(client.client_id)
            cam.on_update(lambda camera: self._put_back(client))

    def _put_back(self, client: viser.ClientHandle) -> None:
        held = self._held.get(client.client_id)
        if held is None:
            return
        until, position, look_at = held
        cam = client.camera
        if time.monotonic() > until:
            self._held.pop(client.client_id, None)
            return
        if np.abs(np.asarray(cam.position, float) - position).max() > 1e-9:
            with contextlib.suppress(Exception):  # the tab may have closed meanwhile
                cam.position = position
                cam.look_at = look_at
                cam.up_direction = (0.0, 1.0, 0.0)

    def status(self, tab: Tab) -> str:
        """The tab's assist status line (Markdown; the session viewed by the tab)."""
        s = self.app.session
        if s.floor_marking is not None:
            return (f"**Floor corners**: click corner {len(s.floor_marking) + 1} of 4 of the box's "
                    "inner floor on the photo (in order around it; **Esc** stops).")
        pending = self.live(tab)
        if pending is not None:
            return self._said(pending)
        if not self.on(tab):
            return ""
        lines = ["**Assist on**: choose an object, then click it on the photo."]
        if s.scene_file.runs and s.vision_photo is None:
            if self._depth_of is not None and self._depth_of(s.run) is not None:
                lines.append("The trial's depth image gives the scale and the depth edges.")
            elif s.run.floor_corners is not None:
                lines.append("The box's floor is marked: without depth, the scale comes from it (**B** marks it again).")
            else:
                lines.append("Without a depth image, marking the box's floor corners (**B**) fixes the scale.")
        return "\n\n".join(lines)

    # --- the box's floor --------------------------------------------------------------

    def mark_floor(self, tab: Tab) -> None:
        """B: the next four clicks on the tab's photo are the box floor's corners."""
        if self.live(tab) is not None:
            raise CepbError("keep (Enter) or discard (Esc) the proposal first, then mark the floor")
        tab.session().mark_floor()

    @staticmethod
    def stop_marking(tab: Tab) -> bool:
        """Escape while marking: stop, nothing kept. False when not marking."""
        return tab.session().stop_marking_floor()

    @staticmethod
    def wants_floor_click(tab: Tab) -> bool:
        return tab.session().floor_marking is not None

    def floor_click(self, tab: Tab, x: float, y: float) -> None:
        """One corner; the fourth keeps them (checked first: they must be a floor the camera can see)."""
        s = tab.session()
        corners = s.add_floor_corner(x, y)
        if len(corners) < 4:
            return
        s.stop_marking_floor()
        try:
            self.floor_for(s.run, list(corners), strict=True)
        except CepbError as e:
            raise CepbError(f"{e} (press B to mark them again)") from None
        s.set_floor_corners(corners)
        self.app.notify(tab.client, "Box floor marked",
                        "The four corners are kept with the trial, drawn in cyan: without a depth image the "
                        "assist takes its scale from them. Z undoes.", color="green", seconds=6)

    def clear_floor(self) -> None:
        """The floor's corners removed from the trial (one undo step)."""
        s = self.app.session
        if s.scene_file.runs and s.vision_photo is None and s.run.floor_corners is not None:
            s.set_floor_corners(None)

    def floor_for(self, run: Run, corners: list[tuple[float, float]] | None = None, *,
                  strict: bool = False) -> FloorPlane | None:
        """The trial's floor plane from its marked corners (the box of its subset; the
        default camera); None when not marked, or (unless ``strict``) when they no longer fit."""
        marked = corners if corners is not None else run.floor_corners
        if marked is None:
            return None
        box = load_shape_table().box_for(run.subset)
        try:
            return floor_plane(list(marked), box, default_intrinsics(run.image.width, run.image.height))
        except CepbError:
            if strict:
                raise
            return None

    def _found_floor(self, run: Run, image_id: int, photo: np.ndarray) -> FloorPlane | None:
        """The box's floor found in the photo (its rim and floor, the trial's box), once per photo."""
        box = load_shape_table().box_for(run.subset)
        key = (image_id, box.catalog_id)
        data = self.app.session.photo(image_id)
        cached = self._found.get(key)
        if cached is not None and cached[0] is data:
            return cached[1]
        found = find_floor(photo, box, default_intrinsics(photo.shape[1], photo.shape[0]))
        plane = found.floor if found is not None else None
        if data is not None:
            self._found[key] = (data, plane)
        return plane

    # --- state ------------------------------------------------------------------------

    @staticmethod
    def live(tab: Tab) -> Pending | None:
        """The tab's proposal if it still stands: its cursor still names the object (the
        cursor's rule drops it when another trial is shown or the object is gone)."""
        p = tab.proposal
        if p is not None and tab.session().proposal != p.uid:
            tab.proposal = p = None
        return p

    def wants_click(self, tab: Tab) -> bool:
        """Whether a plain click on the photo is the assist's (the tab's mode on, an object
        chosen and no outline points placed; or a proposal on show, which a click refines)."""
        if not self.on(tab):
            return False
        if self.live(tab) is not None:
            return True
        s = tab.session()
        return s.has_trial and s.draft_object is not None and s.draft == ()  # None: the outline was cancelled

    # --- actions ----------------------------------------------------------------------

    def click(self, tab: Tab, x: float, y: float, *, negative: bool = False) -> None:
        pending = self.live(tab)
        s = tab.session()
        if pending is None:
            if negative:
                return
            if s.draft_object is None:
                raise CepbError("choose the object first (the Object list), then click it on the photo")
            pending = Pending("", ("assist", next(self._steps)), s.run.image.id, s.draft_object, [(x, y)], [],
                              _empty())
        elif negative:
            pending.negatives.append((x, y))
        else:
            pending.clicks.append((x, y))
        photo = self._photo(pending.image_id)
        in_front = [i.outline for i in s.run.instances if i.uid != pending.uid and i.outline and not i.hidden]
        shape = load_shape_table().shapes.get(pending.catalog_id)
        depth = self._depth_of(s.run) if self._depth_of is not None else None
        if depth is not None and depth.shape != photo.shape[:2]:
            depth = None
        floor = self.floor_for(s.run)
        if floor is None and depth is None:
            floor = self._found_floor(s.run, pending.image_id, photo)
        proposal = propose(photo, shape=shape, clicks=list(pending.clicks), negatives=list(pending.negatives),
                           in_front=in_front, depth=depth, floor=floor,
                           scale=None if depth is not None else scale_from_accepted(self._scales.get(pending.image_id, [])))
        if not proposal.outline:
            if not pending.uid:
                raise CepbError("nothing was found under the click: click inside the object, away from its edge")
            if negative:
                pending.negatives = pending.negatives[:-1]
            else:
                pending.clicks = pending.clicks[:-1]
            raise CepbError("that click found nothing: the proposal is unchanged")
        pending.proposal, pending.candidate, pending.turns, pending.made = proposal, 0, 0, None
        self._put(tab, pending, proposal.outline)

    def _put(self, tab: Tab, pending: Pending, outline: Outline) -> None:
        s = tab.session()
        version = s.version
        pending.uid = s.propose_outline(pending.catalog_id, outline, uid=pending.uid or None, step=pending.step)
        pending.outline = outline
        tab.proposal = pending
        if s.version == version:  # the same outline again: the panel and the click marks still change
            self.app.refresh(force=True)

    def _said(self, p: Pending) -> str:
        q = p.proposal
        name = html.escape(self.app.catalog.get(p.catalog_id).name)
        made = p.made or q

        def pose_of(r: Proposal) -> str:
            return "visible part only" if r.visible_only else f"pose **{html.escape(r.pose or '')}**"

        if p.made is None:
            first = f"**Proposal**: {name}, {pose_of(q)}, confidence {q.confidence:.2f}"
        else:  # P or T showed another fit: say which, and what the proposal as made said
            turned = f", turned {90 * p.turns}°" if p.turns else ""
            fit = f"fit {p.candidate + 1} of {len(made.candidates)}, " if len(made.candidates) > 1 else ""
            first = (f"**Proposal**: {name}, {pose_of(q)}{turned} ({fit}chosen with P / T), agreement "
                     f"{q.agreement:.2f} with the visible region")
        if not made.visible_only:
            first += f"; {SCALE_FROM.get(made.scale_source, html.escape(made.scale_source))}"
        lines = [first]
        if made.seconds > SLOW_SECONDS:
            lines.append(f"({made.seconds:.1f} s to propose)")
        if made.warnings and p.made is not None:
            lines.append(f"As proposed ({pose_of(made)}, confidence {made.confidence:.2f}):")
        lines += [f"- {html.escape(w)}" for w in made.warnings]
        lines.append(KEYS)
        return "\n\n".join(lines)

    def accept(self, tab: Tab) -> bool:
        """Enter: keep the tab's proposal as an ordinary outline. False when none is on show."""
        p = self.live(tab)
        if p is None:
            return False
        if p.proposal.px_per_mm is not None and not p.proposal.visible_only:
            self._scales.setdefault(p.image_id, []).append(p.proposal.px_per_mm)
        tab.proposal = None
        return tab.session().keep_proposal()

    def discard(self, tab: Tab) -> bool:
        """Escape: remove the tab's proposal. False when none is on show."""
        p = self.live(tab)
        if p is None:
            return False
        tab.proposal = None
        return tab.session().withdraw_proposal(p.step)

    def next_pose(self, tab: Tab) -> bool:
        p = self.live(tab)
        if p is None:
            return False
        candidates = (p.made or p.proposal).candidates
        if len(candidates) < 2:
            name = self.app.catalog.get(p.catalog_id).name
            raise CepbError(f"the {name} has {'one pose' if candidates else 'no pose'} fitted here: "
                            + ("T turns it" if candidates else "outline it by hand, or click again to refine"))
        p.candidate = (p.candidate + 1) % len(candidates)
        p.turns = 0
        self._show_candidate(tab, p)
        return True

    def turn(self, tab: Tab) -> bool:
        p = self.live(tab)
        if p is None:
            return False
        if not (p.made or p.proposal).candidates:
            name = self.app.catalog.get(p.catalog_id).name
            raise CepbError(f"the {name} has no pose fitted here to turn: outline it by hand, or click again to refine")
        p.turns = (p.turns + 1) % 4
        self._show_candidate(tab, p)
        return True

    def _show_candidate(self, tab: Tab, p: Pending) -> None:
        made = p.made or p.proposal
        if p.candidate == 0 and p.turns == 0 and not made.visible_only:  # back to the proposal as made
            p.proposal, p.made = made, None
            self._put(tab, p, made.outline)
            return
        p.made = made
        cand = made.candidates[p.candidate]
        p.proposal = replace(made, pose=cand.pose, agreement=cand.agreement, visible_only=False)
        outline = cand.outline
        if p.turns:
            photo = self._photo(p.image_id)
            h, w = photo.shape[:2]
            placed = replace(cand.placement, angle=cand.placement.angle + p.turns * math.pi / 2)
            geom = polygonal(silhouette(default_intrinsics(w, h), placed).intersection(shapely.box(0, 0, w, h)))
            outline = geometry_to_outline(geom, digits=2)
        self._put(tab, p, outline)

    # --- pictures ---------------------------------------------------------------------

    def _photo(self, image_id: int) -> np.ndarray:
        data = self.app.session.photo(image_id)
        if data is None:
            raise CepbError("this trial has no photo loaded: the assist works on the photo")
        cached = self._photos.get(image_id)
        if cached is not None and cached[0] is data:
            return cached[1]
        pixels = read_photo(data, name=self.app.session.run.image.file_name).pixels
        self._photos = {image_id: (data, pixels)}
        return pixels


def _empty() -> Proposal:
    return Proposal((), (), None, True, 0.0, 0.0, 0.0, ())
