"""The Run tab's Stage 3 folder: a Sequential trial's pick sequence, placing order and overrides.

:class:`SequenceWidgets` are the widgets (made inside the Run tab by
:class:`~cepb_annotate.app.panels.Panels`); :class:`SequencePanel` is the part of the
shell that wires them to ``session.sequence`` (each edit one undo step of the trial) and
shows the check of :func:`cepb_annotate.view.sequence.sequence_html`. What acts on the
selected object (**Placed next**, **out of the placing order**, the override) is each
tab's own (:class:`SelectionSequenceWidgets`, wired by the tab): it acts on, and shows,
that tab's selection.

The pick sequence is typed (names, aliases or ids, separated by commas) or imported from
the benchmark's list file (the trial's subset's list). The placing order is recorded as
the robot works: select the object just placed (a click on it, or its row) and press
**Placed next**; or, when the robot kept to the sequence, **Placing order: as the
sequence**. An object placed out of order counts as *sequence not respected* unless the
override field keeps it, with the reason typed there.
"""

from __future__ import annotations

from typing import Any

import viser

from cepb_annotate.app.files import check_upload
from cepb_annotate.app.host import AppHost
from cepb_annotate.app.widgets import ShownText
from cepb_annotate.core.errors import CepbError
from cepb_annotate.formats.lists import read_pick_sequences
from cepb_annotate.session.session import Session
from cepb_annotate.view import sequence as view

Event = viser.GuiEvent[Any]


def _put(handle: object, name: str, value: object) -> None:
    if getattr(handle, name) != value:
        setattr(handle, name, value)


class SequenceWidgets:
    """The shared widgets of Stage 3's folder, made in the current GUI container (each
    tab's own, which act on its selected object, are :class:`SelectionSequenceWidgets`)."""

    def __init__(self, gui: viser.GuiApi) -> None:
        with gui.add_folder("Stage 3: pick sequence", expand_by_default=False) as self.folder:
            self.sequence = gui.add_text("Pick sequence", "",
                                         hint="The objects in the order they are to be picked: names or ids, commas between")
            self.import_list = gui.add_upload_button("Import the sequence list (YAML or text)", color="gray",
                                                     hint="The benchmark's list: the trial's subset's sequence is used")
            self.check = gui.add_html("")
            # (each tab's "placed next" and "out of the placing order" go here)
            self.as_sequence = gui.add_button("Placing order: as the sequence", color="gray",
                                              hint="Every placed object, in the pick sequence's order")
            # (then each tab's override of its selected object)


class SelectionSequenceWidgets:
    """One tab's widgets of Stage 3's folder (on its ``client.gui``, made inside the shared
    folder): what acts on, and shows, that tab's selected object. Wired by
    :class:`~cepb_annotate.app.tab.Tab`."""

    def __init__(self, gui: viser.GuiApi, shared: SequenceWidgets) -> None:
        self.place_next = gui.add_button("Selected object: placed next", color="teal", order=shared.check.order + 0.3,
                                         hint="Its outcome becomes placed and it goes last in the placing order")
        self.unplace = gui.add_button("Selected object: out of the placing order", color="gray",
                                      order=shared.check.order + 0.6)
        self.override = gui.add_text("Override for the selected object", "", order=shared.as_sequence.order + 0.5,
                                     hint="Why an object placed out of order still counts as placed; empty: no override")
        self._text = ShownText().put

    def show(self, s: Session) -> None:
        """The selected object's buttons and override (lock held, the session viewed by the tab)."""
        w = self
        run = s.run if s.scene_file.runs and s.vision_photo is None else None
        selected = s.selected_instance if run is not None else None
        off = run is None or run.stage != "sequential" or selected is None
        for h in (w.place_next, w.unplace, w.override):
            _put(h, "disabled", off)
        if run is None:
            return
        reason = run.sequence_overrides.get(selected.uid, "") if selected is not None else ""
        self._text("override", w.override, reason, (run.image.id, selected.uid if selected else None, reason))


class SequencePanel:
    """Events and display of Stage 3's shared widgets (one per app)."""

    def __init__(self, app: AppHost, widgets: SequenceWidgets) -> None:
        self.app = app
        self.w = widgets
        self._text = ShownText().put

    def wire(self) -> None:
        w, app = self.w, self.app

        def by_user(fn: Any) -> Any:
            def wrapped(event: Event) -> None:
                if event.client is not None:
                    fn(event)
            return wrapped

        w.sequence.on_update(app.guard(by_user(lambda e: self._typed(e, w.sequence.value)), locked=False))
        w.import_list.on_upload(app.guard(lambda e: self._import(e.client, w.import_list.value), locked=False))
        w.as_sequence.on_click(app.guard(lambda e: app.session.sequence.order_as_sequence()))

    def _typed(self, event: Event, value: str) -> None:
        sequence = self.app.session.sequence
        self.app.after_typing("sequence", event, lambda: sequence.set_sequence(value))

    def _import(self, client: viser.ClientHandle | None, uploaded: viser.UploadedFile) -> None:
        check_upload(uploaded.name, uploaded.content)
        lists = read_pick_sequences(uploaded.content, source=uploaded.name, catalog=self.app.catalog)
        with self.app.lock:
            s = self.app.session
            ids = lists.for_subset(s.run.subset)
            if ids is None:
                raise CepbError(f"{uploaded.name} has no pick sequence for subset {s.run.subset}")
            s.sequence.set_sequence(ids)
            self.app.refresh()
        self.app.notify(client, "Pick sequence imported", f"{len(ids)} objects, from {uploaded.name}", seconds=5)

    def show(self) -> None:
        """Show the current trial's sequence and its check (call with the app's lock held)."""
        w, s = self.w, self.app.session
        if not s.scene_file.runs or s.vision_photo is not None:
            for h in (w.sequence, w.import_list, w.as_sequence):
                _put(h, "disabled", True)
            _put(w.check, "content", "")
            return
        run = s.run
        sequential = run.stage == "sequential"
        for h in (w.sequence, w.import_list, w.as_sequence):
            _put(h, "disabled", not sequential)
        self._text("sequence", w.sequence, view.sequence_text(run, self.app.catalog), (run.image.id, run.sequence))
        _put(w.check, "content", view.sequence_html(run, s.report if sequential else None))
