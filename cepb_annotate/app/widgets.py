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
