"""A wall-clock limit on each grounding and each solving call of the planner (``--time-limit``).

Solving is stopped cleanly: clingo's asynchronous solve is cancelled when the limit passes and
:class:`TimeLimitExceeded` is raised. Grounding cannot be interrupted (clingo offers no way), but
it runs without Python's lock, so a watchdog thread sees the limit pass: it calls ``hard_stop``
with the one-line message (the command line prints it and ends the process with exit code 2,
leaving every file as the last atomic write left it); without ``hard_stop`` (library use) the
limit is logged when it passes and :class:`TimeLimitExceeded` raised once grounding returns.

>>> limit = TimeLimit(5.0)
>>> with limit.grounding("the situation"):
...     pass
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable, Generator, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any

from qreason.errors import QReasonError

__all__ = ["TimeLimit", "TimeLimitExceeded"]

log = logging.getLogger(__name__)


class TimeLimitExceeded(QReasonError):
    """Grounding or solving took longer than the time limit (exit code 2: the input is at fault)."""

    exit_code = 2


@dataclass(frozen=True)
class TimeLimit:
    """At most ``seconds`` of wall-clock time for each grounding and each solving call.

    :param seconds: the limit (``None``: none).
    :param hard_stop: called with the message when grounding passes the limit (it should end the
        process; the command line's prints the message and exits 2).
    """

    seconds: float | None = None
    hard_stop: Callable[[str], Any] | None = None

    def message(self, what: str) -> str:
        """The one-line error for ``what`` (``grounding the rules``, ``solving``) past the limit."""
        return (f"{what} took longer than the time limit of {self.seconds:g} s (--time-limit); a rule that never "
                "stops grounding, or a query too large: fix the rules or raise --time-limit")

    @contextmanager
    def grounding(self, what: str) -> Iterator[None]:
        """Guard a grounding call: past the limit, ``hard_stop`` (or an error once it returns)."""
        if self.seconds is None:
            yield
            return
        text = self.message(f"grounding {what}")

        def expired() -> None:
            if self.hard_stop is not None:
                self.hard_stop(text)
            else:  # the error is raised once grounding returns; say now that the limit passed
                log.error("%s", text)

        timer = threading.Timer(self.seconds, expired)
        timer.daemon = True
        start = time.monotonic()
        timer.start()
        try:
            yield
        finally:
            timer.cancel()
        if time.monotonic() - start > self.seconds:
            raise TimeLimitExceeded(text)

    def models(self, ctl: Any) -> Generator[Any, None, None]:
        """The models of ``ctl.solve(yield_=True)``, solving stopped when the limit passes.

        :param ctl: a grounded ``clingo.Control``.
        :raises TimeLimitExceeded: the next model did not come within the limit.
        """
        if self.seconds is None:
            with ctl.solve(yield_=True) as handle:
                yield from handle
            return
        end = time.monotonic() + self.seconds
        with ctl.solve(yield_=True, async_=True) as handle:
            while True:
                handle.resume()
                if not handle.wait(max(0.0, end - time.monotonic())):
                    handle.cancel()
                    raise TimeLimitExceeded(self.message("solving"))
                model = handle.model()
                if model is None:
                    return
                yield model
