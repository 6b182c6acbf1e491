"""The reachable-acceleration field: what acceleration the control can produce, where.

For a derivative chain ``position' = velocity, velocity' = acceleration`` driven by a control
``u`` in ``[u_low, u_high]``, the field holds, per bin of the position, a least-squares line
``acceleration ~ b0 + b1 u`` fitted on the observed samples. The fit also takes the position's
own effect within the bin (``+ b2 (position - centre)``, ``b0`` the line at the bin's centre):
a control held while the position sweeps a bin is correlated with the position there, and on a
line in ``u`` alone the position's effect (gravity's gradient, say) would pass for the control's.

It answers "how hard can I push the position in direction ``d`` from here?": ``max over u of
d (b0 + b1 u)``, which is negative where gravity (or any drift) beats the control. This is the
paper's goal-state deceleration regression applied everywhere; the largest acceleration ever
seen is *not* available everywhere (on a torque-limited pendulum it is mostly gravity).

Bins with too few samples, or with no spread in ``u``, borrow the samples of their neighbours
(the window widens until ``min_samples`` are found), so every bin has a line once the field is
fitted at all.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from qreason.errors import InputError

__all__ = ["AccelerationField", "FieldSums"]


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
        sums = FieldSums.for_samples(position, u_limits, period, bins, bounds)
        sums.add(position, acceleration, control)
        return sums.field(min_samples)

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

    def refined(self, factor: int) -> AccelerationField:
        """The field on ``factor`` times finer bins, each with the :meth:`smooth_line` at its centre:
        the lines vary continuously, so a reachable acceleration that changes sign inside a bin
        (a pendulum's torque just holding against gravity) does so near where it does."""
        if factor <= 1:
            return self
        width = self.bin_width / factor
        lines = [self.smooth_line(self.low + (k + 0.5) * width) for k in range(self.bins * factor)]
        return AccelerationField(self.low, width, tuple(b0 for b0, _ in lines), tuple(b1 for _, b1 in lines),
                                 tuple(c for c in self.counts for _ in range(factor)), self.u_low, self.u_high,
                                 self.period)

    def control_for(self, position: float, acceleration: float) -> float:
        """The control that gives ``acceleration`` at ``position``, clipped to the control's range."""
        b0, b1 = self.line(position)
        if abs(b1) < 1e-12:
            return 0.0
        return min(max((acceleration - b0) / b1, self.u_low), self.u_high)


class FieldSums:
    """Per-bin sums of the samples an :class:`AccelerationField` is fitted on, extended sample by sample.

    Each bin keeps its count, the smallest and largest control, and the sums of ``d``, ``a``,
    ``d^2`` and ``d a``, where ``d`` is the control measured from the bin's reference (the first
    control it was given), so that the sums keep a small spread of the control however large the
    control is, and of ``q``, ``q^2``, ``q d`` and ``q a``, with ``q`` the position measured from
    the bin's centre; a bin's line (and a window's, where it borrows from its neighbours, moved to
    the centre of the bin it is for) is the least-squares fit ``a ~ b0 + b1 u + b2 q`` of those
    sums (the line in ``u`` alone where the position does not vary independently of the control).
    Adding the new samples costs what they cost, and the field is the same as one fitted on all
    samples at once up to rounding.

    :param low: the position at the left edge of the first bin.
    :param bin_width: width of a bin.
    :param bins: number of bins.
    :param period: the period of a circular position, ``None`` for a linear one.
    :param u_limits: the control's range.
    """

    def __init__(self, low: float, bin_width: float, bins: int, period: float | None,
                 u_limits: tuple[float, float]) -> None:
        self.low, self.bin_width, self.bins, self.period = low, bin_width, bins, period
        self.u_limits = (float(u_limits[0]), float(u_limits[1]))
        self.n = 0  # samples added (finite or not)
        self.count = np.zeros(bins)
        self.ref = np.zeros(bins)  # each bin's reference control (its first; 0 while it has none)
        self.sums = np.zeros((4, bins))  # d, a, d^2, d a, with d = u - ref
        self.psums = np.zeros((5, bins))  # q, q^2, q d, q a, a^2, with q = position - the bin's centre
        self.q_min = np.full(bins, np.inf)  # the range of q seen in each bin
        self.q_max = np.full(bins, -np.inf)
        self.u_min = np.full(bins, np.inf)
        self.u_max = np.full(bins, -np.inf)

    @classmethod
    def for_samples(cls, position: np.ndarray, u_limits: tuple[float, float], period: float | None = None,
                    bins: int = 36, bounds: tuple[float, float] | None = None) -> FieldSums:
        """Empty sums with the bins :meth:`AccelerationField.fit` uses for these positions.

        :param position: the positions (only their range matters, for a linear position without ``bounds``).
        :param u_limits: the control's range.
        :param period: the period of a circular position.
        :param bins: number of bins.
        :param bounds: the range covered by a linear position (default: the positions' range).
        """
        if period is not None:
            return cls(-period / 2.0, period / bins, bins, period, u_limits)
        if bounds is not None:
            lo, hi = float(bounds[0]), float(bounds[1])
        else:
            pos = np.asarray(position, dtype=float)
            pos = pos[np.isfinite(pos)]
            lo, hi = (float(pos.min()), float(pos.max())) if pos.size else (0.0, 1.0)
        hi = max(hi, lo + 1e-9)
        return cls(lo, (hi - lo) / bins, bins, None, u_limits)

    @classmethod
    def brought_up(cls, sums: FieldSums | None, position: np.ndarray, acceleration: np.ndarray,
                   control: np.ndarray, u_limits: tuple[float, float], period: float | None = None,
                   bounds: tuple[float, float] | None = None) -> FieldSums:
        """``sums`` with the samples past the ones it holds added: the samples are those it was fed
        before, and more. New sums over every sample where there are none, the bins changed, or the
        sums come from a checkpoint of a version whose sums were kept otherwise.

        :param sums: the sums so far, or ``None``.
        :param position: every sample's position (the first ``sums.n`` already added).
        :param acceleration: every sample's acceleration.
        :param control: every sample's control.
        :param u_limits: the control's range.
        :param period: the period of a circular position.
        :param bounds: the range covered by a linear position (default: the positions' range).
        """
        fresh = cls.for_samples(position, u_limits, period, bounds=bounds)
        if sums is None or not {"ref", "psums", "q_min"} <= sums.__dict__.keys() or len(sums.psums) != 5 or (
                sums.n > len(position)) or (
                sums.low, sums.bin_width, sums.period, sums.u_limits) != (
                fresh.low, fresh.bin_width, fresh.period, fresh.u_limits):
            sums = fresh
        rows = slice(sums.n, len(position))
        sums.add(position[rows], acceleration[rows], control[rows])
        return sums

    def add(self, position: np.ndarray, acceleration: np.ndarray, control: np.ndarray) -> None:
        """Add samples (those with a non-finite value are left out)."""
        pos = np.asarray(position, dtype=float)
        acc = np.asarray(acceleration, dtype=float)
        u = np.asarray(control, dtype=float)
        if not (pos.shape == acc.shape == u.shape and pos.ndim == 1):
            raise InputError("acceleration field: position, acceleration and control must be 1-D of one length")
        self.n += len(pos)
        keep = np.isfinite(pos) & np.isfinite(acc) & np.isfinite(u)
        pos, acc, u = pos[keep], acc[keep], u[keep]
        index = np.floor((pos - self.low) / self.bin_width).astype(int)
        index = np.mod(index, self.bins) if self.period is not None else np.clip(index, 0, self.bins - 1)
        new_bins, first = np.unique(index, return_index=True)
        fresh = self.count[new_bins] == 0
        self.ref[new_bins[fresh]] = u[first[fresh]]
        v = u - self.ref[index]
        self.count += np.bincount(index, minlength=self.bins)
        for row, w in enumerate((v, acc, v * v, v * acc)):
            self.sums[row] += np.bincount(index, weights=w, minlength=self.bins)
        q = pos - (self.low + (index + 0.5) * self.bin_width)
        if self.period is not None:  # a position given beyond the period lies in its bin modulo it
            q = np.mod(q + self.period / 2.0, self.period) - self.period / 2.0
        for row, w in enumerate((q, q * q, q * v, q * acc, acc * acc)):
            self.psums[row] += np.bincount(index, weights=w, minlength=self.bins)
        np.minimum.at(self.q_min, index, q)
        np.maximum.at(self.q_max, index, q)
        np.minimum.at(self.u_min, index, u)
        np.maximum.at(self.u_max, index, u)

    def field(self, min_samples: int = 20) -> AccelerationField:
        """The field of the samples added: per bin the line of its sums, widened to its neighbours until
        ``min_samples`` with a varying control are found.

        :raises InputError: fewer than ``max(min_samples, 3)`` finite samples, or a constant control.
        """
        total = int(self.count.sum())
        if total < max(min_samples, 3) or not self.u_max.max() > self.u_min.min():
            raise InputError(
                f"acceleration field needs at least {max(min_samples, 3)} finite samples with a varying "
                "control; collect more experimentation episodes"
            )
        bins = self.bins
        everything = range(bins)
        global_line = self._line(everything, None)
        own = self._lines_of_bins()  # every bin's own line at once; the loop below only for those that borrow
        enough = (self.count >= min_samples) & (self.u_max > self.u_min)
        b0, b1, counts = [], [], []
        for b in range(bins):
            if enough[b]:
                b0.append(float(own[0][b]))
                b1.append(float(own[1][b]))
                counts.append(int(self.count[b]))
                continue
            chosen: list[int] | range = [b]
            radius = 0
            while not self._enough(chosen, min_samples) and radius < bins:
                radius += 1
                window = range(b - radius, b + radius + 1)
                if self.period is not None:
                    chosen = sorted({k % bins for k in window})
                else:
                    chosen = [k for k in window if 0 <= k < bins]
            n = int(self.count[list(chosen)].sum())
            line = self._line(chosen, b) if n >= 3 and self._varies(chosen) else global_line
            b0.append(line[0])
            b1.append(line[1])
            counts.append(n)
        return AccelerationField(self.low, self.bin_width, tuple(b0), tuple(b1), tuple(counts),
                                 self.u_limits[0], self.u_limits[1], self.period)

    def _lines_of_bins(self) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`_line` of every bin on its own (the same arithmetic, one array operation each)."""
        with np.errstate(divide="ignore", invalid="ignore"):
            b0, b1 = _solve(self.count, self.sums, self.psums, (self.q_min <= 0) & (self.q_max >= 0))
        return b0 - b1 * self.ref, b1

    def _varies(self, chosen: list[int] | range) -> bool:
        sel = list(chosen)
        return bool(self.u_max[sel].max() > self.u_min[sel].min())

    def _enough(self, chosen: list[int] | range, min_samples: int) -> bool:
        return int(self.count[list(chosen)].sum()) >= min_samples and self._varies(chosen)

    def _line(self, chosen: list[int] | range, centre: int | None) -> tuple[float, float]:
        """Least-squares ``a ~ b0 + b1 u (+ b2 q)`` of the samples in the ``chosen`` bins, from their sums.

        The bins' sums are moved to one reference control (the first chosen bin's that has samples)
        and to the centre of bin ``centre`` first; ``b0`` is the line at that centre. The position
        term only interpolates: with no ``centre``, or a centre outside the samples' positions (a
        bin far from any sample), the line in ``u`` alone.
        """
        sel = [b for b in chosen if self.count[b] > 0]
        if not sel:
            return 0.0, 0.0
        ref = float(self.ref[sel[0]])
        n = sv = sa = svv = sva = sq = sqq = sqv = sqa = saa = 0.0
        low, high = math.inf, -math.inf  # the positions' range, from the centre
        for b in sel:
            nb = float(self.count[b])
            h = float(self.ref[b]) - ref
            o = self._offset(b, centre)
            s1, s_a, s2, s1a = (float(x) for x in self.sums[:, b])
            q1, q2, qd, qa, aa = (float(x) for x in self.psums[:, b])
            n, sa = n + nb, sa + s_a
            sv += s1 + nb * h
            svv += s2 + 2.0 * h * s1 + nb * h * h
            sva += s1a + h * s_a
            sq += q1 + nb * o
            sqq += q2 + 2.0 * o * q1 + nb * o * o
            sqv += qd + o * s1 + h * q1 + nb * h * o
            sqa += qa + o * s_a
            saa += aa
            low, high = min(low, o + float(self.q_min[b])), max(high, o + float(self.q_max[b]))
        with np.errstate(divide="ignore", invalid="ignore"):
            sums, psums = np.array([[sv], [sa], [svv], [sva]]), np.array([[sq], [sqq], [sqv], [sqa], [saa]])
            b0, b1 = _solve(np.array([n]), sums, psums, np.array([centre is not None and low <= 0.0 <= high]))
        return float(b0[0]) - float(b1[0]) * ref, float(b1[0])

    def _offset(self, b: int, centre: int | None) -> float:
        """Bin ``b``'s centre measured from bin ``centre``'s (the shorter way round a period)."""
        if centre is None:
            return 0.0
        k = b - centre
        if self.period is not None:
            k = (k + self.bins // 2) % self.bins - self.bins // 2
        return k * self.bin_width


#: The least share of a position's spread in a bin that the control leaves unexplained for the
#: position term to be fitted (a variance inflation of at most 100); below it, the line in ``u``.
MIN_FREE_POSITION = 0.01
#: The least squared t-statistic of the position term's coefficient for it to be kept (|t| >= 2,
#: about the 5% level): where the accelerations are noisy and the position's own effect across the
#: bin small beside the noise, the term would only add variance to the control's slope.
MIN_POSITION_T2 = 4.0


def _solve(n: np.ndarray, sums: np.ndarray, psums: np.ndarray, inside: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(b0, b1)`` of ``a ~ b0 + b1 d + b2 q`` from the sums (``b0`` at ``d = q = 0``), elementwise.

    ``sums`` holds the rows ``d, a, d^2, d a`` and ``psums`` the rows ``q, q^2, q d, q a, a^2``
    (:class:`FieldSums`), ``n`` the counts.

    With no spread in ``d``: the mean acceleration and no slope. Where ``q = 0`` is not ``inside``
    the samples' positions, ``q`` has no spread of its own (none, or all of it explained by
    ``d``), or the position term is not significant (:data:`MIN_POSITION_T2`): the line in ``d``
    alone.
    """
    sv, sa, svv, sva = sums
    sq, sqq, sqv, sqa, saa = psums
    cvv = svv - sv * sv / n
    cva = sva - sv * sa / n
    cqq = sqq - sq * sq / n
    cqv = sqv - sq * sv / n
    cqa = sqa - sq * sa / n
    det = cvv * cqq - cqv * cqv
    slope3 = (cva * cqq - cqa * cqv) / det
    gradient3 = (cqa * cvv - cva * cqv) / det
    residual = np.maximum(saa - sa * sa / n - slope3 * cva - gradient3 * cqa, 0.0) / (n - 3)  # its variance
    t2 = gradient3 * gradient3 * det / (residual * cvv)  # (b2 / its standard error)^2; inf on exact data
    free = inside & (n > 3) & (cqq > 0) & (det > MIN_FREE_POSITION * cvv * cqq) & (t2 >= MIN_POSITION_T2)
    slope2 = cva / cvv
    gradient = np.where(free, gradient3, 0.0)
    slope = np.where(free, slope3, slope2)
    b0 = (sa - slope * sv - gradient * sq) / n
    flat = ~(cvv > 0)  # no spread left in the control: the mean and no slope
    return np.where(flat, sa / n, b0), np.where(flat, 0.0, slope)
