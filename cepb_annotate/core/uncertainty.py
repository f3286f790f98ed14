"""How much the unsure pairs of a depth order change the score (``docs/order.md``).

Given a run and some pairs of its objects whose order is in doubt (the suggestion's
unsure pairs, those the user marks), the range of γ, of the scene difficulty and of the
achievable maximum over the orders those pairs can take:

* **exact** for up to :data:`EXACT_LIMIT` pairs: every combination of the pairs' two
  orders (the others kept as the ranks say) is scored, leaving out the combinations no
  ranks can express (a cycle with the other pairs' order);
* **bounded** beyond: an object's occluded fraction is largest with all its unsure
  partners in front of it and smallest with all behind, and γ, D and the maximum only
  grow with each fraction, so scoring the two extremes bounds every combination.

Every number comes from :func:`cepb_annotate.core.scoring.score_run` given the fractions,
and every fraction from :func:`cepb_annotate.core.occlusion.covered_fraction` (formula 1
with the occluders named): the rules stay where they are written.
"""

from __future__ import annotations

import itertools
from collections.abc import Collection, Mapping, Sequence
from dataclasses import dataclass

import shapely
from shapely.geometry.base import BaseGeometry

from cepb_annotate.core.catalog import Catalog
from cepb_annotate.core.model import DEFAULT_CONVENTION, Convention, Run
from cepb_annotate.core.occlusion import covered_fraction, outlines_to_geometries
from cepb_annotate.core.scoring import RunReport, score_run, scored_instances

EXACT_LIMIT = 10
"""Up to this many unsure pairs every combination is scored (2^10 = 1,024 of them)."""


@dataclass(frozen=True)
class NumberRange:
    value: float | None
    """With the run's own ranks."""
    lo: float | None
    hi: float | None

    def as_list(self) -> list[float | None]:
        return [self.lo, self.hi]


@dataclass(frozen=True)
class ScoreRange:
    """γ, D and the maximum, and their range over the flips of some pairs."""

    pairs: tuple[tuple[str, str], ...]
    """The pairs that may flip (each as (front, back) in the run's ranks; a tie as given)."""
    exact: bool
    orders: int
    """How many orders were scored."""
    gamma: NumberRange
    scene_difficulty: NumberRange
    max_score: NumberRange

    def text(self, digits: int = 3) -> str:
        """``γ 0.214 (0.201 to 0.233 if the 2 unsure pairs flip)``."""
        g = self.gamma
        if g.value is None:
            return "γ not computed"
        if not self.pairs:
            return f"γ {g.value:.{digits}f} (no unsure pairs)"
        what = "the unsure pair flips" if len(self.pairs) == 1 else f"the {len(self.pairs)} unsure pairs flip"
        within = "" if self.exact else "within "
        assert g.lo is not None and g.hi is not None
        return f"γ {g.value:.{digits}f} ({within}{g.lo:.{digits}f} to {g.hi:.{digits}f} if {what})"

    def contains_gamma(self, gamma: float, tolerance: float = 1e-9) -> bool:
        lo, hi = self.gamma.lo, self.gamma.hi
        return lo is not None and hi is not None and lo - tolerance <= gamma <= hi + tolerance


def _range(values: Sequence[float | None], current: float | None) -> NumberRange:
    if current is None:
        return NumberRange(None, None, None)
    known = [v for v in values if v is not None] + [current]
    return NumberRange(current, min(known), max(known))


def _acyclic(n: int, edges: Collection[tuple[int, int]]) -> bool:
    out: dict[int, list[int]] = {}
    indeg = [0] * n
    for a, b in edges:
        out.setdefault(a, []).append(b)
        indeg[b] += 1
    ready = [k for k in range(n) if indeg[k] == 0]
    seen = 0
    while ready:
        k = ready.pop()
        seen += 1
        for t in out.get(k, ()):
            indeg[t] -= 1
            if indeg[t] == 0:
                ready.append(t)
    return seen == n


def score_range(
    run: Run,
    catalog: Catalog,
    pairs: Sequence[tuple[str, str]],
    convention: Convention = DEFAULT_CONVENTION,
    *,
    exact_limit: int = EXACT_LIMIT,
) -> ScoreRange:
    """The range of the run's numbers over the orders of ``pairs`` (uids; pairs that do
    not overlap, or name hidden or unoutlined objects, cannot change anything and are left out)."""
    instances = [i for i in scored_instances(run, catalog) if not i.hidden and i.outline]
    geoms_all = outlines_to_geometries([i.outline for i in instances])
    keep = [k for k, g in enumerate(geoms_all) if not g.is_empty]
    live = [instances[k] for k in keep]
    geoms: list[BaseGeometry] = [geoms_all[k] for k in keep]
    index = {inst.uid: k for k, inst in enumerate(live)}
    n = len(live)
    base = score_run(run, catalog, convention)

    overlapping: set[tuple[int, int]] = set()
    if n:
        tree = shapely.STRtree(geoms)
        left, right = tree.query(geoms, predicate="intersects")
        overlapping = {(int(a), int(b)) for a, b in zip(left, right) if a != b}
    occluders = {k: {m for m in range(n) if (m, k) in overlapping and live[m].depth <= live[k].depth} for k in range(n)}

    flips: list[tuple[int, int]] = []
    names: list[tuple[str, str]] = []
    for ua, ub in pairs:
        ia, ib = index.get(ua), index.get(ub)
        if ia is None or ib is None or (ia, ib) not in overlapping or {ia, ib} in [set(f) for f in flips]:
            continue
        front, back = (ia, ib) if live[ia].depth <= live[ib].depth else (ib, ia)
        flips.append((front, back))
        names.append((live[front].uid, live[back].uid))
    if not flips:
        return ScoreRange((), True, 1, _range([], base.gamma), _range([], base.scene_difficulty),
                          _range([], base.max_score))

    flipped = {frozenset(f) for f in flips}
    partners: dict[int, set[int]] = {}
    for a, b in flips:
        partners.setdefault(a, set()).add(b)
        partners.setdefault(b, set()).add(a)
    sure = {k: occluders[k] - partners.get(k, set()) for k in range(n)}
    cache: dict[tuple[int, frozenset[int]], float] = {}

    def fraction(k: int, front_partners: frozenset[int]) -> float:
        key = (k, front_partners)
        if key not in cache:
            cache[key] = covered_fraction(geoms[k], [geoms[m] for m in sure[k] | front_partners])
        return cache[key]

    current = {inst.uid: x for inst, x in ((live[k], fraction(k, frozenset(occluders[k] & partners.get(k, set()))))
                                           for k in range(n))}

    def report(fronts: Mapping[int, frozenset[int]]) -> RunReport:
        fr = dict(current)
        for k, f in fronts.items():
            fr[live[k].uid] = fraction(k, f)
        return score_run(run, catalog, convention, fractions=fr)

    reports: list[RunReport] = []
    exact = len(flips) <= exact_limit
    if exact:
        strict = {(a, b) for a, b in overlapping if live[a].depth < live[b].depth and frozenset((a, b)) not in flipped}
        for choice in itertools.product((False, True), repeat=len(flips)):
            edges = set(strict)
            fronts: dict[int, set[int]] = {k: set() for k in partners}
            for (a, b), swap in zip(flips, choice):
                f, bk = (b, a) if swap else (a, b)
                edges.add((f, bk))
                fronts[bk].add(f)
            if not _acyclic(n, edges):
                continue
            reports.append(report({k: frozenset(v) for k, v in fronts.items()}))
    else:
        reports.append(report({k: frozenset() for k in partners}))
        reports.append(report({k: frozenset(v) for k, v in partners.items()}))
    return ScoreRange(
        pairs=tuple(names),
        exact=exact,
        orders=len(reports),
        gamma=_range([r.gamma for r in reports], base.gamma),
        scene_difficulty=_range([r.scene_difficulty for r in reports], base.scene_difficulty),
        max_score=_range([r.max_score for r in reports], base.max_score),
    )
