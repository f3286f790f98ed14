"""Small helpers for viser widgets, shared by the app's panels."""

from __future__ import annotations

from typing import TypeVar

import viser

T = TypeVar("T")


def set_value(widget: viser.GuiInputHandle[T], value: T) -> None:
    """Show a value in a widget. viser 1.1.1 declares the ``value`` setter apart from its
    getter, so the type checker takes the property for read-only: this is the one place
    that assigns it."""
    widget.value = value  # type: ignore[misc]


def set_options(dropdown: viser.GuiDropdownHandle[str], options: tuple[str, ...]) -> None:
    """Assign a dropdown's options only when they differ (viser resends them otherwise)."""
    if tuple(dropdown.options) != tuple(options):
        dropdown.options = options


class ShownText:
    """Text fields written back only when what they show changed since the last write.

    A field is rewritten when its value or the thing it shows (its ``owner``: the trial,
    the attempt, the phase) changed, never on every redraw: rewriting a field while the
    user types into it would eat what is on its way."""

    def __init__(self) -> None:
        self._shown: dict[str, tuple[object, str]] = {}

    def put(self, key: str, handle: viser.GuiTextHandle, value: str, owner: object) -> None:
        if self._shown.get(key) != (owner, value):
            self._shown[key] = (owner, value)
            if handle.value != value:
                set_value(handle, value)
