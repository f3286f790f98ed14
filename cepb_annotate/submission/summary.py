"""``summary.md``: the submission in words and tables, for a reviewer to read first.

Written from the submission dict alone, so it can never disagree with ``submission.json``.
Every string that came from a file (names, labels, system details, file names) goes
through :func:`md_escape`: HTML is shown as text and Markdown punctuation (table pipes
included) loses its meaning.
"""

from __future__ import annotations

import re
from typing import Any, Mapping

_MD_INLINE = re.compile(r"([\\`*_\[\]|~])")
"""Characters with a Markdown meaning anywhere in a line (emphasis, code, links, table cells)."""
_MD_LINE_START = re.compile(r"^(\d+)([.)])(?=\s|$)|^([#+\-])")
"""What starts a block when it opens a line or a list item: headings, quotes, lists."""

SECTION_VIII_LABELS: Mapping[str, str] = {  # one per model.SUBMISSION_FIELDS (a test keeps them equal)
    "team": "Team",
    "contact": "Contact",
    "robot_model": "Model of the robot",
    "robot_position": "Position of the robot with respect to the working table",
    "gripper_type": "Typology of the gripper",
    "vision_hardware": "Vision system hardware",
    "vision_software": "Vision system software",
    "camera_placement": "Displacement of the vision system with respect to the manipulator",
    "grasping_strategy": "Grasping strategy",
    "motion_planning": "Motion planning algorithm",
    "grasp_synthesis": "Grasp synthesis algorithm",
    "time_vision_s": "Time for vision and decision-making (s)",
    "time_planning_s": "Time for planning (s)",
    "time_execution_s": "Time for execution (s)",
    "time_overall_s": "Overall time (s)",
    "video": "Video of the entire test",
}


def md_escape(value: Any) -> str:
    """Plain text safe in Markdown prose, list items and table cells: one line, no markup, no HTML."""
    text = " ".join(str(value).split())
    text = text.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;").replace('"', "&quot;")
    text = _MD_INLINE.sub(r"\\\1", text)
    return _MD_LINE_START.sub(lambda m: f"{m[1]}\\{m[2]}" if m[1] else f"\\{m[3]}", text)


def _n(value: float | None, digits: int = 2) -> str:
    return "–" if value is None else f"{value:.{digits}f}"


def _pct(value: float | None) -> str:
    return "–" if value is None else f"{100 * value:.0f} %"


def _table(header: list[str], rows: list[list[str]]) -> list[str]:
    out = ["| " + " | ".join(header) + " |", "|" + "|".join(" --- " for _ in header) + "|"]
    out += ["| " + " | ".join(r) + " |" for r in rows]
    return out


def summary_markdown(submission: Mapping[str, Any]) -> str:
    """The Markdown text of ``summary.md`` for a submission dict."""
    sections = submission["phases"]
    titles = [_title(sec) for sec in sections]
    lines = ["# CEPB submission: " + ("; ".join(titles) if titles else "no trials"), ""]
    if submission["draft"]:
        lines += ["**Draft: not ready to submit.** Missing:", ""]
        lines += [f"- `{m['field']}`: {md_escape(m['description'])}" for m in submission["missing"]]
        lines.append("")
    category = "with time" if submission["category"] == "with_time" else "without time"
    conv = submission["convention"]
    lines += [
        f"Category {category}. Computed by cepb-annotate {md_escape(submission['generator']['version'])} with the "
        f"convention `{conv['name']}` (sigmoid {conv['sigmoid']}, gamma {conv['gamma']}, weights {conv['weights']}, "
        f"time clamp {conv['time_clamp']}).",
        "",
        "## Scores",
        "",
    ]
    rows = [[title, str(len(sec["trials"])), _n(sec["scores"]["mean_max_score"]), _n(sec["scores"]["mean_score"]),
             _n(sec["scores"]["mean_timed_score"])] for title, sec in zip(titles, sections)]
    lines += _table(["phase and subset", "trials", "maximum", "score", "timed score"], rows)
    lines.append("")
    if submission["warnings"]:
        lines += ["Warnings:", ""] + [f"- {md_escape(w)}" for w in submission["warnings"]] + [""]
    lines += ["## System (paper section VIII)", ""]
    for key, label in SECTION_VIII_LABELS.items():
        value = submission["system"].get(key)
        lines.append(f"- {label}: " + ("*not given*" if value is None else md_escape(value)))
    lines.append("")
    for title, sec in zip(titles, sections):
        lines += _phase_section(title, sec)
    return "\n".join(lines).rstrip() + "\n"


def _title(sec: Mapping[str, Any]) -> str:
    phase = md_escape(sec["phase_text"]) if sec["phase_text"] else "stage not set"
    subset = f"subset {md_escape(sec['subset'])}" if sec["subset"] is not None else "subset not set"
    return f"{phase}, {subset}"


def _phase_section(title: str, sec: Mapping[str, Any]) -> list[str]:
    final = sec["phase"] in (None, "clutter", "unknown_clutter", "sequential")
    category = "with time" if sec["category"] == "with_time" else "without time"
    lines = [f"## {title}", "", f"Category {category}, {len(sec['trials'])} trial{'s' if len(sec['trials']) != 1 else ''}.", ""]
    entry = sec["leaderboard_entry"]
    own = entry.get("own_details") or []
    if own:  # the test's own video and times (the others are the system's, above)
        lines += ["This phase's own details:", ""]
        lines += [f"- {SECTION_VIII_LABELS[k]}: {md_escape(entry[k])}" for k in own] + [""]
    scores = sec["scores"]
    if final:
        rows = [
            [str(t["trial"]), md_escape(t["image"]), str(t["scene"]["objects"]), _n(t["scene"]["gamma"], 3),
             _n(t["scene"]["clutter_percentage"], 1), _n(t["scene"]["scene_difficulty"]), _n(t["scene"]["max_score"]),
             _n(t["result"]["score"]), _pct(t["result"]["normalized_score"]), _n(t["result"]["timed_score"])]
            for t in sec["trials"]
        ]
        rows.append(["**mean**", "", "", "", "", "", _n(scores["mean_max_score"]), _n(scores["mean_score"]), "",
                     _n(scores["mean_timed_score"])])
        lines += _table(["trial", "photo", "objects", "γ", "clutter %", "scene difficulty", "maximum", "score",
                         "of maximum", "timed score"], rows)
    else:
        done = "detected" if sec["phase"] == "vision" else "placed"
        rows = [
            [str(t["trial"]), str(t["result"]["attempts"]), "–" if t["result"]["successes"] is None else
             str(t["result"]["successes"]), _n(t["result"]["max_score"]), _n(t["result"]["score"]),
             _pct(t["result"]["normalized_score"]), _n(t["result"]["timed_score"])]
            for t in sec["trials"]
        ]
        rows.append(["**mean**", "", "", _n(scores["mean_max_score"]), _n(scores["mean_score"]), "",
                     _n(scores["mean_timed_score"])])
        lines += _table(["trial", "attempts", done, "maximum", "score", "of maximum", "timed score"], rows)
    lines.append("")
    if sec["failure_causes"]:
        lines += ["Failure causes: " + ", ".join(f"{md_escape(c.replace('_', ' '))} ({n})"
                                                  for c, n in sec["failure_causes"].items()), ""]
    if sec["warnings"]:
        lines += ["Warnings:", ""] + [f"- {md_escape(w)}" for w in sec["warnings"]] + [""]
    for t in sec["trials"]:
        lines += _trial_section(t) if final else _phase_trial_section(sec["phase"], t)
    return lines


def _phase_trial_section(phase: str, t: Mapping[str, Any]) -> list[str]:
    elapsed = f", elapsed {t['elapsed_s']:.2f}".rstrip("0").rstrip(".") + " s" if t["elapsed_s"] is not None else ""
    lines = [f"### Trial {t['trial']}", "", f"{t['result']['attempts']} attempts{elapsed}.", ""]
    if phase == "vision":
        rows = [[str(a["attempt"]), md_escape(a["name"] or a["label"]), md_escape(a["configuration"] or "–"),
                 md_escape(a["image"] or ""), "–" if a["iou"] is None else f"{a['iou']:.3f} {a['iou_kind']}",
                 "detected" if a["success"] else md_escape(a["cause_text"] or "not scored")]
                for a in t["attempts"]]
        lines += _table(["#", "object", "configuration", "photo", "IoU", "result"], rows)
    else:
        rows = [[str(a["attempt"]), md_escape(a["name"] or a["label"]), md_escape((a["position"] or "").replace("_", " ")),
                 md_escape(a["configuration"] or "–"), md_escape(a["cause_text"] or a["outcome"] or "not recorded"),
                 "–" if a["time_s"] is None else f"{a['time_s']:g}"]
                for a in t["attempts"]]
        lines += _table(["#", "object", "position", "configuration", "outcome", "time (s)"], rows)
    lines.append("")
    if t["failures"]:
        lines += ["Failures:", ""]
        for f in t["failures"]:
            where = ", ".join(md_escape(x) for x in (f["configuration"], (f["position"] or "").replace("_", " ")) if x)
            lines.append(f"- {md_escape(f['object'])}" + (f" ({where})" if where else "") + f": {md_escape(f['cause_text'])}")
        lines.append("")
    if t["warnings"]:
        lines += ["Warnings:", ""] + [f"- {md_escape(w)}" for w in t["warnings"]] + [""]
    return lines


def _trial_section(t: Mapping[str, Any]) -> list[str]:
    elapsed = f", elapsed {t['elapsed_s']:.2f}".rstrip("0").rstrip(".") + " s" if t["elapsed_s"] is not None else ""
    lines = [
        f"### Trial {t['trial']}: {md_escape(t['image'])}",
        "",
        f"Photo {md_escape(t['photo'])}, overlay {md_escape(t['overlay'])}{elapsed}.",
        "",
    ]
    rows = [
        [str(o["depth_rank"]), md_escape(o["name"] or o["label"]) + ("" if o["name"] else " *(not in the catalog)*"),
         _n(o["difficulty"]), "hidden" if o["hidden"] else _pct(o["occlusion"]), _n(o["g"], 3),
         (md_escape(o["outcome_text"]) if o["outcome_text"] else "not recorded")
         + (f" (recorded: {md_escape(o['recorded_outcome'].replace('_', ' '))})" if o.get("recorded_outcome") else "")
         + (f" (out of order, counted: {md_escape(o['override'])})" if o.get("override") else "")]
        for o in sorted(t["objects"], key=lambda o: (o["depth_rank"], o["uid"]))
    ]
    lines += _table(["depth rank", "object", "difficulty", "occluded", "g", "outcome"], rows)
    lines.append("")
    if t.get("sequence"):
        lines += ["Pick sequence (Table I ids): " + ", ".join(map(str, t["sequence"])), ""]
    if t["failures"]:
        lines += ["Failures:", ""]
        lines += [f"- {md_escape(f['object'])}: {md_escape(f['cause_text'])}" for f in t["failures"]]
        lines.append("")
    if t["warnings"]:
        lines += ["Warnings:", ""] + [f"- {md_escape(w)}" for w in t["warnings"]] + [""]
    return lines
