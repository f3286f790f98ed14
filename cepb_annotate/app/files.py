"""The app's files: uploads in, downloads out, and the remembered submission details.

Uploads arrive as bytes (viser holds the whole file in memory, with no limit of its own):
:class:`~cepb_annotate.app.uploads.UploadLimit` drops one past :data:`MAX_UPLOAD_BYTES` while it
arrives, and the size is checked again here; a photo is recognised by its
content and starts a new trial, anything else goes to :func:`cepb_annotate.formats.inputs.read_input`.
Parsing runs outside the app's lock (a large ZIP must not freeze the other tabs); only
applying the result to the session takes it. Long work shows a notification with a spinner.
"""

from __future__ import annotations

import dataclasses
import json
import logging
import os
from collections.abc import Collection, Mapping
from pathlib import Path
from typing import Any

import viser

from cepb_annotate.app.host import AppHost
from cepb_annotate.core.errors import CepbError, FormatError
from cepb_annotate.core.catalog import Catalog
from cepb_annotate.core.model import SUBMISSION_FIELDS, Image, Run, SceneFile, Subset, SubmissionDetails, read_subset, seconds
from cepb_annotate.formats import coco, cvat_xml, inputs, scene_file
from cepb_annotate.formats.atomic import atomic_write
from cepb_annotate.formats.images import photo_size
from cepb_annotate.formats.resources import sample
from cepb_annotate.formats.shapes import ImportResult
from cepb_annotate.session.session import Session
from cepb_annotate.submission import bundle
from cepb_annotate.view import text

Event = viser.GuiEvent[Any]
"""A panel event (only its ``client`` is read: the tab to answer)."""

log = logging.getLogger(__name__)

EXAMPLE_SCENE = "subset1_scene.json"
"""The bundled outlined example: the sample photo's ground truth (its photo lies beside it)."""
EXAMPLE_PHOTO = "subset1_scene.jpg"
"""The bundled sample photo (a subset-1 trial)."""

MAX_UPLOAD_BYTES = 200 * 1024 * 1024
"""The largest upload accepted (a CVAT ZIP with a few trials' photos is far below)."""

_PHOTO_MAGIC = (b"\xff\xd8\xff", b"\x89PNG\r\n\x1a\n", b"II*\x00", b"MM\x00*", b"BM", b"RIFF")


def looks_like_photo(data: bytes) -> bool:
    """JPEG, PNG, TIFF, BMP or WebP, judged by the first bytes (never by the name)."""
    if data.startswith(b"RIFF"):
        return data[8:12] == b"WEBP"
    return data.startswith(_PHOTO_MAGIC)


def _tab(event: Event) -> viser.ClientHandle:
    """The tab an event came from (a button press or an upload always has one)."""
    if event.client is None:
        raise CepbError("this needs a browser tab to answer to")
    return event.client


def upload_too_large(name: str, size: int, limit: int | None = None) -> FormatError:
    """The refusal of an upload past the size limit (while it arrives, or once held)."""
    limit = MAX_UPLOAD_BYTES if limit is None else limit
    return FormatError(name, "", f"the upload is {size / 2**20:.0f} MB, more than the limit of {limit / 2**20:.0f} MB; "
                                 "nothing was read")


def check_upload(name: str, data: bytes) -> None:
    if len(data) > MAX_UPLOAD_BYTES:
        raise upload_too_large(name, len(data))
    if not data:
        raise FormatError(name, "", "the upload is empty")


def parse_seconds(text: str) -> float | None:
    """The elapsed-time field: empty means not recorded; otherwise a duration (seconds >= 0,
    typed as :func:`~cepb_annotate.core.model.seconds` reads it: ``95``, ``95 s``, ``1:35``)."""
    text = text.strip()
    return seconds(text, "the elapsed time", error=CepbError) if text else None


def photo_image(name: str, data: bytes, image_id: int, *, taken: Collection[str] = ()) -> Image:
    """The scene file's record of an uploaded photo (its upright size; pixel limit checked).

    A file name already used by another trial (phones call every upload ``image.jpg``)
    gets a number, ``image-2.jpg``: the bundle keeps each trial's photo under its name.
    """
    width, height = photo_size(data, name=name)
    file_name = Path(name).name or "photo.jpg"
    stem, suffix = Path(file_name).stem, Path(file_name).suffix
    n = 1
    while file_name in taken:
        n += 1
        file_name = f"{stem}-{n}{suffix}"
    return Image(id=image_id, file_name=file_name, width=width, height=height)


def _next_image_id(session: Session) -> int:
    return max((r.image.id for r in session.scene_file.runs), default=0) + 1


def _waiting_for(session: Session, name: str, width: int, height: int) -> Run | None:
    """The trial an uploaded photo belongs to: one without its photo, of the same file
    name, else the current trial when it has no photo and the same size (None: neither)."""
    base = Path(name).name
    runs = [r for r in session.scene_file.runs if session.photo(r.image.id) is None]
    for run in runs:
        if Path(run.image.file_name).name == base:
            if (run.image.width, run.image.height) != (width, height):
                raise FormatError(name, "", f"the photo is {width} x {height} px, but trial "
                                            f"{run.image.file_name!r} records {run.image.width} x {run.image.height}")
            return run
    if session.scene_file.runs:
        current = session.run
        if current in runs and (current.image.width, current.image.height) == (width, height):
            return current
    return None


def add_trial_photo(app: AppHost, event: Event, uploaded: viser.UploadedFile) -> None:
    """A photo upload: the missing photo of a trial (same file name, or the current trial's
    size), otherwise a new, empty trial with the current trial's subset."""
    check_upload(uploaded.name, uploaded.content)
    if not looks_like_photo(uploaded.content):
        raise FormatError(uploaded.name, "", "not a photo (JPEG, PNG, TIFF, BMP or WebP); "
                                             "use 'Open photo, scene file or CVAT export' for annotation files")
    width, height = photo_size(uploaded.content, name=uploaded.name)
    with app.editing(event.client) as s:
        waiting = _waiting_for(s, uploaded.name, width, height)
        if waiting is not None:
            s.set_photo(waiting.image.id, uploaded.content)
            app.refresh()
            title, body = "Photo added", f"to trial {waiting.image.file_name} ({width} x {height} px)"
        else:
            subset = s.run.subset if s.scene_file.runs else None
            image = photo_image(uploaded.name, uploaded.content, _next_image_id(s),
                                taken={r.image.file_name for r in s.scene_file.runs})
            s.add_run(image, uploaded.content)
            if subset is not None:
                s.set_subset(subset)
            app.refresh()
            title, body = "New trial", f"{image.file_name} ({width} x {height} px)"
    app.notify(event.client, title, body, seconds=5)


def open_upload(app: AppHost, event: Event, uploaded: viser.UploadedFile) -> None:
    """Any upload: a photo starts a trial; a scene file, CVAT COCO/XML or ZIP adds its trials."""
    name, data = uploaded.name, uploaded.content
    check_upload(name, data)
    if looks_like_photo(data):
        add_trial_photo(app, event, uploaded)
        return
    note = _tab(event).add_notification("Reading " + name, "", loading=True, with_close_button=False)
    try:
        result = inputs.read_input(data, name=name, catalog=app.catalog, unmatched="keep")
        with app.editing(event.client) as s:
            placeholder = untouched_placeholder(s)
            fallback = s.scene_file.runs[placeholder].subset if placeholder is not None else None
            result, subsets = with_subsets(result, app.catalog, fallback)
            # A photo already open under the same file name is the imported trial's photo too.
            loaded = {r.image.file_name: photo for r in s.scene_file.runs if (photo := s.photo(r.image.id))}
            first = s.import_result(result, {**loaded, **result.photos})
            if placeholder is not None:
                s.remove_run(placeholder)  # undoable, from the trial shown: Z brings it back
                first -= 1
            app.refresh()
            runs = s.scene_file.runs[first:]
        objects = sum(len(r.instances) for r in runs)
        note.title = f"Opened {name}"
        note.body = f"{len(runs)} trial(s), {objects} object(s); " + "; ".join(subsets) + (
            f"; {len(result.file_notes)} note(s) in the warnings" if result.file_notes else "") + (
            "; the empty starting trial was replaced" if placeholder is not None else "")
        note.loading = False
        note.with_close_button = True
        note.auto_close_seconds = 8.0
    except BaseException:
        note.remove()
        raise


def untouched_placeholder(session: Session) -> int | None:
    """The index of the session's only trial when nobody has worked on it yet (nothing
    outlined or recorded, no undo history): an import then takes its place."""
    runs = session.scene_file.runs
    if len(runs) != 1 or session.can_undo or session.can_redo:
        return None
    run = runs[0]
    untouched = (not run.instances and run.outcomes is None and run.elapsed_s is None and run.stage is None
                 and run.sequence is None)
    return 0 if untouched else None


def with_subsets(result: ImportResult, catalog: Catalog, fallback: Subset | None) -> tuple[ImportResult, list[str]]:
    """The import with each trial's unset subset inferred: the one subset all its catalog
    objects belong to, else ``fallback`` (the subset of the trial the import replaces);
    and, per trial, a line saying where its subset came from."""
    runs, said = [], []
    for run in result.scene_file.runs:
        name = run.image.file_name
        if run.subset is not None:
            runs.append(run)
            said.append(f"{name}: subset {run.subset}")
            continue
        found = {k for i in run.instances if i.catalog_id is not None and (k := catalog.subset_of(i.catalog_id))}
        subset: Subset | None
        if len(found) == 1:
            subset = read_subset(found.pop())
            said.append(f"{name}: subset {subset}, from its objects")
        elif fallback is not None:
            subset = fallback
            said.append(f"{name}: subset {subset}, as the trial it replaced")
        else:
            subset = None
            said.append(f"{name}: subset not set, choose it in the Run tab")
        runs.append(dataclasses.replace(run, subset=subset))
    scene = dataclasses.replace(result.scene_file, runs=tuple(runs))
    return dataclasses.replace(result, scene_file=scene), said


def open_example(app: AppHost, event: Event) -> None:
    """Add the bundled outlined example as a trial (and switch to it): a look at a finished annotation."""
    scene, photo = sample(EXAMPLE_SCENE), sample(EXAMPLE_PHOTO)
    if not scene.exists():
        raise FormatError(str(scene), "", "the bundled example is missing from the installation")
    photos = {EXAMPLE_PHOTO: photo.read_bytes()} if photo.exists() else {}
    result = inputs.read_input(scene.read_bytes(), name=EXAMPLE_SCENE, catalog=app.catalog, unmatched="keep")
    with app.editing(event.client):
        first = app.session.import_result(result, photos)
        app.refresh()
        run = app.session.scene_file.runs[first]
    app.notify(event.client, "Outlined example added",
               f"trial {first + 1}: {len(run.instances)} objects outlined; switch trials in the Run tab", seconds=8)


def download(app: AppHost, event: Event, kind: str) -> None:
    """Send one file to the tab that asked: the scene file, CVAT COCO, CVAT XML or a bundle."""
    tab = _tab(event)
    with app.lock:
        s = app.session
        scene = s.scene_file
        photos = {r.image.file_name: photo for r in scene.runs if (photo := s.photo(r.image.id))}
    stem = Path(scene.runs[0].image.file_name).stem if scene.runs else "scene"
    if kind == "scene":
        name, data = f"{stem}.scene.json", scene_file.scene_file_to_bytes(scene)
    elif kind == "coco":
        name, data = "instances_default.json", coco.coco_bytes(scene)
    elif kind == "xml":
        name, data = "annotations.xml", cvat_xml.cvat_xml_bytes(scene)
    elif kind in ("bundle", "draft"):
        note = tab.add_notification("Building the submission bundle", "", loading=True, with_close_button=False)
        try:
            data = bundle.build_bundle(scene, photos, app.catalog, draft=kind == "draft")
        except bundle.IncompleteSubmission as e:
            needs = text.bundle_needs([(m.field, m.description) for m in e.missing])
            app.notify(tab, "Bundle not ready", "Still needed: " + "; ".join(needs)
                       + ". Or download the draft bundle.", color="yellow", seconds=15)
            return
        finally:
            note.remove()
        name = f"{stem}-submission{'-draft' if kind == 'draft' else ''}.zip"
    else:
        raise ValueError(f"unknown download {kind!r}")
    tab.send_file_download(name, data, save_immediately=True)


class DetailsMemory:
    """The submission details, remembered between sessions in ``details.json``.

    The file lives in ``$XDG_CONFIG_HOME/cepb-annotate/`` (default ``~/.config``); a
    damaged file is ignored (and rewritten on the next change), never fatal.
    """

    def __init__(self, path: Path | None = None) -> None:
        if path is None:
            base = os.environ.get("XDG_CONFIG_HOME") or str(Path.home() / ".config")
            path = Path(base) / "cepb-annotate" / "details.json"
        self.path = path

    def load(self) -> dict[str, Any]:
        try:
            data = json.loads(self.path.read_text(encoding="utf-8"))
        except (OSError, ValueError):
            return {}
        if not isinstance(data, dict):
            return {}
        return {k: v for k, v in data.items() if k in SUBMISSION_FIELDS and isinstance(v, (str, int, float))}

    def fill(self, scene_file: SceneFile) -> SceneFile:
        """The scene file with remembered details in its empty fields (none is overwritten)."""
        values = dict(scene_file.details.values)
        for key, value in self.load().items():
            if values.get(key) in (None, ""):
                values[key] = value
        return dataclasses.replace(scene_file, details=SubmissionDetails(values))

    def remember(self, details: SubmissionDetails) -> None:
        values: Mapping[str, Any] = {k: v for k, v in details.values.items() if v not in (None, "")}
        try:
            atomic_write(self.path, (json.dumps(dict(values), indent=2, sort_keys=True) + "\n").encode("utf-8"))
        except (OSError, CepbError) as e:
            # Remembering is a convenience (the scene file keeps the details): say so, go on.
            log.warning("could not remember the submission details in %s: %s", self.path, e)


def parse_seconds_or_none(text: str) -> float | None:
    """:func:`parse_seconds`, with None for text that is not (yet) a valid time."""
    try:
        return parse_seconds(text)
    except CepbError:
        return None
