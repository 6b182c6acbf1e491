"""Benchmark sweeps: every (algorithm, seed) pair an independent job, locally or on a Ray cluster.

Results are appended to ``results.jsonl`` in the output folder as each job finishes, so a
stopped sweep resumes without recomputing finished jobs. Both backends call the same
:func:`run_job`, so the same seeds give the same results either way. :func:`report` turns the
results into the paper's Figure 5 (mean episode reward against episode, with a 95% band and the
optimal-control bound) and a Markdown table.

Algorithms: ``qualitative`` (the default qreason loop, with landmark discovery),
``qualitative-plain`` (without it), ``observed-only`` (observed transitions only, nothing
deduced, a uniform choice among all plans, no landmark discovery, exactly 3 experimentation
episodes of fresh random schedules: not the paper's method, which deduces transitions beside
observing them, but what is left of it without deduction) and ``ddpg`` (stable-baselines3, see
:mod:`qreason.baselines.ddpg`).
"""

from __future__ import annotations

import json
import logging
import os
import statistics
import time
from collections.abc import Callable, Iterable
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from qreason.errors import InputError

__all__ = ["ALGORITHMS", "run_job", "load_results", "sweep", "report", "RANDOM_REWARD"]

log = logging.getLogger(__name__)

ALGORITHMS = ("qualitative", "qualitative-plain", "observed-only", "ddpg")
#: The mean episode reward of uniformly random forces on the cart-pole (the "0%" of the table).
RANDOM_REWARD = -8.38
RESULTS = "results.jsonl"


def _qualitative(seed: int, episodes: int, variant: str) -> dict[str, Any]:
    from qreason.domains import get_task
    from qreason.learner import Learner, LearnerSettings

    settings = LearnerSettings(seed=seed)
    if variant == "qualitative-plain":
        settings = replace(settings, discover_landmarks=False)
    elif variant == "observed-only":
        settings = replace(settings, discover_landmarks=False, transitions="observed", max_experimentation=3,
                           alternate_experiments=False, execution=replace(settings.execution, plan_choice="uniform"))
    learner = Learner(get_task("cartpole"), settings)
    for _ in range(episodes):
        learner.run_episode()
    return {
        "rewards": [s.reward for s in learner.summaries],
        "balanced": [s.balanced for s in learner.summaries],
        "env_steps": episodes * learner.task.episode_steps,
    }


def _ddpg(seed: int, episodes: int) -> dict[str, Any]:
    from qreason.baselines.ddpg import train_ddpg

    result = train_ddpg(episodes, seed, final_eval=False)
    return {"rewards": [float(r) for r in result.episode_rewards], "balanced": [bool(b) for b in result.balanced],
            "env_steps": int(result.env_steps)}


def run_job(algo: str, seed: int, episodes: int) -> dict[str, Any]:
    """Run one (algorithm, seed) job; the record it returns is what ``results.jsonl`` holds."""
    if algo not in ALGORITHMS:
        raise InputError(f"unknown algorithm {algo!r}; choose from {', '.join(ALGORITHMS)}")
    from threadpoolctl import threadpool_limits

    start = time.perf_counter()
    with threadpool_limits(limits=1):  # one job, one core: BLAS threads only fight the other jobs
        out = _ddpg(seed, episodes) if algo == "ddpg" else _qualitative(seed, episodes, algo)
    return {"algo": algo, "seed": seed, "episodes": episodes, **out, "wall_time_s": time.perf_counter() - start}


def load_results(folder: str | os.PathLike[str]) -> list[dict[str, Any]]:
    """The finished jobs recorded in ``folder/results.jsonl`` (a torn last line is ignored)."""
    path = Path(folder) / RESULTS
    if not path.is_file():
        return []
    out = []
    for line in path.read_text(encoding="utf-8").splitlines():
        try:
            out.append(json.loads(line))
        except json.JSONDecodeError:
            log.warning("ignoring a torn line in %s", path)
    return out


def _append(folder: Path, record: dict[str, Any]) -> None:
    with open(folder / RESULTS, "a", encoding="utf-8") as fh:
        fh.write(json.dumps(record) + "\n")
        fh.flush()
        os.fsync(fh.fileno())


def sweep(
    algos: Iterable[str],
    runs: int,
    episodes: int,
    out: str | os.PathLike[str],
    jobs: int = 2,
    backend: str = "local",
    address: str | None = None,
    progress: Callable[[dict[str, Any]], None] | None = None,
) -> list[dict[str, Any]]:
    """Run every missing (algorithm, seed) job and append its record; return all records.

    :param algos: algorithm names (see :data:`ALGORITHMS`).
    :param runs: seeds ``0 .. runs - 1`` per algorithm.
    :param episodes: episodes per run.
    :param out: the output folder (created; ``results.jsonl`` there is resumed).
    :param jobs: parallel jobs (local processes, or Ray CPUs of a local Ray instance).
    :param backend: ``local`` (processes) or ``ray`` (Ray tasks; ``address`` names an existing
        cluster, ``None`` starts a local one for the run).
    :param progress: called with every finished record.
    """
    algos = list(algos)
    for algo in algos:
        if algo not in ALGORITHMS:
            raise InputError(f"unknown algorithm {algo!r}; choose from {', '.join(ALGORITHMS)}")
    if runs < 1 or episodes < 1 or jobs < 1:
        raise InputError("--runs, --episodes and --jobs must be >= 1")
    if backend not in ("local", "ray"):
        raise InputError(f"backend must be local or ray, got {backend!r}")
    folder = Path(out)
    folder.mkdir(parents=True, exist_ok=True)
    done = {(r["algo"], r["seed"], r["episodes"]) for r in load_results(folder)}
    todo = [(a, s, episodes) for a in algos for s in range(runs) if (a, s, episodes) not in done]
    log.info("%d jobs to run, %d already done", len(todo), len(done))

    def finished(record: dict[str, Any]) -> None:
        _append(folder, record)
        if progress is not None:
            progress(record)

    if backend == "local":
        if jobs == 1:
            for job in todo:
                finished(run_job(*job))
        else:
            with ProcessPoolExecutor(max_workers=jobs) as pool:
                futures = [pool.submit(run_job, *job) for job in todo]
                for future in as_completed(futures):
                    finished(future.result())
    else:
        _ray_sweep(todo, jobs, address, finished)
    return load_results(folder)


def _ray_sweep(todo: list[tuple[str, int, int]], jobs: int, address: str | None,
               finished: Callable[[dict[str, Any]], None]) -> None:
    try:
        import ray
    except ImportError as exc:
        raise InputError("the ray backend needs Ray: pip install 'ray>=2.9'") from exc
    started = False
    if not ray.is_initialized():
        if address:
            ray.init(address=address, log_to_driver=False)
        else:
            ray.init(num_cpus=jobs, include_dashboard=False, log_to_driver=False)
        started = True
    try:
        remote = ray.remote(num_cpus=1)(run_job)
        pending = [remote.remote(*job) for job in todo]
        while pending:
            ready, pending = ray.wait(pending, num_returns=1)
            finished(ray.get(ready[0]))
    finally:
        if started:
            ray.shutdown()


# -- the report --------------------------------------------------------------------------------
def _curves(results: list[dict[str, Any]], algo: str) -> np.ndarray:
    rows = [r["rewards"] for r in results if r["algo"] == algo]
    n = min(len(r) for r in rows)
    return np.array([r[:n] for r in rows])


def _first_reaching(curve: np.ndarray, level: float) -> int | None:
    hits = np.flatnonzero(curve >= level)
    return int(hits[0]) + 1 if hits.size else None


def report(results: list[dict[str, Any]], out: str | os.PathLike[str], bound: float | None = None,
           level_episode: int = 150) -> str:
    """Write ``figure5.png`` and ``table.md`` for the results; return the table.

    :param bound: the optimal-control bound, drawn as a line and used as the table's "100%".
    :param level_episode: DDPG's mean reward at this episode is the level the others must reach.
    """
    from qreason.io import atomic_write_text
    from qreason.plots.bench import plot_figure5

    algos = [a for a in ALGORITHMS if any(r["algo"] == a for r in results)]
    curves = {a: _curves(results, a) for a in algos}
    ddpg = curves.get("ddpg")
    levels: dict[str, float] = {}
    if ddpg is not None and ddpg.shape[1] >= 1:
        mean = ddpg.mean(axis=0)
        at = min(level_episode, mean.size)
        levels[f"DDPG ep. {at}"] = float(mean[max(0, at - 10) : at].mean())  # its mean over episodes at-9..at
        levels["DDPG last"] = float(mean[-10:].mean())
    head = ["algorithm", "runs", "episodes"] + [f"reaches {k} ({v:.3f})" for k, v in levels.items()] + [
        "first balanced (median / worst)", "final mean reward (last 10%)", "random -> bound", "wall time / run",
        "env steps / run"]
    rows = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for algo in algos:
        runs = [r for r in results if r["algo"] == algo]
        curve = curves[algo].mean(axis=0)
        firsts = [next((i + 1 for i, b in enumerate(r["balanced"]) if b), None) for r in runs]
        known = [f for f in firsts if f is not None]
        first = f"{statistics.median(known):g} / {'never' if None in firsts else max(known)}" if known else "never"
        tail = max(1, curve.size // 10)
        final = float(curve[-tail:].mean())
        frac = f"{100 * (final - RANDOM_REWARD) / (bound - RANDOM_REWARD):.1f}%" if bound is not None else "-"
        reach = [str(_first_reaching(curve, v) or "never") for v in levels.values()]
        wall = statistics.mean(r["wall_time_s"] for r in runs)
        steps = statistics.mean(r["env_steps"] for r in runs)
        rows.append("| " + " | ".join([algo, str(len(runs)), str(curve.size), *reach, first, f"{final:.3f}", frac,
                                        f"{wall:.1f} s", f"{steps:,.0f}"]) + " |")
    table = "\n".join(rows) + "\n"
    folder = Path(out)
    atomic_write_text(folder / "table.md", table)
    plot_figure5(curves, folder / "figure5.png", bound=bound)
    return table
