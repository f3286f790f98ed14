"""How well the suggested depth order matches the truth, on synthetic scenes of every
subset with their ranks removed, with and without the depth image, and on degraded
copies of the photo (noise, blur, uneven light, JPEG).

Per condition it prints:

* **pairs**: the share of the pairs that matter (in the true order) put in the true order,
  unweighted and weighted by the overlap's area;
* **|Δγ|**: the median |γ error| after applying the suggestion;
* **in range**: how often the true γ lies inside the reported range (exactly, and at the
  three decimals the range is printed with);
* **time**: the median time per scene (suggestion and range), and per subset.

The seeds (9000 on) are not used by the tests. The renderer is our own, so these figures
say little about real photos: ``docs/order.md`` gives what was seen on real ones.

    python benchmarks/order.py [--scenes 4] [--subsets 1,2,3,4,full] [--wrong DIR]
"""

from __future__ import annotations

import argparse
import io
import statistics
import time
from collections.abc import Callable
from pathlib import Path

import cv2
import numpy as np
import shapely
from PIL import Image as PILImage

from cepb_annotate.core.catalog import load_catalog
from cepb_annotate.core.model import Run
from cepb_annotate.core.order_report import order_report, with_ranks
from cepb_annotate.core.outlines import outlines_to_geometries
from cepb_annotate.core.scoring import score_run, scored_instances
from cepb_annotate.synth.generator import generate_scene, scene_run
from cepb_annotate.synth.render import render_scene

SEED = 9000


def noise(rgb: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    return np.clip(rgb + rng.normal(0, 12, rgb.shape), 0, 255).astype(np.uint8)


def blur(rgb: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    return cv2.GaussianBlur(rgb, (0, 0), 2.0)


def uneven_light(rgb: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    h, w = rgb.shape[:2]
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
    cx, cy = rng.uniform(0, w), rng.uniform(0, h)
    gain = 0.45 + 0.8 * np.exp(-(((xx - cx) / w) ** 2 + ((yy - cy) / h) ** 2) * 2.5)
    tint = rng.uniform(0.85, 1.15, 3)
    return np.clip(rgb * gain[..., None] * tint, 0, 255).astype(np.uint8)


def jpeg(rgb: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    buf = io.BytesIO()
    PILImage.fromarray(rgb).save(buf, format="JPEG", quality=35)
    return np.asarray(PILImage.open(io.BytesIO(buf.getvalue())).convert("RGB"))


def depth_noisier(depth: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """More noise and more holes than the renderer's D435 model."""
    out = depth.astype(np.float64) + rng.normal(0, 4.0, depth.shape)
    holes = cv2.dilate((rng.random(depth.shape) < 0.01).astype(np.uint8), np.ones((5, 5), np.uint8)) > 0
    out[holes | (depth == 0)] = 0
    return out


DEGRADE: dict[str, Callable[[np.ndarray, np.random.Generator], np.ndarray]] = {
    "noise": noise, "blur": blur, "uneven light": uneven_light, "jpeg q35": jpeg,
}


def true_pairs(run: Run, catalog: object) -> list[tuple[str, str, float]]:
    """(front, back, overlap area) of every pair that matters in the true order."""
    insts = [i for i in scored_instances(run, catalog) if not i.hidden and i.outline]  # type: ignore[arg-type]
    geoms = outlines_to_geometries([i.outline for i in insts])
    out = []
    for a in range(len(insts)):
        for b in range(a + 1, len(insts)):
            o = shapely.intersection(geoms[a], geoms[b])
            if o.area < 1.0:
                continue
            f, bk = (a, b) if insts[a].depth < insts[b].depth else (b, a)
            cover = [geoms[k] for k in range(len(insts)) if k not in (a, b) and insts[k].depth <= insts[f].depth]
            shown = shapely.difference(o, shapely.union_all(cover)).area if cover else o.area
            if shown >= 1.0:
                out.append((insts[f].uid, insts[bk].uid, float(o.area)))
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--scenes", type=int, default=4, help="scenes per subset")
    parser.add_argument("--subsets", default="1,2,3,4,full")
    parser.add_argument("--wrong", type=Path, help="write a picture of every wrong pair here")
    args = parser.parse_args()
    catalog = load_catalog()
    subsets = [s if s == "full" else int(s) for s in args.subsets.split(",")]
    conditions = ["photo+depth", "photo", "depth", *(f"{d}" for d in DEGRADE), *(f"{d}+depth" for d in DEGRADE)]
    stats: dict[str, dict[str, list[float]]] = {c: {"ok": [], "w": [], "dg": [], "in": [], "in3": [], "t": []} for c in conditions}
    per_size: dict[str, list[float]] = {}
    wrong_log: list[str] = []
    for subset in subsets:
        for k in range(args.scenes):
            seed = SEED + k
            scene = generate_scene(subset, seed=seed, index=0, catalog=catalog)
            truth = scene_run(scene, catalog, file_name=f"subset{subset}_seed{seed}.jpg")
            pictures = render_scene(scene)
            true_gamma = score_run(truth, catalog).gamma
            pairs = true_pairs(truth, catalog)
            blank = with_ranks(truth, {i.uid: 1 for i in truth.instances})
            rng = np.random.default_rng(seed)
            for cond in conditions:
                base, _, with_depth = cond.partition("+")
                rgb = None if base == "depth" else pictures.rgb
                if base in DEGRADE:
                    rgb = DEGRADE[base](pictures.rgb, rng)
                depth = pictures.depth_mm if (with_depth or base in ("photo+depth", "depth")) else None
                if base == "photo+depth":
                    rgb = pictures.rgb
                if with_depth and base in DEGRADE and base == "noise":
                    depth = depth_noisier(pictures.depth_mm, rng)
                t0 = time.perf_counter()
                rep = order_report(blank, catalog, rgb, depth)
                dt = time.perf_counter() - t0
                ranks = rep.suggestion.ranks
                ok = [ranks[f] < ranks[b] for f, b, _ in pairs]
                area = sum(a for *_, a in pairs)
                s = stats[cond]
                if pairs:
                    s["ok"].append(sum(ok) / len(ok))
                    s["w"].append(sum(a for (f, b, a), good in zip(pairs, ok) if good) / area)
                applied = score_run(with_ranks(truth, ranks), catalog).gamma
                if applied is not None and true_gamma is not None:
                    s["dg"].append(abs(applied - true_gamma))
                    s["in"].append(float(rep.suggested.contains_gamma(true_gamma)))
                    s["in3"].append(float(rep.suggested.contains_gamma(true_gamma, 0.0005)))
                s["t"].append(dt)
                if cond == "photo+depth":
                    per_size.setdefault(f"subset {subset} ({len(truth.instances)} objects)", []).append(dt)
                for (f, b, a), good in zip(pairs, ok):
                    if not good:
                        p = rep.suggestion.pair(f, b)
                        wrong_log.append(f"{cond:18s} subset {subset} seed {seed}: {f} truly over {b} ({a:.0f} px²): "
                                         + (f"suggested {p.front} over {p.back} conf {p.confidence:.2f} {p.cue} "
                                            f"{[(v.cue, v.front, round(v.confidence, 2)) for v in p.votes]}" if p else "?"))
                        if args.wrong is not None and cond in ("photo+depth", "photo") and p is not None:
                            _picture(args.wrong, f"{cond}_s{subset}_{seed}_{f}_{b}.png", pictures.rgb, truth, f, b)
            print(f"subset {subset} seed {seed}: {len(truth.instances)} objects, {len(pairs)} pairs that matter", flush=True)

    print()
    print(f"{'condition':18s} {'pairs':>7s} {'by area':>8s} {'|Δγ| med':>9s} {'γ in range':>11s} {'as printed':>11s} "
          f"{'s/scene':>8s}")
    for cond in conditions:
        s = stats[cond]

        def pct(v: list[float]) -> str:
            return f"{100 * statistics.mean(v):6.1f}%" if v else "      -"
        print(f"{cond:18s} {pct(s['ok'])} {pct(s['w'])} {statistics.median(s['dg']) if s['dg'] else 0:9.4f} "
              f"{pct(s['in']):>11s} {pct(s['in3']):>11s} {statistics.median(s['t']):8.2f}")
    print()
    for size, ts in per_size.items():
        print(f"{size}: median {statistics.median(ts):.2f} s, max {max(ts):.2f} s (photo + depth)")
    print()
    print(f"{len(wrong_log)} wrong pairs:")
    for line in wrong_log[:60]:
        print("  " + line)


def _picture(folder: Path, name: str, rgb: np.ndarray, truth: Run, front: str, back: str) -> None:
    """The photo around the pair, the true front outlined green, the back red."""
    folder.mkdir(parents=True, exist_ok=True)
    img = rgb.copy()
    for uid, colour in ((back, (255, 60, 60)), (front, (60, 255, 60))):
        for part in truth.instance(uid).outline:
            pts = np.round(np.array(part[0]) - 0.5).astype(np.int32)
            cv2.polylines(img, [pts], True, colour, 2)
    geoms = outlines_to_geometries([truth.instance(u).outline for u in (front, back)])
    x0, y0, x1, y1 = shapely.union_all(geoms).bounds
    crop = img[max(0, int(y0) - 20):int(y1) + 20, max(0, int(x0) - 20):int(x1) + 20]
    PILImage.fromarray(crop).save(folder / name)


if __name__ == "__main__":
    main()
