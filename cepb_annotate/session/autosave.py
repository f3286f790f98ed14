"""Autosave: where the session file lives, writing it atomically, and the background saver.

* **Where.** :func:`default_session_path` puts the session file of an input file in
  the user's state folder, ``$XDG_STATE_HOME/cepb-annotate/`` (default
  ``~/.local/state/cepb-annotate/``), named ``<input stem>-<8 hex of its full path>.session.json``:
  never next to the input (a sample inside the installed package, a read-only share),
  and never the input itself (the write refuses that too). The photos are copied once
  into ``<session file without .json>.photos/`` beside it.
* **When.** :class:`Autosaver` looks at the session's version every :data:`POLL`
  seconds on a daemon thread (a read, no lock) and writes as soon as it changed: an
  edit is on disk one write after it was made (a tenth of a second on a long history,
  see :mod:`cepb_annotate.session.file`), and a burst of edits (a drag at 20 Hz) costs
  one write after another, never more than one at a time. A failed save is retried
  every ``interval`` seconds (0.5 by default). Under the app's lock the saver only
  takes the session's frozen values; encoding and writing happen outside it.
* **How.** Temp file + ``os.replace`` (:func:`cepb_annotate.formats.atomic.atomic_write`): a
  crash mid-write leaves the previous session file intact.
* **Restore.** :func:`read_session` reads it back; a file that cannot be read raises a
  :class:`~cepb_annotate.core.errors.FormatError` and is left as it is (:func:`set_aside`
  renames it out of the way if the app starts afresh). A missing photo does not stop
  the restore: the trial opens without it and its warnings say so.
"""

from __future__ import annotations

import dataclasses
import hashlib
import logging
import math
import os
import re
import threading
import time
from collections.abc import Callable, Mapping, Sequence
from contextlib import AbstractContextManager, nullcontext
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from cepb_annotate.core.errors import CepbError, FormatError
from cepb_annotate.core.model import filed_photos
from cepb_annotate.formats.atomic import atomic_write
from cepb_annotate.session import file as session_file
from cepb_annotate.session.history import HISTORY_LIMIT
from cepb_annotate.session.state import PHASES_HISTORY

if TYPE_CHECKING:
    from cepb_annotate.session.session import Session

log = logging.getLogger(__name__)

APP_DIR = "cepb-annotate"
POLL = 0.02
"""Seconds between two looks at the session's version (see the module docstring)."""
OTHER_TRIALS_HISTORY = 50
"""Undo steps written for trials other than the current one (the current trial: all)."""


def state_dir() -> Path:
    """``$XDG_STATE_HOME/cepb-annotate`` (default ``~/.local/state/cepb-annotate``)."""
    base = os.environ.get("XDG_STATE_HOME") or str(Path.home() / ".local" / "state")
    return Path(base) / APP_DIR


def default_session_path(source: str | os.PathLike[str] | None, *, folder: Path | None = None) -> Path:
    """The session file for an input file (or ``untitled`` when there is none)."""
    folder = folder or state_dir()
    if source is None:
        return folder / "untitled.session.json"
    full = str(Path(source).expanduser().resolve())
    stem = re.sub(r"[^A-Za-z0-9._-]+", "_", Path(source).name.split(".")[0])[:60] or "input"
    digest = hashlib.sha256(full.encode("utf-8")).hexdigest()[:8]
    return folder / f"{stem}-{digest}.session.json"


def photos_dir(path: Path) -> Path:
    """The folder beside a session file that holds its photos."""
    name = path.name[: -len(".json")] if path.name.endswith(".json") else path.name
    return path.with_name(name + ".photos")


def _photo_name(image_id: int, file_name: str) -> str:
    safe = re.sub(r"[^A-Za-z0-9._-]+", "_", Path(file_name).name)[-80:].lstrip(".") or "photo"
    return f"{image_id}-{safe}"


@dataclass(frozen=True)
class Captured:
    """The session's state at one version, and the photos it still has to copy."""

    state: session_file.SessionState
    photos: tuple[tuple[int, str, bytes], ...]
    version: int


class SessionWriter:
    """Writes one session's file and keeps its photos folder: which photo is in which
    file, and which photo bytes are already there (each photo is copied once)."""

    def __init__(
        self,
        path: Path,
        inputs: Sequence[Path | str] = (),
        *,
        photo_files: Mapping[int, str] | None = None,
        written: Mapping[int, bytes] | None = None,
    ) -> None:
        self.path = path
        self.inputs: tuple[Path, ...] = tuple(Path(p) for p in inputs)
        """Files the session file must never overwrite."""
        self.saved_version = -1
        """The session version the file on disk holds."""
        self._written: dict[int, bytes] = dict(written or {})  # image id -> the photo bytes already copied
        self._files: dict[int, str] = {k: v for k, v in (photo_files or {}).items() if k in self._written}
        self._cache = session_file.EncodeCache()  # what the last write encoded (one writer at a time)

    def forget_photos(self) -> None:
        """Another scene file was opened: its photos are copied afresh."""
        self._written.clear()
        self._files.clear()

    def capture(self, state: session_file.SessionState, photos: Mapping[int, bytes], version: int) -> Captured:
        """What to write for a session's :meth:`~cepb_annotate.session.session.Session.snapshot`
        (call under the app's lock: it only copies references). Trials other than the
        current one keep their newest :data:`OTHER_TRIALS_HISTORY` undo steps."""
        runs = state.scene_file.runs
        pending = []
        for run in filed_photos(state.scene_file):  # the trials' photos and the Vision photos
            data = photos.get(run.image.id)
            if data is not None and self._written.get(run.image.id) is not data:
                pending.append((run.image.id, _photo_name(run.image.id, run.image.file_name), data))
        for image_id, name, _ in pending:
            self._files[image_id] = name
        current = runs[state.current].image.id if runs else None
        ids = {r.image.id for r in filed_photos(state.scene_file)}
        histories = {}
        for image_id, (undo, redo) in state.histories.items():
            if image_id not in ids and not (undo or redo):
                continue
            cap = HISTORY_LIMIT if image_id in (current, PHASES_HISTORY) else OTHER_TRIALS_HISTORY
            histories[image_id] = (undo[-cap:], redo[-cap:])
        state = dataclasses.replace(state, photo_files=dict(self._files), histories=histories)
        return Captured(state, tuple(pending), version)

    def write(self, captured: Captured) -> Path:
        """Encode (outside the lock), copy new photos, then write the session file atomically."""
        data = session_file.encode_bytes(captured.state, self._cache)
        folder = photos_dir(self.path)
        for image_id, name, photo in captured.photos:
            atomic_write(folder / name, photo, inputs=self.inputs)
            self._written[image_id] = photo
        atomic_write(self.path, data, inputs=self.inputs)
        self.saved_version = max(self.saved_version, captured.version)
        return self.path


def read_session(path: Path) -> session_file.SessionState:
    """Read a session file and its photos; the file is never modified.

    Raises:
        FormatError: the file is missing, unreadable, or not a session file.
    """
    try:
        data = path.read_bytes()
    except OSError as e:
        raise FormatError(str(path), "", f"cannot read the session file ({e.strerror or e})") from None
    return session_file.decode(data, source=str(path))


def load_photos(path: Path, state: session_file.SessionState) -> tuple[dict[int, bytes], dict[int, str]]:
    """The photos of a restored session, and a note per photo that could not be read."""
    folder = photos_dir(path)
    photos, missing = {}, {}
    names = {r.image.id: r.image.file_name for r in filed_photos(state.scene_file)}
    for image_id, name in state.photo_files.items():
        try:
            photos[image_id] = (folder / name).read_bytes()
        except OSError:
            missing[image_id] = (
                f"photo {names.get(image_id, name)!r} is missing (looked for {folder / name}): "
                "open the photo again to see it; the outlines are kept"
            )
    return photos, missing


def set_aside(path: Path) -> Path:
    """Rename a session file out of the way (``<name>.bak-<time>``), never over an earlier one.

    For a file that cannot be read, or one that ``serve --fresh`` starts over from.
    Returns the new path.
    """
    stamp = time.strftime("%Y%m%dT%H%M%S")
    target = path.with_name(f"{path.name}.bak-{stamp}")
    n = 1
    while target.exists():
        n += 1
        target = path.with_name(f"{path.name}.bak-{stamp}-{n}")
    os.replace(path, target)
    return target


SaveListener = Callable[[Exception | None], None]
"""Told when saving starts failing (the error) and when it works again (None)."""


class Autosaver:
    """Writes a session's file as soon as it changed (see the module docstring).

    ``lock`` is the lock the app holds around session calls (None: no locking). The
    thread never dies of an error: a failed save (disk full, a folder made read-only,
    text no file can hold, or a bug) is kept in :attr:`last_error`, told to
    ``on_problem`` (the app shows it in the page, ``serve`` on stderr), and retried
    every ``interval`` while the session has unsaved changes; ``on_problem(None)`` says
    when a save works again.
    """

    def __init__(self, session: Session, lock: AbstractContextManager[object] | None = None,
                 interval: float = 0.5, *, on_problem: SaveListener | None = None) -> None:
        self.session = session
        self.lock: AbstractContextManager[object] = lock if lock is not None else nullcontext()
        self.interval = float(interval)
        self.on_problem = on_problem
        self.last_error: Exception | None = None
        self.saves = 0
        """How many times the file was written (for tests and the status line)."""
        self.failures = 0
        """How many saves failed (each was retried)."""
        self._stop = threading.Event()
        self._write_lock = threading.Lock()  # one writer at a time: the thread or a flush()
        self._thread: threading.Thread | None = None

    def start(self) -> Autosaver:
        if self._thread is None:
            self._stop.clear()
            self._thread = threading.Thread(target=self._loop, name="cepb-autosave", daemon=True)
            self._thread.start()
        return self

    @property
    def alive(self) -> bool:
        """Whether the background thread runs."""
        return self._thread is not None and self._thread.is_alive()

    def _loop(self) -> None:
        failed_at = -math.inf
        while not self._stop.wait(min(POLL, self.interval)):
            if self.session.writer is None or not self.session.dirty:  # reads only: no lock needed
                continue
            if self.last_error is not None and time.monotonic() - failed_at < self.interval:
                continue  # a failed save is retried every interval, not at every look
            try:
                self.flush()
            except Exception as e:  # flush() reports its own errors; this is the last guard
                log.exception("autosave: unexpected error (retrying)")
                self._failed(e)
            if self.last_error is not None:
                failed_at = time.monotonic()

    def flush(self) -> Path | None:
        """Write now if anything changed since the last write; returns the path written.

        Never raises for a failed save: the error is reported (see the class docstring)
        and None is returned; the next flush tries again."""
        with self._write_lock:
            try:
                with self.lock:
                    session, writer = self.session, self.session.writer
                    if writer is None or not session.dirty:
                        return None
                    captured = writer.capture(session.snapshot(), session.photos, session.version)
                path = writer.write(captured)
            except (CepbError, OSError, ValueError) as e:  # ValueError: text UTF-8 cannot hold
                self._failed(e)
                return None
            except Exception as e:  # a bug: logged with its traceback, shown, retried
                log.exception("autosave: unexpected error (retrying)")
                self._failed(e)
                return None
            was = self.last_error
            self.last_error = None
            self.saves += 1
            if was is not None and self.on_problem is not None:
                self.on_problem(None)
            return path

    def _failed(self, error: Exception) -> None:
        self.failures += 1
        changed = self.last_error is None or str(self.last_error) != str(error)
        self.last_error = error
        if changed and self.on_problem is not None:
            try:
                self.on_problem(error)
            except Exception:  # the listener's bug must not stop the saving
                log.exception("autosave: the problem listener failed")

    def stop(self) -> None:
        """Stop the thread after one last write."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join()
            self._thread = None
        self.flush()
