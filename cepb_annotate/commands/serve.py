"""``cepb-annotate serve [INPUT]``: the browser app on one photo, scene file or CVAT export.

The work is kept in a session file (autosaved as soon as each edit is made);
serving the same input again continues where it stopped, undo history included.
Without INPUT the bundled sample photo opens as a fresh subset-1 trial to outline;
``--example`` opens the same photo already outlined (the ground truth). The server binds 127.0.0.1 unless
``--host`` says otherwise: anyone who can reach the port can edit.
"""

from __future__ import annotations

import argparse
import dataclasses
import signal
import sys
import threading
import time
from pathlib import Path
from types import FrameType
from typing import TYPE_CHECKING, Any

from cepb_annotate.session import autosave
from cepb_annotate.session.fairlock import FairRLock
from cepb_annotate.app.files import EXAMPLE_PHOTO, EXAMPLE_SCENE, DetailsMemory, looks_like_photo, photo_image
from cepb_annotate.core.catalog import Catalog, load_catalog
from cepb_annotate.commands._common import add_mapping_arguments, beside, mapping_from, read_file
from cepb_annotate.core.errors import FormatError
from cepb_annotate.formats.inputs import match_photos, read_input
from cepb_annotate.core.model import Run, SceneFile, filed_photos, read_subset
from cepb_annotate.formats.resources import sample

if TYPE_CHECKING:
    from cepb_annotate.app.shell import AnnotateApp
    from cepb_annotate.session.session import Session  # imported when serving: the app loads it

HELP = "Open the browser app: outline objects on the photo, order them by depth, record the run, score it."
SAMPLE_SUBSET = "1"
"""The subset of the sample photo opened without INPUT (nothing outlined yet)."""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("input", nargs="?", metavar="INPUT",
                        help="a photo, a scene file, a CVAT COCO/XML export or a CVAT ZIP (default: the bundled "
                             "sample photo, a subset-1 trial to outline)")
    parser.add_argument("--example", action="store_true",
                        help="open the bundled sample photo already outlined (instead of INPUT)")
    parser.add_argument("--subset", choices=["1", "2", "3", "4", "full"],
                        help="the Table II subset of the run(s) that do not say (lists that subset first)")
    parser.add_argument("--photo", action="append", default=[], metavar="PATH",
                        help="a photo of the file's images, when it is not beside the file (repeatable)")
    add_mapping_arguments(parser)
    parser.add_argument("--session", type=Path, metavar="FILE",
                        help="the session file to continue or create (default: one per input in "
                             "~/.local/state/cepb-annotate/)")
    parser.add_argument("--fresh", action="store_true",
                        help="start afresh from INPUT; an existing session file is renamed, never deleted")
    parser.add_argument("--host", default="127.0.0.1",
                        help="address to listen on (default 127.0.0.1: this computer only)")
    parser.add_argument("--port", type=int, default=8080, help="port (default 8080; the next free one if taken)")


def _bundled(name: str) -> Path:
    path = sample(name)
    if not path.exists():
        raise FormatError(str(path), "", "the bundled sample is missing from the installation")
    return path


def _input_path(args: argparse.Namespace) -> Path:
    """The file to open: INPUT, the outlined example (``--example``) or the sample photo."""
    if args.example:
        if args.input:
            raise FormatError(args.input, "", "give either INPUT or --example, not both")
        return _bundled(EXAMPLE_SCENE)
    return Path(args.input) if args.input else _bundled(EXAMPLE_PHOTO)


def _photos_beside(path: Path, scene_file: SceneFile, given: list[str]) -> dict[str, bytes]:
    """Photos for the file's images: the ``--photo`` files, else files of the same name
    beside the input (or in an ``images/`` folder there)."""
    if given:
        return match_photos(scene_file, {p: read_file(p) for p in given}, source=path.name)
    photos: dict[str, bytes] = {}
    for run in filed_photos(scene_file):  # the trials' photos and the Vision photos
        found = beside(path, run.image.file_name)
        if found is not None:
            photos[run.image.file_name] = found.read_bytes()
    return photos


def open_input(path: Path, catalog: Catalog, args: argparse.Namespace) -> tuple[SceneFile, dict[Any, bytes], tuple[str, ...]]:
    """The scene file, photos and import notes of an input file."""
    data = read_file(str(path))
    if looks_like_photo(data):
        image = photo_image(path.name, data, 1)
        return SceneFile(runs=(Run(image),)), {1: data}, ()
    result = read_input(data, name=path.name, catalog=catalog, mapping=mapping_from(args), unmatched="keep")
    photos: dict[Any, bytes] = dict(result.photos)
    for name, photo in _photos_beside(path, result.scene_file, args.photo).items():
        photos.setdefault(name, photo)
    notes = tuple(result.file_notes) + tuple(n for ns in result.notes.values() for n in ns)
    return result.scene_file, photos, notes


def _with_subset(scene_file: SceneFile, subset: str | None) -> SceneFile:
    if subset is None:
        return scene_file
    value = read_subset(subset)
    runs = tuple(r if r.subset is not None else dataclasses.replace(r, subset=value) for r in scene_file.runs)
    return dataclasses.replace(scene_file, runs=runs)


def open_session(args: argparse.Namespace, catalog: Catalog, details: DetailsMemory) -> tuple[Session, str]:
    """The session to serve, and one line saying where it came from."""
    from cepb_annotate.session.session import Session

    path = _input_path(args)
    session_path = args.session or autosave.default_session_path(path)
    if session_path.exists() and args.fresh:
        moved = autosave.set_aside(session_path)
        print(f"The earlier session was renamed to {moved}", file=sys.stderr)
    if session_path.exists():
        session = Session.restore(session_path, catalog=catalog, inputs=[path])
        return session, f"Continuing {session_path} (--fresh starts over from {path.name})"
    scene_file, photos, notes = open_input(path, catalog, args)
    subset = args.subset or (SAMPLE_SUBSET if not (args.input or args.example) else None)
    scene_file = details.fill(_with_subset(scene_file, subset))
    session = Session(scene_file, catalog=catalog, photos=photos, path=session_path, inputs=[path])
    for note in notes[:5]:
        print(f"note: {note}", file=sys.stderr)
    what = " (the sample photo, nothing outlined yet; --example opens it outlined)" if not (
        args.input or args.example) else ""
    return session, f"Opened {path.name}{what}; the work is saved in {session_path}"


def saving_problem_listener(app: AnnotateApp, session: Session) -> autosave.SaveListener:
    """What the autosaver tells: on stderr and at the top of the page."""

    def told(error: Exception | None) -> None:
        where = session.path or "the session file"
        if error is None:
            print(f"autosave works again: {where} is up to date", file=sys.stderr, flush=True)
            app.set_alert("autosave", None)
            return
        print(f"warning: autosave failed (retrying every half second): {error}", file=sys.stderr, flush=True)
        app.set_alert("autosave", f"Your work is NOT being saved to {where}: {error}. It is kept in this "
                                  "server and saving is retried; do not stop the server until this goes away.")

    return told


def run(args: argparse.Namespace) -> int:
    from cepb_annotate.app.shell import AnnotateApp, start_server

    catalog = load_catalog()
    details = DetailsMemory()
    session, where = open_session(args, catalog, details)
    lock = FairRLock()  # first come, first served: the autosave never waits behind a stream of edits
    saver = autosave.Autosaver(session, lock).start()
    server = start_server(args.host, args.port)
    app = None
    # SIGTERM (kill, a service manager, a closed terminal's shell) stops the server as
    # Ctrl-C does: typed text applied and a last save, not an exit halfway through an edit.
    main = threading.current_thread() is threading.main_thread()  # only there can a handler be set
    previous = signal.signal(signal.SIGTERM, _stop_like_ctrl_c) if main else None
    try:
        app = AnnotateApp(server, session, catalog=catalog, details=details, lock=lock)
        host = "127.0.0.1" if args.host in ("0.0.0.0", "::") else args.host
        print(where)
        if args.host not in ("127.0.0.1", "localhost", "::1"):  # said before the address, so it is read
            exposed = (f"listening on {args.host}: anyone who can reach port {server.get_port()} "
                       "can see and edit this session")
            print(f"warning: {exposed}", file=sys.stderr, flush=True)
            app.set_alert("host", exposed[0].upper() + exposed[1:] + ".")
        print(f"cepb-annotate is running: open http://{host}:{server.get_port()}/ (Ctrl-C stops it)", flush=True)
        saver.on_problem = saving_problem_listener(app, session)
        if saver.last_error is not None:  # failed before the app could show it
            saver.on_problem(saver.last_error)
        while True:
            time.sleep(1.0)
    except KeyboardInterrupt:
        print("Stopping...", file=sys.stderr)
    finally:
        # Apply text still being typed and stop taking events before the last save,
        # so that nothing changes the session after it.
        if app is not None:
            app.close()
        server.stop()
        saver.stop()
        if session.path is not None and not session.dirty:
            print(f"Saved {session.path}", file=sys.stderr)
        if main and previous is not None:
            signal.signal(signal.SIGTERM, previous)
    return 0


def _stop_like_ctrl_c(signum: int, frame: FrameType | None) -> None:
    raise KeyboardInterrupt
