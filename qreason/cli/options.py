"""Options several sub-commands share."""

from __future__ import annotations

import argparse
import math
import os
import sys
from typing import NoReturn

from qreason.defaults import MAX_EPISODES
from qreason.errors import InputError
from qreason.timelimit import TimeLimit

__all__ = ["add_trust", "add_time_limit", "time_limit", "check_episodes", "end_process"]


def add_trust(p: argparse.ArgumentParser) -> None:
    """Add ``--trust``: a description (or a run folder's copy of one) may name any code to run."""
    p.add_argument("--trust", action="store_true",
                   help="trust the domain description (or the run folder's copy of it): import and call the plant "
                   "factory or render it names even if no installed package registers it (entry point group "
                   "qreason.plants); without it such a description is refused")


def add_time_limit(p: argparse.ArgumentParser) -> None:
    """Add ``--time-limit S``: each grounding and solving call of the planner takes at most S seconds."""
    p.add_argument("--time-limit", type=float, default=None, metavar="S",
                   help="each grounding and each solving of the planner may take at most S seconds of wall-clock "
                   "time; past it the command ends with a one-line error and exit code 2 (default: no limit)")


def time_limit(args: argparse.Namespace) -> TimeLimit:
    """The :class:`TimeLimit` of ``--time-limit``: solving cancelled, a grounding past it ends the process.

    :raises InputError: a limit that is not a positive number of seconds.
    """
    seconds = getattr(args, "time_limit", None)
    if seconds is None:
        return TimeLimit()
    if not math.isfinite(seconds) or seconds <= 0:
        raise InputError(f"--time-limit must be a positive number of seconds, got {seconds:g}")
    command = args.command

    def stop(message: str) -> NoReturn:  # grounding cannot be interrupted: end the process, files as last written
        end_process(f"qreason {command}: error: {message}", 2)

    return TimeLimit(seconds, stop)


def end_process(line: str, code: int) -> NoReturn:
    """Print ``line`` on stderr and end the process at once with ``code`` (from a watchdog thread,
    while the main thread is stuck in C code); it ends even when stderr cannot be written."""
    try:
        sys.stderr.write(line + "\n")
        sys.stderr.flush()
    finally:
        os._exit(code)


def check_episodes(episodes: int, flag: str = "--episodes") -> None:
    """Refuse an episode count below 1 or above :data:`~qreason.defaults.MAX_EPISODES`, in one line."""
    if not 1 <= episodes <= MAX_EPISODES:
        raise InputError(f"{flag} must be from 1 to {MAX_EPISODES:,}, got {episodes}")
