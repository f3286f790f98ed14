"""Make ``docs/images/assist_cases.png``: what the assist proposes on one synthetic scene.

    python scripts/assist_pictures.py [--subset 3] [--index 0] [--no-depth] [--floor] [--degraded] [--out PATH]

``--floor``: without depth, the box's floor corners marked as the benchmark's user marks
them; ``--degraded``: the benchmark's degraded copy of the photo (and of the depth image).

The benchmark's simulated user (``benchmarks/assist.py``: front to back, one click per
object at the centre of its visible part, every accepted outline in front) on one scene;
one tile per object, the worst first: the true amodal outline in white, the proposal in
orange, the visible region found in green, the click in magenta, with the IoU.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import cv2
import numpy as np
import shapely

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))

from assist import SEED, degrade, deepest_point, iou, marked_floor  # noqa: E402

from cepb_annotate.assist.propose import propose, scale_from_accepted  # noqa: E402
from cepb_annotate.core.catalog import load_catalog  # noqa: E402
from cepb_annotate.core.outlines import outline_to_geometry  # noqa: E402
from cepb_annotate.core.shape_table import load_shape_table  # noqa: E402
from cepb_annotate.synth.generator import generate_scene, scene_run  # noqa: E402
from cepb_annotate.synth.render import render_scene  # noqa: E402

TILE = 240


def _draw(img: np.ndarray, geom: shapely.geometry.base.BaseGeometry, color: tuple[int, int, int], width: int) -> None:
    for poly in shapely.get_parts(geom):
        if poly.geom_type == "Polygon" and not poly.is_empty:
            cv2.polylines(img, [np.round(np.asarray(poly.exterior.coords)).astype(np.int32)], True, color, width,
                          cv2.LINE_AA)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--subset", default="3")
    ap.add_argument("--index", type=int, default=0)
    ap.add_argument("--no-depth", action="store_true")
    ap.add_argument("--floor", action="store_true", help="without depth, with the box's floor corners marked")
    ap.add_argument("--degraded", action="store_true", help="the benchmark's degraded copy")
    ap.add_argument("--out", type=Path, default=ROOT / "docs" / "images" / "assist_cases.png")
    args = ap.parse_args()
    subset = args.subset if args.subset == "full" else int(args.subset)
    catalog, table = load_catalog(), load_shape_table()
    scene = generate_scene(subset, SEED, args.index, catalog=catalog)  # type: ignore[arg-type]
    r = render_scene(scene)
    rgb, depth = degrade(r, SEED + args.index) if args.degraded else (r.rgb, r.depth_mm)
    no_depth = args.no_depth or args.floor
    floor = marked_floor(scene, rgb, table.box_for(subset), SEED + args.index) if args.floor else None
    truth = scene_run(scene, catalog)
    accepted, scales, tiles = [], [], []
    for i in sorted(range(len(scene.objects)), key=lambda i: scene.ranks[i]):
        vis = r.visible == i
        if truth.instances[i].hidden or vis.sum() < 30:
            continue
        click = deepest_point(vis)
        p = propose(rgb, shape=table.shape(scene.objects[i].catalog_id), clicks=[click], in_front=list(accepted),
                    depth=None if no_depth else depth, scale=scale_from_accepted(scales) if no_depth else None,
                    floor=floor)
        accepted.append(p.outline)
        if p.px_per_mm:
            scales.append(p.px_per_mm)
        got, gt = outline_to_geometry(p.outline), scene.silhouettes[i]
        score = iou(got, gt)
        img = rgb.copy()
        _draw(img, gt, (255, 255, 255), 3)
        _draw(img, outline_to_geometry(p.visible), (60, 220, 60), 1)
        _draw(img, got, (255, 140, 0), 2)
        cv2.circle(img, (int(click[0]), int(click[1])), 4, (255, 0, 255), -1)
        x0, y0, x1, y1 = gt.union(got).bounds
        cx, cy, half = (x0 + x1) / 2, (y0 + y1) / 2, max(x1 - x0, y1 - y0) / 2 + 15
        h, w = img.shape[:2]
        a, b = int(max(cx - half, 0)), int(max(cy - half, 0))
        crop = img[b : int(min(cy + half, h)), a : int(min(cx + half, w))]
        tile = np.zeros((TILE, TILE, 3), np.uint8)
        s = TILE / max(crop.shape[:2])
        small = cv2.resize(crop, (max(1, int(crop.shape[1] * s)), max(1, int(crop.shape[0] * s))))
        tile[: small.shape[0], : small.shape[1]] = small
        name = catalog.get(scene.objects[i].catalog_id).name[:22]
        label = f"{name}: IoU {score:.2f}" + (" (visible only)" if p.visible_only else f", {p.pose}")
        cv2.rectangle(tile, (0, 0), (TILE, 18), (0, 0, 0), -1)
        cv2.putText(tile, label, (3, 13), cv2.FONT_HERSHEY_SIMPLEX, 0.38, (255, 255, 255), 1, cv2.LINE_AA)
        tiles.append((score, tile))
    tiles.sort(key=lambda t: t[0])
    cells = [t for _, t in tiles]
    while len(cells) % 5:
        cells.append(np.zeros((TILE, TILE, 3), np.uint8))
    grid = np.vstack([np.hstack(cells[k : k + 5]) for k in range(0, len(cells), 5)])
    args.out.parent.mkdir(parents=True, exist_ok=True)
    cv2.imwrite(str(args.out), cv2.cvtColor(grid, cv2.COLOR_RGB2BGR))
    print(args.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
