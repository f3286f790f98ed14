"""``cepb-annotate score SCENE [--json]``: the scores of every trial, of every phase.

Final phase tests (Clutter, UnknownClutter, Sequential): the occluded fractions, clutter
factor and scores of each trial. Intermediate phases (Vision, Picking, UnknownPicking):
each trial's attempts and its isolated score (formula 5). Then the mean per phase and
subset (one leaderboard each).

Reads a scene file (or a CVAT export, through :func:`cepb_annotate.formats.inputs.read_input`),
scores every run with :func:`cepb_annotate.core.scoring.score_scene_file` and prints one table
per trial, or with ``--json`` the stable ``ScoreSummary.as_dict()`` shape. Numbers are
rounded for display only (2 decimals for scores, 1 for percentages). The convention
options replace the file's convention; the one used is printed with the results.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from pathlib import Path
from typing import Any, Callable, Sequence, get_args

from cepb_annotate.core.catalog import load_catalog
from cepb_annotate.core.checks import with_checks
from cepb_annotate.commands._common import add_mapping_arguments, mapping_from, read_file
from cepb_annotate.formats.inputs import read_input
from cepb_annotate.commands._lists import add_list_arguments, apply_lists
from cepb_annotate.formats.shapes import ImportResult
from cepb_annotate.core.model import (
    PHASE_TEXT,
    POSITION_TEXT,
    STAGE_TEXT,
    Convention,
    GammaAggregation,
    Run,
    SceneFile,
    SigmoidSign,
    TimeClamp,
    Weights,
)
from cepb_annotate.core.phases import PhaseSummary, PhaseTrialReport
from cepb_annotate.core.scoring import RunReport, ScoreSummary, score_scene_file
from cepb_annotate.synth.study import standing

HELP = (
    "Score the trials of a scene file (or a CVAT export): each object's occluded fraction and g, "
    "the clutter factor gamma, the scene difficulty, the achievable maximum and, where outcomes are "
    "recorded, the isolated, clutter, normalised and timed scores."
)

Standing = Callable[[float, Any, Convention], "str | None"]
"""``study.standing(gamma, subset, convention)``: a sentence placing gamma among random scenes."""

_OVERRIDES = (
    ("sigmoid", SigmoidSign, "g(x) with the corrected x - 0.25 (default) or the paper's printed x + 0.25"),
    ("gamma", GammaAggregation, "gamma as the mean of g over the objects (default) or the prose's sum"),
    ("weights", Weights, "which Table I column weighs an object; 'medium' gives every object 2"),
    ("time_clamp", TimeClamp, "clamp the timed score at zero (default) or not (the printed eq. 4)"),
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("scene", metavar="SCENE", help="the scene file (scene.json), or a CVAT COCO/XML export or ZIP")
    parser.add_argument("--json", action="store_true", help="print the results as JSON (a stable, documented shape)")
    group = parser.add_argument_group(
        "convention", "options that replace the file's convention for this report (recorded in the output)"
    )
    for name, literal, text in _OVERRIDES:
        group.add_argument(f"--{name.replace('_', '-')}", choices=get_args(literal), help=text)
    lists = parser.add_argument_group("benchmark lists", "the website's lists, used for this report")
    add_list_arguments(lists)
    imports = parser.add_argument_group("CVAT exports", "how the labels of a CVAT export become catalog objects")
    add_mapping_arguments(imports)
    imports.add_argument(
        "--keep-unmatched", action="store_true",
        help="keep labels that are not catalog objects (shown, but the trial cannot be scored) instead of refusing",
    )  # fmt: skip


def run(args: argparse.Namespace) -> int:
    catalog = load_catalog()
    name = Path(args.scene).name
    result = read_input(
        read_file(args.scene), name=name, catalog=catalog, mapping=mapping_from(args),
        unmatched="keep" if args.keep_unmatched else "error",
    )  # fmt: skip
    scene_file, list_notes = apply_lists(result.scene_file, args, catalog)
    for note in [*_import_notes(result), *list_notes]:
        print(f"note: {note}", file=sys.stderr)
    overrides = {o: getattr(args, o) for o, _, _ in _OVERRIDES if getattr(args, o) is not None}
    if overrides:
        scene_file = dataclasses.replace(scene_file, convention=dataclasses.replace(scene_file.convention, **overrides))
    summary = with_checks(score_scene_file(scene_file, catalog), scene_file, catalog)
    if args.json:
        print(json.dumps(summary.as_dict(), indent=2, ensure_ascii=False))
    else:
        print(format_summary(summary, scene_file, source=name, standing=standing))
    return 0


def _import_notes(result: ImportResult) -> list[str]:
    """What the import decided that the user should know (repairs, a depth order that is a hint)."""
    notes = list(result.file_notes)
    for run in result.scene_file.runs:
        notes += [f"{run.image.file_name}: {n}" for n in result.notes.get(run.image.id, ())]
    return notes


# ---------------------------------------------------------------------------- text


def _num(value: float | None, digits: int) -> str:
    return "-" if value is None else f"{value:.{digits}f}"


def _seconds(value: float) -> str:
    """``400``, ``412.25``: seconds without a float's noise or an exponent."""
    return f"{value:.2f}".rstrip("0").rstrip(".")


def _printable(text: str) -> str:
    """A name from a file, safe for one terminal line (no newlines or escape sequences)."""
    return "".join(c if c.isprintable() else f"\\x{ord(c):02x}" for c in text)


def _table(header: Sequence[str], rows: Sequence[Sequence[str]], right: set[int]) -> list[str]:
    """Aligned columns; the columns in ``right`` (numbers) are right-aligned."""
    widths = [max(len(r[i]) for r in [header, *rows]) for i in range(len(header))]

    def line(cells: Sequence[str]) -> str:
        text = "  ".join(c.rjust(w) if i in right else c.ljust(w) for i, (c, w) in enumerate(zip(cells, widths)))
        return "  " + text.rstrip()

    return [line(header), *(line(r) for r in rows)]


def _trial_heading(n: int, report: RunReport, run: Run) -> str:
    facts = []
    if run.stage is not None:
        facts.append(STAGE_TEXT[run.stage])
    if run.subset is not None:
        facts.append(f"subset {run.subset}")
    if run.elapsed_s is not None:
        facts.append(f"{_seconds(run.elapsed_s)} s")
    return f"Trial {n}: {_printable(report.image)}" + (f" ({', '.join(facts)})" if facts else "")


def _whole_subset(report: RunReport, run: Run) -> bool:
    """The trial holds exactly its subset's objects: only then does its γ compare with random throws of it."""
    ids = [o.catalog_id for o in report.objects]
    known = [i for i in ids if i is not None]
    return len(known) == len(ids) and sorted(known) == sorted(o.id for o in load_catalog().subset(run.subset))


def format_run(n: int, report: RunReport, run: Run, standing: Standing | None) -> list[str]:
    """One trial: the object table, the scene numbers, the scores when recorded, the warnings."""
    recorded = run.outcomes is not None
    sequenced = run.stage == "sequential" and run.sequence is not None
    # One numbering everywhere: "#" and "rank" are the depth rank (the photo's labels, the app's tables);
    # an object's id in the file is its own column, "id".
    header = ["id", "object", "difficulty", "rank", "occluded %", "g"] + (["outcome"] if recorded else [])
    header += (["sequence", "placed"] if sequenced else []) + ["note"]
    rows = []
    for obj in report.objects:
        note = "hidden" if obj.hidden else ""
        if obj.catalog_id is None:
            note = ", ".join(filter(None, [note, "not in the catalog"]))
        if obj.recorded_outcome is not None:
            note = ", ".join(filter(None, [note, f"recorded {obj.recorded_outcome.replace('_', ' ')}"]))
        if obj.override is not None:
            note = ", ".join(filter(None, [note, f"out of order, counted: {_printable(obj.override)}"]))
        occluded = None if obj.occlusion is None else 100 * obj.occlusion
        row = [_printable(obj.uid), _printable(obj.name or obj.label), _num(obj.difficulty, 2), str(obj.depth_rank),
               _num(occluded, 1), _num(obj.g, 3)]  # fmt: skip
        if recorded:
            row.append((obj.outcome or "not_attempted").replace("_", " "))
        if sequenced:
            row += ["-" if obj.sequence_position is None else str(obj.sequence_position),
                    "-" if obj.placed_at is None else str(obj.placed_at)]
        rows.append(row + [note])
    if not any(row[-1] for row in rows):
        header, rows = header[:-1], [row[:-1] for row in rows]
    lines = [_trial_heading(n, report, run)]
    right = {0, 2, 3, 4, 5} | ({len(header) - 3, len(header) - 2} if sequenced and header[-1] == "note" else
                               {len(header) - 2, len(header) - 1} if sequenced else set())
    lines += _table(header, rows, right=right) if rows else ["  (no objects)"]
    lines.append("")
    if report.gamma is None:
        lines.append("  clutter factor gamma not computable (see the warnings)")
    else:
        lines.append(f"  clutter factor gamma {report.gamma:.4f} (clutter {report.clutter_percentage:.1f} %)")
    lines.append(f"  scene difficulty D   {_num(report.scene_difficulty, 2)}")
    lines.append(f"  achievable maximum   {_num(report.max_score, 2)}")
    if report.score is None:
        why = "the file has no outcomes for this trial" if not recorded else "see the warnings"
        lines.append(f"  score                not computed ({why})")
    else:
        lines.append(f"  isolated score s_I   {_num(report.isolated_score, 2)}")
        lines.append(f"  clutter score s_F    {report.score:.2f} of {_num(report.max_score, 2)}"
                     f" (normalised {_num(report.normalized_score, 2)})")  # fmt: skip
        if report.timed_score is None or report.time_limit_s is None:
            lines.append("  timed score          not computed (no elapsed time recorded)")
        else:
            limit = _seconds(report.time_limit_s)
            lines.append(f"  timed score          {report.timed_score:.2f} (time limit {limit} s)")
    if standing is not None and run.subset is not None and report.gamma is not None and _whole_subset(report, run):
        sentence = standing(report.gamma, run.subset, report.convention)
        if sentence:
            lines.append(f"  {sentence}")
    if report.warnings:
        lines.append("  warnings:")
        lines += [f"    - {w}" for w in report.warnings]
    return lines


def format_phase_trial(n: int, report: PhaseTrialReport) -> list[str]:
    """One intermediate-phase trial: its attempts, the score (formula 5), the warnings."""
    facts = [PHASE_TEXT[report.phase]]
    if report.subset is not None:
        facts.append(f"subset {report.subset}")
    if report.elapsed_s is not None:
        facts.append(f"{_seconds(report.elapsed_s)} s" + (" (the attempts' times)" if report.time_source == "attempts" else ""))
    lines = [f"Phase trial {n}: {', '.join(facts)}"]
    vision = report.phase == "vision"
    if vision:
        header = ["attempt", "object", "configuration", "photo", "IoU", "result"]
    else:
        header = ["attempt", "object", "position", "configuration", "outcome", "time s"]
    rows = []
    for a in report.attempts:
        name = _printable(a.name or a.label or "?")
        config = _printable(a.configuration or "-")
        if vision:
            iou = "-" if a.iou is None else f"{a.iou:.3f} {a.iou_kind}"
            result = "not scored" if a.success is None else ("detected" if a.success else _vision_cause(a.cause))
            rows.append([str(a.attempt), name, config, _printable(a.image or ""), iou, result])
        else:
            outcome = "not recorded" if a.outcome is None else a.outcome.replace("_", " ")
            rows.append([str(a.attempt), name, POSITION_TEXT.get(a.position or "", "-"), config, outcome,
                         "-" if a.time_s is None else _seconds(a.time_s)])
    lines += _table(header, rows, right={0, 4} if vision else {0, 5}) if rows else ["  (no attempts)"]
    lines.append("")
    done = "detected" if vision else "placed"
    lines.append(f"  attempts N           {len(report.attempts)}"
                 + (f", {done} {report.successes}" if report.successes is not None else ""))
    lines.append(f"  maximum              {_num(report.max_score, 2)}")
    if report.score is None:
        lines.append("  isolated score s_I   not computed (see the warnings)")
    else:
        lines.append(f"  isolated score s_I   {report.score:.2f} of {_num(report.max_score, 2)}"
                     f" (normalised {_num(report.normalized_score, 2)})")
        if report.timed_score is None:
            lines.append("  timed score          not computed (no elapsed time recorded)")
        else:
            lines.append(f"  timed score          {report.timed_score:.2f} (time limit {_seconds(report.time_limit_s or 0)} s)")
    if report.warnings:
        lines.append("  warnings:")
        lines += [f"    - {_printable(w)}" for w in report.warnings]
    return lines


def _vision_cause(cause: str | None) -> str:
    return {"no_prediction": "no prediction", "wrong_class": "wrong class", "low_iou": "IoU <= 0.75"}.get(
        cause or "", "not detected")


def _group_line(group: PhaseSummary) -> str:
    count = len(group.reports)
    what = "clutter score" if group.phase in (None, "clutter", "unknown_clutter", "sequential") else "isolated score"
    line = f"{group.title}, {count} trial{'s' * (count != 1)}: "
    if group.mean_score is None:
        line += f"maximum {_num(group.mean_max_score, 2)}; no mean score"
    else:
        line += f"{what} {group.mean_score:.2f} of {_num(group.mean_max_score, 2)}"
        if group.mean_timed_score is not None:
            line += f"; timed {group.mean_timed_score:.2f}"
    return line


def format_summary(
    summary: ScoreSummary,
    scene_file: SceneFile,
    *,
    source: str,
    standing: Standing | None = None,
) -> str:
    """The whole text report: convention, one block per trial, the mean over trials (per phase and subset)."""
    convention = summary.convention
    options = ", ".join(f"{k.replace('_', ' ')} {v}" for k, v in convention.as_dict().items() if k != "name")
    count = len(summary.runs) + len(summary.phase_trials)
    lines = [f"{source}: {count} trial{'s' * (count != 1)}; convention {convention.name} ({options})", ""]
    for n, (report, run) in enumerate(zip(summary.runs, scene_file.runs), start=1):
        lines += format_run(n, report, run, standing) + [""]
    for n, preport in enumerate(summary.phase_trials, start=1):
        lines += format_phase_trial(n, preport) + [""]
    if not count:
        lines.append("The file holds no trials.")
    elif summary.phase_trials or len(summary.phases) > 1:
        lines.append("Mean per phase and subset (one leaderboard each):")
        lines += [f"  {_group_line(g)}" for g in summary.phases]
        lines += [f"  - {w}" for w in summary.warnings]
    else:
        runs = len(summary.runs)
        mean = f"Mean over {runs} trial{'s' * (runs != 1)}: "
        if summary.mean_score is None:
            mean += f"achievable maximum {_num(summary.mean_max_score, 2)}; no mean score"
        else:
            mean += f"clutter score {summary.mean_score:.2f} of {_num(summary.mean_max_score, 2)} achievable"
            if summary.mean_timed_score is not None:
                mean += f"; timed {summary.mean_timed_score:.2f}"
        lines.append(mean)
        lines += [f"  - {w}" for w in summary.warnings]
    return "\n".join(lines)
