"""One trial's suggested order, set beside its own, with the score's range: what
``cepb-annotate order`` prints and the app's "Suggest order" shows."""

from __future__ import annotations

import dataclasses
from collections.abc import Collection, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from cepb_annotate.core.catalog import Catalog
from cepb_annotate.core.model import DEFAULT_CONVENTION, Convention, Run
from cepb_annotate.core.order import UNSURE_BELOW, OrderSuggestion, PairOrder, Pictures, agrees, prepare, suggest_order
from cepb_annotate.core.scoring import scored_instances
from cepb_annotate.core.uncertainty import ScoreRange, score_range


def with_ranks(run: Run, ranks: Mapping[str, int]) -> Run:
    """The run with these ranks (instances they do not name keep theirs)."""
    return dataclasses.replace(run, instances=tuple(
        dataclasses.replace(i, depth=ranks[i.uid]) if i.uid in ranks and ranks[i.uid] != i.depth else i
        for i in run.instances
    ))


def flipped(run: Run, front: str, back: str) -> Run:
    """The run with ``back`` brought in front of ``front``: it takes ``front``'s rank and
    everything from that rank on (``back`` aside) moves one back. The order of every other
    pair stays, except of ``back`` with the objects that lay between the two."""
    ranks = {i.uid: i.depth for i in run.instances}
    r = ranks[front]
    new = {u: (d + 1 if d >= r and u != back else d) for u, d in ranks.items()}
    new[back] = r
    return with_ranks(run, new)


@dataclass(frozen=True)
class OrderReport:
    image: str
    suggestion: OrderSuggestion
    file_ranks: Mapping[str, int]
    """The trial's own ranks (of the instances looked at)."""
    unsure: tuple[PairOrder, ...]
    """Pairs that matter and are unsure, or marked so."""
    suggested: ScoreRange
    """γ, D, the maximum with the suggested ranks, over the flips of the unsure pairs."""
    current: ScoreRange
    """The same with the trial's own ranks."""

    def agrees_with_file(self, pair: PairOrder) -> bool | None:
        return agrees(pair, self.file_ranks)

    @property
    def disagreeing(self) -> tuple[PairOrder, ...]:
        """Pairs that matter where the trial's ranks say the opposite of the suggestion."""
        return tuple(p for p in self.suggestion.pairs if p.matters and self.agrees_with_file(p) is False)

    def as_dict(self) -> dict[str, Any]:
        """One entry of ``order --json``'s ``trials``."""
        s = self.suggested
        return {
            "image": self.image,
            "cues": list(self.suggestion.cues_available),
            "pairs": [
                {"front": p.front, "back": p.back, "confidence": p.confidence, "cue": p.cue, "matters": p.matters,
                 "agrees_with_file": self.agrees_with_file(p), "overlap_area": p.overlap_area,
                 "overruled": p.overruled}
                for p in self.suggestion.pairs
            ],
            "ranks": dict(self.suggestion.ranks),
            "gamma": s.gamma.value,
            "gamma_range": s.gamma.as_list(),
            "scene_difficulty": s.scene_difficulty.value,
            "scene_difficulty_range": s.scene_difficulty.as_list(),
            "max_score": s.max_score.value,
            "max_score_range": s.max_score.as_list(),
            "range_exact": s.exact,
            "unsure": [[p.front, p.back] for p in self.unsure],
            "cycles_broken": self.suggestion.cycles_broken,
            "file": {
                "gamma": self.current.gamma.value,
                "gamma_range": self.current.gamma.as_list(),
                "disagreeing": [[p.front, p.back] for p in self.disagreeing],
            },
        }


def order_report(
    run: Run,
    catalog: Catalog,
    photo: np.ndarray | None = None,
    depth: np.ndarray | None = None,
    *,
    convention: Convention = DEFAULT_CONVENTION,
    unsure_below: float = UNSURE_BELOW,
    marked: Collection[frozenset[str]] = (),
    pictures: Pictures | None = None,
) -> OrderReport:
    """Suggest the trial's order and say how much the unsure pairs (and ``marked`` ones) matter."""
    pic = pictures if pictures is not None else prepare(photo, depth)
    instances = scored_instances(run, catalog)
    suggestion = suggest_order(instances, pictures=pic)
    unsure = tuple(p for p in suggestion.pairs if p.matters and (p.confidence < unsure_below or p.key in marked))
    pairs = [(p.front, p.back) for p in unsure]
    applied = with_ranks(run, suggestion.ranks)
    return OrderReport(
        image=run.image.file_name,
        suggestion=suggestion,
        file_ranks={i.uid: i.depth for i in instances if i.uid in suggestion.ranks},
        unsure=unsure,
        suggested=score_range(applied, catalog, pairs, convention),
        current=score_range(run, catalog, pairs, convention),
    )
