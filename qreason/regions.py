"""Operating regions: a pruned decision tree on the Padé labels, its leaves merged into regions.

The two steps of the paper's section "Qualitative induction"::

    samples --(X, Y: Padé)--> sign labels --(C: decision tree)--> QualitativeModel

A sample's label is its sign vector over every ``(y, x)`` pair (``Q(+F)``, or ``Q(+x,-y)`` for
two actions); a sample with any non-significant sign has no label and does not vote. A
scikit-learn ``DecisionTreeClassifier`` pruned by cost complexity (``ccp_alpha``: without it the
tree splits on variables that play no role, whatever ``min_samples_leaf`` is) learns the labels from
the conditional variables ``C``. Each leaf is a box of interval conditions. Adjacent boxes with the
same constraints are merged, across the cut at ``+-period/2`` too for a circular variable (a
wrapping interval is written ``low > high``), and a variable whose interval covers its whole range
is dropped from the region. The variables left in some region are the ones that matter.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace

import numpy as np

from qreason.boxes import conditions, leaf_boxes, merge
from qreason.errors import InputError
from qreason.inductionsettings import (
    InductionSettings,
    TreeOptions,
    input_names,
    make_settings,
    tube_inputs,
    validate,
)
from qreason.model import Constraint, QualitativeModel, Region, VariableInfo
from qreason.pade import PadeOptions, PadeResult, tube_derivative
from qreason.samples import Samples, wrap
from qreason.tubes import TubeIndex

__all__ = [
    "TreeOptions",
    "InductionSettings",
    "Induction",
    "induce",
    "induce_full",
    "make_settings",
    "label_names",
]

_log = logging.getLogger(__name__)

#: Fewest samples that must get a significant label.
MIN_LABELLED = 10

@dataclass
class Induction:
    """The result of :func:`induce_full`: the model and what it was learned from.

    :param model: the induced model.
    :param samples: the samples used.
    :param labels: per sample, its class index into ``classes``, ``-1`` when unlabelled.
    :param classes: per class, its constraints.
    :param derivatives: ``(y, x)`` -> the tube regression result.
    :param settings: the settings used.
    :param index: the tubes over these samples kept for :meth:`extend` (built at its first call).
    """

    model: QualitativeModel
    samples: Samples
    labels: np.ndarray
    classes: list[tuple[Constraint, ...]]
    derivatives: dict[tuple[str, str], PadeResult]
    settings: InductionSettings
    index: TubeIndex | None = field(default=None, compare=False, repr=False)
    held: HeldRows | None = field(default=None, compare=False, repr=False)
    __transient__ = ("index", "held")  # rebuilt by the next extend: not part of a saved state

    def __getstate__(self) -> dict[str, object]:
        """The state pickled: everything but the tubes kept for :meth:`extend`."""
        return {k: v for k, v in self.__dict__.items() if k not in self.__transient__}

    def refine(self, more: Samples, rng: np.random.Generator | None = None) -> Induction:
        """Induce again from these samples and ``more`` with the same settings (one call).

        :param more: new samples with the same columns.
        :param rng: the source of the tree's tie-breaking.
        """
        return induce_full(self.samples.concat(more), self.settings, rng)

    def extend(
        self, more: Samples, rng: np.random.Generator | None = None, agreement: float | None = None
    ) -> Induction:
        """Refine incrementally: label only the new samples, then learn the regions from all labels.

        The new samples' tubes draw on every sample, old and new; the old samples keep their
        labels (a sample's label depends on its neighbourhood only, which new samples elsewhere do
        not change). The cost grows with the new samples, not with all of them, plus one tree fit.
        Same result as :meth:`refine` up to the old samples' labels.

        :param more: new samples with the same columns.
        :param rng: the source of the tree's tie-breaking.
        :param agreement: if given, keep the current regions (no tree fit) when at least this share
            of the new labelled samples already carries the constraints the current model gives at
            their place, or none of them is labelled (late in a run, an episode that repeats a
            remembered plan often adds no label): the evidence does not disagree with the model,
            so there is nothing to refine.
        """
        more = self.new_evidence(more)
        if len(more) == 0:
            return self
        samples = self.samples.concat(more)  # both checked when they were made: the join needs no check
        index = self._index(samples)
        if index is None:
            new = _derivatives(samples, self.settings, rows=np.arange(len(self.samples), len(samples)))
        else:
            index.add(tube_inputs(more, self.settings))
            new = {(y, x): index.derivative(samples[y], input_names(self.settings).index(x), len(self.samples))
                   for x in self.settings.x for y in self.settings.y}
        derivatives = {
            pair: PadeResult(
                slope=np.concatenate([old.slope, new[pair].slope]),
                pvalue=np.concatenate([old.pvalue, new[pair].pvalue]),
                sign=np.concatenate([old.sign, new[pair].sign]),
            )
            for pair, old in self.derivatives.items()
        }
        labels, classes = _classes(derivatives, self.settings)
        if agreement is not None and self._agrees(more, labels[len(self.samples):], classes, agreement):
            return Induction(self.model, samples, labels, classes, derivatives, self.settings, index, self.held)
        return replace(_from_labels(samples, self.settings, derivatives, labels, classes, rng), index=index,
                       held=self.held)

    def new_evidence(self, more: Samples) -> Samples:
        """The rows of ``more`` that copy no sample held (nor an earlier row of ``more``).

        A copy (the same control, conditions and acceleration, to the last bit) is no new
        evidence: a remembered plan repeated on a deterministic plant gives the same samples in
        every episode. Kept, the copies would fill the tubes of each other's labels, and a wrong
        label somewhere on the path would gain a sample with every repeat until the tree gave it a
        region of its own. A noisy plant never repeats itself, so nothing is dropped there.
        """
        held = self.held
        if held is None or held.n != len(self.samples):  # none yet, or moved on by a later extend of these
            held = HeldRows(set(_row_keys(self.samples, self.settings)), len(self.samples))
        keep = _unseen(_row_keys(more, self.settings), held.keys)
        held.n = len(self.samples) + int(keep.sum())  # now the rows of the extended samples
        self.held = held
        return more if keep.all() else more.take(np.flatnonzero(keep))

    def _index(self, samples: Samples) -> TubeIndex | None:
        """The tubes over these samples, to be extended to ``samples`` (built when missing or taken on by
        a later :meth:`extend`); ``None`` where the options need labelling from scratch."""
        groups = samples[self.settings.groups] if self.settings.groups is not None else None
        if not TubeIndex.supports(self.settings.pade, groups):
            return None
        if self.index is not None and self.index.n == len(self.samples):
            return self.index
        index = TubeIndex([self.settings.circular.get(n) for n in input_names(self.settings)], self.settings.pade)
        index.add(tube_inputs(self.samples, self.settings))
        return index

    def _agrees(self, more: Samples, labels: np.ndarray, classes: list[tuple[Constraint, ...]],
                share: float) -> bool:
        """Whether at least ``share`` of the labelled new samples carry the model's constraints there
        (always, for ``share <= 0``: the caller checks the model itself)."""
        if share <= 0:
            return True
        hits, total = _agreement(self.model, more, labels, classes, self.settings)
        return hits >= share * total  # no new label (a path repeated exactly): nothing to refine either

    def agreement(self, model: QualitativeModel) -> float:
        """The share of the labelled samples whose constraints ``model`` gives at their place.

        A check of a model against evidence it was not learned from (e.g. a transferred model
        against a changed plant's samples); ``nan`` when no sample is labelled.
        """
        hits, total = _agreement(model, self.samples, self.labels, self.classes, self.settings)
        return hits / total if total else math.nan

    def boundary_support(self) -> list[tuple[str, float, float]]:
        """``(variable, boundary, gap)`` for every region boundary of the model.

        ``gap`` is the width of the stretch without labelled samples that the boundary lies in:
        the distance from the nearest labelled sample below it to the nearest above (the short
        way round for a circular variable). A boundary in a wide gap was placed by the tree in
        the middle of nowhere; the data do not say where the constraint changes.
        """
        out = []
        labelled = self.labels >= 0
        for name in self.model.relevant:
            x = np.asarray(self.samples[name], dtype=float)[labelled]
            period = self.settings.circular.get(name)
            if period is not None:
                x = wrap(x, period)
            x = np.sort(x)
            wraps = period is not None and len(x) > 0  # past the last sample comes the first, a period on
            for b in self.model.boundaries(name):
                below, above = x[x < b], x[x >= b]
                lo = below[-1] if len(below) else (x[-1] - period if wraps else -math.inf)
                hi = above[0] if len(above) else (x[0] + period if wraps else math.inf)
                out.append((name, float(b), float(hi - lo)))
        return out

    def relearned(self, rng: np.random.Generator | None = None) -> Induction:
        """The regions learned again from every label (the samples' labels unchanged)."""
        return replace(_from_labels(self.samples, self.settings, self.derivatives, self.labels, self.classes, rng),
                       index=self.index, held=self.held)

    def with_model(self, model: QualitativeModel) -> Induction:
        """The same samples and labels, standing by ``model`` (kept when the labels agree with it)."""
        return Induction(model, self.samples, self.labels, self.classes, self.derivatives, self.settings, self.index,
                         self.held)


@dataclass
class HeldRows:
    """The rows of ``n`` samples as :func:`_row_keys` (shared along a chain of extends, like the tubes).

    :param keys: the rows' keys.
    :param n: the number of samples they are the rows of.
    """

    keys: set[bytes]
    n: int


def _row_keys(samples: Samples, settings: InductionSettings) -> list[bytes]:
    """Each sample's values of the columns induction reads (its group too, where Padé uses groups), as
    bytes: equal for copies only."""
    columns = [*input_names(settings), *settings.y, *([settings.groups] if settings.groups is not None else [])]
    rows = np.ascontiguousarray(np.column_stack([np.asarray(samples[n], dtype=float) for n in columns]))
    return [row.tobytes() for row in rows]


def _unseen(keys: list[bytes], seen: set[bytes]) -> np.ndarray:
    """Which of ``keys`` are in ``seen`` neither before nor earlier in ``keys``; adds them to ``seen``."""
    keep = np.zeros(len(keys), dtype=bool)
    for i, key in enumerate(keys):
        if key not in seen:
            seen.add(key)
            keep[i] = True
    return keep


def _agreement(model: QualitativeModel, samples: Samples, labels: np.ndarray,
               classes: list[tuple[Constraint, ...]], settings: InductionSettings) -> tuple[int, int]:
    """``(agreeing, labelled)``: labelled samples, and those whose class is ``model``'s at their place."""
    names = list(settings.c)
    hits = total = 0
    for i in np.flatnonzero(labels >= 0):
        values = {}
        for n in names:
            v = float(samples[n][i])
            period = settings.circular.get(n)
            values[n] = float(wrap(v, period)) if period is not None else v
        region = model.region_of(values)
        total += 1
        hits += region is not None and region.constraints == classes[labels[i]]
    return hits, total


def label_names(classes: Sequence[tuple[Constraint, ...]]) -> list[str]:
    """Orange-style names of the classes: ``Q(+x,-y)`` (one dependent) or the constraints joined."""
    names = []
    for cons in classes:
        if len({c.dependent for c in cons}) == 1:
            names.append("Q(" + ",".join(("+" if c.sign > 0 else "-") + c.action for c in cons) + ")")
        else:
            names.append("; ".join(str(c) for c in cons))
    return names


def _region_key(region: Region, names: Sequence[str]) -> tuple:
    key = []
    for name in names:
        low, high = region.conditions.get(name, (None, None))
        wraps = low is not None and high is not None and low > high
        key.append((int(wraps), -math.inf if low is None else low))
    return tuple(key)


def _derivatives(
    samples: Samples, settings: InductionSettings, rows: np.ndarray | None = None
) -> dict[tuple[str, str], PadeResult]:
    """Padé on every ``(y, x)`` pair (at ``rows`` only, when given; tubes draw on every sample)."""
    inputs = input_names(settings)
    matrix = tube_inputs(samples, settings)
    periods = [settings.circular.get(n) for n in inputs]
    groups = samples[settings.groups] if settings.groups is not None else None
    derivatives = {}
    for x in settings.x:
        for y in settings.y:
            derivatives[(y, x)] = tube_derivative(
                matrix, samples[y], inputs.index(x), periods, settings.pade, groups, rows=rows
            )
    return derivatives


def _classes(
    derivatives: dict[tuple[str, str], PadeResult], settings: InductionSettings
) -> tuple[np.ndarray, list[tuple[Constraint, ...]]]:
    """The class index of each sample (``-1``: unlabelled) and the constraints of each class."""
    pairs = [(y, x) for x in settings.x for y in settings.y]
    sign_matrix = np.column_stack([derivatives[p].sign for p in pairs])
    labelled = np.all(sign_matrix != 0, axis=1)
    # each row of signs (+-1) as an integer, the first pair the most significant bit: a 1-D unique
    # sorts them as np.unique(rows, axis=0) would, at a fraction of its cost
    k = sign_matrix.shape[1]
    weights = 2 ** np.arange(k - 1, -1, -1, dtype=np.int64)
    codes = (sign_matrix[labelled] > 0).astype(np.int64) @ weights
    key_codes, inverse = np.unique(codes, return_inverse=True)
    keys = np.where((key_codes[:, None] // weights[None, :]) % 2 == 1, 1, -1)
    classes = [
        tuple(sorted(Constraint(y, x, int(s)) for (y, x), s in zip(pairs, row, strict=True))) for row in keys
    ]
    labels = np.full(len(sign_matrix), -1, dtype=np.int64)
    labels[labelled] = np.asarray(inverse).ravel()
    return labels, classes


def _label(
    samples: Samples, settings: InductionSettings
) -> tuple[dict[tuple[str, str], PadeResult], np.ndarray, list[tuple[Constraint, ...]]]:
    """Padé on every ``(y, x)`` pair; the class index of each sample (``-1``: unlabelled)."""
    derivatives = _derivatives(samples, settings)
    labels, classes = _classes(derivatives, settings)
    return derivatives, labels, classes


def induce_full(
    samples: Samples, settings: InductionSettings, rng: np.random.Generator | None = None
) -> Induction:
    """Induce a qualitative model and keep what it was learned from (see :func:`induce`).

    :param samples: the samples.
    :param settings: variables and method settings.
    :param rng: the source of the tree's tie-breaking (default: a fixed seed).
    :raises InputError: unknown or constant columns, too few samples, or too few labels.

    A sample that copies an earlier one is left out (:meth:`Induction.new_evidence`).
    """
    validate(samples, settings)
    samples = _without_copies(samples, settings)
    derivatives, labels, classes = _label(samples, settings)
    return _from_labels(samples, settings, derivatives, labels, classes, rng)


def _without_copies(samples: Samples, settings: InductionSettings) -> Samples:
    """``samples`` without the rows that copy an earlier row (:func:`_row_keys`)."""
    keep = _unseen(_row_keys(samples, settings), set())
    return samples if keep.all() else samples.take(np.flatnonzero(keep))


def _from_labels(
    samples: Samples,
    settings: InductionSettings,
    derivatives: dict[tuple[str, str], PadeResult],
    labels: np.ndarray,
    classes: list[tuple[Constraint, ...]],
    rng: np.random.Generator | None,
) -> Induction:
    """The regions classifier on labelled samples, and the model from its leaves."""
    labelled = labels >= 0
    n_lab = int(labelled.sum())
    if n_lab < MIN_LABELLED:
        raise InputError(
            f"only {n_lab} of {len(samples)} samples got a significant derivative sign; collect more "
            "samples (or raise the significance level)"
        )
    names = list(settings.c)
    periods = [settings.circular.get(n) for n in names]
    cond = samples.matrix(names)
    spans = []
    for j, p in enumerate(periods):
        if p is not None:
            cond[:, j] = wrap(cond[:, j], p)
            spans.append((-0.5 * p, 0.5 * p))
        else:
            spans.append((-math.inf, math.inf))
    if len(classes) == 1:
        boxes = [([list(s) for s in spans], 0)]
    else:
        seed = int((rng or np.random.default_rng(0)).integers(2**31 - 1))
        rows = np.flatnonzero(labelled)
        cap = settings.tree.max_samples
        if cap is not None and len(rows) > cap:
            rows = rows[np.linspace(0, len(rows) - 1, cap).astype(np.int64)]
        from sklearn.tree import DecisionTreeClassifier  # imported here: scikit-learn's import is slow

        tree = DecisionTreeClassifier(
            ccp_alpha=settings.tree.ccp_alpha,
            min_samples_leaf=max(1, int(settings.tree.min_samples_leaf * len(rows))),
            max_depth=settings.tree.max_depth,
            random_state=seed,
        )
        tree.fit(cond[rows], labels[rows])
        boxes = [(box, int(tree.classes_[c])) for box, c in leaf_boxes(tree, spans)]
    regions = [Region(conditions(box, names, periods), classes[c]) for box, c in merge(boxes, periods)]
    regions.sort(key=lambda r: _region_key(r, names))
    relevant = [n for n in names if any(n in r.conditions for r in regions)]
    variables = {}
    for n in names:
        period = settings.circular.get(n)
        default_unit = "rad" if period is not None and abs(period - 2 * math.pi) < 1e-9 else ""
        variables[n] = VariableInfo(settings.units.get(n, default_unit), period)
    model = QualitativeModel(regions, variables, relevant)
    _log.info("induced %d regions from %d samples (%d labelled); relevant: %s",
              len(regions), len(samples), n_lab, ", ".join(relevant) or "none")
    return Induction(model, samples, labels, classes, derivatives, settings)


def induce(
    samples: Samples,
    x: Sequence[str],
    y: Sequence[str],
    c: Sequence[str],
    circular: Mapping[str, float] | Sequence[str] | None = None,
    rng: np.random.Generator | None = None,
    *,
    units: Mapping[str, str] | None = None,
    pade: PadeOptions | None = None,
    tree: TreeOptions | None = None,
    groups: str | None = None,
) -> QualitativeModel:
    """Induce the qualitative model: which ``y = Q+-(x)`` hold in which region of ``c``.

    :param samples: the samples.
    :param x: the action variables.
    :param y: the dependent variables.
    :param c: the conditional variables (the region conditions are on these).
    :param circular: circular variables, as name -> period, or names (period ``2 pi``).
    :param rng: the source of the tree's tie-breaking.
    :param units: variable -> unit, for the text.
    :param pade: tube regression settings.
    :param tree: region classifier settings.
    :param groups: the column of group ids (constant-force segments) for group exclusion.
    :raises InputError: unknown or constant columns, too few samples, or too few labels.
    """
    settings = make_settings(x, y, c, circular, units=units, pade=pade, tree=tree, groups=groups)
    return induce_full(samples, settings, rng).model

