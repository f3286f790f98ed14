"""The app's Assist mode: one click on the photo proposes the chosen object's whole outline.

:class:`AssistMode` is one part of :class:`cepb_annotate.app.shell.AnnotateApp` and sees
the shell only as an :class:`~cepb_annotate.app.host.AppHost`. With the mode on (the
**Assist** checkbox or the **A** key) and an object chosen, a click on the photo (no
outline points placed yet) runs :func:`cepb_annotate.assist.propose.propose` on the
trial's photo, with every object outlined so far taken as in front, and puts the
proposal into the trial at once as the chosen object's outline behind all others, so
the numbers update; it is drawn with a thick orange edge while it is a proposal.

* **Enter** accepts it: it stays as an ordinary outline (adding it and every change to
  it while proposed are one undo step).
* **Escape** discards it.
* More clicks refine it (shift + click: a point that is not the object).
* **P** shows the next pose's fit, **T** turns the proposal by 90 degrees.

**B** (or the Floor corners button) marks the clear box's inner floor: the next four
clicks on the photo are its corners, kept with the trial (one undo step) and drawn in
cyan; without a depth image they give the proposals' scale and the floor's tilt
(:mod:`cepb_annotate.assist.floor`). Escape while marking stops it.

The mode is off by default: a plain click keeps adding outline points, as without the
assist. The trial's depth image, when the app has one (found beside the input or
uploaded in the Depth tab), is used; without one the scale comes from the proposals
accepted before on the same photo (:func:`~cepb_annotate.assist.propose.scale_from_accepted`).
"""

from __future__ import annotations

import contextlib
import html
import itertools
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace

import numpy as np
import shapely
import viser

from cepb_annotate.app.host import AppHost
from cepb_annotate.app.panels import set_value
from cepb_annotate.assist.camera import default_intrinsics, silhouette
from cepb_annotate.assist.floor import FloorPlane, floor_plane
from cepb_annotate.assist.propose import Proposal, propose, scale_from_accepted
from cepb_annotate.core.errors import CepbError
from cepb_annotate.core.model import Outline, Run
from cepb_annotate.core.outlines import geometry_to_outline, polygonal
from cepb_annotate.core.shape_table import load_shape_table
from cepb_annotate.formats.images import read_photo

PROPOSAL_COLOR = (255, 140, 0)
FLOOR_COLOR = (0, 200, 230)
"""The box's floor as marked: a cyan quadrilateral with its corners."""
KEEP_VIEW_S = 4.0
"""After A, for this long the view is kept (viser moves the camera while the key is held)."""
SLOW_SECONDS = 0.5
"""The time to a proposal is shown when it took longer than this."""
KEYS = "**Enter** accepts, **Esc** discards, a click refines (shift + click: not the object), **P** next pose, **T** turn 90°"


@dataclass
class _Pending:
    """The proposal on show."""

    uid: str
    step: tuple[str, int]
    image_id: int
    catalog_id: int
    clicks: list[tuple[float, float]]
    negatives: list[tuple[float, float]]
    proposal: Proposal
    candidate: int = 0
    turns: int = 0
    version: int = -1
    """The session's version after the proposal's last edit (still the last edit: Esc can undo it)."""
    outline: Outline = field(default=())


class AssistMode:
    """The Assist checkbox, its status line, the proposal on show and its keys."""

    _steps = itertools.count(1)

    def __init__(self, app: AppHost, toggle: viser.GuiCheckboxHandle, status: viser.GuiMarkdownHandle,
                 *, depth_of: Callable[[Run], np.ndarray | None] | None = None) -> None:
        self.app = app
        self._depth_of = depth_of
        """The trial's depth image, when the app has one (the Depth tab's, found or uploaded)."""
        self.toggle = toggle
        self.status = status
        self.pending: _Pending | None = None
        self._photos: dict[int, tuple[bytes, np.ndarray]] = {}
        self._scales: dict[int, list[float]] = {}
        self._drawn: viser.LineSegmentsHandle | None = None
        self._held: dict[int, tuple[float, np.ndarray, np.ndarray]] = {}
        self._watched: set[int] = set()
        self.marking: tuple[int, list[tuple[float, float]]] | None = None
        """While the floor's corners are being marked: the trial's image id and the corners so far."""
        self._floor_drawn: viser.LineSegmentsHandle | None = None

    @property
    def on(self) -> bool:
        return bool(self.toggle.value)

    def switch(self, client: viser.ClientHandle | None = None) -> None:
        """The A key: the mode on or off."""
        set_value(self.toggle, not self.on)
        self.show_status()
        if client is not None:
            self._keep_view(client)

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

    def show_status(self) -> None:
        if self.marking is not None:
            self.status.content = (f"**Floor corners**: click corner {len(self.marking[1]) + 1} of 4 of the box's "
                                   "inner floor on the photo (in order around it; **Esc** stops).")
            return
        if self.pending is not None:
            return
        lines = ["**Assist on**: choose an object, then click it on the photo."] if self.on else []
        if self.on and self.app.session.scene_file.runs:
            if self.app.session.run.floor_corners is not None:
                lines.append("The box's floor is marked: without depth, the scale comes from it (**B** marks it again).")
            else:
                lines.append("Without a depth image, marking the box's floor corners (**B**) fixes the scale.")
        self.status.content = "\n\n".join(lines)

    # --- the box's floor --------------------------------------------------------------

    def mark_floor(self) -> None:
        """B: the next four clicks on the photo are the box floor's corners."""
        s = self.app.session
        if not s.scene_file.runs:
            raise CepbError("open a photo first: the floor's corners are marked on it")
        if self._live() is not None:
            raise CepbError("keep (Enter) or discard (Esc) the proposal first, then mark the floor")
        self.marking = (s.run.image.id, [])
        self.show_status()
        self.draw()

    def stop_marking(self) -> bool:
        """Escape while marking: stop, nothing kept. False when not marking."""
        if self.marking is None:
            return False
        self.marking = None
        self.show_status()
        self.draw()
        return True

    def wants_floor_click(self) -> bool:
        s = self.app.session
        if self.marking is not None and (not s.scene_file.runs or s.run.image.id != self.marking[0]):
            self.marking = None  # another trial is shown: the marking was for the one before
            self.show_status()
        return self.marking is not None

    def floor_click(self, x: float, y: float) -> None:
        """One corner; the fourth keeps them (checked first: they must be a floor the camera can see)."""
        assert self.marking is not None
        corners = self.marking[1]
        corners.append((x, y))
        if len(corners) < 4:
            self.show_status()
            self.draw()
            return
        self.marking = None
        s = self.app.session
        try:
            self.floor_for(s.run, corners, strict=True)
        except CepbError as e:
            self.show_status()
            self.draw()
            raise CepbError(f"{e} (press B to mark them again)") from None
        s.set_floor_corners(corners)
        self.show_status()
        self.draw()

    def clear_floor(self) -> None:
        """The floor's corners removed from the trial (one undo step)."""
        s = self.app.session
        if s.scene_file.runs and s.run.floor_corners is not None:
            s.set_floor_corners(None)
        self.show_status()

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

    # --- state ------------------------------------------------------------------------

    def _live(self) -> _Pending | None:
        """The pending proposal if it still stands (its trial shown, its object there)."""
        p = self.pending
        s = self.app.session
        if p is None:
            return None
        if not s.has_trial or s.run.image.id != p.image_id or all(i.uid != p.uid for i in s.run.instances):
            self._drop()
            return None
        return p

    def _drop(self) -> None:
        self.pending = None
        self.show_status()
        self.draw()

    def wants_click(self) -> bool:
        """Whether a plain click on the photo is the assist's (the mode on, an object chosen
        and no outline points placed; or a proposal on show, which a click refines)."""
        if not self.on:
            return False
        if self._live() is not None:
            return True
        s = self.app.session
        return s.has_trial and s.draft_object is not None and not s.draft

    # --- actions ----------------------------------------------------------------------

    def click(self, x: float, y: float, *, negative: bool = False) -> None:
        s = self.app.session
        pending = self._live()
        if pending is None:
            if negative:
                return
            if s.draft_object is None:
                raise CepbError("choose the object first (the Object list), then click it on the photo")
            image_id = s.run.image.id
            pending = _Pending("", ("assist", next(self._steps)), image_id, s.draft_object, [(x, y)], [], _empty())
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
        proposal = propose(photo, shape=shape, clicks=list(pending.clicks), negatives=list(pending.negatives),
                           in_front=in_front, depth=depth, floor=self.floor_for(s.run),
                           scale=None if depth is not None else scale_from_accepted(self._scales.get(pending.image_id, [])))
        if not proposal.outline:
            if not pending.uid:
                raise CepbError("nothing was found under the click: click inside the object, away from its edge")
            pending.clicks = pending.clicks[:-1] if not negative else pending.clicks
            raise CepbError("that click found nothing: the proposal is unchanged")
        pending.proposal, pending.candidate, pending.turns = proposal, 0, 0
        self._put(pending, proposal.outline)

    def _put(self, pending: _Pending, outline: Outline) -> None:
        s = self.app.session
        pending.uid = s.propose_outline(pending.catalog_id, outline, uid=pending.uid or None, step=pending.step)
        pending.outline = outline
        pending.version = s.version
        self.pending = pending
        self._say(pending)
        self.draw()

    def _say(self, p: _Pending) -> None:
        q = p.proposal
        name = html.escape(self.app.catalog.get(p.catalog_id).name)
        pose = "visible part only" if q.visible_only else f"pose **{html.escape(q.pose or '')}**"
        if p.turns:
            pose += f", turned {90 * p.turns}°"
        lines = [f"**Proposal**: {name}, {pose}, confidence {q.confidence:.2f}"]
        if q.seconds > SLOW_SECONDS:
            lines.append(f"({q.seconds:.1f} s to propose)")
        lines += [f"- {html.escape(w)}" for w in q.warnings]
        lines.append(KEYS)
        self.status.content = "\n\n".join(lines)

    def accept(self) -> bool:
        """Enter: keep the proposal as an ordinary outline. False when none is on show."""
        p = self._live()
        if p is None:
            return False
        if p.proposal.px_per_mm is not None and not p.proposal.visible_only:
            self._scales.setdefault(p.image_id, []).append(p.proposal.px_per_mm)
        self.app.session.choose_object(None)
        self._drop()
        return True

    def discard(self) -> bool:
        """Escape: remove the proposal. False when none is on show."""
        p = self._live()
        if p is None:
            return False
        s = self.app.session
        if s.version == p.version and s.can_undo:
            s.undo()  # the proposal is the last edit: undo it (no step left behind)
        else:
            s.delete_instance(p.uid)
        self._drop()
        return True

    def next_pose(self) -> bool:
        p = self._live()
        if p is None or len(p.proposal.candidates) < 2:
            return False
        p.candidate = (p.candidate + 1) % len(p.proposal.candidates)
        p.turns = 0
        self._show_candidate(p)
        return True

    def turn(self) -> bool:
        p = self._live()
        if p is None or not p.proposal.candidates:
            return False
        p.turns = (p.turns + 1) % 4
        self._show_candidate(p)
        return True

    def _show_candidate(self, p: _Pending) -> None:
        cand = p.proposal.candidates[p.candidate]
        p.proposal = replace(p.proposal, pose=cand.pose, agreement=cand.agreement, visible_only=False)
        outline = cand.outline
        if p.turns:
            photo = self._photo(p.image_id)
            h, w = photo.shape[:2]
            placed = replace(cand.placement, angle=cand.placement.angle + p.turns * math.pi / 2)
            geom = polygonal(silhouette(default_intrinsics(w, h), placed).intersection(shapely.box(0, 0, w, h)))
            outline = geometry_to_outline(geom, digits=2)
        self._put(p, outline)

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

    def draw(self) -> None:
        """The proposal's edge and the box's floor."""
        self._draw_proposal()
        self._draw_floor()

    def _draw_floor(self) -> None:
        """The marked floor (a cyan quadrilateral), or the corners being marked; each
        corner a cyan cross."""
        s = self.app.session
        corners: list[tuple[float, float]] = []
        closed = False
        if self.marking is not None:
            corners = list(self.marking[1])
        elif s.scene_file.runs and s.run.floor_corners is not None:
            corners, closed = list(s.run.floor_corners), True
        if not corners:
            if self._floor_drawn is not None:
                self._floor_drawn.remove()
                self._floor_drawn = None
            return
        pts = np.asarray(corners, float)
        segs = []
        if len(pts) >= 2:
            ends = np.roll(pts, -1, axis=0) if closed else pts[1:]
            segs.append(np.stack([pts[: len(ends)], ends], axis=1))
        run = s.run
        r = max(run.image.width, run.image.height) / 80.0
        for d in ((r, r), (r, -r)):
            segs.append(np.stack([pts - d, pts + d], axis=1))
        frame = self.app.drawer.frame
        seg = frame.to_world(np.concatenate(segs).reshape(-1, 2), 0.015).reshape(-1, 2, 3)
        self._floor_drawn = self.app.server.scene.add_line_segments("/assist/floor", seg, colors=FLOOR_COLOR,
                                                                    thickness=3.0, thickness_units="screen")

    def _draw_proposal(self) -> None:
        """The proposal's edge, thick and orange, over everything (nothing when none is on show)."""
        old, self._drawn = self._drawn, None
        p = self.pending
        inst = next((i for i in self.app.session.run.instances if i.uid == p.uid), None) if p is not None else None
        if inst is None or not inst.outline:
            if old is not None:
                old.remove()
            return
        segs = []
        for part in inst.outline:
            for ring in part:
                pts = np.asarray(ring, float)
                segs.append(np.stack([pts, np.roll(pts, -1, axis=0)], axis=1))
        frame = self.app.drawer.frame
        seg = frame.to_world(np.concatenate(segs).reshape(-1, 2), 0.02).reshape(-1, 2, 3)
        # The same name replaces the node in one message: no moment without the proposal's edge.
        self._drawn = self.app.server.scene.add_line_segments("/assist/proposal", seg, colors=PROPOSAL_COLOR,
                                                              thickness=5.0, thickness_units="screen")


def _empty() -> Proposal:
    return Proposal((), (), None, True, 0.0, 0.0, 0.0, ())
