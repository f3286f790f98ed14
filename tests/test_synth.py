"""The synthetic clutter generator, its renderer and the ``synth`` command."""

from __future__ import annotations

import json
import subprocess
import sys

import cv2
import numpy as np
import pytest
import shapely
from hypothesis import given, settings
from hypothesis import strategies as st

from cepb_annotate import cli
from cepb_annotate.core.catalog import load_catalog
from cepb_annotate.core.occlusion import occluded_fractions
from cepb_annotate.formats.scene_file import read_scene_file, scene_file_to_bytes
from cepb_annotate.synth.generator import (
    FULL_SETUP,
    SUBSET_SETUP,
    Camera,
    generate_scene,
    scene_file,
    scene_outlines,
    scene_run,
)
from cepb_annotate.synth.render import depth_png, render_scene
from cepb_annotate.synth.shapes import SHAPES
from cepb_annotate.synth import visibility
from cepb_annotate.synth.visibility import ranks_from_counts, top_order
from profiles import examples

CATALOG = load_catalog()


@pytest.fixture(scope="module")
def rendered():
    """Two rendered subset scenes (rendering is the slow part: do it once)."""
    scenes = [generate_scene(1, 3, 0, catalog=CATALOG), generate_scene(3, 8, 2, catalog=CATALOG),
              generate_scene(1, 8901, 0, catalog=CATALOG)]
    return [(s, render_scene(s)) for s in scenes]


# --- the camera ------------------------------------------------------------------------


@pytest.mark.parametrize(
    "xyz, expected",
    [
        ((0, 0, 0), (640.0, 360.0)),
        ((100, 0, 0), (640 + 910 * 100 / 600, 360.0)),
        ((100, 0, 100), (640 + 910 * 100 / 500, 360.0)),
        ((0, -60, 300), (640.0, 360 - 910 * 60 / 300)),
    ],
    ids=["principal-point", "floor-100mm-right", "same-point-100mm-up-lands-further-out", "300mm-up-above"],
)
def test_camera_projects_with_perspective(xyz, expected):
    got = Camera(above_floor_mm=600.0).project(np.array([xyz], float))[0]
    assert got == pytest.approx(expected, abs=1e-9)


def test_box_fills_the_photo_and_fits_in_it():
    for setup in (SUBSET_SETUP, FULL_SETUP):
        w, h = setup.box.rim
        corners = np.array([[-w / 2, -h / 2, setup.box.wall_mm], [w / 2, h / 2, setup.box.wall_mm]])
        (x0, y0), (x1, y1) = setup.camera.project(corners)
        assert 0 < x0 and x1 < 1280 and 0 < y0 and y1 < 720
        assert (x1 - x0) > 0.6 * 1280 and (y1 - y0) > 0.8 * 720


# --- the shapes ------------------------------------------------------------------------


def test_every_catalog_object_has_a_real_size_shape():
    assert sorted(SHAPES) == [o.id for o in CATALOG.subset("full")]
    for cid, shape in SHAPES.items():
        for pose in shape.poses:
            union = shapely.union_all([shapely.Polygon(p.footprint) for p in pose.parts])
            x0, y0, x1, y1 = union.bounds
            largest = max(x1 - x0, y1 - y0, pose.height)
            assert largest == pytest.approx(shape.size_mm[0], rel=0.12), (cid, pose.name)
            assert union.geom_type == "Polygon", f"object {cid} pose {pose.name} falls apart"
            assert pose.weight > 0


# --- scenes ----------------------------------------------------------------------------


def test_same_seed_same_scene_other_seed_other_scene():
    a, b = (generate_scene(2, 11, 4, catalog=CATALOG) for _ in range(2))
    c = generate_scene(2, 12, 4, catalog=CATALOG)
    assert a.objects == b.objects
    assert [g.wkb for g in a.silhouettes] == [g.wkb for g in b.silhouettes]
    assert a.objects != c.objects


@pytest.mark.parametrize("subset", [1, 2, 3, 4, "full"], ids=lambda s: f"subset-{s}")
def test_every_object_of_the_subset_is_thrown_in_once(subset):
    scene = generate_scene(subset, 0, 1, catalog=CATALOG)
    assert sorted(o.catalog_id for o in scene.objects) == [o.id for o in CATALOG.subset(subset)]
    run = scene_run(scene, CATALOG)
    assert {i.label for i in run.instances} == {o.name for o in CATALOG.subset(subset)}


def test_objects_land_inside_the_box_floor():
    for index in range(5):
        scene = generate_scene(1, 2, index, catalog=CATALOG)
        fw, fh = scene.setup.box.floor
        for obj in scene.objects:
            for part in obj.pose.parts:
                pts = obj.footprint_world(part.footprint)
                assert np.all(np.abs(pts[:, 0]) <= fw / 2 + 1e-6) and np.all(np.abs(pts[:, 1]) <= fh / 2 + 1e-6)


def test_an_objects_top_looks_larger_than_its_footprint():
    scene = generate_scene(1, 0, 0, catalog=CATALOG)
    cam = scene.setup.camera
    for obj in scene.objects:
        part = obj.pose.parts[0]
        pts = obj.part_points(part)
        bottom, top = cam.project(pts[0]), cam.project(pts[-1])
        size_bottom = np.ptp(bottom, axis=0).max() / max(part.layers[0][1], part.layers[0][2])
        size_top = np.ptp(top, axis=0).max() / max(part.layers[-1][1], part.layers[-1][2])
        assert size_top > size_bottom


def test_an_object_wholly_above_another_is_ranked_in_front_of_it():
    checked = 0
    for index in range(4):
        scene = generate_scene(4, 1, index, catalog=CATALOG)
        ranks = scene.ranks
        assert sorted(ranks) == list(range(1, len(ranks) + 1))
        counts = scene.visibility.counts
        for i, a in enumerate(scene.objects):
            for j, b in enumerate(scene.objects):
                if a.base > b.top and counts[i, j] + counts[j, i] > 0:
                    assert counts[j, i] == 0 and ranks[i] < ranks[j]
                    checked += 1
    assert checked >= 3


@pytest.mark.parametrize(
    "counts, tiebreak, ranks, broken",
    [
        # 0 over 1 over 2: a chain
        ([[0, 5, 0], [1, 0, 7], [0, 0, 0]], [2, 1, 0], (1, 2, 3), ()),
        # a cycle 0 > 1 > 2 > 0: the edge of fewest pixels (2 over 0, 3 px) goes
        ([[0, 9, 0], [0, 0, 8], [3, 0, 0]], [0, 1, 2], (1, 2, 3), ((2, 0),)),
        # no overlaps: the tiebreak alone orders
        ([[0, 0, 0], [0, 0, 0], [0, 0, 0]], [2, 0, 1], (3, 1, 2), ()),
        # a pair seen both ways equally gives no edge
        ([[0, 4, 0], [4, 0, 0], [0, 0, 0]], [1, 0, 2], (2, 1, 3), ()),
    ],
    ids=["chain", "cycle-broken-at-fewest-pixels", "free", "even-pair"],
)
def test_ranks_from_pixel_counts_by_hand(counts, tiebreak, ranks, broken):
    assert ranks_from_counts(np.array(counts), tiebreak) == (ranks, broken)


@settings(max_examples=examples(12), deadline=None)
@given(seed=st.integers(0, 2**31 - 1), subset=st.sampled_from([1, 2, 3, 4]))
def test_front_most_object_is_never_occluded(seed, subset):
    scene = generate_scene(subset, seed, 0, catalog=CATALOG)
    fractions = occluded_fractions(scene_outlines(scene))
    front = scene.ranks.index(1)
    assert fractions[str(front + 1)] == 0.0
    assert all(0.0 <= x <= 1.0 for x in fractions.values())


def test_ground_truth_run_is_a_valid_scene_file_round_trip():
    scene = generate_scene(1, 4, 0, catalog=CATALOG)
    run = scene_run(scene, CATALOG, image_id=3, file_name="trial.jpg")
    assert run.subset == 1 and run.stage == "clutter" and run.outcomes is None
    assert (run.image.width, run.image.height, run.image.file_name) == (1280, 720, "trial.jpg")
    for inst in run.instances:
        assert inst.catalog_id == CATALOG.match(inst.label).id
        assert bool(inst.outline) != inst.hidden
        for part in inst.outline:
            for x, y in part[0]:
                assert 0 <= x <= 1280 and 0 <= y <= 720
    sf = scene_file([run])
    again = read_scene_file(scene_file_to_bytes(sf))
    assert again.runs[0].instances == run.instances


# --- rendering -------------------------------------------------------------------------


def test_ground_truth_matches_a_raster_count_of_the_rendered_masks(rendered):
    """Objects the single-rank model describes exactly (no conflict pixels) have the
    polygon occluded fraction the label image shows."""
    checked = 0
    for scene, pictures in rendered:
        fractions = occluded_fractions(scene_outlines(scene))
        involved = {k for a, b, _ in scene.visibility.conflicts for k in (a, b)}
        for i, mask in enumerate(pictures.masks):
            area = int(mask.sum())
            if area < 5000 or i in involved:
                continue
            seen = int(((pictures.visible == i) & mask).sum())
            assert 1 - seen / area == pytest.approx(fractions[str(i + 1)], abs=0.005), scene.objects[i].catalog_id
            checked += 1
    assert checked >= 10


def _pair_counts(pictures) -> np.ndarray:
    n = len(pictures.masks)
    counts = np.zeros((n, n), np.int64)
    for i in range(n):
        for j in range(n):
            if i != j:
                counts[i, j] = int((pictures.masks[i] & pictures.masks[j] & (pictures.visible == i)).sum())
    return counts


def test_rendered_photo_gives_the_geometry_paths_ranks(rendered):
    for scene, pictures in rendered:
        counts = _pair_counts(pictures)
        assert np.array_equal(counts, scene.visibility.counts)
        assert ranks_from_counts(counts, top_order(scene.objects))[0] == scene.ranks


@pytest.mark.parametrize("subset, seed", [(2, 14), (4, 6)], ids=["subset-2", "subset-4"])
def test_geometry_only_ranks_are_the_rendered_photos_on_other_subsets(subset, seed):
    scene = generate_scene(subset, seed, 0, catalog=CATALOG)
    geometry = generate_scene(subset, seed, 0, catalog=CATALOG)  # a fresh scene: nothing cached
    pictures = render_scene(scene)
    said = ranks_from_counts(_pair_counts(pictures), top_order(scene.objects))[0]
    assert geometry.ranks == said  # the study's path: depths only where the ranks depend on them
    assert np.array_equal(_pair_counts(pictures), geometry.visibility.counts)
    assert geometry.visibility.ranks == said


SAMPLE = [(1, 0, i) for i in range(24)] + [(2, 0, i) for i in range(8)] + [(3, 2, i) for i in range(8)] \
    + [(4, 1, i) for i in range(8)] + [("full", 0, 0), ("full", 1, 1)] + [(1, 0, 7), (2, 0, 10), (4, 0, 22)]


def test_study_ranks_are_the_full_z_buffers_on_a_sample_of_scenes():
    """The study's ranks (:func:`visibility.scene_ranks`: the compiled z-buffer over the
    overlaps, depths only where the bounds leave more than one object) against the
    z-buffer of every silhouette pixel's depth, no bounds (:func:`_full_z_buffer`), and
    against the whole visibility (:func:`visibility.scene_visibility`, whose counts the
    rendered photo's equal: the tests above) on 53 scenes of every subset, three of them
    with a cycle to break."""
    cycles = 0
    for subset, seed, index in SAMPLE:
        scene = generate_scene(subset, seed, index, catalog=CATALOG)
        study = scene.ranks
        assert "visibility" not in scene.__dict__  # the study's path, not the full z-buffer's
        _, counts = _full_z_buffer(scene)
        assert study == ranks_from_counts(counts, top_order(scene.objects))[0], (subset, seed, index)
        assert study == scene.visibility.ranks, (subset, seed, index)
        assert np.array_equal(scene.visibility.counts, counts), (subset, seed, index)
        cycles += bool(scene.visibility.broken)
    assert cycles >= 3


def _masks_of_spans(spans: np.ndarray, n: int, shape: tuple[int, int]) -> list[np.ndarray]:
    masks = [np.zeros(shape, bool) for _ in range(n)]
    for row, obj, c0, c1 in spans:
        masks[obj][row, c0:c1] = True
    return masks


@pytest.mark.parametrize("subset, seed", [(1, 0), (2, 5), (4, 3), ("full", 2)], ids=["subset-1", "subset-2", "subset-4", "full"])
def test_the_z_buffers_spans_are_the_rasterisers_pixels(subset, seed):
    """The compiled z-buffer reads the silhouettes as spans of rows; they are the
    pixels :func:`visibility.raster_mask` (the one rasteriser) gives, bit for bit, and no
    span is listed twice."""
    cam = Camera(above_floor_mm=800.0 if subset == "full" else 600.0)
    shape = (cam.height, cam.width)
    for index in range(3):
        scene = generate_scene(subset, seed, index, catalog=CATALOG)
        windows = [visibility.geometry_window(g, shape) for g in scene.silhouettes]
        spans = visibility.silhouette_spans(scene.silhouettes, windows)
        for geom, mask in zip(scene.silhouettes, _masks_of_spans(spans, len(windows), shape)):
            assert np.array_equal(mask, visibility.raster_mask(geom, shape))
        assert len(np.unique(spans, axis=0)) == len(spans)


EDGE_CASES = {
    "hole": shapely.Polygon([(2, 2), (30, 2), (30, 20), (2, 20)], [[(10, 5), (20, 5), (20, 15), (10, 15)]]),
    "overlapping-parts": shapely.MultiPolygon([shapely.box(1, 1, 12, 9), shapely.box(6, 4, 20, 16)]),
    "edges-on-pixel-centres": shapely.box(1.5, 1.5, 7.5, 9.5),
    "thin-sliver": shapely.Polygon([(0, 0), (40, 0.6), (40, 0.7)]),
    "collection-with-a-line": shapely.GeometryCollection([shapely.box(3, 3, 9, 9), shapely.LineString([(0, 0), (20, 20)])]),
    "clipped-by-the-photo": shapely.box(-5, -5, 14, 12).intersection(shapely.box(0, 0, 16, 10)),
    "empty": shapely.Polygon(),
}


@pytest.mark.parametrize("name", list(EDGE_CASES))
def test_the_z_buffers_spans_follow_the_pixel_centre_rule_on_edge_cases(name):
    shape = (10, 16)
    geom = EDGE_CASES[name]
    windows = [visibility.geometry_window(geom, shape), visibility.geometry_window(shapely.box(2, 2, 5, 5), shape)]
    spans = visibility.silhouette_spans([geom, shapely.box(2, 2, 5, 5)], windows)
    mine, other = _masks_of_spans(spans, 2, shape)
    assert np.array_equal(mine, visibility.raster_mask(geom, shape))
    assert np.array_equal(other, visibility.raster_mask(shapely.box(2, 2, 5, 5), shape))


def _full_z_buffer(scene) -> tuple[np.ndarray, np.ndarray]:
    """Every overlap pixel's depth of every object covering it computed (no bounds, no
    shortcuts), nearest wins, a later drop winning a tie: (label image over the
    overlaps, pair counts)."""
    cam = scene.setup.camera
    shape = (cam.height, cam.width)
    windows = [visibility.geometry_window(g, shape) for g in scene.silhouettes]
    pixels = []
    cover = np.zeros(shape, np.int64)
    for g, (r0, r1, c0, c1) in zip(scene.silhouettes, windows):
        rows, cols = np.nonzero(visibility.raster_mask(g, shape, (r0, r1, c0, c1)))
        pixels.append((rows + r0, cols + c0))
        cover[rows + r0, cols + c0] += 1
    best = np.full(shape, np.inf)
    label = np.full(shape, -1)
    for i, (obj, (rows, cols)) in enumerate(zip(scene.objects, pixels)):
        shared = cover[rows, cols] >= 2
        rows, cols = rows[shared], cols[shared]
        d = visibility.object_depth(cam, obj, cols, rows)
        win = d <= best[rows, cols]
        best[rows[win], cols[win]] = d[win]
        label[rows[win], cols[win]] = i
    n = len(pixels)
    counts = np.zeros((n, n), np.int64)
    for j, (rows, cols) in enumerate(pixels):  # counts[i, j]: pixels of j's silhouette where i is seen
        seen = label[rows, cols][cover[rows, cols] >= 2]
        counts[:, j] = np.bincount(seen[seen != j], minlength=n)
    return np.where(cover >= 2, label, -1), counts


@pytest.mark.parametrize("subset, seed, index", [(4, 6, 0), (4, 1, 2), (3, 5, 1), (2, 0, 3), (1, 8901, 0), (2, 4, 1)],
                         ids=["glove-on-book", "subset-4", "subset-3", "subset-2", "mustard-and-can", "subset-2-b"])
def test_tile_bounds_change_no_pixel_of_the_full_z_buffer(subset, seed, index):
    """The geometry-only path computes depths only where the tile bounds leave more than
    one object; who shows is the full z-buffer's at every overlap pixel (subset 4, seed
    6: a glove lies exactly on a book, a tie the bounds must leave to the depths)."""
    scene = generate_scene(subset, seed, index, catalog=CATALOG)
    vis = scene.visibility
    label, counts = _full_z_buffer(scene)
    assert np.array_equal(vis.counts, counts)
    assert vis.overlap_px == int((label >= 0).sum())
    seen = vis.seen
    photo = np.full(label.shape, -1)
    h, w = seen.label.shape
    photo[seen.top:seen.top + h, seen.left:seen.left + w] = seen.label[:label.shape[0] - seen.top, :label.shape[1] - seen.left]
    assert np.array_equal(photo, label)


@pytest.mark.parametrize("subset, seed", [(2, 3), (3, 1), (4, 2), ("full", 0)], ids=["subset-2", "subset-3", "subset-4", "full"])
def test_every_depth_lies_within_its_tiles_bounds(subset, seed):
    """Bounds from the faces' values at a tile's corners hold at every pixel of every
    tile (cups and bowls open side up included)."""
    scene = generate_scene(subset, seed, 0, catalog=CATALOG)
    cam = scene.setup.camera
    shape = (cam.height, cam.width)
    tile = visibility.TILE_PX
    narrow = []
    for obj, geom in zip(scene.objects, scene.silhouettes):
        rows, cols = np.nonzero(visibility.raster_mask(geom, shape))
        surface = visibility.object_surface(cam, obj)
        depth = surface.depth(cols, rows)
        lo, hi = surface.tile_bounds(cols // tile * tile, rows // tile * tile)
        assert np.all(lo <= depth) and np.all(depth <= hi), obj.catalog_id
        narrow.append(hi - lo < 0.25 * (surface.far - surface.near))
    # and they say something: at most pixels far narrower than the object's depth range
    assert np.mean(np.concatenate(narrow)) > 0.6


def test_every_overlap_shows_the_label_the_ranks_say_except_reported_pixels(rendered):
    for scene, pictures in rendered:
        cover = np.sum(pictures.masks, axis=0)
        said = np.full(cover.shape, -1)
        for i in sorted(range(len(scene.objects)), key=lambda k: -scene.ranks[k]):
            said[pictures.masks[i]] = i
        overlap = cover >= 2
        wrong = overlap & (said != pictures.visible)
        vis = scene.visibility
        assert vis.overlap_px == int(overlap.sum()) and vis.wrong_px == int(wrong.sum())
        reported = {(a, b): p for a, b, p in vis.conflicts}
        seen_pairs = {}
        for a, b in zip(pictures.visible[wrong], said[wrong]):
            seen_pairs[(int(a), int(b))] = seen_pairs.get((int(a), int(b)), 0) + 1
        assert seen_pairs == reported
        # every conflict is a pair seen both ways (or a broken cycle), never a pair seen one way
        for a, b, _ in vis.conflicts:
            assert vis.counts[a, b] > 0 and (vis.counts[b, a] > 0 or (b, a) in vis.broken)
        assert 0 <= vis.wrong_share < 0.1


def _marched_height(scene, obj, x: float, y: float, step: float = 0.5) -> float:
    """Where the ray of photo point (x, y) first meets the object, marched down from its
    top through the interpolated layer sections (shapely), independent of the renderer."""
    cam = scene.setup.camera
    u, v = (x - cam.cx) / cam.fx, (y - cam.cy) / cam.fy
    for z in np.arange(obj.top, obj.base - step, -step):
        d = cam.above_floor_mm - z
        point = shapely.Point(u * d, v * d)
        for part in obj.pose.parts:
            pts = obj.part_points(part)
            zs = pts[:, 0, 2]
            if not zs[0] <= z <= zs[-1]:
                continue
            k = min(int(np.searchsorted(zs, z, side="right")) - 1, len(zs) - 2)
            t = (z - zs[k]) / (zs[k + 1] - zs[k]) if zs[k + 1] > zs[k] else 0.0
            ring = pts[k, :, :2] * (1 - t) + pts[k + 1, :, :2] * t  # the section at z
            if shapely.Polygon(ring).covers(point):
                return float(z)
    return float(obj.base)


def test_depth_image_reads_the_surface_of_the_object_seen(rendered):
    rng = np.random.default_rng(5)
    for scene, pictures in rendered[:2]:
        cam = scene.setup.camera
        diffs = []
        for i, obj in enumerate(scene.objects):
            if any(p.open_top for p in obj.pose.parts) or scene.objects[i].pose.holes:
                continue
            rows, cols = np.nonzero((pictures.visible == i) & (pictures.depth_mm > 0))
            for k in rng.choice(len(rows), size=min(10, len(rows)), replace=False):
                z = _marched_height(scene, obj, cols[k] + 0.5, rows[k] + 0.5)
                diffs.append(float(pictures.depth_mm[rows[k], cols[k]]) - (cam.above_floor_mm - z))
        diffs = np.abs(np.asarray(diffs))
        assert len(diffs) >= 70
        assert np.median(diffs) < 2.0 and np.percentile(diffs, 95) < 6.0


def test_issue_example_the_mustard_bottle_no_longer_paints_over_the_meat_can(rendered):
    """``synth --subset 1 --seed 8901``: the standing bottle's base used to be painted over
    the meat can lying in front of it, 20 mm farther from the camera than the can's top."""
    scene, pictures = rendered[2]
    ids = [o.catalog_id for o in scene.objects]
    bottle, can = ids.index(2), ids.index(9)
    assert scene.objects[bottle].pose.name == "upright" and scene.objects[can].pose.name == "flat"
    cam = scene.setup.camera
    can_top = cam.above_floor_mm - scene.objects[can].top
    overlap = pictures.masks[bottle] & pictures.masks[can] & (pictures.depth_mm > 0)
    on_can = overlap & (pictures.visible == can)
    on_bottle = overlap & (pictures.visible == bottle)
    assert on_can.sum() > 300 and on_bottle.sum() > 300  # each shows part of the overlap
    # where the can shows, the camera mostly reads the can's top
    assert np.median(pictures.depth_mm[on_can]) == pytest.approx(can_top, abs=2)
    # and wherever one of them shows, its surface is nearer than the other's there
    rng = np.random.default_rng(1)
    for seen, other, where in ((bottle, can, on_bottle), (can, bottle, on_can)):
        rows, cols = np.nonzero(where)
        for k in rng.choice(len(rows), 12, replace=False):
            x, y = cols[k] + 0.5, rows[k] + 0.5
            near = _marched_height(scene, scene.objects[seen], x, y)
            far = _marched_height(scene, scene.objects[other], x, y)
            assert near >= far - 1.0
            assert pictures.depth_mm[rows[k], cols[k]] <= cam.above_floor_mm - far + 6
    # the ranks follow the majority of the overlap, the rest is reported
    front, behind = (bottle, can) if on_bottle.sum() > on_can.sum() else (can, bottle)
    assert scene.ranks[front] < scene.ranks[behind]
    conflict = {(a, b): p for a, b, p in scene.visibility.conflicts}
    assert conflict[(behind, front)] >= int((pictures.masks[bottle] & pictures.masks[can]
                                             & (pictures.visible == behind)).sum()) * 0.9


def test_scene_file_reports_how_far_the_ranks_are_from_the_photo():
    scene = generate_scene(1, 8901, 0, catalog=CATALOG)
    run = scene_run(scene, CATALOG)
    again = read_scene_file(scene_file_to_bytes(scene_file([run]))).runs[0]
    meta = again.extra["synthetic"]
    assert meta["generator"] == {"subset": 1, "seed": 8901, "index": 0}
    order = meta["depth_order"]
    assert order["overlap_px"] == scene.visibility.overlap_px > 0
    assert order["wrong_px"] == sum(c["pixels"] for c in order["conflicts"])
    assert order["wrong_share"] == pytest.approx(order["wrong_px"] / order["overlap_px"], abs=1e-6)
    uids = {i.uid for i in run.instances}
    assert all(c["seen"] in uids and c["ranked_in_front"] in uids for c in order["conflicts"])


def test_photo_and_depth_have_the_cameras_format(rendered):
    scene, pictures = rendered[0]
    assert pictures.rgb.shape == (720, 1280, 3) and pictures.rgb.dtype == np.uint8
    assert pictures.depth_mm.shape == (720, 1280) and pictures.depth_mm.dtype == np.uint16
    free = (pictures.visible < 0) & (pictures.depth_mm > 0)
    assert np.median(pictures.depth_mm[free]) == pytest.approx(scene.setup.camera.above_floor_mm, abs=3)
    on_top = pictures.visible == scene.ranks.index(1)
    top = scene.objects[scene.ranks.index(1)].top
    readings = pictures.depth_mm[on_top & (pictures.depth_mm > 0)]
    assert np.percentile(readings, 1) >= scene.setup.camera.above_floor_mm - top - 5
    decoded = cv2.imdecode(np.frombuffer(depth_png(pictures.depth_mm), np.uint8), cv2.IMREAD_UNCHANGED)
    assert decoded.dtype == np.uint16 and np.array_equal(decoded, pictures.depth_mm)


def test_rendering_is_deterministic():
    scene = generate_scene(2, 0, 0, catalog=CATALOG)
    assert np.array_equal(render_scene(scene).rgb, render_scene(scene).rgb)


# --- layering and the command ----------------------------------------------------------


def test_generator_is_pure_core():
    code = ("import sys, json, cepb_annotate.synth.generator, cepb_annotate.synth.shapes, cepb_annotate.synth.study\n"
            "print(json.dumps([m for m in ('cv2', 'viser', 'pycocotools', 'PIL') if m in sys.modules]))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert json.loads(out.stdout) == []


def test_numba_loads_only_when_a_z_buffer_is_computed():
    """Loading numba takes a few tenths of a second: ``score`` (which reads the study's
    statistics) and throwing a scene do without it; the first depth ranks load it."""
    code = ("import sys, cepb_annotate.commands.score, cepb_annotate.synth.study\n"
            "from cepb_annotate.core.catalog import load_catalog\n"
            "from cepb_annotate.synth.generator import generate_scene\n"
            "scene = generate_scene(1, 0, 0, catalog=load_catalog())\n"
            "before = 'numba' in sys.modules\n"
            "scene.ranks\n"
            "print(before, 'numba' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["False", "True"]


def test_synth_command_writes_photo_depth_and_ground_truth(tmp_path, capsys):
    assert cli.main(["synth", "--subset", "2", "--seed", "5", "-o", str(tmp_path)]) == 0
    stem = tmp_path / "subset2_seed5_000"
    photo = cv2.imread(str(stem) + ".jpg")
    depth = cv2.imread(str(stem) + "_depth.png", cv2.IMREAD_UNCHANGED)
    assert photo.shape == (720, 1280, 3) and depth.dtype == np.uint16
    sf = read_scene_file((tmp_path / "subset2_seed5_000.json").read_bytes())
    assert sf.runs[0].image.file_name == "subset2_seed5_000.jpg" and len(sf.runs[0].instances) == 10
    assert sf.runs[0].instances == scene_run(generate_scene(2, 5, 0, catalog=CATALOG), CATALOG,
                                             file_name="subset2_seed5_000.jpg").instances


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--subset", "2", "--count", "0"], "--count must be between 1 and 10000, got 0"),
        (["--subset", "7"], "a subset is 1, 2, 3, 4 or full, got '7'"),
    ],
    ids=["count-zero", "unknown-subset"],
)
def test_synth_command_refuses_bad_arguments(tmp_path, capsys, argv, message):
    try:
        code = cli.main(["synth", *argv, "-o", str(tmp_path)])
    except SystemExit as e:  # argparse's usage errors
        code = e.code
    assert code == 2
    assert message in capsys.readouterr().err
    assert not any(tmp_path.iterdir())
