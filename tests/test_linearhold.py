"""The goal's hold over several chains: planned variables, the fitted linear model and its LQR, the hold itself."""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest
from scipy.linalg import expm, solve_discrete_are

from qreason.domains import get_task
from qreason.experiment import chains_of
from qreason.guard import Guard
from qreason.linearhold import HOLD_VELOCITY_S, fit_linear_hold, needs_linear_hold
from qreason.model import Constraint, QualitativeModel, Region
from qreason.samples import Samples
from qreason.statespace import StateSpace, planned_variables
from sim.cartpole import CartPole, CartPoleParams, dynamics

TWO_PI = 2 * math.pi


def _model(conditions: dict) -> QualitativeModel:
    return QualitativeModel([Region(conditions, [Constraint("theta_ddot", "F", -1), Constraint("x_ddot", "F", 1)])])


def test_planned_variables_are_the_chains_the_regions_depend_on():
    domain = get_task("cartpole-track").domain
    assert planned_variables(domain, _model({"theta": (-1.57, 1.57)})) == ("theta", "theta_dot")
    assert planned_variables(domain, _model({"theta_dot": (0.0, None)})) == ("theta", "theta_dot")
    assert planned_variables(domain, _model({"theta": (-1.57, 1.57), "x": (0.0, None)})) == domain.names
    assert planned_variables(domain, _model({})) == domain.names  # no region depends on anything: plan it all
    assert planned_variables(domain, None) == domain.names
    one = get_task("cartpole").domain
    assert planned_variables(one, _model({"theta": (-1.57, 1.57)})) == one.names  # the one-chain case: unchanged


def test_an_unplanned_chain_has_one_value():
    domain = get_task("cartpole-track").domain
    model = _model({"theta": (-1.57, 1.57)})
    space = StateSpace.from_domain(domain, model, planned=planned_variables(domain, model))
    assert space.planned == ("theta", "theta_dot")
    assert [v.label for v in space.space("x").values()] == ["min..max"]
    assert [v.label for v in space.space("x_dot").values()] == ["min..max"]
    assert [v.label for v in space.space("theta_dot").values()] == ["neg", "zero", "pos"]
    assert space.locate([0.1, 0.0, 1.3, -0.7]).name == "0..89.95/zero/min..max/min..max"
    full = StateSpace.from_domain(domain, model)
    assert full.planned is None and [v.label for v in full.space("x_dot").values()] == ["neg", "zero", "pos"]
    assert len(space.states()) == len(full.states()) // (5 * 3)  # x: 1 value of 5, x_dot: 1 of 3
    assert StateSpace.from_domain(domain, model, circular=["theta", "x"], planned=space.planned).space("theta").circular


def _physics_lqr(params: CartPoleParams, task) -> np.ndarray:
    """The LQR gain of the cart-pole's own linearisation, Bryson-weighted as the hold weights it."""
    z, f = ca.SX.sym("z", 4), ca.SX.sym("f")
    jac = ca.Function("j", [z, f], [ca.jacobian(dynamics(z, f, params), z), ca.jacobian(dynamics(z, f, params), f)])
    a4, b4 = (np.array(m) for m in jac([0, 0, 0, 0], 0))
    order = [2, 3, 0, 1]  # (theta, theta_dot, x, x_dot)
    a, b = a4[np.ix_(order, order)], b4[order]
    block = np.zeros((5, 5))
    block[:4, :4], block[:4, 4:] = a * params.dt_s, b * params.dt_s
    zoh = expm(block)
    ad, bd = zoh[:4, :4], zoh[:4, 4:]
    tol = [task.success_tolerance["theta"], task.hold_exit["theta_dot"], task.success_tolerance["x"],
           task.success_tolerance["x"] / HOLD_VELOCITY_S]
    q, r = np.diag([1 / t**2 for t in tol]), np.array([[1 / 100.0**2]])
    p = solve_discrete_are(ad, bd, q, r)
    return np.linalg.solve(r + bd.T @ p @ bd, bd.T @ p @ ad)


def _samples_near_upright(params: CartPoleParams, n: int, seed: int) -> Samples:
    """Exact accelerations of the cart-pole at random states near upright under random forces."""
    rng = np.random.default_rng(seed)
    z, f = ca.SX.sym("z", 4), ca.SX.sym("f")
    rhs = ca.Function("rhs", [z, f], [dynamics(z, f, params)])
    theta = rng.uniform(-0.4, 0.4, n)
    theta_dot, x, x_dot = rng.uniform(-2.5, 2.5, n), rng.uniform(-2, 2, n), rng.uniform(-2, 2, n)
    force = rng.uniform(-100, 100, n)
    acc = np.array([np.array(rhs([x[i], x_dot[i], theta[i], theta_dot[i]], force[i])).ravel() for i in range(n)])
    return Samples({"F": force, "theta": theta, "theta_dot": theta_dot, "theta_ddot": acc[:, 3],
                    "x": x, "x_dot": x_dot, "x_ddot": acc[:, 1], "episode": np.zeros(n), "step": np.arange(n) * 1.0})


def test_the_fitted_regulator_is_the_physics_lqr_and_brings_the_cart_back():
    task = get_task("cartpole-track")
    params = CartPoleParams()
    chains = chains_of(task, {"theta": TWO_PI})
    assert needs_linear_hold(task.domain.goal, ("theta", "theta_dot"), chains)
    assert not needs_linear_hold(task.domain.goal, task.domain.names, chains)
    hold = fit_linear_hold(task, _samples_near_upright(params, 600, 0), chains, ("theta", "theta_dot"),
                           {"theta": TWO_PI})
    assert hold is not None and hold.names == ("theta", "theta_dot", "x", "x_dot")
    expected = _physics_lqr(params, task)[0]
    np.testing.assert_allclose(hold.gain[0], expected, rtol=0.1)  # sin/cos near upright: a line to 10%
    assert hold.samples >= 300 and abs(hold.u0[0]) < 5
    # the regulator in closed loop on the simulator, from where the learned swing-up catches the pole
    pole = CartPole(params)
    pole.reset()
    pole.state = np.array([1.61, 0.34, math.radians(2.1), -0.47])
    xs, thetas = [], []
    for _ in range(200):
        x, x_dot, theta, theta_dot = pole.state
        u = hold.control(np.array([theta, theta_dot, x, x_dot]))
        assert -100 <= u[0] <= 100
        pole.step(float(u[0]))
        xs.append(pole.state[0])
        thetas.append(math.remainder(pole.state[2], TWO_PI))
    assert np.max(np.abs(thetas)) < math.radians(25)  # within the track domain's hold band
    assert np.all(np.abs(xs[120:]) <= 0.5) and abs(xs[-1]) < 0.1  # back at the centre within 2.4 s
    assert np.max(xs) < 2.4  # never off the track on the way


def test_too_few_samples_near_the_goal_give_no_regulator():
    task = get_task("cartpole-track")
    chains = chains_of(task, {"theta": TWO_PI})
    samples = _samples_near_upright(CartPoleParams(), 30, 1)
    assert fit_linear_hold(task, samples, chains, ("theta", "theta_dot"), {"theta": TWO_PI}) is None
    far = Samples({n: (samples[n] + 2.0 if n == "theta" else samples[n]) for n in samples.names})
    assert fit_linear_hold(task, far, chains, ("theta", "theta_dot"), {"theta": TWO_PI}) is None


@pytest.mark.parametrize("seed", [0])
def test_the_track_is_learned_end_to_end(seed):
    """cartpole-track from scratch: no episode leaves the track after the experiments, success by episode 10."""
    from qreason.description import domain_settings
    from qreason.learner import Learner, LearnerSettings

    task = get_task("cartpole-track")
    learner = Learner(task, domain_settings(task, LearnerSettings(seed=seed)))
    summaries = [learner.run_episode() for _ in range(11)]
    assert not any(s.terminated for s in summaries)
    assert any(s.balanced for s in summaries[:10])
    assert learner.linear_hold is not None and learner.space.planned == ("theta", "theta_dot")
    last = learner.traces[-1].measured
    assert summaries[-1].balanced and np.all(np.abs(last[-100:, 2]) <= 0.5)
    # the explanation says how the goal is held and which wall is kept off
    from qreason.explain import explain

    holding = explain(learner).holding
    assert len(holding) == 2 and "F holds every goal variable at once" in holding[0]
    assert "x is kept within [-2.4, 2.4] m" in holding[1]
    # the state goes through a checkpoint (nothing of the process in it) and continues identically
    from qreason.checkpoint import through_file

    resumed = Learner.from_state(task, through_file(learner.state()))
    assert resumed.run_episode().reward == learner.run_episode().reward


def test_an_exported_track_controller_keeps_its_regulator_and_guard(tmp_path):
    from qreason.controller import Controller
    from qreason.description import domain_settings
    from qreason.learner import Learner, LearnerSettings

    task = get_task("cartpole-track")
    learner = Learner(task, domain_settings(task, LearnerSettings(seed=1)))
    for _ in range(11):
        learner.run_episode()
    path = Controller.from_learner(learner, {"domain": "cartpole-track"}).save(tmp_path / "c.npz")
    controller = Controller.load(path)
    assert controller.linear_hold == learner.linear_hold and controller.guard.walls
    assert controller.guard.responses["x"] == Guard.of(task, learner.traces).responses["x"]
    result, _ = controller.run_episode()
    assert result.success and not result.terminated


def test_the_regulator_is_refitted_only_when_the_samples_near_the_goal_change():
    task = get_task("cartpole-track")
    chains = chains_of(task, {"theta": TWO_PI})
    planned, periods = ("theta", "theta_dot"), {"theta": TWO_PI}
    samples = _samples_near_upright(CartPoleParams(), 600, 0)
    first = fit_linear_hold(task, samples, chains, planned, periods)
    assert first is not None and first.inputs == ("theta", "theta_dot")
    far = Samples({n: np.concatenate([samples[n], samples[n][:50] + (3.0 if n == "theta" else 0.0)])
                   for n in samples.names})  # 50 more samples, all far from the goal
    assert fit_linear_hold(task, far, chains, planned, periods, previous=first) is first
    more = _samples_near_upright(CartPoleParams(), 650, 0)
    again = fit_linear_hold(task, more, chains, planned, periods, previous=first)
    assert again is not first and again.samples > first.samples
    assert fit_linear_hold(task, samples, chains, task.domain.names, periods, previous=first) is not first
