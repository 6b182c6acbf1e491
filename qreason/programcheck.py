"""Program files and texts checked before clingo is given them: it must never abort on one.

clingo's Python message callback decodes each message as UTF-8; a message holding part of a
multi-byte character (a lexer error at a non-ASCII character) or a file that is not UTF-8 makes
it raise inside a call that must not raise, and the process aborts ("PANIC: exception in nothrow
scope"). So every file (and every file it includes) is read as UTF-8 first, and a text with
non-ASCII characters is parsed once with them replaced, to report clingo's own lexer error in one
line. A ``#script`` block is refused whatever clingo was built with: a facts or rules file is data.

>>> lex_check("p(1).", "<block>")
"""

from __future__ import annotations

import re
from pathlib import Path

import clingo

from qreason.errors import InputError
from qreason.io import decode_utf8

__all__ = ["check_program_file", "lex_check"]


_INCLUDE = re.compile(r'#include\s*(?:"([^"]*)"|<([^>]*)>)\s*\.')
_SCRIPT = re.compile(r'^[^%"\n]*#script\b', re.MULTILINE)


def check_program_file(path: Path, seen: set[Path] | None = None) -> None:
    """:func:`lex_check` a program file and every file it ``#include`` s (relative to it), once each."""
    seen = set() if seen is None else seen
    real = path.resolve()
    if real in seen:
        return
    seen.add(real)
    text = decode_utf8(path.read_bytes(), str(path))
    lex_check(text, str(path))
    for quoted, angled in _INCLUDE.findall(text):
        included = Path(quoted or angled)
        candidate = included if included.is_absolute() else path.parent / included
        if candidate.is_file():
            check_program_file(candidate, seen)


def lex_check(text: str, label: str) -> None:
    """Refuse a program whose non-ASCII characters clingo's lexer would reject, with clingo's message.

    clingo reports a lexer error at a non-ASCII character with a message holding part of its
    UTF-8 bytes, which its Python message callback cannot decode: the process aborts ("PANIC").
    Outside strings and comments a non-ASCII character is always a lexer error, so the text is
    parsed first with each such character replaced by a backtick (also a lexer error, at the same
    line and column); only a text that parses that way is given to clingo as it is.
    """
    script = _SCRIPT.search(text)
    if script is not None:  # refused whatever clingo was built with: a program file is data, never code
        line = text[:script.start()].count("\n") + 1
        raise InputError(f"{label}:{line}: a #script block; scripts in facts and rules are never run: remove it")
    if text.isascii():
        return
    messages: list[str] = []
    probe = clingo.Control(["--warn=none"], logger=lambda _code, msg: messages.append(msg))
    blanked = _INCLUDE.sub(lambda m: " " * len(m.group(0)), text)  # the probe opens no file (they are checked)
    try:
        probe.add("base", [], "".join(c if c.isascii() else "`" for c in blanked))
    except RuntimeError as exc:
        lines = [m.strip().replace("<block>", label, 1) for msg in messages for m in msg.splitlines() if "error" in m]
        first = (lines[0] if lines else str(exc)).replace("unexpected `", "unexpected non-ASCII character")
        raise InputError(f"cannot load the program: {first}") from exc
