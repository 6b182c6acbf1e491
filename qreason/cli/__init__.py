"""The ``qreason`` command line: argument parsing and printing only; the work is in the library.

Each sub-command lives in its own module of this package with a ``register(subparsers)``
function that adds its parser and sets ``func`` to the function that runs it. Errors meant for
the user (:class:`qreason.errors.QReasonError`) are printed as one line on stderr with the
error's exit code; no traceback reaches the terminal.
"""

from __future__ import annotations

import argparse
import logging
import sys
from collections.abc import Sequence
from typing import NoReturn

from qreason import __version__
from qreason.errors import QReasonError

__all__ = ["main", "build_parser", "OneLineParser"]

# Sub-command modules, in the order ``qreason --help`` lists them.
_COMMANDS = ("train", "explain", "export", "evaluate", "bench", "sim", "induce", "plan", "bound", "domains", "rules")


class OneLineParser(argparse.ArgumentParser):
    """An argument parser whose usage errors are one line (the problem and where help is), exit 2."""

    def error(self, message: str) -> NoReturn:
        """Print ``PROG: error: MESSAGE (see PROG --help)`` on stderr and exit 2."""
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    """The top-level parser with every sub-command registered."""
    import importlib

    parser = OneLineParser(
        prog="qreason",
        description="Learn explainable control policies by qualitative induction, ASP planning "
        "and reactive execution.",
    )
    parser.add_argument("--version", action="version", version=f"qreason {__version__}")
    parser.add_argument(
        "--log",
        choices=["error", "warning", "info", "debug"],
        default="warning",
        help="logging level of the library (default: warning)",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in _COMMANDS:
        importlib.import_module(f"qreason.cli.{name}").register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the CLI; returns the exit status (0 success, 2 bad input, 3 no plan)."""
    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(level=getattr(logging, args.log.upper()), format="%(levelname)s %(name)s: %(message)s")
    if not getattr(args, "func", None):
        parser.print_help()
        return 0
    try:
        return int(args.func(args) or 0)
    except QReasonError as exc:
        print(f"qreason {args.command}: error: {exc}", file=sys.stderr)
        return exc.exit_code
    except KeyboardInterrupt:
        print(f"qreason {args.command}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # the reader went away (``qreason explain RUN | head``): stop quietly
        import os

        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
