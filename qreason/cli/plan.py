"""``qreason plan``: every qualitative plan from one state to another, up to a depth.

Exit status: 0 with plans, 3 when there is no plan up to the depth, 2 for bad input (an unknown
state, a malformed or missing .lp file, a depth below 1).
"""

from __future__ import annotations

import argparse
import json
import re
import sys
from typing import TYPE_CHECKING

from qreason.cli.options import add_time_limit, time_limit
from qreason.errors import InputError, NoPlanError

if TYPE_CHECKING:
    from qreason.plans import Knowledge, Plan

__all__ = ["register", "run", "format_plans"]

_DRAW_MAX = 40  # plans drawn at most by --draw (the shortest)


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``plan`` parser.

    :param sub: the sub-parsers of the top-level parser.
    """
    p = sub.add_parser(
        "plan",
        help="enumerate every qualitative plan between two states up to a depth",
        description="Load the rules and the facts of a situation (state space, model, transitions), "
        "and print every simple path of allowed transitions from --from to --to with 1..--depth steps, "
        "shortest first. '~>' marks a step that rests on a hypothesis (assumed, not observed).",
    )
    # state names start with a minus sign (-180/zero): take any "-<digit>..." for a value, not an option
    p._negative_number_matcher = re.compile(r"^-\d")
    p.add_argument(
        "--facts",
        metavar="FILE.lp",
        action="append",
        required=True,
        help="a fact file (repeat to add more); see qreason.planner.write_situation",
    )
    p.add_argument(
        "--from", dest="init", metavar="STATE", required=True, help="initial state, e.g. -180/zero"
    )
    p.add_argument("--to", dest="goal", metavar="STATE", required=True, action="append",
                   help="goal state, e.g. 0/zero; repeat for a set of goal states (a region: a plan ends at the "
                   "first it enters)")
    p.add_argument("--depth", type=int, default=12, help="most steps a plan may take (default: 12)")
    p.add_argument(
        "--rules", metavar="DIR", default=None, help="use this rules folder instead of the shipped one"
    )
    p.add_argument(
        "--format", choices=["text", "json", "lp"], default="text", help="output format (default: text)"
    )
    p.add_argument("--limit", type=int, default=None, metavar="N", help="print only the first N plans")
    p.add_argument(
        "--draw",
        metavar="FILE.png",
        default=None,
        help=f"draw the plans (the {_DRAW_MAX} shortest at most) over the state space",
    )
    add_time_limit(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Plan and print; raises :class:`NoPlanError` (exit 3) when there is no plan.

    :param args: the parsed arguments.
    """
    if args.depth < 1:
        raise InputError(f"--depth must be at least 1, got {args.depth}")
    if args.limit is not None and args.limit < 0:
        raise InputError(f"--limit must be at least 0, got {args.limit}")
    if args.draw:
        from qreason.io import check_image_path

        check_image_path(args.draw)  # before anything is printed
    from qreason.planner import Planner

    planner = Planner(args.rules, facts=args.facts, time_limit=time_limit(args))
    init = planner.resolve(args.init)
    goals = sorted(dict.fromkeys(planner.resolve(g) for g in args.goal))  # each checked: one-line error if unknown
    named: str | list[str] = goals[0] if len(goals) == 1 else goals  # as the output names the goal
    target: str | frozenset[str] = goals[0] if len(goals) == 1 else frozenset(goals)
    goal = " | ".join(goals)
    plans = planner.plans(init, target, args.depth)
    knowledge = planner.knowledge(target)
    if not plans:
        if init in goals:
            raise NoPlanError(f"{init} is already the goal; a plan takes at least one step and never returns")
        raise NoPlanError(
            f"no plan from {init} to {goal} in 1..{args.depth} steps ({len(knowledge.edges)} usable "
            f"transitions, {len(knowledge.assumed())} of them assumed); try a larger --depth or observe "
            "more transitions"
        )
    shown = plans if args.limit is None else plans[: args.limit]
    sys.stdout.write(format_plans(args.format, shown, len(plans), init, named, args.depth, knowledge))
    more = f"; printed {len(shown)} (--limit)" if len(shown) < len(plans) else ""
    lengths = f"{len(plans[0])}..{len(plans[-1])}" if len(plans[-1]) > len(plans[0]) else f"{len(plans[0])}"
    noun = "plan" if len(plans) == 1 else "plans"
    print(f"qreason plan: {len(plans)} {noun} of {lengths} steps{more}", file=sys.stderr)
    if args.draw:
        from qreason.plots.plans import plot_plans

        variables, values = planner.layout()
        plot_plans(
            plans[:_DRAW_MAX], variables, values, args.draw, title=f"{init} to {goal}, depth {args.depth}"
        )
    return 0


def format_plans(
    fmt: str, plans: list[Plan], count: int, init: str, goal: str | list[str], depth: int, knowledge: Knowledge
) -> str:
    """The plans as text (one a line), JSON or ASP facts.

    :param fmt: ``text``, ``json`` or ``lp``.
    :param plans: the plans to print (canonical order).
    :param count: how many plans there are in all.
    :param init: the initial state.
    :param goal: the goal state, or the goal states (a list in JSON, ``a | b`` in text).
    :param depth: the depth asked for.
    :param knowledge: the usable transitions (for JSON).
    """
    if fmt == "text":
        return "".join(p.text() + "\n" for p in plans)
    if fmt == "json":
        doc = {
            "init": init,
            "goal": goal,
            "depth": depth,
            "count": count,
            "transitions": [list(pair) for pair in sorted(knowledge.edges)],
            "assumed": [list(pair) for pair in knowledge.assumed()],
            "plans": [p.to_dict() for p in plans],
        }
        return json.dumps(doc, indent=2) + "\n"
    to = goal if isinstance(goal, str) else " | ".join(goal)
    lines = [f"% {count} plans from {init} to {to} in 1..{depth} steps; plan(P,K,From,To,Action), assumed(P,K)"]
    for i, plan in enumerate(plans, start=1):
        for k, step in enumerate(plan.steps, start=1):
            lines.append(
                f"plan({i},{k},{json.dumps(step.src)},{json.dumps(step.dst)},{json.dumps(step.action)})."
            )
            if step.assumed:
                lines.append(f"assumed({i},{k}).")
    return "\n".join(lines) + "\n"
