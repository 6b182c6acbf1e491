"""The ``qreason`` command line: argument parsing and printing only; the work is in the library.

Each sub-command lives in its own module of this package with a ``register(subparsers)``
function that adds its parser and sets ``func`` to the function that runs it. Errors meant for
the user (:class:`qreason.errors.QReasonError`) are printed as one line on stderr with the
error's exit code; no traceback reaches the terminal.
"""

from __future__ import annotations

import argparse
import contextlib
import logging
import sys
from collections.abc import Iterator, Sequence
from typing import NoReturn

from qreason.errors import QReasonError

__all__ = ["main", "build_parser", "OneLineParser"]

# Sub-command modules, in the order ``qreason --help`` lists them.
_COMMANDS = ("train", "explain", "export", "evaluate", "bench", "sim", "induce", "plan", "bound", "domains", "rules")


class OneLineParser(argparse.ArgumentParser):
    """An argument parser whose usage errors are one line (the problem and where help is), exit 2."""

    def error(self, message: str) -> NoReturn:
        """Print ``PROG: error: MESSAGE (see PROG --help)`` on stderr and exit 2."""
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


class _Version(argparse.Action):
    """``--version``: the installed version, looked up only when asked (importlib.metadata is slow)."""

    def __call__(self, parser: argparse.ArgumentParser, namespace: argparse.Namespace, values: object,
                 option_string: str | None = None) -> None:
        from qreason.version import __version__

        sys.stdout.write(f"qreason {__version__}\n")
        parser.exit(0)


def build_parser() -> argparse.ArgumentParser:
    """The top-level parser with every sub-command registered."""
    import importlib

    parser = OneLineParser(
        prog="qreason",
        description="Learn explainable control policies by qualitative induction, ASP planning "
        "and reactive execution.",
    )
    parser.add_argument("--version", action=_Version, nargs=0, help="show the version and exit")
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
    try:
        parser = build_parser()
        args = parser.parse_args(argv)
    except KeyboardInterrupt:  # while the modules load
        print("qreason: interrupted", file=sys.stderr)
        return 130
    logging.basicConfig(level=getattr(logging, args.log.upper()), format="%(levelname)s %(name)s: %(message)s")
    if not getattr(args, "func", None):
        parser.print_help()
        return 0
    if sys.stdout is None:  # started with stdout closed (``qreason domains >&-``): the output would be lost
        print(f"qreason {args.command}: error: stdout is closed; run it with stdout open (e.g. > FILE)",
              file=sys.stderr)
        return 2
    try:
        with _interrupt_watchdog(args.command):
            code = int(args.func(args) or 0)
            sys.stdout.flush()  # a full device fails here, inside, not at exit
            return code
    except QReasonError as exc:
        print(f"qreason {args.command}: error: {exc}", file=sys.stderr)
        return exc.exit_code
    except KeyboardInterrupt:
        print(f"qreason {args.command}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # the reader went away (``qreason explain RUN | head``): stop quietly
        _drop_stdout()
        return 141
    except OSError as exc:
        if exc.filename is not None:  # a file the command read or wrote outside the atomic writers
            print(f"qreason {args.command}: error: {exc.filename}: {exc.strerror}", file=sys.stderr)
            return 2
        _drop_stdout()  # stdout itself (a full device): what is still buffered cannot be written either
        print(f"qreason {args.command}: error: cannot write the output: {exc.strerror or exc}", file=sys.stderr)
        return 2


def _drop_stdout() -> None:
    """Point stdout at /dev/null so that the interpreter's last flush finds nothing to fail on."""
    import os

    os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())


@contextlib.contextmanager
def _interrupt_watchdog(command: str, grace_s: float = 5.0) -> Iterator[None]:
    """End the process on Ctrl-C if the main thread cannot: it may sit in C code that never returns
    to Python (clingo grounding a rule that never stops, CasADi swallowing the interrupt).

    Python's own signal handler writes each signal to a wakeup pipe even then; a thread reading it
    gives the main thread ``grace_s`` to turn the interrupt into its usual one-line exit 130, and
    otherwise prints that line and ends the process (files are as their last atomic write left them).
    """
    import os
    import signal
    import threading

    from qreason.cli.options import end_process  # here, not in the thread: the main thread may hold the import lock

    if threading.current_thread() is not threading.main_thread():
        yield
        return
    read_fd, write_fd = os.pipe()
    os.set_blocking(write_fd, False)
    try:
        previous = signal.set_wakeup_fd(write_fd, warn_on_full_buffer=False)
    except ValueError:  # not the main interpreter
        os.close(read_fd)
        os.close(write_fd)
        yield
        return
    done = threading.Event()

    def watch() -> None:
        while True:
            got = os.read(read_fd, 64)
            if not got or 0 in got or done.is_set():
                return
            if signal.SIGINT in got and not done.wait(grace_s):
                end_process(f"qreason {command}: interrupted", 130)

    watcher = threading.Thread(target=watch, name="qreason-interrupt", daemon=True)
    watcher.start()
    try:
        yield
    finally:
        done.set()
        signal.set_wakeup_fd(previous)
        os.write(write_fd, b"\0")  # wakes the watcher: it ends
        watcher.join(1.0)
        os.close(read_fd)
        os.close(write_fd)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
