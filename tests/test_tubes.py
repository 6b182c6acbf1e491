"""The incremental tubes (qreason.tubes) and the refinement built on them: the same labels as from scratch."""

from __future__ import annotations

import math

import numpy as np
import pytest

from qreason.pade import PadeOptions, tube_derivative
from qreason.regions import _derivatives, induce_full, make_settings
from qreason.samples import Samples
from qreason.tubes import TubeIndex

PERIODS = [None, 2 * math.pi, None]
GRID = np.linspace(-math.pi, math.pi, 400, endpoint=False)  # equal gaps: values on it never split one


def _data(rng: np.random.Generator, n: int, widen_at: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Force, angle (on GRID), speed in [-5, 5] with both ends in the first rows; a pendulum-like y."""
    force = rng.choice([-100.0, -30.0, 0.0, 30.0, 100.0], n)
    theta = rng.choice(GRID, n)
    theta[: len(GRID)] = GRID
    speed = rng.uniform(-5, 5, n)
    speed[:2] = [-5.0, 5.0]
    if widen_at is not None:
        speed[widen_at] = 7.0  # a new extreme: the scaling changes there
    y = -9.8 * np.sin(theta) + 0.02 * force * np.cos(theta) + 0.1 * speed + rng.normal(0, 0.05, n)
    return np.column_stack([force, theta, speed]), y


def _assert_same(a, b) -> None:
    np.testing.assert_array_equal(a.sign, b.sign)
    np.testing.assert_array_equal(a.slope, b.slope)
    np.testing.assert_array_equal(a.pvalue, b.pvalue)


@pytest.mark.parametrize("widen_at", [None, 2600])
def test_index_labels_new_rows_as_tube_regression_over_all_samples(widen_at):
    rng = np.random.default_rng(3)
    inputs, y = _data(rng, 4000, widen_at)
    opts = PadeOptions()
    index = TubeIndex(PERIODS, opts)
    index.add(inputs[:1000])
    for start in range(1000, 4000, 300):
        stop = min(start + 300, 4000)
        index.add(inputs[start:stop])
        got = index.derivative(y[:stop], 0, start)
        want = tube_derivative(inputs[:stop], y[:stop], 0, PERIODS, opts, rows=np.arange(start, stop))
        _assert_same(got, want)
        assert np.count_nonzero(got.sign) > 0.5 * (stop - start)  # the comparison is not between empties
    assert index.n == 4000
    # the speed's new extreme re-scales everything once; otherwise the first scaling holds to the end
    assert index.rebuilds == (1 if widen_at is None else 2)
    assert len(index._runs[0].runs) > 1  # the trees of several runs answered the tubes


def test_a_value_in_the_largest_gap_of_a_circular_input_rescales():
    rng = np.random.default_rng(4)
    inputs, _ = _data(rng, 1200)
    inputs[:, 1] = np.where(np.abs(inputs[:, 1]) < 0.5, 1.0, inputs[:, 1])  # a gap around 0
    index = TubeIndex(PERIODS, PadeOptions())
    index.add(inputs)
    index.add(inputs[:50])  # old values again: the scaling holds
    assert index.rebuilds == 1
    more = inputs[:10].copy()
    more[:, 1] = 0.1  # inside the gap: the shortest arc holding every angle is longer now
    index.add(more)
    assert index.rebuilds == 2


def test_unsupported_options_are_refused_by_supports():
    assert TubeIndex.supports(PadeOptions(), None)
    assert not TubeIndex.supports(PadeOptions(dependent_in_tube=True), None)
    assert not TubeIndex.supports(PadeOptions(exclude_own_group=True), np.zeros(3))


def _samples(inputs: np.ndarray, y: np.ndarray) -> Samples:
    return Samples({"F": inputs[:, 0], "theta": inputs[:, 1], "theta_dot": inputs[:, 2], "theta_ddot": y})


def test_extend_labels_as_from_scratch_and_a_stale_index_is_rebuilt():
    rng = np.random.default_rng(5)
    inputs, y = _data(rng, 3000)
    settings = make_settings(["F"], ["theta_ddot"], ["theta", "theta_dot"], ["theta"])
    first = induce_full(_samples(inputs[:1500], y[:1500]), settings, np.random.default_rng(0))
    more1, more2 = _samples(inputs[1500:2200], y[1500:2200]), _samples(inputs[2200:], y[2200:])
    second = first.extend(more1, np.random.default_rng(0))
    third = second.extend(more2, np.random.default_rng(0))
    assert third.index is not None and third.index is second.index and third.index.n == 3000
    pair = ("theta_ddot", "F")
    # each episode's new samples are labelled from tubes over every sample at that time
    want = [_derivatives(_samples(inputs[:stop], y[:stop]), settings, rows=np.arange(start, stop))[pair]
            for start, stop in ((1500, 2200), (2200, 3000))]
    got = third.derivatives[pair]
    np.testing.assert_array_equal(got.sign[1500:], np.concatenate([w.sign for w in want]))
    np.testing.assert_array_equal(got.slope[1500:], np.concatenate([w.slope for w in want]))
    # ``second``'s index has moved on to 3000 samples: extending ``second`` again builds its own
    again = second.extend(more2, np.random.default_rng(0))
    assert again.index is not second.index
    np.testing.assert_array_equal(again.derivatives[("theta_ddot", "F")].sign, got.sign)
    np.testing.assert_array_equal(again.labels, third.labels)


def test_extend_without_a_new_label_keeps_the_regions():
    """Samples that get no significant label cannot disagree with the model: no tree is fitted."""
    rng = np.random.default_rng(6)
    inputs, y = _data(rng, 1500)
    settings = make_settings(["F"], ["theta_ddot"], ["theta", "theta_dot"], ["theta"])
    induction = induce_full(_samples(inputs, y), settings, np.random.default_rng(0))
    more = _samples(inputs[:40], y[:40])
    assert induction._agrees(more, np.full(40, -1), induction.classes, 0.98)
    assert len(induction.classes) == 2
    right = np.array([induction.classes.index(induction.model.region_of(
        {"theta": float(t), "theta_dot": float(v)}).constraints) for t, v in inputs[:40, 1:]])
    assert induction._agrees(more, right, induction.classes, 0.98)
    assert not induction._agrees(more, 1 - right, induction.classes, 0.98)


def test_adding_no_rows_changes_nothing():
    rng = np.random.default_rng(7)
    inputs, y = _data(rng, 1200)
    index = TubeIndex(PERIODS, PadeOptions())
    index.add(inputs[:0])
    assert index.n == 0
    index.add(inputs[:1000])
    index.add(inputs[:0])
    index.add(inputs[1000:])
    want = tube_derivative(inputs, y, 0, PERIODS, PadeOptions(), rows=np.arange(1000, 1200))
    _assert_same(index.derivative(y, 0, 1000), want)
