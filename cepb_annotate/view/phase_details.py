"""Each phase's leaderboard entry as the submission bundle writes it, for the Phases tab (pure).

:func:`entries_html` reads a draft of ``submission.json`` (the dict
:func:`cepb_annotate.submission.bundle.build_submission` builds, never recomputed here):
per phase and subset, section VIII's facts of that entry (subset, trials, the mean
measured time, the clutter photos of a final phase test, the score without and with
time, the category, its video and overall time and whether they are the phase's own),
what that phase still lacks (its entries of ``missing``) and its failure causes; then the
system details, which every phase of a bundle shares (but for a phase's own video and
times). :func:`own_details_html` shows one phase's video and times and where each comes
from. Every string from a file is escaped.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from cepb_annotate.core.details import detail_gaps, phase_detail
from cepb_annotate.core.model import PHASE_DETAIL_FIELDS, PHASE_NAME, SUBMISSION_FIELDS, SceneFile
from cepb_annotate.core.phases import CAUSE_TEXT
from cepb_annotate.view.scene import esc
from cepb_annotate.view.text import field_words


def _num(value: Any) -> str:
    return "—" if value is None else f"{value:.3f}" if isinstance(value, float) else esc(value)


def _section(sec: Mapping[str, Any], missing: Sequence[Mapping[str, Any]]) -> str:
    entry = sec["leaderboard_entry"]
    title = esc(sec["phase_text"] or "trials without a stage") + (f", subset {esc(sec['subset'])}"
                                                                   if sec["subset"] is not None else "")
    photos = entry["clutter_photos"]
    mean_time = entry["elapsed_s_mean"]
    rows = [
        ("subset", "—" if entry["subset"] is None else esc(entry["subset"])),
        ("trials", str(len(sec["trials"]))),
        ("mean measured time", "—" if mean_time is None else f"{mean_time:g} s"),
        ("video of the test", ("—" if entry["video"] is None else esc(entry["video"]))
         + (" <small>(this phase's own)</small>" if "video" in entry.get("own_details", ()) else "")),
        ("overall time", ("—" if entry["time_overall_s"] is None else f"{entry['time_overall_s']:g} s")
         + (" <small>(this phase's own)</small>" if "time_overall_s" in entry.get("own_details", ()) else "")),
        ("clutter photos", "— (an intermediate phase has none)" if photos is None else f"{len(photos)} in the bundle"),
        ("score (without time)", _num(entry["score"])),
        ("maximum", _num(entry["max_score"])),
        ("timed score (with time)", _num(entry["timed_score"])),
        ("category", "with time" if sec["category"] == "with_time" else "without time"),
    ]
    table = "".join(f"<tr><td>{k}</td><td style='text-align:right'>{v}</td></tr>" for k, v in rows)
    prefix = f"{sec['phase']}." if sec["phase"] else "trials["
    needs = [m for m in missing if str(m["field"]).startswith(prefix)]
    lines = "".join(f"<li>{esc(m['description'])} <small>({esc(m['field'])})</small></li>" for m in needs)
    causes = ", ".join(f"{esc(CAUSE_TEXT.get(c, c))} {n}" for c, n in sec["failure_causes"].items())
    return (f"<p style='margin:0.6em 0 0.2em'><b>{title}</b></p><table style='width:100%;font-size:0.85em'>{table}"
            "</table>" + (f"<div style='font-size:0.8em'>failures: {causes}</div>" if causes else "")
            + (f"<div style='font-size:0.8em'>still needed:</div><ul style='font-size:0.8em;margin:0'>{lines}</ul>"
               if lines else "<div style='font-size:0.8em'>nothing missing for this entry</div>"))


def entries_html(submission: Mapping[str, Any]) -> str:
    """Every phase's entry of a (draft) submission, then the shared system details."""
    missing = submission["missing"]
    sections = "".join(_section(sec, missing) for sec in submission["phases"])
    if not sections:
        sections = "<p>No trial yet: add one above.</p>"
    system = submission["system"]
    needed = {str(m["field"]).removeprefix("system.") for m in missing if str(m["field"]).startswith("system.")}
    rows = "".join(
        f"<tr><td>{esc(field_words(key))}</td><td>{esc(system.get(key)) if system.get(key) not in (None, '') else ''}"
        f"{' <b>(needed)</b>' if key in needed else ''}</td></tr>" for key in SUBMISSION_FIELDS
    )
    return (sections + "<p style='margin:0.8em 0 0.2em'><b>System details</b> <small>(the same in every phase's "
            "entry of a bundle: one bundle per system; edit them in the Files tab. A phase may give its own video "
            "and times below: they replace these in its entry)</small></p>"
            f"<table style='width:100%;font-size:0.8em'>{rows}</table>")


def own_details_html(scene_file: SceneFile, phase: str) -> str:
    """What one phase's entry reads for its video and times: its own value, the system's,
    or nothing yet (and then whether the submission needs it). Every string is escaped."""
    own = scene_file.phase_details.of(phase)
    present = {r.stage for r in scene_file.runs} | {t.phase for t in scene_file.phase_trials}
    gaps = {k for p, k in detail_gaps(scene_file) if p == phase or (p is None and phase in present)}
    rows = []
    for key in PHASE_DETAIL_FIELDS:
        value = phase_detail(scene_file, phase, key)
        shown = "—" if value is None else esc(value if isinstance(value, str) else f"{value:g}")
        source = "this phase's" if key in own else "the system's" if value is not None else "none"
        needed = " <b>(needed)</b>" if value is None and key in gaps else ""
        rows.append(f"<tr><td>{esc(field_words(key))}</td><td>{shown}</td><td><small>{source}{needed}</small></td></tr>")
    return (f"<div style='font-size:0.8em'>The {esc(PHASE_NAME[phase])} entry submits:</div>"
            f"<table style='width:100%;font-size:0.8em'>{''.join(rows)}</table>")
