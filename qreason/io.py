"""Atomic file output: write to a temporary name in the same folder, then rename.

A crash or an error never leaves a half-written output file behind.
"""

from __future__ import annotations

import contextlib
import json
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Any

from qreason.errors import InputError

if TYPE_CHECKING:
    import numpy as np

__all__ = [
    "atomic_path",
    "atomic_write_text",
    "atomic_write_json",
    "atomic_save_npz",
    "atomic_savefig",
    "check_image_path",
    "decode_utf8",
    "ensure_dir",
]


def decode_utf8(data: bytes, label: str, bom: bool = False) -> str:
    """``data`` as UTF-8 text, or the one-line :class:`InputError` naming ``label``'s line.

    :param bom: skip a leading byte-order mark (some editors write one).
    """
    try:
        return data.decode("utf-8-sig" if bom else "utf-8")
    except UnicodeDecodeError as exc:
        line = data[:exc.start].count(b"\n") + 1
        raise InputError(f"{label}:{line}: not UTF-8 text (byte 0x{data[exc.start]:02x}); save it as UTF-8") from exc


def ensure_dir(path: str | os.PathLike[str]) -> Path:
    """Create the folder ``path`` (and parents); raise ``InputError`` if it cannot be written."""

    folder = Path(path)
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"cannot create output folder {folder}: {exc.strerror}; choose another --out") from exc
    if not os.access(folder, os.W_OK):
        raise InputError(f"output folder {folder} is not writable; choose another --out")
    return folder


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike[str]) -> Iterator[Path]:
    """Yield a temporary path next to ``path``; on success rename it to ``path``, else delete it.

    The temporary name keeps the suffix of ``path`` so libraries that pick a format from the
    suffix (matplotlib, numpy) still do the right thing. A write the system refuses (a full disk,
    a read-only folder, a missing one) is an :class:`InputError` naming ``path``, the temporary
    file removed and ``path`` as it was.
    """
    target = Path(path)
    if target.exists() and not target.is_file():  # a rename would replace a device or fail on a folder
        raise InputError(f"cannot write {target}: it exists and is not a regular file; choose a file name")
    try:
        fd, tmp_name = tempfile.mkstemp(prefix=f".{target.stem}.", suffix=target.suffix, dir=target.parent)
    except OSError as exc:
        raise _unwritable(target, exc) from exc
    os.close(fd)
    tmp = Path(tmp_name)
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes 0600; give the file the usual permissions
    try:
        yield tmp
        os.replace(tmp, target)
    except BaseException as exc:
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()
        if isinstance(exc, OSError):
            raise _unwritable(target, exc) from exc
        raise


def _unwritable(target: Path, exc: OSError) -> InputError:
    reason = exc.strerror or str(exc)
    return InputError(f"cannot write {target}: {reason}; free space or choose another folder (the file is as it was)")


def atomic_write_text(path: str | os.PathLike[str], text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically."""
    with atomic_path(path) as tmp:
        tmp.write_text(text, encoding="utf-8")
    return Path(path)


def atomic_write_json(path: str | os.PathLike[str], data: Any) -> Path:
    """Write ``data`` as indented JSON to ``path`` atomically."""
    return atomic_write_text(path, json.dumps(data, indent=2, sort_keys=False) + "\n")


def atomic_save_npz(path: str | os.PathLike[str], **arrays: np.ndarray) -> Path:
    """Save named arrays to a compressed ``.npz`` atomically."""
    import numpy as np

    with atomic_path(path) as tmp, open(tmp, "wb") as fh:
        np.savez_compressed(fh, **arrays)  # type: ignore[arg-type]  # numpy's stub types **kwds as allow_pickle
    return Path(path)


def check_image_path(path: str | os.PathLike[str]) -> None:
    """Refuse, before any work, a figure path whose suffix matplotlib cannot write (none, ``.txt``).

    :raises InputError: naming the suffixes it can write.
    """
    from matplotlib.backend_bases import FigureCanvasBase

    suffix = Path(path).suffix.lower().lstrip(".")
    formats = FigureCanvasBase.get_supported_filetypes()
    if suffix not in formats:
        shown = ", ".join(f".{f}" for f in sorted(formats))
        raise InputError(f"cannot draw to {path}: {'no suffix' if not suffix else f'.{suffix} is no image format'}; "
                         f"end the name with one of {shown} (e.g. plans.png)")


def atomic_savefig(fig: Any, path: str | os.PathLike[str], **kwargs: Any) -> Path:
    """Save a matplotlib figure to ``path`` atomically (format from the suffix).

    :raises InputError: a suffix matplotlib cannot write (none, ``.txt``), before anything is written.
    """
    check_image_path(path)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, **kwargs)
    return Path(path)
