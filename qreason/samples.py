"""Numerical samples with named columns, their files, random schedules, and samples from positions.

A :class:`Samples` is a set of equally long, finite, 1-D float columns (``F``, ``theta``,
``theta_dot``, ``theta_ddot``, ...). It is validated on construction: a NaN or infinite value,
columns of different lengths or a column that is not 1-D raise :class:`~qreason.errors.InputError`;
asking for an unknown name, or for a constant column where variation is needed, does too.

Files: CSV (one header line of names, then one row per sample) and NPZ (one array per column),
both written atomically.

Experimentation (the paper's episodes, :mod:`qreason.experiment`): from the start state, random
forces held for random durations (:func:`random_schedule`, 20-500 ms on the cart-pole). Of
every observed position ``q`` (:func:`samples_from_positions`) speed and acceleration are
differenced::

    v_k = wrap(q_k - q_{k-1}) / dt          (mean speed over step k-1, k = 1..T)
    a_k = (v_{k+1} - v_k) / dt              (acceleration about t_k, k = 1..T-1)

and each ``a_k`` is paired with the mid-step state ``(q_k, (v_k + v_{k+1}) / 2)`` and the
averaged force ``(F_{k-1} + F_k) / 2``: ``a_k`` mixes both forces, so pairing it with ``F_k``
alone would fake the acceleration at every force switch. Samples whose speeds touch the
environment's speed limit are dropped, since the saturation fakes the acceleration.
"""

from __future__ import annotations

import csv
import logging
import math
import os
import weakref
import zipfile
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from qreason.defaults import EXPERIMENT_HOLD_S
from qreason.errors import InputError
from qreason.io import atomic_path, atomic_save_npz

__all__ = [
    "Samples",
    "wrap_float",
    "random_schedule",
    "samples_from_positions",
    "below_speed_limit",
    "wrap",
]

_log = logging.getLogger(__name__)

#: Speeds at or above this fraction of the environment's speed limit count as touching the clip.
CLIP_FRACTION = 0.97


def wrap(values: np.ndarray | float, period: float) -> np.ndarray:
    """Wrap values into ``(-period/2, period/2]``.

    :param values: the values (any shape).
    :param period: the period (``2 pi`` for an angle in radians).
    """
    half = 0.5 * period
    return half - np.mod(half - np.asarray(values, dtype=float), period)


def wrap_float(value: float, period: float) -> float:
    """:func:`wrap` of one float, in plain Python (the per-control-step path, without numpy's overhead)."""
    half = 0.5 * period
    return half - (half - value) % period


@dataclass(frozen=True)
class Samples:
    """Named, equally long, finite float columns.

    :param columns: name -> values; each is converted to a 1-D ``float`` array.
    :raises InputError: no columns, a name that is not a non-empty string, a column that is not
        1-D, columns of different lengths, or NaN / infinite values (the message names the
        columns and the first bad row).
    """

    columns: dict[str, np.ndarray]
    __transient__ = ("_buffer",)  # the room to grow (:meth:`concat`): not part of a saved state

    def __getstate__(self) -> dict[str, object]:
        """The state pickled (a process pool, ``copy``): the columns, not the room to grow."""
        return {k: v for k, v in self.__dict__.items() if k not in self.__transient__}

    def __post_init__(self) -> None:
        if not isinstance(self.columns, dict) or not self.columns:
            raise InputError("samples need at least one named column")
        converted: dict[str, np.ndarray] = {}
        length = None
        for name, values in self.columns.items():
            if not isinstance(name, str) or not name.strip() or "," in name:
                raise InputError(f"column name {name!r} must be a non-empty string without commas")
            try:
                arr = np.asarray(values, dtype=float)
            except (TypeError, ValueError) as exc:
                raise InputError(f"column {name!r} is not numeric: {exc}") from exc
            if arr.ndim != 1:
                raise InputError(f"column {name!r} must be 1-D, got shape {arr.shape}")
            if length is None:
                length = arr.size
            elif arr.size != length:
                raise InputError(f"column {name!r} has {arr.size} values, the others have {length}")
            converted[name] = arr
        bad = ~np.all(np.isfinite(np.column_stack(list(converted.values()))), axis=1) if length else []
        if np.any(bad):
            rows = np.flatnonzero(bad)
            cols = [n for n, a in converted.items() if not np.all(np.isfinite(a))]
            raise InputError(
                f"{rows.size} sample row(s) hold NaN or infinite values (first: row {rows[0]}, "
                f"columns {', '.join(cols)}); remove or repair those rows"
            )
        object.__setattr__(self, "columns", converted)

    # -- access ------------------------------------------------------------------------------
    @property
    def names(self) -> tuple[str, ...]:
        """The column names, in order."""
        return tuple(self.columns)

    def __len__(self) -> int:
        return next(iter(self.columns.values())).size

    def __contains__(self, name: object) -> bool:
        return name in self.columns

    def __getitem__(self, name: str) -> np.ndarray:
        """The column ``name``; an unknown name raises :class:`InputError` listing the known ones."""
        try:
            return self.columns[name]
        except KeyError:
            raise InputError(f"unknown column {name!r}; the samples have {', '.join(self.names)}") from None

    def require(self, names: Iterable[str], varying: bool = True) -> None:
        """Check that every name is a column and, with ``varying``, that none is constant.

        :param names: the column names needed.
        :param varying: also reject constant columns (nothing can be learned from them).
        :raises InputError: naming the unknown or constant column.
        """
        for name in names:
            col = self[name]
            if varying and (col.size < 2 or np.ptp(col) == 0.0):
                value = col[0] if col.size else "empty"
                raise InputError(f"column {name!r} is constant ({value}); it must vary")

    def matrix(self, names: Sequence[str]) -> np.ndarray:
        """The columns ``names`` stacked as an ``(n, len(names))`` array."""
        return np.column_stack([self[n] for n in names]) if names else np.empty((len(self), 0))

    def take(self, index: np.ndarray) -> Samples:
        """The samples at ``index`` (integer indices or a boolean mask)."""
        return Samples({n: c[index] for n, c in self.columns.items()})

    def concat(self, other: Samples) -> Samples:
        """These samples followed by ``other`` (the same column names, in any order).

        Amortised in the new samples: the result's columns are views into a buffer with room to
        grow, and joining more samples to the latest result of a chain of joins writes them into
        that room (the earlier results keep their own, shorter views, unchanged). Both parts were
        checked when they were made, so the join is not checked again.
        """
        if set(other.names) != set(self.names):
            raise InputError(
                f"cannot join samples with columns {', '.join(self.names)} and {', '.join(other.names)}"
            )
        n, m = len(self), len(other)
        buffer = self.__dict__.get("_buffer")
        if buffer is None or buffer.owner() is not self:  # not the latest of its chain: a buffer of its own
            buffer = _Buffer(self.columns, n)
        buffer.append(other.columns, m)
        joined = object.__new__(Samples)
        object.__setattr__(joined, "columns", {name: col[: n + m] for name, col in buffer.columns.items()})
        object.__setattr__(joined, "_buffer", buffer)
        buffer.owner = weakref.ref(joined)
        return joined

    # -- files -------------------------------------------------------------------------------
    def save(self, path: str | os.PathLike[str]) -> Path:
        """Write the samples atomically; the format (``.csv`` or ``.npz``) comes from the suffix."""
        p = Path(path)
        suffix = p.suffix.lower()
        if suffix == ".npz":
            return atomic_save_npz(p, **self.columns)
        if suffix == ".csv":
            data = self.matrix(self.names)
            with atomic_path(p) as tmp, open(tmp, "w", encoding="utf-8", newline="") as fh:
                fh.write(",".join(self.names) + "\n")
                np.savetxt(fh, data, delimiter=",", fmt="%.17g")
            return p
        raise InputError(f"cannot write samples to {p.name!r}: use a .csv or .npz file")

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> Samples:
        """Read a ``.csv`` (header of names) or ``.npz`` file of samples.

        :raises InputError: a missing file, another file type, or malformed content.
        """
        p = Path(path)
        suffix = p.suffix.lower()
        if suffix not in (".csv", ".npz"):
            got = suffix or "without a suffix"
            raise InputError(f"samples file {p.name!r} must be .csv or .npz, not {got}")
        if not p.is_file():
            raise InputError(f"samples file {p} not found")
        return _load_npz(p) if suffix == ".npz" else _load_csv(p)


class _Buffer:
    """Columns with room to grow (:meth:`Samples.concat`): ``length`` rows are filled; ``owner`` is the
    samples whose columns end at ``length`` (the only ones that may write past it)."""

    def __init__(self, columns: dict[str, np.ndarray], length: int) -> None:
        self.length = length
        self.owner: Callable[[], object] = lambda: None
        capacity = max(2 * length, 1024)
        self.columns = {}
        for name, col in columns.items():
            grown = np.empty(capacity)
            grown[:length] = col[:length]
            self.columns[name] = grown

    def append(self, columns: dict[str, np.ndarray], rows: int) -> None:
        """Write ``rows`` more rows after the filled ones, growing the room (doubled) when it is short."""
        need = self.length + rows
        for name, col in self.columns.items():
            if need > col.size:
                grown = np.empty(max(2 * col.size, need))
                grown[: self.length] = col[: self.length]
                self.columns[name] = col = grown
            col[self.length:need] = columns[name]
        self.length = need


def _load_npz(path: Path) -> Samples:
    try:
        with np.load(path, allow_pickle=False) as data:
            columns = {name: np.asarray(data[name]) for name in data.files}
    except (OSError, ValueError, zipfile.BadZipFile, EOFError) as exc:
        raise InputError(f"samples file {path} is not a valid .npz archive: {exc}") from exc
    if not columns:
        raise InputError(f"samples file {path} holds no arrays")
    return Samples(columns)


def _load_csv(path: Path) -> Samples:
    try:
        with open(path, encoding="utf-8-sig", newline="") as fh:  # -sig: a byte-order mark is no part of a name
            reader = csv.reader(fh)
            try:
                rows = list(reader)
            except csv.Error as exc:  # e.g. a field over the csv module's 128 KiB limit
                raise InputError(f"samples file {path}, line {reader.line_num}: {exc}") from exc
    except UnicodeDecodeError as exc:
        raise InputError(f"samples file {path} is not a UTF-8 text CSV file") from exc
    rows = [r for r in rows if r and any(cell.strip() for cell in r)]
    if not rows:
        raise InputError(f"samples file {path} is empty; it needs a header line of column names")
    header = [h.strip() for h in rows[0]]
    if len(set(header)) != len(header):
        raise InputError(f"samples file {path}: duplicate column names in the header {header}")
    if not all(header):
        raise InputError(f"samples file {path}: column {header.index('') + 1} of the header has no name")
    if len(rows) == 1:
        raise InputError(f"samples file {path} has a header ({', '.join(header)}) but no rows of samples")
    values = np.empty((len(rows) - 1, len(header)))
    for i, row in enumerate(rows[1:], start=2):
        if len(row) != len(header):
            raise InputError(
                f"samples file {path}, line {i}: {len(row)} values, the header has {len(header)}"
            )
        try:
            values[i - 2] = [float(cell) if cell.strip() else math.nan for cell in row]
        except ValueError as exc:
            raise InputError(f"samples file {path}, line {i}: not a number ({exc})") from exc
    return Samples({name: values[:, j] for j, name in enumerate(header)})


def random_schedule(
    rng: np.random.Generator,
    episodes: int,
    steps: int,
    dt_s: float,
    force_limit_n: float,
    hold_s: tuple[float, float] = EXPERIMENT_HOLD_S,
) -> tuple[np.ndarray, np.ndarray]:
    """Random forces held for random durations: the experimentation episodes.

    Each segment draws a force uniformly from ``[-force_limit_n, force_limit_n]`` and a hold
    duration uniformly from ``hold_s``, rounded to whole periods (at least one).

    :param rng: the source of every random choice.
    :param episodes: the number of episodes ``E``.
    :param steps: the steps per episode ``T``.
    :param dt_s: the control period.
    :param force_limit_n: the force limit.
    :param hold_s: the shortest and longest hold duration.
    :returns: forces ``(E, T)`` and segment ids ``(E, T)`` (unique over all episodes).
    """
    if episodes < 1 or steps < 2:
        raise InputError(f"need at least 1 episode of at least 2 steps, got {episodes} x {steps}")
    lo_s, hi_s = hold_s
    if not (0 < lo_s <= hi_s):
        raise InputError(f"hold durations must satisfy 0 < low <= high, got {hold_s}")
    forces = np.empty((episodes, steps))
    segments = np.empty((episodes, steps), dtype=np.int64)
    seg = 0
    for e in range(episodes):
        t = 0
        while t < steps:
            hold = max(1, int(round(rng.uniform(lo_s, hi_s) / dt_s)))
            forces[e, t : t + hold] = rng.uniform(-force_limit_n, force_limit_n)
            segments[e, t : t + hold] = seg
            seg += 1
            t += hold
    return forces, segments


def samples_from_positions(
    positions: np.ndarray,
    forces: np.ndarray,
    dt_s: float,
    period: float | None = None,
    speed_limit: float | None = None,
    segments: np.ndarray | None = None,
    action_name: str = "u",
    position_name: str = "q",
    velocity_name: str | None = None,
    acceleration_name: str | None = None,
    velocities: np.ndarray | None = None,
) -> Samples:
    """Samples ``(action, q, q_dot, q_ddot)`` of one episode from its observed positions.

    :param positions: ``q_0 .. q_T`` (``T + 1`` values).
    :param forces: ``F_0 .. F_{T-1}``; ``F_k`` acts over ``[t_k, t_{k+1}]``.
    :param dt_s: the control period.
    :param period: the period of a circular position, ``None`` if linear.
    :param speed_limit: samples with a speed at or above :data:`CLIP_FRACTION` of it are dropped.
    :param segments: the segment id of each force (kept as a ``segment`` column).
    :param action_name: name of the action column.
    :param position_name: name of the position column.
    :param velocity_name: name of the velocity column (default: the position's name + ``_dot``).
    :param acceleration_name: name of the acceleration column (default: the position's + ``_ddot``).
    :param velocities: ``v_0 .. v_T``, the velocities as estimated (:mod:`qreason.estimator`): the
        velocity column is ``v_k`` and the acceleration ``(v_{k+1} - v_{k-1}) / (2 dt)``, differenced
        once instead of the positions twice (``None``: both from the positions).
    :returns: up to ``T - 1`` samples, with a ``step`` column (the index ``k``) besides the four,
        and a ``segment`` column when segments are given.
    """
    q = np.asarray(positions, dtype=float)
    f = np.asarray(forces, dtype=float)
    if q.ndim != 1 or f.shape != (q.size - 1,) or f.size < 2:
        raise InputError(f"need T + 1 positions for T >= 2 forces, got {q.shape} and {f.shape}")
    dq = np.diff(q)
    if period is not None:
        dq = wrap(dq, period)
    v = dq / dt_s  # v[k-1] = v_k, k = 1..T
    a = np.diff(v) / dt_s  # a[k-1] = a_k, k = 1..T-1
    k = np.arange(1, q.size - 1)
    if velocities is not None:
        w = np.asarray(velocities, dtype=float)
        if w.shape != q.shape:
            raise InputError(f"need one velocity per position, got {w.shape} and {q.shape}")
        speed, a = w[k], (w[k + 1] - w[k - 1]) / (2 * dt_s)
    else:
        speed = 0.5 * (v[k - 1] + v[k])
    columns = {
        action_name: 0.5 * (f[k - 1] + f[k]),
        position_name: q[k],
        velocity_name or f"{position_name}_dot": speed,
        acceleration_name or f"{position_name}_ddot": a,
        "step": k.astype(float),
    }
    if segments is not None:
        columns["segment"] = np.asarray(segments, dtype=float)[k]
    keep = below_speed_limit(q, dt_s, period, speed_limit)
    return Samples({n: c[keep] for n, c in columns.items()})


def below_speed_limit(positions: np.ndarray, dt_s: float, period: float | None = None,
                      speed_limit: float | None = None) -> np.ndarray:
    """Which of the ``T - 1`` samples of :func:`samples_from_positions` keep clear of the speed limit.

    A sample ``k`` (``1..T-1``) is dropped when either speed it is differenced from, ``v_k`` or
    ``v_{k+1}``, reaches :data:`CLIP_FRACTION` of ``speed_limit`` (the saturation fakes the
    acceleration). Several chains of one episode share their samples' steps, so a sample is kept
    only where every chain keeps it.

    :param positions: ``q_0 .. q_T``.
    :param dt_s: the control period.
    :param period: the period of a circular position, ``None`` if linear.
    :param speed_limit: the speed the plant saturates at (``None``: keep every sample).
    """
    q = np.asarray(positions, dtype=float)
    if speed_limit is None:
        return np.ones(max(q.size - 2, 0), dtype=bool)
    dq = np.diff(q)
    if period is not None:
        dq = wrap(dq, period)
    v = np.abs(dq / dt_s)
    return np.maximum(v[:-1], v[1:]) < CLIP_FRACTION * speed_limit
