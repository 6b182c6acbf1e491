"""Benchmark of qualitative induction on the cart-pole, printed as Markdown tables.

Run: ``python examples/bench_induction.py`` (``--quick`` for a short run: 5 seeds, no 90000 timing).

Every seed runs the paper's experimentation: episodes of 300 steps at 50 Hz from theta = -180 deg at
rest, random forces held 20-500 ms (``qreason.experiment.experiment``). The truth is
``theta_ddot = Q+(F)`` for ``-90 deg < theta < 90 deg`` and ``Q-(F)`` outside. A seed has the
*right regions* when the model has exactly two regions, both conditioned on ``theta`` only, with
``Q+(F)`` around the top and ``Q-(F)`` around the bottom. Its two boundary errors are the distances
(deg) of the Q+ region's bounds from -90 and +90 deg. Mean, median and max are over the boundaries of
the seeds with the right regions.

Table 1: boundary error against the number of samples (1, 3, 10 and 30 episodes).
Table 2: induction time (``induce_full``, best of 3, one thread: CPU and wall time) against the
number of samples, with the growth exponent of the CPU time fitted in log-log.
Table 3: the tube-regression variants measured on the way (published slope, t-test, group
exclusion, partial and quadratic local regression).

``tests/test_regions.py`` imports :func:`collect`, :func:`evaluate` and :func:`right_regions` from
here, so the tests and the README's numbers come from the same code.
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")  # "one core": before numpy loads its BLAS
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
import math  # noqa: E402
import time  # noqa: E402
from dataclasses import dataclass, field  # noqa: E402

import numpy as np  # noqa: E402

from qreason.domains import get_task  # noqa: E402
from qreason.experiment import experiment  # noqa: E402
from qreason.model import QualitativeModel  # noqa: E402
from qreason.pade import PadeOptions  # noqa: E402
from qreason.regions import InductionSettings, induce_full, make_settings  # noqa: E402
from qreason.samples import Samples  # noqa: E402
from qreason.task import Task  # noqa: E402

EPISODES = (1, 3, 10, 30)


def settings(pade: PadeOptions | None = None) -> InductionSettings:
    """The cart-pole induction: ``theta_ddot`` on ``F`` over ``theta`` (circular) and ``theta_dot``."""
    return make_settings(
        ["F"], ["theta_ddot"], ["theta", "theta_dot"], ["theta"],
        units={"theta": "rad", "theta_dot": "rad/s"}, pade=pade, groups="segment",
    )


def collect(seed: int, episodes: int, task: Task | None = None) -> Samples:
    """The samples of ``episodes`` experimentation episodes of seed ``seed`` on the cart-pole."""
    return experiment(task or get_task("cartpole"), np.random.default_rng(seed), episodes, circular=["theta"])


def right_regions(model: QualitativeModel) -> bool:
    """Exactly two theta-only regions: Q+(F) containing the top, Q-(F) containing the bottom."""
    if len(model.regions) != 2 or model.relevant != ["theta"]:
        return False
    signs = []
    for region in model.regions:
        if set(region.conditions) != {"theta"} or len(region.constraints) != 1:
            return False
        signs.append(region.constraint_sign("theta_ddot", "F"))
        top = region.contains({"theta": 0.0})
        if top != (signs[-1] > 0) or region.contains({"theta": math.pi}) == top:
            return False
    return sorted(signs) == [-1, 1]


def boundary_errors_deg(model: QualitativeModel) -> tuple[float, float] | None:
    """Errors (deg) of the Q+ region's bounds from -90 and +90 deg; ``None`` without the right regions."""
    if not right_regions(model):
        return None
    region = next(r for r in model.regions if r.constraint_sign("theta_ddot", "F") > 0)
    low, high = region.conditions["theta"]
    if low is None or high is None:
        return None

    def circ(a: float) -> float:
        return abs(math.degrees(math.remainder(a, 2 * math.pi)))

    return circ(low + math.pi / 2), circ(high - math.pi / 2)


@dataclass
class Evaluation:
    """Boundary errors of one sample budget over seeds."""

    episodes: int
    seeds: int
    samples: list[int] = field(default_factory=list)
    errors_deg: list[float] = field(default_factory=list)
    wrong: int = 0
    theta_dot_used: int = 0

    def summary(self) -> tuple[float, float, float]:
        """Mean, median and max boundary error (deg); NaN when no seed had the right regions."""
        if not self.errors_deg:
            return math.nan, math.nan, math.nan
        e = np.asarray(self.errors_deg)
        return float(e.mean()), float(np.median(e)), float(e.max())


def evaluate(episodes: int, seeds: range, pade: PadeOptions | None = None,
             data: dict[tuple[int, int], Samples] | None = None) -> Evaluation:
    """Induce one model per seed from ``episodes`` episodes and collect the boundary errors.

    :param episodes: experimentation episodes per seed.
    :param seeds: the seeds.
    :param pade: tube regression settings (default: the library's).
    :param data: a cache of collected samples by ``(seed, episodes)``.
    """
    task = get_task("cartpole")
    result = Evaluation(episodes, len(seeds))
    st = settings(pade)
    for seed in seeds:
        key = (seed, episodes)
        samples = data.get(key) if data is not None else None
        if samples is None:
            samples = collect(seed, episodes, task)
            if data is not None:
                data[key] = samples
        model = induce_full(samples, st, np.random.default_rng(seed)).model
        result.samples.append(len(samples))
        result.theta_dot_used += int("theta_dot" in model.relevant)
        errors = boundary_errors_deg(model)
        if errors is None:
            result.wrong += 1
        else:
            result.errors_deg.extend(errors)
    return result


def error_table(seeds: range, data: dict) -> list[str]:
    """Table 1 rows."""
    rows = [
        "| episodes | samples (mean) | mean error (deg) | median (deg) | max (deg) | wrong region count | "
        "theta_dot used |",
        "|---|---|---|---|---|---|---|",
    ]
    for episodes in EPISODES:
        ev = evaluate(episodes, seeds, data=data)
        mean, med, mx = ev.summary()
        rows.append(f"| {episodes} | {np.mean(ev.samples):.0f} | {mean:.2f} | {med:.2f} | {mx:.2f} | "
                    f"{ev.wrong}/{ev.seeds} | {ev.theta_dot_used}/{ev.seeds} |")
    return rows


def _best_of(fn, repeats: int) -> tuple[float, float]:
    """Best CPU time and best wall time (s) of ``repeats`` calls of ``fn``.

    CPU time (``time.process_time``) is what one core spends; on a shared machine the wall time
    also counts the other processes' turns.
    """
    cpu, wall = math.inf, math.inf
    for _ in range(repeats):
        c0, w0 = time.process_time(), time.perf_counter()
        fn()
        cpu = min(cpu, time.process_time() - c0)
        wall = min(wall, time.perf_counter() - w0)
    return cpu, wall


def timing_table(sizes: tuple[int, ...], repeats: int = 3) -> list[str]:
    """Table 2 rows: best-of-``repeats`` induction time per sample count, and the growth exponent."""
    episodes = math.ceil(max(sizes) / 270)
    pool = collect(12345, episodes)
    st = settings()
    rows = ["| samples | CPU time (s) | wall time (s) | labelled |", "|---|---|---|---|"]
    cpus = []
    for n in sizes:
        part = pool.take(np.arange(min(n, len(pool))))
        holder: dict = {}

        def run(part: Samples = part, holder: dict = holder) -> None:
            holder["ind"] = induce_full(part, st, np.random.default_rng(0))

        cpu, wall = _best_of(run, repeats)
        cpus.append(cpu)
        labelled = float(np.mean(holder["ind"].labels >= 0))
        rows.append(f"| {len(part)} | {cpu:.3f} | {wall:.3f} | {labelled:.1%} |")
    if len(sizes) > 1:
        slope = np.polyfit(np.log(sizes), np.log(cpus), 1)[0]
        rows.append(f"| growth exponent (CPU time) | {slope:.2f} | | |")
    return rows


VARIANTS = {
    "published: slope, Gaussian, k=20, no test": PadeOptions.published(k=20),
    "slope, Gaussian, k=20, t-test": PadeOptions.published(k=20, alpha=0.05),
    "slope + own-segment exclusion, k=20, t-test": PadeOptions(
        k=20, local_model="slope", weights="gaussian", exclude_own_group=True),
    "partial linear, Gaussian, k=20, t-test": PadeOptions(k=20, local_model="linear", weights="gaussian"),
    "quadratic, Gaussian, k=40, t-test": PadeOptions(k=40, local_model="quadratic", weights="gaussian"),
    "quadratic + own-segment exclusion, flat, k=40, t-test": PadeOptions(exclude_own_group=True),
    "**quadratic, flat, k=40, t-test (default)**": PadeOptions(),
}


def variant_table(seeds: range, data: dict, episodes: tuple[int, ...] = (3, 30)) -> list[str]:
    """Table 3 rows: mean / median / max (deg) and the wrong region count per variant."""
    head = " | ".join(f"{e} episodes" for e in episodes)
    rows = [f"| tube regression | {head} |", "|---|" + "---|" * len(episodes)]
    for name, pade in VARIANTS.items():
        cells = []
        for e in episodes:
            ev = evaluate(e, seeds, pade, data)
            mean, med, mx = ev.summary()
            cells.append(f"{mean:.2f} / {med:.2f} / {mx:.1f} ({ev.wrong})")
        rows.append(f"| {name} | " + " | ".join(cells) + " |")
    return rows


def main() -> None:
    """Print the three tables."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="5 seeds, timing up to 9000 samples")
    parser.add_argument("--seeds", type=int, default=20, help="number of seeds (default 20)")
    parser.add_argument("--first-seed", type=int, default=0, help="the first seed (default 0)")
    args = parser.parse_args()
    seeds = range(args.first_seed, args.first_seed + (5 if args.quick else args.seeds))
    data: dict = {}
    print(f"### Boundary error against samples (seeds {seeds.start}-{seeds.stop - 1})\n")
    print("\n".join(error_table(seeds, data)))
    print("\n### Induction time against samples (one thread, best of 3)\n")
    print("\n".join(timing_table((900, 9000) if args.quick else (900, 9000, 90000))))
    print(f"\n### Tube regression variants: mean / median / max error (deg) (wrong region count), "
          f"{len(seeds)} seeds\n")
    print("\n".join(variant_table(seeds, data)))


if __name__ == "__main__":
    main()
