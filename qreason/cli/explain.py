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
    p.add_argument("run", metavar="DIR|FILE", help="the folder of a `qreason train` run, or a `qreason export` file "
                   "(its model, the plan it remembers and the ways back; drawn only with --draw)")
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

    if Path(args.run).is_file():  # an exported controller: no episodes, the plan it remembers
        return _explain_file(args)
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


def _explain_file(args: argparse.Namespace) -> int:
    """Explain a controller file (``qreason export``)."""
    import json

    from qreason.controller import Controller
    from qreason.explain import explain_controller
    from qreason.plots.plans import plot_plans

    controller = Controller.load(args.run)
    explanation = explain_controller(controller)
    print(json.dumps(explanation.to_dict()) if args.format == "json" else explanation.text(), end="\n"
          if args.format == "json" else "")
    plans = [explanation.path] if explanation.path is not None else []
    plans += [p for _, p in sorted(explanation.returns.items()) if p is not None]
    if plans and args.draw:
        variables, values = controller.planner.layout()
        plot_plans(plans, variables, values, Path(args.draw),
                   title=f"{controller.task.name}: the plan that worked (red) and the ways back to the goal (blue)")
        if args.format == "text":
            print(f"drawn to {args.draw}")
    return 0
