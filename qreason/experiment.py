"""Experiments: random controls held for random durations, run on a plant, and the samples they give.

An experimentation episode (:func:`random_episode`) starts the plant, draws a random schedule
for every control (uniform in its limits, each value held for a random duration in the task's
``experiment_hold_s``, :func:`~qreason.samples.random_schedule`) and applies it. Optionally the
schedule is mirrored about the neutral control when it would start the same way as the previous
experiment's (``alternate``). :func:`episode_samples` turns an episode into induction samples: per
derivative chain, the control, the position, the velocity and the acceleration differenced from
the observed positions. :func:`experiment` does both for several episodes (``qreason induce
--collect``); the learner calls the two parts itself. Any :class:`~qreason.task.Plant` serves.

>>> # samples = experiment(get_task("cartpole"), np.random.default_rng(0), episodes=3)
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import numpy as np

from qreason.acceleration import AccelerationField
from qreason.delay import applied_controls
from qreason.errors import InputError
from qreason.executor import Chain
from qreason.guard import Guard
from qreason.records import EpisodeTrace
from qreason.samples import Samples, below_speed_limit, random_schedule, samples_from_positions
from qreason.task import Plant, Task, terminated, true_observation

__all__ = ["Pump", "random_episode", "episode_samples", "chains_of", "experiment", "without_hold", "estimate_delay"]

#: The longest delay :func:`estimate_delay` considers, in control periods.
MAX_DELAY_STEPS = 5


def random_episode(task: Task, plant: Plant, rng: np.random.Generator, previous: np.ndarray | None = None,
                   alternate: bool = False, guard: Guard | None = None,
                   informed: bool = False) -> tuple[EpisodeTrace, np.ndarray]:
    """One episode of random controls held for random durations (``informed``: pumping).

    :param task: the task (controls and their limits, step time, episode length, hold range).
    :param plant: the plant to run (reset first, with ``rng``).
    :param rng: the source of every random choice.
    :param previous: the first control values of the previous experiment (``None``: none).
    :param alternate: mirror a control's schedule about its neutral value when it would start on
        the same side as ``previous``.
    :param guard: keeps bounded positions off their walls (:mod:`qreason.guard`): where it brakes,
        its control replaces the schedule's (the trace holds the controls applied; a braking run is
        a segment of its own). It learns from every step.
    :param informed: after the first :data:`PUMP_AFTER_S` (at least :data:`PUMP_AFTER_STEPS` steps),
        the first control keeps the schedule's distance from its neutral value but takes the side
        that accelerates the first chain's position the way it moves (:class:`Pump`): energy
        pumping, on any chain, from what this episode's first steps measured. The schedule's random magnitudes and hold
        times still vary the control (Padé needs the variety), and only a share
        :data:`PUMP_SHARE` of its held values is pumped (drawn with ``rng``): the others keep the
        schedule's sign, so both signs of the control are seen at the same states; a step where
        the effect or the motion has no sign keeps the schedule's value.
    :returns: the trace (kind ``experiment``; it stops where the plant terminates the episode) and
        the segment id of every step (one id per held value, counted from 0).
    """
    domain = task.domain
    steps = task.episode_steps
    obs = [np.asarray(plant.reset(rng), dtype=float)]
    truth = true_observation(plant)
    truths: list[np.ndarray | None] | None = [truth] if truth is not None else None
    controls = np.empty((steps, len(domain.controls)))
    segments = np.zeros(steps, dtype=np.int64)  # the first control's (a description has at least one)
    for j, control in enumerate(domain.controls):
        scale = max(abs(control.low), abs(control.high))
        f, seg = random_schedule(rng, 1, steps, domain.dt_s, scale, task.experiment_hold_s)
        schedule = f[0]
        neutral = control.neutral
        if (alternate and previous is not None
                and np.sign(schedule[0] - neutral) == np.sign(previous[j] - neutral)):
            schedule = 2 * neutral - schedule  # mirrored: as likely, and it starts the other way
        controls[:, j] = np.clip(schedule, control.low, control.high)
        if j == 0:
            segments = seg[0]
    rewards = np.empty(steps)
    ended = None
    guarded = informed
    active = guard if guard is not None and guard.active else None
    pump = Pump(task, obs[0]) if informed else None
    # each held value of the schedule is pumped with probability PUMP_SHARE, else left as drawn: the
    # control's sign then varies at the same states (pumped, it follows the motion's), which Padé needs
    pumped = rng.random(int(segments.max()) + 1) < PUMP_SHARE if informed else None
    for t in range(steps):  # (segments are the schedule's until the loop ends)
        if pump is not None and pumped is not None and pumped[segments[t]]:
            controls[t, 0] = pump.control(t, obs[-1], controls[t, 0])
        if active is not None:
            brake = active.check(obs[-1])
            if brake is not None:
                controls[t, 0], guarded = brake, True
        nxt, rewards[t] = plant.step(controls[t])
        obs.append(np.asarray(nxt, dtype=float))
        if pump is not None:
            pump.step(float(controls[t, 0]), obs[-1])
        if active is not None:
            active.step(obs[-2], float(controls[t, 0]), obs[-1])
        if truths is not None:
            truths.append(true_observation(plant))
        if terminated(plant):  # nothing after the plant's end is a sample of it
            ended = t + 1
            break
    if guarded:  # one segment per held value of the controls applied (braked or pumped)
        changed = np.any(controls[1:] != controls[:-1], axis=1)
        segments = np.concatenate([[0], np.cumsum(changed)]).astype(np.int64)
    trace = EpisodeTrace(controls, np.array(obs), rewards, kind="experiment",
                         true_observations=np.array(truths) if truths is not None else None)
    if ended is not None:
        trace.end_at(ended)
        segments = segments[:ended]
    return trace, segments


#: An informed experiment follows its random schedule this long first (seconds, or steps at ``dt_s = 1``) ...
PUMP_AFTER_S = 1.0
#: ... and at least this many steps, so that the control's effect has been measured.
PUMP_AFTER_STEPS = 10
#: The share of the schedule's held values an informed experiment pumps (the rest stay as drawn:
#: pumped, the control's sign is the motion's, and Padé could not tell the control's effect from
#: the state's where both signs are not seen).
PUMP_SHARE = 0.5


class Pump:
    """Energy pumping on the first chain: push the way it moves, with the control's measured sign.

    The sign of the control's effect is that of the covariance of the first control with the
    change of the first chain's velocity over the steps of the warm-up (no model is needed: a
    pendulum hanging down, whose acceleration falls with the force, is pumped by pushing against
    its motion, and one whose acceleration rises with it, by pushing along). Only the warm-up's
    steps count: there the control is the random schedule's, independent of the state; once
    pumped it depends on the motion, and a velocity the plant resets (a car stopped at a wall)
    would then read as the control's effect. The pumped control is the schedule's distance from
    the neutral control, on the side the sign says, within the limits.

    :param task: the task (its first chain and control, the step time).
    :param first: the episode's first observation.
    """

    def __init__(self, task: Task, first: np.ndarray) -> None:
        chain = chains_of(task)[0]
        control = task.domain.controls[0]
        self.neutral, self.low, self.high = control.neutral, control.low, control.high
        self.velocity = task.domain.names.index(chain.velocity)
        self.after = max(PUMP_AFTER_STEPS, round(PUMP_AFTER_S / task.domain.dt_s))
        self.last_v = float(first[self.velocity])
        self.n = self.steps = 0  # warm-up steps counted, steps made
        self.sums = np.zeros(3)  # of u, dv and u dv over the n steps so far

    def control(self, t: int, obs: np.ndarray, scheduled: float) -> float:
        """The first control at step ``t``: ``scheduled`` with the pumping sign once it is known."""
        if t < self.after or self.n < 2:
            return scheduled
        su, sdv, sudv = self.sums
        effect = np.sign(self.n * sudv - su * sdv)  # the sign of cov(u, dv)
        motion = np.sign(float(obs[self.velocity]))
        if effect == 0 or motion == 0:
            return scheduled
        u = self.neutral + effect * motion * abs(scheduled - self.neutral)
        return float(min(max(u, self.low), self.high))

    def step(self, applied: float, nxt: np.ndarray) -> None:
        """Count a warm-up step just made: the control applied and the velocity's change."""
        v = float(nxt[self.velocity])
        dv, self.last_v = v - self.last_v, v
        if self.steps < self.after and math.isfinite(dv) and math.isfinite(applied):
            self.n += 1
            self.sums += (applied, dv, applied * dv)
        self.steps += 1


def chains_of(task: Task, periods: Mapping[str, float] | None = None) -> list[Chain]:
    """The derivative chain of every induced acceleration of ``task``.

    :param task: the task (its dependents and derivative chains).
    :param periods: position -> period, for the positions known to be circular.
    """
    periods = periods or {}
    out = []
    for dep in task.dependents:
        vel = task.velocity_of(dep)
        pos = task.position_of(vel)
        out.append(Chain(pos, vel, dep, periods.get(pos)))
    return out


def episode_samples(task: Task, trace: EpisodeTrace, episode: int, chains: Sequence[Chain],
                    drop_switch_samples: bool = False, segments: np.ndarray | None = None,
                    delay_steps: int = 0, estimated: bool = False) -> Samples:
    """Induction samples of one episode: per chain, control, position, velocity, acceleration.

    Every chain's columns come from the same steps: a sample is dropped when any chain's speed
    touches its limit (:func:`~qreason.samples.below_speed_limit`), so the columns stay aligned.

    :param task: the task (names, step time, speed limits).
    :param trace: the episode.
    :param episode: its number (the ``episode`` column).
    :param chains: the derivative chains to difference (:func:`chains_of`).
    :param drop_switch_samples: leave out every sample whose acceleration straddles a control
        switch (its averaged control is not the one that produced it).
    :param segments: the segment id of every step (a ``segment`` column; ``None``: none).
    :param delay_steps: the plant applies each control this many steps after it is commanded: each
        acceleration is paired with the control applied (:func:`~qreason.delay.applied_controls`).
    :param estimated: the observations are a state estimator's (:mod:`qreason.estimator`): a chain
        whose velocity is observed takes its acceleration from it, differenced once.
    """
    domain = task.domain
    controls = applied_controls(trace.controls, delay_steps, np.array([c.neutral for c in domain.controls]))
    names = domain.names
    if len(trace.observations) < 3:  # an episode ended after one step: no acceleration to difference
        empty = [c.name for c in domain.controls]
        empty += [n for ch in chains for n in (ch.position, ch.velocity, ch.acceleration)]
        empty += ["step"] + (["segment"] if segments is not None else []) + ["episode"]
        return Samples({n: np.empty(0) for n in dict.fromkeys(empty)})
    columns: dict[str, np.ndarray] = {}
    keep = np.ones(len(trace.observations) - 2, dtype=bool)
    for chain in chains:
        positions = trace.observations[:, names.index(chain.position)]
        keep &= below_speed_limit(positions, domain.dt_s, chain.period, task.speed_limits.get(chain.velocity))
        velocities = (trace.observations[:, names.index(chain.velocity)]
                      if estimated and chain.velocity in names else None)
        for j, control in enumerate(domain.controls):
            part = samples_from_positions(positions, controls[:, j], domain.dt_s, chain.period, velocities=velocities,
                                          segments=segments, action_name=control.name, position_name=chain.position,
                                          velocity_name=chain.velocity, acceleration_name=chain.acceleration)
            columns.update(part.columns)
    if drop_switch_samples:
        k = columns["step"].astype(int)
        keep &= np.all(controls[k - 1] == controls[k], axis=1)
    columns = {n: c[keep] for n, c in columns.items()}
    columns["episode"] = np.full(len(next(iter(columns.values()))), float(episode))
    return Samples(columns)


def experiment(task: Task, rng: np.random.Generator, episodes: int, plant: Plant | None = None,
               circular: Sequence[str] = ()) -> Samples:
    """The samples of ``episodes`` random experimentation episodes on the task's plant.

    :param task: the task.
    :param rng: the source of every random choice.
    :param episodes: how many episodes.
    :param plant: the plant (default: a new one from the task).
    :param circular: positions to difference the short way round their range (angles).
    :returns: every episode's samples, with ``episode`` and ``segment`` columns (segment ids
        unique over all episodes).
    """
    if episodes < 1:
        raise InputError(f"need at least 1 experimentation episode, got {episodes}")
    plant = plant if plant is not None else task.make_plant()
    periods = {}
    for name in circular:
        span = task.domain.variable(name).span
        if span is None:
            raise InputError(f"{name} has no finite range, so it cannot be circular")
        periods[name] = span
    chains = chains_of(task, periods)
    parts, offset = [], 0
    for e in range(episodes):
        trace, segments = random_episode(task, plant, rng)
        parts.append(episode_samples(task, trace, e, chains, segments=segments + offset))
        offset += int(segments.max()) + 1
    return Samples({n: np.concatenate([p[n] for p in parts]) for n in parts[0].names})


def without_hold(samples: Samples, trace: EpisodeTrace, delay_steps: int = 0) -> Samples:
    """``samples`` of ``trace`` without those of its smooth hold of the goal.

    There the control is a smooth function of the state (closed-loop data, small controls at one
    spot): it cannot tell the control's effect from the state's, so Padé would read constraints
    into it and the acceleration field would be outweighed in its bins. A sample goes when the
    control applied at the step it is differenced at, or the one before, was the hold's (with a
    delay of ``delay_steps``, the one commanded that many steps earlier).
    """
    held = trace.held
    if held is None or not len(samples):
        return samples
    applied = np.concatenate([np.zeros(delay_steps, dtype=bool), held])[: len(held)] if delay_steps > 0 else held
    step = np.clip(samples["step"].astype(int), 0, len(applied) - 1)
    keep = ~(applied[step] | applied[np.maximum(step - 1, 0)])
    return Samples({n: samples[n][keep] for n in samples.names})


def estimate_delay(task: Task, traces: Sequence[EpisodeTrace], chains: Sequence[Chain],
                   max_steps: int = MAX_DELAY_STEPS, estimated: bool = False) -> int:
    """The delay, in control periods, that best explains the experiments' accelerations.

    The experiments' random controls switch at random times, so every candidate delay pairs the
    accelerations with a shifted copy of the controls, and the field fitted on the true pairing
    explains them best. For every candidate ``d`` in ``0..max_steps`` the induction samples pair each
    acceleration with
    the control commanded ``d`` steps before; a reachable-acceleration field (a line per bin of the
    position) is fitted on each chain, and the candidate with the least squared residual over all
    chains wins (ties: the shorter delay).

    :param traces: the experimentation episodes (random controls held for random times).
    :param chains: the derivative chains (with the periods of circular positions).
    :param estimated: the observations are a state estimator's (see :func:`~qreason.experiment.episode_samples`).
    """
    domain = task.domain
    control = domain.controls[0]
    best, best_cost = 0, math.inf
    for d in range(max_steps + 1):
        cost = 0.0
        parts = [episode_samples(task, tr, e, chains, delay_steps=d, estimated=estimated)
                 for e, tr in enumerate(traces)]
        for chain in chains:
            pos = np.concatenate([p[chain.position] for p in parts])
            acc = np.concatenate([p[chain.acceleration] for p in parts])
            u = np.concatenate([p[control.name] for p in parts])
            if len(pos) < 2:
                continue
            var = domain.variable(chain.position)
            bounds = (var.low, var.high) if var.low is not None and var.high is not None else None
            field_ = AccelerationField.fit(pos, acc, u, (control.low, control.high), period=chain.period,
                                           bounds=bounds)
            predicted = np.array([field_.predict(float(x), float(v)) for x, v in zip(pos, u, strict=True)])
            cost += float(np.mean((acc - predicted) ** 2)) / max(float(np.var(acc)), 1e-12)
        if cost < best_cost * (1 - 1e-9):
            best, best_cost = d, cost
    return best


def traces_samples(task: Task, traces: Sequence[EpisodeTrace], first: int, chains: Sequence[Chain],
                   drop_switch_samples: bool = False, delay_steps: int = 0, estimated: bool = False) -> Samples:
    """The induction samples of ``traces`` (:func:`episode_samples` of each, its hold left out), the
    first numbered episode ``first``.

    :param delay_steps: the actuator's delay: accelerations are paired with the control applied.
    :param estimated: accelerations from the estimated velocities (a noisy sensor).
    """
    parts = [without_hold(episode_samples(task, tr, first + e, chains, drop_switch_samples,
                                          delay_steps=delay_steps, estimated=estimated), tr, delay_steps)
             for e, tr in enumerate(traces)]
    return Samples({n: np.concatenate([p[n] for p in parts]) for n in parts[0].names})
