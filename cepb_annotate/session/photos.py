"""The trials' photos and notes, by image id: what a session shows beside the scene file.

The photos are bytes as they were opened (never decoded here). A note is a line the
trial's warnings show: what an import said about the trial, or that its photo could not
be found when a session file was restored.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

from cepb_annotate.core.model import SceneFile, filed_photos


class TrialPhotos:
    """Photos, import notes and missing-photo notes of the trials, keyed by image id."""

    def __init__(self, photos: Mapping[int, bytes] | None = None) -> None:
        self.by_id: dict[int, bytes] = dict(photos or {})
        self.notes: dict[int, tuple[str, ...]] = {}
        """Per image id, what an import said about the trial."""
        self.missing: dict[int, str] = {}
        """Per image id, the note that the trial's photo could not be read on restore."""

    def get(self, image_id: int) -> bytes | None:
        return self.by_id.get(image_id)

    def put(self, image_id: int, data: bytes) -> None:
        """Give a trial its photo (it is then no longer missing)."""
        self.by_id[image_id] = data
        self.missing.pop(image_id, None)

    def notes_of(self, image_id: int) -> tuple[str, ...]:
        """The trial's import notes, then the missing-photo note."""
        missing = self.missing.get(image_id)
        return (*self.notes.get(image_id, ()), *((missing,) if missing is not None else ()))

    def all_notes(self) -> dict[int, tuple[str, ...]]:
        return {k: self.notes_of(k) for k in set(self.notes) | set(self.missing)}


def photos_by_id(scene_file: SceneFile, photos: Mapping[int, bytes] | Mapping[str, bytes]) -> dict[int, bytes]:
    """Photos keyed by image id, from a mapping keyed by image id or by file name."""
    keyed: dict[int | str, bytes] = dict(photos.items())
    out: dict[int, bytes] = {}
    for run in filed_photos(scene_file):  # the trials' photos and the Vision photos
        image = run.image
        data = keyed.get(image.id)
        if data is None:
            data = keyed.get(image.file_name)
        if data is None:
            data = keyed.get(Path(image.file_name).name)
        if data is not None:
            out[image.id] = data
    return out
