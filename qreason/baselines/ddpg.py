"""The DDPG baseline of the paper: stable-baselines3 DDPG on ``sim:CartPoleSwingUp-v0``.

Fixed by the paper ("Execution" section): actor and critic with hidden layers of 64 and 32 ReLU
units; the actor takes ``(theta, theta_dot)`` and outputs through ``tanh`` an action in
``[-1, 1]`` scaled to ``F in [-100, 100] N`` (here: gymnasium's ``RescaleAction`` around the
environment); the critic takes the observation and the action and outputs a linear Q-value;
Adam with learning rate 1e-3 for both; discount 0.99; batches of 32; unlimited replay memory
(a buffer as large as the whole run).

Left open by the paper, parameters of :class:`DDPGConfig`, chosen by the sweep of
``examples/ddpg_sweep.py`` (noise kind and scale, ``tau``; 3 seeds x 100 episodes): Ornstein-
Uhlenbeck exploration noise of sigma 0.2 in the normalised action (20 N; stable-baselines3's
default is *no* noise), soft target update ``tau = 0.005`` (SB3's default; Lillicrap et al. used
0.001), 100 uniform-random warm-up steps, one gradient step per environment step, raw (unscaled)
observations.

Differences from Lillicrap et al. that SB3 imposes: the action enters the critic at its input
(not at the second layer), no batch normalisation, no L2 on the critic.

The episode reward is qreason's: the mean of the 300 rewards of the states after each step of
the episode as played (exploration included). SB3's ``ep_rew_mean`` is the sum.

torch is run on one thread (on a 2-core machine its default is 10-40x slower).
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import asdict, dataclass, field
from typing import Any

import gymnasium as gym
import numpy as np

from qreason.errors import InputError
from sim.cartpole import CartPoleParams

__all__ = [
    "UPRIGHT_TOLERANCE_DEG",
    "BALANCE_WINDOW_STEPS",
    "DDPGConfig",
    "DDPGResult",
    "require_sb3",
    "make_env",
    "build_ddpg",
    "run_policy_episode",
    "train_ddpg",
    "train_ddpg_task",
]

logger = logging.getLogger(__name__)

UPRIGHT_TOLERANCE_DEG = 10.0
BALANCE_WINDOW_STEPS = 100
_NOISES = ("normal", "ou", "none")


def require_sb3() -> Any:
    """Import stable-baselines3 (and torch) or raise an ``InputError`` that says how to install them.

    :returns: the ``stable_baselines3`` module.
    """
    try:
        import stable_baselines3
        import torch  # noqa: F401
    except ImportError as exc:
        raise InputError(f"the DDPG baseline needs stable-baselines3 and torch ({exc}); "
                         "install the baseline extra: pip install -e '.[baseline]'") from None
    return stable_baselines3


@dataclass(frozen=True)
class DDPGConfig:
    """DDPG hyper-parameters: the paper's fixed ones and the open choices (see module docs).

    :param hidden_sizes: hidden layers of both the actor and the critic (paper: 64, 32, ReLU).
    :param learning_rate: Adam learning rate of both networks (paper: 1e-3).
    :param gamma: discount (paper: 0.99).
    :param batch_size: minibatch size (paper: 32).
    :param buffer_size: replay buffer size; ``None``: every transition of the run (paper: unlimited).
    :param noise: exploration noise: ``"ou"`` (Ornstein-Uhlenbeck, reset each episode; the
        default, best in ``examples/ddpg_sweep.py``: 3 of 3 seeds swung up within 100 episodes,
        against 1 of 3 with Gaussian 0.1), ``"normal"`` (Gaussian) or ``"none"``.
    :param noise_sigma: noise scale in the normalised action (0.2 = 20 N).
    :param ou_theta: mean reversion of the OU noise (per step, ``dt = 1``).
    :param tau: soft update rate of the target networks.
    :param learning_starts: uniform-random warm-up steps before the policy acts and learns.
    :param train_freq: environment steps between updates.
    :param gradient_steps: gradient steps per update.
    :param scale_observations: divide ``(theta, theta_dot)`` by ``(pi, max_speed)`` into ``[-1, 1]``.
    :param torch_threads: torch threads during training (restored afterwards).
    """

    hidden_sizes: tuple[int, ...] = (64, 32)
    learning_rate: float = 1e-3
    gamma: float = 0.99
    batch_size: int = 32
    buffer_size: int | None = None
    noise: str = "ou"
    noise_sigma: float = 0.2
    ou_theta: float = 0.15
    tau: float = 0.005
    learning_starts: int = 100
    train_freq: int = 1
    gradient_steps: int = 1
    scale_observations: bool = False
    torch_threads: int = 1

    def __post_init__(self) -> None:
        if self.noise not in _NOISES:
            raise InputError(f"DDPGConfig.noise must be one of {', '.join(_NOISES)}, got {self.noise!r}")
        checks = {
            "learning_rate": self.learning_rate > 0,
            "gamma": 0 <= self.gamma <= 1,
            "batch_size": self.batch_size >= 1,
            "buffer_size": self.buffer_size is None or self.buffer_size >= 1,
            "noise_sigma": self.noise_sigma >= 0,
            "ou_theta": self.ou_theta >= 0,
            "tau": 0 < self.tau <= 1,
            "learning_starts": self.learning_starts >= 0,
            "train_freq": self.train_freq >= 1,
            "gradient_steps": self.gradient_steps >= 1 or self.gradient_steps == -1,
            "torch_threads": self.torch_threads >= 1,
            "hidden_sizes": len(self.hidden_sizes) >= 1 and all(int(h) >= 1 for h in self.hidden_sizes),
        }
        bad = [name for name, ok in checks.items() if not ok]
        if bad:
            values = ", ".join(f"{b}={getattr(self, b)!r}" for b in bad)
            raise InputError(f"DDPGConfig: invalid {', '.join(bad)} ({values})")


@dataclass
class DDPGResult:
    """One training run.

    :param seed: the seed.
    :param config: the hyper-parameters.
    :param episode_rewards: per training episode, the mean of its 300 step rewards as played.
    :param balanced: per training episode, ``|theta| <= 10 deg`` at every one of its last 100 steps.
    :param wall_time_s: wall time of the training (evaluations excluded).
    :param env_steps: environment steps of the training.
    :param eval_after_episodes: training episodes after which the deterministic policy was evaluated.
    :param eval_rewards: episode reward of each evaluation.
    :param eval_balanced: balanced flag of each evaluation.
    :param model: the trained SB3 model (not serialised).
    """

    seed: int
    config: DDPGConfig
    episode_rewards: np.ndarray
    balanced: np.ndarray
    wall_time_s: float
    env_steps: int
    eval_after_episodes: list[int] = field(default_factory=list)
    eval_rewards: list[float] = field(default_factory=list)
    eval_balanced: list[bool] = field(default_factory=list)
    model: Any = field(default=None, repr=False)

    def to_json(self) -> dict[str, Any]:
        """JSON-ready values (everything but the model)."""
        return {
            "seed": self.seed,
            "config": asdict(self.config),
            "episode_rewards": [float(r) for r in self.episode_rewards],
            "balanced": [bool(b) for b in self.balanced],
            "wall_time_s": self.wall_time_s,
            "env_steps": self.env_steps,
            "eval_after_episodes": list(self.eval_after_episodes),
            "eval_rewards": list(self.eval_rewards),
            "eval_balanced": list(self.eval_balanced),
        }


class _EpisodeRecorder(gym.Wrapper):
    """Records each finished episode's mean step reward and balanced flag (from the true state)."""

    def __init__(self, env: gym.Env, episode_steps: int) -> None:
        super().__init__(env)
        self.episode_steps = episode_steps
        self.rewards: list[float] = []
        self.balanced: list[bool] = []
        self._step_rewards: list[float] = []
        self._abs_theta: list[float] = []

    def reset(self, **kwargs: Any) -> tuple[Any, dict[str, Any]]:
        self._step_rewards, self._abs_theta = [], []
        return self.env.reset(**kwargs)

    def step(self, action: Any) -> tuple[Any, float, bool, bool, dict[str, Any]]:
        obs, r, terminated, truncated, info = self.env.step(action)
        self._step_rewards.append(float(r))
        self._abs_theta.append(abs(float(info["state"][2])))
        if terminated or truncated:
            window = self._abs_theta[-BALANCE_WINDOW_STEPS:]
            self.rewards.append(float(np.mean(self._step_rewards)))
            self.balanced.append(len(window) == BALANCE_WINDOW_STEPS
                                 and max(window) <= math.radians(UPRIGHT_TOLERANCE_DEG))
        return obs, float(r), terminated, truncated, info


def make_env(params: CartPoleParams | None = None, scale_observations: bool = False) -> gym.Env:
    """``sim:CartPoleSwingUp-v0`` with the action rescaled to ``[-1, 1]`` (``a = 1`` is the force limit).

    :param params: the plant (default: the paper's).
    :param scale_observations: divide the observation by ``(pi, max_speed_rad_s)``.
    """
    from gymnasium.wrappers import RescaleAction, TransformObservation

    params = params if params is not None else CartPoleParams()
    env = gym.make("sim:CartPoleSwingUp-v0", params=params, max_episode_steps=params.episode_steps)
    env = RescaleAction(env, min_action=np.float32(-1.0), max_action=np.float32(1.0))
    if scale_observations:
        scale = np.array([math.pi, params.max_speed_rad_s])
        space = gym.spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float64)
        env = TransformObservation(env, lambda obs: np.asarray(obs, dtype=np.float64) / scale, space)
    return env


def build_ddpg(env: gym.Env, config: DDPGConfig, seed: int, buffer_size: int) -> Any:
    """The SB3 ``DDPG`` model of ``config`` on ``env`` (CPU), seeded with ``seed``.

    :param env: the environment (its action space must be ``[-1, 1]``).
    :param config: the hyper-parameters.
    :param seed: seeds python, numpy, torch and the action space.
    :param buffer_size: replay buffer size used when ``config.buffer_size`` is ``None``.
    """
    sb3 = require_sb3()
    import torch
    from stable_baselines3.common.noise import NormalActionNoise, OrnsteinUhlenbeckActionNoise

    n_actions = int(np.prod(env.action_space.shape or (1,)))
    mean, sigma = np.zeros(n_actions), config.noise_sigma * np.ones(n_actions)
    noise: NormalActionNoise | OrnsteinUhlenbeckActionNoise | None
    if config.noise == "normal":
        noise = NormalActionNoise(mean, sigma)
    elif config.noise == "ou":
        noise = OrnsteinUhlenbeckActionNoise(mean, sigma, theta=config.ou_theta, dt=1.0)
    else:
        noise = None
    hidden = [int(h) for h in config.hidden_sizes]
    return sb3.DDPG(
        "MlpPolicy",
        env,
        learning_rate=config.learning_rate,
        buffer_size=config.buffer_size or buffer_size,
        learning_starts=config.learning_starts,
        batch_size=config.batch_size,
        tau=config.tau,
        gamma=config.gamma,
        train_freq=config.train_freq,
        gradient_steps=config.gradient_steps,
        action_noise=noise,
        policy_kwargs={"net_arch": {"pi": hidden, "qf": hidden}, "activation_fn": torch.nn.ReLU},
        seed=seed,
        device="cpu",
        verbose=0,
    )


def run_policy_episode(model: Any, env: gym.Env, seed: int | None = None) -> tuple[float, bool]:
    """Play one episode with the deterministic policy (no noise).

    :param model: an SB3 model.
    :param env: an environment from :func:`make_env` with the model's observation scaling.
    :param seed: passed to ``env.reset``.
    :returns: the episode reward (mean of the step rewards) and the balanced flag.
    """
    obs, _ = env.reset(seed=seed)
    rewards, abs_theta = [], []
    while True:
        action, _ = model.predict(obs, deterministic=True)
        obs, r, terminated, truncated, info = env.step(action)
        rewards.append(float(r))
        abs_theta.append(abs(float(info["state"][2])))
        if terminated or truncated:
            break
    window = abs_theta[-BALANCE_WINDOW_STEPS:]
    balanced = len(window) == BALANCE_WINDOW_STEPS and max(window) <= math.radians(UPRIGHT_TOLERANCE_DEG)
    return float(np.mean(rewards)), bool(balanced)


def train_ddpg(
    episodes: int,
    seed: int,
    config: DDPGConfig | None = None,
    params: CartPoleParams | None = None,
    eval_every_episodes: int = 0,
    final_eval: bool = True,
) -> DDPGResult:
    """Train DDPG for ``episodes`` episodes of the swing-up and record every episode.

    :param episodes: training episodes (each ``params.episode_steps`` steps).
    :param seed: seed of everything random (same seed, same episode rewards).
    :param config: hyper-parameters (default :class:`DDPGConfig()`).
    :param params: the plant (default: the paper's).
    :param eval_every_episodes: evaluate the deterministic policy after every this many training
        episodes (0: never during training).
    :param final_eval: evaluate the deterministic policy once after training.
    :returns: the per-episode record, wall time and steps, evaluations and the model.
    """
    if int(episodes) != episodes or episodes < 1:
        raise InputError(f"episodes must be a whole number >= 1, got {episodes!r}")
    if int(seed) != seed or seed < 0:
        raise InputError(f"seed must be a whole number >= 0, got {seed!r}")
    if eval_every_episodes < 0:
        raise InputError(f"eval_every_episodes must be >= 0, got {eval_every_episodes}")
    require_sb3()
    import torch
    from stable_baselines3.common.callbacks import BaseCallback

    config = config if config is not None else DDPGConfig()
    params = params if params is not None else CartPoleParams()
    steps = params.episode_steps
    total = int(episodes) * steps
    evals: dict[str, list] = {"after": [], "reward": [], "balanced": []}
    eval_time = [0.0]

    def evaluate(model: Any, after: int) -> None:
        start = time.perf_counter()
        r, ok = run_policy_episode(model, eval_env, seed=seed)
        evals["after"].append(after)
        evals["reward"].append(r)
        evals["balanced"].append(ok)
        eval_time[0] += time.perf_counter() - start
        logger.info("seed %d: deterministic policy after %d episodes: reward %.4f%s", seed, after, r,
                    " (balanced)" if ok else "")

    class _Progress(BaseCallback):
        def _on_step(self) -> bool:
            if self.locals["dones"][0]:
                done = len(recorder.rewards)
                logger.debug("seed %d episode %d: reward %.4f", seed, done, recorder.rewards[-1])
                if eval_every_episodes and done % eval_every_episodes == 0:
                    evaluate(self.model, done)
            return True

    previous_threads = torch.get_num_threads()
    torch.set_num_threads(config.torch_threads)
    try:
        recorder = _EpisodeRecorder(make_env(params, config.scale_observations), steps)
        eval_env = make_env(params, config.scale_observations)
        model = build_ddpg(recorder, config, seed, buffer_size=total)
        start = time.perf_counter()
        model.learn(total_timesteps=total, callback=_Progress(), progress_bar=False)
        wall = time.perf_counter() - start - eval_time[0]
        if final_eval and (not evals["after"] or evals["after"][-1] != len(recorder.rewards)):
            evaluate(model, len(recorder.rewards))
    finally:
        torch.set_num_threads(previous_threads)
    return DDPGResult(
        seed=int(seed),
        config=config,
        episode_rewards=np.array(recorder.rewards),
        balanced=np.array(recorder.balanced, dtype=bool),
        wall_time_s=wall,
        env_steps=int(model.num_timesteps),
        eval_after_episodes=evals["after"],
        eval_rewards=evals["reward"],
        eval_balanced=evals["balanced"],
        model=model,
    )


def train_ddpg_task(task: Any, episodes: int, seed: int, config: DDPGConfig | None = None) -> DDPGResult:
    """Train DDPG on any qreason task (:class:`~qreason.baselines.taskenv.TaskEnv`: the task's own
    plant, reward, termination and success) for ``episodes`` episodes, scored as qreason scores its own.

    The paper's cart-pole keeps :func:`train_ddpg` (the README's figures); this is the same agent
    on any other domain (``qreason bench --domain``), e.g. the cart-pole on a track, where an
    episode that leaves the track ends there and its lost steps score the worst step reward.

    :param task: the task (a :class:`~qreason.task.Task`).
    :param episodes: training episodes (an episode the plant ends early counts as one).
    :param seed: seed of everything random.
    :param config: hyper-parameters (default :class:`DDPGConfig()`; ``scale_observations`` is ignored).
    """
    if int(episodes) != episodes or episodes < 1:
        raise InputError(f"episodes must be a whole number >= 1, got {episodes!r}")
    if int(seed) != seed or seed < 0:
        raise InputError(f"seed must be a whole number >= 0, got {seed!r}")
    require_sb3()
    import torch
    from stable_baselines3.common.callbacks import BaseCallback

    from qreason.baselines.taskenv import TaskEnv

    config = config if config is not None else DDPGConfig()
    env = TaskEnv(task, seed=seed)
    total = int(episodes) * task.episode_steps

    class _Stop(BaseCallback):
        def _on_step(self) -> bool:
            return len(env.scores) < episodes  # terminated episodes are short: stop after `episodes`

    previous_threads = torch.get_num_threads()
    torch.set_num_threads(config.torch_threads)
    try:
        model = build_ddpg(env, config, seed, buffer_size=total)
        start = time.perf_counter()
        model.learn(total_timesteps=total, callback=_Stop(), progress_bar=False)
        wall = time.perf_counter() - start
    finally:
        torch.set_num_threads(previous_threads)
    scores = env.scores[:episodes]
    return DDPGResult(
        seed=int(seed),
        config=config,
        episode_rewards=np.array([s.reward for s in scores]),
        balanced=np.array([s.success for s in scores], dtype=bool),
        wall_time_s=wall,
        env_steps=int(model.num_timesteps),
        model=model,
    )
