"""A fitted decision tree as operating regions: its leaves as boxes, merged, turned into conditions.

The tree over the conditional variables (:mod:`qreason.regions`) splits the space into boxes,
one per leaf (:func:`leaf_boxes`). Boxes of the same class that share a whole face are merged
(:func:`merge`), across the cut of a circular variable too (:func:`merge_line`), and each box
becomes the conditions of a region (:func:`conditions`: a full-range interval is no condition; a
circular one is wrapped into ``(-period/2, period/2]``, written ``low > high`` when it wraps).

>>> merge_line([[-3.0, -1.0], [-1.0, 2.0]], None)
[[-3.0, 2.0]]
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from qreason.samples import wrap

if TYPE_CHECKING:
    from sklearn.tree import DecisionTreeClassifier

__all__ = ["leaf_boxes", "merge_line", "merge", "conditions"]


def leaf_boxes(tree: DecisionTreeClassifier, spans: list[tuple[float, float]]) -> list[tuple[list, int]]:
    """Every leaf of a fitted tree as (per-feature ``[low, high]``, class index)."""
    t = tree.tree_
    out = []
    stack = [(0, [list(s) for s in spans])]
    while stack:
        node, box = stack.pop()
        if t.children_left[node] == -1:
            out.append((box, int(np.argmax(t.value[node][0]))))
            continue
        f, thr = int(t.feature[node]), float(t.threshold[node])
        left = [list(b) for b in box]
        right = [list(b) for b in box]
        left[f][1] = min(left[f][1], thr)
        right[f][0] = max(right[f][0], thr)
        stack.append((int(t.children_right[node]), right))
        stack.append((int(t.children_left[node]), left))
    return out


def merge_line(intervals: list[list[float]], period: float | None) -> list[list[float]]:
    """Join the abutting intervals of one line (disjoint, sorted by start); wrap when circular.

    A circular interval is ``[start, start + length]`` and may run past ``period / 2``.
    """
    out = [list(intervals[0])]
    for iv in intervals[1:]:
        if iv[0] == out[-1][1]:
            out[-1][1] = iv[1]
        else:
            out.append(list(iv))
    if period is not None and len(out) > 1:
        gap = (out[0][0] - out[-1][1]) % period
        if min(gap, period - gap) <= 1e-9 * period:  # the last one runs on into the first
            last = out.pop()
            out[0] = [last[0], last[0] + min(period, (last[1] - last[0]) + (out[0][1] - out[0][0]))]
    return out


def merge(boxes: list[tuple[list, int]], periods: list[float | None]) -> list[tuple[list, int]]:
    """Merge boxes of the same class that share a whole face, until no two do.

    Boxes of one class that agree on every interval but one lie on a line; their abutting
    intervals along it are joined (``O(n log n)`` per pass).
    """
    current = [(tuple(tuple(iv) for iv in box), cls) for box, cls in boxes]
    changed = True
    while changed:
        changed = False
        for d, period in enumerate(periods):
            lines: dict[tuple, list[tuple]] = {}
            for box, cls in current:
                lines.setdefault((cls, box[:d] + box[d + 1 :]), []).append(box)
            merged = []
            for (cls, _), members in lines.items():
                joined = merge_line(sorted([list(m[d]) for m in members]), period)
                changed |= len(joined) < len(members)
                template = members[0]
                merged += [(template[:d] + (tuple(iv),) + template[d + 1 :], cls) for iv in joined]
            current = merged
    return [([list(iv) for iv in box], cls) for box, cls in current]


def conditions(box: list, names: Sequence[str], periods: list[float | None]) -> dict:
    """Model conditions of a box: full-range intervals dropped, circular ones wrapped."""
    conds: dict[str, tuple[float | None, float | None]] = {}
    for (lo, hi), name, period in zip(box, names, periods, strict=True):
        if period is None:
            if math.isinf(lo) and math.isinf(hi):
                continue
            conds[name] = (None if math.isinf(lo) else lo, None if math.isinf(hi) else hi)
            continue
        if hi - lo >= period * (1 - 1e-9):
            continue
        half = 0.5 * period
        bounds = []
        for v in (lo, hi):
            w = float(wrap(v, period))
            bounds.append(None if abs(abs(w) - half) <= 1e-9 * period else w)
        conds[name] = (bounds[0], bounds[1])
    return conds
