"""Benchmark of the learning loop on the cart-pole: seeds x episodes per variant, a Markdown table.

Run: ``python examples/bench_learner.py --seeds 20 --episodes 100 --jobs 2`` (``--quick`` for CI).

Variants:
* ``qreason``: the default loop (observed transitions + continuity hypotheses into the goal,
  uniform choice among the shortest plans, goal look-ahead, switching landmarks discovered where
  a plan turns short and tuned by bisection);
* ``qreason-bangbang``: the default with the goal held bang-bang as before the smooth hold
  (``ExecutionSettings(hold="bang-bang")``);
* ``qreason-plain``: the same without landmark discovery (the loop of the executor issue);
* ``qreason-uniform``: the plain loop with the plan chosen uniformly among all plans up to depth 12;
* ``observed-only``: observed transitions only (nothing deduced: not the paper's method), a
  uniform choice among all plans up to depth 12, no landmark discovery, exactly 3 experimentation
  episodes, each a fresh random schedule, no exploration when stuck
  (``--transitions observed --plan-choice uniform --no-landmarks --max-experimentation 3
  --no-alternate --explore-after 0``);
* ``qreason-noexplore``: the default without exploration when the plans keep failing the same way
  (``--explore-after 0``);
* ``qreason-informed``: the default with one informed experiment (``--experiments informed``:
  pumping, see ``qreason.experiment.Pump``; more while a boundary is unsupported), and
  ``qreason-informed-noise20`` the same under 20 N force noise (margin 0.05);
* ``qreason-swing``: the default with ``swing_by_field`` (``qreason.swingway``, Pendulum-v1's),
  which the cart-pole does not use;
* ``qreason-noise20``: the default with 20 N Gaussian force noise and a 0.05 switching margin
  (``--plant force_noise_n=20 --switch-margin 0.05``); ``qreason-plain-noise20`` without landmarks;
* the imperfections of a real rig (issue 15), each alone and all at once: ``qreason-sensor``
  (1 deg and 0.05 rad/s Gaussian sensor noise, the learner told: ``--sensor-noise``, the state
  estimator; ``-untold``: not), ``qreason-delay1`` and ``qreason-delay2`` (the
  force acts one or two steps late, and the learner is told: ``--delay-steps``; ``-untold``: not),
  ``qreason-cart20`` (a 20 kg cart), ``qreason-offset``
  (starts up to 0.3 rad off hanging down), ``qreason-noise40`` (40 N force noise, margin 0.05),
  ``qreason-rig`` (sensor noise, one step of delay and 20 N force noise); ``qreason-offset-swing``:
  the offset plant with the field's swing (``swing_by_field``: the learner told that its starts
  vary), ``qreason-cart20-swing`` the 20 kg cart with it (``-search``, and ``qreason-offset-search``:
  with ``pump = "search"``, each swing turned where the goal is reached soonest); ``qreason-offset-reliable``
  and ``qreason-cart20-reliable``: the same plants with ``--plan-choice reliable``;
  ``qreason-delay2-informed`` two steps of delay with one informed experiment (``-swing``: and the
  field's swing), ``qreason-informed-swing`` the paper's plant so; under 40 N of force noise
  ``qreason-noise40-m10`` / ``-m20`` (switching margins 0.10, 0.20), ``-bb`` (``--hold bang-bang``),
  ``-swing`` (the field's swing; ``-swing-plain``: and no landmarks); ``-prune`` on the 40 N, 20 N
  and rig variants: the regions' tree pruned harder (``--ccp-alpha 0.03``; ``-prune-bb``: and the
  bang-bang hold; ``-prune-m0``: no switching margin).

``--seed-start S`` takes seeds ``S .. S + seeds - 1``: report seeds nobody developed on beside the
ones that were.

Columns: runs that balanced by episode 10; first balanced episode (median / worst; experimentation
episodes included); mean episode reward of the second half of the episodes (51-100 for 100) and
the share of those episodes balanced; over the steps of those episodes with |theta| <= 15 deg, the
sign changes of F per step (mean over runs) and the median |F| (median over runs); median CPU
time of a planned episode (one process, so load
from other jobs on the machine does not inflate it); CPU time of a whole run.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import replace

VARIANTS = {
    "qreason": {"transitions": "hypotheses", "plan_choice": "shortest", "landmarks": True},
    "qreason-swing": {"transitions": "hypotheses", "plan_choice": "shortest", "landmarks": True,
                      "swing_by_field": True},
    "qreason-bangbang": {"transitions": "hypotheses", "plan_choice": "shortest", "landmarks": True,
                         "hold": "bang-bang"},
    "qreason-plain": {"transitions": "hypotheses", "plan_choice": "shortest", "landmarks": False},
    "qreason-uniform": {"transitions": "hypotheses", "plan_choice": "uniform", "landmarks": False},
    "observed-only": {"transitions": "observed", "plan_choice": "uniform", "landmarks": False,
                      "max_experimentation": 3, "alternate": False, "explore_after": 0},
    "qreason-noexplore": {"transitions": "hypotheses", "plan_choice": "shortest", "landmarks": True,
                          "explore_after": 0},
    "qreason-informed": {"transitions": "hypotheses", "plan_choice": "shortest", "landmarks": True,
                         "experiments": "informed", "experimentation": 1},
    "qreason-informed-noise20": {"transitions": "hypotheses", "plan_choice": "shortest", "landmarks": True,
                                 "plant": {"force_noise_n": 20.0}, "margin": 0.05, "experiments": "informed",
                                 "experimentation": 1},
    "qreason-noise20": {"transitions": "hypotheses", "plan_choice": "shortest", "landmarks": True,
                        "plant": {"force_noise_n": 20.0}, "margin": 0.05},
    "qreason-plain-noise20": {"transitions": "hypotheses", "plan_choice": "shortest", "landmarks": False,
                              "plant": {"force_noise_n": 20.0}},
    "qreason-sensor": {"transitions": "hypotheses", "plan_choice": "shortest", "landmarks": True,
                       "plant": {"observation_noise_rad": 0.017453292519943295, "observation_noise_rad_s": 0.05},
                       "sensor_noise": {"theta": 0.017453292519943295, "theta_dot": 0.05}},
    "qreason-sensor-untold": {"transitions": "hypotheses", "plan_choice": "shortest", "landmarks": True,
                              "plant": {"observation_noise_rad": 0.017453292519943295,
                                        "observation_noise_rad_s": 0.05}},
    "qreason-delay1": {"transitions": "hypotheses", "plan_choice": "shortest", "landmarks": True,
                       "plant": {"action_delay_steps": 1}, "delay_steps": 1},
    "qreason-delay1-untold": {"transitions": "hypotheses", "plan_choice": "shortest", "landmarks": True,
                              "plant": {"action_delay_steps": 1}},
    "qreason-delay2": {"transitions": "hypotheses", "plan_choice": "shortest", "landmarks": True,
                       "plant": {"action_delay_steps": 2}, "delay_steps": 2},
    "qreason-delay2-informed": {"transitions": "hypotheses", "plan_choice": "shortest", "landmarks": True,
                                "plant": {"action_delay_steps": 2}, "delay_steps": 2, "experiments": "informed",
                                "experimentation": 1},
    "qreason-delay2-informed-swing": {"transitions": "hypotheses", "plan_choice": "shortest", "landmarks": True,
                                      "plant": {"action_delay_steps": 2}, "delay_steps": 2,
                                      "experiments": "informed", "experimentation": 1, "swing_by_field": True},
    "qreason-informed-swing": {"transitions": "hypotheses", "plan_choice": "shortest", "landmarks": True,
                               "experiments": "informed", "experimentation": 1, "swing_by_field": True},
    "qreason-delay2-untold": {"transitions": "hypotheses", "plan_choice": "shortest", "landmarks": True,
                              "plant": {"action_delay_steps": 2}},
    "qreason-cart20": {"transitions": "hypotheses", "plan_choice": "shortest", "landmarks": True,
                       "plant": {"cart_mass_kg": 20.0}},
    "qreason-offset": {"transitions": "hypotheses", "plan_choice": "shortest", "landmarks": True,
                       "plant": {"start_offset_rad": 0.3}},
    "qreason-offset-swing": {"transitions": "hypotheses", "plan_choice": "shortest", "landmarks": True,
                             "plant": {"start_offset_rad": 0.3}, "swing_by_field": True},
    "qreason-offset-reliable": {"transitions": "hypotheses", "plan_choice": "reliable", "landmarks": True,
                                "plant": {"start_offset_rad": 0.3}},
    "qreason-cart20-reliable": {"transitions": "hypotheses", "plan_choice": "reliable", "landmarks": True,
                                "plant": {"cart_mass_kg": 20.0}},
    "qreason-cart20-swing": {"transitions": "hypotheses", "plan_choice": "shortest", "landmarks": True,
                             "plant": {"cart_mass_kg": 20.0}, "swing_by_field": True},
    "qreason-cart20-search": {"transitions": "hypotheses", "plan_choice": "shortest", "landmarks": True,
                              "plant": {"cart_mass_kg": 20.0}, "swing_by_field": True, "pump": "search"},
    "qreason-offset-search": {"transitions": "hypotheses", "plan_choice": "shortest", "landmarks": True,
                              "plant": {"start_offset_rad": 0.3}, "swing_by_field": True, "pump": "search"},
    "qreason-noise40": {"transitions": "hypotheses", "plan_choice": "shortest", "landmarks": True,
                        "plant": {"force_noise_n": 40.0}, "margin": 0.05},
    "qreason-noise40-m10": {"transitions": "hypotheses", "plan_choice": "shortest", "landmarks": True,
                            "plant": {"force_noise_n": 40.0}, "margin": 0.10},
    "qreason-noise40-m20": {"transitions": "hypotheses", "plan_choice": "shortest", "landmarks": True,
                            "plant": {"force_noise_n": 40.0}, "margin": 0.20},
    "qreason-noise40-bb": {"transitions": "hypotheses", "plan_choice": "shortest", "landmarks": True,
                           "plant": {"force_noise_n": 40.0}, "margin": 0.05, "hold": "bang-bang"},
    "qreason-informed-noise20-prune": {"transitions": "hypotheses", "plan_choice": "shortest", "landmarks": True,
                                       "plant": {"force_noise_n": 20.0}, "margin": 0.05, "experiments": "informed",
                                       "experimentation": 1, "ccp_alpha": 0.03},
    "qreason-noise40-prune": {"transitions": "hypotheses", "plan_choice": "shortest", "landmarks": True,
                              "plant": {"force_noise_n": 40.0}, "margin": 0.05, "ccp_alpha": 0.03},
    "qreason-noise40-prune-m0": {"transitions": "hypotheses", "plan_choice": "shortest", "landmarks": True,
                                 "plant": {"force_noise_n": 40.0}, "ccp_alpha": 0.03},
    "qreason-noise40-prune-bb": {"transitions": "hypotheses", "plan_choice": "shortest", "landmarks": True,
                                 "plant": {"force_noise_n": 40.0}, "margin": 0.05, "ccp_alpha": 0.03,
                                 "hold": "bang-bang"},
    "qreason-noise40-swing": {"transitions": "hypotheses", "plan_choice": "shortest", "landmarks": True,
                              "plant": {"force_noise_n": 40.0}, "margin": 0.05, "swing_by_field": True},
    "qreason-noise40-swing-plain": {"transitions": "hypotheses", "plan_choice": "shortest", "landmarks": False,
                                    "plant": {"force_noise_n": 40.0}, "swing_by_field": True},
    "qreason-rig": {"transitions": "hypotheses", "plan_choice": "shortest", "landmarks": True,
                    "plant": {"observation_noise_rad": 0.017453292519943295, "observation_noise_rad_s": 0.05,
                              "action_delay_steps": 1, "force_noise_n": 20.0}, "margin": 0.05, "delay_steps": 1,
                    "sensor_noise": {"theta": 0.017453292519943295, "theta_dot": 0.05}},
    "qreason-rig-prune": {"transitions": "hypotheses", "plan_choice": "shortest", "landmarks": True,
                          "plant": {"observation_noise_rad": 0.017453292519943295, "observation_noise_rad_s": 0.05,
                                    "action_delay_steps": 1, "force_noise_n": 20.0}, "margin": 0.05,
                          "delay_steps": 1, "sensor_noise": {"theta": 0.017453292519943295, "theta_dot": 0.05},
                          "ccp_alpha": 0.03},
    "qreason-noise20-prune": {"transitions": "hypotheses", "plan_choice": "shortest", "landmarks": True,
                              "plant": {"force_noise_n": 20.0}, "margin": 0.05, "ccp_alpha": 0.03},
}


def one_run(variant: str, seed: int, episodes: int) -> dict:
    """Train one seed of one variant; return its per-episode record."""
    from qreason.domains import get_task
    from qreason.learner import Learner, LearnerSettings

    cfg = VARIANTS[variant]
    settings = LearnerSettings(seed=seed, transitions=cfg["transitions"], discover_landmarks=cfg["landmarks"],
                               switch_margin=cfg.get("margin", 0.0), max_experimentation=cfg.get("max_experimentation"),
                               alternate_experiments=cfg.get("alternate", True),
                               explore_after=cfg.get("explore_after", 2), sensor_noise=cfg.get("sensor_noise", ()),
                               experimentation=cfg.get("experimentation", 3),
                               experiments=cfg.get("experiments", "random"),
                               tree_ccp_alpha=cfg.get("ccp_alpha", LearnerSettings().tree_ccp_alpha))
    settings = replace(settings, execution=replace(settings.execution, plan_choice=cfg["plan_choice"],
                                                   hold=cfg.get("hold", "smooth"),
                                                   delay_steps=cfg.get("delay_steps", 0),
                                                   swing_by_field=cfg.get("swing_by_field", False),
                                                   pump=cfg.get("pump", "single")))
    plant = cfg.get("plant")
    learner = Learner(get_task("cartpole", plant), settings)
    start = time.process_time()
    cpu = []
    for _ in range(episodes):
        t0 = time.process_time()
        learner.run_episode()
        cpu.append(time.process_time() - t0)
    return {
        "variant": variant,
        "seed": seed,
        "rewards": [s.reward for s in learner.summaries],
        "balanced": [s.balanced for s in learner.summaries],
        "kinds": [s.kind for s in learner.summaries],
        "episode_s": cpu,
        "run_s": time.process_time() - start,
        "switch": [sw.value for sw in learner.switches],
        "tuning_episodes": [sw.tuner.tuning_trials for sw in learner.switches],
        **hold_measures(learner.traces[episodes // 2 :]),
    }


def hold_measures(traces: list) -> dict:
    """Sign changes of F per balanced step and the median |F| while balanced (|theta| <= 15 deg)."""
    import numpy as np

    changes = steps = 0
    forces = []
    for trace in traces:
        theta = np.angle(np.exp(1j * trace.measured[:-1, 0]))
        force = trace.controls[:, 0]
        inside = np.abs(theta) <= np.radians(15.0)
        steps += int(inside.sum())
        forces.extend(np.abs(force[inside]).tolist())
        both = inside[1:] & inside[:-1]
        changes += int(np.sum(both & (np.sign(force[1:]) * np.sign(force[:-1]) < 0)))
    return {"sign_changes_per_balanced_step": changes / steps if steps else None,
            "median_abs_force_balanced_n": float(np.median(forces)) if forces else None}


def table(results: list[dict], episodes: int) -> list[str]:
    """The Markdown rows."""
    rows = [
        "| variant | runs | balanced by ep. 10 | first balanced (median / worst) | late mean reward | late balanced "
        "| F sign changes per balanced step | median abs F balanced | median planned episode (CPU) | run (CPU) |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    late_from = episodes // 2
    for variant in VARIANTS:
        runs = [r for r in results if r["variant"] == variant]
        if not runs:
            continue
        firsts = [next((i + 1 for i, b in enumerate(r["balanced"]) if b), None) for r in runs]
        by10 = sum(1 for f in firsts if f is not None and f <= 10)
        known = sorted(f for f in firsts if f is not None)
        median_first = statistics.median(known) if known else None
        worst = "never" if None in firsts else max(known)
        late = [x for r in runs for x in r["rewards"][late_from:]]
        late_bal = [x for r in runs for x in r["balanced"][late_from:]]
        planned_s = [t for r in runs for t, k in zip(r["episode_s"], r["kinds"], strict=True) if k == "planned"]
        changes = [c for r in runs if (c := r.get("sign_changes_per_balanced_step")) is not None]
        forces = [f for r in runs if (f := r.get("median_abs_force_balanced_n")) is not None]
        hold = (f"{statistics.mean(changes):.3f} | {statistics.median(forces):.1f} N" if changes and forces
                else "- | -")
        rows.append(
            f"| {variant} | {len(runs)} | {by10}/{len(runs)} | {median_first} / {worst} | "
            f"{statistics.mean(late):.3f} | {100 * sum(late_bal) / len(late_bal):.0f}% | {hold} | "
            f"{1e3 * statistics.median(planned_s):.0f} ms | {statistics.mean(r['run_s'] for r in runs):.1f} s |"
        )
    return rows


def main() -> None:
    """Run the sweep and print the table (and optionally save the raw records)."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=20)
    parser.add_argument("--seed-start", type=int, default=0, help="the first seed (seeds S .. S + seeds - 1)")
    parser.add_argument("--episodes", type=int, default=100)
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--variants", default="qreason,qreason-plain,qreason-uniform,observed-only",
                        help=f"comma-separated, of: {', '.join(VARIANTS)}")
    parser.add_argument("--save", default=None, help="write the raw records to this JSON file")
    parser.add_argument("--quick", action="store_true", help="2 seeds x 5 episodes of the default variant (CI)")
    args = parser.parse_args()
    if args.quick:
        args.seeds, args.episodes, args.variants = 2, 5, "qreason"
    variants = [v.strip() for v in args.variants.split(",")]
    unknown = [v for v in variants if v not in VARIANTS]
    if unknown:
        parser.error(f"unknown variants {unknown}; choose from {', '.join(VARIANTS)}")
    if args.seed_start < 0:
        parser.error(f"--seed-start must be >= 0, got {args.seed_start}")
    seeds = range(args.seed_start, args.seed_start + args.seeds)
    jobs = [(v, s, args.episodes) for v in variants for s in seeds]
    with ProcessPoolExecutor(max_workers=args.jobs) as pool:
        results = list(pool.map(one_run, *zip(*jobs, strict=True)))
    if args.save:
        with open(args.save, "w") as fh:
            json.dump(results, fh)
    print(f"cart-pole, seeds {seeds.start}-{seeds.stop - 1}, {args.episodes} episodes each (experimentation "
          "included: 3, or more while a region boundary is unsupported)\n")
    print("\n".join(table(results, args.episodes)))


if __name__ == "__main__":
    main()
