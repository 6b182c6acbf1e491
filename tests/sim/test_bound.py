"""Tests of the optimal-control bound (``sim.bound``) and ``qreason bound``."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from qreason.cli import main
from qreason.cli.bound import parse_params
from qreason.errors import InputError
from sim import bound as bound_mod
from sim.bound import (
    InitialGuess,
    StartResult,
    back_swing_guess,
    cosine_ramp_guess,
    initial_guesses,
    optimal_bound,
    swing_up_time_s,
)
from sim.cartpole import CartPole, CartPoleParams, wrap_angle


@pytest.fixture(scope="module")
def paper_bound():
    """One solve of the paper's plant from one good initial guess (a few seconds)."""
    params = CartPoleParams()
    return optimal_bound(params, guesses=[cosine_ramp_guess(params, 1.5)])


def test_bound_value_and_replay_in_simulator(paper_bound):
    assert paper_bound.starts[0].success
    assert -1.42 <= paper_bound.bound <= -1.38
    # replay the forces through a fresh simulator: same episode reward as the solver's states
    replayed = CartPole(CartPoleParams()).episode_reward(paper_bound.forces_n)
    assert replayed == pytest.approx(paper_bound.bound, abs=1e-3)
    assert paper_bound.replay_error < 1e-3
    # the pre-step convention differs only by the first and last states' rewards
    assert paper_bound.bound_pre_step < paper_bound.bound


def test_bound_respects_the_limits_and_swings_up(paper_bound):
    params = paper_bound.params
    assert paper_bound.forces_n.shape == (params.episode_steps,)
    assert np.all(np.abs(paper_bound.forces_n) <= params.force_limit_n)
    assert np.max(np.abs(paper_bound.theta_dot_rad_s)) <= params.max_speed_rad_s + 1e-9
    assert paper_bound.theta_rad[0] == pytest.approx(wrap_angle(params.initial_theta_rad))
    assert paper_bound.theta_dot_rad_s[0] == pytest.approx(0.0, abs=1e-12)
    t_up = paper_bound.swing_up_time_s
    assert t_up is not None and 0.0 < t_up < 3.0
    after = paper_bound.time_s >= t_up - 1e-12
    assert np.all(np.abs(paper_bound.theta_rad[after]) <= math.radians(10.0))
    assert abs(paper_bound.theta_rad[np.flatnonzero(after)[0] - 1]) > math.radians(10.0)
    # the replayed angles follow the solver's
    np.testing.assert_allclose(wrap_angle(paper_bound.replay_theta_rad - paper_bound.theta_rad), 0.0, atol=1e-6)


def test_changed_plant_gets_its_own_bound():
    params = CartPoleParams(pole_mass_kg=2.0, episode_steps=150)
    result = optimal_bound(params, guesses=[back_swing_guess(params)])
    assert result.forces_n.shape == (150,)
    assert result.replay_error < 1e-3
    assert CartPole(params).episode_reward(result.forces_n) == pytest.approx(result.bound, abs=1e-3)


def test_swing_up_time():
    dt = 0.02
    up = math.radians(5.0)
    assert swing_up_time_s(np.array([math.pi, 1.0, up, up, -up]), dt) == pytest.approx(2 * dt)
    assert swing_up_time_s(np.array([math.pi, up, 1.0, up]), dt) == pytest.approx(3 * dt)
    assert swing_up_time_s(np.array([up, up]), dt) == 0.0
    assert swing_up_time_s(np.array([up, 1.0]), dt) is None
    # wrapped: 2 pi - 5 deg is within the band
    assert swing_up_time_s(np.array([1.0, 2 * math.pi - up]), dt) == pytest.approx(dt)


def test_soft_min_matches_the_wrapped_square_away_from_the_wrap():
    import casadi as ca

    theta = ca.MX.sym("theta")
    fn = ca.Function("soft", [theta], [bound_mod._soft_theta_sq(theta, bound_mod.SOFTMIN_TEMPERATURE)])
    for value in (0.0, 0.7, -2.0, 2 * math.pi - 0.3, -2 * math.pi + 1.0, 3.5):
        assert float(fn(value)) == pytest.approx(wrap_angle(value) ** 2, abs=1e-6)
    # at the wrap point the soft-min is below both branches, by at most T ln 5
    at_wrap = float(fn(math.pi))
    assert math.pi**2 - bound_mod.SOFTMIN_TEMPERATURE * math.log(5) <= at_wrap < math.pi**2


def test_initial_guesses_shapes_and_start_state():
    params = CartPoleParams()
    guesses = initial_guesses(params, 7)
    assert len(guesses) == 7 and len({g.name for g in guesses}) == 7
    assert sum("random" in g.name for g in guesses) == 2
    for g in guesses:
        assert g.states.shape == (4, 301) and g.forces_n.shape == (300,)
        assert g.states[2, 0] == pytest.approx(math.pi)
        # every smooth guess ends upright (a multiple of 2 pi)
        if "random" not in g.name:
            assert abs(wrap_angle(g.states[2, -1])) < 1e-9
    with pytest.raises(ValueError):
        initial_guesses(params, 0)


def _fake_start(name: str, reward: float, success: bool) -> StartResult:
    return StartResult(name, "Solve_Succeeded" if success else "Infeasible_Problem_Detected", success, 1, 0.1,
                       reward, reward, None, 0.0, 0.0, 0.0, 0.0, np.zeros(300), np.zeros((4, 301)))


def test_best_converged_start_is_kept(monkeypatch):
    fakes = {"a": _fake_start("a", -3.0, True), "b": _fake_start("b", -1.0, False), "c": _fake_start("c", -2.0, True)}
    monkeypatch.setattr(bound_mod, "solve_from", lambda guess, *a, **k: fakes[guess.name])
    guesses = [InitialGuess(n, np.zeros((4, 301)), np.zeros(300)) for n in "abc"]
    seen = []
    result = optimal_bound(guesses=guesses, on_start=seen.append)
    assert result.best_start == "c" and result.bound == -2.0  # b is better but did not converge
    assert [s.name for s in seen] == ["a", "b", "c"]


def test_parse_params():
    params = parse_params(["pole_mass_kg=2", "substeps=8"])
    assert params.pole_mass_kg == 2.0 and params.substeps == 8 and isinstance(params.substeps, int)
    for bad in (["nope=1"], ["pole_mass_kg"], ["pole_mass_kg=abc"], ["substeps=1.5"], ["pole_mass_kg=-1"]):
        with pytest.raises(InputError):
            parse_params(bad)


def test_cli_writes_files_and_hides_ipopt(tmp_path, capfd):
    out = tmp_path / "b"
    assert main(["bound", "--starts", "1", "--out", str(out)]) == 0
    text = capfd.readouterr().out
    assert "Ipopt" not in text and "EXIT" not in text  # IPOPT's log stays out of the terminal
    assert "cosine ramp 1.5 s" in text and "replay check" in text and ": ok" in text
    data = json.loads((out / "bound.json").read_text())
    assert len(data["forces_n"]) == 300 and len(data["starts"]) == 1
    assert data["bound"] == pytest.approx(data["replay_reward"], abs=1e-3)
    assert f"{data['bound']:.5f}" in text
    assert data["swing_up_time_s"] is not None and f"{data['swing_up_time_s']:.2f} s" in text
    assert (out / "bound.png").stat().st_size > 1000
    assert not [p for p in out.iterdir() if p.name.startswith(".")]


@pytest.mark.parametrize("args, words", [
    (["--starts", "0"], "--starts"),
    (["--starts", "two"], "--starts"),
    (["--params", "mass=3"], "unknown field"),
    (["--params", "pole_mass_kg=0"], "pole_mass_kg"),
])
def test_cli_bad_args_are_one_line_errors(tmp_path, capsys, args, words):
    assert main(["bound", "--out", str(tmp_path), *args]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and words in err
    assert not (tmp_path / "bound.json").exists()


def test_a_track_and_an_end_condition_bound_the_cart(paper_bound):
    from sim.bound import EndCondition

    params = CartPoleParams(track_half_length_m=1.0)
    end = EndCondition(100, {"x": 0.5})
    result = optimal_bound(params, guesses=[cosine_ramp_guess(params, 1.5)], end=end)
    assert result.starts[0].success
    assert result.bound < paper_bound.bound  # the free optimum drives the cart 5.9 m away
    assert result.bound == pytest.approx(-1.4229, abs=2e-3)  # the figure the issue measured
    assert np.max(np.abs(result.x_m)) <= 1.0 and np.all(np.abs(result.x_m[-100:]) <= 0.5 + 1e-6)
    assert result.replay_max_abs_x_m <= 1.0 and result.replay_error < 1e-3
    assert result.to_json()["end_condition"] == {"last_steps": 100, "limits": {"x": 0.5}}
    assert np.max(np.abs(paper_bound.x_m)) > 2.4


def test_end_conditions_are_checked():
    from sim.bound import EndCondition

    with pytest.raises(ValueError, match="unknown state variable 'y'"):
        EndCondition(10, {"y": 1.0})
    with pytest.raises(ValueError, match="positive"):
        EndCondition(10, {"x": -1.0})
    with pytest.raises(ValueError, match="last_steps"):
        EndCondition(0, {"x": 1.0})
    states = np.zeros((4, 11))
    states[2, -1] = 2 * math.pi - 0.05  # upright the other way round
    assert EndCondition(3, {"theta": 0.1}).met(states)
    states[0, -2] = 0.6
    assert not EndCondition(3, {"x": 0.5}).met(states) and EndCondition(1, {"x": 0.5}).met(states)


def test_bound_takes_the_track_and_end_condition_from_a_domain(capsys):
    from qreason.cli.bound import domain_plant

    kwargs, limits, last_s = domain_plant("cartpole-track-short")
    assert kwargs == {"track_half_length_m": 1.0}
    assert limits == {"theta": pytest.approx(math.radians(10)), "x": 0.5} and last_s == pytest.approx(2.0)
    assert domain_plant("cartpole") == ({}, {"theta": pytest.approx(math.radians(10))}, pytest.approx(2.0))
    for argv, message in ((["--domain", "pendulum"], "the bound solves the cart-pole simulator"),
                          (["--end", "y=1"], "--end expects VAR=TOL"),
                          (["--end", "x=-1"], "--end x must be a positive number"),
                          (["--end", "x=1", "--end-s", "nan"], "--end-s must be a positive number"),
                          (["--end-s", "2"], "--end-s needs an end condition")):
        assert main(["bound", *argv, "--out", "/nonexistent/never"]) == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and message in err


def test_a_delayed_plant_s_bound_applies_no_force_until_the_first_command_arrives(paper_bound):
    """With a delay of d steps the first d forces applied are the idle line's zeros; the best
    commands are the undelayed optimum shifted, so the bound is at most the undelayed one."""
    params = CartPoleParams(action_delay_steps=2)
    result = optimal_bound(params, guesses=[cosine_ramp_guess(params, 1.5)])
    assert result.forces_n[:2].tolist() == [0.0, 0.0] and abs(result.forces_n[2]) > 1.0
    assert result.bound <= paper_bound.bound and result.bound > paper_bound.bound - 0.1
    assert result.replay_error < 1e-3
