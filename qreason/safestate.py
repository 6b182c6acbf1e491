"""A safe file format for a learner's state: JSON for the structure, NPZ for the arrays, no pickle.

A state file is a NumPy ``.npz`` archive (a zip) with three kinds of members:

* ``format``: UTF-8 JSON bytes (a ``uint8`` array) of the header, e.g.
  ``{"format": "qreason-state", "version": 1, "kind": "checkpoint", "sha256": "..."}``;
* ``state``: UTF-8 JSON bytes of the structure (below);
* ``a0``, ``a1``, ...: the numeric and text arrays the structure refers to.

``np.load(path, allow_pickle=False)`` opens it; ``bytes(np.load(path)["state"]).decode()`` is the
structure. The ``sha256`` covers the structure and every array (name, dtype, shape and bytes),
so a damaged or edited file is refused instead of being half-loaded.

The structure is plain JSON, with tagged objects for what JSON has no word for:

==========================  ============================================================
``{"__tuple__": [...]}``    a tuple
``{"__set__": [...]}``      a set (``"__frozenset__"``: a frozenset)
``{"__items__": [[k, v]]}`` a dict whose keys are not all strings (or start with ``__``)
``{"__array__": "a3"}``     the array member ``a3``
``{"__np__": "<f8", "value": 1.5}``  a NumPy scalar of that dtype
``{"__float__": "nan"}``    a float JSON cannot hold (``nan``, ``inf``, ``-inf``)
``{"__rng__": {...}}``      a ``numpy.random.Generator`` (PCG64) with its bit generator's state
``{"__type__": "qreason.records.PlanRecord", "fields": {...}}``  an object of an allowed class
==========================  ============================================================

Loading never imports or calls anything a file names: an object's class must be in the
``allowed`` table the caller passes (class name to class), it is created with
``object.__new__(cls)`` (no constructor runs) and its attributes are set from ``fields``. Arrays of dtype ``object`` are
neither written nor read (``allow_pickle=False``). A class may name attributes that are caches
rebuilt from the rest in a ``__transient__`` tuple: they are not written (a loaded object finds
the class's default, or builds them again when it needs them).

>>> import io, numpy as np
>>> buf = io.BytesIO()
>>> save_state(buf, {"x": (1, 2.5), "a": np.arange(3)}, kind="example", allowed={})
>>> load_state(buf, kind="example", allowed={})["x"]
(1, 2.5)
"""

from __future__ import annotations

import hashlib
import io
import json
import math
import os
from collections.abc import Mapping
from pathlib import Path, PurePath
from typing import IO, Any

import numpy as np

from qreason.errors import InputError

__all__ = ["FORMAT", "VERSION", "save_state", "load_state", "encode", "decode", "class_name"]

FORMAT = "qreason-state"
VERSION = 1


def class_name(cls: type) -> str:
    """The name a class is known by in a state file: ``module.QualName``."""
    return f"{cls.__module__}.{cls.__qualname__}"


class _Encoder:
    def __init__(self, allowed: Mapping[str, type]) -> None:
        self.allowed = allowed
        self.arrays: dict[str, np.ndarray] = {}

    def __call__(self, obj: Any) -> Any:  # noqa: C901  (one branch per kind of value)
        t = type(obj)
        if obj is None or t is bool or t is str or t is int:
            return obj
        if t is float:
            return obj if math.isfinite(obj) else {"__float__": repr(obj)}
        if t is list:
            return [self(v) for v in obj]
        if t is tuple:
            return {"__tuple__": [self(v) for v in obj]}
        if t is set or t is frozenset:
            return {"__set__" if t is set else "__frozenset__": [self(v) for v in obj]}
        if t is dict:
            if all(type(k) is str and not k.startswith("__") for k in obj):
                return {k: self(v) for k, v in obj.items()}
            return {"__items__": [[self(k), self(v)] for k, v in obj.items()]}
        if isinstance(obj, np.ndarray):
            if obj.dtype.hasobject:
                raise TypeError("an array of Python objects cannot be saved safely")
            name = f"a{len(self.arrays)}"
            self.arrays[name] = obj
            return {"__array__": name}
        if isinstance(obj, np.generic):
            if obj.dtype.hasobject:
                raise TypeError("a NumPy object scalar cannot be saved safely")
            return {"__np__": obj.dtype.str, "value": self(obj.item())}
        if isinstance(obj, np.random.Generator):
            bitgen = obj.bit_generator
            if type(bitgen) is not np.random.PCG64:
                raise TypeError(f"only PCG64 generators are saved, not {type(bitgen).__name__}")
            return {"__rng__": self(bitgen.state)}
        if isinstance(obj, PurePath):
            return {"__path__": str(obj)}
        name = class_name(t)
        if self.allowed.get(name) is not t:
            raise TypeError(f"{name} is not in the table of classes a state file may hold")
        transient = getattr(t, "__transient__", ())  # caches rebuilt from the rest: not saved
        fields = {k: v for k, v in vars(obj).items() if k not in transient}
        return {"__type__": name, "fields": {k: self(v) for k, v in fields.items()}}


def encode(obj: Any, allowed: Mapping[str, type]) -> tuple[Any, dict[str, np.ndarray]]:
    """``(structure, arrays)``: ``obj`` as plain JSON data and the arrays it refers to.

    :raises TypeError: ``obj`` holds a value of a class not in ``allowed`` (a programming error).
    """
    encoder = _Encoder(allowed)
    return encoder(obj), encoder.arrays


class _Decoder:
    def __init__(self, allowed: Mapping[str, type], arrays: Mapping[str, np.ndarray]) -> None:
        self.allowed, self.arrays = allowed, arrays

    def __call__(self, data: Any) -> Any:  # noqa: C901
        if data is None or isinstance(data, (bool, int, float, str)):
            return data
        if isinstance(data, list):
            return [self(v) for v in data]
        if not isinstance(data, dict):
            raise ValueError(f"unexpected JSON value of type {type(data).__name__}")
        tags = [k for k in data if k.startswith("__")]
        if not tags:
            return {k: self(v) for k, v in data.items()}
        tag = tags[0]
        if tag == "__tuple__":
            return tuple(self(v) for v in data[tag])
        if tag == "__set__":
            return {self(v) for v in data[tag]}
        if tag == "__frozenset__":
            return frozenset(self(v) for v in data[tag])
        if tag == "__items__":
            return {self(k): self(v) for k, v in data[tag]}
        if tag == "__array__":
            return self.arrays[data[tag]]
        if tag == "__float__":
            text = data[tag]
            if text not in ("nan", "inf", "-inf"):
                raise ValueError(f"unexpected float {text!r}")
            return float(text)
        if tag == "__np__":
            dtype = np.dtype(data[tag])
            if dtype.hasobject:
                raise ValueError("a NumPy object scalar")
            return dtype.type(self(data["value"]))
        if tag == "__rng__":
            state = self(data[tag])
            if not isinstance(state, dict) or state.get("bit_generator") != "PCG64":
                raise ValueError("a random generator that is not PCG64")
            bitgen = np.random.PCG64()
            bitgen.state = state  # type: ignore[assignment]  # checked above; numpy validates the rest
            return np.random.Generator(bitgen)
        if tag == "__path__":
            return Path(str(data[tag]))
        if tag == "__type__":
            name = data[tag]
            cls = self.allowed.get(name)
            if cls is None:
                raise ValueError(f"it names the class {name!r}, which a state file may not hold")
            obj: Any = object.__new__(cls)
            fields = self(data["fields"])
            if not isinstance(fields, dict):
                raise ValueError(f"the fields of {name} are not a mapping")
            obj.__dict__.update(fields)
            return obj
        raise ValueError(f"unknown tag {tag!r}")


def decode(data: Any, arrays: Mapping[str, np.ndarray], allowed: Mapping[str, type]) -> Any:
    """The value :func:`encode` turned into ``data`` and ``arrays``.

    :raises ValueError: the data is not what :func:`encode` writes (a class not in ``allowed``,
        an unknown tag, a missing array).
    """
    return _Decoder(allowed, arrays)(data)


def _digest(state: bytes, arrays: Mapping[str, np.ndarray]) -> str:
    h = hashlib.sha256(state)
    for name in sorted(arrays, key=lambda n: (len(n), n)):
        a = np.ascontiguousarray(arrays[name])
        h.update(f"\0{name}\0{a.dtype.str}\0{a.shape}\0".encode())
        h.update(a.tobytes())
    return h.hexdigest()


def _bytes_array(text: str) -> np.ndarray:
    return np.frombuffer(text.encode("utf-8"), dtype=np.uint8)


def save_state(file: str | os.PathLike[str] | IO[bytes], obj: Any, *, kind: str,
               allowed: Mapping[str, type], meta: Mapping[str, Any] | None = None) -> None:
    """Write ``obj`` to ``file`` in the safe format (see the module docstring).

    :param kind: what the file holds (``checkpoint``, ``controller``); :func:`load_state` checks it.
    :param allowed: the classes ``obj`` may hold, by :func:`class_name`.
    :param meta: plain JSON data for the header (e.g. the qreason version that wrote it).
    """
    structure, arrays = encode(obj, allowed)
    state = json.dumps(structure, separators=(",", ":"), allow_nan=False)
    header = {"format": FORMAT, "version": VERSION, "kind": kind, **(meta or {}),
              "sha256": _digest(state.encode("utf-8"), arrays)}
    members = {"format": _bytes_array(json.dumps(header, allow_nan=False)), "state": _bytes_array(state), **arrays}
    if isinstance(file, (str, os.PathLike)):  # a handle: numpy would add ".npz" to a name without it
        with open(file, "wb") as fh:
            np.savez_compressed(fh, **members)  # type: ignore[arg-type]  # numpy's stub types **kwds as allow_pickle
        return
    np.savez_compressed(file, **members)  # type: ignore[arg-type]


def read_header(file: str | os.PathLike[str] | IO[bytes]) -> dict[str, Any]:
    """The header of a state file (format, version, kind, ...), without checking the rest.

    :raises InputError: not a state file.
    """
    try:
        with np.load(file, allow_pickle=False) as data:
            return _header(data)
    except Exception as exc:  # a file is data: refused in one line whatever it makes the readers raise
        raise InputError(f"{_name(file)} is not a qreason state file ({_reason(exc)})") from exc


def _header(data: Any) -> dict[str, Any]:
    if "format" not in data.files:
        raise ValueError("no format member")
    header = json.loads(bytes(data["format"]).decode("utf-8"))
    if not isinstance(header, dict) or header.get("format") != FORMAT:
        raise ValueError("the format member does not say qreason-state")
    return header


def load_state(file: str | os.PathLike[str] | IO[bytes], *, kind: str, allowed: Mapping[str, type]) -> Any:
    """Read what :func:`save_state` wrote; the one-line :class:`InputError` if it cannot be trusted.

    :raises InputError: not a state file, another kind, a version this qreason does not read,
        a checksum that does not match (damaged or edited), or content that is not a state.
    """
    name = _name(file)
    if isinstance(file, io.BytesIO):
        file.seek(0)
    try:
        with np.load(file, allow_pickle=False) as data:
            header = _header(data)
            if header.get("kind") != kind:
                raise InputError(f"{name} holds a {header.get('kind')!r}, not a {kind}; pass a {kind} file")
            version = header.get("version")
            if version != VERSION:
                raise InputError(f"{name} is format version {version!r}; this qreason reads version {VERSION} "
                                 "(install the qreason that wrote it, or train again)")
            state_bytes = bytes(data["state"])
            arrays = {n: data[n] for n in data.files if n not in ("format", "state")}
    except InputError:
        raise
    except Exception as exc:  # a file is data: whatever its bytes make numpy, zipfile or zlib raise, it is refused
        raise InputError(f"{name} is not a readable qreason state file ({_reason(exc)}); "
                         "it is damaged or not one") from exc
    if header.get("sha256") != _digest(state_bytes, arrays):
        raise InputError(f"{name} is damaged or was edited (its checksum does not match); use an intact copy")
    try:
        return decode(json.loads(state_bytes.decode("utf-8")), arrays, allowed)
    except Exception as exc:  # checksummed, so written by a qreason; still data, never a traceback
        raise InputError(f"{name} is not a qreason {kind} ({_reason(exc)})") from exc


def _name(file: Any) -> str:
    return str(file) if isinstance(file, (str, os.PathLike)) else "the state file"


def _reason(exc: BaseException) -> str:
    text = str(exc)
    if "pickle" in text:  # numpy's advice for a file that is no .npz archive: to unpickle it, which qreason never does
        return "not an .npz archive"
    return text.splitlines()[0] if text else type(exc).__name__
