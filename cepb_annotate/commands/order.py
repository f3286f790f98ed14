"""``cepb-annotate order SCENE [--photo P] [--depth D] [--json] [--apply -o OUT]``: the
depth order the photo and the depth image suggest, beside the file's, and how much the
unsure pairs change γ (``docs/order.md``).

Photos and depth images are found beside the scene file (as ``serve`` finds photos;
a photo's depth image is ``<stem>_depth.png``, ``<stem>-depth.png``, or ``<x>-depth.png``
for ``<x>-color.png``) unless given. ``--apply -o OUT`` writes the scene file with the
suggested ranks, never over its input.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from pathlib import Path

import numpy as np

from cepb_annotate.commands._common import (
    add_mapping_arguments, beside, depth_beside, depth_names, emit, mapping_from, read_file, write_file,
)
from cepb_annotate.core.catalog import Catalog, load_catalog
from cepb_annotate.core.errors import FormatError
from cepb_annotate.core.model import Run, SceneFile
from cepb_annotate.core.order import UNSURE_BELOW
from cepb_annotate.core.order_report import OrderReport, order_report, with_ranks
from cepb_annotate.formats.depth import read_depth
from cepb_annotate.formats.images import read_photo
from cepb_annotate.formats.inputs import match_photos, read_input
from cepb_annotate.formats.scene_file import scene_file_to_bytes

HELP = ("Suggest each trial's depth order from its photo and depth image, list the pairs that disagree "
        "with the file or are unsure, and give gamma's range if they flip; --apply writes the suggested order.")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("scene", metavar="SCENE", help="the scene file (scene.json), or a CVAT COCO/XML export or ZIP")
    parser.add_argument("--photo", action="append", default=[], metavar="P",
                        help="a trial's photo, when it is not beside the scene file (repeatable; matched by name)")
    parser.add_argument("--depth", action="append", default=[], metavar="D",
                        help="a trial's aligned depth image (16-bit grey PNG or TIFF, 0 = no reading), when it is "
                             "not beside its photo (repeatable; with several trials named <photo stem>_depth.png)")
    parser.add_argument("--no-depth", action="store_true",
                        help="leave the depth images out (suggest from the photos alone)")
    parser.add_argument("--json", action="store_true", help="print the results as JSON (a stable, documented shape)")
    parser.add_argument("--unsure-below", type=float, default=UNSURE_BELOW, metavar="C",
                        help=f"pairs decided with a lower confidence are unsure (default {UNSURE_BELOW})")
    parser.add_argument("--apply", action="store_true", help="write the scene file with the suggested ranks (needs -o)")
    parser.add_argument("-o", "--output", metavar="OUT", help="where --apply writes (never the input)")
    add_mapping_arguments(parser)


def _depths_given(scene_file: SceneFile, paths: list[str], source: str) -> dict[str, str]:
    """``--depth`` files keyed by the image they belong to."""
    runs = scene_file.runs
    if len(runs) == 1 and len(paths) == 1:
        return {runs[0].image.file_name: paths[0]}
    by_name = {Path(n).name: run.image.file_name for run in runs for n in depth_names(run.image.file_name)}
    out: dict[str, str] = {}
    for path in paths:
        image = by_name.get(Path(path).name)
        if image is None:
            raise FormatError(source, "", f"the depth image {path} matches no photo of the file "
                                          "(name it <photo stem>_depth.png, or give one trial's file alone)",
                              Path(path).name)
        out[image] = path
    return out


def _pictures(run: Run, photo: bytes | None, photo_name: str, depth_path: str | None) -> tuple[
        np.ndarray | None, np.ndarray | None]:
    """The decoded photo and depth image of a trial, checked against the image's size."""
    image = run.image
    rgb = None
    if photo is not None:
        rgb = read_photo(photo, name=photo_name).pixels
        if (rgb.shape[1], rgb.shape[0]) != (image.width, image.height):
            raise FormatError(photo_name, "", f"the photo is {rgb.shape[1]} x {rgb.shape[0]} px, but the file's image "
                                              f"{image.file_name!r} is {image.width} x {image.height}")
    depth = None
    if depth_path is not None:
        depth = read_depth(read_file(depth_path), name=depth_path)
        if (depth.shape[1], depth.shape[0]) != (image.width, image.height):
            raise FormatError(depth_path, "", f"the depth image is {depth.shape[1]} x {depth.shape[0]} px, but the "
                                              f"file's image {image.file_name!r} is {image.width} x {image.height} "
                                              "(it must be aligned to the photo)")
    return rgb, depth


def _photo_paths(scene_file: SceneFile, paths: list[str], source: str) -> dict[str, str]:
    """``--photo`` files keyed by the image they belong to (the rule of ``serve --photo``)."""
    matched = match_photos(scene_file, {p: p.encode("utf-8", "surrogateescape") for p in paths}, source=source)
    return {image: data.decode("utf-8", "surrogateescape") for image, data in matched.items()}


def pictures_of(scene_file: SceneFile, args: argparse.Namespace, source: str, *, photos_in_file: dict[str, bytes]
                | None = None, beside_too: bool = True) -> list[tuple[np.ndarray | None, np.ndarray | None]]:
    """Each trial's decoded photo and depth image (None where there is none): the ones
    given (``--photo``, ``--depth``), in the file, or (``beside_too``) found beside it."""
    scene = Path(getattr(args, "scene", None) or args.input)
    photo_paths = _photo_paths(scene_file, args.photo, source) if args.photo else {}
    depths = _depths_given(scene_file, args.depth, source) if args.depth else {}
    out = []
    for run in scene_file.runs:
        name = run.image.file_name
        photo_path = Path(photo_paths[name]) if name in photo_paths else None
        data = read_file(str(photo_path)) if photo_path is not None else (photos_in_file or {}).get(name)
        if data is None and beside_too:
            photo_path = beside(scene, name)
            data = photo_path.read_bytes() if photo_path is not None else None
        depth_path = depths.get(name)
        if depth_path is None and beside_too and not getattr(args, "no_depth", False):
            found = depth_beside(scene, name, photo_path)
            depth_path = str(found) if found is not None else None
        out.append(_pictures(run, data, str(photo_path) if photo_path is not None else name, depth_path))
    return out


def reports_of(scene_file: SceneFile, catalog: Catalog, args: argparse.Namespace, photos_in_file: dict[str, bytes],
               source: str) -> tuple[list[OrderReport], list[str]]:
    """Each trial's report, from the photos and depth images given, in the file, or beside it."""
    reports, notes = [], []
    pictures = pictures_of(scene_file, args, source, photos_in_file=photos_in_file)
    for run, (rgb, depth) in zip(scene_file.runs, pictures):
        if rgb is None and depth is None:
            notes.append(f"{run.image.file_name}: neither its photo nor a depth image was found (give --photo, "
                         "--depth): the order cannot be suggested, only kept")
        reports.append(order_report(run, catalog, rgb, depth, convention=scene_file.convention,
                                    unsure_below=args.unsure_below))
    return reports, notes


def _name(run: Run, catalog: Catalog, uid: str) -> str:
    inst = run.instance(uid)
    return "".join(c if c.isprintable() else f"\\x{ord(c):02x}" for c in catalog.describe(inst))


def format_report(n: int, report: OrderReport, run: Run, catalog: Catalog) -> list[str]:
    s = report.suggestion
    cues = ", ".join(s.cues_available) or "none (no photo, no depth image)"
    matter = [p for p in s.pairs if p.matters]
    hidden = [p for p in s.pairs if not p.matters]
    lines = [f"Trial {n}: {report.image} (cues: {cues})",
             f"  {len(s.pairs)} overlapping pairs: {len(matter)} matter, {len(hidden)} lie behind a third object "
             f"(their order changes nothing); {len(report.unsure)} unsure, {len(report.disagreeing)} disagree with the file"]
    if s.cycles_broken:
        lines.append(f"  {s.cycles_broken} pair(s) overruled to break a cycle of stronger evidence")
    by_rank: dict[int, list[str]] = {}
    for uid, r in s.ranks.items():
        by_rank.setdefault(r, []).append(_name(run, catalog, uid))
    lines.append("  suggested ranks: " + "; ".join(f"{r}: {', '.join(names)}" for r, names in sorted(by_rank.items())))
    shown = [p for p in matter if p.unsure() or p in report.unsure or report.agrees_with_file(p) is False]
    if shown:
        lines.append("  pairs to look at (front first):")
        for p in shown:
            agree = report.agrees_with_file(p)
            file_says = {True: "the file agrees", False: "the file says the opposite", None: "the file ties them"}[agree]
            flag = ", overruled by a cycle" if p.overruled else ""
            lines.append(f"    {_name(run, catalog, p.front)} in front of {_name(run, catalog, p.back)}: "
                         f"confidence {p.confidence:.2f} ({p.cue}{flag}); {file_says}")
    else:
        lines.append("  every pair that matters is sure and agrees with the file")
    lines.append(f"  suggested order: {report.suggested.text()}")
    lines.append(f"  the file's order: {report.current.text()}")
    return lines


def run(args: argparse.Namespace) -> int:
    if args.apply and not args.output:
        raise FormatError("--apply", "", "needs -o OUT, the file to write (the input is never overwritten)")
    if args.output and not args.apply:
        raise FormatError("-o", "", "writes only with --apply (the suggested order)")
    if args.no_depth and args.depth:
        raise FormatError("--no-depth", "", "give either --depth or --no-depth, not both")
    if not 0.0 <= args.unsure_below <= 1.0:
        raise FormatError("--unsure-below", "", "a confidence is between 0 and 1", args.unsure_below)
    catalog = load_catalog()
    source = Path(args.scene).name
    result = read_input(read_file(args.scene), name=source, catalog=catalog, mapping=mapping_from(args),
                        unmatched="keep")
    scene_file = result.scene_file
    if not scene_file.runs:
        raise FormatError(source, "", "holds no trial with a starting photo to order")
    photos_in_file = {r.image.file_name: result.photos[r.image.file_name]
                      for r in scene_file.runs if r.image.file_name in result.photos}
    reports, notes = reports_of(scene_file, catalog, args, photos_in_file, source)
    for note in notes:
        print(f"note: {note}", file=sys.stderr)
    if args.apply:
        applied = dataclasses.replace(scene_file, runs=tuple(
            with_ranks(r, rep.suggestion.ranks) for r, rep in zip(scene_file.runs, reports)))
        inputs = [args.scene, *args.photo, *args.depth]
        write_file(args.output, scene_file_to_bytes(applied), inputs=inputs)
    if args.json:
        emit(json.dumps({"trials": [r.as_dict() for r in reports]}, indent=2, ensure_ascii=False) + "\n")
    else:
        lines: list[str] = []
        for k, (r, rep) in enumerate(zip(scene_file.runs, reports), 1):
            lines += format_report(k, rep, r, catalog) + [""]
        if args.apply:
            lines.append(f"wrote {args.output} with the suggested ranks")
        emit("\n".join(lines).rstrip("\n") + "\n")
    return 0
