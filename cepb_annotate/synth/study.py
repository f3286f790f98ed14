"""The difficulty study: how cluttered random throws of each subset are.

Thousands of synthetic scenes per subset (:mod:`cepb_annotate.synth.generator`, geometry only),
each scored like a real trial: occluded fractions by :func:`geometry.occluded_fractions`,
γ and the scene difficulty ``D = (1 + γ) Σ d_i`` by the formulas of
:mod:`cepb_annotate.core.scoring`. The distribution of D per subset is the counterpart of the
paper's Fig. 4; the distribution of γ tells a user where their own trial stands
(:func:`standing`, backed by the packaged ``study_stats.json``).

Scene ``i`` of a study with seed ``S`` is ``generate_scene(subset, S, i)``, so the
numbers do not depend on how many processes computed them or in which order.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from functools import lru_cache
from importlib import resources
from typing import Any, Mapping, Sequence

import numpy as np

from cepb_annotate.core.catalog import load_catalog
from cepb_annotate.core.occlusion import occluded_fractions
from cepb_annotate.core.model import DEFAULT_CONVENTION, Convention
from cepb_annotate.core.scoring import clutter_factor, g
from cepb_annotate.synth.generator import DEFAULT_THROW, Throw, generate_scene, scene_outlines

PERCENTILES = (5, 25, 50, 75, 95)
QUANTILES = 101
"""How many evenly spaced γ quantiles (0 %, 1 %, ..., 100 %) the packaged statistics keep."""
STATS_RESOURCE = "study_stats.json"
NOT_CALIBRATED = "synthetic throws; the throw model is not calibrated to real trials"
"""Said wherever a trial's standing among random throws is printed."""


def subset_key(subset: Any) -> str:
    """``"1"``-``"4"`` or ``"full"``: the subset as a JSON key."""
    return str(subset)


def scene_numbers(subset: Any, seed: int, index: int, convention: Convention = DEFAULT_CONVENTION,
                  throw: Throw = DEFAULT_THROW) -> tuple[float, float]:
    """(γ, D) of one synthetic scene."""
    catalog = load_catalog()
    scene = generate_scene(subset, seed, index, catalog=catalog, throw=throw)
    fractions = occluded_fractions(scene_outlines(scene))
    gamma = clutter_factor([g(fractions.get(str(i + 1), 1.0), convention) for i in range(len(scene.objects))],
                           convention)
    if gamma is None:
        raise ValueError(f"scene {index} of subset {subset} has no objects")
    total = math.fsum(catalog.get(o.catalog_id).difficulty(convention.weights) for o in scene.objects)
    return float(gamma), (1.0 + float(gamma)) * total


Job = tuple[Any, int, int, int, Throw]
"""(subset, seed, first scene, scene count, throw model)."""


def scene_chunk(job: Job) -> tuple[Any, int, list[tuple[float, float]]]:
    """Worker entry point: scenes ``start .. start + count - 1`` of one subset."""
    subset, seed, start, count, throw = job
    return subset, start, [scene_numbers(subset, seed, i, throw=throw) for i in range(start, start + count)]


def summary(values: Sequence[float]) -> dict[str, float]:
    """Mean, sample standard deviation and the :data:`PERCENTILES` of some numbers."""
    a = np.asarray(values, dtype=float)
    out = {"mean": float(a.mean()), "sd": float(a.std(ddof=1)) if len(a) > 1 else 0.0}
    for p, v in zip(PERCENTILES, np.percentile(a, PERCENTILES)):
        out[f"p{p}"] = float(v)
    return out


@dataclass(frozen=True)
class SubsetStudy:
    """The numbers of one subset's scenes (in scene order; possibly partial)."""

    subset: Any
    gammas: tuple[float, ...]
    difficulties: tuple[float, ...]
    planned: int
    """How many scenes were asked for (more than were computed after an interruption)."""

    @property
    def complete(self) -> bool:
        return len(self.gammas) == self.planned

    def as_dict(self) -> dict[str, Any]:
        q = np.quantile(np.asarray(self.gammas), np.linspace(0, 1, QUANTILES)) if self.gammas else []
        return {
            "scenes": len(self.gammas),
            "gamma": summary(self.gammas) if self.gammas else None,
            "difficulty": summary(self.difficulties) if self.difficulties else None,
            "gamma_quantiles": [round(float(v), 6) for v in q],
        }


@dataclass(frozen=True)
class StudyResult:
    """A whole study: one :class:`SubsetStudy` per subset, and how it was made."""

    seed: int
    subsets: tuple[SubsetStudy, ...]
    convention: Convention = DEFAULT_CONVENTION
    interrupted: bool = False
    notes: Mapping[str, Any] = field(default_factory=dict)
    throw: Throw = DEFAULT_THROW

    def as_dict(self) -> dict[str, Any]:
        """The ``study_stats.json`` content."""
        return {
            "about": "gamma and scene difficulty of random synthetic throws (cepb-annotate study)",
            "seed": self.seed,
            "convention": self.convention.as_dict(),
            "interrupted": self.interrupted,
            "throw": self.throw.as_dict(),
            "subsets": {subset_key(s.subset): s.as_dict() for s in self.subsets},
        }


def collect(subsets: Sequence[Any], planned: int | Mapping[str, int], seed: int,
            chunks: Sequence[tuple[Any, int, list[tuple[float, float]]]], interrupted: bool = False,
            throw: Throw = DEFAULT_THROW) -> StudyResult:
    """Assemble finished chunks (in any order) into a result ordered by scene index."""
    by_subset: dict[str, dict[int, tuple[float, float]]] = {subset_key(s): {} for s in subsets}
    for subset, start, values in chunks:
        for k, v in enumerate(values):
            by_subset[subset_key(subset)][start + k] = v
    studies = []
    for s in subsets:
        done = by_subset[subset_key(s)]
        pairs = [done[i] for i in sorted(done)]
        wanted = planned if isinstance(planned, int) else planned[subset_key(s)]
        studies.append(SubsetStudy(s, tuple(p[0] for p in pairs), tuple(p[1] for p in pairs), wanted))
    return StudyResult(seed, tuple(studies), interrupted=interrupted, throw=throw)


def jobs(subsets: Sequence[Any], scenes: int | Mapping[str, int], seed: int, chunk: int,
         throw: Throw = DEFAULT_THROW) -> list[Job]:
    """The chunks of work, subset by subset (``scenes`` per subset, or by subset key)."""
    out: list[Job] = []
    for s in subsets:
        n = scenes if isinstance(scenes, int) else scenes[subset_key(s)]
        out += [(s, seed, start, min(chunk, n - start), throw) for start in range(0, n, chunk)]
    return out


@lru_cache(maxsize=1)
def packaged_stats() -> Mapping[str, Any]:
    """The shipped study (``cepb_annotate/synth/study_stats.json``)."""
    text = resources.files(__package__).joinpath(STATS_RESOURCE).read_text(encoding="utf-8")
    return json.loads(text)


def standing(gamma: float | None, subset: Any, convention: Convention = DEFAULT_CONVENTION) -> str | None:
    """Where a trial's γ stands among random synthetic throws of the same subset.

    ``"gamma = 0.25: more cluttered than 50 % of random subset-1 scenes (synthetic
    throws; the throw model is not calibrated to real trials)"``; None when
    γ is unknown, the subset was not studied, or γ was computed under another
    convention than the study's (the numbers would not be comparable).
    """
    if gamma is None or not math.isfinite(gamma):
        return None
    stats = packaged_stats()
    entry = stats.get("subsets", {}).get(subset_key(subset))
    if not entry or not entry.get("gamma_quantiles") or not _same_gamma(stats.get("convention", {}), convention):
        return None
    if stats.get("throw", DEFAULT_THROW.as_dict()) != DEFAULT_THROW.as_dict():
        return None
    q = np.asarray(entry["gamma_quantiles"], dtype=float)
    share = float(np.interp(gamma, q, np.linspace(0, 100, len(q)), left=0.0, right=100.0))
    # Plateaus (equal quantiles) make interp ambiguous at exactly their value: take the middle.
    lo = float(np.searchsorted(q, gamma, side="left")) / (len(q) - 1) * 100
    hi = float(np.searchsorted(q, gamma, side="right")) / (len(q) - 1) * 100
    if hi - lo > 1:
        share = (lo + hi) / 2
    name = "full-set" if subset_key(subset) == "full" else f"subset-{subset}"
    return f"gamma = {gamma:.2f}: more cluttered than {share:.0f} % of random {name} scenes ({NOT_CALIBRATED})"


def _same_gamma(stored: Mapping[str, Any], convention: Convention) -> bool:
    """Whether the study's gamma is comparable: only the sigmoid and its aggregation
    shape gamma (the weights and the time clamp do not)."""
    return stored.get("sigmoid") == convention.sigmoid and stored.get("gamma") == convention.gamma
