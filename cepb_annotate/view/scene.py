"""What the browser app draws, computed from the editing state: pure, no viser.

:func:`scene_drawing` turns a run, its occluded fractions and report, the selection
and the draft into arrays in photo pixels: per object a triangulated fill (holes
included), its outline segments, its colour on the occluded-fraction scale
(:func:`cepb_annotate.core.colors.occlusion_colors`, the same scale as the overlay picture),
a label and where to put it, and a ``stack`` (larger = nearer the camera: draw the
front-most object on top); the selected object's vertex handles; the draft polyline.
The table functions return HTML for the control panel with every string that came
from a file escaped, and :func:`g_chart` the data of a uPlot chart of g(x) with each
object as a point on the curve. The functions at the end take a
:class:`~cepb_annotate.session.session.Session` and are what the app calls.

Label anchors (and triangulations, computed only when asked for) are cached per outline,
so a redraw during a vertex drag recomputes them only for the dragged outline.
"""

from __future__ import annotations

import dataclasses
import html
import math
from dataclasses import dataclass
from functools import lru_cache
from typing import Any, Mapping, Sequence

import numpy as np
import shapely
from shapely.geometry import MultiPolygon, Polygon
from shapely.ops import polylabel

from cepb_annotate.core.colors import UNMEASURED_COLOR, occlusion_colors
from cepb_annotate.core.occlusion import outline_to_geometry
from cepb_annotate.core.model import (
    DEFAULT_CONVENTION,
    FAILURE_CAUSES,
    OUTCOME_TEXT,
    Convention,
    Outline,
    Point,
    Run,
)
from cepb_annotate.core.scoring import RunReport, ScoreSummary, g
from cepb_annotate.session.session import Session

DRAFT_COLOR = (255, 0, 255)
SELECTED_OUTLINE = (255, 255, 255)
HANDLE_COLOR = (0, 200, 255)
HANDLE_SELECTED = (255, 80, 0)
"""The handle of the vertex last clicked (what Delete removes)."""
FILL_OPACITY, HIDDEN_OPACITY = 0.4, 0.15
LINE_WIDTH, SELECTED_LINE_WIDTH = 2.0, 4.0


def _same(a: Any, b: Any) -> bool:
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        return a is b or (isinstance(a, np.ndarray) and isinstance(b, np.ndarray) and np.array_equal(a, b))
    return a == b


class _Drawable:
    """Equality by value, arrays included (the app redraws a node only when it changed)."""

    def __eq__(self, other: object) -> bool:
        if type(other) is not type(self) or not dataclasses.is_dataclass(self):
            return NotImplemented
        return all(_same(getattr(self, f.name), getattr(other, f.name)) for f in dataclasses.fields(self))

    __hash__ = None  # type: ignore[assignment]


@dataclass(frozen=True, eq=False)
class InstanceDrawing(_Drawable):
    """One outlined object, ready to draw. Arrays are in photo pixels (x right, y down)."""

    uid: str
    label: str
    """``#<rank> <name> <state>``: plain text (viser labels show text literally)."""
    name: str
    """The catalog name (else the file's label)."""
    state: str
    """``34 %``, ``n/a`` (not measurable) or ``hidden``."""
    label_at: Point
    """Where the label goes: well inside the largest part."""
    color: tuple[int, int, int]
    """The fill: the occluded-fraction colour (grey when it cannot be measured)."""
    opacity: float
    outline: Outline
    segments: np.ndarray
    """(S, 2, 2): every ring's edges, closing edges included."""
    outline_color: tuple[int, int, int]
    line_width: float
    """Screen pixels; the selected object's outline is wider and white."""
    rank: int
    stack: int
    """0 for the back-most; the front-most has the largest: give the node z = stack * epsilon."""
    occlusion: float | None
    hidden: bool
    selected: bool

    @property
    def fill(self) -> tuple[np.ndarray, np.ndarray]:
        """(V, 2) float vertices and (F, 3) int triangles covering the outline exactly, holes
        left out: for a client that draws fills as meshes. Computed on demand (and cached per
        outline), so a drag step pays nothing for it when fills are drawn another way."""
        return triangulate(self.outline)


@dataclass(frozen=True, eq=False)
class VertexHandles(_Drawable):
    """The selected object's vertices, to draw as draggable handles."""

    uid: str
    points: tuple[Point, ...]
    where: tuple[tuple[int, int, int], ...]
    """(part, ring, index) of each point: what a dragged handle moves."""


@dataclass(frozen=True, eq=False)
class DraftDrawing(_Drawable):
    """The outline being drawn."""

    points: np.ndarray
    """(N, 2) the points placed so far."""
    segments: np.ndarray
    """(N-1, 2, 2) the open polyline."""
    closing: np.ndarray | None
    """(2, 2) the edge closing would add (None below 3 points)."""
    color: tuple[int, int, int] = DRAFT_COLOR


@dataclass(frozen=True, eq=False)
class SceneDrawing(_Drawable):
    instances: tuple[InstanceDrawing, ...]
    """Back to front (``stack`` 0 first); objects without a usable outline are left out."""
    handles: VertexHandles | None
    draft: DraftDrawing | None


# --- geometry to arrays (cached per outline) ---------------------------------------------


@lru_cache(maxsize=4096)
def triangulate(outline: Outline) -> tuple[np.ndarray, np.ndarray]:
    """Vertices (V, 2) and faces (F, 3) covering the outline's valid geometry, holes excluded.

    The triangles' total area equals :func:`cepb_annotate.core.occlusion.outline_area`. A
    self-crossing outline is triangulated as the validity policy repairs it.
    """
    geom = outline_to_geometry(outline)
    polys = [p for p in shapely.get_parts(geom) if isinstance(p, Polygon) and not p.is_empty]
    tris = [t for p in polys for t in shapely.get_parts(shapely.constrained_delaunay_triangles(p)) if t.area > 0]
    if not tris:
        return np.zeros((0, 2)), np.zeros((0, 3), dtype=np.int32)
    corners = np.array([np.asarray(t.exterior.coords)[:3] for t in tris]).reshape(-1, 2)
    vertices, inverse = np.unique(corners, axis=0, return_inverse=True)
    faces = inverse.reshape(-1, 3).astype(np.int32)
    vertices.setflags(write=False)
    faces.setflags(write=False)
    return vertices, faces


@lru_cache(maxsize=4096)
def label_anchor(outline: Outline) -> Point:
    """A point well inside the outline's largest part (the vertices' mean when none is usable)."""
    geom = outline_to_geometry(outline)
    if geom.is_empty:
        pts = np.array([p for part in outline for ring in part for p in ring], dtype=float).reshape(-1, 2)
        return (float(pts[:, 0].mean()), float(pts[:, 1].mean())) if len(pts) else (0.0, 0.0)
    biggest = max(geom.geoms, key=lambda p: p.area) if isinstance(geom, MultiPolygon) else geom
    if not isinstance(biggest, Polygon):  # outline_to_geometry gives (Multi)Polygons only
        return (float(biggest.centroid.x), float(biggest.centroid.y))
    tolerance = max(math.sqrt(biggest.area) / 50.0, 0.5)
    p = polylabel(biggest, tolerance)
    return (float(p.x), float(p.y))


@lru_cache(maxsize=4096)
def _segments(outline: Outline) -> np.ndarray:
    rings = [np.asarray(ring, dtype=float) for part in outline for ring in part if len(ring) >= 2]
    segments = (
        np.concatenate([np.stack([r, np.concatenate([r[1:], r[:1]])], axis=1) for r in rings])
        if rings
        else np.zeros((0, 2, 2))
    )
    segments.setflags(write=False)
    return segments


def percent(x: float | None) -> str:
    """An occluded fraction for display: ``37 %``; ``n/a`` when unknown."""
    return "n/a" if x is None else f"{100 * x:.0f} %"


def scene_drawing(
    run: Run,
    fractions: Mapping[str, float],
    report: RunReport | None,
    selected: str | None = None,
    draft: Sequence[Point] | None = None,
) -> SceneDrawing:
    """Everything the photo view draws for one run."""
    names = {o.uid: o.name for o in report.objects} if report is not None else {}
    # Back to front: the larger rank first; within a tie, the list order.
    order = sorted((i for i in run.instances if i.outline), key=lambda i: -i.depth)
    xs = [1.0 if inst.hidden else fractions.get(inst.uid) for inst in order]
    ramp = occlusion_colors([0.0 if x is None else x for x in xs]) if order else ()  # one call: it is not cheap
    drawings = []
    for stack, (inst, x) in enumerate(zip(order, xs)):
        color = UNMEASURED_COLOR if x is None else (int(ramp[stack][0]), int(ramp[stack][1]), int(ramp[stack][2]))
        state = "hidden" if inst.hidden else percent(x)
        chosen = inst.uid == selected
        drawings.append(
            InstanceDrawing(
                uid=inst.uid,
                label=f"#{inst.depth} {names.get(inst.uid) or inst.label} {state}",
                name=names.get(inst.uid) or inst.label,
                state=state,
                label_at=label_anchor(inst.outline),
                color=color,
                opacity=HIDDEN_OPACITY if inst.hidden else FILL_OPACITY,
                outline=inst.outline,
                segments=_segments(inst.outline),
                outline_color=SELECTED_OUTLINE if chosen else color,
                line_width=SELECTED_LINE_WIDTH if chosen else LINE_WIDTH,
                rank=inst.depth,
                stack=stack,
                occlusion=x,
                hidden=inst.hidden,
                selected=chosen,
            )
        )
    return SceneDrawing(
        instances=tuple(drawings),
        handles=vertex_handles_of(run, selected),
        draft=draft_drawing(draft) if draft is not None else None,
    )


def vertex_handles_of(run: Run, selected: str | None) -> VertexHandles | None:
    inst = next((i for i in run.instances if i.uid == selected), None)
    if inst is None or not inst.outline:
        return None
    where = tuple((p, r, k) for p, part in enumerate(inst.outline) for r, ring in enumerate(part) for k in range(len(ring)))
    return VertexHandles(inst.uid, tuple(inst.outline[p][r][k] for p, r, k in where), where)


def draft_drawing(draft: Sequence[Point]) -> DraftDrawing:
    pts = np.asarray(draft, dtype=float).reshape(-1, 2)
    segments = np.stack([pts[:-1], pts[1:]], axis=1) if len(pts) >= 2 else np.zeros((0, 2, 2))
    closing = np.stack([pts[-1], pts[0]]) if len(pts) >= 3 else None
    return DraftDrawing(points=pts, segments=segments, closing=closing)


# --- panels -------------------------------------------------------------------------------


_MARKDOWN = str.maketrans({c: f"&#{ord(c)};" for c in "|`[]*_~\\"})


def esc(value: Any) -> str:
    """Text from a file (or anything), safe inside HTML and Markdown: no tag, no link, no emphasis."""
    return html.escape(str(value), quote=True).translate(_MARKDOWN)


def _num(value: float | None, digits: int = 2) -> str:
    return "—" if value is None else f"{value:.{digits}f}"


OUTCOME_KEYS: Mapping[str, str | None] = {
    "P": "placed",
    **{str(k): cause for k, cause in enumerate(FAILURE_CAUSES, start=1)},
    str(len(FAILURE_CAUSES) + 1): "not_attempted",
    "0": None,
}
"""The keys that record the selected object's outcome: P placed, 1-8 the failure causes
(in the spec's order), 9 not attempted, 0 clears it."""

OUTCOME_SHORT: Mapping[str, str] = {
    "placed": "placed",
    "path_planning_failed": "no path planned",
    "path_not_followed": "path not followed",
    "grasp_failed": "grasp failed",
    "dropped": "dropped",
    "fell_or_broke": "fell off / broke",
    "system_blocked": "system blocked",
    "wrong_detection": "wrong detection",
    "sequence_not_respected": "sequence not kept",
    "not_attempted": "not attempted",
}
"""Each outcome in a few words, for the table's outcome control (the full text is its tooltip)."""


def outcome_choice(outcome: str | None) -> str:
    """An outcome as the table's control lists it, with its key: ``3 grasp failed``, ``P placed``."""
    key = next(k for k, v in OUTCOME_KEYS.items() if v == outcome)
    return f"{key} {OUTCOME_SHORT[outcome]}" if outcome is not None else "— (no outcome)"


def send_js(channel: str, action: str, value: str) -> str:
    """An ``onclick``/``onchange`` attribute value sending ``"<action> <uid> <value>"`` to the
    app's row channel (a hidden viser button group: viser 1.1.1 exposes its message sender
    as ``window.__viserMutable.sendMessage``). ``value`` is a JavaScript expression; the uid
    is read from the element's ``data-uid``, so no text from a file is ever part of the script."""
    uuid = html.escape(channel, quote=True)
    return (f"window.__viserMutable.sendMessage({{type:'GuiUpdateMessage',uuid:'{uuid}',"
            f"updates:{{value:'{action} '+this.closest('[data-uid]').dataset.uid+' '+{value}}}}})")


SELECT_VALUE = "''"
"""The (empty) value part of a row's select message."""


def _outcome_select(uid: str, outcome: str | None, channel: str) -> str:
    options = "".join(
        f"<option value='{key or 'none'}'{' selected' if key == outcome else ''} "
        f"title='{esc(OUTCOME_TEXT[key]) if key else ''}'>{esc(outcome_choice(key))}</option>"
        for key in (None, "placed", *FAILURE_CAUSES, "not_attempted")
    )
    return (f"<select aria-label='outcome' data-uid='{esc(uid)}' style='font-size:1em;width:100%' "
            f"onclick='event.stopPropagation()' onchange=\"{send_js(channel, 'outcome', 'this.value')}\">"
            f"{options}</select>")


SELECTED_ROW_STYLE = "font-weight:bold;background:rgba(32,110,180,0.18)"
"""How the selected object's row (objects table) and entry (depth list) are marked."""


def selection_style(uid: str) -> str:
    """A style sheet marking one object's row in the objects table and its entry in the depth
    list (each tab marks its own selection in the tables every tab shares). The uid is
    escaped as CSS (every character but letters and digits as a hex escape)."""
    quoted = "".join(c if c.isascii() and c.isalnum() else f"\\{ord(c):x} " for c in uid)
    rule = " !important;".join(SELECTED_ROW_STYLE.split(";")) + " !important"
    return f"<style>tr[data-uid='{quoted}'],span[data-uid='{quoted}']{{{rule}}}</style>"


def objects_table_html(report: RunReport, selected: str | None = None, channel: str | None = None,
                       recorded: Mapping[str, str] | None = None) -> str:
    """The objects table: rank, name, difficulty, occluded %, g, outcome (front to back).

    With the app's row ``channel`` (see :func:`send_js`) a click on a row selects its
    object and each row's outcome is a control showing and recording the outcome in
    ``recorded`` (the run's outcomes as recorded; an object without one is not attempted).
    """
    rows = []
    for o in sorted(report.objects, key=lambda o: (o.depth_rank, o.uid)):
        name = o.name if o.name is not None else f"{o.label} (not in the catalog)"
        occ = "hidden" if o.hidden else percent(o.occlusion)
        chosen = o.uid == selected
        style = "font-weight:bold;background:rgba(32,110,180,0.18);" if chosen else ""
        if channel is None:
            outcome = esc(OUTCOME_TEXT.get(o.outcome, o.outcome) if o.outcome is not None else "—")
            rows.append(f"<tr style='{style}'><td>{o.depth_rank}</td><td>{esc(name)}</td><td>{_num(o.difficulty)}</td>"
                        f"<td>{occ}</td><td>{_num(o.g, 3)}</td><td>{outcome}</td></tr>")
            continue
        rows.append(
            f"<tr data-uid='{esc(o.uid)}' style='{style}cursor:pointer;height:1.9em' title='click to select' "
            f"onclick=\"{send_js(channel, 'select', SELECT_VALUE)}\"><td>{o.depth_rank}</td>"
            f"<td style='overflow:hidden;text-overflow:ellipsis' title='{esc(name)}'>{esc(name)}</td>"
            f"<td>{_num(o.difficulty)}</td><td>{occ}</td><td>{_num(o.g, 3)}</td>"
            f"<td>{_outcome_select(o.uid, (recorded or {}).get(o.uid), channel)}</td></tr>"
        )
    if not rows:
        rows.append('<tr><td colspan="6">No object outlined yet.</td></tr>')
    head = "<tr><th title='depth rank: 1 = on top of the pile'>rank</th><th>object</th><th>d</th><th>occluded</th><th>g</th><th>outcome</th></tr>"
    if channel is None:
        return f'<table style="width:100%;font-size:0.85em">{head}{"".join(rows)}</table>'
    # Fixed column widths and one line per row: recording an outcome never moves a row or a control.
    cols = "".join(f"<col style='width:{w}'>" for w in ("2.6em", "auto", "2.6em", "4.2em", "3em", "9.5em"))
    return (f"<table style='width:100%;font-size:0.85em;table-layout:fixed;border-collapse:collapse;"
            f"white-space:nowrap'><colgroup>{cols}</colgroup>{head}{''.join(rows)}</table>")


def numbers_html(report: RunReport, summary: ScoreSummary | None = None) -> str:
    """The scene's numbers; with a summary, the means over trials too."""
    r = report
    rows = [
        ("clutter factor γ", _num(r.gamma, 4)),
        ("clutter", "—" if r.clutter_percentage is None else f"{r.clutter_percentage:.1f} %"),
        ("scene difficulty D", _num(r.scene_difficulty)),
        ("achievable maximum s<sub>F,max</sub>", _num(r.max_score)),
        ("isolated score s<sub>I</sub>", _num(r.isolated_score)),
        ("clutter score s<sub>F</sub>", _num(r.score)),
        ("normalised s<sub>F</sub>/s<sub>F,max</sub>", _num(r.normalized_score, 3)),
        ("timed score s<sub>F</sub>(t)", _num(r.timed_score)),
    ]
    if r.time_limit_s is not None:
        rows.append(("time limit T", f"{r.time_limit_s:.0f} s"))
    if summary is not None and len(summary.runs) > 1:
        rows.append((f"mean s<sub>F</sub> over {len(summary.runs)} trials", _num(summary.mean_score)))
        rows.append(("mean maximum", _num(summary.mean_max_score)))
        if summary.mean_timed_score is not None:
            rows.append(("mean timed score", _num(summary.mean_timed_score)))
    body = "".join(f"<tr><td>{k}</td><td style='text-align:right'>{v}</td></tr>" for k, v in rows)
    name = esc(r.convention.name)
    return f'<table style="width:100%;font-size:0.85em">{body}</table><small>convention {name}</small>'


def occlusion_legend_html() -> str:
    """The occluded-fraction scale of the photo's hatching and outlines, 0 % to 100 %."""
    stops = occlusion_colors([k / 10 for k in range(11)])
    gradient = ", ".join(f"rgb({r},{g},{b}) {10 * k}%" for k, (r, g, b) in enumerate(stops))
    return ("<div style='font-size:0.8em'>Hatching and outline colour: occluded fraction "
            f"<div style='height:0.8em;border:1px solid #555;background:linear-gradient(to right, {gradient})'></div>"
            "<div style='display:flex;justify-content:space-between'><span>0 %</span><span>25 %</span>"
            "<span>50 %</span><span>75 %</span><span>100 %</span></div></div>")


def trial_warnings(run: Run) -> tuple[str, ...]:
    """What the app says about the trial itself, above the scene's checks: an unset subset."""
    if run.subset is None:
        return ("The subset of this trial is not set: choose it in the Run tab (the object list, the objects "
                "missing from the subset and the submission need it).",)
    return ()


def warnings_html(warnings: Sequence[str]) -> str:
    if not warnings:
        return "<small>No warnings.</small>"
    return "<ul style='font-size:0.85em;padding-left:1.2em'>" + "".join(f"<li>{esc(w)}</li>" for w in warnings) + "</ul>"


def depth_list_html(run: Run, fractions: Mapping[str, float], selected: str | None = None,
                    channel: str | None = None) -> str:
    """Front to back, one line per rank; tied objects share a line (they occlude each other).
    With the app's row ``channel`` (:func:`send_js`) a click on an object selects it."""
    by_rank: dict[int, list[str]] = {}
    for inst in run.instances:
        x = 1.0 if inst.hidden else fractions.get(inst.uid)
        text = f"{esc(inst.label)} ({'hidden' if inst.hidden else percent(x)})"
        if inst.uid == selected:
            text = f"<b style='background:rgba(32,110,180,0.18)'>{text}</b>"
        if channel is not None:
            text = (f"<span data-uid='{esc(inst.uid)}' style='cursor:pointer' title='click to select' "
                    f"onclick=\"{send_js(channel, 'select', SELECT_VALUE)}\">{text}</span>")
        by_rank.setdefault(inst.depth, []).append(text)
    if not by_rank:
        return "<small>No object yet.</small>"
    lines = []
    for rank in sorted(by_rank):
        tie = " <small>(tied)</small>" if len(by_rank[rank]) > 1 else ""
        lines.append(f"<li value='{rank}'>{' = '.join(by_rank[rank])}{tie}</li>")
    return "<small>front</small><ol style='font-size:0.85em;padding-left:1.6em'>" + "".join(lines) + "</ol><small>back</small>"


@dataclass(frozen=True, eq=False)
class GChart:
    """A uPlot chart of g(x): ``data`` is (x, curve, objects) on one shared x axis."""

    data: tuple[np.ndarray, np.ndarray, np.ndarray]
    """x in 0..1 (the curve's grid merged with the objects' x), g(x), and g at the objects' x (NaN elsewhere)."""
    labels: tuple[str, ...]
    """The objects plotted, in the order of their x (plain text)."""
    series: tuple[dict[str, Any], ...]
    """uPlot series options: x, the curve (a line), the objects (points only)."""


def g_chart(report: RunReport, convention: Convention = DEFAULT_CONVENTION, *, samples: int = 101) -> GChart:
    xs = sorted((1.0 if o.hidden or o.occlusion is None else o.occlusion, o.name or o.label) for o in report.objects
                if o.hidden or o.occlusion is not None)
    grid = np.linspace(0.0, 1.0, samples)
    x = np.union1d(grid, np.array([v for v, _ in xs], dtype=float))
    curve = np.array([g(v, convention) for v in x])
    points = np.full(len(x), np.nan)
    for v, _ in xs:
        points[np.searchsorted(x, v)] = g(v, convention)
    series = (
        {"label": "occluded fraction x"},
        {"label": "g(x)", "stroke": "#206eb4", "width": 2, "points": {"show": False}},
        {"label": "objects", "stroke": "#d62728", "width": 0, "points": {"show": True, "size": 8, "fill": "#d62728"}},
    )
    return GChart((x, curve, points), tuple(label for _, label in xs), series)


# --- from a session: what the app calls -----------------------------------------------------


def session_drawing(session: Session) -> SceneDrawing:
    """:func:`scene_drawing` of a :class:`~cepb_annotate.session.session.Session`'s current trial."""
    return scene_drawing(session.run, session.fractions, session.report, session.selected, session.draft)


@dataclass(frozen=True)
class Tables:
    """The control panel's read-only content for the current trial (HTML, escaped)."""

    objects_html: str
    """The objects table, its rows selecting and recording outcomes through the app's row channel."""
    numbers_html: str
    warnings_html: str
    depth_html: str
    chart: GChart


def tables(session: Session, channel: str | None = None) -> Tables:
    """The panel's tables of the current trial (EditError when there is none); ``channel``
    is the app's row channel (:func:`send_js`): rows of the objects table and the depth
    list then select their object."""
    report = session.run_report(session.current)
    return Tables(
        objects_html=objects_table_html(report, session.selected, channel, session.run.outcomes),
        numbers_html=numbers_html(report, session.summary),
        warnings_html=warnings_html((*trial_warnings(session.run), *session.warnings)),
        depth_html=depth_list_html(session.run, session.fractions, session.selected, channel),
        chart=g_chart(report, session.scene_file.convention),
    )
