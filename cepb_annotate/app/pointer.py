"""The browser app's pointer and camera events: clicks, modifier clicks, vertex drags, fitting.

:class:`Pointer` is one part of :class:`cepb_annotate.app.shell.AnnotateApp`; it uses the
shell only through :class:`~cepb_annotate.app.host.AppHost`. Every click is hit-tested
in Python (a click on a node also arrives as a scene click): a plain click adds a draft
point, closes the draft on its first point, or selects what it hits; shift-click
inserts a vertex on an edge; alt- or ctrl-click deletes a vertex. A left-drag on the
photo draws a selection rectangle instead of orbiting the camera. What a click does
depends on its tab (:class:`~cepb_annotate.app.tab.Tab`): its outline being drawn, its
selection, the vertex it last touched, its camera.
"""

from __future__ import annotations

import itertools
import logging
import math

import numpy as np
import viser

from cepb_annotate.app.host import AppHost
from cepb_annotate.core import editing
from cepb_annotate.core.errors import CepbError

log = logging.getLogger("cepb_annotate.app.shell")

CLICK_TOLERANCE = 9.0
"""How near (in screen pixels) a click must be to a vertex or an edge to touch it."""


class Pointer:
    """Scene clicks, vertex drags and per-tab camera fitting (see the module docstring)."""

    _drag_ids = itertools.count(1)
    """Numbers the drags: one undo step per drag (the session merges moves with one id)."""

    def __init__(self, app: AppHost) -> None:
        self.app = app

    def wire(self) -> None:
        """Register the scene's click handlers and the tabs' camera handlers."""
        app = self.app
        scene = app.server.scene
        scene.on_click()(app.guard(self.on_click))
        scene.on_click(modifier="shift")(app.guard(self.on_shift_click))
        scene.on_click(modifier="alt")(app.guard(self.on_delete_click))
        scene.on_click(modifier="cmd/ctrl")(app.guard(self.on_delete_click))
        # A left-drag on the photo would orbit the camera; with a rectangle-select
        # handler registered the browser draws a rectangle instead. It selects nothing.
        scene.on_rect_select()(lambda event: None)

    def connected(self, client: viser.ClientHandle) -> None:
        """A new tab: fit its view to the photo, and again when its shape settles."""
        self.fit(client)
        client.camera.on_update(lambda camera: self._refit_if_untouched(client))
        # The canvas settles its size a moment after connecting (the panel docks),
        # and may send no further camera message: look again shortly.
        for delay in (0.5, 1.5):
            self.app.later(delay, self._refit_if_untouched, client)

    # --- the camera ---------------------------------------------------------------------

    def fit(self, client: viser.ClientHandle) -> None:
        """Show a tab the whole photo."""
        camera = client.camera
        self.app.drawer.frame.fit(camera)
        with self.app.lock:
            self.app.tab_of(client).fitted = np.asarray(camera.position, dtype=float).copy()

    def _refit_if_untouched(self, client: viser.ClientHandle) -> None:
        """Fit again when the view's shape changed, as long as the user has not moved it."""
        with self.app.lock:
            fitted = self.app.tab_of(client).fitted
        camera = client.camera
        frame = self.app.drawer.frame
        position = np.asarray(camera.position, dtype=float)
        # Untouched: where this tab was fitted, or the server's initial view (a tab may
        # apply that after the fit sent to it).
        if fitted is None or min(float(np.abs(position - known).max())
                                 for known in (fitted, np.asarray(self.app.server.initial_camera.position))) > 1e-3:
            return  # the user zoomed or panned: leave the view alone
        aspect = float(camera.aspect or 0)
        if aspect > 0 and abs(frame.fit_distance(aspect) - position[2]) > 1e-3:
            self.fit(client)

    # --- clicks -------------------------------------------------------------------------

    def _tolerance(self, client: viser.ClientHandle) -> float:
        return CLICK_TOLERANCE * self.app.drawer.frame.pixels_per_screen_pixel(client.camera)

    def _pixel(self, event: viser.SceneClickEvent) -> tuple[float, float] | None:
        if not self.app.session.has_trial:
            return None
        return self.app.drawer.frame.ray_to_pixel(event.ray_origin, event.ray_direction)

    def on_click(self, event: viser.SceneClickEvent) -> None:
        p = self._pixel(event)
        if p is None:
            return
        tab = self.app.tab_of(event.client)
        s, tol = tab.session(), self._tolerance(event.client)
        if self.app.assist.wants_floor_click(tab):
            self.app.assist.floor_click(tab, *p)
            return
        if self.app.assist.wants_click(tab):
            self.app.assist.click(tab, *p)
            return
        if s.draft is not None:
            if s.draft_closes_at(*p, tolerance=tol):
                tab.close_draft()
            else:
                s.add_draft_point(*p)
            return
        last = tab.last_pick
        again = last is not None and math.hypot(p[0] - last[0], p[1] - last[1]) <= tol
        hit = s.select_at(*p, tolerance=tol, again=again)
        tab.last_pick = p
        tab.vertex = hit.at if hit.kind == "vertex" else None
        under = editing.objects_at(s.run, *p)
        if hit.kind == "inside" and len(under) > 1 and hit.uid in under:
            inst = s.selected_instance
            self.app.notify(event.client, f"{under.index(hit.uid) + 1} of {len(under)} outlines here",
                            f"{inst.label if inst else ''} selected; click again at the same place for the next one.",
                            seconds=6)
        if hit.kind is None:
            # A click that does nothing visible would leave a new user guessing.
            self.app.notify(event.client, "No outline started",
                            "Choose the object in the Object list (or type its name or id in Find object), "
                            "then click its outline point by point.", seconds=5)

    def on_shift_click(self, event: viser.SceneClickEvent) -> None:
        p = self._pixel(event)
        tab = self.app.tab_of(event.client)
        s = tab.session()
        if p is not None and self.app.assist.live(tab) is not None:
            self.app.assist.click(tab, *p, negative=True)  # a point that is not the proposal's object
            return
        if p is None or s.draft is not None:
            return
        hit = s.hit_test(*p, tolerance=self._tolerance(event.client))
        at = hit.at
        if hit.kind == "edge" and at is not None and hit.point is not None:
            uid, part, ring, index = at
            s.insert_vertex(uid, part, ring, index, *hit.point)
            tab.vertex = (uid, part, ring, index + 1)

    def on_delete_click(self, event: viser.SceneClickEvent) -> None:
        p = self._pixel(event)
        tab = self.app.tab_of(event.client)
        s = tab.session()
        if p is None or s.draft is not None:
            return
        hit = s.hit_test(*p, tolerance=self._tolerance(event.client))
        at = hit.at
        if hit.kind == "vertex" and at is not None:
            s.delete_vertex(*at)
            tab.vertex = None

    # --- vertex drags -------------------------------------------------------------------

    async def on_drag(self, event: viser.SceneNodeDragEvent[viser.BatchedMeshHandle]) -> None:
        # async: drag phases then arrive in order on the event loop. The lock is held
        # only for one vertex move and its redraw, well under the 50 ms between updates.
        app = self.app
        with app.lock:
            tab = app.tab_of(event.client)
            try:
                s = tab.session()
                if event.phase == "start":
                    index, where = event.instance_index, tab.drawer.handle_map
                    owner = tab.drawer.handle_owner
                    if index is None or owner is None or not 0 <= index < len(where):
                        tab.drag = None
                        return
                    tab.drag = (next(self._drag_ids), owner, where[index])
                if tab.drag is None:
                    return
                drag_id, uid, (part, ring, index) = tab.drag
                p = app.drawer.frame.drag_to_pixel(event.client.camera.position, event.end_position)
                if p is not None:
                    s.move_vertex(uid, part, ring, index, *p, drag_id=drag_id)
                    tab.vertex = (uid, part, ring, index)
                if event.phase == "end":
                    tab.drag = None
                    app.schedule_scene()  # what a drag leaves out (fills, labels) catches up
                app.refresh()
            except CepbError as e:
                tab.drag = None
                app.schedule_scene()
                app.notify(event.client, "Not possible", str(e), color="yellow")
            except Exception as e:
                tab.drag = None
                log.exception("error while dragging a vertex")
                app.notify(event.client, "Internal error", f"{type(e).__name__}: {e}", color="red")
