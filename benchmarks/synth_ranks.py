"""What the nearest-surface depth ranks cost: the geometry-only path against the rendered
one, against computing every overlap pixel's depth, and against ranking by the height of
the tops.

    python benchmarks/synth_ranks.py [--scenes 40] [--full-scenes 8] [--renders 3] [--identity 1000]

Per scene (CPU time of this process, one core) it measures the throw, the silhouettes,
the study's ranks (:attr:`SynthScene.ranks`, :func:`scene_ranks`: the compiled z-buffer
over the overlaps, depths only where bounds leave more than one object), the whole
visibility of the overlaps (:func:`scene_visibility`: the same z-buffer with who is seen
at every overlap pixel and the masks, what a scene file reports), the occlusion
geometry, and a full rendering, and prints, measured in the same run:

* the study's cost per scene now (throw + silhouettes + ranks + occlusion) over its cost
  when the ranks followed the tops (throw + silhouettes + occlusion: the study before the
  ranks came from the z-buffer);
* the study's ranks over the whole visibility of the overlaps (what leaving out the
  label image and the masks saves);
* the ranks over the same z-buffer with every overlap pixel's depth computed (what the
  tile bounds save);
* a rendering over the geometry-only ranks (what the study saves by not rendering).

All paths give the same ranks (tests/test_synth.py checks it on a sample, pixel by
pixel against the rendered photo); the run stops if a timed scene's ranks differ from
the every-pixel z-buffer's, and ``--identity N`` then compares the study's ranks with
the every-pixel z-buffer's (no bounds) and the whole visibility's on N more scenes of
subsets 1-4 and the full set.

The kernels are compiled (or loaded from numba's cache) before anything is timed.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from cepb_annotate.core.catalog import load_catalog
from cepb_annotate.core.occlusion import occluded_fractions
from cepb_annotate.synth.generator import SynthScene, generate_scene, scene_outlines
from cepb_annotate.synth.render import render_scene
from cepb_annotate.synth.shapes import SHAPES
from cepb_annotate.synth.visibility import (
    geometry_window,
    object_depth,
    pose_half_spaces,
    raster_mask,
    ranks_from_counts,
    scene_visibility,
    top_order,
)


def clock() -> float:
    return time.process_time()


def every_pixel_ranks(scene: SynthScene) -> tuple[int, ...]:
    """The ranks with the depth of every object computed at every overlap pixel it covers
    (no bounds): the reference the tile bounds are priced against."""
    cam = scene.setup.camera
    shape = (cam.height, cam.width)
    windows = [geometry_window(g, shape) for g in scene.silhouettes]
    masks = [raster_mask(g, shape, w) for g, w in zip(scene.silhouettes, windows)]
    cover = np.zeros(shape, np.uint8)
    for (r0, r1, c0, c1), m in zip(windows, masks):
        cover[r0:r1, c0:c1] += m
    best = np.full(shape, np.inf)
    label = np.full(shape, -1)
    pixels = []
    for i, ((r0, r1, c0, c1), m) in enumerate(zip(windows, masks)):
        rr, cc = np.nonzero(m & (cover[r0:r1, c0:c1] >= 2))
        rr, cc = rr + r0, cc + c0
        pixels.append((rr, cc))
        d = object_depth(cam, scene.objects[i], cc, rr)
        win = d <= best[rr, cc]
        best[rr[win], cc[win]] = d[win]
        label[rr[win], cc[win]] = i
    n = len(masks)
    counts = np.zeros((n, n), np.int64)
    for i, (rr, cc) in enumerate(pixels):
        seen = label[rr, cc]
        counts[:, i] += np.bincount(seen[seen != i], minlength=n)
    return ranks_from_counts(counts, top_order(scene.objects))[0]


def measure(subset, scenes: int, renders: int) -> dict[str, float]:
    catalog = load_catalog()
    parts = {"throw": 0.0, "silhouettes": 0.0, "ranks": 0.0, "occlusion": 0.0, "every_pixel": 0.0,
             "visibility": 0.0}
    render_s = 0.0
    ranks_rendered = 0.0
    for i in range(scenes):
        t0 = clock()
        scene = generate_scene(subset, 0, i, catalog=catalog)
        t1 = clock()
        _ = scene.silhouettes
        t2 = clock()
        _ = scene.ranks
        t3 = clock()
        occluded_fractions(scene_outlines(scene))
        t4 = clock()
        reference = every_pixel_ranks(scene)
        t5 = clock()
        whole = scene_visibility(scene.setup.camera, scene.objects, scene.silhouettes)
        t6 = clock()
        if reference != scene.ranks or whole.ranks != scene.ranks:
            raise SystemExit(f"scene {i} of subset {subset}: the ranks differ from every pixel's z-buffer")
        for key, dt in zip(parts, (t1 - t0, t2 - t1, t3 - t2, t4 - t3, t5 - t4, t6 - t5)):
            parts[key] += dt
        if i < renders:
            t7 = clock()
            render_scene(scene)
            render_s += clock() - t7
            ranks_rendered += t3 - t2
    out = {k: v / scenes * 1000 for k, v in parts.items()}
    out["render"] = render_s / max(renders, 1) * 1000
    out["ranks_of_rendered"] = ranks_rendered / max(renders, 1) * 1000
    return out


def identity(scenes: int) -> int:
    """The study's ranks against the every-pixel z-buffer's and the whole visibility's on
    scenes of every subset (seed 1, so none is a timed one); returns how many were compared."""
    catalog = load_catalog()
    plan = [(s, scenes * 6 // 25) for s in (1, 2, 3, 4)]
    plan.append(("full", scenes - sum(k for _, k in plan)))
    for subset, k in plan:
        for i in range(k):
            scene = generate_scene(subset, 1, i, catalog=catalog)
            study = scene.ranks
            if study != every_pixel_ranks(scene):
                raise SystemExit(f"scene {i} of subset {subset}, seed 1: the study's ranks differ from every pixel's z-buffer")
            if study != scene.visibility.ranks:
                raise SystemExit(f"scene {i} of subset {subset}, seed 1: the study's ranks differ from the visibility's")
    return scenes


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenes", type=int, default=40, help="subset-1 scenes")
    parser.add_argument("--full-scenes", type=int, default=8, help="full-set scenes")
    parser.add_argument("--renders", type=int, default=3, help="how many of them are also rendered")
    parser.add_argument("--identity", type=int, default=0,
                        help="scenes of subsets 1-4 (24 %% each) and the full set (the rest) on which to compare "
                        "the study's ranks with the whole visibility's (default 0)")
    args = parser.parse_args()
    # Warm the caches: the shape table, every pose's half-spaces (a study computes them once
    # per process, not per scene) and the compiled kernels.
    for shape in SHAPES.values():
        for pose in shape.poses:
            pose_half_spaces(pose)
    warm = generate_scene(1, 0, 0, catalog=load_catalog())
    _ = warm.ranks, warm.visibility, every_pixel_ranks(warm)
    for subset, n in ((1, args.scenes), ("full", args.full_scenes)):
        m = measure(subset, n, min(args.renders, n))
        before = m["throw"] + m["silhouettes"] + m["occlusion"]
        now = before + m["ranks"]
        name = "subset 1" if subset == 1 else "full set"
        print(f"{name} ({n} scenes): throw {m['throw']:.1f} ms, silhouettes {m['silhouettes']:.1f} ms, "
              f"ranks {m['ranks']:.1f} ms, occlusion {m['occlusion']:.1f} ms per scene")
        print(f"  study scene {now:.1f} ms against {before:.1f} ms with ranks by the tops: "
              f"{now / before:.2f}x the time")
        print(f"  ranks {m['ranks']:.1f} ms against {m['visibility']:.1f} ms for the whole visibility of the overlaps: "
              f"{m['ranks'] / max(m['visibility'], 1e-9):.2f}x its time (the same ranks)")
        print(f"  ranks {m['ranks']:.1f} ms against {m['every_pixel']:.1f} ms with every overlap pixel's depth: "
              f"{m['every_pixel'] / max(m['ranks'], 1e-9):.1f}x faster (the same ranks)")
        if min(args.renders, n):
            print(f"  a rendering {m['render']:.0f} ms: {m['render'] / max(m['ranks_of_rendered'], 1e-9):.0f}x "
                  f"the geometry-only ranks of the same scenes")
    if args.identity:
        print(f"the study's ranks are the every-pixel z-buffer's and the whole visibility's on "
              f"{identity(args.identity)} more scenes of every subset")


if __name__ == "__main__":
    main()
