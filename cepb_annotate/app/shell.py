"""The browser app (viser): turns every browser event into a session call and redraws.

:class:`AnnotateApp` is deliberately thin. It owns the viser handles, holds one lock
around every :class:`~cepb_annotate.session.session.Session` call (viser runs plain callbacks on
a thread pool), and after each call redraws what changed from
:mod:`cepb_annotate.view.scene`. No editing rule and no formula lives here. The scene
file and its numbers are on ``server.scene`` / ``server.gui``, shared by every open tab
(an edit in one shows in all); what one person is doing (the selection, the object
chosen for the next outline, the outline being drawn, the camera) is their tab's own: a
:class:`~cepb_annotate.app.tab.Tab` per connected client, whose cursor every session
call of that tab's events is made as.

Mouse (see ``web_assets/help.md``): a plain click adds a draft point, closes the draft
on its first point, or selects what it hits; shift-click inserts a vertex on an edge,
alt- (or ctrl-) click deletes a vertex; dragging a vertex handle moves it; a left-drag
on the photo never orbits (a rectangle-select handler takes it); right-drag pans.
"""

from __future__ import annotations

import contextlib
import functools
import logging
import threading
import time
from collections.abc import Callable, Iterator, Mapping
from contextlib import contextmanager
from typing import TYPE_CHECKING, Any, TypeVar, cast

import viser

from cepb_annotate.app import files
from cepb_annotate.app.assist import AssistMode
from cepb_annotate.app.draw import SceneDrawer
from cepb_annotate.app.host import NoteColor
from cepb_annotate.app.order_panel import OrderSuggester
from cepb_annotate.app.phase_details import PhaseDetails
from cepb_annotate.app.phase_trials import PhaseTrialEditor
from cepb_annotate.app.sequence_panel import SequencePanel
from cepb_annotate.app.panels import VISION_SHOWN, Panels, stage_from_option
from cepb_annotate.app.pointer import Pointer
from cepb_annotate.app.tab import Tab, on_change
from cepb_annotate.app.uploads import UploadLimit
from cepb_annotate.app.vision_panel import VisionMode
from cepb_annotate.core.catalog import Catalog
from cepb_annotate.core.errors import CepbError
from cepb_annotate.core.model import SceneFile, Subset
from cepb_annotate.session.fairlock import FairRLock
from cepb_annotate.session.session import Cursor, Session
from cepb_annotate.submission import bundle
from cepb_annotate.view import scene
from cepb_annotate.view import text
from cepb_annotate.view.scene import esc

if TYPE_CHECKING:
    from viser._messages import HotkeyKey, KeyModifier  # the command palette's key names (viser pinned)

E = TypeVar("E")

log = logging.getLogger(__name__)

SCENE_DELAY = 0.03
"""Seconds between sending the panel's numbers and the scene updates (see ``refresh``)."""
SCENE_INTERVAL = 0.1
"""Seconds between two scene updates at least (a drag sends ~20 edits a second)."""
TYPING_PAUSE = 0.6
"""Seconds without a key press after which typed text goes into the session."""
LABEL_QUIET = 2.5
"""Seconds after a text field's last key press before its own label may change (its
"(needed)" mark going): a label changed while the user types re-renders the field, and
a key pressed during that render could be lost."""
SPARE_CURSORS = 4
"""Editing states of closed tabs kept for the next tabs that open (a reloaded tab continues
the outline it was drawing)."""


def start_server(host: str, port: int) -> viser.ViserServer:
    """A viser server (``port`` is a first choice: viser moves to the next free one)."""
    server = viser.ViserServer(host=host, port=port, verbose=False)
    server.scene.set_up_direction("+y")
    server.scene.world_axes.visible = False
    # A flat 2-D view needs neither image-based lighting nor shadows: both cost every frame
    # in a software-rendered (no GPU) browser. The photo and fills are unlit images.
    server.scene.configure_environment_map(hdri=None)
    server.scene.configure_default_lights(enabled=True, cast_shadow=False)
    return server


class AnnotateApp:
    """The browser UI of one session (see the module docstring).

    Composed of parts: the shared widgets (:class:`~cepb_annotate.app.panels.Panels`), the
    shared scene nodes (:class:`~cepb_annotate.app.draw.SceneDrawer`), the pointer events
    (:class:`~cepb_annotate.app.pointer.Pointer`) and one
    :class:`~cepb_annotate.app.tab.Tab` per open tab (each sees this shell as an
    :class:`~cepb_annotate.app.host.AppHost`, as do the file functions of
    :mod:`cepb_annotate.app.files`).
    """

    def __init__(self, server: viser.ViserServer, session: Session, *, catalog: Catalog,
                 details: files.DetailsMemory | None = None,
                 lock: threading.RLock | FairRLock | None = None) -> None:
        self.server = server
        self.session = session
        self.catalog = catalog
        self.lock = lock if lock is not None else threading.RLock()
        """Held around every session call: viser runs plain callbacks on a thread pool."""
        self.details = details if details is not None else files.DetailsMemory()
        self._choices_subset: Subset | object | None = object()
        self._choices = text.object_choices(catalog, None)
        self.panels = Panels(server.gui, subset_options=text.SUBSET_OPTIONS)
        self.upload_limit = UploadLimit(server, files.MAX_UPLOAD_BYTES, self._upload_refused).attach()
        """Drops an upload past the size limit as soon as its declared or received size passes it."""
        self.pointer = Pointer(self)
        self.drawer = SceneDrawer(server)
        self.tabs: dict[int, Tab] = {}
        """The open tabs by client id."""
        self._spare: list[Cursor] = [session.cursor]
        """Editing states for the next tabs to open: the session's own first (a restored
        session's outline in progress), then those of closed tabs."""
        self.order = OrderSuggester(self, self.panels.order, self.panels.order_range)
        self.assist = AssistMode(self, depth_of=self.order.depth_of)
        self.vision = VisionMode(self, self.panels.vision)
        self.phase_trials = PhaseTrialEditor(self, self.panels.phases.trials)
        self.sequence = SequencePanel(self, self.panels.sequence)
        self.phase_details = PhaseDetails(self, self.panels.phases.details)
        self._drawn_version = -1
        self._shared_instances: tuple[scene.InstanceDrawing, ...] = ()
        """The shared drawing's objects as last drawn (each tab's selection is drawn over them)."""
        self._scene_timer: threading.Timer | None = None
        self._scene_drawn_at = 0.0
        self._alerts: dict[str, str] = {}
        """Standing warnings by kind (see :meth:`set_alert`)."""
        self._alert_notes: dict[str, list[viser.NotificationHandle]] = {}
        self._missing_for: tuple[SceneFile, set[str], tuple[tuple[str, str], ...]] | None = None
        """The scene file and photos the bundle's gaps were last worked out for, and the gaps."""
        self._typing: dict[str, threading.Timer] = {}
        """Text fields typed into whose text is not in the session yet (see ``_after_typing``)."""
        self._typed_at: dict[str, float] = {}
        """When each text field last had a key press (see :data:`LABEL_QUIET`)."""
        self._labels_timer: threading.Timer | None = None
        self._timers: set[threading.Timer] = set()
        """Every timer started by :meth:`later` that may not have run yet (:meth:`close` stops them)."""
        self._closed = False
        self.pointer.wire()
        server.on_client_connect(self._connected)
        server.on_client_disconnect(self._disconnected)
        self.order.wire()
        self.vision.wire()
        self.phase_trials.wire()
        self.sequence.wire()
        self.phase_details.wire()
        self._wire_panels()
        self._wire_commands()
        with self.lock:
            self.vision.start()
            self.refresh(force=True)
            self.draw_scene()

    def close(self) -> None:
        """Apply text still being typed, then stop every timer: a scene or panel update
        still due is dropped, and one that already fired and waits for the lock does
        nothing once it gets it (:meth:`later`). Call before stopping the server: nothing
        is sent to it afterwards."""
        with self.lock:
            self._apply_typing()
            self._closed = True
            for timer in self._timers:
                timer.cancel()
            self._timers.clear()
            self._scene_timer = self._labels_timer = None

    def later(self, delay: float, fn: Callable[..., object], *args: object) -> threading.Timer | None:
        """Call ``fn(*args)`` on a timer thread after ``delay`` seconds, under the lock,
        unless the app has closed by then (None: it has already)."""
        if self._closed:
            return None

        def run(*given: object) -> None:
            with self.lock:
                self._timers.discard(timer)
                if not self._closed:
                    fn(*given)

        timer = threading.Timer(delay, run, args=args)
        timer.daemon = True
        with self.lock:
            self._timers.add(timer)
        timer.start()
        return timer

    # --- plumbing -----------------------------------------------------------------------

    def guard(self, fn: Callable[[E], object], *, locked: bool = True) -> Callable[[E], None]:
        """Run a callback (under the lock unless ``locked=False``: such a callback takes it
        itself, for as short as it can); show user errors, log and show bugs, then redraw."""

        @functools.wraps(fn)
        def wrapped(event: E) -> None:
            client = getattr(event, "client", None)
            try:
                if not locked:
                    fn(event)
                    return
                with self.editing(client):
                    fn(event)
                    self.refresh()
            except CepbError as e:
                self.notify(client, "Not possible", str(e), color="yellow")
            except Exception as e:  # a bug: never swallowed, always logged and shown
                log.exception("error in %s", getattr(fn, "__name__", "a callback"))
                self.notify(client, "Internal error", f"{type(e).__name__}: {e} (logged on the server)", color="red")
            return None

        return wrapped

    @contextmanager
    def editing(self, client: viser.ClientHandle | None) -> Iterator[Session]:
        """The lock held and the session's calls made as ``client``'s tab (no client: as the
        last tab that acted)."""
        with self.lock:
            if client is not None:
                self.session.use(self.tab_of(client).cursor)
            yield self.session

    @property
    def choices(self) -> Mapping[str, int]:
        return self._choices

    def tab_of(self, client: viser.ClientHandle) -> Tab:
        """The tab of a client, made when first seen (call with the lock held)."""
        tab = self.tabs.get(client.client_id)
        if tab is None:
            tab = Tab(self, client, self._spare.pop(0) if self._spare else Cursor())
            self.tabs[client.client_id] = tab
            tab.filter_objects(tab.widgets.find.value)
            tab.show(photo_problem=self.drawer.photo_problem)
            tab.draw(self._shared_instances)
        return tab

    def _connected(self, client: viser.ClientHandle) -> None:
        with self.lock:
            self.tab_of(client)
        self.pointer.connected(client)

    def _disconnected(self, client: viser.ClientHandle) -> None:
        with self.lock:
            tab = self.tabs.pop(client.client_id, None)
            if tab is not None:
                tab.cursor.proposal = None  # its details closed with the tab: an ordinary object now
                self._spare = [tab.cursor, *self._spare][:SPARE_CURSORS]

    @property
    def dragging(self) -> bool:
        """Whether a vertex is being dragged in some tab."""
        return any(t.drag is not None for t in self.tabs.values())

    def _upload_refused(self, client: viser.ClientHandle | None, name: str, size: int) -> None:
        error = files.upload_too_large(name, size, self.upload_limit.limit)
        self.notify(client, "Upload refused", str(error), color="yellow", seconds=None)

    def set_alert(self, key: str, message: str | None) -> None:
        """Show (or, with None, clear) a standing warning at the top of every tab's panel:
        ``autosave`` (the last save failed) or ``host`` (the server is open to the network).
        A new warning is also a notification in every open tab. Any thread may call it."""
        with self.lock:
            for note in self._alert_notes.pop(key, []) if self._alerts.get(key) != message else []:
                note.remove()
            if message is None:
                self._alerts.pop(key, None)
            elif self._alerts.get(key) != message:
                self._alerts[key] = message
                self._alert_notes[key] = [
                    c.add_notification("Warning", message, color="red", with_close_button=True)
                    for c in self.server.get_clients().values()
                ]
            self.panels.alerts.content = "  \n".join(f"**Warning:** {esc(m)}" for m in self._alerts.values())

    def notify(self, client: viser.ClientHandle | None, title: str, body: str, *, color: NoteColor = "blue",
               seconds: float | None = 8.0) -> None:
        """A notification for one tab (or every tab when the event came from the server)."""
        targets = [client] if client is not None else list(self.server.get_clients().values())
        for c in targets:
            c.add_notification(title, body, color=color, with_close_button=True, auto_close_seconds=seconds)

    # --- panel events -----------------------------------------------------------------

    def _wire_panels(self) -> None:
        p = self.panels
        Event = viser.GuiEvent[Any]  # each handle's events: only ``client`` is read

        def changed(handle: viser.GuiInputHandle[Any], fn: Callable[[Event], object], *, locked: bool = True) -> None:
            on_change(self, handle, fn, locked=locked)

        def clicked(handle: viser.GuiButtonHandle | viser.GuiButtonGroupHandle, fn: Callable[[Event], object],
                    *, locked: bool = True) -> None:
            handle.on_click(self.guard(fn, locked=locked))

        def uploaded(handle: viser.GuiUploadButtonHandle, fn: Callable[[Event], object]) -> None:
            handle.on_upload(self.guard(fn, locked=False))  # parsing runs outside the lock

        clicked(p.floor, lambda e: self.assist.mark_floor(self._tab(e)) if p.floor.value.startswith("Mark")
                else self.assist.clear_floor())
        clicked(p.history, lambda e: self._undo(e.client) if p.history.value.startswith("Undo") else self._redo(e.client))
        clicked(p.depth_moves, lambda e: self.session.move_depth(self._need_selected(), p.depth_moves.value.lower()))
        changed(p.trial, lambda e: None if p.trial.value == VISION_SHOWN else self._switch_run(text.trial_index(p.trial.value)))
        changed(p.subset, lambda e: self.session.set_subset(text.subset_from_option(p.subset.value)))
        changed(p.stage, lambda e: self.session.set_stage(stage_from_option(p.stage.value)))
        changed(p.elapsed, lambda e: self._after_typing(
            "elapsed", e, lambda: self.session.set_elapsed(files.parse_seconds(p.elapsed.value))), locked=False)
        clicked(p.rows, lambda e: self._row_message(e, p.rows.value))
        clicked(p.all_placed, lambda e: self._all_placed())
        clicked(p.remove_trial, lambda e: self._confirm_remove_trial(e.client))
        uploaded(p.upload, lambda e: files.open_upload(self, e, p.upload.value))
        uploaded(p.upload_trial, lambda e: files.add_trial_photo(self, e, p.upload_trial.value))
        clicked(p.open_example, lambda e: files.open_example(self, e), locked=False)
        clicked(p.download_scene, lambda e: files.download(self, e, "scene"), locked=False)
        clicked(p.download_coco, lambda e: files.download(self, e, "coco"), locked=False)
        clicked(p.download_xml, lambda e: files.download(self, e, "xml"), locked=False)
        clicked(p.download_bundle, lambda e: files.download(self, e, "bundle"), locked=False)
        clicked(p.download_draft, lambda e: files.download(self, e, "draft"), locked=False)
        for key, handle in p.details.items():
            changed(handle, functools.partial(self._type_detail, key, handle), locked=False)

    def _wire_commands(self) -> None:
        gui = self.server.gui
        table: tuple[tuple[str, HotkeyKey, KeyModifier | None, Callable[[viser.CommandEvent], object]], ...] = (
            ("New outline", "N", None, lambda e: self.session.begin_outline()),
            ("Close outline", "C", None, lambda e: self._tab(e).close_draft()),
            ("Close outline (Enter)", "enter", None, lambda e: self._enter(e)),
            ("Cancel outline", "escape", None, lambda e: self._escape(e)),
            ("Assist on/off", "A", None, lambda e: self.assist.switch(self._tab(e))),
            ("Mark the box's floor corners", "B", None, lambda e: self.assist.mark_floor(self._tab(e))),
            # P: the next pose while Assist shows a proposal, else the selected object's outcome "placed".
            ("Next pose of the proposal, or outcome: placed", "P", None, lambda e: self._p_key(e)),
            ("Turn the proposal by 90 degrees", "T", None, lambda e: self.assist.turn(self._tab(e))),
            ("Remove last point", "backspace", None, lambda e: self._tab(e).delete_key()),
            ("Delete point or object", "delete", None, lambda e: self._tab(e).delete_key()),
            ("Undo", "Z", None, lambda e: self._undo(e.client)),
            ("Redo", "Y", None, lambda e: self._redo(e.client)),
            ("Undo (Ctrl+Z)", "Z", "cmd/ctrl", lambda e: self._undo(e.client)),
            ("Redo (Ctrl+Shift+Z)", "Z", "cmd/ctrl+shift", lambda e: self._redo(e.client)),
            ("Fit photo", "F", None, lambda e: self.pointer.fit(e.client) if e.client is not None else None),
            ("Hidden on/off", "H", None, lambda e: self._toggle_hidden()),
            ("Move forward", "pageup", None, lambda e: self.session.move_depth(self._need_selected(), "forward")),
            ("Move backward", "pagedown", None, lambda e: self.session.move_depth(self._need_selected(), "backward")),
        )
        outcome_keys: tuple[tuple[str, HotkeyKey, KeyModifier | None, Callable[[viser.CommandEvent], object]], ...] = tuple(
            (f"Outcome: {scene.OUTCOME_SHORT[o] if o else 'none'}", cast("HotkeyKey", k), None,
             functools.partial(self._outcome_key, o))
            for k, o in scene.OUTCOME_KEYS.items() if k != "P")  # P is in the table above (Assist's too)
        for label, _key, _modifier, fn in table:
            fn.__name__ = label
        for label, key, modifier, fn in (*table, *outcome_keys):
            command = gui.add_command(label, hotkey=key, modifier=modifier)
            command.on_trigger(self.guard(fn))

    # --- small helpers behind the events ------------------------------------------------------

    def _has_run(self) -> bool:
        return self.session.has_trial

    def _need_selected(self) -> str:
        if self.session.selected is None:
            raise CepbError("select an object first: click inside its outline")
        return self.session.selected

    def _tab(self, event: viser.CommandEvent | viser.GuiEvent[Any]) -> Tab:
        """The tab an event came from (the events of widgets and keys always name it)."""
        if event.client is None:
            raise CepbError("this needs a browser tab")
        return self.tab_of(event.client)

    def _apply_typing(self) -> None:
        """Apply every text field still waiting for its typing pause, now (lock held)."""
        for field in list(self._typing):
            timer = self._typing.pop(field)
            timer.cancel()
            timer.function(*timer.args)

    def _switch_run(self, index: int) -> None:
        """Typed text (the elapsed time) belongs to the trial it was typed on."""
        self._apply_typing()
        self.session.switch_run(index)

    def _enter(self, event: viser.CommandEvent) -> None:
        """Enter accepts the assist's proposal, else closes the outline (either way the
        object filter is cleared for the next object)."""
        tab = self._tab(event)
        if self.assist.accept(tab):
            tab.clear_find()
        else:
            tab.close_draft()

    def _escape(self, event: viser.CommandEvent) -> None:
        """Escape stops the tab's floor marking, else discards its proposal, else cancels its outline."""
        tab = self._tab(event)
        if not self.assist.stop_marking(tab) and not self.assist.discard(tab):
            tab.session().cancel_draft()

    # --- undo that says what it did -------------------------------------------------------

    def _undo(self, client: viser.ClientHandle | None) -> None:
        label = self.session.history_labels["undo"]
        if not self.session.undo():
            self._history_note(client, "Nothing to undo", "This trial has no earlier edit.", seconds=3)
            return
        if client is not None:
            self.tab_of(client).vertex = None
        self._history_note(client, "Undone", f"{label} (Y redoes it)")

    def _redo(self, client: viser.ClientHandle | None) -> None:
        label = self.session.history_labels["redo"]
        if not self.session.redo():
            self._history_note(client, "Nothing to redo", "No undone edit to bring back.", seconds=3)
            return
        self._history_note(client, "Redone", f"{label}")

    def _history_note(self, client: viser.ClientHandle | None, title: str, body: str, *, seconds: float = 4.0) -> None:
        """An undo or redo notice; in a tab, it replaces the tab's last one (Z pressed five
        times leaves one notice, of the last step, not five stacked over the photo)."""
        if client is None:
            self.notify(None, title, body, color="gray", seconds=seconds)
            return
        tab = self.tab_of(client)
        old, tab.history_note = tab.history_note, None
        if old is not None:
            with contextlib.suppress(Exception):  # closed in the page already, or the tab has gone
                old.remove()
        tab.history_note = client.add_notification(title, body, color="gray", with_close_button=True,
                                                   auto_close_seconds=seconds)

    # --- outcomes: the rows of the objects table, the bulk button, the keys ---------------

    def _row_message(self, event: viser.GuiEvent[Any], message: str) -> None:
        """A message from a row (``select <uid> `` or ``outcome <uid> <key>``; a uid may hold spaces)."""
        action, _, rest = message.partition(" ")
        uid, _, value = rest.rpartition(" ")
        if action == "choose":  # a picture of the object chooser: uid is the catalog id
            label = text.choice_label(self._choices, int(uid)) if uid.isdigit() else None
            if label is not None and self._has_run():
                self._tab(event).choose(label)
            return
        if not self._has_run() or all(i.uid != uid for i in self.session.run.instances):
            return  # a row of a table already redrawn (the object was deleted meanwhile)
        if action == "select":
            self.session.select(uid)
            self._tab(event).vertex = None
        elif action == "outcome":
            self.session.select(uid)
            self.session.set_outcome(uid, None if value == "none" else value)

    def _all_placed(self) -> None:
        run = self.session.run
        recorded = run.outcomes or {}
        todo = {i.uid: "placed" for i in run.instances if i.uid not in recorded}
        if todo:
            self.session.set_outcomes(todo, f"{len(todo)} objects placed")

    def _p_key(self, event: viser.CommandEvent) -> None:
        """P: Assist's next pose while a proposal is on show; otherwise the outcome "placed"."""
        if self.assist.live(self._tab(event)) is not None:
            self.assist.next_pose(self._tab(event))
        else:
            self._outcome_key("placed", event)

    def _outcome_key(self, outcome: str | None, event: viser.CommandEvent) -> None:
        """A key recording the selected object's outcome; the next object (front to back) is then selected."""
        s = self.session
        uid = self._need_selected()
        s.set_outcome(uid, outcome)
        order = [i.uid for i in sorted(s.run.instances, key=lambda i: (i.depth, i.uid))]
        k = order.index(uid)
        if k + 1 < len(order):
            s.select(order[k + 1])

    def _confirm_remove_trial(self, client: viser.ClientHandle | None) -> None:
        """Removing a trial asks first, in a dialog of the tab that asked."""
        if client is None:
            return
        s = self.session
        if len(s.scene_file.runs) <= 1:
            raise CepbError("a scene file keeps at least one trial; add another before removing this one")
        index = s.current
        run = s.scene_file.runs[index]
        with client.gui.add_modal(f"Remove trial {index + 1}?") as modal:
            client.gui.add_markdown(
                f"Trial {index + 1} ({scene.esc(run.image.file_name)}, {len(run.instances)} objects) leaves the "
                "session. Z on the trial shown next brings it back.")
            remove = client.gui.add_button("Remove the trial", color="red")
            keep = client.gui.add_button("Keep it", color="gray")

        def do_remove(_: viser.GuiEvent[Any]) -> None:
            modal.close()
            if index < len(s.scene_file.runs) and s.scene_file.runs[index] is run:
                s.remove_run(index)

        remove.on_click(self.guard(do_remove))
        keep.on_click(lambda _: modal.close())

    def _toggle_hidden(self) -> None:
        inst = self.session.selected_instance
        if inst is None:
            raise CepbError("select an object first: click inside its outline")
        self.session.set_hidden(inst.uid, not inst.hidden)

    def _type_detail(self, key: str, handle: viser.GuiTextHandle, event: viser.GuiEvent[Any]) -> None:
        def apply() -> None:
            self.session.set_detail(key, handle.value)
            self.details.remember(self.session.scene_file.details)

        self._after_typing(key, event, apply)

    def after_typing(self, field: str, event: viser.GuiEvent[Any], apply: Callable[[], object]) -> None:
        """:meth:`_after_typing` for the app's parts (:class:`~cepb_annotate.app.host.AppHost`)."""
        self._after_typing(field, event, apply)

    def _after_typing(self, field: str, event: viser.GuiEvent[Any], apply: Callable[[], object]) -> None:
        """Apply a text field once the typing pauses (:data:`TYPING_PAUSE`): one undo step
        (and one error message) per word typed, not per key; the field is left as typed."""
        with self.lock:
            self._typed_at[field] = time.monotonic()
            pending = self._typing.pop(field, None)
            if pending is not None:
                pending.cancel()

            def run(_: viser.GuiEvent[Any]) -> None:
                self._typing.pop(field, None)
                apply()

            timer = self.later(TYPING_PAUSE, self.guard(run), event)
            if timer is not None:
                self._typing[field] = timer


    # --- drawing ----------------------------------------------------------------------

    def refresh(self, *, force: bool = False) -> None:
        """Show what changed since the last redraw (call with the lock held).

        The panel's numbers go out at once; the scene follows :data:`SCENE_DELAY` later,
        from a timer that draws whatever is current then. A browser applies a scene
        update slowly (a frame or more, far more with software WebGL) and shows nothing
        else meanwhile: sent together, the numbers would wait for the drawing. A burst of
        edits (a drag) also collapses into fewer scene updates this way.
        """
        s = self.session
        if not force and s.version == self._drawn_version:
            return
        run = s.run if self._has_run() else None
        if self.drawer.photo(run.image if run else None, s.photo(run.image.id) if run else None):
            # For new tabs and viser's "Reset View": a square view shows the whole photo
            # on any screen (each tab is then fitted to its own shape).
            self.drawer.frame.fit(self.server.initial_camera, aspect=1.0)
            for client in self.server.get_clients().values():
                self.pointer.fit(client)
        with self.server.atomic():
            self._fill_panels()
        self.server.flush()
        self._drawn_version = s.version
        self.schedule_scene()

    def schedule_scene(self) -> None:
        """Draw the scene soon (once, however many edits come before)."""
        if self._scene_timer is None:
            delay = max(SCENE_DELAY, self._scene_drawn_at + SCENE_INTERVAL - time.monotonic())
            self._scene_timer = self.later(delay, self._draw_scene_later)

    def _relabel_later(self, delay: float) -> None:
        """Redraw the panels once the fields typed into are quiet (their labels were kept)."""
        if self._labels_timer is not None:
            return

        def run() -> None:
            try:
                with self.lock:
                    self._labels_timer = None
                    self.refresh(force=True)
            except Exception:  # a bug: logged, and the next edit redraws
                log.exception("error while redrawing the panels")

        self._labels_timer = self.later(delay + 0.05, run)

    def _draw_scene_later(self) -> None:
        try:
            with self.lock:
                self._scene_timer = None
                self.draw_scene()
                self._scene_drawn_at = time.monotonic()
        except Exception:  # a bug: logged, and the next edit draws again
            log.exception("error while drawing the scene")

    def draw_scene(self) -> None:
        """Draw the objects, and each tab's selection, handles and draft, of the current state now."""
        s = self.session
        with self.server.atomic():
            if self._has_run():
                with s.viewing(Cursor()):  # the shared drawing marks no tab's selection
                    drawing = scene.session_drawing(s)
                self._shared_instances = drawing.instances
                self.drawer.objects(drawing.instances, {i.uid: i.outline for i in s.run.instances},
                                    dragging=self.dragging)
                self.drawer.floor(s.run.floor_corners if s.vision_photo is None else None)
            else:
                self._shared_instances = ()
                self.drawer.objects((), {})
                self.drawer.floor(None)
            self.order.draw()
            self.vision.draw()
            for tab in self.tabs.values():
                tab.draw(self._shared_instances)

    def _bundle_missing(self) -> tuple[tuple[str, str], ...] | None:
        """What the submission bundle still needs, as ``(field, description)`` pairs; None
        while a vertex is dragged (it is worked out again when the drag ends). Kept until
        the scene file or its photos change."""
        if self.dragging:
            return None
        s = self.session
        photos = {r.image.file_name: data for r in s.scene_file.runs if (data := s.photo(r.image.id))}
        known = self._missing_for
        if known is not None and known[0] is s.scene_file and known[1] == set(photos):
            return known[2]
        missing = tuple((m.field, m.description) for m in bundle.missing_details(s.scene_file, self.catalog,
                                                                                 photos=photos))
        self._missing_for = (s.scene_file, set(photos), missing)
        return missing

    def _fill_panels(self) -> None:
        s = self.session
        if self._has_run():
            self._set_choices(s.run.subset)
        now = time.monotonic()
        quiet = {f: LABEL_QUIET - (now - t) for f, t in self._typed_at.items() if now - t < LABEL_QUIET}
        with s.viewing(Cursor()):  # the shared tables mark no tab's selection
            self.panels.show(s, self.catalog, bundle_missing=self._bundle_missing(), typing=set(self._typing),
                             keep_labels=set(quiet))
        if quiet:
            self._relabel_later(max(quiet.values()))
        for tab in self.tabs.values():
            tab.show(photo_problem=self.drawer.photo_problem)
        self.order.show()
        self.vision.show()
        self.phase_trials.show()
        self.sequence.show()
        self.phase_details.show()

    def _set_choices(self, subset: Subset | None) -> None:
        if subset == self._choices_subset:
            return
        self._choices_subset = subset
        self._choices = text.object_choices(self.catalog, subset, self.session.scene_file.convention.weights)
        for tab in self.tabs.values():
            tab.filter_objects(tab.widgets.find.value)

