"""Benchmark sweeps: every (algorithm, seed) pair an independent job, locally or on a Ray cluster.

Results are appended to ``results.jsonl`` in the output folder as each job finishes, so a
stopped sweep resumes without recomputing finished jobs: Ctrl-C cancels the queued jobs and
terminates the worker processes at once, and lines a killed process left torn are dropped (the
file is rewritten atomically without them) and their jobs run again. Both backends call the same
:func:`run_job`, so the same seeds give the same results either way. :func:`report`
(:mod:`qreason.benchreport`) turns the results into the paper's Figure 5 (mean episode reward
against episode, with a 95% band and the optimal-control bound) and a Markdown table.

Algorithms: ``qualitative`` (the default qreason loop, with landmark discovery),
``qualitative-plain`` (without it), ``observed-only`` (observed transitions only, nothing
deduced, a uniform choice among all plans, no landmark discovery, exactly 3 experimentation
episodes of fresh random schedules: not the paper's method, which deduces transitions beside
observing them, but what is left of it without deduction) and ``ddpg`` (stable-baselines3, see
:mod:`qreason.baselines.ddpg`).
"""

from __future__ import annotations

import contextlib
import json
import logging
import os
import signal
import threading
import time
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from dataclasses import replace
from pathlib import Path
from typing import Any

from qreason.benchreport import ALGORITHM_ORDER, RANDOM_REWARD, report
from qreason.errors import InputError

__all__ = [
    "ALGORITHMS",
    "run_job",
    "load_results",
    "scan_results",
    "repair_results",
    "missing_jobs",
    "worker_count",
    "sweep",
    "report",
    "RANDOM_REWARD",
    "DEFAULT_DOMAIN",
    "record_domain",
]

log = logging.getLogger(__name__)

ALGORITHMS = ALGORITHM_ORDER
RESULTS = "results.jsonl"
#: The domain a sweep runs unless told otherwise: the paper's cart-pole.
DEFAULT_DOMAIN = "cartpole"


def _qualitative(seed: int, episodes: int, variant: str, domain: str = DEFAULT_DOMAIN) -> dict[str, Any]:
    from qreason.domains import get_task
    from qreason.learner import Learner, LearnerSettings

    settings = LearnerSettings(seed=seed)
    if variant == "qualitative-plain":
        settings = replace(settings, discover_landmarks=False)
    elif variant == "observed-only":
        settings = replace(settings, discover_landmarks=False, transitions="observed", max_experimentation=3,
                           alternate_experiments=False, explore_after=0,
                           execution=replace(settings.execution, plan_choice="uniform"))
    from qreason.description import domain_settings

    task = get_task(domain)
    learner = Learner(task, domain_settings(task, settings))
    for _ in range(episodes):
        learner.run_episode()
    return {
        "rewards": [s.reward for s in learner.summaries],
        "balanced": [s.balanced for s in learner.summaries],
        "env_steps": int(sum(s.steps for s in learner.summaries)),
    }


def _ddpg(seed: int, episodes: int, domain: str = DEFAULT_DOMAIN) -> dict[str, Any]:
    if domain == DEFAULT_DOMAIN:  # the paper's baseline on its own environment (the README's figures)
        from qreason.baselines.ddpg import train_ddpg

        result = train_ddpg(episodes, seed, final_eval=False)
    else:
        from qreason.baselines.ddpg import train_ddpg_task
        from qreason.domains import get_task

        result = train_ddpg_task(get_task(domain), episodes, seed)
    return {"rewards": [float(r) for r in result.episode_rewards], "balanced": [bool(b) for b in result.balanced],
            "env_steps": int(result.env_steps)}


def run_job(algo: str, seed: int, episodes: int, domain: str = DEFAULT_DOMAIN) -> dict[str, Any]:
    """Run one (algorithm, seed) job on ``domain``; the record it returns is what ``results.jsonl`` holds."""
    if algo not in ALGORITHMS:
        raise InputError(f"unknown algorithm {algo!r}; choose from {', '.join(ALGORITHMS)}")
    from threadpoolctl import threadpool_limits

    start = time.perf_counter()
    with threadpool_limits(limits=1):  # one job, one core: BLAS threads only fight the other jobs
        out = _ddpg(seed, episodes, domain) if algo == "ddpg" else _qualitative(seed, episodes, algo, domain)
    return {"algo": algo, "seed": seed, "episodes": episodes, "domain": domain, **out,
            "wall_time_s": time.perf_counter() - start}


def record_domain(record: dict[str, Any]) -> str:
    """The domain a record was run on (records from before ``--domain`` ran the paper's cart-pole)."""
    return str(record.get("domain", DEFAULT_DOMAIN))


#: The fields every record in ``results.jsonl`` holds, with the JSON types they must have.
_FIELDS: dict[str, tuple[type, ...]] = {
    "algo": (str,), "seed": (int,), "episodes": (int,), "rewards": (list,), "balanced": (list,),
    "env_steps": (int, float), "wall_time_s": (int, float),
}


def _record_problem(value: Any) -> str | None:
    """Why ``value`` (one parsed line of ``results.jsonl``) is not a usable record; ``None`` if it is."""
    if not isinstance(value, dict):
        return f"a JSON {type(value).__name__}, not an object"
    for key, types in _FIELDS.items():
        if key not in value:
            return f"no {key!r} field"
        if isinstance(value[key], bool) or not isinstance(value[key], types):
            return f"{key!r} is a {type(value[key]).__name__}"
    rewards, balanced = value["rewards"], value["balanced"]
    if not rewards or len(rewards) != len(balanced):
        return "'rewards' and 'balanced' are empty or of different lengths"
    if not all(isinstance(r, int | float) and not isinstance(r, bool) for r in rewards):
        return "'rewards' holds a value that is not a number"
    if not all(isinstance(b, bool) for b in balanced):
        return "'balanced' holds a value that is not true or false"
    return None


def scan_results(folder: str | os.PathLike[str]) -> tuple[list[dict[str, Any]], int]:
    """Parse ``folder/results.jsonl``: the usable records and how many bad lines were skipped.

    A bad line is one a killed process can leave behind: the last line when the file does not end
    with a newline (a write cut short), a line that is not valid JSON, or a JSON value that is not
    an object with every field a record needs. Blank lines are skipped and not counted. A second
    record of the same (algorithm, seed, episodes) job is skipped too (and counted), so no run is
    counted twice. Nothing is written; :func:`repair_results` removes the bad lines from the file.
    """
    path = Path(folder) / RESULTS
    if not path.is_file():
        return [], 0
    text = path.read_text(encoding="utf-8", errors="replace")
    lines = text.split("\n")
    torn_tail = lines.pop()  # "" when the file ends with a newline, else a line cut short
    out: list[dict[str, Any]] = []
    seen: set[tuple[Any, Any, Any]] = set()
    bad = 0
    for number, line in enumerate(lines, start=1):
        if not line.strip():
            continue
        try:
            value = json.loads(line)
        except json.JSONDecodeError:
            problem: str | None = "not valid JSON"
        else:
            problem = _record_problem(value)
        if problem is None:
            key = (value["algo"], value["seed"], value["episodes"])
            if key in seen:
                problem = "a second record of the same job"
            else:
                seen.add(key)
                out.append(value)
                continue
        bad += 1
        log.info("%s line %d: skipped (%s)", path, number, problem)
    if torn_tail.strip():
        bad += 1
        log.info("%s line %d: skipped (the file ends without a newline: a write cut short)", path, len(lines) + 1)
    return out, bad


def load_results(folder: str | os.PathLike[str]) -> list[dict[str, Any]]:
    """The finished jobs recorded in ``folder/results.jsonl``; bad (torn) lines are skipped.

    See :func:`scan_results` for what counts as a bad line; the file is not changed.
    """
    records, bad = scan_results(folder)
    if bad:
        log.warning("skipped %d bad line(s) in %s", bad, Path(folder) / RESULTS)
    return records


def repair_results(folder: str | os.PathLike[str]) -> int:
    """Rewrite ``folder/results.jsonl`` atomically without its bad lines; return how many were dropped.

    The jobs those lines held count as not done, so the next :func:`sweep` runs them again, and
    the next record is appended after a newline, never glued onto a fragment. A file with no
    bad line is left untouched (0 is returned).
    """
    from qreason.io import atomic_write_text

    path = Path(folder) / RESULTS
    records, bad = scan_results(folder)
    if bad:
        atomic_write_text(path, "".join(json.dumps(r) + "\n" for r in records))
        log.info("dropped %d bad line(s) from %s; their jobs will be run again", bad, path)
    return bad


Job = tuple[str, int, int, str]  # (algorithm, seed, episodes, domain)


def missing_jobs(algos: Iterable[str], runs: int, episodes: int, results: Iterable[dict[str, Any]],
                 domain: str = DEFAULT_DOMAIN, seed_start: int = 0) -> list[Job]:
    """The (algorithm, seed, episodes, domain) jobs of a sweep that ``results`` holds no record of, in run order.

    :param runs: seeds ``seed_start .. seed_start + runs - 1`` per algorithm.
    """
    done = {(r["algo"], r["seed"], r["episodes"], record_domain(r)) for r in results}
    seeds = range(seed_start, seed_start + runs)
    return [(a, s, episodes, domain) for a in algos for s in seeds if (a, s, episodes, domain) not in done]


def worker_count(jobs: int, todo: int, cpus: int | None = None) -> int:
    """How many worker processes a sweep starts: ``jobs``, but no more than the jobs to run or the CPUs.

    :param jobs: the requested number of parallel jobs (``--jobs``); must be >= 1.
    :param todo: how many jobs are left to run.
    :param cpus: the CPUs there are (default :func:`os.cpu_count`, 1 where it is unknown).
    :returns: at least 1 (a sweep with nothing to run starts no worker anyway).
    """
    if jobs < 1:
        raise InputError(f"--jobs must be >= 1, got {jobs}")
    if cpus is None:
        cpus = os.cpu_count() or 1
    return max(1, min(jobs, todo, cpus))


@contextlib.contextmanager
def _sigint_deferred() -> Iterator[None]:
    """Hold a Ctrl-C (SIGINT) back until the block is done, then raise it (main thread only).

    A record is appended whole or not at all, even when Ctrl-C lands in the middle of the write.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    caught: list[int] = []
    previous = signal.signal(signal.SIGINT, lambda signum, frame: caught.append(signum))
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
    if caught:
        raise KeyboardInterrupt


def _append(folder: Path, record: dict[str, Any]) -> None:
    """Append ``record`` as one line with one ``write`` (after a newline if the file lacks its last one)."""
    data = (json.dumps(record) + "\n").encode("utf-8")
    with _sigint_deferred():
        fd = os.open(folder / RESULTS, os.O_RDWR | os.O_APPEND | os.O_CREAT, 0o666)
        try:
            size = os.fstat(fd).st_size
            if size and os.pread(fd, 1, size - 1) != b"\n":
                data = b"\n" + data  # a fragment another writer left: end it, it is skipped as a bad line
            view = memoryview(data)
            while view:
                view = view[os.write(fd, view):]
            os.fsync(fd)
        finally:
            os.close(fd)


def _ignore_sigint() -> None:
    """Worker initializer: Ctrl-C goes to the whole process group, but only the parent acts on it."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _local_sweep(todo: list[Job], workers: int,
                 finished: Callable[[dict[str, Any]], None]) -> None:
    """Run ``todo`` on ``workers`` processes, handing each record to ``finished`` as it lands.

    The workers ignore SIGINT (a terminal's Ctrl-C reaches the whole process group); this
    process, which only waits, gets the ``KeyboardInterrupt`` and stops them.

    On any exception, Ctrl-C included, the queued jobs are cancelled, the worker processes are
    terminated at once (their unfinished jobs are lost, to be run again on resume), records that
    had already come back are still handed on, and the exception is raised again.
    """
    pool = ProcessPoolExecutor(max_workers=workers, initializer=_ignore_sigint)
    unseen: set[Future[dict[str, Any]]] = set()
    try:
        unseen = {pool.submit(run_job, *job) for job in todo}
        while unseen:
            done, _ = wait(unseen, timeout=0.5, return_when=FIRST_COMPLETED)
            for future in done:
                unseen.discard(future)
                finished(future.result())
    except BaseException:
        for future in unseen:
            future.cancel()
        procs = list((getattr(pool, "_processes", None) or {}).values())  # no public way before Python 3.14
        pool.shutdown(wait=False, cancel_futures=True)
        for proc in procs:
            proc.terminate()
        for proc in procs:
            proc.join(timeout=1.0)
        _forget_manager(pool)
        for future in unseen:
            if future.done() and not future.cancelled() and future.exception() is None:
                finished(future.result())  # it came back while we stopped: keep it
        raise
    pool.shutdown(wait=True)


def _forget_manager(pool: ProcessPoolExecutor) -> None:
    """Let the pool's manager thread finish and take it off ``concurrent.futures``' exit handler.

    With its workers terminated, the manager thread closes its wake-up pipe; Python 3.11's exit
    handler then writes to the closed pipe and prints a traceback after the one-line message
    (``Exception ignored ... Bad file descriptor``; 3.12 checks for it). No public way before 3.14.
    """
    import concurrent.futures.process as cfp

    manager = getattr(pool, "_executor_manager_thread", None)
    if manager is None:
        return
    manager.join(timeout=2.0)
    # taken off even while still closing (a loaded machine): the interpreter's own shutdown still
    # joins the thread, but the exit handler then never writes to its closed pipe
    getattr(cfp, "_threads_wakeups", {}).pop(manager, None)


def sweep(
    algos: Iterable[str],
    runs: int,
    episodes: int,
    out: str | os.PathLike[str],
    jobs: int = 2,
    backend: str = "local",
    address: str | None = None,
    progress: Callable[[dict[str, Any]], None] | None = None,
    domain: str = DEFAULT_DOMAIN,
    seed_start: int = 0,
) -> list[dict[str, Any]]:
    """Run every missing (algorithm, seed) job and append its record; return all records.

    Each record is appended to ``out/results.jsonl`` as its job finishes, so an interrupted sweep
    (Ctrl-C raises ``KeyboardInterrupt`` out of here within about a second: queued jobs are
    cancelled and worker processes terminated) keeps every finished job, and calling it again
    runs only the missing ones. Bad lines a killed process left in the file are dropped first
    (:func:`repair_results`) and their jobs run again.

    :param algos: algorithm names (see :data:`ALGORITHMS`).
    :param runs: seeds ``seed_start .. seed_start + runs - 1`` per algorithm.
    :param episodes: episodes per run.
    :param out: the output folder (created; ``results.jsonl`` there is resumed).
    :param jobs: parallel jobs (local worker processes, or Ray CPUs of a local Ray instance),
        capped by :func:`worker_count` at the jobs left to run and the CPUs. Local jobs always run
        in worker processes, never in this one, so Ctrl-C reaches this process's own code (job
        code such as CasADi's can swallow a ``KeyboardInterrupt`` raised inside it).
    :param backend: ``local`` (processes) or ``ray`` (Ray tasks; ``address`` names an existing
        cluster, ``None`` starts a local one for the run).
    :param progress: called with every finished record.
    :param domain: the domain every job runs on (a shipped name or a description file).
    :param seed_start: the first seed.
    """
    algos = list(algos)
    for algo in algos:
        if algo not in ALGORITHMS:
            raise InputError(f"unknown algorithm {algo!r}; choose from {', '.join(ALGORITHMS)}")
    for name, value in (("runs", runs), ("episodes", episodes), ("jobs", jobs)):
        if value < 1:
            raise InputError(f"--{name} must be >= 1, got {value}")
    if seed_start < 0:
        raise InputError(f"--seed-start must be >= 0, got {seed_start}")
    if backend not in ("local", "ray"):
        raise InputError(f"backend must be local or ray, got {backend!r}")
    folder = Path(out)
    folder.mkdir(parents=True, exist_ok=True)
    dropped = repair_results(folder)
    if dropped:
        log.warning("dropped %d bad line(s) (torn, unreadable or repeated) from %s; missing jobs are run again",
                    dropped, folder / RESULTS)
    results = load_results(folder)
    todo = missing_jobs(algos, runs, episodes, results, domain, seed_start)
    workers = worker_count(jobs, len(todo))
    log.info("%d jobs to run on %d worker(s), %d records already there", len(todo), workers, len(results))

    def finished(record: dict[str, Any]) -> None:
        _append(folder, record)
        if progress is not None:
            progress(record)

    if not todo:
        pass
    elif backend == "local":
        _local_sweep(todo, workers, finished)
    else:
        _ray_sweep(todo, workers, address, finished)
    return load_results(folder)


def _ray_sweep(todo: list[Job], jobs: int, address: str | None,
               finished: Callable[[dict[str, Any]], None]) -> None:
    """Run ``todo`` as Ray tasks; on any exception (Ctrl-C included) cancel the unfinished ones."""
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
        try:
            while pending:
                ready, pending = ray.wait(pending, num_returns=1, timeout=0.5)
                for ref in ready:
                    finished(ray.get(ref))
        except BaseException:
            for ref in pending:
                with contextlib.suppress(Exception):
                    ray.cancel(ref, force=True)
            raise
    finally:
        if started:
            ray.shutdown()
