"""What a submission needs of its details: the required fields, and the times in the
category with time. Cheap (no scoring): the app shows it while the details are typed,
and the submission refuses on the same rule.
"""

from __future__ import annotations

from typing import Literal

from cepb_annotate.core.model import (
    PHASE_DETAIL_FIELDS,
    PHASES,
    REQUIRED_SUBMISSION_FIELDS,
    PhaseTrial,
    SceneFile,
    VisionTrial,
)

TIME_FIELDS = ("time_vision_s", "time_planning_s", "time_execution_s", "time_overall_s")
"""The details a submission in the category with time needs besides the required ones."""

Category = Literal["with_time", "without_time"]


def trial_time(trial: PhaseTrial) -> float | None:
    """An intermediate-phase trial's time: its elapsed time, else the sum of its attempts'
    (of its photos') times when every one has a time, else None."""
    if trial.elapsed_s is not None:
        return float(trial.elapsed_s)
    times = [v.time_s for v in trial.views] if isinstance(trial, VisionTrial) else [a.time_s for a in trial.attempts]
    known = [t for t in times if t is not None]
    return float(sum(known)) if times and len(known) == len(times) else None


def _timed_groups(scene_file: SceneFile) -> dict[tuple[str | None, object], list[bool]]:
    """(phase, subset) -> whether each of its trials records its time."""
    groups: dict[tuple[str | None, object], list[bool]] = {}
    for run in scene_file.runs:
        groups.setdefault((run.stage, run.subset), []).append(run.elapsed_s is not None)
    for trial in scene_file.phase_trials:
        groups.setdefault((trial.phase, trial.subset), []).append(trial_time(trial) is not None)
    return groups


def time_category(scene_file: SceneFile) -> Category:
    """``with_time`` when some phase (and subset) competes with time, that is every one of
    its trials records its time; else ``without_time``."""
    return "with_time" if any(all(timed) for timed in _timed_groups(scene_file).values()) else "without_time"


def phase_detail(scene_file: SceneFile, phase: str | None, key: str) -> object:
    """One detail of a phase's leaderboard entry: the phase's own (a video or a time of
    :data:`PHASE_DETAIL_FIELDS`), else the system's; None when neither is given."""
    own = scene_file.phase_details.of(phase).get(key)
    if own is not None:
        return own
    value = scene_file.details.get(key)
    return None if value == "" else value


def detail_gaps(scene_file: SceneFile) -> tuple[tuple[str | None, str], ...]:
    """The details a complete submission still needs, as ``(phase, key)``; phase None is
    the system's details.

    The system's required details; and per phase of the scene file, its video (every
    phase) and its four times (a phase with time: one of its subsets has every trial
    timed), each from the phase or else from the system. A gap no phase fills itself is
    the system's (one value serves them all); once some phase gives its own, the phases
    still without one are named.
    """
    details = scene_file.details
    out: list[tuple[str | None, str]] = [
        (None, k) for k in REQUIRED_SUBMISSION_FIELDS if k not in PHASE_DETAIL_FIELDS and k in details.missing()
    ]
    groups = _timed_groups(scene_file)
    order = {p: n for n, p in enumerate(PHASES)}
    present = sorted({p for p, _ in groups}, key=lambda p: order.get(p, len(order)) if p is not None else -1)
    timed = {p for (p, _), flags in groups.items() if all(flags)}
    own = scene_file.phase_details
    for key in PHASE_DETAIL_FIELDS:
        needing = [p for p in present if key == "video" or p in timed]
        if key == "video" and not present:
            needing = [None]  # no trial yet: the system's video is still asked for
        if details.get(key) not in (None, ""):
            continue
        lacking = [p for p in needing if own.of(p).get(key) is None]
        if not lacking:
            continue
        if len(lacking) == len(needing) or None in lacking:
            out.append((None, key))
        out += [(p, key) for p in lacking if p is not None and len(lacking) < len(needing)]
    return tuple(out)


def missing_detail_fields(scene_file: SceneFile) -> tuple[str, ...]:
    """The system's details (keys) a complete submission still needs: the required ones,
    and the times in the category with time, where no phase gives its own
    (:func:`detail_gaps`)."""
    return tuple(k for p, k in detail_gaps(scene_file) if p is None)
