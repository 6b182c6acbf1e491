"""A controller you can take away: what a run learned, acting on observations, learning nothing.

A :class:`Controller` holds the qualitative model, the state space, the observed transitions,
the reachable-acceleration fields, the plan that worked, the goal's regulator and the wall guard
where the domain needs them, and runs the same executor with
re-planning by clingo as training does (:mod:`qreason.assembly`, :class:`~qreason.episode.PlannedEpisode`),
with every learning step left out: no refinement, no new landmark, no tuning. A failed plan step
is still barred for the rest of the episode and a new plan is made, as in training.

It is made from a run folder (its ``checkpoint.npz``) or from an exported file
(``qreason export RUN_DIR --out FILE``, :meth:`Controller.save`): the safe state format of
:mod:`qreason.safestate` (kind ``controller``), which carries the domain (its name, or the
description's TOML text), the plant's keyword arguments and the rule files it was trained with.

>>> # import gymnasium as gym; import sim
>>> # controller = Controller.load("runs/cartpole")
>>> # env = gym.make("sim:CartPoleSwingUp-v0"); obs, _ = env.reset(seed=0)
>>> # action, _ = controller.predict(obs, episode_start=True)
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from qreason.assembly import chains, make_executor, make_planner
from qreason.checkpoint import ALLOWED, load_checkpoint
from qreason.episode import PlannedEpisode
from qreason.errors import InputError
from qreason.estimator import EstimatingPlant, StateEstimator
from qreason.expression import observe_all
from qreason.goal import in_region
from qreason.guard import Guard
from qreason.io import atomic_path
from qreason.plannercache import CachedPlans
from qreason.plans import Chooser, choose_by
from qreason.records import EpisodeTrace, LearnerSettings
from qreason.rules import rule_files
from qreason.safestate import load_state, save_state
from qreason.task import Task
from qreason.transitions import TransitionTable

__all__ = ["Controller", "KIND", "EvaluatedEpisode", "knowledge_of"]

KIND = "controller"


@dataclasses.dataclass
class EvaluatedEpisode:
    """One evaluation episode: its reward as the task scores it, success, and the plant's own return.

    :param gym_return: the gymnasium environment's return (the sum of its rewards) for a
        gymnasium domain, else ``None``.
    """

    reward: float
    success: bool
    terminated: bool
    steps: int
    gym_return: float | None = None


class Controller:
    """A frozen learned controller (see the module docstring).

    :param task: the task it acts in (its domain gives the variables, controls and goal).
    :param knowledge: what was learned: ``settings``, ``model``, ``space``, ``observed``,
        ``fields``, ``top_speeds``, ``circular``, ``preferred``, ``rules`` (see :meth:`save`), and
        where the domain has them ``linear_hold`` (the goal's regulator, :mod:`qreason.linearhold`)
        and ``guard_lines`` (the wall guard's lines, :mod:`qreason.guard`).
    :param meta: how to rebuild the task: ``domain`` (a shipped name or ``description`` TOML
        text) and ``plant`` (keyword arguments).
    :param seed: seeds the generator of the plan choices with ``deterministic=False`` and of
        the random control used when no plan exists.
    """

    def __init__(self, task: Task, knowledge: Mapping[str, Any], meta: Mapping[str, Any], seed: int = 0) -> None:
        self.task, self.meta = task, dict(meta)
        self.knowledge = dict(knowledge)
        k = self.knowledge
        settings: LearnerSettings = k["settings"]
        self.settings = settings
        self.execution = settings.execution.resolved(task.domain.dt_s)
        self.space, self.model = k["space"], k["model"]
        _check_fits(task, self.space, self.model)
        self.preferred: list[str] | None = list(k["preferred"]) if k["preferred"] else None
        rules = [text for _, text in k["rules"]]
        self.planner = make_planner(settings, self.space, self.model, k["observed"], rules=rules)
        self._plans = CachedPlans(self.planner)
        self.executor = make_executor(task, settings.execution, k["circular"], k["fields"], k["top_speeds"])
        self.linear_hold = k.get("linear_hold")  # files from before the linear hold have none
        self.guard = Guard.of(task)
        self.guard.responses.update(k.get("guard_lines") or {})
        self.rng = np.random.default_rng(seed)
        failed, seen = dict(k.get("failed") or {}), k["observed"].counts()  # older files have no failures
        self._random_choice: Chooser = choose_by(self.execution, failed, seen)
        self._first: Chooser = choose_by(self.execution, failed, seen, deterministic=True)
        self._episodes: dict[int, PlannedEpisode] = {}
        self._fresh: set[int] = set()
        self._estimators: dict[int, StateEstimator] = {}  # noisy sensors: each environment's filter

    def _estimate(self, x: np.ndarray, env: int, first: bool) -> np.ndarray:
        """``x`` through environment ``env``'s state estimator where the sensors are noisy (else as it is)."""
        if not self.settings.sensor_noise:
            return x
        if first or env not in self._estimators:
            self._estimators[env] = self._new_estimator()
            return self._estimators[env].reset(x)
        return self._estimators[env].update(x)

    def _new_estimator(self) -> StateEstimator:
        """A fresh state estimator of the learned chains, from the settings' sensor noise."""
        return StateEstimator.for_task(self.task, dict(self.settings.sensor_noise),
                                       chains(self.task, self.knowledge["circular"]))

    # -- making one ----------------------------------------------------------------------------
    @classmethod
    def from_learner(cls, learner: Any, meta: Mapping[str, Any], seed: int = 0) -> Controller:
        """The controller of a :class:`~qreason.learner.Learner`'s current knowledge (read, never changed)."""
        return cls(learner.task, knowledge_of(learner.state(), learner.task), _portable(meta), seed)

    @classmethod
    def load(cls, path: str | os.PathLike[str], *, plant: Mapping[str, Any] | None = None,
             domain: str | None = None, seed: int = 0, trust: bool = False) -> Controller:
        """The controller in a run folder (its checkpoint) or an exported file.

        :param path: a ``qreason train`` run folder, or a file written by :meth:`save`.
        :param plant: plant keyword arguments that replace the saved ones (a changed plant).
        :param domain: a domain (shipped name or description file) to act in instead of the saved
            one; it must have the same variables and controls.
        :param seed: see the class.
        :param trust: the user trusts the description the file or folder carries: its plant may be
            built even if it names code no installed package registers (``--trust``).
        :raises InputError: not a run folder or a controller file, or one that cannot be trusted.
        """
        p = Path(path)
        if p.is_dir():
            meta, state = load_checkpoint(p, "export, evaluate and Controller.load")
            meta = _portable(meta)
            task = _task(meta, plant, domain, trust)
            knowledge = knowledge_of(state, task)
        else:
            if not p.is_file():
                raise InputError(f"{p} is neither a run folder nor a controller file; pass `qreason train`'s --out "
                                 "folder or a file from `qreason export`")
            data = load_state(p, kind=KIND, allowed=ALLOWED)
            if not isinstance(data, dict) or not {"meta", "knowledge"} <= set(data):
                raise InputError(f"{p} is not a qreason controller (no meta and knowledge); export it again")
            meta, knowledge = data["meta"], data["knowledge"]
            task = _task(meta, plant, domain, trust)
        return cls(task, knowledge, meta if plant is None else {**meta, "plant": {**meta.get("plant", {}), **plant}},
                   seed)

    def save(self, path: str | os.PathLike[str]) -> Path:
        """Write the controller to ``path`` (atomically), in the safe format; :meth:`load` reads it back."""
        from qreason.version import __version__

        target = Path(path)
        if target.is_dir():
            raise InputError(f"{target} is a folder; give the controller a file name, e.g. {target / 'controller.npz'}")
        with atomic_path(target) as tmp:
            save_state(tmp, {"meta": self.meta, "knowledge": self.knowledge}, kind=KIND, allowed=ALLOWED,
                       meta={"qreason": __version__})
        return target

    # -- acting --------------------------------------------------------------------------------
    def variables(self, observation: Any) -> np.ndarray:
        """The domain's variables of one observation (mapped by the description's ``observe`` expressions)."""
        observe = getattr(self.task, "observe", None)
        if observe:
            return observe_all(observe, observation)
        x = np.asarray(observation, dtype=float).ravel()
        names = self.task.domain.names
        if x.shape != (len(names),):
            raise InputError(f"an observation of {x.size} values; this controller takes {len(names)} "
                             f"({', '.join(names)})")
        return x

    def _episode(self, rng: np.random.Generator, deterministic: bool = True, plant: Any = None) -> PlannedEpisode:
        """A new episode over what was learned: the remembered plan first, plans chosen as ``deterministic`` says."""
        return PlannedEpisode(self.task, self.space, self.model, self._plans, self.executor, self.settings.execution,
                              rng, choose=self._chooser(deterministic), plant=plant, preferred=self.preferred,
                              guard=self.guard.fresh(), linear_hold=self.linear_hold)

    def _chooser(self, deterministic: bool) -> Chooser:
        return self._first if deterministic else self._random_choice

    def reset(self, observation: Any = None, env: int = 0) -> None:
        """Begin a new episode (for environment ``env`` of a batch); with ``observation``, plan from it now."""
        self._episodes.pop(env, None)
        self._fresh.discard(env)
        if observation is not None:
            ep = self._episodes[env] = self._episode(self.rng)
            ep.start(self._estimate(self.variables(observation), env, first=True))
            self._fresh.add(env)

    def act(self, observation: Any, deterministic: bool = True, env: int = 0) -> np.ndarray:
        """The controls for ``observation``, the next observation of the episode in progress.

        The first observation of an episode (after :meth:`reset`, or the very first call) is
        located and planned from; every later one is compared with the plan (progress, failure,
        a plan step stuck) before the executor decides.

        :param deterministic: ``True``: among equally short new plans, always the first in the
            canonical order; ``False``: a seeded uniform choice, as in training.
        """
        x = self.variables(observation)
        ep = self._episodes.get(env)
        if ep is None:
            ep = self._episodes[env] = self._episode(self.rng)
            ep.start(self._estimate(x, env, first=True))
        elif env in self._fresh:  # reset(observation) planned already: this is that first observation
            self._fresh.discard(env)
            if not self.settings.sensor_noise:  # (a filtered one was estimated by reset already)
                ep.obs = ep.now = x
        else:
            ep.observe(self._estimate(x, env, first=False))
        ep.choose = self._chooser(deterministic)
        if self.reached(env):  # a reach goal entered: the task is done, nothing more is pushed
            return np.array([c.neutral for c in self.task.domain.controls], dtype=float)
        return ep.control().copy()

    def reached(self, env: int = 0) -> bool:
        """Whether the episode in progress in ``env`` has entered the reach goal's region (its
        last observation lies in it; :meth:`act` then returns the neutral controls). Always
        ``False`` for a held goal, which is never done."""
        ep = self._episodes.get(env)
        domain = self.task.domain
        return bool(domain.reach) and ep is not None and ep.obs.size > 0 and in_region(domain.reach, ep.names, ep.obs)

    def predict(self, observation: Any, state: Any = None, episode_start: Any = None,
                deterministic: bool = True) -> tuple[np.ndarray, Any]:
        """stable-baselines3's ``predict``: ``(action, state)`` for one observation or a batch.

        :param observation: one observation, or a batch (one row per environment of a vector env).
        :param state: passed back unchanged (the controller keeps each environment's episode itself).
        :param episode_start: a bool, or one per environment: ``True`` where an episode begins
            (``None``: only the very first call begins one).
        :param deterministic: see :meth:`act`.
        :returns: the action (float32, as Box spaces take it), one row per environment for a batch.
        """
        obs = np.asarray(observation, dtype=float)
        batch = obs.ndim == 2
        rows = obs if batch else obs[None, :]
        starts = np.broadcast_to(np.asarray(False if episode_start is None else episode_start, dtype=bool),
                                 (len(rows),))
        actions = []
        for i, row in enumerate(rows):
            if starts[i]:
                self.reset(env=i)
            actions.append(self.act(row, deterministic=deterministic, env=i))
        out = np.asarray(actions, dtype=np.float32)
        return (out if batch else out[0]), state

    # -- evaluating ----------------------------------------------------------------------------
    def run_episode(self, plant: Any = None, rng: np.random.Generator | None = None,
                    deterministic: bool = True) -> tuple[EvaluatedEpisode, EpisodeTrace]:
        """One whole episode on ``plant`` (default: a new one from the task), as training runs it, learning nothing.

        :param rng: resets the plant and makes the random choices (default: the controller's).
        """
        rng = rng if rng is not None else self.rng
        plant = plant if plant is not None else self.task.make_plant()
        if self.settings.sensor_noise:  # seen through the state estimator, as in training
            plant = EstimatingPlant(plant, self._new_estimator())
        trace = self._episode(rng, deterministic, plant).run()
        task = self.task
        result = EvaluatedEpisode(
            reward=task.episode_reward(trace.rewards, trace.terminated),
            success=bool(task.success(trace.measured, trace.terminated)),
            terminated=trace.terminated, steps=len(trace.rewards),
            gym_return=float(plant.episode_return) if hasattr(plant, "episode_return") else None,
        )
        close = getattr(plant, "close", None)
        if callable(close):
            close()
        return result, trace


def _check_fits(task: Task, space: Any, model: Any) -> None:
    """Refuse a domain whose variables or controls are not the ones the controller was learned on."""
    domain = task.domain
    actions = sorted({c.action for r in model.regions for c in r.constraints})
    controls = [c.name for c in domain.controls]
    if tuple(space.names) != tuple(domain.names) or not set(actions) <= set(controls):
        raise InputError(f"the domain {task.name} has variables ({', '.join(domain.names)}) and controls "
                         f"({', '.join(controls)}); this controller was learned on variables "
                         f"({', '.join(space.names)}) and controls ({', '.join(actions)}): act in a domain like it")


def knowledge_of(state: Mapping[str, Any], task: Task) -> dict[str, Any]:
    """What a controller keeps of a learner's state (:meth:`Learner.state`): nothing of its traces or samples.

    :raises InputError: the run has not planned yet (no model or state space).
    """
    if state.get("model") is None or state.get("space") is None:
        raise InputError("the run has no model yet (it stopped during its random experiments); "
                         "train it past its experimentation episodes first")
    settings: LearnerSettings = state["settings"]
    memory = state["memory"]
    table: TransitionTable = state["transitions"]
    rules = [(p.name, p.read_text(encoding="utf-8")) for p in rule_files(settings.rules_dir)]
    return {
        "settings": dataclasses.replace(settings, rules_dir=None),
        "model": state["model"],
        "space": state["space"],
        "observed": TransitionTable(observed={pair: dict(a) for pair, a in table.observed.items()}),
        "failed": dict(table.failed),  # evidence for the reliable plan choice only, never the planner's
        "fields": dict(state["fields"]),
        "top_speeds": dict(state["top_speeds"]),
        "circular": sorted(state["_circular"]),
        "preferred": list(memory.preferred) if memory.preferred else None,
        "rules": rules,
        "linear_hold": state.get("linear_hold"),
        "guard_lines": dict(Guard.of(task, state.get("traces") or []).responses),
    }


def _portable(meta: Mapping[str, Any]) -> dict[str, Any]:
    """``meta`` with a description file's path replaced by its text (a file moved elsewhere still loads)."""
    from qreason.domains import shipped_domains

    domain = meta.get("domain")
    out = {"domain": domain, "plant": dict(meta.get("plant") or {})}
    if isinstance(domain, str) and domain not in shipped_domains():
        try:
            out["description"] = Path(domain).read_text(encoding="utf-8")
        except OSError as exc:
            raise InputError(f"the run's domain description {domain} cannot be read ({exc.strerror}); "
                             "put it back where the run found it") from exc
    return out


def _task(meta: Mapping[str, Any], plant: Mapping[str, Any] | None, domain: str | None, trust: bool) -> Task:
    from qreason.domainfile import description_from_text
    from qreason.domains import get_task

    kwargs = {**dict(meta.get("plant") or {}), **dict(plant or {})}
    if domain is not None:
        return get_task(domain, kwargs, trust)
    if "description" in meta:  # someone else's file: its plant is built only from registered code, or trusted
        described = description_from_text(str(meta["description"]), label="the controller's domain description",
                                          trust=trust)
        plant_ref = described.plant.get("factory") or f"gymnasium {described.plant.get('gymnasium')}"
        return described.safe_task(kwargs, f"the controller's plant is named by the description inside the file "
                                   f"({plant_ref}), which no installed package registers; pass --trust if you trust "
                                   "the file, or --domain with a description you trust")
    return get_task(str(meta["domain"]), kwargs, trust)

