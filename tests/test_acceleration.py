"""Tests of the reachable-acceleration field."""

from __future__ import annotations

import math

import numpy as np
import pytest

from qreason.acceleration import AccelerationField, FieldSums
from qreason.errors import InputError


def _pendulum_like(n: int = 3000, seed: int = 0):
    """theta_ddot = 15 sin(theta) + 3 u, u in [-2, 2]: gravity beats the control past 23.6 deg."""
    rng = np.random.default_rng(seed)
    theta = rng.uniform(-math.pi, math.pi, n)
    u = rng.uniform(-2, 2, n)
    return theta, 15 * np.sin(theta) + 3 * u, u


def test_fit_recovers_per_bin_lines():
    theta, acc, u = _pendulum_like()
    field = AccelerationField.fit(theta, acc, u, (-2.0, 2.0), period=2 * math.pi, bins=72)
    for x in (-2.0, -0.3, 0.0, 1.0, 3.0):
        b0, b1 = field.line(x)
        assert b1 == pytest.approx(3.0, abs=0.05)
        assert b0 == pytest.approx(15 * math.sin(x), abs=0.7)  # within a 5-degree bin


def test_reachable_is_negative_where_gravity_wins():
    theta, acc, u = _pendulum_like()
    field = AccelerationField.fit(theta, acc, u, (-2.0, 2.0), period=2 * math.pi, bins=72)
    assert field.reachable(0.0, +1) == pytest.approx(6.0, abs=0.7)
    assert field.reachable(math.radians(60), -1) < 0  # cannot push back towards upright
    assert field.reachable(math.radians(60), +1) > 6.0  # gravity helps
    assert field.control_for(0.0, 3.0) == pytest.approx(1.0, abs=0.3)
    assert field.control_for(0.0, 100.0) == 2.0  # clipped to the control's range


def test_circular_bins_wrap_and_sparse_bins_borrow():
    theta, acc, u = _pendulum_like(200)
    field = AccelerationField.fit(theta, acc, u, (-2.0, 2.0), period=2 * math.pi, bins=72, min_samples=20)
    assert field.bin_of(math.pi) == field.bin_of(-math.pi + 1e-9)
    assert min(field.counts) >= 20  # every bin borrowed enough samples
    assert field.bin_of(3 * math.pi) == field.bin_of(math.pi)


def test_linear_position_bins_clip_at_the_ends():
    rng = np.random.default_rng(1)
    x = rng.uniform(0, 10, 500)
    u = rng.uniform(-1, 1, 500)
    field = AccelerationField.fit(x, -0.5 * x + 2 * u, u, (-1.0, 1.0), bins=10)
    assert field.bin_of(-5.0) == 0 and field.bin_of(50.0) == 9
    assert field.predict(9.5, 0.0) == pytest.approx(-0.5 * 9.5, abs=0.5)


def test_bad_samples_rejected():
    with pytest.raises(InputError, match="varying"):
        AccelerationField.fit(np.zeros(50), np.zeros(50), np.ones(50), (-1, 1))
    with pytest.raises(InputError, match="1-D"):
        AccelerationField.fit(np.zeros(50), np.zeros(49), np.ones(50), (-1, 1))


def test_field_sums_added_episode_by_episode_give_the_fit_on_all_samples():
    rng = np.random.default_rng(2)
    theta = rng.uniform(-math.pi, math.pi, 6000)
    u = rng.choice([-2.0, 2.0, 0.0], 6000) + rng.normal(0, 0.1, 6000)
    acc = -9.8 * np.sin(theta) + 3.0 * np.cos(theta) * u + rng.normal(0, 0.05, 6000)
    whole = AccelerationField.fit(theta, acc, u, (-2.0, 2.0), period=2 * math.pi)
    sums = None
    for stop in range(300, 6001, 300):
        sums = FieldSums.brought_up(sums, theta[:stop], acc[:stop], u[:stop], (-2.0, 2.0), 2 * math.pi)
    assert sums is not None and sums.n == 6000
    part = sums.field()
    np.testing.assert_allclose(part.b0, whole.b0, rtol=0, atol=1e-9)
    np.testing.assert_allclose(part.b1, whole.b1, rtol=0, atol=1e-9)
    assert part.counts == whole.counts
    # the per-bin lines are least-squares fits in the control and the position: against numpy's on one
    # bin's samples, the position measured from the bin's centre (b0 is the line there)
    k = whole.bin_of(0.3)
    inside = np.array([whole.bin_of(t) for t in theta]) == k
    centre = whole.low + (k + 0.5) * whole.bin_width
    design = np.column_stack([np.ones(inside.sum()), u[inside], theta[inside] - centre])
    line = np.linalg.lstsq(design, acc[inside], rcond=None)[0]
    np.testing.assert_allclose([whole.b0[k], whole.b1[k]], line[:2], rtol=1e-9, atol=1e-9)


def test_field_sums_start_again_when_the_bins_change():
    x = np.linspace(0.0, 1.0, 200)
    u = np.tile([-1.0, 1.0], 100)
    sums = FieldSums.brought_up(None, x, 2 * u, u, (-1.0, 1.0))
    wider = np.concatenate([x, [3.0]])  # a linear position without bounds: its range sets the bins
    again = FieldSums.brought_up(sums, wider, 2 * np.append(u, 1.0), np.append(u, 1.0), (-1.0, 1.0))
    assert again is not sums and again.n == 201 and again.bin_width > sums.bin_width
    same = FieldSums.brought_up(again, wider, 2 * np.append(u, 1.0), np.append(u, 1.0), (-1.0, 1.0))
    assert same is again and same.n == 201


def test_a_bin_with_enough_samples_has_the_line_of_its_own_sums():
    rng = np.random.default_rng(8)
    theta = rng.uniform(-math.pi, math.pi, 3000)
    u = rng.choice([-2.0, 2.0], 3000)
    acc = -9.8 * np.sin(theta) + 3.0 * u + rng.normal(0, 0.05, 3000)
    sums = FieldSums.brought_up(None, theta, acc, u, (-2.0, 2.0), 2 * math.pi)
    field = sums.field()
    for b in range(field.bins):
        assert (field.b0[b], field.b1[b]) == pytest.approx(sums._line([b], b), rel=1e-12, abs=1e-12)


@pytest.mark.parametrize("limits, values", [((-1.0, 1.0), (0.999999, 1.0)), ((-100.0, 100.0), (99.999, 100.0)),
                                            ((-math.inf, math.inf), (0.0, 1.0))])
def test_a_small_spread_of_the_control_or_unbounded_limits_keep_the_slope(limits, values):
    """The sums are taken from each bin's first control: a spread of 1e-6 of the range still gives the line."""
    rng = np.random.default_rng(9)
    theta = rng.uniform(-math.pi, math.pi, 4000)
    u = rng.choice(values, 4000)
    field = AccelerationField.fit(theta, 3.0 * u - 1.0, u, limits, period=2 * math.pi)
    np.testing.assert_allclose(field.b1, 3.0, atol=1e-6)
    np.testing.assert_allclose(field.b0, -1.0, atol=1e-5)


def test_sums_from_a_checkpoint_of_an_earlier_version_are_built_again():
    """Sums saved by a version that kept them otherwise (no position sums, or no per-bin reference) are
    not reused."""
    theta = np.linspace(-3.0, 3.0, 400)
    u = np.tile([-1.0, 1.0], 200)
    sums = FieldSums.brought_up(None, theta, 2 * u, u, (-1.0, 1.0), 2 * math.pi)
    for dropped in ("ref", "psums"):
        old = object.__new__(FieldSums)
        old.__dict__.update({k: v for k, v in sums.__dict__.items() if k != dropped})  # as the loader rebuilds it
        again = FieldSums.brought_up(old, theta, 2 * u, u, (-1.0, 1.0), 2 * math.pi)
        assert again is not old and again.n == 400 and again.field() == sums.field()


def test_a_control_correlated_with_the_position_in_a_bin_is_not_given_the_position_s_effect():
    """Held random controls are correlated with where the position is within a bin: the line in ``u``
    alone then gives the control gravity's gradient there; the fit with the position term does not."""
    rng = np.random.default_rng(12)
    theta = rng.uniform(-math.pi, math.pi, 4000)
    width = 2 * math.pi / 36
    q = theta - (-math.pi + (np.floor((theta + math.pi) / width) + 0.5) * width)  # from the bin's centre
    u = np.where(rng.random(4000) < 0.8, 2.0 * np.sign(q), rng.uniform(-2, 2, 4000))
    acc = 15 * np.sin(theta) + 3 * u
    field = AccelerationField.fit(theta, acc, u, (-2.0, 2.0), period=2 * math.pi)
    np.testing.assert_allclose(field.b1, 3.0, atol=0.01)  # gravity's curvature within a bin is left
    for x in (-0.1, 0.05, 2.0):  # b0: the line at the bin's centre
        k = field.bin_of(x)
        centre = -math.pi + (k + 0.5) * width
        assert field.b0[k] == pytest.approx(15 * math.sin(centre), abs=0.02)
    near_top = np.abs(theta) < width / 2  # the line in u alone is far off there: the test means something
    line = np.linalg.lstsq(np.column_stack([np.ones(near_top.sum()), u[near_top]]), acc[near_top], rcond=None)[0]
    assert abs(line[1] - 3.0) > 0.2


def test_a_position_the_control_explains_falls_back_to_the_line_in_the_control():
    """Where the position within a bin is all but a function of the control, the position term is not
    fitted (it could not be told from the control's effect): the line in ``u`` alone, as before."""
    theta = np.linspace(-math.pi + 1e-6, math.pi - 1e-6, 3600)
    width = 2 * math.pi / 36
    q = theta - (-math.pi + (np.floor((theta + math.pi) / width) + 0.5) * width)
    u = 2.0 * q / (width / 2)  # the control is the position within the bin
    acc = 1.0 + 3.0 * u
    field = AccelerationField.fit(theta, acc, u, (-2.0, 2.0), period=2 * math.pi)
    np.testing.assert_allclose(field.b1, 3.0, atol=1e-6)
    np.testing.assert_allclose(field.b0, 1.0, atol=1e-6)


def test_the_position_term_is_left_out_where_noise_hides_the_position_s_effect():
    """Where the acceleration's change across a bin is small beside its noise, the position term is not
    significant and the line in ``u`` alone stands (it would only add variance to the slope); with the
    same samples noise-free it is fitted."""
    rng = np.random.default_rng(13)
    theta = rng.uniform(-math.pi, math.pi, 3000)
    u = rng.uniform(-2, 2, 3000)
    clean = 0.01 * theta + 3 * u  # a gradient of 0.01 per rad: 0.002 across a bin
    noisy = clean + rng.normal(0, 1.0, 3000)
    sums = FieldSums.brought_up(None, theta, noisy, u, (-2.0, 2.0), 2 * math.pi)
    field = sums.field()
    alone = 0
    for b in range(field.bins):  # a bin's line in u alone, but where chance makes the term significant (5%)
        inside = np.floor((theta + math.pi) / field.bin_width).astype(int) % field.bins == b
        line = np.polyfit(u[inside], noisy[inside], 1)
        alone += field.b1[b] == pytest.approx(line[0], rel=1e-9)
    assert alone >= 0.85 * field.bins
    exact = FieldSums.brought_up(None, theta, clean, u, (-2.0, 2.0), 2 * math.pi).field()
    k = exact.bin_of(1.0)
    assert exact.b0[k] == pytest.approx(0.01 * (exact.low + (k + 0.5) * exact.bin_width), abs=1e-9)
