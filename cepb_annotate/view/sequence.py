"""Stage 3's pick sequence in the Run tab: the sequence, and each object checked against it
(pure, no viser).

The rows come from the trial's :class:`~cepb_annotate.core.scoring.RunReport` (the
check of :func:`cepb_annotate.core.sequence.check_sequence`, as ``score`` reports it):
the object's place in the sequence, when it was placed, the outcome as recorded and the
one scored (*sequence not respected* for an object placed out of order), and the
override's reason. Every string from a file is escaped.
"""

from __future__ import annotations

from cepb_annotate.core.catalog import Catalog
from cepb_annotate.core.model import Run
from cepb_annotate.core.scoring import ObjectReport, RunReport
from cepb_annotate.core.sequence import check_sequence
from cepb_annotate.view.scene import OUTCOME_SHORT, esc


def sequence_text(run: Run, catalog: Catalog) -> str:
    """The pick sequence as the field shows it: catalog names separated by commas."""
    if run.sequence is None:
        return ""
    return ", ".join(obj.name if (obj := catalog.match(i)) is not None else str(i) for i in run.sequence)


def _status(o: ObjectReport, overridden: frozenset[str]) -> str:
    recorded = o.recorded_outcome or o.outcome
    if o.override and o.uid in overridden:
        return f"placed out of order, kept: {esc(o.override)}"
    if o.override and recorded == "placed":
        return "in order (its override changes nothing)"
    if o.outcome == "sequence_not_respected" and recorded != o.outcome:
        return "<b>out of order</b>: counts as sequence not respected"
    if recorded == "placed" and o.placed_at is None:
        return "placed: when? (not in the placing order)"
    if recorded == "placed":
        return "in order"
    return esc(OUTCOME_SHORT.get(recorded, "no outcome")) if recorded else "no outcome"


def sequence_html(run: Run, report: RunReport | None) -> str:
    """The check of a Sequential trial, one row per object in the sequence's order (the
    objects outside it last); a line saying what is missing when it cannot be checked."""
    if run.stage != "sequential":
        return "<p><small>Only a Sequential trial (Stage 3) has a pick sequence: choose the stage above.</small></p>"
    if run.sequence is None:
        return ("<p><small>Type the pick sequence above (the website lists it per subset), or import the "
                "benchmark's list file.</small></p>")
    if report is None:
        return ""
    check = check_sequence(run)
    overridden = frozenset(check.overridden if check is not None else ())
    objects = sorted(report.objects, key=lambda o: (o.sequence_position is None, o.sequence_position or 0,
                                                     o.depth_rank, o.uid))
    rows = "".join(
        f"<tr data-uid='{esc(o.uid)}'><td>{o.sequence_position if o.sequence_position is not None else '—'}</td>"
        f"<td>#{o.depth_rank} {esc(o.name or o.label)}</td>"
        f"<td>{o.placed_at if o.placed_at is not None else ''}</td><td>{_status(o, overridden)}</td></tr>"
        for o in objects
    )
    return ("<table style='width:100%;font-size:0.85em'><tr><th>in sequence</th><th>object</th>"
            f"<th>placed</th><th>check</th></tr>{rows}</table>")
