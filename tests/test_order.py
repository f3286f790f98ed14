"""The suggested depth order (core/order.py) and the score's range (core/uncertainty.py),
on constructed pictures whose true order is known: each cue alone, cues that disagree, a
cycle of weak evidence, an overlap hidden behind a third object, no pictures at all; the
range against a hand computation and against brute force over every ranking."""

from __future__ import annotations

import dataclasses
import itertools
import math

import numpy as np
import pytest

from cepb_annotate.core.catalog import load_catalog
from cepb_annotate.core.model import Image, Instance, Run
from cepb_annotate.core.order import CUE_WEIGHTS, Vote, combine, suggest_order
from cepb_annotate.core.order_report import flipped, order_report, with_ranks
from cepb_annotate.core.scoring import g, score_run
from cepb_annotate.core.uncertainty import score_range
from cepb_annotate.core.outlines import outline_to_geometry
from order_scenes import A, B, H, W, inst, mask, rect, texture, two_objects

CATALOG = load_catalog()


@pytest.mark.parametrize("front", ["a", "b"])
def test_depth_alone_puts_the_nearer_surface_in_front(front: str) -> None:
    instances, _, dep = two_objects(front, photo=False)
    s = suggest_order(instances, None, dep)
    (pair,) = s.pairs
    assert (pair.front, pair.cue, pair.matters) == (front, "depth", True)
    assert pair.confidence > 0.9
    assert s.ranks[front] < s.ranks[pair.back]
    assert s.cues_available == ("depth",)


@pytest.mark.parametrize("front", ["a", "b"])
def test_appearance_and_edges_each_find_the_object_painted_on_top(front: str) -> None:
    instances, rgb, _ = two_objects(front, depth=False)
    s = suggest_order(instances, rgb, None)
    (pair,) = s.pairs
    votes = {v.cue: v for v in pair.votes}
    assert set(votes) == {"appearance", "edges"}
    assert votes["appearance"].front == front and votes["appearance"].confidence > 0.8
    assert votes["edges"].front == front and votes["edges"].confidence > 0.5
    assert pair.front == front and pair.confidence > 0.9


def test_edges_alone_when_both_objects_look_the_same() -> None:
    """Two sheets of the same grey card: only the front sheet's border shows (a shadow line)."""
    rgb = texture((150, 150, 150), 3, 6.0)
    for box in (B, A):  # A in front: its outline is drawn last, over B
        m = mask(box)
        inner = mask((box[0] + 1.5, box[1] + 1.5, box[2] - 1.5, box[3] - 1.5))
        rgb[m & ~inner] = 60.0
        rgb[inner] = texture((150, 150, 150), 4, 6.0)[inner]
    s = suggest_order([inst("a", A), inst("b", B)], rgb.astype(np.uint8), None)
    (pair,) = s.pairs
    assert [v.cue for v in pair.votes] == ["edges"]
    assert (pair.front, pair.cue) == ("a", "edges")


def test_when_the_cues_disagree_the_stronger_log_odds_win_with_less_confidence() -> None:
    # The photo shows b on top, the depth image a: a scene the cues cannot both be right about.
    instances, rgb, _ = two_objects("b", depth=False)
    _, _, dep = two_objects("a", photo=False)
    s = suggest_order(instances, rgb, dep)
    (pair,) = s.pairs
    fronts = {v.cue: v.front for v in pair.votes}
    assert fronts["depth"] == "a" and fronts["appearance"] == "b"
    expected_front, expected_conf, expected_cue = combine(pair.votes, "a", "b")
    assert (pair.front, pair.confidence, pair.cue) == (expected_front, pytest.approx(expected_conf), expected_cue)
    assert pair.confidence < max(v.confidence for v in pair.votes)
    # the deciding cue is one that voted for the decision
    assert fronts[pair.cue] == pair.front


def test_combine_is_independent_log_odds() -> None:
    votes = [Vote("depth", "a", 0.9, ""), Vote("appearance", "b", 0.9, "")]
    front, conf, cue = combine(votes, "a", "b")
    logit = math.log(0.95 / 0.05)
    total = (CUE_WEIGHTS["depth"] - CUE_WEIGHTS["appearance"]) * logit
    assert (front, cue) == ("a", "depth")
    assert conf == pytest.approx(2 / (1 + math.exp(-total)) - 1)
    assert combine([], "a", "b") == ("a", 0.0, "none")


def test_a_cycle_of_evidence_is_broken_at_its_weakest_pair() -> None:
    """A pinwheel: a over b, b over c (clearly), c over a (a muddle of both colours)."""
    boxes = {"a": (10.0, 10.0, 80.0, 60.0), "b": (60.0, 20.0, 130.0, 90.0), "c": (20.0, 45.0, 90.0, 110.0)}
    looks = {"a": texture((210, 40, 40), 1, 8), "b": texture((40, 200, 40), 2, 8), "c": texture((40, 40, 210), 3, 8)}
    rgb = np.full((H, W, 3), 128.0)
    m = {u: mask(bx) for u, bx in boxes.items()}
    for u in "abc":
        rgb[m[u]] = looks[u][m[u]]
    ab, bc, ca = m["a"] & m["b"], m["b"] & m["c"], m["c"] & m["a"]
    rgb[ab] = looks["a"][ab]
    rgb[bc] = looks["b"][bc]
    rng = np.random.default_rng(5)
    muddle = ca & (rng.random((H, W)) < 0.58)
    rgb[ca] = looks["a"][ca]
    rgb[muddle] = looks["c"][muddle]
    rgb[ab & bc & ca] = looks["a"][ab & bc & ca]
    s = suggest_order([inst(u, bx) for u, bx in boxes.items()], rgb.astype(np.uint8), None)
    assert s.cycles_broken == 1
    assert s.ranks["a"] < s.ranks["b"] < s.ranks["c"]
    weak = s.pair("a", "c")
    assert weak is not None and weak.overruled and (weak.front, weak.confidence) == ("a", 0.0)
    assert weak in s.unsure()
    assert all(not p.overruled and p.confidence > 0.5 for p in s.pairs if p is not weak)


def test_an_overlap_hidden_behind_a_third_object_does_not_matter() -> None:
    a, b = (20.0, 20.0, 80.0, 70.0), (60.0, 30.0, 130.0, 90.0)
    c = (50.0, 10.0, 95.0, 110.0)  # covers all of a and b's overlap, in front of both
    rgb = np.full((H, W, 3), 128.0)
    dep = np.full((H, W), 1000.0)
    for k, (box, colour) in enumerate(((a, (200, 40, 40)), (b, (40, 60, 200)), (c, (40, 200, 60)))):
        mm = mask(box)
        rgb[mm] = texture(colour, k)[mm]
        dep[mm] = 960.0 - 40 * k
    s = suggest_order([inst("a", a), inst("b", b), inst("c", c)], rgb.astype(np.uint8), dep)
    hidden = s.pair("a", "b")
    assert hidden is not None
    assert (hidden.matters, hidden.cue, hidden.confidence) == (False, "none", 0.0)
    assert hidden not in s.unsure()
    for other in ("a", "b"):
        p = s.pair("c", other)
        assert p is not None and p.matters and p.front == "c" and p.confidence > 0.9
    # whatever the two's order, no fraction changes
    run = Run(Image(1, "t.png", W, H), tuple(inst(u, bx, catalog_id=k + 1)
                                             for k, (u, bx) in enumerate((("a", a), ("b", b), ("c", c)))))
    one = score_run(with_ranks(run, {"c": 1, "a": 2, "b": 3}), CATALOG)
    two = score_run(with_ranks(run, {"c": 1, "b": 2, "a": 3}), CATALOG)
    assert one.gamma == pytest.approx(two.gamma)


def test_without_pictures_the_current_order_is_kept_and_contained_objects_go_in_front() -> None:
    run_instances = [inst("big", (10, 10, 120, 100), depth=1), inst("small", (30, 30, 60, 60), depth=2),
                     inst("side", (100, 20, 150, 70), depth=3), inst("far", (140, 100, 159, 119), depth=1)]
    s = suggest_order(run_instances)
    assert s.cues_available == ()
    assert all(p.cue == "none" and p.confidence == 0.0 for p in s.pairs)
    assert s.ranks["small"] < s.ranks["big"]  # within big's outline: behind it, it would be wholly hidden
    assert s.ranks["big"] < s.ranks["side"]  # as the file has it
    assert s.ranks["far"] == 1  # overlaps nothing: its order cannot matter
    tied = suggest_order([inst("x", (10, 10, 50, 50)), inst("y", (30, 30, 130, 110))])
    assert tied.ranks["x"] < tied.ranks["y"]  # a tie in the file: the larger goes behind


def test_hidden_and_unoutlined_instances_are_left_out() -> None:
    s = suggest_order([inst("a", A), Instance("h", "hidden one", hidden=True), Instance("u", "not drawn")])
    assert set(s.ranks) == {"a"} and s.pairs == ()


# --- the range of the score ------------------------------------------------------------


def small_run(ranks: dict[str, int]) -> Run:
    # a: 10 x 10 (area 100), b: 20 x 10 (area 200), overlapping in 5 x 10 = 50
    return Run(Image(1, "t.png", W, H), (
        Instance("a", "Mug", rect(0, 0, 10, 10), depth=ranks["a"], catalog_id=10),
        Instance("b", "Bowl", rect(5, 0, 25, 10), depth=ranks["b"], catalog_id=13),
    ))


def test_range_of_a_two_object_scene_computed_by_hand() -> None:
    r = score_range(small_run({"a": 1, "b": 2}), CATALOG, [("a", "b")])
    g0 = 0.5 / (1 + math.exp(7.5))  # x = 0
    g_quarter = 0.25  # x = 0.25: b behind a, a quarter of it covered
    g_half = 0.5 / (1 + math.exp(-7.5))  # x = 0.5: a behind b, half of it covered
    assert r.exact and r.orders == 2
    assert r.gamma.value == pytest.approx((g0 + g_quarter) / 2)
    assert (r.gamma.lo, r.gamma.hi) == (pytest.approx((g0 + g_quarter) / 2), pytest.approx((g_half + g0) / 2))
    d = CATALOG.get(10).difficulty("total") + CATALOG.get(13).difficulty("total")
    assert r.scene_difficulty.as_list() == [pytest.approx((1 + r.gamma.lo) * d), pytest.approx((1 + r.gamma.hi) * d)]
    assert r.max_score.as_list() == [pytest.approx((1 + r.gamma.lo) * d / 2), pytest.approx((1 + r.gamma.hi) * d / 2)]
    assert r.text() == "γ 0.125 (0.125 to 0.250 if the unsure pair flips)"
    assert score_range(small_run({"a": 1, "b": 2}), CATALOG, []).text() == "γ 0.125 (no unsure pairs)"
    assert g(0.25) == pytest.approx(g_quarter)


def _random_scene(seed: int) -> Run:
    rng = np.random.default_rng(seed)
    n = int(rng.integers(3, 6))
    instances = []
    ranks = rng.permutation(n) + 1
    for k in range(n):
        x, y = rng.uniform(0, 60, 2)
        w, h = rng.uniform(20, 50, 2)
        instances.append(Instance(str(k), "x", rect(x, y, x + w, y + h), depth=int(ranks[k]), catalog_id=k + 1))
    return Run(Image(1, "t.png", W, H), tuple(instances))


@pytest.mark.parametrize("seed", range(12))
def test_exact_range_is_the_brute_force_range_over_every_ranking(seed: int) -> None:
    run = _random_scene(seed)
    geoms = {i.uid: outline_to_geometry(i.outline) for i in run.instances}
    overlapping = [(a.uid, b.uid) for a, b in itertools.combinations(run.instances, 2)
                   if geoms[a.uid].intersection(geoms[b.uid]).area > 0]
    assert overlapping, "every one of these fixed random scenes has overlapping objects"
    rng = np.random.default_rng(seed + 100)
    chosen = [overlapping[k] for k in rng.choice(len(overlapping), size=min(3, len(overlapping)), replace=False)]
    rank = {i.uid: i.depth for i in run.instances}
    gammas = []
    for perm in itertools.permutations(range(1, len(run.instances) + 1)):
        new = dict(zip(rank, perm))
        keeps = all((new[a] < new[b]) == (rank[a] < rank[b]) for a, b in overlapping
                    if (a, b) not in chosen and (b, a) not in chosen)
        if keeps:
            gammas.append(score_run(with_ranks(run, new), CATALOG).gamma)
    r = score_range(run, CATALOG, chosen)
    assert r.exact
    assert (r.gamma.lo, r.gamma.hi) == (pytest.approx(min(gammas)), pytest.approx(max(gammas)))
    bounded = score_range(run, CATALOG, chosen, exact_limit=0)
    assert not bounded.exact
    assert bounded.gamma.lo <= r.gamma.lo + 1e-12 and bounded.gamma.hi >= r.gamma.hi - 1e-12
    assert bounded.text().startswith(f"γ {r.gamma.value:.3f} (within ")


def test_order_report_sets_the_suggestion_beside_the_file() -> None:
    instances, rgb, dep = two_objects("a")
    run = Run(Image(1, "t.png", W, H), tuple(dataclasses.replace(i, catalog_id=k + 10, depth=2 - k)
                                             for k, i in enumerate(instances)))  # the file: b in front
    rep = order_report(run, CATALOG, rgb, dep)
    (pair,) = rep.suggestion.pairs
    assert (pair.front, rep.agrees_with_file(pair)) == ("a", False)
    assert rep.disagreeing == (pair,)
    d = rep.as_dict()
    assert d["pairs"][0]["agrees_with_file"] is False and d["unsure"] == []
    assert d["gamma"] == pytest.approx(score_run(with_ranks(run, rep.suggestion.ranks), CATALOG).gamma)
    assert d["file"]["gamma"] == pytest.approx(score_run(run, CATALOG).gamma)
    marked = order_report(run, CATALOG, rgb, dep, marked={pair.key})
    assert marked.unsure == (pair,) and marked.suggested.gamma.lo < marked.suggested.gamma.hi


def test_flipping_a_pair_puts_the_back_one_in_front_and_keeps_the_others() -> None:
    run = Run(Image(1, "t.png", W, H), (inst("a", A, 1), inst("b", B, 2), inst("c", (0, 0, 5, 5), 3)))
    out = {i.uid: i.depth for i in flipped(run, "a", "b").instances}
    assert out["b"] < out["a"] < out["c"]
