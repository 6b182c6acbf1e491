"""``qreason train``: the main job — learn to reach and hold the goal, episode by episode."""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import re
import time
from pathlib import Path
from typing import TYPE_CHECKING

from qreason.cli.options import add_time_limit, add_trust, check_episodes, time_limit
from qreason.defaults import TREE_CCP_ALPHA
from qreason.errors import InputError
from qreason.io import ensure_dir

if TYPE_CHECKING:
    from qreason.learner import Learner
    from qreason.task import Task

#: The options that go with --resume: everything else is the stored run's.
_WITH_RESUME = ("help", "episodes", "resume", "no_progress", "trust", "time_limit")


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``train`` parser."""
    p = sub.add_parser(
        "train",
        help="train the qualitative learner (default: the cart-pole swing-up) and write a run folder",
        description="Experiment, induce the qualitative model, plan in ASP, execute reactively and "
        "refine, episode by episode. Writes summary.json, model.*, transitions.lp, plans.jsonl, "
        "trajectories.npz, learning_curve.png and episode_last.png to --out, and a checkpoint after "
        "every episode (continue a stopped run with --resume DIR).",
    )
    p.add_argument("--domain", default=None, metavar="NAME|FILE.toml",
                   help="a shipped domain (`qreason domains` lists them; default: cartpole, or with "
                   "--init-from the source run's) or a domain description file")
    p.add_argument("--episodes", type=int, default=None,
                   help="episodes in all, experimentation included (60; with --resume: the run's own)")
    p.add_argument("--experimentation", type=int, default=None,
                   help="experimentation episodes first (3; 1 with --experiments informed)")
    p.add_argument("--experiments", choices=["random", "informed"], default="random",
                   help="random: random controls held for random times (the paper's); informed: the same, but "
                   "after a second each step pushes along the motion with the control's measured sign (pumping), "
                   "so one episode sweeps the whole range (random)")
    p.add_argument("--max-experimentation", type=int, default=None, metavar="N",
                   help="experiment on (one episode at a time, up to N in all) while a region boundary of the "
                   "induced model lies in a gap of the samples wider than 20 deg (default: 6, or --experimentation if "
                   "more; = --experimentation: never)")
    p.add_argument("--no-alternate", action="store_true",
                   help="experiments are fresh random schedules; by default one that would start pushing the "
                   "same way as the previous experiment is mirrored")
    p.add_argument("--explore-after", type=int, default=2, metavar="N",
                   help="when N planned episodes in a row fail to succeed and one step failed in each of them, "
                   "the next one explores: random controls from where that step fails (2; 0: never)")
    p.add_argument("--explore-repeats", type=int, default=None, metavar="N",
                   help="a plan step that fails N times within one episode traps it: the episode explores from "
                   "there on (default: the domain's [execution] explore_repeats, else 0: never)")
    p.add_argument("--sensor-noise", default=None, metavar="VAR=SD,...",
                   help="the sensors' noise, standard deviations in internal units (e.g. theta=0.0175,theta_dot=0.05): "
                   "every observation goes through a Kalman filter on its chain first (default: none; a "
                   "description's [learner] sensor_noise)")
    p.add_argument("--delay-steps", default="0", metavar="N|auto",
                   help="the plant applies each control N control periods after it is commanded: induction pairs "
                   "accelerations with the control applied, the goal's hold decides on the state the control first "
                   "acts in (0; auto: estimated from the experiments; a description's [execution] delay_steps, "
                   "[learner] estimate_delay)")
    p.add_argument("--depth", type=int, default=12, help="plans have 1..DEPTH steps (12)")
    p.add_argument("--seed", type=int, default=0, help="seed of every random choice (0)")
    p.add_argument("--out", default=None, metavar="DIR",
                   help="run folder (default: runs/<domain>-seed<S>; with --init-from: "
                   "runs/<domain>-seed<S>-from-<RUN>)")
    p.add_argument("--resume", default=None, metavar="DIR", help="continue the run in DIR from its last episode")
    p.add_argument("--init-from", default=None, metavar="RUN_DIR",
                   help="transfer: start from a finished run's qualitative model, state space, transitions, "
                   "switching landmarks and the plan that worked (execution parameters re-learned), e.g. on "
                   "a changed --plant; no experimentation episodes; writes transfer.json")
    p.add_argument("--keep-plan", action="store_true",
                   help="with --init-from: follow the source's plan that worked from the first episode, without "
                   "first trying the shortest plans on the new plant")
    p.add_argument("--rules", default=None, metavar="DIR", help="an edited copy of the ASP rules")
    p.add_argument("--transitions", choices=["hypotheses", "observed"], default="hypotheses",
                   help="hypotheses: observed transitions plus continuity hypotheses into the goal (default); "
                   "observed: observed transitions only, nothing deduced (not the paper's method, which also "
                   "deduces them)")
    p.add_argument("--plan-choice", choices=["shortest", "uniform", "reliable"], default=None,
                   help="shortest: uniform among the shortest plans (the default, unless the domain's description "
                   "sets another); uniform: among all up to DEPTH; reliable: among the plans of least expected "
                   "steps, a failed try of a step costing failure_cost_steps (6) more")
    p.add_argument("--pump", choices=["single", "search"], default=None,
                   help="with --swing-by-field, how a pump's swings are turned: single (the earliest turn from "
                   "which the goal is in reach straight back, default) or search (each swing turned where the "
                   "goal is reached soonest, for another pump too: a heavy cart's pole)")
    p.add_argument("--hold", choices=["smooth", "bang-bang"], default="smooth",
                   help="how the goal is held once reached: smooth (the least control the acceleration field says "
                   "brings it back, default) or bang-bang (the qualitative action at full scale)")
    p.add_argument("--swing-by-field", action="store_true",
                   help="read off the acceleration field which way round a swing goes and when it turns (for "
                   "starts that vary: Pendulum-v1's description sets it, the cart-pole with start_offset_rad "
                   "gains from it; README, How the learner works 11)")
    p.add_argument("--plant", default=None, metavar="FIELD=VALUE,...",
                   help="change the cart-pole's physics (sim.cartpole.CartPoleParams fields), e.g. "
                   "pole_length_m=2,pole_mass_kg=0.5,cart_mass_kg=5 or force_noise_n=20")
    p.add_argument("--switch-margin", type=float, default=0.0,
                   help="once tuned, switch this much earlier (in u, 0..1) than the tuned point: a safety "
                   "margin under noise (default 0; 0.05 with 20 N force noise)")
    p.add_argument("--ccp-alpha", type=float, default=None, metavar="ALPHA",
                   help="the regions' tree's cost-complexity pruning: a split must lower the Gini impurity by "
                   f"this much (default {TREE_CCP_ALPHA}, or a description's [learner] tree_ccp_alpha; lower keeps "
                   "smaller regions, which noisy Padé labels split off)")
    p.add_argument("--no-landmarks", action="store_true",
                   help="do not discover switching landmarks where a plan turns short (the plain loop)")
    p.add_argument("--overwrite", action="store_true",
                   help="replace a run already in --out (its files are removed first); without it such an --out "
                   "is refused")
    p.add_argument("--no-progress", action="store_true", help="no progress bar (one line per episode instead)")
    add_trust(p)
    add_time_limit(p)
    p.set_defaults(func=run)
    # what --resume refuses: any option the stored run fixes, given with a value other than its default
    p.set_defaults(fixed_by_run={a.dest: (a.option_strings[0], a.default) for a in p._actions
                                 if a.option_strings and a.dest not in _WITH_RESUME})


def _settings(args: argparse.Namespace):
    from qreason.records import ExecutionSettings, LearnerSettings

    if args.episodes is not None:
        check_episodes(args.episodes)
    experimentation = args.experimentation if args.experimentation is not None else (
        1 if args.experiments == "informed" else 3)
    if experimentation < 1:
        raise InputError(f"--experimentation must be >= 1, got {experimentation}")
    if args.max_experimentation is not None and args.max_experimentation < experimentation:
        raise InputError(f"--max-experimentation ({args.max_experimentation}) must be at least --experimentation "
                         f"({experimentation})")
    if args.explore_after < 0:
        raise InputError(f"--explore-after must be >= 0 (0: never explore), got {args.explore_after}")
    if args.explore_repeats is not None and args.explore_repeats < 0:
        raise InputError(f"--explore-repeats must be >= 0 (0: never), got {args.explore_repeats}")
    if args.depth < 1:
        raise InputError(f"--depth must be >= 1, got {args.depth}")
    if args.seed < 0:
        raise InputError(f"--seed must be >= 0, got {args.seed}")
    auto = args.delay_steps.strip() == "auto"
    if not auto and not re.fullmatch(r"[0-9]+", args.delay_steps.strip()):
        raise InputError(f"--delay-steps takes a whole number >= 0 or auto, got {args.delay_steps!r}")
    execution = ExecutionSettings(depth=args.depth, plan_choice=args.plan_choice or "shortest", hold=args.hold,
                                  delay_steps=0 if auto else int(args.delay_steps),
                                  explore_repeats=args.explore_repeats, swing_by_field=args.swing_by_field,
                                  pump=args.pump or "single")
    return LearnerSettings(seed=args.seed, experimentation=args.experimentation or 3, transitions=args.transitions,
                           execution=execution, rules_dir=args.rules, discover_landmarks=not args.no_landmarks,
                           switch_margin=args.switch_margin, max_experimentation=args.max_experimentation,
                           alternate_experiments=not args.no_alternate, explore_after=args.explore_after,
                           experiments=args.experiments,
                           sensor_noise=_sensor_noise(args.sensor_noise), estimate_delay=auto,
                           **({} if args.ccp_alpha is None else {"tree_ccp_alpha": args.ccp_alpha}))


def _sensor_noise(text: str | None) -> tuple[tuple[str, float], ...]:
    """``--sensor-noise theta=0.0175,theta_dot=0.05`` as ``LearnerSettings.sensor_noise`` pairs (empty: none)."""
    from qreason.domains import parse_plant

    return tuple(sorted((name, float(sd)) for name, sd in parse_plant(text, "--sensor-noise").items()))


def run(args: argparse.Namespace) -> int:
    """Train, showing progress, and write the run folder."""
    from qreason.checkpoint import store_domain
    from qreason.domainfile import domain_settings
    from qreason.domains import get_task, parse_plant, shipped_domains
    from qreason.learner import Learner
    from qreason.planner import Planner
    from qreason.runfolder import RunLock, clear_run, holds_run, load_checkpoint
    from qreason.transfer import transfer_learner

    limit = time_limit(args)
    if args.keep_plan and not args.init_from:
        raise InputError("--keep-plan goes with --init-from RUN_DIR (it keeps the source run's plan)")
    if args.resume and args.init_from:
        raise InputError("--resume continues a run and --init-from starts one: give only one of them")
    if args.resume:
        given = [flag for dest, (flag, default) in getattr(args, "fixed_by_run", {}).items()
                 if getattr(args, dest, default) != default]
        if given:
            raise InputError(f"--resume continues the run with its own settings; {', '.join(given)} cannot change "
                             "them (only --episodes goes with --resume; start a new run for other settings)")
        meta, state = load_checkpoint(args.resume)
        task = get_task(meta["domain"], meta.get("plant"), args.trust)
        learner = Learner.from_state(task, state)
        out = Path(args.resume)
        episodes = args.episodes if args.episodes is not None else meta["episodes"]
        check_episodes(episodes)
        elapsed = meta.get("wall_time_s", 0.0)
    else:
        if args.init_from:
            source_meta, source_state = load_checkpoint(args.init_from, "--init-from")
            if args.domain is None:
                args.domain = source_meta["domain"]
        args.domain = args.domain or "cartpole"
        plant = parse_plant(args.plant)
        if not 0.0 <= args.switch_margin < 1.0:
            raise InputError(f"--switch-margin must lie in [0, 1), got {args.switch_margin}")
        if args.ccp_alpha is not None and not (math.isfinite(args.ccp_alpha) and args.ccp_alpha >= 0):
            raise InputError(f"--ccp-alpha must be a finite number >= 0 ({TREE_CCP_ALPHA} by default), "
                             f"got {args.ccp_alpha}")
        task = get_task(args.domain, plant, args.trust)
        settings = domain_settings(task, _settings(args))  # the description's [learner] / [execution]
        said = {k: v for k, v in (("plan_choice", args.plan_choice), ("pump", args.pump)) if v is not None}
        if said:  # said on the command line: it wins, the default's value too
            settings = dataclasses.replace(settings, execution=dataclasses.replace(settings.execution, **said))
        fixed = (getattr(task, "settings", None) or {}).get("learner", {})
        if args.experimentation is None and settings.experiments == "informed" and "experimentation" not in fixed:
            settings = dataclasses.replace(settings, experimentation=1)  # one informed episode unless told
        if args.episodes is not None and args.episodes < settings.experimentation and not args.init_from:
            raise InputError(f"--episodes {args.episodes} ends the run inside its {settings.experimentation} "
                             "experimentation episodes, before any model is induced; give more --episodes or fewer "
                             "--experimentation")
        if settings.rules_dir is not None:
            # a rules folder that does not parse (or ground in time) fails now
            Planner(rules_dir=settings.rules_dir, time_limit=limit).states()
        default = f"{task.name}-seed{settings.seed}"
        if args.init_from:
            default += f"-from-{Path(args.init_from).resolve().name}"
        out = Path(args.out) if args.out else Path("runs") / default
        if args.init_from and out.resolve() == Path(args.init_from).resolve():
            raise InputError(f"--out {out} is the --init-from run itself; write the transferred run elsewhere")
        if args.init_from:
            learner = transfer_learner(source_meta, source_state, task, settings, args.init_from,
                                       retry_shortest=not args.keep_plan)
        else:
            learner = Learner(task, settings)
        episodes = args.episodes if args.episodes is not None else 60
        elapsed = 0.0
        source = getattr(task, "source", None)  # a description file: resume and explain read it again
        domain = args.domain if args.domain in shipped_domains() or source is None else source
        meta = {"domain": domain, "plant": plant, "episodes": episodes, "settings": dataclasses.asdict(settings),
                "init_from": args.init_from}
    learner.set_time_limit(limit)
    learner.plant  # noqa: B018  # built now: a plant that cannot be built fails before --overwrite clears a run
    ensure_dir(out)
    with RunLock(out):  # one writer from here on: clearing, the description's copy, every episode
        if not args.resume:
            if holds_run(out):
                if not args.overwrite:
                    raise InputError(f"--out {out} already holds a run; continue it with --resume {out}, or pass "
                                     "--overwrite to replace it")
                clear_run(out)
            source = getattr(task, "source", None)
            if source is not None and args.domain not in shipped_domains():
                store_domain(out, source, meta)  # the run's own copy: a moved folder resumes and explains
        return _loop(args, learner, task, out, meta, episodes, elapsed)


def _loop(args: argparse.Namespace, learner: Learner, task: Task, out: Path, meta: dict, episodes: int,
          elapsed: float) -> int:
    """Run the episodes left, checkpointing after each, then write the run folder."""
    from tqdm import tqdm

    from qreason.runfolder import save_checkpoint, write_run, write_summary

    meta["episodes"] = episodes
    start = time.perf_counter() - elapsed
    bar = tqdm(total=episodes, initial=learner.episode, unit="ep", disable=args.no_progress, dynamic_ncols=True,
               desc=task.name)
    done = "reached" if task.domain.reach else "balanced"  # what a successful episode did
    while learner.episode < episodes:
        s = learner.run_episode()
        meta["wall_time_s"] = time.perf_counter() - start
        save_checkpoint(learner, out, meta)
        write_summary(learner, out, meta["wall_time_s"], meta, complete=False)  # an interrupted run has one too
        plan = s.plans[0]["plan"]["states"] if s.plans else []
        shown = " ".join(plan[:3]) + (" ..." if len(plan) > 3 else "")
        info = f"ep {s.episode} {s.kind} reward {s.reward:.3f} {done if s.balanced else '-'}"
        if args.no_progress:
            print(f"{info}  plan: {shown or '(random)'}")
        else:
            bar.set_postfix_str(f"reward {s.reward:.3f} {done if s.balanced else 'not ' + done} "
                                f"plan {shown or '(random)'}")
            bar.update(1)
    bar.close()
    wall = time.perf_counter() - start
    meta["wall_time_s"] = wall
    summary = write_run(learner, out, wall, meta)
    first = summary["first_balanced_episode"]
    late = summary["episode_rewards"][len(summary["episode_rewards"]) // 2 :]
    print(f"{task.name} seed {learner.settings.seed}: {summary['episodes']} episodes in {wall:.1f} s; "
          f"first {done} episode {first if first is not None else 'none'}; "
          f"{done} {sum(summary['balanced'])}/{summary['episodes']}; "
          f"mean reward of the second half {sum(late) / len(late):.3f}{_late_return(summary)}; results in {out}")
    if learner.transferred_from is not None:  # write_run wrote the report: print it, not compute it again
        print(_transfer_line(json.loads((out / "transfer.json").read_text(encoding="utf-8")), learner))
    return 0


def _late_return(summary: dict) -> str:
    """``; gymnasium return of the second half R`` for a gymnasium domain, else nothing."""
    returns = summary.get("gym_returns")
    if not returns:
        return ""
    late = returns[len(returns) // 2:]
    return f"; gymnasium return of the second half {sum(late) / len(late):.2f}"


def _transfer_line(rep: dict, learner) -> str:
    """One line on what a transferred run kept, from its ``transfer.json`` report."""
    from qreason.quantity import display_scale

    def yes(flag: bool | None) -> str:
        return "not known yet" if flag is None else ("yes" if flag else "no")

    share = rep["label_agreement"]

    def show(variable: str, x: float) -> str:
        unit = learner.task.domain.variable(variable).unit
        scale = display_scale(unit)
        return f"{x * scale:.4g} {unit.replace('rad', 'deg') if scale != 1.0 else unit}".rstrip()

    if rep["landmarks_dropped"]:
        dropped = ", ".join(f"{m['variable']} = {show(m['variable'], m['value'])}" for m in rep["landmarks_dropped"])
        marks = f"a shorter way reached the goal here, turning short nowhere: dropped the switching landmark {dropped}"
    else:
        marks = "; ".join(
            (f"{m['variable']} switch {show(m['variable'], m['source_value'])} -> " if m["transferred"]
             else f"{m['variable']} switch discovered here at ") + f"{show(m['variable'], m['value'])} "
            f"({m['trials']} {'trial' if m['trials'] == 1 else 'trials'})"
            for m in rep["landmarks"]
        )
    return (f"transfer from {rep['source']['folder']}: model unchanged {yes(rep['model_unchanged'])}"
            + (f" ({100 * share:.1f}% of the new labels agree)" if share is not None else "")
            + f"; plan unchanged {yes(rep['plan_unchanged'])}" + (f"; {marks}" if marks else "")
            + "; see transfer.json")
