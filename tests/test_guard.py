"""The wall guard: which positions have walls, the line it brakes by, when it brakes, and safe experiments."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from qreason.domains import get_task
from qreason.experiment import random_episode
from qreason.guard import Guard, Response, walls_of


def test_walls_are_the_bounded_positions_of_a_task_whose_terminations_fail():
    track = get_task("cartpole-track")
    (wall,) = walls_of(track)
    assert (wall.position, wall.velocity, wall.low, wall.high) == ("x", "x_dot", -2.4, 2.4)
    assert wall.margin == pytest.approx(0.1)  # two bands of 0.05 m
    assert walls_of(get_task("cartpole")) == []  # theta is circular: no wall
    assert walls_of(dataclasses.replace(track, termination="success")) == []  # an end that is a goal is no wall


def test_the_response_line_is_least_squares():
    rng = np.random.default_rng(0)
    u = rng.uniform(-100, 100, 500)
    acc = 0.3 + 0.095 * u + rng.normal(0, 0.2, 500)
    a, b = Response().add(u[:250], acc[:250]).add(u[250:], acc[250:]).line
    assert a == pytest.approx(0.3, abs=0.05) and b == pytest.approx(0.095, abs=0.002)
    assert Response().add(np.array([5.0]), np.array([1.0])).line == (0.0, 0.2)  # one force: through the origin
    assert Response().add(np.zeros(9), np.ones(9)).line is None  # no force seen: no slope


def _guard(b: float = 0.1) -> Guard:
    guard = Guard.of(get_task("cartpole-track"))
    guard.responses["x"] = Response().add(np.array([-100.0, 100.0]), np.array([-100 * b, 100 * b]))
    return guard


def _obs(x: float, v: float) -> np.ndarray:
    return np.array([0.0, 0.0, x, v])


def test_it_brakes_only_a_position_heading_into_its_wall_too_fast_to_stop():
    guard = _guard()  # 100 N gives 10 m/s^2
    assert guard.check(_obs(0.0, 3.0)) is None  # the middle: 0.67 m to stop, 2.3 m of room
    assert guard.check(_obs(2.0, -3.0)) is None  # heading away
    assert guard.check(_obs(1.6, 3.0)) == -100.0  # 0.7 m of room, 0.675 m to stop + a step's travel
    assert guard.check(_obs(1.9, 0.5)) == -100.0  # still heading in: it keeps braking
    assert guard.check(_obs(1.9, -0.1)) is None  # turned: released
    assert guard.check(_obs(-2.2, -1.0)) is None  # 0.1 m of room, 0.075 m to stop + 0.02 m of travel
    assert guard.check(_obs(-2.2, -1.5)) == 100.0  # 0.17 m to stop: the lower wall, pushed up
    assert guard.overrides == 3
    assert _guard().check(_obs(-0.5, 6.0)) == -100.0  # left of the middle, racing for the upper wall: 2.8 m to stop
    assert _guard(-0.1).check(_obs(1.6, 3.0)) == 100.0  # a control that acts the other way brakes the other way


def test_without_a_line_it_does_nothing():
    guard = Guard.of(get_task("cartpole-track"))
    assert guard.check(_obs(2.3, 5.0)) is None


def test_guarded_first_experiments_stay_on_the_track_and_unguarded_ones_leave_it():
    task = get_task("cartpole-track-short")
    plant = task.make_plant()
    left = 0
    for seed in range(12):  # each a run's very first experiment: a guard that has seen nothing
        guard = Guard.of(task)
        trace, segments = random_episode(task, plant, np.random.default_rng(seed), guard=guard)
        assert not trace.terminated and np.abs(trace.observations[:, 2]).max() <= 1.0
        assert len(segments) == len(trace.controls) and np.all(np.diff(segments) >= 0)
        changed = np.flatnonzero(np.diff(trace.controls[:, 0]) != 0) + 1
        assert np.array_equal(np.flatnonzero(np.diff(segments)) + 1, changed)  # one segment per held value
        bare, _ = random_episode(task, plant, np.random.default_rng(seed))
        left += bare.terminated
        line = guard.line("x")
        assert line is not None and line[1] == pytest.approx(1 / 11, rel=0.2)
        assert "x" not in guard.responses  # the steps went to the running sums, one at a time
    assert left >= 9
    online = Guard.of(task)
    trace, _ = random_episode(task, plant, np.random.default_rng(9), guard=online)
    np.testing.assert_allclose(online.line("x"), Guard.of(task, [trace]).line("x"), rtol=1e-9)  # as from the trace


def test_two_nearly_equal_forces_tell_no_slope():
    guard = Guard.of(get_task("cartpole-track"))
    u = np.array([80.0] * 20 + [77.0] * 20)
    acc = np.where(u == 80.0, 7.0, 8.0)  # the pole's pull, not the force, made the difference
    guard.responses["x"] = Response().add(u, acc)
    assert guard.responses["x"].line[1] < 0  # least squares: a slope of the wrong sign
    a, b = guard.line("x")
    assert a == 0.0 and b == pytest.approx(acc @ u / (u @ u))  # through the origin: the right sign
