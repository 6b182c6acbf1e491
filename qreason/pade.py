"""Padé: the sign of the partial derivative of ``y`` along ``x`` at every sample, by tube regression.

Žabkar, Možina, Bratko and Demšar (2011), "Learning qualitative models from numerical data",
*Artificial Intelligence* 175, 1604-1619; the tube regression of their Orange implementation:
the ``k`` nearest neighbours over every input except ``x`` (a tube along ``x``, each dimension
scaled by its range), weighted by their offset along ``x`` (Gaussian, the farthest gets 0.001),
and the sign of the weighted least-squares slope of ``y`` on ``x``. This module adds:

* **A KD-tree.** A :class:`scipy.spatial.cKDTree` answers all tube queries in ``O(n log n)``.
  Circular inputs use the tree's periodic box, so an angle near ``+pi`` neighbours one near
  ``-pi``.
* **A significance test.** The slope's standard error is the heteroskedasticity-robust sandwich
  estimate (HC1 factor) with Kish's effective number of neighbours ``(sum w)^2 / sum w^2`` for
  the degrees of freedom. A sample whose slope is not significant at ``alpha`` gets sign 0:
  no label, no vote.
* **Local regression on all inputs** (``local_model``). ``"slope"`` is the published univariate
  slope. ``"linear"`` adds the offsets along the other inputs (partial regression).
  ``"quadratic"`` (the default) fits a full second-order model in every input's offset and takes
  the coefficient of the ``x`` offset, i.e. the derivative at the reference sample. On a time
  series the tube's members come from a few constant-force stretches, so ``y``'s change across
  the tube's width (gravity, for a pendulum) correlates with the force offsets. Only a model
  of that change, including its curvature and its interaction with ``x``, keeps it out of the
  slope (measured in ``examples/bench_induction.py``).
* **Group exclusion** (``exclude_own_group``, off by default). Neighbours from the reference's own
  group (its constant-force segment) are skipped. It was measured to hurt: with a local model
  those neighbours pin down the change across the tube.
* **The dependent in the tube** (``dependent_in_tube``, off by default). The tube's width is also
  measured along ``y``, as the class-aware distance of Orange does. This keeps a tube on one sheet
  of a multi-valued relation such as ``+-(x^2 + y^2)``.

The reference sample is never one of its own neighbours.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from qreason.defaults import LOCAL_MODELS, PADE_ALPHA, PADE_K, PADE_LOCAL_MODEL, PADE_WEIGHTS, WEIGHTS
from qreason.errors import InputError

__all__ = [
    "LOCAL_MODELS", "WEIGHTS", "PadeOptions", "PadeResult", "circular_span", "largest_gap", "select_neighbours",
    "tube_derivative",
    "tube_signs",
]

_log = logging.getLogger(__name__)

_FARTHEST_WEIGHT = 0.001




@dataclass(frozen=True)
class PadeOptions:
    """Settings of tube regression.

    :param k: neighbours per tube.
    :param alpha: significance level of the slope test; ``None`` labels every defined slope.
    :param local_model: ``"slope"`` (univariate, as published), ``"linear"`` (partial regression
        on every input's offset) or ``"quadratic"`` (full second order in every offset).
    :param weights: ``"gaussian"`` in the offset along ``x`` (farthest 0.001, as published) or
        ``"flat"``.
    :param exclude_own_group: skip neighbours that share the reference's group (when groups
        are given).
    :param dependent_in_tube: measure the tube's width along ``y`` too (for multi-valued data).
    """

    k: int = PADE_K
    alpha: float | None = PADE_ALPHA
    local_model: str = PADE_LOCAL_MODEL
    weights: str = PADE_WEIGHTS
    exclude_own_group: bool = False
    dependent_in_tube: bool = False

    def __post_init__(self) -> None:
        if int(self.k) != self.k or self.k < 3:
            raise InputError(f"tube size k must be an integer >= 3, got {self.k!r}")
        if self.alpha is not None and not (0.0 < self.alpha < 1.0):
            raise InputError(f"significance level alpha must lie in (0, 1), got {self.alpha!r}")
        if self.local_model not in LOCAL_MODELS:
            names = ", ".join(LOCAL_MODELS)
            raise InputError(f"local_model must be one of {names}, got {self.local_model!r}")
        if self.weights not in WEIGHTS:
            raise InputError(f"weights must be one of {', '.join(WEIGHTS)}, got {self.weights!r}")

    @classmethod
    def published(cls, k: int = 20, alpha: float | None = None) -> PadeOptions:
        """The published method: univariate slope, Gaussian weights (``alpha`` adds the test)."""
        return cls(k=k, alpha=alpha, local_model="slope", weights="gaussian")


@dataclass(frozen=True)
class PadeResult:
    """The derivative estimate of one ``(y, x)`` pair at every sample.

    :param slope: the estimated ``dy/dx`` (in the units of ``y`` per unit of ``x``); NaN where
        the tube had no variation along ``x``.
    :param pvalue: the two-sided p-value of the slope (NaN where undefined).
    :param sign: ``+1``, ``-1``, or ``0`` where the slope is undefined or not significant.
    """

    slope: np.ndarray
    pvalue: np.ndarray
    sign: np.ndarray

    @property
    def labelled(self) -> np.ndarray:
        """The mask of samples with a sign."""
        return self.sign != 0


def circular_span(values: np.ndarray, period: float) -> float:
    """The length of the shortest arc holding every value of a circular variable.

    :param values: the values (radians for an angle).
    :param period: the period.
    """
    gap = largest_gap(values, period)
    return period if gap is None else float(period - gap[2])


def largest_gap(values: np.ndarray, period: float) -> tuple[float, float, float] | None:
    """``(start, end, width)`` of the widest arc holding no value of a circular variable (``end`` may
    exceed ``period`` where the arc wraps), or ``None`` for fewer than two values.

    :param values: the values.
    :param period: the period.
    """
    ang = np.sort(np.mod(np.asarray(values, dtype=float), period))
    if ang.size < 2:
        return None
    gaps = np.diff(np.concatenate([ang, [ang[0] + period]]))
    at = int(np.argmax(gaps))
    end = ang[at + 1] if at + 1 < ang.size else ang[0] + period
    return float(ang[at]), float(end), float(gaps[at])


def _scaled(inputs: np.ndarray, periods: Sequence[float | None]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Scale every input by its range; a circular one is shifted into ``[0, period)`` first.

    :returns: the scaled inputs, the scales (original units per scaled unit) and the periodic
        box sizes in scaled units (0 for a linear input).
    """
    scaled = np.empty_like(inputs)
    scales = np.empty(inputs.shape[1])
    box = np.zeros(inputs.shape[1])
    for j, period in enumerate(periods):
        col = inputs[:, j]
        if period is None:
            span = float(np.ptp(col))
            scales[j] = span if span > 0 else 1.0
            scaled[:, j] = (col - col.min()) / scales[j]
        else:
            span = circular_span(col, period)
            scales[j] = span if span > 0 else 1.0
            box[j] = period / scales[j]
            scaled[:, j] = np.mod(col, period) / scales[j]
            scaled[:, j] = np.where(scaled[:, j] >= box[j], 0.0, scaled[:, j])
    return scaled, scales, box


def _neighbours(
    points: np.ndarray, box: np.ndarray, k: int, groups: np.ndarray | None, centers: np.ndarray | None = None
) -> np.ndarray:
    """Indices ``(m, k)`` of the ``k`` nearest others of each point in ``centers`` (``-1`` where fewer).

    ``centers`` defaults to every point.
    """
    if centers is None:
        centers = np.arange(points.shape[0])
    n, m = points.shape[0], len(centers)
    extra = 1
    if groups is not None:
        _, counts = np.unique(groups, return_counts=True)
        extra = int(counts.max())
    want = min(n, k + extra)
    from scipy.spatial import cKDTree  # imported here: scipy's import is slow and most commands need none

    tree = cKDTree(points, boxsize=box if np.any(box > 0) else None)
    _, idx = tree.query(points[centers], k=want)
    return select_neighbours(np.asarray(idx).reshape(m, want), centers, k, groups)


def select_neighbours(idx: np.ndarray, centers: np.ndarray, k: int, groups: np.ndarray | None) -> np.ndarray:
    """The first ``k`` of each row of ``idx`` (nearest first) that is not its centre (nor of its group).

    :param idx: ``(m, want)`` indices of each centre's nearest samples, nearest first.
    :param centers: ``(m,)`` the centres' own indices.
    :param k: neighbours per centre.
    :param groups: group ids of every sample, or ``None``.
    :returns: ``(m, k)`` indices, ``-1`` where fewer are left.
    """
    m, want = idx.shape
    if groups is None and want == k + 1 and np.all(idx[:, 0] == centers):
        return idx[:, 1:]  # the usual case: each point is its own nearest
    keep = idx != centers[:, None]
    if groups is not None:
        keep &= groups[idx] != groups[centers][:, None]
    # the first k kept neighbours of each row, in distance order
    rank = np.cumsum(keep, axis=1)
    keep &= rank <= k
    out = np.full((m, k), -1, dtype=np.int64)
    rows, cols = np.nonzero(keep)
    out[rows, rank[rows, cols] - 1] = idx[rows, cols]
    return out


def _offsets(values: np.ndarray, safe: np.ndarray, rows: np.ndarray, box: np.ndarray,
             columns: list[int]) -> list[np.ndarray]:
    """Per column ``j`` of ``columns``: ``values[neighbour, j] - values[row, j]``, wrapped where ``box[j] > 0``
    (only the rows named are read: the cost is that of the tubes, not of every sample)."""
    diff = values[safe][:, :, columns] - values[rows][:, None, columns]
    out = []
    for c, j in enumerate(columns):
        col = diff[:, :, c]
        if box[j] > 0:
            half = 0.5 * box[j]
            col = half - np.mod(half - col, box[j])
        out.append(col)
    return out


def _design(offsets: list[np.ndarray], local_model: str) -> np.ndarray:
    """The ``(rows, k, p)`` regressors from the offsets (the ``x`` offset first).

    Columns: 1, the ``x`` offset, then (``linear``, ``quadratic``) the other offsets, then
    (``quadratic``) every product of two offsets.
    """
    lin = offsets[:1] if local_model == "slope" else offsets
    d = len(offsets)
    pairs = [(a, b) for a in range(d) for b in range(a, d)] if local_model == "quadratic" else []
    design = np.empty((*offsets[0].shape, 1 + len(lin) + len(pairs)))
    design[:, :, 0] = 1.0
    for col, off in enumerate(lin, start=1):
        design[:, :, col] = off
    for col, (a, b) in enumerate(pairs, start=1 + len(lin)):
        np.multiply(offsets[a], offsets[b], out=design[:, :, col])
    return design


_CHUNK_ROWS = 4096


def _fit(
    scaled: np.ndarray, box: np.ndarray, y: np.ndarray, idx: np.ndarray, along: int, others: list[int],
    opts: PadeOptions, centers: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Weighted local least squares per centre: the ``x`` coefficient, its variance, df and validity."""
    n, k = idx.shape
    slope = np.full(n, np.nan)
    var = np.full(n, np.nan)
    df = np.ones(n)
    ok = np.zeros(n, dtype=bool)
    ordered = [along, *others]  # x first
    for start in range(0, n, _CHUNK_ROWS):
        chunk = slice(start, min(n, start + _CHUNK_ROWS))
        rows = centers[chunk]
        nb = idx[chunk]
        valid = nb >= 0
        safe = np.where(valid, nb, 0)
        raw = [np.where(valid, off, 0.0) for off in _offsets(scaled, safe, rows, box, ordered)]
        spans = [np.abs(off).max(axis=1) for off in raw]
        reach = spans[0]  # the tube's reach along x
        # each offset relative to the tube's reach along it, in [-1, 1]: a well-conditioned system
        offsets = [off / np.where(sp > 0, sp, 1.0)[:, None] for off, sp in zip(raw, spans, strict=True)]
        design = _design(offsets, opts.local_model)
        design[~valid] = 0.0
        if opts.weights == "gaussian":
            w = np.exp(math.log(_FARTHEST_WEIGHT) * np.square(offsets[0]))
            w[~valid] = 0.0
            weighted = design * w[:, :, None]
        else:
            w = valid.astype(float)
            weighted = design  # rows of missing neighbours are zero already
        p = design.shape[2]
        sw = w.sum(axis=1)
        n_eff = np.where(sw > 0, sw**2 / np.maximum(np.square(w).sum(axis=1), 1e-300), 0.0)
        good = (reach > 0) & (n_eff > p + 0.5)
        ry = y[safe] - y[rows][:, None]
        ry[~valid] = 0.0
        xw_t = weighted.transpose(0, 2, 1)
        gram = np.matmul(xw_t, design)
        gram += 1e-12 * np.trace(gram, axis1=1, axis2=2)[:, None, None] * np.eye(p)
        gram[~good] = np.eye(p)
        rhs = np.zeros((gram.shape[0], p, 2))
        rhs[:, :, :1] = np.matmul(xw_t, ry[:, :, None])
        rhs[:, 1, 1] = 1.0
        try:
            sol = np.linalg.solve(gram, rhs)
        except np.linalg.LinAlgError:  # pragma: no cover - the ridge keeps the systems regular
            sol = np.matmul(np.linalg.pinv(gram), rhs)
        fitted = np.matmul(design, sol)  # column 0: the fit; column 1: x_i . (G^-1 e_1)
        resid = ry - fitted[:, :, 0]
        dof = np.maximum(n_eff - p, 1.0)
        # sandwich: e_1' G^-1 (sum_i (w_i e_i)^2 x_i x_i') G^-1 e_1, with the HC1 factor
        unit = np.where(reach > 0, reach, 1.0)  # back from tube-relative to scaled units
        var[chunk] = np.sum(np.square(w * resid * fitted[:, :, 1]), axis=1) * n_eff / dof / unit**2
        slope[chunk] = sol[:, 1, 0] / unit
        df[chunk] = dof
        ok[chunk] = good
    return slope, var, df, ok


def tube_derivative(
    inputs: np.ndarray,
    y: np.ndarray,
    along: int,
    periods: Sequence[float | None] | None = None,
    options: PadeOptions | None = None,
    groups: np.ndarray | None = None,
    rows: np.ndarray | None = None,
) -> PadeResult:
    """The sign of ``dy/d inputs[:, along]`` at every sample by tube regression.

    :param inputs: ``(n, d)`` values of every input (the actions and the conditional variables).
    :param y: ``(n,)`` values of the dependent variable.
    :param along: the column of ``inputs`` the derivative is taken along.
    :param periods: per input, its period if circular, else ``None`` (default: all linear).
    :param options: tube size, significance level, local model, weights, group exclusion.
    :param groups: ``(n,)`` group ids (e.g. constant-force segments) for group exclusion.
    :param rows: estimate only at these samples (their tubes still draw on every sample); the
        result then has one entry per row. Default: every sample.
    :raises InputError: wrong shapes, or fewer samples than the tube needs.
    """
    opts = options or PadeOptions()
    x_all = np.asarray(inputs, dtype=float)
    y = np.asarray(y, dtype=float)
    if x_all.ndim != 2 or y.shape != (x_all.shape[0],) or not (0 <= along < x_all.shape[1]):
        raise InputError(
            f"tube regression needs inputs (n, d), y (n,) and 0 <= along < d; got {x_all.shape}, "
            f"{y.shape}, along={along}"
        )
    n, d = x_all.shape
    if n < opts.k + 2:
        raise InputError(f"tube regression with k = {opts.k} needs at least {opts.k + 2} samples, got {n}")
    periods = list(periods) if periods is not None else [None] * d
    if len(periods) != d:
        raise InputError(f"periods must name one entry per input ({d}), got {len(periods)}")
    scaled, scales, box = _scaled(x_all, periods)
    others = [j for j in range(d) if j != along]
    tube_dims = others if others else [along]  # a single input: a plain window along x
    points, point_box = scaled[:, tube_dims], box[tube_dims]
    if opts.dependent_in_tube:
        y_span = float(np.ptp(y)) or 1.0
        points = np.column_stack([points, (y - y.min()) / y_span])
        point_box = np.append(point_box, 0.0)
    use_groups = None
    if groups is not None and opts.exclude_own_group:
        use_groups = np.asarray(groups)
        if use_groups.shape != (n,):
            raise InputError(f"groups must have shape ({n},), got {use_groups.shape}")
    centers = np.arange(n) if rows is None else np.asarray(rows, dtype=np.int64)
    if centers.ndim != 1 or (len(centers) and (centers.min() < 0 or centers.max() >= n)):
        raise InputError(f"rows must be indices into the {n} samples")
    idx = _neighbours(points, point_box, opts.k, use_groups, centers)
    return tube_signs(scaled, scales, box, y, idx, along, opts, centers)


def tube_signs(
    scaled: np.ndarray, scales: np.ndarray, box: np.ndarray, y: np.ndarray, idx: np.ndarray, along: int,
    opts: PadeOptions, centers: np.ndarray,
) -> PadeResult:
    """The slopes, their p-values and signs at ``centers`` from their tubes' members ``idx``.

    :param scaled: ``(n, d)`` every sample's inputs scaled as :func:`tube_derivative` scales them.
    :param scales: per input, its original units per scaled unit.
    :param box: per input, its periodic box in scaled units (0: linear).
    :param y: ``(n,)`` the dependent variable.
    :param idx: ``(m, k)`` each centre's tube members (``-1``: none).
    :param along: the input the derivative is taken along.
    :param opts: the method's settings.
    :param centers: ``(m,)`` the samples estimated at.
    """
    n, d = scaled.shape
    others = [j for j in range(d) if j != along]
    slope_scaled, var, df, ok = _fit(scaled, box, y, idx, along, others, opts, centers)
    with np.errstate(divide="ignore", invalid="ignore"):
        tstat = np.where(var > 0, slope_scaled / np.sqrt(var), np.sign(slope_scaled) * np.inf)
    from scipy import stats

    pvalue = np.where(ok, 2.0 * stats.t.sf(np.abs(tstat), df), np.nan)
    slope = np.where(ok, slope_scaled / scales[along], np.nan)
    sign = np.where(ok, np.sign(slope_scaled), 0.0).astype(np.int8)
    if opts.alpha is not None:
        sign = np.where(pvalue < opts.alpha, sign, 0).astype(np.int8)
    _log.debug("tube regression along input %d: %d of %d samples, %d labelled", along, len(centers), n,
               np.count_nonzero(sign))
    return PadeResult(slope=slope, pvalue=pvalue, sign=sign)
