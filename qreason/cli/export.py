"""``qreason export RUN_DIR --out FILE``: the learned controller as one safe file."""

from __future__ import annotations

import argparse

from qreason.cli.options import add_trust


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``export`` parser."""
    p = sub.add_parser(
        "export",
        help="write a run's learned controller to one file (safe format, no pickle) for `evaluate` or Python",
        description="Write the controller a training run learned (model, state space, observed transitions, "
        "acceleration fields, the plan that worked, the rules and the domain) to FILE in qreason's safe state "
        "format. `qreason evaluate FILE` and `qreason.Controller.load(FILE)` read it; no training data is kept.",
    )
    p.add_argument("run", metavar="RUN_DIR", help="the folder of a `qreason train` run")
    p.add_argument("--out", metavar="FILE", required=True, help="the file to write (e.g. controller.npz)")
    add_trust(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Export the controller."""
    from pathlib import Path

    from qreason.controller import Controller
    from qreason.errors import InputError

    out = Path(args.out)
    if not out.parent.is_dir():
        raise InputError(f"--out {out}: the folder {out.parent} does not exist; create it or choose another")
    controller = Controller.load(args.run, trust=args.trust)
    try:
        path = controller.save(out)
    except OSError as exc:
        raise InputError(f"--out {out}: cannot write ({exc.strerror}); choose another file") from exc
    plan = " -> ".join(controller.preferred) if controller.preferred else "none yet (plans are searched)"
    print(f"controller of {args.run} ({controller.task.name}, {len(controller.space.states())} qualitative states) "
          f"written to {path}; the plan that worked: {plan}")
    return 0
