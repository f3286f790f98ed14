"""Occluded fractions (hand-computed cases, properties, a raster cross-check) and the
validity policy (each repair and rejection with its message)."""

from __future__ import annotations

import doctest
import math
import random

import numpy as np
import pytest
import shapely
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

import cepb_annotate.core.occlusion as geometry
import cepb_annotate.core.outlines as outlines
import cepb_annotate.core.sweep as sweep
from cepb_annotate.core.errors import GeometryError
from cepb_annotate.core.occlusion import (
    OcclusionEngine,
    clean_outline,
    occluded_fractions,
    outline_area,
    outline_contains,
    outline_to_geometry,
    outlines_to_geometries,
)
from cepb_annotate.core.model import Instance
from profiles import examples


def rect(x0, y0, x1, y1):
    return ((x0, y0), (x1, y0), (x1, y1), (x0, y1))


def obj(uid, *parts, depth=1, hidden=False):
    """An instance whose parts are given as rings: a tuple of rings is (exterior, *holes)."""
    outline = tuple(p if isinstance(p[0][0], tuple) else (p,) for p in parts)
    return Instance(uid, uid, outline, depth=depth, hidden=hidden)


HAND_CASES = [
    ("spec: B behind A shifted half a width", [obj("A", rect(0, 0, 1, 1)), obj("B", rect(0.5, 0, 1.5, 1), depth=2)],
     {"A": 0.0, "B": 0.5}),
    ("spec: the same squares tied", [obj("A", rect(0, 0, 1, 1)), obj("B", rect(0.5, 0, 1.5, 1))],
     {"A": 0.5, "B": 0.5}),
    ("fully inside one in front", [obj("big", rect(0, 0, 10, 10)), obj("small", rect(2, 2, 4, 4), depth=2)],
     {"big": 0.0, "small": 1.0}),
    ("small in front of big", [obj("small", rect(2, 2, 4, 4)), obj("big", rect(0, 0, 10, 10), depth=2)],
     {"small": 0.0, "big": 0.04}),
    ("two occluders overlapping each other count once",
     [obj("L", rect(0, 0, 1.5, 2)), obj("R", rect(0.5, 0, 2, 2), depth=2), obj("back", rect(0, 0, 2, 2), depth=3)],
     {"L": 0.0, "R": 2 / 3, "back": 1.0}),
    ("three tied squares in a row", [obj("a", rect(0, 0, 2, 1)), obj("b", rect(1, 0, 3, 1)), obj("c", rect(2, 0, 4, 1))],
     {"a": 0.5, "b": 1.0, "c": 0.5}),
    ("seen through a hole", [obj("frame", (rect(0, 0, 10, 10), rect(3, 3, 7, 7))), obj("in", rect(3, 3, 7, 7), depth=2)],
     {"frame": 0.0, "in": 0.0}),
    ("partly seen through a hole",
     [obj("frame", (rect(0, 0, 10, 10), rect(3, 3, 7, 7))), obj("in", rect(2, 2, 8, 8), depth=2)],
     {"frame": 0.0, "in": 20 / 36}),
    ("a hole in the object behind", [obj("front", rect(0, 0, 5, 10)), obj("ring", (rect(0, 0, 10, 10), rect(4, 4, 6, 6)), depth=2)],
     {"front": 0.0, "ring": 48 / 96}),
    ("front object in two parts", [obj("two", rect(0, 0, 1, 4), rect(3, 0, 4, 4)), obj("back", rect(0, 0, 4, 4), depth=2)],
     {"two": 0.0, "back": 0.5}),
    ("hidden: x = 1 and its outline occludes nothing",
     [obj("h", rect(0, 0, 10, 10), hidden=True), obj("seen", rect(0, 0, 2, 2), depth=2)],
     {"h": 1.0, "seen": 0.0}),
    ("hidden without outline", [Instance("h", "h", hidden=True), obj("seen", rect(0, 0, 2, 2))], {"h": 1.0, "seen": 0.0}),
    ("no outline, not hidden: left out, occludes nothing", [Instance("n", "n"), obj("seen", rect(0, 0, 2, 2), depth=2)],
     {"seen": 0.0}),
    ("a rejected outline is left out", [obj("bad", ((0, 0), (1, 1), (2, 2))), obj("seen", rect(0, 0, 2, 2))], {"seen": 0.0}),
    ("touching edges do not occlude", [obj("a", rect(0, 0, 1, 1)), obj("b", rect(1, 0, 2, 1), depth=2)], {"a": 0.0, "b": 0.0}),
    ("rank gaps do not matter", [obj("a", rect(0, 0, 2, 2), depth=3), obj("b", rect(1, 0, 3, 2), depth=9)],
     {"a": 0.0, "b": 0.5}),
    ("photo-sized coordinates",
     [obj("a", rect(3000, 2000, 3400, 2400)), obj("b", rect(3100, 2000, 3500, 2400), depth=2)],
     {"a": 0.0, "b": 0.75}),
]


@pytest.mark.parametrize("instances, expected", [c[1:] for c in HAND_CASES], ids=[c[0] for c in HAND_CASES])
def test_occluded_fraction_hand_computed(instances, expected):
    got = occluded_fractions(instances)
    assert got.keys() == expected.keys()
    for uid, x in expected.items():
        assert got[uid] == pytest.approx(x, abs=1e-12), uid


@pytest.mark.parametrize("instances, expected", [c[1:] for c in HAND_CASES], ids=[c[0] for c in HAND_CASES])
def test_engine_built_incrementally_matches_hand_computed(instances, expected):
    engine = OcclusionEngine()
    for k in range(1, len(instances) + 1):
        got = engine.update(instances[:k])
    assert got == pytest.approx(expected, abs=1e-12)


@pytest.mark.parametrize(
    "n, vertices, ranks, tiles",
    [(30, (3, 12), 30, 1), (60, (60, 80), 60, 2), (60, (60, 80), 6, 2)],
    ids=["one tile", "2 x 2 tiles", "2 x 2 tiles, many ties"],
)
def test_dense_scenes_use_the_sweep_and_agree_with_the_formula(n, vertices, ranks, tiles):
    scene = random_scene(random.Random(5), n, ranks=ranks, size=400, vertices=vertices)
    assert sweep._grid_size([outline_to_geometry(i.outline) for i in scene]) == tiles
    swept = occluded_fractions(scene)
    for inst in scene:
        mine = outline_to_geometry(inst.outline)
        front = [outline_to_geometry(j.outline) for j in scene if j.uid != inst.uid and j.depth <= inst.depth]
        covered = mine.intersection(shapely.union_all(front)).area if front else 0.0
        assert swept[inst.uid] == pytest.approx(covered / mine.area, abs=1e-9)


# --- validity policy -------------------------------------------------------------------------

REPAIRS = [
    ("bow-tie keeps both lobes", ((((0, 0), (2, 2), (2, 0), (0, 2)),),), 2.0,
     ["part 1, ring 1 (exterior): self-intersection at (1, 1); repaired into 2 pieces of 2 px² "
      "(its signed area was 0 px²: check the point order)"]),
    ("spike removed", ((((0, 0), (10, 0), (10, 10), (5, 10), (5, 20), (5, 10), (0, 10)),),), 100.0,
     ["part 1, ring 1 (exterior): self-intersection at (5, 20); repaired into 1 piece of 100 px²"]),
    ("small loop at a corner", ((((0, 0), (10, 0), (10, 10), (11, 11), (11, 10), (10, 11), (0, 10)),),), 105.25,
     ["part 1, ring 1 (exterior): self-intersection at (10.5, 10.5); repaired into 1 piece of 105.25 px², "
      "dropping 1 loop under 1 px²"]),
    ("repeated points dropped", ((((0, 0), (0, 0), (10, 0), (10, 10), (10, 10), (0, 10), (0, 0)),),), 100.0,
     ["part 1, ring 1 (exterior): dropped 3 repeated points"]),
    ("collinear points kept", ((((0, 0), (5, 0), (10, 0), (10, 10), (0, 10)),),), 100.0, []),
    ("hole outside dropped", (((rect(0, 0, 10, 10)), rect(20, 20, 22, 22)),), 100.0,
     ["part 1, ring 2 (hole): lies outside the exterior; dropped"]),
    ("hole crossing the exterior", ((rect(0, 0, 10, 10), rect(5, 5, 15, 7)),), 90.0,
     ["part 1, ring 2 (hole): crosses the exterior; only its inside part is cut out"]),
    ("overlapping holes merged", ((rect(0, 0, 10, 10), rect(1, 1, 5, 5), rect(3, 3, 7, 7)),), 72.0,
     ["part 1, ring 3 (hole): overlaps ring 2; merged"]),
    ("overlapping parts merged", ((rect(0, 0, 10, 10),), (rect(5, 0, 15, 10),)), 150.0,
     ["parts 1 and 2 overlap or share an edge; merged"]),
    ("parts sharing an edge merged", ((rect(0, 0, 10, 10),), (rect(10, 0, 15, 10),)), 150.0,
     ["parts 1 and 2 overlap or share an edge; merged"]),
    ("separate parts kept", ((rect(0, 0, 10, 10),), (rect(20, 0, 25, 10),)), 150.0, []),
    ("hole on the exterior's edge", ((rect(0, 0, 10, 10), rect(0, 2, 4, 4)),), 92.0,
     ["part 1: self-intersection at (0, 4); holes cut out of the exterior, leaving 1 piece of 92 px²"]),
    ("hole splitting the part", ((rect(0, 0, 10, 10), ((0, 5), (5, 0), (10, 5), (5, 10))),), 50.0,
     ["part 1: interior is disconnected at (5, 0); holes cut out of the exterior, leaving 4 pieces of 50 px²"]),
    ("a ring run twice", ((rect(0, 0, 10, 10) + rect(0, 0, 10, 10),),), 100.0,
     ["part 1, ring 1 (exterior): self-intersection at (10, 10); repaired into 1 piece of 100 px² "
      "(its signed area was 200 px²: check the point order)"]),
]


@pytest.mark.parametrize("outline, area, messages", [c[1:] for c in REPAIRS], ids=[c[0] for c in REPAIRS])
def test_validity_policy_repairs(outline, area, messages):
    cleaned, repairs = clean_outline(outline, uid="7")
    assert [r.message for r in repairs] == messages
    assert all(r.uid == "7" for r in repairs)
    assert outline_area(cleaned) == pytest.approx(area)
    assert outline_to_geometry(cleaned).is_valid
    # The repaired outline needs no further repair, and the lenient reader agrees on the area.
    assert [r.message for r in clean_outline(cleaned)[1]] == []
    assert outline_area(outline) == pytest.approx(area)


def test_an_outline_needing_no_repair_comes_back_unchanged():
    outline = ((rect(0.5, 0, 10, 10), rect(2, 2, 3, 3)),)
    assert clean_outline(outline, uid="3") == (((rect(0.5, 0.0, 10.0, 10.0), rect(2.0, 2.0, 3.0, 3.0)),), ())


REJECTIONS = [
    ("two distinct points", ((((0, 0), (1, 0), (0, 0)),),),
     "7: part 1, ring 1 (exterior): a ring needs >= 3 distinct points, got 2"),
    ("one point repeated", ((((3, 3), (3, 3), (3, 3)),),),
     "7: part 1, ring 1 (exterior): a ring needs >= 3 distinct points, got 1"),
    ("collinear", ((((0, 0), (1, 0), (2, 0)),),),
     "7: part 1, ring 1 (exterior): the ring encloses no area (its points are collinear)"),
    ("tiny ring", ((((0, 0), (0.5, 0), (0, 0.5)),),),
     "7: part 1, ring 1 (exterior): the ring encloses only 0.125 px²; a ring must enclose at least 1 px²"),
    ("degenerate hole", ((rect(0, 0, 10, 10), ((1, 1), (2, 2), (1, 1))),),
     "7: part 1, ring 2 (hole): a ring needs >= 3 distinct points, got 2"),
    ("hole covering the part", ((rect(0, 0, 10, 10), rect(-1, -1, 11, 11)),),
     "7: part 1: nothing is left after cutting out its holes"),
    ("not a number", ((((0, 0), (10, float("nan")), (0, 10)),),),
     "7: part 1, ring 1 (exterior): point 2 is not a finite number (got (10.0, nan))"),
    ("not pairs", ((((0, 0, 1), (10, 0, 1), (0, 10, 1)),),),
     "7: part 1, ring 1 (exterior): points must be (x, y) pairs, got an array of shape (3, 3)"),
    ("second part bad", ((rect(0, 0, 1, 1),), (((5, 5), (5, 5), (5, 5)),)),
     "7: part 2, ring 1 (exterior): a ring needs >= 3 distinct points, got 1"),
]


@pytest.mark.parametrize("outline, message", [c[1:] for c in REJECTIONS], ids=[c[0] for c in REJECTIONS])
def test_validity_policy_rejections(outline, message):
    with pytest.raises(GeometryError) as info:
        clean_outline(outline, uid="7")
    assert str(info.value) == message


points = st.tuples(st.integers(0, 60), st.integers(0, 60))
rings = st.lists(points, min_size=1, max_size=10).map(tuple)


REVISITED = ((((0, 0), (55, 53), (53, 52), (0, 27), (55, 53), (53, 52)),),)
"""A ring through the same two vertices twice: GEOS's make_valid returns two triangles
sharing an edge, which the policy must merge at once, not on a second cleaning."""


def check_stable_or_rejected(outline):
    try:
        cleaned, _ = clean_outline(outline, uid="p")
    except GeometryError as e:
        assert str(e).startswith(("p: part ", "p: all parts: "))
        return
    geom = outline_to_geometry(cleaned)
    assert geom.is_valid and geom.area >= outlines.MIN_RING_AREA
    assert geom.area == pytest.approx(outline_area(outline))
    assert clean_outline(cleaned) == (cleaned, ())  # a repaired outline needs no further repair


def test_a_ring_revisiting_two_vertices_is_repaired_into_one_piece_in_one_go():
    cleaned, repairs = clean_outline(REVISITED, uid="r")
    assert [r.message for r in repairs] == [
        "part 1, ring 1 (exterior): ring self-intersection at (55, 53); repaired into 1 piece of 27 px²"
        " (its signed area was 24 px²: check the point order)"]
    assert len(cleaned) == 1 and outline_area(cleaned) == 27
    assert clean_outline(cleaned) == (cleaned, ())


@settings(max_examples=examples(150), deadline=None)
@given(st.lists(st.lists(rings, min_size=1, max_size=3).map(tuple), min_size=1, max_size=3).map(tuple))
@example(REVISITED)
def test_any_drawing_is_repaired_to_a_stable_valid_outline_or_rejected(outline):
    check_stable_or_rejected(outline)


# Rings drawn from a few points revisit vertices and cross at them: where make_valid goes wrong.
revisiting = st.lists(points, min_size=3, max_size=5).flatmap(
    lambda pool: st.lists(st.sampled_from(pool), min_size=3, max_size=10).map(tuple))


@settings(max_examples=examples(150), deadline=None)
@given(st.lists(st.tuples(revisiting), min_size=1, max_size=2).map(tuple))
def test_rings_revisiting_their_vertices_are_repaired_to_a_stable_outline_or_rejected(outline):
    check_stable_or_rejected(outline)


@settings(max_examples=examples(60), deadline=None)
@given(st.lists(st.lists(st.lists(rings, min_size=1, max_size=2).map(tuple), min_size=0, max_size=2).map(tuple),
                max_size=6))
def test_converting_many_outlines_at_once_gives_the_same_geometry(outlines_list):
    one_by_one = [outline_to_geometry(o) for o in outlines_list]
    at_once = outlines_to_geometries(outlines_list)
    assert [g.area for g in at_once] == pytest.approx([g.area for g in one_by_one])
    assert all(g.is_valid for g in at_once)


def test_rejected_rings_contribute_nothing_to_the_lenient_geometry():
    outline = ((rect(0, 0, 10, 10),), (((20, 20), (21, 21), (20, 20)),))
    assert outline_area(outline) == 100.0
    assert outline_to_geometry(((((0, 0), (1, 1), (2, 2)),),)).is_empty
    assert outline_to_geometry(()).is_empty


def test_a_repair_that_changes_the_enclosed_area_is_refused(monkeypatch):
    # make_valid keeping only one lobe of a bow-tie would halve the area: refused, not used.
    import shapely

    real = shapely.make_valid
    monkeypatch.setattr(outlines.shapely, "make_valid", lambda g, **kw: shapely.get_parts(real(g, **kw))[0])
    with pytest.raises(GeometryError, match=r"repairing it would change the area it encloses from 2 to 1 px²; redraw it"):
        clean_outline(((((0, 0), (2, 2), (2, 0), (0, 2)),),), uid="b")


@pytest.mark.parametrize(
    "x, y, inside",
    [(5, 5, True), (0, 5, True), (3.5, 3.5, False), (11, 5, False), (25, 5, True)],
    ids=["inside", "on the boundary", "in the hole", "outside", "second part"],
)
def test_outline_contains(x, y, inside):
    outline = ((rect(0, 0, 10, 10), rect(3, 3, 4, 4)), (rect(20, 0, 30, 10),))
    assert outline_contains(outline, x, y) is inside


# --- properties --------------------------------------------------------------------------------


def blob(rng: random.Random, cx, cy, radius, vertices):
    """A ring star-shaped around (cx, cy), hence simple: the angles between consecutive
    points stay below pi (each point jitters within the first half of its sector)."""
    angles = [(k + rng.uniform(0, 0.5)) * 2 * math.pi / vertices for k in range(vertices)]
    return tuple((cx + r * math.cos(a), cy + r * math.sin(a)) for a, r in
                 ((a, radius * rng.uniform(0.5, 1.0)) for a in angles))


def random_scene(rng: random.Random, n: int, ranks: int = 4, size: float = 300.0, vertices=(3, 12), origin=0.0):
    """n random blobs (radius 20-90) centred in [origin, origin + size]², ranks 1..ranks."""
    out = []
    for k in range(n):
        cx, cy = rng.uniform(origin, origin + size), rng.uniform(origin, origin + size)
        ring = blob(rng, cx, cy, rng.uniform(20, 90), rng.randint(*vertices))
        out.append(Instance(f"o{k}", "x", ((ring,),), depth=rng.randint(1, ranks)))
    return [i for i in out if not outline_to_geometry(i.outline).is_empty]


scenes = st.builds(
    lambda seed, n, ranks: random_scene(random.Random(seed), n, ranks),
    st.integers(0, 10**9), st.integers(1, 9), st.integers(1, 6),
)
FAST = settings(max_examples=examples(40), deadline=None, suppress_health_check=[HealthCheck.too_slow])


@FAST
@given(scenes)
def test_every_fraction_is_in_unit_interval_and_every_object_measured(scene):
    got = occluded_fractions(scene)
    assert got.keys() == {i.uid for i in scene}
    assert all(0.0 <= x <= 1.0 for x in got.values())


@FAST
@given(scenes)
def test_the_single_front_most_object_is_not_occluded(scene):
    front = min(i.depth for i in scene)
    leaders = [i for i in scene if i.depth == front]
    if len(leaders) == 1:
        assert occluded_fractions(scene)[leaders[0].uid] == 0.0


@FAST
@given(scenes, st.integers(0, 10**9))
def test_adding_an_object_behind_all_others_changes_no_other_fraction(scene, seed):
    rng = random.Random(seed)
    behind = Instance("new", "x", ((blob(rng, 150, 150, 120, 10),),), depth=max(i.depth for i in scene) + 1)
    before = occluded_fractions(scene)
    after = occluded_fractions([*scene, behind])
    assert {u: after[u] for u in before} == pytest.approx(before, abs=1e-9)


def _transform(scene, scale, dx, dy):
    return [
        Instance(i.uid, i.label, tuple(tuple(tuple((x * scale + dx, y * scale + dy) for x, y in r) for r in p)
                                      for p in i.outline), depth=i.depth)
        for i in scene
    ]


@FAST
@given(scenes, st.floats(0.5, 20), st.floats(-5000, 5000), st.floats(-5000, 5000))
def test_translating_or_scaling_the_scene_changes_nothing(scene, scale, dx, dy):
    assert occluded_fractions(_transform(scene, scale, dx, dy)) == pytest.approx(occluded_fractions(scene), abs=1e-7)


@FAST
@given(scenes, st.randoms(use_true_random=False))
def test_listing_order_does_not_matter(scene, rnd):
    shuffled = list(scene)
    rnd.shuffle(shuffled)
    assert occluded_fractions(shuffled) == pytest.approx(occluded_fractions(scene), abs=1e-9)


def _edit(rng: random.Random, scene: list[Instance]) -> list[Instance]:
    """One random edit of the kinds the app makes: move, reshape, re-rank, hide, add, delete."""
    scene = list(scene)
    kind = rng.choice(["move", "move", "reshape", "rank", "hide", "add", "delete"])
    if kind == "add" or not scene:
        ring = blob(rng, rng.uniform(0, 300), rng.uniform(0, 300), 60, 7)
        scene.append(Instance(f"n{rng.random()}", "x", ((ring,),), depth=rng.randint(1, 5)))
        return scene
    k = rng.randrange(len(scene))
    inst = scene[k]
    if kind == "delete":
        del scene[k]
    elif kind == "move" and inst.outline:
        dx, dy = rng.uniform(-40, 40), rng.uniform(-40, 40)
        scene[k] = _transform([inst], 1.0, dx, dy)[0]
    elif kind == "reshape":
        scene[k] = Instance(inst.uid, "x", ((blob(rng, 150, 150, 80, 9),),), depth=inst.depth)
    elif kind == "rank":
        scene[k] = Instance(inst.uid, "x", inst.outline, depth=rng.randint(1, 5), hidden=inst.hidden)
    else:
        scene[k] = Instance(inst.uid, "x", inst.outline, depth=inst.depth, hidden=not inst.hidden)
    return scene


@settings(max_examples=examples(30), deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(scenes, st.integers(0, 10**9), st.integers(1, 25))
def test_engine_after_random_edits_equals_computing_from_scratch(scene, seed, steps):
    rng = random.Random(seed)
    engine = OcclusionEngine(scene)
    for _ in range(steps):
        # Drags: the same object moved several updates in a row.
        if rng.random() < 0.5 and scene and scene[0].outline and not scene[0].hidden:
            for _ in range(rng.randint(1, 4)):
                scene = [_transform([scene[0]], 1.0, rng.uniform(-30, 30), rng.uniform(-30, 30))[0], *scene[1:]]
                assert engine.update(scene) == pytest.approx(occluded_fractions(scene), abs=1e-9)
        scene = _edit(rng, scene)
        assert engine.update(scene) == pytest.approx(occluded_fractions(scene), abs=1e-9)


def test_engine_resumes_its_sweep_at_the_first_changed_rank(monkeypatch):
    swept = []
    real = geometry.sweep_fractions

    def spy(*args, **kwargs):
        xs, state = real(*args, **kwargs)
        swept.append((len(args[0]), len(xs)))
        return xs, state

    monkeypatch.setattr(geometry, "sweep_fractions", spy)
    rng = random.Random(3)
    scene = random_scene(rng, 60, ranks=60, size=500, vertices=(55, 65))
    assert sweep._grid_size([outline_to_geometry(i.outline) for i in scene]) == 2  # tiles are used
    engine = OcclusionEngine(scene)
    for step in range(20):
        scene = _edit(rng, scene) if step % 3 else _transform(scene[:1], 1.0, 400, 0) + scene[1:]
        assert engine.update(scene) == pytest.approx(occluded_fractions(scene), abs=1e-9), step
    resumed = [(n, k) for n, k in swept[1:] if k < n]
    assert resumed, swept  # some sweeps started behind the front rank


def test_engine_recomputes_only_what_an_edit_touches():
    far = [Instance(f"far{k}", "x", ((rect(1000 + 30 * k, 0, 1020 + 30 * k, 20),),), depth=k + 1) for k in range(6)]
    near = [obj("front", rect(0, 0, 10, 10)), obj("behind", rect(5, 0, 15, 10), depth=2)]
    engine = OcclusionEngine(near + far)
    assert engine.update(near + far) == occluded_fractions(near + far)
    assert engine.recomputed == ()
    moved = [obj("front", rect(2, 0, 12, 10)), near[1]]
    assert engine.update(moved + far)["behind"] == pytest.approx(0.7)
    assert set(engine.recomputed) == {"front", "behind"}
    # A drag: further moves of the same object take the cached path, with the same result.
    for step in range(3, 8):
        dragged = [obj("front", rect(step, 0, 10 + step, 10)), near[1]]
        assert engine.update(dragged + far)["behind"] == pytest.approx((min(10 + step, 15) - max(step, 5)) / 10)
        assert set(engine.recomputed) == {"front", "behind"}
    reranked = [obj("front", rect(7, 0, 17, 10), depth=3), near[1]]
    assert engine.update(reranked + far) == pytest.approx({**occluded_fractions(reranked + far)})


def test_engine_update_returns_a_copy():
    engine = OcclusionEngine([obj("a", rect(0, 0, 1, 1))])
    engine.update([obj("a", rect(0, 0, 1, 1))])["a"] = 0.7
    assert engine.fractions() == {"a": 0.0}


# --- raster cross-check ------------------------------------------------------------------------


@pytest.mark.filterwarnings("ignore::DeprecationWarning")  # pycocotools and numpy 2
def test_vector_fractions_agree_with_pycocotools_rasters():
    mask_utils = pytest.importorskip("pycocotools.mask")
    rng = random.Random(11)
    height = width = 400
    checked = 0
    for _ in range(6):
        scene = random_scene(rng, 8, ranks=5, size=200, vertices=(5, 14), origin=100)  # inside the raster
        masks = {}
        for inst in scene:
            ring = inst.outline[0][0]
            # pycocotools samples pixel centres at integer + 0.5 with polygon coordinates as
            # given; shifting by -0.5 makes its pixel i cover [i, i + 1) like the model's.
            poly = [c for x, y in ring for c in (x - 0.5, y - 0.5)]
            rle = mask_utils.frPyObjects([poly], height, width)
            masks[inst.uid] = mask_utils.decode(mask_utils.merge(rle)).astype(bool)
        vector = occluded_fractions(scene)
        for inst in scene:
            mine = masks[inst.uid]
            if mine.sum() < 5000:
                continue
            front = np.zeros_like(mine)
            for other in scene:
                if other.uid != inst.uid and other.depth <= inst.depth:
                    front |= masks[other.uid]
            raster = (mine & front).sum() / mine.sum()
            assert vector[inst.uid] == pytest.approx(raster, abs=0.005), inst.uid
            checked += 1
    assert checked >= 10


def test_doctests():
    for module in (geometry, outlines):
        assert doctest.testmod(module).failed == 0


def test_the_areal_pieces_of_a_collection_include_those_of_a_multipolygon_in_it():
    # make_valid of a ring that touches itself (two squares meeting at a corner, and a
    # spike: what a traced mask of one-pixel necks gives) is a collection holding a
    # MultiPolygon and a line: its polygons are the areal pieces, not nothing.
    touching = shapely.Polygon([(0, 0), (2, 0), (2, 2), (4, 2), (4, 4), (2, 4), (2, 2), (2, 6), (2, 2), (0, 2)])
    valid = shapely.make_valid(touching)
    assert [g.geom_type for g in shapely.get_parts(valid)] == ["MultiPolygon", "LineString"]
    assert outlines.polygonal(valid).area == pytest.approx(8.0)
    mixed = shapely.GeometryCollection([shapely.MultiPolygon([shapely.box(0, 0, 1, 1), shapely.box(2, 2, 3, 3)]),
                                        shapely.LineString([(0, 0), (5, 5)]), shapely.box(5, 5, 6, 6)])
    assert outlines.polygonal(mixed).area == pytest.approx(3.0)
