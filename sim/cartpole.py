"""The cart-pole of the paper: a uniform rod pivoting freely on a cart, integrated with CasADi.

## Description
A cart of mass ``M`` moves without friction on a horizontal track; a uniform rod of mass ``m``
and length ``2 l`` (``l`` is the *half* length, pivot to centre of mass) pivots freely on it.
A horizontal force ``F`` (newtons, positive to the right) acts on the cart.

Coordinates: ``x`` cart position (m, positive right), ``theta`` pole angle (rad), ``0`` upright,
increasing counter-clockwise, so the centre of mass of the pole is at
``(x - l sin theta, l cos theta)``.

## Equations of motion
From the Lagrangian ``T - V`` with
``T = 1/2 (M+m) x_dot^2 - m l cos(theta) x_dot theta_dot + 1/2 (4/3) m l^2 theta_dot^2``
and ``V = m g l cos(theta)`` (the frictionless case of Florian 2007, "Correct equations for the
dynamics of the cart-pole system", written for a counter-clockwise ``theta``)::

    temp        = (F - m l theta_dot^2 sin(theta)) / (M + m)
    theta_ddot  = (g sin(theta) + cos(theta) temp) / (l (4/3 - m cos^2(theta) / (M + m)))
    x_ddot      = temp + m l theta_ddot cos(theta) / (M + m)

``tests/sim/test_cartpole.py`` derives the same equations independently with sympy.

## Integration
The ODE is written once as a CasADi ``SX`` expression. One control step (``dt`` = 20 ms) is a
fixed-step classical Runge-Kutta of ``substeps`` sub-steps with the force held constant
(zero-order hold), built once as a ``casadi.Function``. With 4 sub-steps the one-step
difference from CVODES at tolerance 1e-12 is about 1e-9 rad and a call costs about 30 us
from Python, against 55-230 us for a ``casadi.integrator``; see the README's figures.

## Limits
* The force is clipped to ``[-force_limit_n, force_limit_n]`` before the step.
* The pole's angular speed is limited to ``max_speed_rad_s`` (360 deg/s): *after* each 20 ms
  step, a ``theta_dot`` beyond the limit is set to the limit with its sign; ``theta``, ``x`` and
  ``x_dot`` keep the values the integration gave. This is a non-physical energy sink, as in
  gymnasium's Pendulum-v1; it is applied once per control step, never inside the sub-steps.
* ``theta`` is reported wrapped to ``(-pi, pi]``; the integrator state is wrapped too.

## Reward
``R = -(theta^2 + 0.1 theta_dot^2)`` (paper eq. 4, radians) of the state the step reaches; the
episode reward is the mean of the step rewards of the episode.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

__all__ = [
    "CartPoleParams",
    "CartPole",
    "dynamics",
    "reward",
    "wrap_angle",
    "cartpole_energy",
]

TWO_PI = 2.0 * math.pi


def wrap_angle(theta_rad: float | np.ndarray) -> float | np.ndarray:
    """Wrap an angle (radians) to ``(-pi, pi]``; works on floats and numpy arrays."""
    if isinstance(theta_rad, (float, int)):  # a float's own modulo: the same floored remainder, 30x cheaper
        return math.pi - (math.pi - float(theta_rad)) % TWO_PI
    wrapped = math.pi - np.mod(math.pi - np.asarray(theta_rad, dtype=float), TWO_PI)
    return float(wrapped) if np.ndim(wrapped) == 0 else wrapped


def reward(theta_rad: float | np.ndarray, theta_dot_rad_s: float | np.ndarray) -> float | np.ndarray:
    """Paper eq. 4: ``-(theta^2 + 0.1 theta_dot^2)`` with ``theta`` wrapped to ``(-pi, pi]``."""
    theta = wrap_angle(theta_rad)
    return -(np.square(theta) + 0.1 * np.square(theta_dot_rad_s))


@dataclass(frozen=True)
class CartPoleParams:
    """Physical and episode parameters of the cart-pole (defaults: the paper's system).

    :param cart_mass_kg: mass ``M`` of the cart.
    :param cart_length_m: length of the cart (drawing only; it has no effect on the dynamics).
    :param pole_mass_kg: mass ``m`` of the uniform pole.
    :param pole_length_m: full length of the pole (``2 l``).
    :param gravity_m_s2: gravitational acceleration ``g``.
    :param dt_s: control period (force held constant over it).
    :param substeps: RK4 sub-steps per control period.
    :param force_limit_n: the force is clipped to ``[-force_limit_n, force_limit_n]``.
    :param max_speed_rad_s: ``|theta_dot|`` is saturated at this value after each step.
    :param episode_steps: steps per episode (300 at 50 Hz = 6 s).
    :param initial_theta_rad: start angle (``-pi``: hanging down).
    :param force_noise_n: standard deviation of Gaussian noise added to the commanded force
        before the clip (applied by the environments, :meth:`CartPole.noisy_force`; 0: none).
    :param start_offset_rad: each episode starts at ``initial_theta_rad`` plus a uniform offset in
        ``[-start_offset_rad, start_offset_rad]`` (applied by the environments; 0: none).
    :param observation_noise_rad: standard deviation of Gaussian noise on the reported ``theta``
        (an encoder's noise; applied by the environments, the reported angle wrapped again; 0: none).
    :param observation_noise_rad_s: the same on the reported ``theta_dot`` (0: none).
    :param action_delay_steps: the force applied in a step is the one commanded this many steps
        earlier (an amplifier's lag; 0 before the first command; applied by the environments).
    :param track_half_length_m: the cart runs on a track from ``-track_half_length_m`` to
        ``+track_half_length_m``; leaving it is a fail state that ends the episode (applied by the
        environments; ``None``: an unbounded track, the paper's plant).
    """

    cart_mass_kg: float = 10.0
    cart_length_m: float = 1.0
    pole_mass_kg: float = 1.0
    pole_length_m: float = 1.0
    gravity_m_s2: float = 9.81
    dt_s: float = 0.02
    substeps: int = 4
    force_limit_n: float = 100.0
    max_speed_rad_s: float = TWO_PI
    episode_steps: int = 300
    initial_theta_rad: float = -math.pi
    force_noise_n: float = 0.0
    start_offset_rad: float = 0.0
    observation_noise_rad: float = 0.0
    observation_noise_rad_s: float = 0.0
    action_delay_steps: int = 0
    track_half_length_m: float | None = None

    def __post_init__(self) -> None:
        positive = {
            "cart_mass_kg": self.cart_mass_kg,
            "cart_length_m": self.cart_length_m,
            "pole_mass_kg": self.pole_mass_kg,
            "pole_length_m": self.pole_length_m,
            "dt_s": self.dt_s,
            "force_limit_n": self.force_limit_n,
            "max_speed_rad_s": self.max_speed_rad_s,
        }
        for name, value in positive.items():
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                raise ValueError(f"CartPoleParams.{name} must be a positive finite number, got {value!r}")
        if not (math.isfinite(self.gravity_m_s2) and self.gravity_m_s2 >= 0):
            raise ValueError(f"CartPoleParams.gravity_m_s2 must be >= 0, got {self.gravity_m_s2!r}")
        if int(self.substeps) != self.substeps or self.substeps < 1:
            raise ValueError(f"CartPoleParams.substeps must be a positive integer, got {self.substeps!r}")
        if int(self.episode_steps) != self.episode_steps or self.episode_steps < 1:
            raise ValueError(
                f"CartPoleParams.episode_steps must be a positive integer, got {self.episode_steps!r}"
            )
        if not math.isfinite(self.initial_theta_rad):
            raise ValueError("CartPoleParams.initial_theta_rad must be finite")
        track = self.track_half_length_m
        if track is not None and not (isinstance(track, int | float) and math.isfinite(track) and track > 0):
            raise ValueError(f"CartPoleParams.track_half_length_m must be a positive finite number or None, "
                             f"got {track!r}")
        if isinstance(self.action_delay_steps, bool) or int(self.action_delay_steps) != self.action_delay_steps \
                or self.action_delay_steps < 0:
            raise ValueError(f"CartPoleParams.action_delay_steps must be a whole number >= 0, "
                             f"got {self.action_delay_steps!r}")
        for name in ("force_noise_n", "start_offset_rad", "observation_noise_rad", "observation_noise_rad_s"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"CartPoleParams.{name} must be a finite number >= 0, got {value!r}")

    @property
    def worst_step_reward(self) -> float:
        """The lowest step reward a state can have: the pole hanging down at the speed cap.

        Each step an episode loses by leaving the track scores this (``-(pi^2 + 0.1 cap^2)``,
        -13.82 at the paper's 2 pi rad/s), so a run that leaves early never looks better than one
        that stays.
        """
        return -(math.pi**2 + 0.1 * self.max_speed_rad_s**2)

    @property
    def noisy(self) -> bool:
        """Whether an episode draws random numbers (a start offset, force or observation noise)."""
        return (self.start_offset_rad > 0 or self.force_noise_n > 0 or self.observation_noise_rad > 0
                or self.observation_noise_rad_s > 0)

    def off_track(self, x_m: float) -> bool:
        """Whether a cart position lies beyond the track's end (never on an unbounded track)."""
        return self.track_half_length_m is not None and abs(x_m) > self.track_half_length_m

    @property
    def half_length_m(self) -> float:
        """``l``: distance from the pivot to the pole's centre of mass."""
        return 0.5 * self.pole_length_m


def dynamics(state: ca.SX | ca.MX, force_n: ca.SX | ca.MX, params: CartPoleParams) -> ca.SX | ca.MX:
    """Time derivative of ``state = (x, x_dot, theta, theta_dot)`` under force ``force_n``.

    Works on CasADi symbols (``SX``/``MX``) and on plain numbers via ``casadi.DM``.
    """
    big_m = params.cart_mass_kg
    m = params.pole_mass_kg
    half_l = params.half_length_m
    g = params.gravity_m_s2
    x_dot, theta, theta_dot = state[1], state[2], state[3]
    sin_t, cos_t = ca.sin(theta), ca.cos(theta)
    temp = (force_n - m * half_l * theta_dot**2 * sin_t) / (big_m + m)
    theta_ddot = (g * sin_t + cos_t * temp) / (half_l * (4.0 / 3.0 - m * cos_t**2 / (big_m + m)))
    x_ddot = temp + m * half_l * theta_ddot * cos_t / (big_m + m)
    return ca.vertcat(x_dot, x_ddot, theta_dot, theta_ddot)


def cartpole_energy(state: np.ndarray, params: CartPoleParams) -> float:
    """Total mechanical energy (J) of a state ``(x, x_dot, theta, theta_dot)``."""
    _, x_dot, theta, theta_dot = (float(v) for v in state)
    big_m, m, half_l = params.cart_mass_kg, params.pole_mass_kg, params.half_length_m
    kinetic = (
        0.5 * (big_m + m) * x_dot**2
        - m * half_l * math.cos(theta) * x_dot * theta_dot
        + 0.5 * (4.0 / 3.0) * m * half_l**2 * theta_dot**2
    )
    return kinetic + m * params.gravity_m_s2 * half_l * math.cos(theta)


def _rk4_step_function(params: CartPoleParams) -> ca.Function:
    """Build ``step(state[4], force) -> state[4]``: one control period of RK4 with ZOH force."""
    state = ca.SX.sym("state", 4)
    force = ca.SX.sym("force_n")
    h = params.dt_s / params.substeps
    z = state
    for _ in range(params.substeps):
        k1 = dynamics(z, force, params)
        k2 = dynamics(z + 0.5 * h * k1, force, params)
        k3 = dynamics(z + 0.5 * h * k2, force, params)
        k4 = dynamics(z + h * k3, force, params)
        z = z + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    return ca.Function("cartpole_rk4", [state, force], [z], ["state", "force_n"], ["next_state"])


def _env_step_function(params: CartPoleParams, rk4: ca.Function) -> ca.Function:
    """Build the environment step: clip the force, integrate, wrap ``theta``, cap ``theta_dot``.

    This is the single definition of what one control step does; :meth:`CartPole.step` and
    :meth:`CartPole.rollout` both call it.
    """
    state = ca.SX.sym("state", 4)
    force = ca.SX.sym("force_n")
    limit, cap = params.force_limit_n, params.max_speed_rad_s
    z = rk4(state, ca.fmin(ca.fmax(force, -limit), limit))
    shifted = math.pi - z[2]
    theta = math.pi - (shifted - TWO_PI * ca.floor(shifted / TWO_PI))
    theta_dot = ca.fmin(ca.fmax(z[3], -cap), cap)
    nxt = ca.vertcat(z[0], z[1], theta, theta_dot)
    return ca.Function("cartpole_env_step", [state, force], [nxt], ["state", "force_n"], ["next_state"])


def check_force(force_n: object) -> float:
    """Return the force as a float, or raise a clear error for NaN, inf or a wrong shape."""
    if type(force_n) is float or type(force_n) is int:  # the fast path of the stepping loop
        value = float(force_n)
        if not math.isfinite(value):
            raise ValueError(f"force must be finite, got {value}")
        return value
    arr = np.asarray(force_n, dtype=float)
    if arr.size != 1:
        raise ValueError(f"force must be a single number (shape () or (1,)), got shape {arr.shape}")
    value = float(arr.reshape(()))
    if not math.isfinite(value):
        raise ValueError(f"force must be finite, got {value}")
    return value


@dataclass
class CartPole:
    """The plain, fast stepping API (no gymnasium).

    >>> pole = CartPole()
    >>> theta, theta_dot, r = pole.step(100.0)

    ``state`` is ``(x_m, x_dot_m_s, theta_rad, theta_dot_rad_s)`` with ``theta`` in ``(-pi, pi]``.
    """

    params: CartPoleParams = field(default_factory=CartPoleParams)

    def __post_init__(self) -> None:
        self._rk4_fn = _rk4_step_function(self.params)
        self._step_fn = _env_step_function(self.params, self._rk4_fn)
        self._rollout_fns: dict[tuple[int, int], ca.Function] = {}
        self._fast: tuple | None = None  # the step function's evaluation buffer, made on first use
        self.state = np.zeros(4)
        self.steps = 0
        self.reset()

    def __getstate__(self) -> dict:
        state = dict(self.__dict__)
        state["_fast"] = None  # memory views into numpy arrays do not pickle; rebuilt on first use
        return state

    def _buffer(self) -> tuple:
        """``(state_in, force_in, state_out, evaluate, buffer)``: numpy arrays bound to the step
        function, its evaluation call, and the buffer that binds them (kept alive here).

        Evaluating through CasADi's function buffer costs about 2 us against about 40 us for
        ``Function.call`` (which converts every argument to a ``DM``).
        """
        if self._fast is None:
            x, u, out = np.zeros(4), np.zeros(1), np.zeros(4)
            buffer, evaluate = self._step_fn.buffer()
            buffer.set_arg(0, memoryview(x))  # type: ignore[arg-type]  # an ndarray is a buffer
            buffer.set_arg(1, memoryview(u))  # type: ignore[arg-type]
            buffer.set_res(0, memoryview(out))  # type: ignore[arg-type]
            self._fast = (x, u, out, evaluate, buffer)
        return self._fast

    def reset(self, theta_rad: float | None = None, theta_dot_rad_s: float = 0.0) -> np.ndarray:
        """Put the cart at ``x = 0`` at rest and the pole at ``theta_rad`` (default: the params').

        Returns the full state.
        """
        theta = self.params.initial_theta_rad if theta_rad is None else float(theta_rad)
        if not (math.isfinite(theta) and math.isfinite(theta_dot_rad_s)):
            raise ValueError("reset: theta and theta_dot must be finite")
        self.state = np.array([0.0, 0.0, wrap_angle(theta), float(theta_dot_rad_s)])
        self.steps = 0
        return self.state.copy()

    def step(self, force_n: object) -> tuple[float, float, float]:
        """Apply ``force_n`` for one period; return ``(theta_rad, theta_dot_rad_s, reward)``.

        The force is validated (a finite single number) and clipped, the step integrated, then
        ``theta`` wrapped and ``theta_dot`` capped; the reward is that of the reached state.
        """
        x, u, out, evaluate, _ = self._buffer()
        x[:] = self.state
        u[0] = check_force(force_n)
        evaluate()
        self.state = out.copy()
        self.steps += 1
        theta, theta_dot = float(out[2]), float(out[3])
        return theta, theta_dot, -(theta * theta + 0.1 * theta_dot * theta_dot)

    def noisy_force(self, force_n: object, rng: np.random.Generator | None) -> float:
        """The commanded force plus the params' Gaussian force noise (drawn from ``rng``), unclipped."""
        force = check_force(force_n)
        if self.params.force_noise_n > 0:
            if rng is None:
                raise ValueError("force noise needs a random generator")
            force += float(rng.normal(0.0, self.params.force_noise_n))
        return force

    def start_angle(self, rng: np.random.Generator | None) -> float:
        """The start angle of an episode: the initial angle plus the params' random offset."""
        theta = self.params.initial_theta_rad
        if self.params.start_offset_rad > 0:
            if rng is None:
                raise ValueError("a start offset needs a random generator")
            theta += float(rng.uniform(-self.params.start_offset_rad, self.params.start_offset_rad))
        return theta

    def clip_force(self, force_n: object) -> float:
        """Validate a force and clip it to the force limit, as :meth:`step` does."""
        limit = self.params.force_limit_n
        return min(max(check_force(force_n), -limit), limit)

    def raw_step(self, state: np.ndarray, force_n: float) -> np.ndarray:
        """One integration step with no clip, cap or wrap (for tests and solvers)."""
        return np.asarray(self._rk4_fn(np.asarray(state, dtype=float), float(force_n))).ravel()

    @property
    def rk4_function(self) -> ca.Function:
        """The CasADi ``Function`` of one integration step (no clip, cap or wrap)."""
        return self._rk4_fn

    @property
    def step_function(self) -> ca.Function:
        """The CasADi ``Function`` of one environment step (clip, integrate, wrap, cap)."""
        return self._step_fn

    def rollout(self, forces_n: np.ndarray, state: np.ndarray | None = None) -> np.ndarray:
        """Run a known force sequence (or a batch of them) and return the visited states.

        :param forces_n: shape ``(T,)`` for one rollout or ``(B, T)`` for ``B`` rollouts.
        :param state: start state(s), shape ``(4,)`` or ``(B, 4)``; default the reset state.
        :returns: states of shape ``(T + 1, 4)`` or ``(B, T + 1, 4)``, each step exactly as
            :meth:`step` (clip, integrate, wrap, cap).

        The whole rollout is one CasADi call (``Function.mapaccum`` over time, ``Function.map``
        over the batch), about 2 us per environment step.
        """
        forces = np.asarray(forces_n, dtype=float)
        single = forces.ndim == 1
        if single:
            forces = forces[None, :]
        if forces.ndim != 2 or forces.shape[1] == 0:
            raise ValueError(f"forces must have shape (T,) or (B, T) with T >= 1, got {np.shape(forces_n)}")
        if not np.all(np.isfinite(forces)):
            raise ValueError("forces must be finite (found NaN or inf)")
        batch, horizon = forces.shape
        if state is None:
            start = np.tile(self.reset_state(), (batch, 1))
        else:
            given = np.asarray(state, dtype=float)
            if given.shape not in {(4,), (batch, 4)}:
                raise ValueError(f"state must have shape (4,) or ({batch}, 4), got {given.shape}")
            start = np.broadcast_to(given, (batch, 4)).copy()
            start[:, 2] = wrap_angle(start[:, 2])
        key = (batch, horizon)
        fn = self._rollout_fns.get(key)
        if fn is None:
            fn = self._step_fn.mapaccum(horizon)
            if batch > 1:
                fn = fn.map(batch)
            self._rollout_fns[key] = fn
        # mapaccum: (4, 1) start and (1, T) forces -> (4, T); map stacks batches horizontally.
        out = np.asarray(fn(start.T, forces.reshape(1, batch * horizon)))
        traj = out.reshape(4, batch, horizon).transpose(1, 2, 0)
        states = np.concatenate([start[:, None, :], traj], axis=1)
        return states[0] if single else states

    def reset_state(self) -> np.ndarray:
        """The state :meth:`reset` starts from: cart at rest at 0, pole at the initial angle."""
        return np.array([0.0, 0.0, wrap_angle(self.params.initial_theta_rad), 0.0])

    def episode_reward(self, forces_n: np.ndarray) -> float:
        """Mean step reward of the episode that applies ``forces_n`` from the reset state."""
        states = self.rollout(forces_n)
        return float(np.mean(reward(states[1:, 2], states[1:, 3])))
