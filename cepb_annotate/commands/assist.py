"""``cepb-annotate assist PHOTO --object NAME|ID --click X,Y ...``: one object's whole outline
proposed from a click (``docs/assist.md``).

The photo, optionally its aligned 16-bit depth image (mm) and the camera's intrinsics,
the objects already outlined (``--scene``: all taken as in front of this one) go to
:func:`cepb_annotate.assist.propose.propose`; the proposal is printed as text, or as
JSON with ``--json``::

    {"object": {"label", "catalog_id", "name"}, "outline": PARTS, "visible": PARTS,
     "pose": str|null, "visible_only": bool, "agreement": float, "confidence": float,
     "seconds": float, "warnings": [str]}

Without ``--depth``, the box's floor corners (``--floor``, or those marked in
``--scene``) give the scale: the floor's plane from its four corners and the box's
known inner size (:mod:`cepb_annotate.assist.floor`); without them, the box's rim and
floor when the photo shows them (:mod:`cepb_annotate.assist.boxfind`; the proposal's
warnings say so), else an estimate.

PARTS is a list of parts, each a list of rings (the exterior first, then holes), each
ring a list of ``[x, y]`` photo pixels.
"""

from __future__ import annotations

import argparse
import json
import math
import os
from typing import Any

from cepb_annotate.assist.camera import default_intrinsics, parse_intrinsics
from cepb_annotate.assist.boxfind import find_floor
from cepb_annotate.assist.floor import floor_plane, parse_floor
from cepb_annotate.assist.propose import Proposal, propose
from cepb_annotate.commands._common import emit, read_file
from cepb_annotate.core.catalog import as_object_id, load_catalog
from cepb_annotate.core.errors import CepbError
from cepb_annotate.core.model import Outline, Run
from cepb_annotate.core.shape_table import load_shape_table
from cepb_annotate.formats.depth import read_depth
from cepb_annotate.formats.images import read_photo
from cepb_annotate.formats.scene_file import read_scene_file

HELP = "Propose an object's whole (amodal) outline from one or more clicks on the photo."


def point_arg(text: str) -> tuple[float, float]:
    parts = text.split(",")
    try:
        x, y = (float(p) for p in parts)
    except ValueError:
        raise argparse.ArgumentTypeError(f"a point is X,Y in photo pixels, got {text!r}") from None
    if not (math.isfinite(x) and math.isfinite(y)):
        raise argparse.ArgumentTypeError(f"a point is X,Y in photo pixels, got {text!r}")
    return x, y


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("photo", metavar="PHOTO", help="the photo (JPEG, PNG, ...)")
    parser.add_argument("--object", required=True, metavar="NAME|ID",
                        help="the catalog object (name, alias or id); another label gets the visible-only outline")
    parser.add_argument("--click", action="append", required=True, type=point_arg, metavar="X,Y",
                        help="a point on the object, photo pixels (repeatable)")
    parser.add_argument("--negative", action="append", default=[], type=point_arg, metavar="X,Y",
                        help="a point that is not the object (repeatable)")
    parser.add_argument("--depth", metavar="DEPTH.png", help="the aligned 16-bit depth image in mm")
    parser.add_argument("--intrinsics", metavar="FX,FY,CX,CY",
                        help="the camera in pixels (default: the D435 colour camera scaled to the photo)")
    parser.add_argument("--floor", metavar="X,Y,X,Y,X,Y,X,Y",
                        help="the clear box's inner floor corners on the photo (the scale without --depth; "
                             "default: those marked in --scene)")
    parser.add_argument("--box", type=int, choices=(42, 43), metavar="42|43",
                        help="the clear box whose floor --floor marks, or that is looked for in the photo "
                             "without --floor and --depth (default: 43 for a full-set trial of --scene, else 42)")
    parser.add_argument("--scene", metavar="SCENE.json",
                        help="a scene file with the objects already outlined (all in front of this one)")
    parser.add_argument("--json", action="store_true", help="print the proposal as JSON")


def _target(text: str) -> tuple[str, int | None, str | None, list[str]]:
    """(label, catalog id, catalog name, notes) for ``--object``."""
    catalog = load_catalog()
    obj = catalog.match(text)
    if obj is None and as_object_id(text) is not None:
        catalog.resolve(text)  # raises: no such id
    if obj is None:
        close = catalog.suggest(text)
        hint = f" (close names: {', '.join(close)})" if close else ""
        return text, None, None, [f"--object {text!r} is not a catalog object{hint}: the visible-only outline is given"]
    return obj.name, obj.id, obj.name, []


def _scene_run(path: str, photo_name: str, size: tuple[int, int]) -> Run:
    """The trial of ``--scene`` that holds this photo."""
    scene = read_scene_file(read_file(path), source=path)
    runs: list[Run] = list(scene.runs)
    if not runs:
        raise CepbError(f"{path}: the scene file has no photo (no runs)")
    if len(runs) > 1:
        named = [r for r in runs if os.path.basename(r.image.file_name) == os.path.basename(photo_name)]
        if len(named) != 1:
            raise CepbError(f"{path}: {len(runs)} photos and none (or several) named {os.path.basename(photo_name)!r}")
        runs = named
    run = runs[0]
    w, h = size
    if (run.image.width, run.image.height) != (w, h):
        raise CepbError(f"{path}: its photo is {run.image.width}x{run.image.height}, {photo_name} is {w}x{h}")
    return run


def _outlines(run: Run) -> list[Outline]:
    return [i.outline for i in run.instances if i.outline and not i.hidden]


def _parts(outline: Outline) -> list[list[list[list[float]]]]:
    return [[[[x, y] for x, y in ring] for ring in part] for part in outline]


def proposal_json(p: Proposal, label: str, catalog_id: int | None, name: str | None) -> dict[str, Any]:
    return {
        "object": {"label": label, "catalog_id": catalog_id, "name": name},
        "outline": _parts(p.outline),
        "visible": _parts(p.visible),
        "pose": p.pose,
        "visible_only": p.visible_only,
        "agreement": p.agreement,
        "confidence": p.confidence,
        "seconds": p.seconds,
        "warnings": list(p.warnings),
    }


def run(args: argparse.Namespace) -> int:
    label, catalog_id, name, notes = _target(args.object)
    photo = read_photo(read_file(args.photo), name=args.photo).pixels
    h, w = photo.shape[:2]
    depth = None
    if args.depth:
        depth = read_depth(read_file(args.depth), name=args.depth)
        if depth.shape != (h, w):
            raise CepbError(f"{args.depth}: the depth image is {depth.shape[1]}x{depth.shape[0]}, "
                            f"{args.photo} is {w}x{h}: they must be aligned, of the same size")
    camera = parse_intrinsics(args.intrinsics) if args.intrinsics else None
    for flag, points in (("--click", args.click), ("--negative", args.negative)):
        for x, y in points:
            if not (0 <= x < w and 0 <= y < h):
                raise CepbError(f"{flag} {x:g},{y:g}: outside the {w}x{h} photo {args.photo}")
    scene_run = _scene_run(args.scene, args.photo, (w, h)) if args.scene else None
    in_front = _outlines(scene_run) if scene_run is not None else []
    try:
        corners = parse_floor(args.floor) if args.floor else (scene_run.floor_corners if scene_run else None)
    except CepbError as e:
        raise CepbError(f"--floor: {e}") from None
    floor = None
    box_id = args.box or (43 if scene_run is not None and scene_run.subset == "full" else 42)
    if corners is not None:
        for x, y in corners:
            if not (0 <= x <= w and 0 <= y <= h):
                raise CepbError(f"--floor corner {x:g},{y:g}: outside the {w}x{h} photo {args.photo}")
        where = "--floor" if args.floor else f"{args.scene}: the marked floor corners"
        try:
            floor = floor_plane(corners, load_shape_table().box(box_id), camera or default_intrinsics(w, h))
        except CepbError as e:
            raise CepbError(f"{where}: {e}") from None
    if floor is None and depth is None:
        # Neither depth nor corners: the box's rim and floor, if the photo shows them.
        found = find_floor(photo, load_shape_table().box(box_id), camera or default_intrinsics(w, h))
        floor = found.floor if found is not None else None
    shape = load_shape_table().shapes.get(catalog_id) if catalog_id is not None else None
    if catalog_id is not None and shape is None:
        notes.append(f"{name} has no shape in the shape table: the visible-only outline is given")
    p = propose(photo, shape=shape, clicks=list(args.click), negatives=list(args.negative), in_front=in_front,
                depth=depth, camera=camera, floor=floor)
    p = type(p)(**{**p.__dict__, "warnings": tuple(notes) + p.warnings})
    if args.json:
        emit(json.dumps(proposal_json(p, label, catalog_id, name)) + "\n")
        return 0
    what = f"{name} (#{catalog_id})" if catalog_id is not None else repr(label)
    lines = [f"{what}: " + ("visible-only outline" if p.visible_only else f"pose {p.pose}"),
             f"  agreement {p.agreement:.2f}, confidence {p.confidence:.2f}, {p.seconds:.2f} s",
             f"  outline: {_describe(p.outline)}; visible: {_describe(p.visible)}"]
    lines += [f"  warning: {m}" for m in p.warnings]
    emit("\n".join(lines) + "\n")
    return 0


def _describe(outline: Outline) -> str:
    if not outline:
        return "none"
    n = sum(len(ring) for part in outline for ring in part)
    return f"{len(outline)} part{'s' * (len(outline) > 1)}, {n} vertices"
