"""The attempts grid of a Picking or UnknownPicking trial, and the outcomes each phase records.

The protocol (paper, section VI; ``docs/phases.md``) tries each object of the trial's
subset (UnknownPicking: Table I's generalization items) in the five positions of the large
box and in each of its configurations: one :class:`~cepb_annotate.core.model.Attempt` per
object x configuration x position. An object whose configurations are not named yet gets
its five positions without a configuration (the checks of
:func:`cepb_annotate.core.phases.score_phase_trial` then ask for its names);
:func:`completed_grid` adds what naming them later makes due.

>>> from cepb_annotate.core.catalog import load_catalog
>>> from cepb_annotate.core.model import Configurations, PickingTrial
>>> catalog = load_catalog()
>>> mug = catalog.resolve("Mug").id
>>> trial = PickingTrial(subset=catalog.subset_of(mug))
>>> grid = grid_attempts(trial, catalog, Configurations({mug: ("upright", "lying")}))
>>> [(a.configuration, a.position) for a in grid if a.catalog_id == mug][:3]
[('upright', 'middle'), ('upright', 'front_left'), ('upright', 'front_right')]
>>> len(grid)  # ten objects, the mug in two configurations, the others in none yet
55
"""

from __future__ import annotations

from collections import Counter

from cepb_annotate.core.catalog import Catalog
from cepb_annotate.core.errors import InvalidValue
from cepb_annotate.core.model import (
    OUTCOME_TEXT,
    PHASE_CAUSES,
    PHASE_NAME,
    POSITIONS,
    Attempt,
    Configurations,
    PickingTrial,
)
from cepb_annotate.core.phases import expected_objects

GridKey = tuple[int, str | None, str]
"""(Table I id, configuration, position): one cell of the grid."""


def _key(attempt: Attempt) -> GridKey:
    return (attempt.catalog_id, attempt.configuration, attempt.position)


def grid_attempts(trial: PickingTrial, catalog: Catalog, configurations: Configurations) -> tuple[Attempt, ...]:
    """Every attempt the protocol asks of ``trial``, none recorded: per object (in Table I's
    order), per configuration (in the list's order, or none when it has none yet), the five
    positions (the middle first). Empty when the trial's subset is not recorded."""
    out = []
    for obj in expected_objects(trial, catalog):
        for configuration in configurations.of(obj.id) or (None,):
            out += [Attempt(obj.id, position, configuration) for position in POSITIONS]  # type: ignore[arg-type]
    return tuple(out)


def completed_grid(trial: PickingTrial, catalog: Catalog, configurations: Configurations) -> tuple[Attempt, ...]:
    """The trial's attempts with the grid's missing cells added, in the grid's order.

    Recorded attempts are all kept (those off the grid, and a cell tried twice, after the
    grid). An attempt without configuration and without outcome is dropped once its object
    has configurations: its cells are then the named ones.
    """
    named = {a.catalog_id for a in trial.attempts if configurations.of(a.catalog_id)}
    kept = [a for a in trial.attempts
            if not (a.configuration is None and a.outcome is None and a.time_s is None and not a.note
                    and a.catalog_id in named)]
    pool: dict[GridKey, list[int]] = {}
    for k, a in enumerate(kept):
        pool.setdefault(_key(a), []).append(k)
    grid, used = [], set()
    for cell in grid_attempts(trial, catalog, configurations):
        have = pool.get(_key(cell))
        if have:
            used.add(have[0])
            grid.append(kept[have.pop(0)])
        else:
            grid.append(cell)
    return (*grid, *(a for k, a in enumerate(kept) if k not in used))


def missing_cells(trial: PickingTrial, catalog: Catalog, configurations: Configurations) -> int:
    """How many cells of the grid the trial has no attempt for."""
    have = Counter(_key(a) for a in trial.attempts)
    missing = 0
    for cell in grid_attempts(trial, catalog, configurations):
        if have[_key(cell)]:
            have[_key(cell)] -= 1
        else:
            missing += 1
    return missing


def allowed_outcomes(phase: str) -> tuple[str, ...]:
    """What an attempt of this picking phase may record: placed, the phase's failure causes
    (UnknownPicking adds "wrong detection"), not attempted."""
    return ("placed", *PHASE_CAUSES[phase], "not_attempted")


def check_outcome(phase: str, outcome: str) -> None:
    """Refuse an outcome the phase does not record (InvalidValue, in the spec's words)."""
    if outcome not in allowed_outcomes(phase):
        words = OUTCOME_TEXT.get(outcome, repr(outcome))
        raise InvalidValue(f"a {PHASE_NAME[phase]} attempt does not record {words!r}")
