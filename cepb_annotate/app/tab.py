"""One browser tab's own part of the app: its editing state, widgets and scene nodes.

Every open tab shows and edits the same session (the scene file, the trials, the undo
history; see :mod:`cepb_annotate.app.shell`), but what one person is doing stays in
their tab: :class:`Tab` holds the tab's
:class:`~cepb_annotate.session.state.Cursor` (its selection, the object it chose, the
outline it is drawing, the assist's proposal it shows and the floor corners it is
marking), the proposal's details (:class:`~cepb_annotate.app.assist.Pending`), its widgets (:class:`~cepb_annotate.app.panels.TabWidgets`
on ``client.gui``), its scene nodes (:class:`~cepb_annotate.app.draw.TabDrawer` on
``client.scene``), the vertex it last touched and its camera fit. It uses the shell only
through :class:`~cepb_annotate.app.host.AppHost`; each of its session calls is made as
its cursor's (:meth:`~cepb_annotate.session.session.Session.use`).
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import Any

import numpy as np
import viser

from cepb_annotate.app.assist import Pending
from cepb_annotate.app.draw import TabDrawer
from cepb_annotate.app.host import AppHost
from cepb_annotate.app.panels import CHOOSE, TabWidgets, set_options, set_value
from cepb_annotate.core.errors import CepbError
from cepb_annotate.session.session import Cursor, Session
from cepb_annotate.view import scene, text
from cepb_annotate.view.scene import InstanceDrawing

Vertex = tuple[str, int, int, int]
"""(uid, part, ring, index) of one vertex."""

Event = viser.GuiEvent[Any]


def on_change(app: AppHost, handle: viser.GuiInputHandle[Any], fn: Callable[[Event], object], *,
              locked: bool = True) -> None:
    """Call ``fn`` (through the shell's guard) when the user changes a widget; assigning it
    from Python calls the callbacks too (with no client): those are skipped."""

    def by_user(event: Event) -> None:
        if event.client is not None:
            fn(event)

    by_user.__name__ = getattr(fn, "__name__", "callback")
    handle.on_update(app.guard(by_user, locked=locked))


def _call(action: Callable[[], object], event: Event) -> None:
    action()


class Tab:
    """One open tab (see the module docstring)."""

    def __init__(self, app: AppHost, client: viser.ClientHandle, cursor: Cursor) -> None:
        self.app = app
        self.client = client
        self.cursor = cursor
        """The tab's selection, chosen object and outline being drawn."""
        self.widgets = TabWidgets(client.gui, app.panels, object_options=tuple(app.choices))
        self.drawer = TabDrawer(client.scene, app.drawer, app.pointer.on_drag)
        self.vertex: Vertex | None = None
        """The vertex last clicked or dragged: what Delete removes."""
        self.drag: tuple[int, str, tuple[int, int, int]] | None = None
        """(drag id, uid, (part, ring, index)) of the vertex being dragged."""
        self.fitted: np.ndarray | None = None
        """The camera position of the last fit (the user has not moved it since)."""
        self.last_pick: tuple[float, float] | None = None
        """Where the last click that selected was: a click there again picks the next outline."""
        self.proposal: Pending | None = None
        """The details of the assist's proposal this tab shows (its cursor names the object)."""
        self.history_note: viser.NotificationHandle | None = None
        """The tab's last "Undone" / "Redone" notice: the next one replaces it."""
        self._wire()

    def session(self) -> Session:
        """The session, with this tab's calls to come (lock held)."""
        s = self.app.session
        s.use(self.cursor)
        return s

    def _wire(self) -> None:
        app, w = self.app, self.widgets
        on_change(app, w.find, lambda e: self.filter_objects(w.find.value, choose=True))
        on_change(app, w.object, lambda e: self.choose(w.object.value))
        on_change(app, w.hidden, lambda e: self.session().set_hidden(self.need_selected(), bool(w.hidden.value)))
        on_change(app, w.set_object, lambda e: self.set_selected_object(w.set_object.value))
        buttons: tuple[tuple[viser.GuiButtonHandle, Callable[[], object]], ...] = (
            (w.new_outline, lambda: self.session().begin_outline()),
            (w.close_outline, self.close_draft),
            (w.cancel_outline, lambda: self.session().cancel_draft()),
            (w.add_hidden, self.add_hidden),
            (w.delete, self.delete_selected),
            (w.set_rank, lambda: self.session().set_depth(self.need_selected(), int(w.rank.value))),
        )
        for button, action in buttons:
            button.on_click(app.guard(functools.partial(_call, action)))
        on_change(app, w.assist, lambda e: self.show(photo_problem=app.drawer.photo_problem))
        q = w.sequence
        q.place_next.on_click(app.guard(lambda e: self.session().sequence.place_next(self.need_selected())))
        q.unplace.on_click(app.guard(lambda e: self.session().sequence.unplace(self.need_selected())))
        on_change(app, q.override, self.type_override, locked=False)

    def type_override(self, event: Event) -> None:
        """The override typed for the tab's selected object goes in once the typing pauses."""
        with self.app.editing(self.client) as s:  # the object selected when the key was pressed
            uid = s.selected
        value = self.widgets.sequence.override.value

        def apply() -> None:
            if uid is None:
                raise CepbError("select the object the override is for first")
            self.app.session.sequence.set_override(uid, value)

        self.app.after_typing(f"sequence override {self.client.client_id}", event, apply)

    # --- what the tab shows ------------------------------------------------------------

    def show(self, *, photo_problem: str | None) -> None:
        """Fill the tab's widgets (lock held)."""
        with self.app.session.viewing(self.cursor) as s:
            self.widgets.show(s, self.app.catalog, self.app.choices, photo_problem=photo_problem,
                              assist_status=self.app.assist.status(self))

    def draw(self, shared: tuple[InstanceDrawing, ...]) -> None:
        """Draw the tab's own nodes over the shared drawing ``shared`` (lock held)."""
        d = self.drawer
        with self.app.session.viewing(self.cursor) as s:
            if not s.has_trial:
                d.selected(None)
                d.label(None)
                d.handles(None, None)
                d.draft(None)
                d.proposal(None)
                d.assist_clicks((), ())
                d.floor_marking(None)
                return
            uid = s.selected
            d.selected(next((i for i in shared if i.uid == uid), None))
            d.label(uid)
            d.handles(scene.vertex_handles_of(s.run, uid), self.active_vertex())
            d.draft(scene.draft_drawing(s.draft) if s.draft is not None else None)
            proposed = s.run.instance(s.proposal) if s.proposal is not None else None
            d.proposal(proposed.outline if proposed is not None else None)
            pending = self.proposal if proposed is not None and self.proposal is not None \
                and self.proposal.uid == s.proposal else None
            d.assist_clicks(pending.clicks if pending else (), pending.negatives if pending else ())
            d.floor_marking(s.floor_marking)

    def active_vertex(self) -> tuple[int, int, int] | None:
        """(part, ring, index) of the selected object's vertex last touched, for the handles."""
        v = self.vertex
        return v[1:] if v is not None and v[0] == self.cursor.selected else None

    # --- choosing an object ---------------------------------------------------------------

    def need_selected(self) -> str:
        uid = self.session().selected
        if uid is None:
            raise CepbError("select an object first: click inside its outline")
        return uid

    def choose(self, option: str) -> None:
        """Choose the object of the next outline (an entry of the Object list)."""
        object_id = self.app.choices.get(option)
        if object_id is None:
            return
        proposed = self.app.assist.live(self)
        if proposed is not None:
            # Choosing the next object ends the proposal on show, as Enter does (it is already
            # an object of the trial); else the next click would refine it, on the new object.
            self.app.assist.accept(self)
            name = self.app.catalog.get(proposed.catalog_id).name
            self.app.notify(self.client, f"Kept the proposal of {name}",
                            "Choosing another object keeps the proposal on show, as Enter does (Z undoes it).",
                            color="gray", seconds=5)
        s = self.session()
        if s.draft is None:
            s.begin_outline(object_id)
        else:
            s.choose_object(object_id)

    def filter_objects(self, typed: str, *, choose: bool = False) -> None:
        """Narrow the Object list to what was typed; when the user's typing leaves one match, choose it."""
        app, w = self.app, self.widgets
        options = text.filter_choices(app.choices, typed, app.catalog)
        set_options(w.object, (CHOOSE, *options) if options else ("(no match)",))
        s = self.session()
        w.show_chooser(app.choices, app.catalog, s.draft_object if s.draft is not None else None)
        if not (choose and typed.strip()):
            return
        # An exact id, name or alias ("2", "#2", "mug") chooses its object even when the
        # filter also lists others ("2" is in "#12" and "#20" too); so does a unique word or prefix.
        label = text.chosen_by_typing(app.choices, typed, app.catalog)
        if label is not None:
            self.choose(label)

    def set_selected_object(self, option: str) -> None:
        object_id = self.app.choices.get(option)
        if object_id is not None:
            self.session().set_object(self.need_selected(), object_id)

    # --- outlining and deleting ------------------------------------------------------------

    def close_draft(self) -> None:
        """Close the outline; the object filter is cleared for picking the next object."""
        self.session().close_draft()
        self.clear_find()

    def clear_find(self) -> None:
        """The object filter emptied, so the next object can be typed at once."""
        if self.widgets.find.value:
            set_value(self.widgets.find, "")
            self.filter_objects("")

    def add_hidden(self) -> None:
        """The object chosen in the list is in the box but cannot be seen: no outline."""
        s = self.session()
        if s.draft_object is None or s.draft is None:
            raise CepbError("choose the hidden object in the Object list first, then press Add hidden object")
        s.add_hidden(s.draft_object)

    def delete_selected(self) -> None:
        s = self.session()
        inst = s.selected_instance
        s.delete_instance(self.need_selected())
        self.vertex = None
        if inst is not None:
            self.app.notify(self.client, f"Deleted {inst.label}", "Z (undo) brings it back.", color="gray", seconds=5)

    def delete_key(self) -> None:
        """Delete: the last point of the outline being drawn, else the selected object's
        vertex last touched, else the selected object."""
        s = self.session()
        v = self.vertex
        if s.draft is not None:
            s.remove_last_draft_point()
        elif v is not None and v[0] == s.selected:
            self.vertex = None
            s.delete_vertex(*v)
        else:
            self.delete_selected()
