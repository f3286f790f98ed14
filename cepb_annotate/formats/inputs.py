"""One entry point for every file a user brings: :func:`read_input` sniffs what it is.

Accepted, decided by content (never by the file name):

* a **ZIP** as CVAT exports it: ``annotations/instances_<subset>.json`` (COCO 1.0) or
  ``annotations.xml`` (CVAT for images 1.1; preferred when both are present, it has the
  layers), or a bundle holding a scene file; photos under ``images/`` come back in
  :attr:`ImportResult.photos` and their sizes are checked. Members are read in memory,
  never extracted; absolute or ``..`` paths, encrypted members, too many members and
  members that inflate beyond the limits are refused (zip bombs).
* the project's own **scene file** (a COCO JSON with a top-level ``cepb`` block);
* a CVAT **COCO 1.0** instances JSON;
* a CVAT **for images 1.1** XML.

Also here: the label mapping (a YAML file ``label: catalog name or id``, and
``--map LABEL=OBJECT`` options) and the check that a photo has the size the file records.
"""

from __future__ import annotations

import dataclasses
import io
import lzma
import posixpath
import re
import struct
import zipfile
import zlib
from types import MappingProxyType
from typing import Any, Mapping, Sequence

import yaml

from cepb_annotate.core.catalog import Catalog
from cepb_annotate.core.errors import FormatError
from cepb_annotate.formats.coco import read_coco
from cepb_annotate.formats.cvat_xml import read_cvat_xml
from cepb_annotate.formats.images import photo_size
from cepb_annotate.formats.scene_file import looks_like_scene_file, read_scene_file_with_repairs
from cepb_annotate.formats.shapes import ImportResult
from cepb_annotate.core.catalog import load_catalog
from cepb_annotate.core.model import SceneFile, filed_photos
from cepb_annotate.formats.json_docs import parse_json, unencodable_text

__all__ = ["ImportResult", "check_photo_sizes", "load_mapping", "parse_map_options", "read_input"]

MAX_ZIP_MEMBERS = 20_000
MAX_MEMBER_BYTES = 512 * 1024 * 1024
"""The largest single member read from a ZIP (uncompressed)."""
MAX_ZIP_BYTES = 2 * 1024 * 1024 * 1024
"""The most a ZIP may hold in total (uncompressed)."""
MAX_RATIO = 1000
"""A member that inflates more than this (and past 1 MiB) is taken for a zip bomb."""
PHOTO_SUFFIXES = (".jpg", ".jpeg", ".png", ".tif", ".tiff", ".bmp", ".webp")

MAPPING_NOT_APPLIED = "a label mapping does not apply to a scene file; its labels are catalog objects already"
"""The note when a mapping is given with a scene file (whose labels need none)."""

_COCO_MEMBER = re.compile(r"(^|/)annotations/instances_[^/]+\.json$")
_XML_MEMBER = re.compile(r"(^|/)annotations\.xml$")


def read_input(
    data: bytes,
    *,
    name: str,
    catalog: Catalog,
    mapping: Mapping[str, str | int] | None = None,
    unmatched: str = "error",
) -> ImportResult:
    """Read any accepted file (see the module docs); ``name`` is used in messages only."""
    if data[:4] == b"PK\x03\x04" or data[:4] == b"PK\x05\x06":
        return _read_zip(data, name=name, catalog=catalog, mapping=mapping, unmatched=unmatched)
    head = data[:4096].lstrip(b"\xef\xbb\xbf \t\r\n")
    if head.startswith(b"<"):
        return read_cvat_xml(data, source=name, catalog=catalog, mapping=mapping, unmatched=unmatched)
    if head.startswith(b"{"):
        doc = parse_json(data, source=name)
        if looks_like_scene_file(doc):
            return _scene_result(data, name, mapping)
        if isinstance(doc, dict) and "shapes" in doc and "imagePath" in doc:
            raise FormatError(name, "", "a LabelMe file; export COCO instead (labelme2coco) or bring the CVAT export")
        return read_coco(doc, source=name, catalog=catalog, mapping=mapping, unmatched=unmatched)
    raise FormatError(name, "", "not a file this tool reads: expected a CVAT ZIP, a COCO JSON, a CVAT XML or a scene file")


def _scene_result(data: bytes, name: str, mapping: Mapping[str, Any] | None) -> ImportResult:
    scene_file, repairs = read_scene_file_with_repairs(data, source=name)
    notes = {run.image.id: () for run in scene_file.runs}
    file_notes = tuple(f"object {r.uid}: {r.message}" for r in repairs)
    if mapping:
        file_notes += (MAPPING_NOT_APPLIED,)
    return ImportResult(
        scene_file=scene_file,
        depth_source=MappingProxyType({run.image.id: "scene file" for run in scene_file.runs}),
        notes=MappingProxyType(notes),
        matches=MappingProxyType({
            (run.image.id, inst.uid): "scene file" if inst.catalog_id is not None else "unmatched"
            for run in scene_file.runs for inst in run.instances
        }),
        file_notes=file_notes,
        categories=scene_file_categories(load_catalog()),
    )


def scene_file_categories(catalog: Catalog) -> Mapping[int, str]:
    """The category table of a scene file: its category ids are Table I ids, whichever
    objects it holds (predictions on a scene file's photos name classes by them)."""
    return MappingProxyType({o.id: o.name for o in catalog.objects})


def _member_name_ok(member: str) -> bool:
    parts = member.split("/")
    return not (member.startswith("/") or "\\" in member or ".." in parts or re.match(r"^[A-Za-z]:", member))


_ZIP_ERRORS = (
    zipfile.BadZipFile, zlib.error, lzma.LZMAError, EOFError, OSError, RuntimeError, NotImplementedError,
    ValueError, OverflowError, struct.error, KeyError, IndexError,
)
"""What :mod:`zipfile` and its decompressors raise on damaged bytes (a bad deflate stream
is ``zlib.error``, a damaged local header a ``ValueError: negative seek``, an unknown
version ``NotImplementedError``, ...): every one is a located :class:`FormatError`."""


def _read_zip(
    data: bytes, *, name: str, catalog: Catalog, mapping: Mapping[str, str | int] | None, unmatched: str
) -> ImportResult:
    try:
        archive = zipfile.ZipFile(io.BytesIO(data))
    except _ZIP_ERRORS as e:
        raise FormatError(name, "", f"not a readable ZIP file: {_zip_reason(e)}") from e
    infos = [i for i in archive.infolist() if not i.filename.endswith("/")]  # (is_dir fails on an empty name)
    if len(infos) > MAX_ZIP_MEMBERS:
        raise FormatError(name, "", f"the ZIP holds more than {MAX_ZIP_MEMBERS:,} files", len(infos))
    if sum(i.file_size for i in infos) > MAX_ZIP_BYTES:
        raise FormatError(name, "", f"the ZIP unpacks to more than {MAX_ZIP_BYTES // 2**30} GiB")
    for info in infos:
        if not info.filename:
            raise FormatError(name, "", "a ZIP member without a name: the ZIP is damaged")
        if not _member_name_ok(info.filename):
            raise FormatError(name, info.filename, "an unsafe path inside the ZIP (absolute or with '..')")

    def read(info: zipfile.ZipInfo) -> bytes:
        if info.flag_bits & 0x1:
            raise FormatError(name, info.filename, "an encrypted ZIP member cannot be read")
        if info.file_size > MAX_MEMBER_BYTES or (
            info.file_size > 2**20 and info.file_size > MAX_RATIO * max(1, info.compress_size)
        ):
            raise FormatError(name, info.filename, "the ZIP member is too large or compressed suspiciously well")
        try:
            with archive.open(info) as f:
                content = f.read(info.file_size + 1)
        except _ZIP_ERRORS as e:
            message = f"the ZIP member is damaged and cannot be read: {_zip_reason(e)}"
            raise FormatError(name, info.filename, message) from e
        if len(content) != info.file_size:
            raise FormatError(name, info.filename, "the ZIP member's size does not match its header")
        return content

    coco = [i for i in infos if _COCO_MEMBER.search(i.filename)]
    xml = [i for i in infos if _XML_MEMBER.search(i.filename)]
    notes: list[str] = []
    if len(xml) > 1 or (not xml and len(coco) > 1):
        found = ", ".join(i.filename for i in (xml if len(xml) > 1 else coco))
        raise FormatError(name, "", f"the ZIP holds several annotation files ({found}); export one task or subset")
    if xml:
        if coco:
            notes.append(f"{xml[0].filename} is read (it has the layers); {coco[0].filename} is left alone")
        member = xml[0]
        result = read_cvat_xml(read(member), source=f"{name}:{member.filename}", catalog=catalog,
                               mapping=mapping, unmatched=unmatched)
    elif coco:
        member = coco[0]
        result = read_coco(read(member), source=f"{name}:{member.filename}", catalog=catalog,
                           mapping=mapping, unmatched=unmatched)
    else:
        scenes = [i for i in infos if "/" not in i.filename and i.filename.endswith(".json")]
        result = None
        for info in scenes:
            content = read(info)
            doc = parse_json(content, source=f"{name}:{info.filename}")
            if looks_like_scene_file(doc):
                result = _scene_result(content, f"{name}:{info.filename}", mapping)
                break
    if result is None:
        raise FormatError(name, "", "the ZIP holds no annotations/instances_*.json, annotations.xml or scene file")
    images = [i for i in infos if ("/images/" in "/" + i.filename) and i.filename.lower().endswith(PHOTO_SUFFIXES)]
    photos, members = _photos_for(result.scene_file, {i.filename: i for i in images}, read, notes)
    check_photo_sizes(result.scene_file, photos, source=name, names={k: f"{name}:{m}" for k, m in members.items()})
    return dataclasses.replace(result, photos=MappingProxyType(photos), file_notes=result.file_notes + tuple(notes))


def _zip_reason(error: BaseException) -> str:
    """The decompressor's or zipfile's words, prefixed by what kind of damage it is."""
    if isinstance(error, zlib.error):
        return f"its deflate stream is corrupt ({error})"
    if isinstance(error, lzma.LZMAError):
        return f"its LZMA stream is corrupt ({error})"
    if isinstance(error, (ValueError, struct.error, OverflowError, KeyError, IndexError)) and not isinstance(
            error, zipfile.BadZipFile):
        return f"its headers are damaged ({error})"
    return str(error) or type(error).__name__


def _photos_for(
    scene_file: SceneFile, members: Mapping[str, zipfile.ZipInfo], read: Any, notes: list[str]
) -> tuple[dict[str, bytes], dict[str, str]]:
    """The ZIP photos of the scene's images and the members they came from, both keyed by
    ``file_name`` (CVAT puts them in ``images/<subset>/``)."""
    photos: dict[str, bytes] = {}
    found: dict[str, str] = {}
    for run in scene_file.runs:
        wanted = run.image.file_name.lstrip("/")
        hit = [m for m in members if m == wanted or m.endswith("/" + wanted)]
        if hit:
            photos[run.image.file_name] = read(members[hit[0]])
            found[run.image.file_name] = hit[0]
    if members and len(photos) < len(scene_file.runs):
        notes.append(f"{len(scene_file.runs) - len(photos)} image(s) have no photo in the ZIP")
    return photos, found


def check_photo_sizes(
    scene_file: SceneFile, photos: Mapping[str, bytes], *, source: str, names: Mapping[str, str] | None = None
) -> None:
    """Refuse photos whose upright size (EXIF orientation applied) differs from what the file records.

    ``photos`` is keyed by image ``file_name`` (or just its base name); ``names`` (same keys)
    says where each photo came from, for the message about a photo that cannot be read.
    """
    for n, run in enumerate(scene_file.runs):
        im = run.image
        data = photos.get(im.file_name, photos.get(posixpath.basename(im.file_name)))
        if data is None:
            continue
        w, h = photo_size(data, name=(names or {}).get(im.file_name, im.file_name))
        if (w, h) != (im.width, im.height):
            hint = " (the same size turned: an EXIF orientation tag the file ignored?)" if (h, w) == (im.width, im.height) else ""
            raise FormatError(
                source, f"images[{n}] ({im.file_name})",
                f"the file records {im.width} x {im.height} pixels but the photo is {w} x {h} upright{hint}",
                [w, h],
            )


def match_photos(scene_file: SceneFile, named: Mapping[str, bytes], *, source: str) -> dict[str, bytes]:
    """Photos given by path (``--photo``) keyed by the image they belong to, matched by base name.

    A single photo for a single image is paired whatever its name; a photo matching no image is refused.
    """
    runs = filed_photos(scene_file)  # the trials' photos and the Vision photos
    if len(runs) == 1 and len(named) == 1:
        return {runs[0].image.file_name: next(iter(named.values()))}
    by_base = {posixpath.basename(run.image.file_name): run.image.file_name for run in runs}
    out = {}
    for path, data in named.items():
        base = posixpath.basename(path.replace("\\", "/"))
        if base not in by_base:
            known = ", ".join(sorted(by_base)[:5])
            raise FormatError(source, "", f"the photo {path} matches no image of the file (images: {known})", base)
        out[by_base[base]] = data
    return out


def load_mapping(data: bytes | str, *, source: str) -> dict[str, str | int]:
    """A mapping file: YAML (or JSON) ``label: catalog name or id`` lines (``ignore`` drops a label)."""
    try:
        doc = yaml.safe_load(data)
    except yaml.YAMLError as e:
        mark = getattr(e, "problem_mark", None)
        where = f"line {mark.line + 1}" if mark is not None else ""
        raise FormatError(source, where, "not valid YAML") from e
    if doc is None:
        return {}
    if not isinstance(doc, dict):
        raise FormatError(source, "", "a mapping file holds 'label: catalog object' lines", type(doc).__name__)
    bad = unencodable_text(doc)
    if bad is not None:
        where = bad[0].encode("utf-8", "backslashreplace").decode("utf-8")
        raise FormatError(source, where, f"text with an unpaired surrogate (\\u{ord(bad[1]):04x}) is not valid Unicode")
    out: dict[str, str | int] = {}
    for label, target in doc.items():
        if not isinstance(target, (str, int)) or isinstance(target, bool):
            raise FormatError(source, str(label), "must map to a catalog name, an id or 'ignore'", target)
        out[str(label)] = target
    return out


def parse_map_options(items: Sequence[str], *, option: str = "--map") -> dict[str, str]:
    """``LABEL=OBJECT`` options as a mapping (the last one for a label wins)."""
    out = {}
    for item in items:
        if unencodable_text(item) is not None:  # bytes that were not UTF-8 on the command line
            raise FormatError(option, "", "not valid text: the command line held bytes that are not UTF-8",
                              item.encode("utf-8", "backslashreplace").decode("utf-8"))
        label, sep, target = item.partition("=")
        if not sep or not label.strip() or not target.strip():
            raise FormatError(option, "", "expected LABEL=OBJECT (a catalog name, an id, or 'ignore')", item)
        out[label.strip()] = target.strip()
    return out
