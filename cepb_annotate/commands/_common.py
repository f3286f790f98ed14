"""What the commands share: reading the user's files, writing their outputs, the label mapping.

Every command reads and writes through these, so a missing input or an unwritable
output is reported the same way (one located line, exit code 2), and ``check``,
``convert``, ``score`` and ``serve`` take the same ``--map`` and ``--map-file`` options.
Only regular files are read (a FIFO would block forever) or replaced (``-o /dev/full``
would replace the device), and a report is written whole or not at all (:func:`emit`).
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Iterable
from pathlib import Path

from cepb_annotate.core.errors import ExportError
from cepb_annotate.formats.atomic import atomic_write, read_regular_file
from cepb_annotate.formats.companions import beside, depth_beside, depth_names

__all__ = ["add_mapping_arguments", "beside", "depth_beside", "depth_names", "emit", "mapping_from", "read_file",
           "write_file"]
from cepb_annotate.formats.inputs import load_mapping, parse_map_options


def add_mapping_arguments(parser: argparse._ActionsContainer) -> None:  # a parser or an argument group
    """The label-mapping options (``check``, ``convert``, ``score``, ``serve``)."""
    parser.add_argument("--map", action="append", default=[], metavar="LABEL=OBJECT",
                        help="map a file label to a catalog name or id, or to 'ignore' (repeatable)")
    parser.add_argument("--map-file", metavar="FILE", help="a YAML file of 'label: catalog name or id' lines")


def read_file(path: str) -> bytes:
    """A user's input file as bytes; a missing or unreadable file, or one that is no regular
    file (a FIFO, a device, a folder), is a user error."""
    return read_regular_file(path)


def emit(text: str) -> None:
    """Write a whole report at once (never half of one): text the terminal's encoding cannot
    show (a file name of undecodable bytes) is written escaped, never a traceback."""
    try:
        sys.stdout.write(text)
    except UnicodeEncodeError:
        encoding = sys.stdout.encoding or "utf-8"
        sys.stdout.write(text.encode(encoding, "backslashreplace").decode(encoding))


def write_file(path: str | os.PathLike[str], data: bytes, *, inputs: Iterable[str | os.PathLike[str]] = ()) -> Path:
    """:func:`~cepb_annotate.formats.atomic.atomic_write` for a command's output: an unwritable place
    (a folder, a missing or read-only directory) is a user error, not a traceback."""
    try:
        return atomic_write(path, data, inputs=inputs)
    except OSError as e:
        raise ExportError(f"{path}: cannot be written: {e.strerror or e}") from e


def mapping_from(args: argparse.Namespace) -> dict[str, str | int]:
    """The mapping file's entries, then the ``--map`` options over them."""
    mapping: dict[str, str | int] = {}
    if args.map_file:
        mapping.update(load_mapping(read_file(args.map_file), source=args.map_file))
    mapping.update(parse_map_options(args.map))
    return mapping
