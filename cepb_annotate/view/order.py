"""What the Depth tab's "Suggest order" shows, computed: pure HTML and Markdown, no viser.

The suggested ranks beside the current ones, the pairs worth a look (those that disagree
with the current order, are unsure, or are marked unsure) with their confidence and cue,
and the score's range. Every string that came from a file is escaped
(:func:`cepb_annotate.view.scene.esc`); uids reach the page only as ``data-uid``
attributes, never as script.
"""

from __future__ import annotations

from collections.abc import Collection, Mapping

from cepb_annotate.core.catalog import Catalog
from cepb_annotate.core.model import Run
from cepb_annotate.core.order import PairOrder, agrees
from cepb_annotate.core.order_report import OrderReport
from cepb_annotate.core.uncertainty import ScoreRange
from cepb_annotate.view.scene import SELECT_VALUE, esc, send_js

PAIR_SEPARATOR = "\t"
"""Between the two uids of a pair in a row's ``data-uid`` (uids hold no tab)."""
CUE_TEXT = {"depth": "depth image", "appearance": "colour and texture", "edges": "photo edges",
            "none": "no evidence"}


def pair_key(front: str, back: str) -> str:
    return f"{front}{PAIR_SEPARATOR}{back}"


def parse_pair(text: str) -> tuple[str, str] | None:
    front, sep, back = text.partition(PAIR_SEPARATOR)
    return (front, back) if sep and front and back else None


def _name(run: Run, catalog: Catalog, uid: str) -> str:
    try:
        return esc(catalog.describe(run.instance(uid)))
    except KeyError:
        return esc(uid)


def pairs_to_show(report: OrderReport, current: Mapping[str, int], marked: Collection[frozenset[str]]) -> list[PairOrder]:
    """The pairs worth a look, against the current ranks: those that disagree first, then
    the unsure and the marked ones, least sure first."""
    out = []
    for p in report.suggestion.pairs:
        if not p.matters:
            continue
        disagrees = agrees(p, current) is False
        if disagrees or p in report.unsure or p.key in marked:
            out.append((not disagrees, p.confidence, p.front, p.back, p))
    return [entry[-1] for entry in sorted(out, key=lambda e: e[:4])]


def pairs_html(report: OrderReport, run: Run, catalog: Catalog, *, marked: Collection[frozenset[str]] = (),
               shown: frozenset[str] | None = None, channel: str | None = None) -> str:
    """A table of the pairs worth a look; with the panel's ``channel`` a click on a row
    shows that pair's overlap on the photo."""
    current = {i.uid: i.depth for i in run.instances}
    rows = pairs_to_show(report, current, marked)
    if not rows:
        return "<p><small>Every pair that matters is sure and agrees with the current order.</small></p>"
    lines = ["<table style='width:100%;font-size:0.85em;border-collapse:collapse'>",
             "<tr><th align=left>in front</th><th align=left>behind</th><th>sure</th><th align=left>cue</th>"
             "<th align=left>now</th></tr>"]
    for p in rows:
        now = {True: "agrees", False: "<b style='color:#c92a2a'>opposite</b>", None: "tied"}[agrees(p, current)]
        if p.key in marked:
            now += ", marked unsure"
        style = "cursor:pointer"
        if shown == p.key:
            style += ";background:rgba(230,73,128,0.22)"
        click = f" onclick=\"{send_js(channel, 'show', SELECT_VALUE)}\"" if channel is not None else ""
        cue = CUE_TEXT[p.cue] + (", overruled" if p.overruled else "")
        lines.append(
            f"<tr data-uid='{esc(pair_key(p.front, p.back))}' style='{style}' title='click to see the overlap'{click}>"
            f"<td>{_name(run, catalog, p.front)}</td><td>{_name(run, catalog, p.back)}</td>"
            f"<td align=center>{p.confidence:.2f}</td><td>{cue}</td><td>{now}</td></tr>")
    lines.append("</table>")
    return "".join(lines)


def ranks_html(report: OrderReport, run: Run, catalog: Catalog) -> str:
    """Each object's current rank beside the suggested one, front to back as suggested."""
    ranks = report.suggestion.ranks
    rows = sorted((i for i in run.instances if i.uid in ranks), key=lambda i: (ranks[i.uid], i.depth, i.uid))
    lines = ["<table style='width:100%;font-size:0.85em;border-collapse:collapse'>",
             "<tr><th align=left>object</th><th>now</th><th>suggested</th></tr>"]
    current = {i.uid: i.depth for i in run.instances}
    moved = {u for p in report.suggestion.pairs if p.matters and agrees(p, current) is False for u in (p.front, p.back)}
    for inst in rows:
        differs = " style='font-weight:bold;color:#c92a2a'" if inst.uid in moved else ""
        lines.append(f"<tr{differs}><td>{_name(run, catalog, inst.uid)}</td><td align=center>{inst.depth}</td>"
                     f"<td align=center>{ranks[inst.uid]}</td></tr>")
    lines.append("</table>")
    return "".join(lines)


def summary_markdown(report: OrderReport, run: Run, *, stale: bool = False) -> str:
    """One paragraph: what the suggestion looked at and found."""
    s = report.suggestion
    cues = {"depth": "depth image", "appearance": "photo", "edges": "photo"}
    looked = " and ".join(dict.fromkeys(cues[c] for c in s.cues_available)) or "nothing (no photo, no depth image)"
    current = {i.uid: i.depth for i in run.instances}
    matter = [p for p in s.pairs if p.matters]
    disagree = sum(1 for p in matter if agrees(p, current) is False)
    hidden = len(s.pairs) - len(matter)
    pairs = "1 overlapping pair matters" if len(matter) == 1 else f"{len(matter)} overlapping pairs matter"
    text = (f"From the {looked}: {pairs}"
            + (f" ({hidden} more lie behind a third object)" if hidden else "")
            + f"; **{len(report.unsure)} unsure**, **{disagree} disagree** with the current order.")
    if s.cycles_broken:
        text += f" {s.cycles_broken} pair(s) overruled to break a cycle of stronger evidence."
    if stale:
        text = "_The outlines changed since: press Suggest order again._  \n" + text
    return text


def range_markdown(rng: ScoreRange | None) -> str:
    """The score's range beside the live numbers."""
    if rng is None:
        return ("<small>How sure is γ? **Suggest order** (Depth tab) lists the pairs whose order is in doubt "
                "and shows the range here.</small>")
    text = esc(rng.text())
    d, m = rng.scene_difficulty, rng.max_score
    if rng.pairs and d.lo is not None and d.hi is not None and m.lo is not None and m.hi is not None:
        text += f"; D {d.lo:.2f} to {d.hi:.2f}, maximum {m.lo:.2f} to {m.hi:.2f}"
    return f"**Order:** {text}"
