"""The ``cepb-annotate`` command line.

Each subcommand lives in :mod:`cepb_annotate.commands` as a module with ``HELP``,
``add_arguments(parser)`` and ``run(args) -> int``. This module only builds the parser
and turns user errors into one line on stderr and exit code 2, never a traceback.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from typing import Sequence

from cepb_annotate import __version__
from cepb_annotate.core.errors import CepbError

SUBCOMMANDS = ("serve", "score", "check", "order", "vision", "convert", "export", "synth", "study", "assist")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="cepb-annotate",
        description="Annotate the starting photo of a CEPB clutter trial and score the run.",
    )
    parser.add_argument("--version", action="version", version=f"cepb-annotate {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in SUBCOMMANDS:
        module = importlib.import_module(f"cepb_annotate.commands.{name}")
        p = sub.add_parser(name, help=module.HELP, description=module.HELP)
        module.add_arguments(p)
        p.set_defaults(_run=module.run)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    try:
        parser = build_parser()
        args = parser.parse_args(argv)
    except KeyboardInterrupt:  # Ctrl-C while the commands load
        print("cepb-annotate: interrupted", file=sys.stderr)
        return 130
    if not getattr(args, "_run", None):
        parser.print_help()
        return 2
    try:
        return int(args._run(args) or 0)
    except CepbError as e:
        print(f"cepb-annotate {args.command}: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"cepb-annotate {args.command}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        return 0


if __name__ == "__main__":
    raise SystemExit(main())
