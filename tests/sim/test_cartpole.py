"""Tests of the cart-pole physics, integration, limits and reward."""

from __future__ import annotations

import math

import numpy as np
import pytest
import sympy as sp
from scipy.integrate import solve_ivp

from sim.cartpole import CartPole, CartPoleParams, cartpole_energy, reward, wrap_angle


def _sympy_lagrangian_accelerations(params: CartPoleParams):
    """Derive (x_ddot, theta_ddot) from the Lagrangian of a uniform rod on a free cart, with sympy.

    Independent of ``sim.cartpole``: positions of the pole's centre of mass and its inertia
    about the centre, Euler-Lagrange equations, solved for the accelerations.
    """
    t = sp.symbols("t")
    force = sp.symbols("F")
    x = sp.Function("x")(t)
    th = sp.Function("theta")(t)
    big_m, m, half_l, g = params.cart_mass_kg, params.pole_mass_kg, params.half_length_m, params.gravity_m_s2
    # theta = 0 upright, counter-clockwise positive: the centre of mass is left of the pivot
    xc = x - half_l * sp.sin(th)
    yc = half_l * sp.cos(th)
    inertia_com = sp.Rational(1, 3) * m * half_l**2  # m (2l)^2 / 12
    kinetic = (
        sp.Rational(1, 2) * big_m * x.diff(t) ** 2
        + sp.Rational(1, 2) * m * (xc.diff(t) ** 2 + yc.diff(t) ** 2)
        + sp.Rational(1, 2) * inertia_com * th.diff(t) ** 2
    )
    potential = m * g * yc
    lag = kinetic - potential
    eq_x = sp.diff(lag.diff(x.diff(t)), t) - lag.diff(x) - force
    eq_th = sp.diff(lag.diff(th.diff(t)), t) - lag.diff(th)
    xdd, thdd = sp.symbols("xdd thdd")
    subs = {x.diff(t, 2): xdd, th.diff(t, 2): thdd}
    sol = sp.solve([eq_x.subs(subs), eq_th.subs(subs)], [xdd, thdd], dict=True)[0]
    th_s, thd_s = sp.symbols("th thd")
    back = {th.diff(t): thd_s, th: th_s}
    args = (th_s, thd_s, force)
    return (
        sp.lambdify(args, sp.simplify(sol[xdd].subs(back)), "math"),
        sp.lambdify(args, sp.simplify(sol[thdd].subs(back)), "math"),
    )


@pytest.fixture(scope="module")
def params() -> CartPoleParams:
    return CartPoleParams()


@pytest.fixture(scope="module")
def lagrange(params):
    return _sympy_lagrangian_accelerations(params)


def test_equations_match_sympy_lagrangian_pointwise(params, lagrange):
    from sim.cartpole import dynamics

    xdd_fn, thdd_fn = lagrange
    rng = np.random.default_rng(1)
    for _ in range(50):
        th, thd, f = rng.uniform(-math.pi, math.pi), rng.uniform(-6, 6), rng.uniform(-100, 100)
        deriv = np.asarray(dynamics(np.array([0.0, 0.3, th, thd]), f, params)).ravel()
        assert deriv[1] == pytest.approx(xdd_fn(th, thd, f), abs=1e-9)
        assert deriv[3] == pytest.approx(thdd_fn(th, thd, f), abs=1e-9)


def test_integration_matches_solve_ivp_of_lagrangian_over_2s(params, lagrange):
    """2 s of a fixed force sequence, under the speed cap: RK4 steps vs. a tight solve_ivp."""
    xdd_fn, thdd_fn = lagrange
    forces = np.tile(np.repeat([60.0, -80.0, 30.0, -20.0], 5), 5)  # 100 steps = 2 s
    pole = CartPole(params)
    state = np.array([0.0, 0.0, -math.pi, 0.0])
    sim_states = [state]
    for f in forces:
        state = pole.raw_step(state, f)
        sim_states.append(state)
    sim_states = np.array(sim_states)
    assert np.max(np.abs(sim_states[:, 3])) < params.max_speed_rad_s  # the cap never acts here

    def rhs(_t, z, f):
        return [z[1], xdd_fn(z[2], z[3], f), z[3], thdd_fn(z[2], z[3], f)]

    z = np.array([0.0, 0.0, -math.pi, 0.0])
    ref = [z]
    for f in forces:
        z = solve_ivp(rhs, (0.0, params.dt_s), z, args=(f,), rtol=1e-12, atol=1e-12, method="DOP853").y[:, -1]
        ref.append(z)
    assert np.max(np.abs(sim_states - np.array(ref))) < 1e-6


def test_energy_conserved_without_force(params):
    pole = CartPole(params)
    state = np.array([0.0, 0.0, 2.0, 0.0])
    e0 = cartpole_energy(state, params)
    worst = 0.0
    for _ in range(500):  # 10 s
        state = pole.raw_step(state, 0.0)
        assert abs(state[3]) < params.max_speed_rad_s
        worst = max(worst, abs(cartpole_energy(state, params) - e0) / abs(e0))
    assert worst < 1e-6


def test_small_oscillation_period_matches_rod_on_free_cart(params):
    big_m, m, half_l, g = params.cart_mass_kg, params.pole_mass_kg, params.half_length_m, params.gravity_m_s2
    # J_pivot = 4/3 m l^2; a free cart reduces it by (m l)^2 / (M + m)
    expected = 2 * math.pi * math.sqrt((4 / 3 * m * half_l**2 - (m * half_l) ** 2 / (big_m + m)) / (m * g * half_l))
    pole = CartPole(params)
    pole.reset(theta_rad=math.pi - 0.01)
    phi = [wrap_angle(pole.state[2] - math.pi)]
    for _ in range(500):
        pole.step(0.0)
        phi.append(wrap_angle(pole.state[2] - math.pi))
    phi = np.array(phi)
    t = np.arange(len(phi)) * params.dt_s
    up = np.where((phi[:-1] < 0) & (phi[1:] >= 0))[0]
    crossings = t[up] - phi[up] * params.dt_s / (phi[up + 1] - phi[up])
    period = np.mean(np.diff(crossings))
    assert period == pytest.approx(expected, rel=1e-3)
    assert period == pytest.approx(1.581, abs=2e-3)


def test_mirror_symmetry(params):
    rng = np.random.default_rng(3)
    forces = rng.uniform(-100, 100, 150)
    a = CartPole(params).rollout(forces, np.array([0.0, 0.0, 0.4, 0.0]))
    b = CartPole(params).rollout(-forces, np.array([0.0, 0.0, -0.4, 0.0]))
    np.testing.assert_allclose(a[:, [0, 1, 3]], -b[:, [0, 1, 3]], atol=1e-9)
    np.testing.assert_allclose(wrap_angle(a[:, 2] + b[:, 2]), 0.0, atol=1e-9)


def test_force_is_clipped(params):
    a, b = CartPole(params), CartPole(params)
    assert a.step(1000.0) == b.step(params.force_limit_n)
    a.reset(), b.reset()
    assert a.step(-1e9) == b.step(-params.force_limit_n)


def test_speed_is_capped_after_each_step(params):
    pole = CartPole(params)
    pole.reset(theta_rad=0.3)
    speeds = []
    for k in range(300):
        _, theta_dot, _ = pole.step(100.0 if (k // 40) % 2 == 0 else -100.0)
        speeds.append(theta_dot)
    speeds = np.abs(speeds)
    assert speeds.max() == pytest.approx(params.max_speed_rad_s)  # the cap was reached ...
    assert np.all(speeds <= params.max_speed_rad_s)  # ... and never exceeded
    # at the cap, the integration alone would have gone faster: the cap is what stopped it
    capped = np.array(pole.state)
    capped[3] = params.max_speed_rad_s
    assert abs(pole.raw_step(capped, 100.0)[3]) != pytest.approx(params.max_speed_rad_s)


def test_a_float_is_wrapped_exactly_as_an_array_is():
    angles = np.random.default_rng(0).uniform(-40.0, 40.0, 5000)
    angles = np.concatenate([angles, [math.pi, -math.pi, 3 * math.pi, 0.0, -0.0, 2 * math.pi]])
    as_array = wrap_angle(angles)
    as_floats = np.array([wrap_angle(float(a)) for a in angles])
    assert np.array_equal(as_array, as_floats)  # bit for bit: the float path is a shortcut, not an approximation
    assert all(-math.pi < w <= math.pi for w in as_floats) and isinstance(wrap_angle(1), float)


def test_theta_is_wrapped_to_half_open_interval(params):
    assert wrap_angle(math.pi) == pytest.approx(math.pi)
    assert wrap_angle(-math.pi) == pytest.approx(math.pi)
    assert wrap_angle(3 * math.pi / 2) == pytest.approx(-math.pi / 2)
    pole = CartPole(params)
    pole.reset(theta_rad=3.0, theta_dot_rad_s=6.0)  # fast enough to go over the top
    thetas = [pole.step(0.0)[0] for _ in range(100)]
    assert all(-math.pi < th <= math.pi for th in thetas)
    assert max(thetas) - min(thetas) > 6.0  # it went round: the wrap was exercised


def test_reward_formula_and_episode_reward(params):
    assert reward(0.5, 2.0) == pytest.approx(-(0.25 + 0.4))
    assert reward(2 * math.pi + 0.5, 0.0) == pytest.approx(-0.25)  # wrapped first
    pole = CartPole(params)
    assert pole.episode_reward(np.zeros(params.episode_steps)) == pytest.approx(-math.pi**2, abs=1e-9)
    states = pole.rollout(np.full(params.episode_steps, 100.0))
    step_rewards = reward(states[:, 2], states[:, 3])
    # the reward of the state each step reaches (post-step) ...
    assert pole.episode_reward(np.full(params.episode_steps, 100.0)) == pytest.approx(np.mean(step_rewards[1:]))
    # ... and the pre-step convention reproduces the -6.655 measured elsewhere for constant 100 N
    assert np.mean(step_rewards[:-1]) == pytest.approx(-6.655, abs=1e-3)
    assert np.mean(step_rewards[1:]) == pytest.approx(-6.648, abs=1e-3)


def test_rollout_equals_stepping_and_batches(params):
    rng = np.random.default_rng(7)
    forces = rng.uniform(-150, 150, (3, 120))
    pole = CartPole(params)
    batch = pole.rollout(forces)
    for b in range(3):
        pole.reset()
        stepped = [pole.state.copy()]
        for f in forces[b]:
            pole.step(f)
            stepped.append(pole.state.copy())
        np.testing.assert_allclose(batch[b], np.array(stepped), atol=1e-12)
    np.testing.assert_allclose(pole.rollout(forces[1]), batch[1], atol=1e-12)


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_non_finite_force_raises(params, bad):
    with pytest.raises(ValueError, match="finite"):
        CartPole(params).step(bad)
    with pytest.raises(ValueError, match="finite"):
        CartPole(params).rollout(np.array([0.0, bad]))


def test_wrong_force_shape_raises(params):
    with pytest.raises(ValueError, match="shape"):
        CartPole(params).step(np.array([1.0, 2.0]))
    with pytest.raises(ValueError, match="shape"):
        CartPole(params).rollout(np.zeros((2, 3, 4)))


@pytest.mark.parametrize(
    "field", ["cart_mass_kg", "pole_mass_kg", "pole_length_m", "cart_length_m", "dt_s", "force_limit_n"]
)
@pytest.mark.parametrize("value", [-1.0, 0.0, math.nan])
def test_bad_params_raise(field, value):
    with pytest.raises(ValueError, match=field):
        CartPoleParams(**{field: value})


def test_changed_params_change_the_dynamics():
    base = CartPole().episode_reward(np.full(100, 100.0))
    longer = CartPole(CartPoleParams(pole_length_m=2.0)).episode_reward(np.full(100, 100.0))
    assert base != pytest.approx(longer, abs=1e-3)


def test_fast_step_equals_the_casadi_function_and_survives_pickling(params):
    import pickle

    pole = CartPole(params)
    rng = np.random.default_rng(0)
    for force in rng.uniform(-150, 150, 50):
        before = pole.state.copy()
        theta, theta_dot, _ = pole.step(force)
        expected = np.array(pole.step_function(before, force)).ravel()
        np.testing.assert_array_equal(pole.state, expected)  # the buffer evaluates the same function
        assert (theta, theta_dot) == (expected[2], expected[3])
    copy = pickle.loads(pickle.dumps(pole))  # mid-episode, buffers in use
    a, b = pole.step(10.0), copy.step(10.0)
    assert a == b
    state = pole.state
    pole.step(0.0)
    assert state is not pole.state  # every step returns a new state array, never the shared buffer
