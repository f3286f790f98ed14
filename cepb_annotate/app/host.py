"""What the app's parts need of the shell: the interface :class:`~cepb_annotate.app.shell.AnnotateApp`
gives the pointer events (:mod:`cepb_annotate.app.pointer`), the tabs (:mod:`cepb_annotate.app.tab`)
and the files (:mod:`cepb_annotate.app.files`).

The parts get the shell as an :class:`AppHost` and use nothing else of it, so a reader
(and the type checker) sees exactly what each part depends on.
"""

from __future__ import annotations

import threading
from collections.abc import Callable, Mapping
from contextlib import AbstractContextManager
from typing import TYPE_CHECKING, Any, Literal, Protocol, TypeVar

import viser

from cepb_annotate.app.draw import SceneDrawer
from cepb_annotate.core.catalog import Catalog
from cepb_annotate.session.session import Session

if TYPE_CHECKING:
    from cepb_annotate.app.assist import AssistMode
    from cepb_annotate.app.panels import Panels
    from cepb_annotate.app.pointer import Pointer
    from cepb_annotate.app.tab import Tab

E = TypeVar("E")
R = TypeVar("R")

NoteColor = Literal["blue", "yellow", "red", "green", "gray"]
"""The colours the app gives its notifications: news, a user mistake, a bug, done, quiet."""


class AppHost(Protocol):
    """The shell as its parts see it."""

    @property
    def server(self) -> viser.ViserServer: ...

    @property
    def session(self) -> Session: ...

    @property
    def catalog(self) -> Catalog: ...

    @property
    def lock(self) -> AbstractContextManager[object]:
        """Held around every session call."""

    @property
    def drawer(self) -> SceneDrawer:
        """The shared scene nodes."""

    @property
    def panels(self) -> Panels:
        """The shared widgets (a tab's own are placed among them)."""

    @property
    def pointer(self) -> Pointer:
        """The scene's click and drag events."""

    @property
    def choices(self) -> Mapping[str, int]:
        """The Object list's entries (label -> catalog id) for the current trial's subset."""

    def tab_of(self, client: viser.ClientHandle) -> Tab:
        """The tab of a client (made when first seen; lock held)."""
        ...

    def editing(self, client: viser.ClientHandle | None) -> AbstractContextManager[Session]:
        """The lock held, and the session's next calls those of ``client``'s tab."""
        ...

    @property
    def assist(self) -> AssistMode:
        """The Assist mode (its clicks come from the pointer)."""

    def guard(self, fn: Callable[[E], R], *, locked: bool = True) -> Callable[[E], R | None]:
        """``fn`` as a callback: under the lock, user errors shown, bugs logged and shown, then a redraw."""
        ...

    def notify(self, client: viser.ClientHandle | None, title: str, body: str, *, color: NoteColor = "blue",
               seconds: float | None = 8.0) -> None:
        """A notification for one tab (or every tab when ``client`` is None)."""

    def refresh(self, *, force: bool = False) -> None:
        """Show what changed since the last redraw (with the lock held)."""

    def schedule_scene(self) -> None:
        """Draw the scene soon."""

    def later(self, delay: float, fn: Callable[..., object], *args: object) -> threading.Timer | None:
        """Call ``fn(*args)`` after ``delay`` seconds under the lock, unless the app has closed by then."""
        ...

    def after_typing(self, field: str, event: viser.GuiEvent[Any], apply: Callable[[], object]) -> None:
        """Run ``apply`` (under the lock, as a guarded callback) once the typing in ``field`` pauses."""
