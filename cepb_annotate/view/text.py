"""What the control panel says: object choices, the status line, trials, the selection.

Pure functions of the session and the catalog (no viser), so they are tested without a
browser. Every string that came from a file is escaped with :func:`cepb_annotate.view.scene.esc`
before it reaches Markdown or HTML.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

from cepb_annotate.core.details import TIME_FIELDS, detail_gaps, missing_detail_fields
from cepb_annotate.core.catalog import Catalog, CatalogObject
from cepb_annotate.core.model import PHASE_DETAIL_FIELDS, PHASE_NAME, Run, SceneFile, Subset, Weights, read_subset
from cepb_annotate.core.scoring import ScoreSummary
from cepb_annotate.session.session import Session
from cepb_annotate.view.scene import esc, percent

SUBSET_OPTIONS: tuple[str, ...] = ("(not set)", "1", "2", "3", "4", "full")


def subset_from_option(option: str) -> Subset | None:
    """The run's subset for a dropdown entry."""
    return None if option == SUBSET_OPTIONS[0] else read_subset(option)


def subset_option(subset: Subset | None) -> str:
    return SUBSET_OPTIONS[0] if subset is None else str(subset)


def object_choices(catalog: Catalog, subset: Subset | None, weights: Weights = "total") -> dict[str, int]:
    """Dropdown entry -> catalog id: the run's subset first, then every other object.

    An entry reads ``Tomato Soup can · id 3 · d 1.75`` (``· subset 2`` for objects outside
    the run's subset), so typing an id or a name in the filter finds it. ``#`` is kept for
    the depth rank, the one number the photo's labels and the tables show with it.
    """
    inside: list[CatalogObject] = []
    if subset is not None:
        inside = list(catalog.subset(subset))
    ids = {o.id for o in inside}
    rest = [o for o in catalog.scorable if o.id not in ids]
    out: dict[str, int] = {}
    for obj in inside:
        out[f"{obj.name} · id {obj.id} · d {obj.difficulty(weights):.2f}"] = obj.id
    for obj in rest:
        where = catalog.subset_of(obj.id)
        suffix = f" · subset {where}" if where is not None and subset is not None else ""
        out[f"{obj.name} · id {obj.id} · d {obj.difficulty(weights):.2f}{suffix}"] = obj.id
    return out


def filter_choices(choices: Mapping[str, int], text: str, catalog: Catalog | None = None) -> tuple[str, ...]:
    """The entries whose text (or an alias of their object) contains every typed word."""
    words = text.casefold().split()
    if not words:
        return tuple(choices)
    aliases: dict[int, str] = {}
    if catalog is not None:
        aliases = {o.id: " ".join(o.aliases).casefold() for o in catalog.scorable}
    return tuple(
        label for label, object_id in choices.items()
        if all(w in label.casefold() or w in aliases.get(object_id, "") or w == f"#{object_id}" for w in words)
    )


def _words(text: str) -> set[str]:
    return {w.strip(".,'()#·") for w in text.casefold().replace("-", " ").split()} - {""}


def chosen_by_typing(choices: Mapping[str, int], typed: str, catalog: Catalog) -> str | None:
    """The entry typing ``typed`` chooses, or None while it leaves a choice: an exact id,
    name or alias; else the only entry listed; else the only entry whose name or an
    alias has every typed word as a whole word ("clamp" is the Small Clamp, not the
    Clamping Plate); else the only entry whose name starts with the typed text."""
    typed = typed.strip()
    if not typed:
        return None
    exact = catalog.match(typed.lstrip("#"))
    if exact is not None and (label := choice_label(choices, exact.id)) is not None:
        return label
    options = filter_choices(choices, typed, catalog)
    if len(options) == 1:
        return options[0]
    wanted = _words(typed)
    by_word = [label for label in options if wanted <= _words(" ".join(
        (catalog.get(choices[label]).name, *catalog.get(choices[label]).aliases)))]
    if len(by_word) == 1:
        return by_word[0]
    by_prefix = [label for label in options if catalog.get(choices[label]).name.casefold().startswith(typed.casefold())]
    return by_prefix[0] if len(by_prefix) == 1 else None


def choice_label(choices: Mapping[str, int], object_id: int | None) -> str | None:
    if object_id is None:
        return None
    return next((label for label, i in choices.items() if i == object_id), None)


def status_markdown(session: Session, catalog: Catalog, *, photo_problem: str | None = None,
                    assist: bool = False) -> str:
    """One line saying what a click does now (``assist``: the editor's Assist mode is on)."""
    s = session
    if not s.has_trial:
        if s.scene_file.vision_trials:
            return "**Click a configuration in the Vision tab** (or press **J**) to show its photo."
        return "**Open a photo or a scene file** (Files tab) to start."
    parts = []
    proposed = s.run.instance(s.proposal) if s.proposal is not None else None
    if s.floor_marking is not None:
        parts.append(f"Marking the **box's floor**: click corner {len(s.floor_marking) + 1} of 4 of its inner floor "
                     "on the photo, in order around it. **Esc** stops.")
    elif proposed is not None:
        parts.append(f"Proposed outline of **{esc(proposed.label)}**: **Enter** keeps it, **Esc** discards it; a click "
                     "on the object refines it (shift-click: a point that is not the object); **P** / **T** change its pose.")
    elif assist and s.draft == () and s.draft_object is not None:
        parts.append(f"**Assist:** click the **{esc(catalog.get(s.draft_object).name)}** on the photo, well inside "
                     "what shows of it: its whole outline is proposed. **Esc** cancels.")
    elif s.draft is not None:
        name = catalog.get(s.draft_object).name if s.draft_object is not None else "?"
        n = len(s.draft)
        hint = ("click the first point, or press **C**, to close" if n >= 3
                else f"click {3 - n} more point{'s' if 3 - n > 1 else ''}")
        parts.append(f"Outlining **{esc(name)}**: {n} point{'s' if n != 1 else ''}; {hint}. **Esc** cancels.")
    elif s.selected is not None and s.selected_instance is not None:
        inst = s.selected_instance
        parts.append(f"Selected **{esc(inst.label)}**: drag its round handles; shift-click an edge adds a point; "
                     "**Delete** removes it. Pick an object in the list to outline the next one.")
    elif s.vision_photo is not None and not s.run.instances:
        parts.append("**This Vision photo's object is not labelled:** choose it in the **Object** list, then click "
                     "its outline point by point (or press **A** and click it once).")
    elif not s.run.instances:
        parts.append("**Start here:** choose the object on top of the pile in the **Object** list, then click "
                     "its whole outline on the photo point by point, hidden parts included. The **Help** tab "
                     "has the steps; **Files → Open the outlined example** shows a finished annotation.")
    else:
        parts.append("Choose the object to outline in the **Object** list (or press **N**), then click its "
                     "outline point by point. Click inside an outline to select it.")
    if photo_problem == "missing":
        parts.append("_The photo of this trial is missing: open it (Files) to see it; the outlines are kept._")
    elif photo_problem:
        parts.append(f"_Photo: {esc(photo_problem)}_")
    return "  \n".join(parts)


def selected_markdown(session: Session) -> str:
    inst = session.selected_instance if session.has_trial else None
    if inst is None:
        return "Nothing selected: click inside an outline."
    if session.vision_photo is not None:
        catalog_text = f"catalog id {inst.catalog_id}" if inst.catalog_id is not None else "not in the catalog"
        return f"**{esc(inst.label)}** ({catalog_text}), the labelled instance of this Vision photo."
    x = 1.0 if inst.hidden else session.fractions.get(inst.uid)
    state = "hidden" if inst.hidden else f"occluded {percent(x)}"
    catalog_text = f"catalog id {inst.catalog_id}" if inst.catalog_id is not None else "not in the catalog"
    return f"**#{inst.depth} {esc(inst.label)}** (depth rank {inst.depth}; {catalog_text}), {state}."


def trial_options(session: Session) -> tuple[str, ...]:
    """One dropdown entry per trial (numbered, so equal file names stay apart)."""
    runs = session.scene_file.runs
    if not runs:
        return ("(no trial)",)
    return tuple(f"{k + 1}: {run.image.file_name}" for k, run in enumerate(runs))


def trial_index(option: str) -> int:
    """The trial a dropdown entry names."""
    head = option.split(":", 1)[0]
    return int(head) - 1 if head.isdigit() else 0


def _num(value: float | None, digits: int = 2) -> str:
    return "—" if value is None else f"{value:.{digits}f}"


def trials_html(summary: ScoreSummary, current: int) -> str:
    """Every trial's maximum and scores, and the means over trials (the final score)."""
    rows = []
    for k, r in enumerate(summary.runs):
        style = ' style="font-weight:bold"' if k == current else ""
        rows.append(f"<tr{style}><td>{k + 1}</td><td>{esc(r.image)}</td><td>{len(r.objects)}</td>"
                    f"<td>{_num(r.max_score)}</td><td>{_num(r.score)}</td><td>{_num(r.timed_score)}</td></tr>")
    head = "<tr><th>#</th><th>photo</th><th>N</th><th>max</th><th>s<sub>F</sub></th><th>timed</th></tr>"
    foot = (f"<tr><td></td><td><b>mean</b></td><td></td><td><b>{_num(summary.mean_max_score)}</b></td>"
            f"<td><b>{_num(summary.mean_score)}</b></td><td><b>{_num(summary.mean_timed_score)}</b></td></tr>")
    note = "" if len(summary.runs) >= 3 else "<small>The benchmark asks for at least three consecutive trials.</small>"
    return f'<table style="width:100%;font-size:0.85em">{head}{"".join(rows)}{foot}</table>{note}'


def details_markdown(scene_file: SceneFile) -> str:
    """Which submission details a complete bundle still needs (the times too when every
    trial is timed: that is the category with time)."""
    missing = missing_detail_fields(scene_file)
    per_phase = [(p, k) for p, k in detail_gaps(scene_file) if p is not None]
    phases = ""
    if per_phase:
        named = ", ".join(f"{esc(PHASE_NAME[p])} {esc(field_words(k))}" for p, k in per_phase)
        phases = (f" Some phases give their own video or times, and these still have none: {named} "
                  "(Phases tab, Submission, per phase; or fill the system's here for every phase).")
    if not missing:
        done = "All required system details are filled in." if per_phase else "All required details are filled in."
        return f"{done}{phases} They are remembered for your next session."
    names = ", ".join(esc(k.removesuffix("_s").replace("_", " ")) for k in missing)
    timed = any(k in TIME_FIELDS for k in missing)
    times = (" The trials are timed, so the four times are needed too (clear the elapsed time in Run for "
             "the category without time)." if timed else " Times are optional for untimed trials.")
    return f"Required before a submission: {names}.{times}{phases} Filled-in details are remembered."


def outcomes_markdown(run: Run) -> str:
    """The Run tab's line on the outcomes: how many are recorded, which objects still have none."""
    if not run.instances:
        return ""
    if run.outcomes is None:
        return ("_No outcome recorded yet._ Choose each object's outcome in its row's list above (or click its "
                "row and press the key: **P** placed, **1**-**8** a failure cause, **9** not attempted); "
                "once one is recorded, objects without one count as not attempted.")
    placed = sum(1 for v in run.outcomes.values() if v == "placed")
    unrecorded = [f"#{i.depth} {esc(i.label)}" for i in sorted(run.instances, key=lambda i: i.depth)
                  if i.uid not in run.outcomes]
    text = f"Outcomes recorded for {len(run.outcomes)} of {len(run.instances)} objects ({placed} placed)."
    if unrecorded:
        text += f" Not attempted (nothing recorded): {', '.join(unrecorded)}."
    return text


WHERE_TO_FIX: Mapping[str, str] = {
    **dict.fromkeys(PHASE_DETAIL_FIELDS, "Phases tab, Submission, per phase"),
    "stage": "Run tab, Stage",
    "subset": "Run tab, Subset",
    "outcomes": "Annotate tab, the objects table",
    "photo": "Files tab, Open photo",
    "sequence": "the pick sequence",
    "placed_order": "the placing order",
}
"""Where the app fixes each kind of gap a submission can have in a trial."""


def field_words(key: str) -> str:
    """A submission detail's key in words: ``robot model``, ``time vision (s)``."""
    words = key.split("_")
    return " ".join(words[:-1]) + " (s)" if words[-1] == "s" else " ".join(words)


def bundle_needs(missing: Sequence[tuple[str, str]]) -> tuple[str, ...]:
    """What a submission still needs, in the user's words with where to fix it, from the
    bundle's ``(field, description)`` pairs (``system.robot_model``, ``clutter.trials[1].stage``):
    the details by their field labels, a trial's gaps by its description."""
    details = [field_words(f.removeprefix("system.")) for f, _ in missing if f.startswith("system.")]
    out = [f"the details {', '.join(details)} (Submission details, above)"] if details else []
    for field, description in missing:
        if field.startswith("system."):
            continue
        where = WHERE_TO_FIX.get(field.rsplit(".", 1)[-1])
        out.append(f"{description} ({where})" if where else description)
    return tuple(out)


def bundle_needs_markdown(missing: Sequence[tuple[str, str]], *, timed: bool) -> str:
    """The line above the submission details: what the bundle still needs, or that it is complete."""
    if not missing:
        return "**Ready:** the submission bundle is complete. Filled-in details are remembered for your next session."
    needs = "; ".join(esc(n) for n in bundle_needs(missing))
    times = (" The trials are timed, so the four times are needed too (clear the elapsed time in Run for the "
             "category without time)." if timed else "")
    return (f"**Still needed for the submission bundle** (fields marked *needed*): {needs}.{times} "
            "The draft bundle can be downloaded meanwhile.")

