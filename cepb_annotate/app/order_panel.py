"""The Depth tab's "Suggest order": the order the photo and the depth image suggest, beside
the current one, the pairs worth a look, and the score's range beside the live numbers.

:class:`OrderWidgets` are the widgets (made inside the Depth tab by
:class:`~cepb_annotate.app.panels.Panels`); :class:`OrderSuggester` is the part of the
shell that wires them: it computes the suggestion (:func:`cepb_annotate.core.order_report.order_report`)
outside the lock, applies it or flips one pair as one undo step, highlights a pair's
overlap on the photo, and keeps the range of γ, D and the maximum over the unsure pairs
of the *current* order beside the live numbers. Alt+Shift-click on an overlap flips
the two front-most objects there. The text comes from :mod:`cepb_annotate.view.order`.

The depth image of a trial is the one found beside the session's input (the rule of
:mod:`cepb_annotate.formats.companions`) or the one uploaded here; it is kept for the
session's life, not in the session file (it is an input, as the photo file is).
"""

from __future__ import annotations

import logging
import threading
from typing import Any

import numpy as np
import viser

from cepb_annotate.app.canvas import Redrawn
from cepb_annotate.app.host import AppHost
from cepb_annotate.core import editing
from cepb_annotate.core.errors import CepbError
from cepb_annotate.core.model import Run
from cepb_annotate.core.order_report import OrderReport, flipped, order_report
from cepb_annotate.core.scoring import scored_instances
from cepb_annotate.core.uncertainty import ScoreRange, score_range
from cepb_annotate.formats.companions import depth_beside
from cepb_annotate.formats.depth import read_depth
from cepb_annotate.formats.images import read_photo
from cepb_annotate.view import order as view

log = logging.getLogger("cepb_annotate.app.shell")

LIVE_EXACT_LIMIT = 6
"""Live, the range is exact for up to this many pairs (64 orders), bounded beyond."""
HIGHLIGHT = (230, 73, 128)
Z_HIGHLIGHT = 0.008
"""Above the fills and outlines, below the handles."""


class OrderWidgets:
    """The widgets of "Suggest order", made in the current GUI container."""

    def __init__(self, gui: viser.GuiApi) -> None:
        with gui.add_folder("Suggest order"):
            gui.add_markdown("<small>Reads the photo (and the depth image, when there is one) where outlines "
                             "overlap. Alt+Shift-click an overlap on the photo to flip its two objects.</small>")
            self.suggest = gui.add_button("Suggest order", color="teal",
                                          hint="Which object of each overlapping pair is in front, and how sure")
            self.depth_upload = gui.add_upload_button("Depth image (16-bit PNG)", color="gray",
                                                      hint="Aligned to this trial's photo, 0 = no reading")
            self.summary = gui.add_markdown("")
            self.pairs = gui.add_html("")
            self.apply = gui.add_button("Apply the suggested order", color="green", disabled=True,
                                        hint="One undo step (Z)")
            self.flip = gui.add_button("Flip the highlighted pair", color="gray", disabled=True)
            self.mark = gui.add_button("Mark the highlighted pair unsure", color="gray", disabled=True,
                                       hint="Count it in the range beside the numbers")
            self.ranks = gui.add_html("")
            # The pair rows send "show <front>\t<back> " here (see view.order.pairs_html).
            self.channel = gui.add_button_group("order pairs", ("show",), visible=False)
            self.channel_id: str = self.channel._impl.uuid
            """The widget id the rows' messages are addressed to (viser 1.1.1 keeps it in ``_impl``)."""


class OrderSuggester:
    """State and events of "Suggest order" (one per app)."""

    def __init__(self, app: AppHost, widgets: OrderWidgets, range_line: viser.GuiMarkdownHandle) -> None:
        self.app = app
        self.w = widgets
        self.range_line = range_line
        self.report: OrderReport | None = None
        self._report_key: tuple[Any, ...] | None = None
        """What the suggestion was computed from (the trial and its outlines)."""
        self.shown: frozenset[str] | None = None
        """The pair whose overlap is highlighted."""
        self.marked: set[frozenset[str]] = set()
        self.depths: dict[int, np.ndarray] = {}
        """Per image id, the trial's depth image (found beside the input, or uploaded)."""
        self._looked_beside: set[int] = set()
        self._range: tuple[tuple[Any, ...], ScoreRange] | None = None
        self._highlight: Redrawn[viser.LineSegmentsHandle] = Redrawn()
        self._busy = threading.Lock()

    def wire(self) -> None:
        w, app = self.w, self.app
        w.suggest.on_click(app.guard(lambda e: self._suggest(e.client), locked=False))
        w.apply.on_click(app.guard(lambda e: self._apply()))
        w.flip.on_click(app.guard(lambda e: self._flip_shown()))
        w.mark.on_click(app.guard(lambda e: self._toggle_mark()))
        w.channel.on_click(app.guard(lambda e: self._row(w.channel.value)))
        w.depth_upload.on_upload(app.guard(lambda e: self._upload_depth(e.client), locked=False))
        app.server.scene.on_click(modifier="alt+shift")(app.guard(self._flip_click))

    # --- the suggestion ---------------------------------------------------------------

    def _key(self, run: Run) -> tuple[Any, ...]:
        return (run.image.id, tuple((i.uid, i.outline, i.hidden, i.catalog_id) for i in run.instances))

    @property
    def stale(self) -> bool:
        s = self.app.session
        return self.report is not None and (not s.scene_file.runs or self._report_key != self._key(s.run))

    def _pictures(self, run: Run, photo: bytes | None) -> tuple[np.ndarray | None, np.ndarray | None]:
        rgb = None
        if photo is not None:
            try:
                pixels = read_photo(photo, name=run.image.file_name).pixels
            except CepbError:
                pixels = None
            if pixels is not None and (pixels.shape[1], pixels.shape[0]) == (run.image.width, run.image.height):
                rgb = pixels
        depth = self.depths.get(run.image.id)
        if depth is None and run.image.id not in self._looked_beside:
            self._looked_beside.add(run.image.id)
            for source in self.app.session.inputs:
                found = depth_beside(source, run.image.file_name)
                if found is None:
                    continue
                try:
                    candidate = read_depth(found.read_bytes(), name=str(found))
                except (CepbError, OSError):
                    continue
                if candidate.shape == (run.image.height, run.image.width):
                    depth = self.depths[run.image.id] = candidate
                    break
        return rgb, depth

    def depth_of(self, run: Run) -> np.ndarray | None:
        """The trial's depth image (found beside the input, or uploaded), or None; the
        assist reads it too."""
        return self._pictures(run, None)[1]

    def _suggest(self, client: viser.ClientHandle | None) -> None:
        """Compute outside the lock (a second or two on a cluttered trial); keep it if the
        trial's outlines did not change meanwhile."""
        app = self.app
        if not self._busy.acquire(blocking=False):
            return  # already computing
        try:
            with app.lock:
                s = app.session
                if not s.scene_file.runs:
                    raise CepbError("there is no trial to order: open a photo or a scene file first")
                run = s.run
                photo = s.photo(run.image.id)
                convention = s.scene_file.convention
                key = self._key(run)
            rgb, depth = self._pictures(run, photo)
            report = order_report(run, app.catalog, rgb, depth, convention=convention,
                                  marked=self.marked)
            with app.lock:
                if app.session.scene_file.runs and self._key(app.session.run) == key:
                    self.report, self._report_key = report, key
                    self.shown = None
                app.refresh(force=True)
            if rgb is None and depth is None:
                app.notify(client, "Nothing to look at", "This trial has no readable photo and no depth image: "
                           "the order is kept. Upload a depth image, or open the photo.", color="yellow")
        finally:
            self._busy.release()

    def _upload_depth(self, client: viser.ClientHandle | None) -> None:
        upload = self.w.depth_upload.value
        depth = read_depth(upload.content, name=upload.name)
        with self.app.lock:
            s = self.app.session
            if not s.scene_file.runs:
                raise CepbError("open a trial first; a depth image belongs to a trial's photo")
            image = s.run.image
            if depth.shape != (image.height, image.width):
                raise CepbError(f"{upload.name}: the depth image is {depth.shape[1]} x {depth.shape[0]} px, the "
                                f"photo {image.width} x {image.height}: it must be aligned to the photo")
            self.depths[image.id] = depth
        self.app.notify(client, "Depth image added", f"{upload.name} is used for {image.file_name}'s order.",
                        color="green", seconds=5)
        self._suggest(client)

    # --- acting on it -------------------------------------------------------------------

    def _need_report(self) -> OrderReport:
        if self.report is None or self.stale:
            raise CepbError("press Suggest order first (the outlines changed since the last suggestion)"
                            if self.report is not None else "press Suggest order first")
        return self.report

    def _apply(self) -> None:
        report = self._need_report()
        self.app.session.set_ranks(report.suggestion.ranks, "apply the suggested order")

    def _pair_now(self, pair: frozenset[str]) -> tuple[str, str]:
        """The pair as (front, back) in the current order (ties: as the suggestion has it)."""
        run = self.app.session.run
        a, b = sorted(pair)
        if self.report is not None and (p := self.report.suggestion.pair(a, b)) is not None:
            a, b = p.front, p.back
        ra, rb = run.instance(a).depth, run.instance(b).depth
        return (a, b) if ra <= rb else (b, a)

    def flip(self, pair: frozenset[str]) -> None:
        """Put the pair's back object in front of its front one: one undo step."""
        s = self.app.session
        front, back = self._pair_now(pair)
        run = flipped(s.run, front, back)
        names = {u: s.run.instance(u).label for u in (front, back)}
        s.set_ranks({i.uid: i.depth for i in run.instances}, f"{names[back]} in front of {names[front]}")

    def _flip_shown(self) -> None:
        if self.shown is None:
            raise CepbError("click a pair in the list first")
        self.flip(self.shown)

    def _toggle_mark(self) -> None:
        if self.shown is None:
            raise CepbError("click a pair in the list first")
        self.marked ^= {self.shown}
        self.app.refresh(force=True)

    def _row(self, message: str) -> None:
        action, _, rest = message.partition(" ")
        pair = view.parse_pair(rest[:-1] if rest.endswith(" ") else rest)
        if action == "show" and pair is not None:
            key = frozenset(pair)
            self.shown = None if self.shown == key else key
            self.app.refresh(force=True)

    def _flip_click(self, event: viser.SceneClickEvent) -> None:
        app = self.app
        s = app.session
        if not s.scene_file.runs or s.draft is not None:
            return
        p = app.drawer.frame.ray_to_pixel(event.ray_origin, event.ray_direction)
        if p is None:
            return
        scored = {i.uid for i in scored_instances(s.run, app.catalog) if not i.hidden}
        under = [u for u in editing.objects_at(s.run, *p) if u in scored]
        if len(under) < 2:
            raise CepbError("Alt+Shift-click where two outlines overlap to flip their order")
        by_rank = sorted(under, key=lambda u: (s.run.instance(u).depth, under.index(u)))
        pair = frozenset(by_rank[:2])
        self.flip(pair)
        self.shown = pair

    # --- showing it ---------------------------------------------------------------------

    def current_range(self) -> ScoreRange | None:
        """The range over the unsure and marked pairs, for the current order (cached)."""
        s = self.app.session
        if self.report is None or self.stale or not s.scene_file.runs:
            return None
        run = s.run
        live = {i.uid for i in run.instances}
        pairs = sorted({(p.front, p.back) for p in self.report.unsure}
                       | {self._pair_now(k) for k in self.marked if k <= live})
        key = (self._key(run), tuple((i.uid, i.depth) for i in run.instances), tuple(pairs),
               s.scene_file.convention)
        if self._range is None or self._range[0] != key:
            self._range = (key, score_range(run, self.app.catalog, pairs, s.scene_file.convention,
                                            exact_limit=LIVE_EXACT_LIMIT))
        return self._range[1]

    def show(self) -> None:
        """Fill the widgets (lock held; called by the shell's refresh)."""
        w, s = self.w, self.app.session
        has = self.report is not None and bool(s.scene_file.runs)
        if not has:
            w.summary.content = ""
            w.pairs.content = ""
            w.ranks.content = ""
        else:
            assert self.report is not None
            run = s.run
            w.summary.content = view.summary_markdown(self.report, run, stale=self.stale)
            w.pairs.content = view.pairs_html(self.report, run, self.app.catalog, marked=self.marked,
                                              shown=self.shown, channel=w.channel_id)
            w.ranks.content = view.ranks_html(self.report, run, self.app.catalog)
        fresh = has and not self.stale
        w.apply.disabled = not fresh
        w.flip.disabled = w.mark.disabled = not fresh or self.shown is None
        if self.shown is not None:
            w.mark.label = ("Unmark the highlighted pair" if self.shown in self.marked
                            else "Mark the highlighted pair unsure")
        self.range_line.content = view.range_markdown(self.current_range()) if s.scene_file.runs else ""

    def draw(self) -> None:
        """The highlighted pair's overlap on the photo (lock held; called with the scene)."""
        pair = None
        if self.report is not None and not self.stale and self.shown is not None:
            a, b = sorted(self.shown)
            pair = self.report.suggestion.pair(a, b)
        frame = self.app.drawer.frame
        key = None if pair is None else (pair.key, pair.overlap, frame)

        def make() -> viser.LineSegmentsHandle | None:
            segments = [] if pair is None else [np.array([ring[k], ring[(k + 1) % len(ring)]])
                                                for part in pair.overlap for ring in part for k in range(len(ring))]
            if not segments:
                return None
            points = frame.to_world(np.concatenate(segments)).reshape(-1, 2, 3)
            colors = np.tile(np.array(HIGHLIGHT, np.uint8), (len(points), 2, 1))
            return self.app.server.scene.add_line_segments(
                "/order/overlap", points, colors=colors, thickness=5.0, thickness_units="screen",
                position=(0.0, 0.0, Z_HIGHLIGHT))

        self._highlight.show(key, make)
