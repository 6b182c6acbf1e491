"""``qreason explain DIR``: the learned model in words, the plan followed, the way back, drawn."""

from __future__ import annotations

import argparse
from pathlib import Path


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``explain`` parser."""
    p = sub.add_parser(
        "explain",
        help="explain a training run: its model, the plan it follows, the way back after an overshoot",
        description="Print the learned qualitative model in words, the qualitative plan the controller "
        "follows from the initial state to the goal (as executed in the last planned episode), the plans "
        "back to the goal from the states an overshoot lands in, and draw them (explain.png in DIR), and the "
        "explained episode against time beside the domain's reference trajectory (explain_episode.png).",
    )
    p.add_argument("run", metavar="DIR", help="the folder of a `qreason train` run")
    p.add_argument("--draw", metavar="FILE.png", default=None, help="where to draw (default: DIR/explain.png)")
    p.add_argument("--format", choices=["text", "json"], default="text",
                   help="text (default), or one JSON object on stdout (the schema is in the README)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Print the explanation and draw it."""
    from qreason.checkpoint import load_checkpoint
    from qreason.domains import get_task
    from qreason.explain import explain
    from qreason.learner import Learner
    from qreason.plots.plans import plot_plans

    meta, state = load_checkpoint(args.run)
    learner = Learner.from_state(get_task(meta["domain"], meta.get("plant")), state)
    explanation = explain(learner)
    if args.format == "json":
        import json

        print(json.dumps(explanation.to_dict()))
    else:
        print(explanation.text(), end="")
    plans = [explanation.path] if explanation.path is not None else []
    plans += [p for _, p in sorted(explanation.returns.items()) if p is not None]
    if plans:
        variables, values = learner.planner().layout()
        target = Path(args.draw) if args.draw else Path(args.run) / "explain.png"
        plot_plans(plans, variables, values, target,
                   title=f"{learner.task.name}: the plan followed (red) and the ways back to the goal (blue)")
        if args.format == "text":
            print(f"drawn to {target}")
    if explanation.episode is not None:
        from qreason.plots.episode import plot_episode
        from qreason.reference import task_reference

        trace, summary = learner.traces[explanation.episode - 1], learner.summaries[explanation.episode - 1]
        target = Path(args.run) / "explain_episode.png"
        plot_episode(trace.measured, trace.controls, learner.task.domain, target,
                     reference=task_reference(learner.task), reward=summary.reward,
                     wrapped=learner.task.measure_wrapped,
                     title=f"{learner.task.name}: episode {summary.episode}, the plan explained above")
        if args.format == "text":
            print(f"the episode against time drawn to {target}")
    return 0
