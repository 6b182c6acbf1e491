"""``qreason explain DIR``: the learned model in words, the plan followed, the way back, drawn."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import TYPE_CHECKING

from qreason.cli.options import add_trust

if TYPE_CHECKING:
    from qreason.explain import Explanation
    from qreason.planner import Planner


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
    p.add_argument("--draw", metavar="FILE.png", default=None,
                   help="where to draw (default: DIR/explain.png; the episode against time then goes beside it, "
                   "FILE_episode.png, instead of DIR/explain_episode.png)")
    p.add_argument("--format", choices=["text", "json"], default="text",
                   help="text (default), or one JSON object on stdout (the schema is in the README)")
    add_trust(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Print the explanation and draw it."""
    from qreason.checkpoint import load_checkpoint
    from qreason.domains import get_task
    from qreason.explain import explain
    from qreason.learner import Learner
    from qreason.runfolder import draw_episode

    if args.draw:
        from qreason.io import check_image_path

        check_image_path(args.draw)  # before anything is printed
    if Path(args.run).is_file():  # an exported controller: no episodes, the plan it remembers
        return _explain_file(args)
    meta, state = load_checkpoint(args.run, "explain")
    learner = Learner.from_state(get_task(meta["domain"], meta.get("plant"), args.trust), state)
    explanation = explain(learner)
    _print(explanation, args.format)
    _draw_plans(explanation, learner.planner(), Path(args.draw) if args.draw else Path(args.run) / "explain.png",
                f"{learner.task.name}: the plan followed (red) and the ways back to the goal (blue)", args.format)
    if explanation.episode is not None:
        where = (Path(args.draw).with_name(f"{Path(args.draw).stem}_episode{Path(args.draw).suffix}") if args.draw
                 else Path(args.run) / "explain_episode.png")
        target = draw_episode(learner, explanation.episode, where,
                              f"{learner.task.name}: episode {explanation.episode}, the plan explained above")
        if args.format == "text":
            print(f"the episode against time drawn to {target}")
    return 0


def _explain_file(args: argparse.Namespace) -> int:
    """Explain a controller file (``qreason export``): drawn only with ``--draw``."""
    from qreason.controller import Controller
    from qreason.explain import explain_controller

    controller = Controller.load(args.run, trust=args.trust)
    explanation = explain_controller(controller)
    _print(explanation, args.format)
    if args.draw:
        _draw_plans(explanation, controller.planner, Path(args.draw),
                    f"{controller.task.name}: the plan that worked (red) and the ways back to the goal (blue)",
                    args.format)
    return 0


def _print(explanation: Explanation, fmt: str) -> None:
    if fmt == "json":
        import json

        print(json.dumps(explanation.to_dict()))
    else:
        print(explanation.text(), end="")


def _draw_plans(explanation: Explanation, planner: Planner, target: Path, title: str, fmt: str) -> None:
    """The plan and the ways back over the state grid, to ``target`` (nothing when there is no plan)."""
    from qreason.plots.plans import plot_plans

    plans = [explanation.path] if explanation.path is not None else []
    plans += [p for _, p in sorted(explanation.returns.items()) if p is not None]
    if plans:
        variables, values = planner.layout()
        plot_plans(plans, variables, values, target, title=title)
        if fmt == "text":
            print(f"drawn to {target}")
