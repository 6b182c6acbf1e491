"""The run folder of a training run: what it leaves, written atomically, and its checkpoint.

After every episode the learner's state (and that of its random generator) is saved to
``checkpoint.npz`` (:mod:`qreason.checkpoint`: the safe format, no pickle), so ``qreason train
--resume DIR`` continues exactly where the run stopped.
At every checkpoint ``summary.json`` is written too (``"complete": false``); at the end the folder
holds the files below, ``summary.json`` written last with ``"complete": true``, so a folder whose
final write failed (a full disk) never looks finished:

* ``summary.json``: ``complete``, ``episode_rewards``, ``gym_returns`` (a gymnasium plant's own
  return of each episode, else ``null``), ``balanced``, ``first_balanced_episode``
  (1-based or ``null``), ``seed``, ``wall_time_s``, the settings, and the final model as text;
* ``model.json``, ``model.txt``, ``model.lp`` (and ``model.png``);
* ``transitions.lp``: every fact of the final situation, replayable with ``qreason plan --facts``;
* ``plans.jsonl``: one line per plan chosen, with its episode and how it ended;
* ``trajectories.npz``: per episode the controls ``(E, T, m)`` applied and the observations
  ``(E, T + 1, k)``, so any result can be re-checked by replaying the controls; ``steps`` and
  ``terminated`` per episode (an episode the plant ended early is padded with NaN after its
  ``steps``); ``true_observations`` beside the observed ones where the plant's sensors are noisy;
  ``readings``, the sensors' raw readings, where a state estimator made the observations from
  them (``LearnerSettings.sensor_noise``);
* ``transfer.json`` (a run started with ``--init-from``): what the transfer kept and changed,
  see :func:`qreason.transfer.transfer_report`;
* ``learning_curve.png``; ``episode_last.png``, the final episode against time (every variable
  and control, units on every axis, the description's ``[reference]`` trajectory, e.g. the
  optimal-control bound, dashed beside it); ``episode_strip.png``, a strip of its frames when the
  task can draw itself.
"""

from __future__ import annotations

import json
import logging
import os
from pathlib import Path
from typing import Any

import numpy as np

from qreason.checkpoint import CHECKPOINT, load_checkpoint, save_checkpoint
from qreason.errors import InputError
from qreason.io import atomic_save_npz, atomic_write_json, atomic_write_text, ensure_dir
from qreason.learner import Learner

log = logging.getLogger(__name__)

__all__ = ["CHECKPOINT", "RUN_FILES", "save_checkpoint", "load_checkpoint", "write_run", "write_summary", "summary_of",
           "holds_run", "clear_run", "RunLock", "draw_episode"]

#: Every file a run (and ``qreason explain``) writes into its folder.
RUN_FILES = ("summary.json", "model.json", "model.txt", "model.lp", "model.png", "transitions.lp", "plans.jsonl",
             "trajectories.npz", "transfer.json", "learning_curve.png", "episode_last.png", "episode_strip.png",
             "explain.png", "explain_episode.png", "checkpoint.npz", "checkpoint.pkl", "domain.toml")
LOCK = ".qreason.lock"


def holds_run(folder: str | os.PathLike[str]) -> bool:
    """Whether ``folder`` holds (part of) a training run."""
    return any((Path(folder) / name).exists() for name in ("checkpoint.npz", "checkpoint.pkl", "summary.json"))


def clear_run(folder: str | os.PathLike[str]) -> None:
    """Remove a run's files from ``folder`` (``train --overwrite``); anything else in it is left alone."""
    for name in RUN_FILES:
        path = Path(folder) / name
        if path.is_file():
            path.unlink()


class RunLock:
    """A lock file that keeps two processes from writing one run folder (``with RunLock(folder): ...``).

    The file holds the writer's pid. A lock whose process no longer runs (stopped by ``kill -9``) is
    taken over; a live one is refused in one line.
    """

    def __init__(self, folder: str | os.PathLike[str]) -> None:
        self.path = Path(folder) / LOCK

    def __enter__(self) -> RunLock:
        for _ in range(2):
            try:
                fd = os.open(self.path, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
            except FileExistsError:
                pid = _pid_in(self.path)
                if pid is not None and pid != os.getpid() and _alive(pid):
                    raise InputError(f"{self.path.parent} is being written by another qreason process (pid {pid}); "
                                     "wait for it to finish or choose another --out") from None
                self.path.unlink(missing_ok=True)  # a stale lock: its process is gone
                continue
            with os.fdopen(fd, "w") as fh:
                fh.write(f"{os.getpid()}\n")
            return self
        raise InputError(f"cannot take the lock {self.path}; remove it if no qreason process uses the folder")

    def __exit__(self, *exc: object) -> None:
        if _pid_in(self.path) == os.getpid():
            self.path.unlink(missing_ok=True)


def _pid_in(path: Path) -> int | None:
    try:
        return int(path.read_text().strip())
    except (OSError, ValueError):
        return None


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # someone else's process: alive
        return True
    return True

def summary_of(learner: Learner, wall_time_s: float, meta: dict[str, Any], complete: bool = True) -> dict[str, Any]:
    """The ``summary.json`` document.

    :param complete: every file of the run folder is written (``False``: a checkpoint's summary).
    """
    rewards = [s.reward for s in learner.summaries]
    balanced = [s.balanced for s in learner.summaries]
    first = next((s.episode for s in learner.summaries if s.balanced), None)
    explored = [s.episode for s in learner.summaries if getattr(s, "explored_at", None) is not None]
    return {
        "complete": complete,
        "domain": meta.get("domain"),
        "seed": learner.settings.seed,
        "episodes": len(rewards),
        "episode_rewards": rewards,
        "balanced": balanced,
        "kinds": [s.kind for s in learner.summaries],
        "gym_returns": _gym_returns(learner),
        "terminated": [s.terminated for s in learner.summaries],
        "experimentation_episodes": learner.experiment_episodes,
        "explorations": len(explored),
        "explored_episodes": explored,
        "time": {"dt_s": learner.task.domain.dt_s, "episode_steps": learner.task.episode_steps,
                 "stuck_s": learner.execution.stuck_s, "max_time_s": learner.execution.max_time_s,
                 "experiment_hold_s": list(learner.task.experiment_hold_s),
                 "success_steps": learner.task.success_steps,
                 "delay_steps": learner.settings.execution.delay_steps,
                 "delay_estimated": getattr(learner, "delay_estimate", None) is not None},
        "first_balanced_episode": first,
        "wall_time_s": wall_time_s,
        "episode_wall_times_s": [s.wall_time_s for s in learner.summaries],
        "settings": meta.get("settings"),
        "model": learner.model.to_text() if learner.model is not None else None,
        "circular": sorted(learner.circular),
        "init_from": learner.transferred_from["folder"] if learner.transferred_from else None,
        "landmarks": [
            {"variable": sw.variable, "value": sw.value, "u": sw.tuner.value, "tuned": sw.tuner.converged,
             "trials": sw.tuner.history, "failed": list(sw.failed)}
            for sw in learner.switches
        ],
    }


def _gym_returns(learner: Learner) -> list[float] | None:
    """Gymnasium's return of every episode (a gymnasium domain), else ``None``."""
    returns = [getattr(s, "gym_return", None) for s in learner.summaries]  # older checkpoints have none
    if not returns or any(r is None for r in returns):
        return None
    return [float(r) for r in returns if r is not None]


def write_run(learner: Learner, out: str | os.PathLike[str], wall_time_s: float, meta: dict[str, Any],
              figures: bool = True) -> dict[str, Any]:
    """Write every file of the run folder (see the module docstring), ``summary.json`` last; returns the summary."""
    folder = ensure_dir(out)
    write_summary(learner, folder, wall_time_s, meta, complete=False)  # until the rest is written
    if learner.model is not None:
        learner.model.save_json(folder / "model.json")
        text = learner.model.to_text()
        if learner.switches:
            domain = learner.task.domain
            text += "landmarks discovered while learning:\n" + "".join(
                f"  {sw.reason(domain.variable(sw.variable).unit)}\n" for sw in learner.switches
            )
        atomic_write_text(folder / "model.txt", text)
        atomic_write_text(folder / "model.lp", learner.model.to_facts())
    if learner.space is not None:
        atomic_write_text(folder / "transitions.lp", learner.situation())
    lines = []
    for s in learner.summaries:
        for p in s.plans:
            lines.append(json.dumps({"episode": s.episode, **p}, sort_keys=True))
    atomic_write_text(folder / "plans.jsonl", "\n".join(lines) + ("\n" if lines else ""))
    steps = learner.task.episode_steps
    atomic_save_npz(
        folder / "trajectories.npz",
        controls=np.stack([_padded(t.controls, steps) for t in learner.traces]),
        observations=np.stack([_padded(t.observations, steps + 1) for t in learner.traces]),
        rewards=np.stack([_padded(t.rewards, steps) for t in learner.traces]),
        steps=np.array([len(t.rewards) for t in learner.traces]),
        **({"true_observations": np.stack([_padded(t.measured, steps + 1) for t in learner.traces])}
           if any(t.true_observations is not None for t in learner.traces) else {}),
        **({"readings": np.stack([_padded(t.readings if t.readings is not None else t.observations, steps + 1)
                                  for t in learner.traces])}
           if any(getattr(t, "readings", None) is not None for t in learner.traces) else {}),
        terminated=np.array([t.terminated for t in learner.traces]),
        variables=np.array(learner.task.domain.names),
        control_names=np.array([c.name for c in learner.task.domain.controls]),
    )
    if learner.transferred_from is not None:
        from qreason.transfer import transfer_report

        atomic_write_json(folder / "transfer.json", transfer_report(learner))
    if figures:
        _figures(learner, folder)
    return write_summary(learner, folder, wall_time_s, meta)


def write_summary(learner: Learner, out: str | os.PathLike[str], wall_time_s: float, meta: dict[str, Any],
                  complete: bool = True) -> dict[str, Any]:
    """Write ``summary.json`` (atomically) and return it; ``complete=False`` after a checkpoint."""
    summary = summary_of(learner, wall_time_s, meta, complete)
    atomic_write_json(Path(out) / "summary.json", summary)
    return summary


def _padded(values: np.ndarray, length: int) -> np.ndarray:
    """``values`` (rows in time) padded with NaN rows to ``length`` (an episode the plant ended early)."""
    if len(values) >= length:
        return values
    pad = np.full((length - len(values), *values.shape[1:]), np.nan)
    return np.concatenate([values, pad])


def _figures(learner: Learner, folder: Path) -> None:
    from qreason.plots.learning import plot_episode_strip, plot_learning_curve

    done = "reached" if learner.task.domain.reach else "balanced"  # what a successful episode did
    plot_learning_curve(
        [s.reward for s in learner.summaries], [s.balanced for s in learner.summaries],
        folder / "learning_curve.png", experimentation_episodes=learner.experiment_episodes,
        title=f"{learner.task.name}, seed {learner.settings.seed}", success_label=done,
    )
    if learner.induction is not None:
        from qreason.plots.model import plot_model

        plot_model(learner.induction, folder / "model.png")
    if learner.traces:
        summary = learner.summaries[-1]
        draw_episode(learner, summary.episode, folder / "episode_last.png",
                     f"{learner.task.name}, seed {learner.settings.seed}: episode {summary.episode} "
                     f"({summary.kind}{', ' + done if summary.balanced else ''})")
    render = learner.task.render
    if render is not None and learner.traces:
        obs = learner.traces[-1].observations
        picks = np.linspace(0, len(obs) - 1, 10).astype(int)
        dt = learner.task.domain.dt_s
        try:
            frames = [np.asarray(render(obs[i])) for i in picks]
            if any(f.ndim != 3 or f.shape[-1] not in (3, 4) for f in frames):
                raise ValueError(f"it returned an array of shape {frames[0].shape}, not an RGB image")
        except Exception as exc:  # the render is the description's code: a fault leaves the strip out, said once
            log.warning("plant.render failed (%s: %s); episode_strip.png not drawn", type(exc).__name__, exc)
            (folder / "episode_strip.png").unlink(missing_ok=True)  # never a stale strip of an earlier episode
            return
        plot_episode_strip(frames, [i * dt for i in picks], folder / "episode_strip.png")


def draw_episode(learner: Learner, episode: int, path: Path, title: str) -> Path:
    """Draw ``episode`` (1-based) against time beside the task's reference trajectory (``episode_last.png``)."""
    from qreason.plots.episode import plot_episode
    from qreason.reference import task_reference

    trace, summary = learner.traces[episode - 1], learner.summaries[episode - 1]
    return plot_episode(trace.measured, trace.controls, learner.task.domain, path,
                        reference=task_reference(learner.task), reward=summary.reward,
                        wrapped=learner.task.measure_wrapped, title=title)
