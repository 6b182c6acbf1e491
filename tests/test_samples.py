"""Samples: validation, CSV/NPZ files, random schedules, samples from positions."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from qreason.errors import InputError
from qreason.samples import (
    CLIP_FRACTION,
    Samples,
    random_schedule,
    samples_from_positions,
    wrap,
)


def _samples(n: int = 50, seed: int = 0) -> Samples:
    rng = np.random.default_rng(seed)
    return Samples({"F": rng.uniform(-1, 1, n), "theta": rng.uniform(-3, 3, n), "y": rng.normal(size=n)})


# -- validation ---------------------------------------------------------------------------------
def test_nan_and_inf_rows_are_rejected_naming_row_and_column():
    cols = {"a": np.arange(5.0), "b": np.array([0.0, 1.0, np.nan, 3.0, np.inf])}
    with pytest.raises(InputError, match=r"2 sample row\(s\).*row 2.*columns b"):
        Samples(cols)


@pytest.mark.parametrize(
    ("columns", "message"),
    [
        ({}, "at least one"),
        ({"a": np.zeros(3), "b": np.zeros(4)}, "has 4 values"),
        ({"a": np.zeros((3, 2))}, "must be 1-D"),
        ({"a": ["x", "y"]}, "not numeric"),
        ({"": np.zeros(2)}, "non-empty"),
        ({"a,b": np.zeros(2)}, "without commas"),
    ],
)
def test_malformed_columns_are_rejected(columns, message):
    with pytest.raises(InputError, match=message):
        Samples(columns)


def test_unknown_and_constant_columns():
    s = Samples({"a": np.arange(4.0), "c": np.full(4, 2.5)})
    with pytest.raises(InputError, match=r"unknown column 'z'.*a, c"):
        s["z"]
    with pytest.raises(InputError, match="'c' is constant"):
        s.require(["a", "c"])
    s.require(["a", "c"], varying=False)  # existence only


def test_take_concat_and_matrix():
    s = _samples(10)
    both = s.concat(s.take(np.arange(3)))
    assert len(both) == 13
    np.testing.assert_array_equal(both["F"][10:], s["F"][:3])
    assert both.matrix(["theta", "F"]).shape == (13, 2)
    with pytest.raises(InputError, match="cannot join"):
        s.concat(Samples({"F": np.zeros(2)}))


# -- files --------------------------------------------------------------------------------------
@pytest.mark.parametrize("suffix", [".csv", ".npz"])
def test_file_round_trip_is_exact_and_atomic(tmp_path, suffix):
    s = _samples(40)
    path = s.save(tmp_path / f"samples{suffix}")
    back = Samples.load(path)
    assert back.names == s.names
    for name in s.names:
        np.testing.assert_array_equal(back[name], s[name])
    assert sorted(p.name for p in tmp_path.iterdir()) == [f"samples{suffix}"]  # no temporary left


def test_wrong_file_types_and_missing_files(tmp_path):
    with pytest.raises(InputError, match=r"must be \.csv or \.npz"):
        Samples.load(tmp_path / "samples.json")
    with pytest.raises(InputError, match="not found"):
        Samples.load(tmp_path / "missing.csv")
    with pytest.raises(InputError, match=r"use a \.csv or \.npz"):
        _samples().save(tmp_path / "samples.txt")
    assert list(tmp_path.iterdir()) == []
    broken = tmp_path / "broken.npz"
    broken.write_bytes(b"not a zip archive")
    with pytest.raises(InputError, match="not a valid .npz"):
        Samples.load(broken)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("", "empty"),
        ("a,b\n1,2\n3\n", "line 3: 1 values"),
        ("a,b\n1,x\n", "line 2: not a number"),
        ("a,a\n1,2\n", "duplicate"),
        ("a,b\n1,2\n,4\n", "NaN"),
        ("a,b\n1,nan\n", "NaN"),
    ],
)
def test_malformed_csv(tmp_path, text, message):
    path = tmp_path / "s.csv"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(InputError, match=message):
        Samples.load(path)


# -- experimentation ----------------------------------------------------------------------------
@settings(max_examples=60, deadline=None)
@given(st.floats(-1e4, 1e4, allow_nan=False), st.sampled_from([2 * math.pi, 360.0, 1.0]))
def test_wrap_lands_in_the_half_open_period(value, period):
    w = float(wrap(value, period))
    assert -period / 2 < w <= period / 2 + 1e-12
    assert math.isclose(math.remainder(w - value, period), 0.0, abs_tol=1e-9 * max(1.0, abs(value)))


def test_schedule_holds_20_to_500_ms_and_is_driven_by_the_generator():
    forces, segments = random_schedule(np.random.default_rng(3), 40, 300, 0.02, 100.0)
    assert forces.shape == segments.shape == (40, 300)
    assert np.all(np.abs(forces) <= 100.0)
    holds = []
    for e in range(40):
        _, counts = np.unique(segments[e], return_counts=True)
        holds.extend(counts[:-1])  # the last segment of an episode is cut by its end
        change = np.flatnonzero(np.diff(segments[e]))
        assert np.all(np.diff(forces[e])[np.setdiff1d(np.arange(299), change)] == 0)  # constant in a segment
    assert min(holds) == 1 and max(holds) == 25  # 20 ms .. 500 ms at 20 ms
    again, _ = random_schedule(np.random.default_rng(3), 40, 300, 0.02, 100.0)
    other, _ = random_schedule(np.random.default_rng(4), 40, 300, 0.02, 100.0)
    np.testing.assert_array_equal(forces, again)
    assert not np.array_equal(forces, other)
    with pytest.raises(InputError):
        random_schedule(np.random.default_rng(0), 0, 300, 0.02, 100.0)


def test_differencing_is_wrap_aware_and_pairs_the_averaged_force():
    dt, acc = 0.02, 3.0
    t = np.arange(301) * dt
    q_true = 3.0 + 2.0 * t + 0.5 * acc * t**2  # crosses +pi (and wraps) a few times
    forces = np.where(np.arange(300) < 150, 10.0, -10.0)
    s = samples_from_positions(wrap(q_true, 2 * math.pi), forces, dt, period=2 * math.pi,
                               action_name="F", position_name="q")
    assert len(s) == 299
    np.testing.assert_allclose(s["q_ddot"], acc, atol=1e-8)
    np.testing.assert_allclose(s["q_dot"], 2.0 + acc * t[1:300], atol=1e-9)  # the speed at t_k
    np.testing.assert_allclose(s["q"], wrap(q_true[1:300], 2 * math.pi))
    assert s["F"][148] == 10.0 and s["F"][149] == 0.0 and s["F"][150] == -10.0  # switch at k = 150


def test_samples_touching_the_speed_limit_are_dropped():
    dt = 0.02
    v = np.concatenate([np.linspace(0, 7, 100), np.full(50, 6.3)])  # reaches a 2 pi cap
    q = np.concatenate([[0.0], np.cumsum(v) * dt])
    s = samples_from_positions(q, np.zeros(150), dt, speed_limit=2 * math.pi)
    assert len(s) < 149
    assert np.all(np.abs(s["q_dot"]) < CLIP_FRACTION * 2 * math.pi)


def test_cartpole_acceleration_matches_the_dynamics_at_the_mid_step_state():
    import casadi as ca

    from sim.cartpole import CartPole, CartPoleParams, dynamics

    params = CartPoleParams()
    forces, _ = random_schedule(np.random.default_rng(2), 1, 300, params.dt_s, params.force_limit_n)
    states = CartPole(params).rollout(forces[0])
    s = samples_from_positions(states[:, 2], forces[0], params.dt_s, 2 * math.pi, params.max_speed_rad_s)
    k = s["step"].astype(int)
    avg = np.array([float(dynamics(ca.DM(states[i]), f, params)[3]) for i, f in zip(k, s["u"], strict=True)])
    new = np.array([float(dynamics(ca.DM(states[i]), forces[0][i], params)[3]) for i in k])
    switch = forces[0][k - 1] != forces[0][k]
    assert switch.sum() > 5
    err_avg = np.abs(s["q_ddot"] - avg)
    assert np.median(err_avg) < 0.05 and np.median(err_avg[switch]) < 0.1
    assert np.median(np.abs(s["q_ddot"] - new)[switch]) > 5 * np.median(err_avg[switch])


def test_concat_chains_grow_in_place_and_branches_stay_apart():
    """A chain of joins writes into one buffer's room; joining to an earlier result (a branch) never
    overwrites what a later one holds."""
    a = Samples({"x": np.arange(3.0), "y": np.ones(3)})
    more = Samples({"y": np.zeros(2), "x": np.array([10.0, 11.0])})
    b = a.concat(more)
    c = b.concat(more)
    assert np.shares_memory(b["x"], c["x"])  # the chain: no copy
    branch = b.concat(Samples({"x": np.array([-1.0]), "y": np.array([-2.0])}))
    np.testing.assert_array_equal(c["x"], [0, 1, 2, 10, 11, 10, 11])
    np.testing.assert_array_equal(branch["x"], [0, 1, 2, 10, 11, -1])
    np.testing.assert_array_equal(b["x"], [0, 1, 2, 10, 11])
    same = c.concat(Samples({"x": np.zeros(0), "y": np.zeros(0)}))  # an empty join, then two branches
    d, e = same.concat(more), c.concat(a)
    np.testing.assert_array_equal(d["x"][-2:], [10, 11])
    np.testing.assert_array_equal(e["x"][-3:], [0, 1, 2])
    long = a
    for _ in range(600):  # past the first room: the buffer grows
        long = long.concat(more)
    assert len(long) == 1203 and long["x"][-1] == 11.0 and list(a["x"]) == [0, 1, 2]
    with pytest.raises(InputError, match="cannot join"):
        a.concat(Samples({"x": np.ones(1)}))
