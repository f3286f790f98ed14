"""The Picking grid of the Phases tab, and a phase trial's numbers, as HTML (pure, no viser).

:func:`grid_html` lays a Picking or UnknownPicking trial's attempts out as a table: one
row per object and configuration, one column per position (the middle, then the four
corners), each cell one attempt showing its outcome by its key (**P** placed, **1**-**8**
the failure causes in the spec's order, **9** not attempted; the keys of the objects
table, :data:`cepb_annotate.view.scene.OUTCOME_KEYS`) and a colour. The cells take the
keyboard focus: the arrow keys and Tab move it, an outcome key records the attempt and
moves on to the next cell, 0 clears it; Z and Y stay the app's undo and redo, and no
other letter reaches the app's keys while a cell has the focus. The keys
are handled on the page (a cell's key never reaches the app's hotkeys or the camera) and
sent to the app's grid channel as ``outcome <trial>:<row>.<column> <outcome>`` (``none``
clears; on an empty cell it adds the attempt) or ``delete <trial>:<row>.<column> ``; a
cell taking the focus sends ``focus <trial>:<row>.<column> ``. Cells are named by their
place in the grid (:func:`grid_rows`), which an added or removed attempt does not move.
The page keeps the focused cell across redraws. No text from a file is part of a script,
and every string from a file is escaped.
"""

from __future__ import annotations

import html
import json
from collections.abc import Sequence
from dataclasses import dataclass

from cepb_annotate.core.catalog import Catalog
from cepb_annotate.core.model import OUTCOME_TEXT, POSITION_TEXT, POSITIONS, Attempt, PickingTrial
from cepb_annotate.core.phases import PhaseTrialReport
from cepb_annotate.core.picking import allowed_outcomes
from cepb_annotate.view.scene import OUTCOME_KEYS, OUTCOME_SHORT, esc

POSITION_HEAD = {"middle": "middle", "front_left": "front left", "front_right": "front right",
                 "back_left": "back left", "back_right": "back right"}
"""The grid's column heads."""

_COLOURS = {"placed": "#b2f2bb", "not_attempted": "#dee2e6", None: "#ffffff"}
_FAILURE = "#ffc9c9"

_KEY_OF = {outcome: key for key, outcome in OUTCOME_KEYS.items()}


@dataclass(frozen=True)
class GridRow:
    """One row of the grid: an object in one configuration (``again`` > 0: a cell tried again)."""

    catalog_id: int
    configuration: str | None
    again: int
    cells: tuple[int | None, ...]
    """Per position (in :data:`POSITIONS` order), the attempt's index in the trial, or None."""


def grid_rows(attempts: Sequence[Attempt]) -> tuple[GridRow, ...]:
    """The attempts laid out by object and configuration (rows, in the order they first
    appear) and position (columns); an attempt at a cell already taken starts a row below."""
    rows: dict[tuple[int, str | None, int], list[int | None]] = {}
    for k, a in enumerate(attempts):
        col = POSITIONS.index(a.position)
        again = 0
        while True:
            cells = rows.setdefault((a.catalog_id, a.configuration, again), [None] * len(POSITIONS))
            if cells[col] is None:
                cells[col] = k
                break
            again += 1
    return tuple(GridRow(obj, conf, again, tuple(cells)) for (obj, conf, again), cells in rows.items())


def _send(channel: str, message: str) -> str:
    return (f"window.__viserMutable.sendMessage({{type:'GuiUpdateMessage',uuid:{json.dumps(channel)},"
            f"updates:{{value:{message}}}}})")


def _keys_js(channel: str, phase: str) -> str:
    """The grid's ``onkeydown``: arrows move; an outcome key the phase records sends it and
    moves on (a key it does not record is sent, for the app to say why, and stays);
    Delete or Backspace removes the attempt; any other letter is kept from the app's keys
    (N would start an outline), except Z and Y, undo and redo."""
    keys = json.dumps({k.lower(): (v or "none") for k, v in OUTCOME_KEYS.items()})
    allowed = json.dumps(["none", *allowed_outcomes(phase)])
    send = _send(channel, "a+' '+g.dataset.cepbGrid+':'+t.dataset.cell+' '+o")
    return (
        "(function(e){var t=e.target;if(!t||!t.dataset||t.dataset.cell===undefined)return;"
        "if(e.ctrlKey||e.metaKey||e.altKey)return;"
        "var g=t.closest('[data-cepb-grid]');var cells=Array.from(g.querySelectorAll('td[data-cell]'));"
        "var r=+t.dataset.r,c=+t.dataset.c;"
        "function go(n){if(n){window.__cepbCell=g.dataset.cepbGrid+':'+n.dataset.cell;n.focus();}}"
        "var d={ArrowUp:[-1,0],ArrowDown:[1,0],ArrowLeft:[0,-1],ArrowRight:[0,1]}[e.key];"
        "if(d){e.preventDefault();e.stopPropagation();"
        "go(g.querySelector('td[data-cell=\"'+(r+d[0])+'.'+(c+d[1])+'\"]'));return;}"
        "var a='outcome',o;"
        "if(e.key==='Delete'||e.key==='Backspace'){a='delete';o='';}"
        f"else{{o={keys}[e.key.toLowerCase()];}}"
        "if(o===undefined){if(e.key.length===1&&'zZyY'.indexOf(e.key)<0){e.preventDefault();e.stopPropagation();}"
        "return;}e.preventDefault();e.stopPropagation();"
        f"if(a==='delete'&&t.dataset.gap)return;{send};"
        f"if(a==='outcome'&&{allowed}.indexOf(o)>=0)go(cells[cells.indexOf(t)+1]||t);}})(event)"
    )


def _focus_js(channel: str) -> str:
    """The grid's ``onfocusin``: tell the app which cell is focused, and keep the focus
    on that cell when the app redraws the grid (the page replaces its elements)."""
    send = _send(channel, "'focus '+id+' '")
    return (
        "(function(e){var t=e.target;if(!t||!t.dataset||t.dataset.cell===undefined)return;"
        "var g=t.closest('[data-cepb-grid]');var id=g.dataset.cepbGrid+':'+t.dataset.cell;window.__cepbCell=id;"
        "if(!window.__cepbGridWatch){window.__cepbGridWatch=new MutationObserver(function(){"
        "var id=window.__cepbCell;if(!id)return;var a=document.activeElement;if(a&&a!==document.body)return;"
        "var p=id.split(':');"
        "var n=document.querySelector('[data-cepb-grid=\"'+p[0]+'\"] td[data-cell=\"'+p[1]+'\"]');"
        "if(n)n.focus();});"
        "window.__cepbGridWatch.observe(document.body,{childList:true,subtree:true});"
        "document.addEventListener('mousedown',function(ev){if(!ev.target.closest||"
        "!ev.target.closest('[data-cepb-grid]')){window.__cepbCell=null;window.__cepbSent=null;}},true);}"
        f"if(window.__cepbSent!==id){{window.__cepbSent=id;{send};}}}})(event)"
    )


def _blur_js() -> str:
    """The grid's ``onfocusout``: focus going elsewhere on the page is not taken back."""
    return ("(function(e){var n=e.relatedTarget;if(n&&!(n.closest&&n.closest('[data-cepb-grid]'))){"
            "window.__cepbCell=null;window.__cepbSent=null;}})(event)")


def cell_text(outcome: str | None) -> str:
    """What a cell shows: the outcome's key (``P``, ``3``, ``9``), or a dot when none is recorded."""
    return "·" if outcome is None else _KEY_OF[outcome]


def outcome_words(outcome: str | None) -> str:
    return "no outcome yet" if outcome is None else OUTCOME_TEXT[outcome]


def grid_html(trial: PickingTrial, trial_index: int, catalog: Catalog, channel: str) -> str:
    """The grid of one Picking or UnknownPicking trial (see the module docstring)."""
    if not trial.attempts:
        return ("<p>This trial has no attempts: its subset has no objects recorded. Choose the subset, then "
                "<b>Complete the grid</b>.</p>")
    rows = grid_rows(trial.attempts)
    head = "".join(f"<th>{POSITION_HEAD[p]}</th>" for p in POSITIONS)
    body = []
    for r, row in enumerate(rows):
        obj = catalog.match(row.catalog_id)
        name = obj.name if obj is not None else f"Table I id {row.catalog_id}"
        conf = row.configuration if row.configuration is not None else "(none named)"
        again = " (again)" if row.again else ""
        cells = []
        for c, k in enumerate(row.cells):
            where = f"data-cell='{r}.{c}' data-r='{r}' data-c='{c}' tabindex='0'"
            if k is None:
                tip = f"{name}, {conf}, {POSITION_TEXT[POSITIONS[c]]}: no attempt; an outcome key records one"
                cells.append(f"<td class='gap' data-gap='1' {where} title='{esc(tip)}'></td>")
                continue
            a = trial.attempts[k]
            colour = _COLOURS.get(a.outcome, _FAILURE)
            tip = f"attempt {k + 1}: {name}, {conf}, {POSITION_TEXT[a.position]}: {outcome_words(a.outcome)}"
            if a.time_s is not None:
                tip += f", {a.time_s:g} s"
            timed = f"<sub>{a.time_s:g}s</sub>" if a.time_s is not None else ""
            cells.append(f"<td {where} data-k='{k}' title='{esc(tip)}' "
                         f"style='background:{colour}'>{esc(cell_text(a.outcome))}{timed}</td>")
        body.append(f"<tr><td class='obj'>{esc(name)}{again}</td><td class='conf'>{esc(conf)}</td>{''.join(cells)}</tr>")
    attrs = (f"data-cepb-grid='{trial_index}' data-rows='{len(rows)}' "
             f"onkeydown=\"{html.escape(_keys_js(channel, trial.phase), quote=True)}\" "
             f"onfocusin=\"{html.escape(_focus_js(channel), quote=True)}\" "
             f"onfocusout=\"{html.escape(_blur_js(), quote=True)}\"")
    style = ("<style>.cepb-grid{border-collapse:collapse;font-size:0.8em;width:100%}"
             ".cepb-grid th,.cepb-grid td{border:1px solid #ced4da;padding:2px 4px}"
             ".cepb-grid td[data-cell]{text-align:center;cursor:pointer;font-weight:600;min-width:2.2em}"
             ".cepb-grid td[data-cell]:focus{outline:3px solid #206eb4;outline-offset:-3px}"
             ".cepb-grid td.gap{background:repeating-linear-gradient(45deg,#fff,#fff 3px,#e9ecef 3px,#e9ecef 6px)}"
             ".cepb-grid td.obj{max-width:9em}.cepb-grid sub{font-weight:400;color:#495057}</style>")
    return (f"{style}<div {attrs}><table class='cepb-grid'><tr><th>object</th><th>configuration</th>{head}</tr>"
            f"{''.join(body)}</table></div>")


def keys_legend(phase: str) -> str:
    """The grid's keys, for the trial's phase (UnknownPicking adds wrong detection)."""
    allowed = allowed_outcomes(phase)
    keys = [f"**{_KEY_OF[o]}** {OUTCOME_SHORT[o]}" for o in OUTCOME_KEYS.values() if o is not None and o in allowed]
    return ("<small>Click a cell (or Tab to it); arrows and Tab move. " + ", ".join(keys)
            + ", **0** clears; the next cell is then focused. On an empty (hatched) cell a key adds the attempt; "
            "**Delete** removes one. Z / Y undo / redo.</small>")


def _num(value: float | None, digits: int = 3) -> str:
    return "—" if value is None else f"{value:.{digits}f}"


def numbers_html(report: PhaseTrialReport) -> str:
    """A phase trial's numbers (formula 5): attempts, successes, score, maximum, timed score; then its warnings."""
    n = len(report.attempts)
    recorded = sum(1 for a in report.attempts if a.success is not None)
    if report.elapsed_s is None:
        time = "not measured"
    else:
        source = "the trial's time" if report.time_source == "trial" else "the attempts' times"
        time = f"{report.elapsed_s:g} s ({source}), limit {report.time_limit_s:g} s"
    rows = [
        ("attempts N", f"{n} ({recorded} recorded)"),
        ("successes", "—" if report.successes is None else str(report.successes)),
        ("score s<sub>I</sub>", _num(report.score)),
        ("maximum", _num(report.max_score)),
        ("normalised", _num(report.normalized_score)),
        ("time", esc(time)),
        ("timed score", _num(report.timed_score)),
    ]
    table = "".join(f"<tr><td>{k}</td><td style='text-align:right'>{v}</td></tr>" for k, v in rows)
    warnings = "".join(f"<li>{esc(w)}</li>" for w in report.warnings)
    return (f"<table style='width:100%;font-size:0.85em'>{table}</table>"
            + (f"<ul style='font-size:0.8em'>{warnings}</ul>" if warnings else ""))
