"""The files that go with a scene file: its photos and depth images, found beside it.

One rule for the commands and the app: an image's file is looked for as the scene file
writes its name (relative to the scene file), by its base name beside the scene file,
then in an ``images/`` folder there. A photo's depth image goes by ``<stem>_depth.png``
(as ``cepb-annotate synth`` and the RealSense tools write it), ``<stem>-depth.png``, or
``<x>-depth.png`` for a ``<x>-color.png`` photo.
"""

from __future__ import annotations

from pathlib import Path


def beside(scene: Path, file_name: str) -> Path | None:
    """The file an image of a scene file names, where it is looked for; None when none is a file."""
    name = Path(file_name)
    for candidate in (scene.parent / name, scene.parent / name.name, scene.parent / "images" / name.name):
        if candidate.is_file():
            return candidate
    return None


def depth_names(file_name: str) -> list[str]:
    """The names a photo's depth image goes by, in the photo's folder.

    >>> depth_names("images/trial.jpg")
    ['images/trial_depth.png', 'images/trial-depth.png']
    >>> depth_names("000001-color.png")[-1]
    '000001-depth.png'
    """
    path = Path(file_name)
    stem = path.stem
    names = [f"{stem}_depth.png", f"{stem}-depth.png"]
    for tag in ("-color", "_color", "-rgb", "_rgb"):
        if stem.endswith(tag):
            names.append(f"{stem[: -len(tag)]}{tag[0]}depth.png")
    return [str(path.with_name(n)) for n in names]


def depth_beside(scene: Path, file_name: str, photo: Path | None = None) -> Path | None:
    """A photo's depth image: beside the photo's own file (when known), else where the
    scene file's images are looked for; None when there is none."""
    for name in depth_names(file_name):
        if photo is not None and (photo.parent / Path(name).name).is_file():
            return photo.parent / Path(name).name
        found = beside(scene, name)
        if found is not None:
            return found
    return None
