"""Editing a parsed JSON document at a path, for the mutation tables of the reader tests."""

from __future__ import annotations

from typing import Any, Sequence


def set_path(doc: Any, path: Sequence[Any], value: Any) -> Any:
    """Set ``doc[path[0]]...[path[-1]]`` to ``value`` (the class ``KeyError`` deletes it); returns ``doc``.

    Raises KeyError, IndexError or TypeError when the path does not exist.
    """
    target = doc
    for key in path[:-1]:
        target = target[key]
    if value is KeyError:
        del target[path[-1]]
    else:
        target[path[-1]] = value
    return doc
