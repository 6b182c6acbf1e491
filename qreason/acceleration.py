"""The reachable-acceleration field: what acceleration the control can produce, where.

For a derivative chain ``position' = velocity, velocity' = acceleration`` driven by a control
``u`` in ``[u_low, u_high]``, the field holds, per bin of the position, a least-squares line
``acceleration ~ b0 + b1 u`` fitted on the observed samples. It answers "how hard can I push the
position in direction ``d`` from here?": ``max over u of d (b0 + b1 u)``, which is negative where
gravity (or any drift) beats the control. This is the paper's goal-state deceleration regression
applied everywhere; the largest acceleration ever seen is *not* available everywhere (on a
torque-limited pendulum it is mostly gravity).

Bins with too few samples, or with no spread in ``u``, borrow the samples of their neighbours
(the window widens until ``min_samples`` are found), so every bin has a line once the field is
fitted at all.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from qreason.errors import InputError

__all__ = ["AccelerationField"]


@dataclass(frozen=True)
class AccelerationField:
    """Per-bin lines ``a ~ b0 + b1 u`` over a position variable.

    :param low: the position at the left edge of the first bin.
    :param bin_width: width of a bin (the position's units).
    :param b0: intercepts per bin (acceleration units).
    :param b1: slopes per bin (acceleration per control unit).
    :param counts: samples used per bin (after borrowing from neighbours).
    :param u_low: the smallest control value.
    :param u_high: the largest control value.
    :param period: the period of a circular position (bins wrap), ``None`` for a linear one.
    """

    low: float
    bin_width: float
    b0: tuple[float, ...]
    b1: tuple[float, ...]
    counts: tuple[int, ...]
    u_low: float
    u_high: float
    period: float | None = None

    @classmethod
    def fit(
        cls,
        position: np.ndarray,
        acceleration: np.ndarray,
        control: np.ndarray,
        u_limits: tuple[float, float],
        period: float | None = None,
        bins: int = 36,
        min_samples: int = 20,
        bounds: tuple[float, float] | None = None,
    ) -> AccelerationField:
        """Fit the field on samples.

        :param position: positions of the samples.
        :param acceleration: observed accelerations.
        :param control: the control in force during each sample.
        :param u_limits: ``(u_low, u_high)``, the control's range.
        :param period: the period of a circular position (e.g. ``2 pi``), bins cover
            ``(-period/2, period/2]``.
        :param bins: number of bins.
        :param min_samples: the fewest samples a bin's line is fitted on.
        :param bounds: the range covered by a linear position (default: the samples' range).
        """
        pos = np.asarray(position, dtype=float)
        acc = np.asarray(acceleration, dtype=float)
        u = np.asarray(control, dtype=float)
        if not (pos.shape == acc.shape == u.shape and pos.ndim == 1):
            raise InputError("acceleration field: position, acceleration and control must be 1-D of one length")
        keep = np.isfinite(pos) & np.isfinite(acc) & np.isfinite(u)
        pos, acc, u = pos[keep], acc[keep], u[keep]
        if len(pos) < max(min_samples, 3) or np.ptp(u) <= 0:
            raise InputError(
                f"acceleration field needs at least {max(min_samples, 3)} finite samples with a varying "
                "control; collect more experimentation episodes"
            )
        if period is not None:
            low, width = -period / 2.0, period / bins
        else:
            lo, hi = bounds if bounds is not None else (float(pos.min()), float(pos.max()))
            hi = max(hi, lo + 1e-9)
            low, width = lo, (hi - lo) / bins
        index = np.floor((pos - low) / width).astype(int)
        index = np.mod(index, bins) if period is not None else np.clip(index, 0, bins - 1)
        members = [np.flatnonzero(index == b) for b in range(bins)]
        b0, b1, counts = [], [], []
        global_line = _line(acc, u)
        for b in range(bins):
            chosen = members[b]
            radius = 0
            while (len(chosen) < min_samples or np.ptp(u[chosen]) <= 0) and radius < bins:
                radius += 1
                window = range(b - radius, b + radius + 1)
                if period is not None:
                    around = sorted({k % bins for k in window})
                else:
                    around = [k for k in window if 0 <= k < bins]
                chosen = np.concatenate([members[k] for k in around])
            line = _line(acc[chosen], u[chosen]) if len(chosen) >= 3 and np.ptp(u[chosen]) > 0 else global_line
            b0.append(line[0])
            b1.append(line[1])
            counts.append(int(len(chosen)))
        return cls(low, width, tuple(b0), tuple(b1), tuple(counts), float(u_limits[0]), float(u_limits[1]), period)

    @property
    def bins(self) -> int:
        """Number of bins."""
        return len(self.b0)

    def bin_of(self, position: float) -> int:
        """The bin index holding ``position``."""
        k = math.floor((position - self.low) / self.bin_width)
        if self.period is not None:
            return k % self.bins
        return min(max(k, 0), self.bins - 1)

    def line(self, position: float) -> tuple[float, float]:
        """``(b0, b1)`` of the bin holding ``position``."""
        k = self.bin_of(position)
        return self.b0[k], self.b1[k]

    def predict(self, position: float, u: float) -> float:
        """The acceleration expected at ``position`` under control ``u``."""
        b0, b1 = self.line(position)
        return b0 + b1 * u

    def reachable(self, position: float, direction: int) -> float:
        """The largest acceleration in ``direction`` (+1 or -1) any control can give here.

        Negative when even the best control cannot accelerate that way (the drift wins).
        """
        k = self.bin_of(position)
        return self.reachable_table(direction)[k]

    def reachable_table(self, direction: int) -> tuple[float, ...]:
        """:meth:`reachable` for every bin, in ``direction`` (computed once per field)."""
        cache = self.__dict__.setdefault("_reach", {})
        table = cache.get(direction)
        if table is None:
            table = tuple(
                direction * (b0 + b1 * (self.u_high if direction * b1 >= 0 else self.u_low))
                for b0, b1 in zip(self.b0, self.b1, strict=True)
            )
            cache[direction] = table
        return table

    def smooth_line(self, position: float) -> tuple[float, float]:
        """``(b0, b1)`` interpolated linearly between the centres of the two nearest bins.

        The bin lines jump at the bin edges; a control computed from them would jump too (and
        chatter about an edge that lies at a goal value). Between bin centres it does not.
        """
        z = (position - self.low) / self.bin_width - 0.5
        k = math.floor(z)
        w = z - k
        n = self.bins
        if self.period is not None:
            i, j = k % n, (k + 1) % n
        else:
            i, j = min(max(k, 0), n - 1), min(max(k + 1, 0), n - 1)
        return ((1 - w) * self.b0[i] + w * self.b0[j], (1 - w) * self.b1[i] + w * self.b1[j])

    def control_for(self, position: float, acceleration: float) -> float:
        """The control that gives ``acceleration`` at ``position``, clipped to the control's range."""
        b0, b1 = self.line(position)
        if abs(b1) < 1e-12:
            return 0.0
        return min(max((acceleration - b0) / b1, self.u_low), self.u_high)


def _line(acc: np.ndarray, u: np.ndarray) -> tuple[float, float]:
    """Least-squares ``acc ~ b0 + b1 u``."""
    design = np.column_stack([np.ones_like(u), u])
    coef, *_ = np.linalg.lstsq(design, acc, rcond=None)
    return float(coef[0]), float(coef[1])
