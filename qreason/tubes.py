"""Padé's tubes kept across refinements: scaled inputs and neighbour trees extended, not rebuilt.

After every episode the learner labels the new samples by tube regression over *all* samples
(:meth:`qreason.regions.Induction.extend`). Done from scratch, that scales every input over all
samples and builds a KD-tree over all of them each time: a cost that grows with the data. A
:class:`TubeIndex` keeps both:

* **The scaling.** An input is scaled by its range (a linear one by its span, a circular one by
  the shortest arc holding every value). The index keeps each input's extremes (the largest gap,
  for a circular one); new samples that do not widen them leave every old scaled value as it
  was, so only the new rows are scaled. New samples that do widen them re-scale everything and
  rebuild the trees: the result is always that of :func:`qreason.pade.tube_derivative` on all
  samples.
* **The trees** (a logarithmic method, Bentley and Saxe 1980). The samples are split into runs
  of consecutive rows, each with its own :class:`scipy.spatial.cKDTree`; a new episode's samples
  are a new run, and two runs merge into one tree when the older is at most twice the newer, so
  there are ``O(log n)`` runs and every sample is re-built into a tree ``O(log n)`` times in all.
  A tube's ``k`` nearest are the nearest of the union of every run's ``k`` nearest: the same
  samples a single tree over all of them gives (the distances are computed the same way),
  ordered by distance (a tie of exactly equal distances may be ordered differently).

The index serves the default options; with ``dependent_in_tube`` or with group exclusion
:meth:`TubeIndex.supports` is false and the caller labels from scratch.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from qreason.pade import PadeOptions, PadeResult, largest_gap, select_neighbours, tube_signs

__all__ = ["TubeIndex"]


class _Column:
    """One input's scaling: the extremes that fix it, and whether new values keep them."""

    def __init__(self, values: np.ndarray, period: float | None) -> None:
        self.period = period
        if period is None:
            self.low, self.high = float(values.min()), float(values.max())
            span = float(np.ptp(values))
            self.scale = span if span > 0 else 1.0
            self.box = 0.0
            return
        gap = largest_gap(values, period)  # its width fixes the scaling, as circular_span says
        span = period if gap is None else float(period - gap[2])
        self.scale = span if span > 0 else 1.0
        self.box = period / self.scale
        self.few = gap is None
        self.gap_low, self.gap_high = (gap[0], gap[1]) if gap is not None else (0.0, 0.0)

    def keeps(self, values: np.ndarray) -> bool:
        """Whether ``values`` leave the scaling as it is (no new extreme; no value in the largest gap)."""
        if values.size == 0:
            return True
        if self.period is None:
            return bool(values.min() >= self.low and values.max() <= self.high)
        if self.few:
            return False
        ang = np.mod(values, self.period)
        inside = (ang > self.gap_low) & (ang < self.gap_high)
        if self.gap_high > self.period:  # the gap wraps past the period
            inside |= ang < self.gap_high - self.period
        return not bool(np.any(inside))

    def scaled(self, values: np.ndarray) -> np.ndarray:
        """The values in scaled units, as :func:`qreason.pade.tube_derivative` scales them."""
        if self.period is None:
            return (values - self.low) / self.scale
        out = np.mod(values, self.period) / self.scale
        return np.where(out >= self.box, 0.0, out)


class _Runs:
    """The KD-trees over consecutive runs of rows of one tube's points."""

    def __init__(self, dims: list[int]) -> None:
        self.dims = dims
        self.runs: list[tuple[int, int, object]] = []  # (first row, end row, tree)

    def add(self, points: np.ndarray, box: np.ndarray, start: int, stop: int) -> None:
        """Add rows ``start:stop`` of ``points`` (all samples' tube coordinates) as a run; merge runs."""
        from scipy.spatial import cKDTree  # imported here: scipy's import is slow and most commands need none

        boxsize = box if np.any(box > 0) else None
        self.runs.append((start, stop, cKDTree(points[start:stop], boxsize=boxsize)))
        while len(self.runs) >= 2 and self.runs[-2][1] - self.runs[-2][0] <= 2 * (self.runs[-1][1] - self.runs[-1][0]):
            first, _, _ = self.runs[-2]
            _, last, _ = self.runs[-1]
            self.runs[-2:] = [(first, last, cKDTree(points[first:last], boxsize=boxsize))]

    def nearest(self, queries: np.ndarray, want: int) -> np.ndarray:
        """``(m, want)`` indices of each query's ``want`` nearest rows, nearest first."""
        dists, idxs = [], []
        for first, last, tree in self.runs:
            kk = min(want, last - first)
            d, i = tree.query(queries, k=kk)  # type: ignore[attr-defined]
            dists.append(np.asarray(d).reshape(len(queries), kk))
            idxs.append(np.asarray(i).reshape(len(queries), kk) + first)
        dist, idx = np.concatenate(dists, axis=1), np.concatenate(idxs, axis=1)
        if len(self.runs) == 1:
            return idx
        order = np.argsort(dist, axis=1, kind="stable")[:, :want]
        return np.take_along_axis(idx, order, axis=1)


class TubeIndex:
    """Every sample's scaled inputs and the tubes' neighbour trees, extended sample by sample.

    :param periods: per input, its period if circular, else ``None``.
    :param options: the tube regression's settings.
    """

    def __init__(self, periods: Sequence[float | None], options: PadeOptions) -> None:
        self.periods = list(periods)
        self.options = options
        self.n = 0
        self.rebuilds = 0  # times new samples changed the scaling (everything scaled and built again)
        self._raw = np.empty((0, len(self.periods)))
        self._scaled = np.empty((0, len(self.periods)))
        self._columns: list[_Column] = []
        self._runs: dict[int, _Runs] = {}

    @staticmethod
    def supports(options: PadeOptions, groups: np.ndarray | None) -> bool:
        """Whether the index serves these options (not the dependent in the tube, nor group exclusion)."""
        return not options.dependent_in_tube and not (groups is not None and options.exclude_own_group)

    def add(self, inputs: np.ndarray) -> None:
        """Append new samples' inputs ``(m, d)`` (circular ones wrapped as for :func:`tube_derivative`)."""
        inputs = np.asarray(inputs, dtype=float)
        if len(inputs) == 0:
            return
        start, stop = self.n, self.n + len(inputs)
        self._raw = _grown(self._raw, stop)
        self._raw[start:stop] = inputs
        keeps = bool(self._columns) and all(c.keeps(inputs[:, j]) for j, c in enumerate(self._columns))
        if not keeps:  # the scaling changes (or the first samples): everything again
            raw = self._raw[:stop]
            self._columns = [_Column(raw[:, j], p) for j, p in enumerate(self.periods)]
            self._scaled = np.column_stack([c.scaled(raw[:, j]) for j, c in enumerate(self._columns)])
            self._runs = {}
            self.rebuilds += 1
            self.n = stop
            return
        self._scaled = _grown(self._scaled, stop)
        for j, c in enumerate(self._columns):
            self._scaled[start:stop, j] = c.scaled(inputs[:, j])
        self.n = stop
        box = self._box
        for runs in self._runs.values():
            runs.add(self._scaled[:stop, runs.dims], box[runs.dims], start, stop)

    @property
    def _box(self) -> np.ndarray:
        return np.array([c.box for c in self._columns])

    def derivative(self, y: np.ndarray, along: int, start: int) -> PadeResult:
        """Tube regression along input ``along`` at the samples from row ``start`` on.

        The same result as :func:`qreason.pade.tube_derivative` on all samples with
        ``rows = range(start, n)`` (up to the order of exactly equally distant neighbours).

        :param y: ``(n,)`` every sample's dependent variable.
        :param along: the input the derivative is taken along.
        :param start: the first row estimated at.
        """
        n, d = self.n, len(self.periods)
        scaled = self._scaled[:n]
        box = self._box
        if along not in self._runs:
            dims = [j for j in range(d) if j != along] or [along]
            runs = _Runs(dims)
            runs.add(scaled[:, dims], box[dims], 0, n)
            self._runs[along] = runs
        runs = self._runs[along]
        centers = np.arange(start, n)
        k = self.options.k
        idx = runs.nearest(scaled[start:n][:, runs.dims], min(n, k + 1))
        members = select_neighbours(idx, centers, k, None)
        scales = np.array([c.scale for c in self._columns])
        return tube_signs(scaled, scales, box, np.asarray(y, dtype=float), members, along, self.options, centers)


def _grown(array: np.ndarray, rows: int) -> np.ndarray:
    """``array`` with room for at least ``rows`` rows (doubled when short), its rows kept."""
    if rows <= array.shape[0]:
        return array
    out = np.empty((max(2 * array.shape[0], rows, 1024), array.shape[1]))
    out[: array.shape[0]] = array
    return out
