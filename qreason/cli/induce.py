"""``qreason induce``: learn the qualitative model (Padé + a pruned decision tree) from samples.

``qreason induce SAMPLES --x F --y theta_ddot --c theta,theta_dot --circular theta --out DIR``
reads a ``.csv`` or ``.npz`` of samples; ``qreason induce --collect DOMAIN --episodes 3
--seed S --out DIR`` runs the paper's random experimentation episodes on a domain's plant first
(a shipped domain such as ``cartpole``, or a description file; the variables default to the
domain's controls, induced and conditional variables, its circular variables wrap) and also
writes ``samples.npz``. Both print the model and write ``model.json``, ``model.txt``,
``model.lp`` and ``model.png`` to ``DIR``.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path
from typing import TYPE_CHECKING, Any

from qreason.cli.options import add_trust, check_episodes
from qreason.defaults import LOCAL_MODELS, PADE_ALPHA, PADE_K, PADE_LOCAL_MODEL, PADE_WEIGHTS, TREE_CCP_ALPHA, WEIGHTS
from qreason.errors import InputError
from qreason.io import atomic_write_text, ensure_dir

if TYPE_CHECKING:  # numpy, scipy and scikit-learn load when the command runs, not with the parser
    from qreason.regions import Induction
    from qreason.samples import Samples

__all__ = ["register", "run", "MODEL_LP_HEADER"]

#: The header of ``model.lp``: the predicates the planner reads.
MODEL_LP_HEADER = """\
% model.lp -- the induced qualitative model as ASP facts (written by `qreason induce`).
%
% region(R).                  R (1, 2, ...) is an operating region, in the order of model.json.
% constraint(R, Y, X, S).     in region R, Y = Q^S(X): Y increases (S = pos) or decreases (S = neg)
%                             with the action X, all else held fixed. Y and X are quoted names.
% condition(R, V, Low, High). region R requires Low <= V < High (numbers in V's own unit, radians
%                             for angles, as strings; "none" for an open side; Low > High wraps
%                             across +-180 deg). For reading only: which qualitative values lie in
%                             a region is derived by the state space, which knows the landmarks.
"""

def _names(text: str | None) -> list[str]:
    return [n.strip() for n in (text or "").split(",") if n.strip()]


def _circular(text: str | None) -> dict[str, float]:
    out = {}
    for item in _names(text):
        name, _, period = item.partition(":")
        try:
            out[name.strip()] = float(period) if period else 2 * math.pi
        except ValueError:
            raise InputError(f"--circular {item!r}: write NAME or NAME:PERIOD (e.g. theta:6.2832)") from None
    return out


def _units(items: list[str] | None) -> dict[str, str]:
    out = {}
    for item in items or []:
        name, sep, unit = item.partition("=")
        if not sep or not name.strip():
            raise InputError(f"--unit {item!r}: write NAME=UNIT (e.g. theta_dot=rad/s)")
        out[name.strip()] = unit.strip()
    return out


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``induce`` parser."""
    p = sub.add_parser(
        "induce",
        help="learn the qualitative model (operating regions with Q+/Q- constraints) from samples",
        description="Estimate the sign of dY/dX at every sample by Padé tube regression (local "
        "quadratic regression in a KD-tree tube, with a significance test), then learn the "
        "operating regions over the conditional variables C with a cost-complexity pruned "
        "decision tree. Writes model.json, model.txt, model.lp and model.png to --out.",
    )
    p.add_argument("samples", nargs="?", metavar="SAMPLES", help="a .csv (header of names) or .npz file")
    p.add_argument("--collect", metavar="NAME|FILE.toml",
                   help="run random experimentation episodes on this domain's plant first (e.g. cartpole)")
    p.add_argument("--episodes", type=int, default=3, help="episodes to collect with --collect (default 3)")
    p.add_argument("--seed", type=int, default=0, help="seed of every random choice (default 0)")
    p.add_argument("--x", help="action variables, comma-separated (e.g. F)")
    p.add_argument("--y", help="dependent variables, comma-separated (e.g. theta_ddot)")
    p.add_argument("--c", help="conditional variables, comma-separated (e.g. theta,theta_dot)")
    p.add_argument("--circular", help="circular variables, NAME or NAME:PERIOD (default period 2 pi)")
    p.add_argument("--unit", action="append", metavar="NAME=UNIT", help="unit of a variable for the text")
    p.add_argument("--k", type=int, default=PADE_K, help=f"tube neighbours (default {PADE_K})")
    p.add_argument("--alpha", type=float, default=PADE_ALPHA,
                   help=f"significance level of the slope test (default {PADE_ALPHA})")
    p.add_argument("--local-model", choices=LOCAL_MODELS, default=PADE_LOCAL_MODEL,
                   help=f"regression in the tube (default {PADE_LOCAL_MODEL})")
    p.add_argument("--weights", choices=WEIGHTS, default=PADE_WEIGHTS,
                   help=f"weights along X in the tube (default {PADE_WEIGHTS})")
    p.add_argument("--ccp-alpha", type=float, default=TREE_CCP_ALPHA,
                   help=f"cost-complexity pruning of the tree (default {TREE_CCP_ALPHA})")
    p.add_argument("--out", required=True, metavar="DIR", help="output folder")
    add_trust(p)
    p.set_defaults(func=run)


def _collect(args: argparse.Namespace) -> tuple[Samples, dict[str, Any]]:
    import numpy as np

    from qreason.domains import get_task
    from qreason.experiment import experiment

    if args.samples:
        raise InputError("give either a SAMPLES file or --collect, not both")
    check_episodes(args.episodes)
    task = get_task(args.collect, trust=args.trust)
    circular = [n for n in task.measure_wrapped if n in task.conditional]
    samples = experiment(task, np.random.default_rng(args.seed), args.episodes, circular=circular)
    domain = task.domain
    defaults = {"x": ",".join(c.name for c in domain.controls), "y": ",".join(task.dependents),
                "c": ",".join(task.conditional),
                "circular": ",".join(f"{n}:{domain.variable(n).span!r}" for n in circular),
                "units": {v.name: v.unit for v in domain.variables}}
    return samples, defaults


def _induce(args: argparse.Namespace) -> tuple[Induction, Samples | None]:
    import numpy as np

    from qreason.pade import PadeOptions
    from qreason.regions import TreeOptions, induce_full, make_settings
    from qreason.samples import Samples

    collected = None
    defaults: dict[str, Any] = {"units": {}}
    if args.collect:
        collected, defaults = _collect(args)
        samples = collected
    elif not args.samples:
        raise InputError("give a SAMPLES file (.csv or .npz) or --collect DOMAIN")
    else:
        samples = Samples.load(args.samples)
    x, y, c = (_names(getattr(args, n) or defaults.get(n)) for n in ("x", "y", "c"))
    missing = [f"--{n}" for n, v in (("x", x), ("y", y), ("c", c)) if not v]
    if missing:
        raise InputError(
            f"name the variables with {' '.join(missing)} (e.g. --x F --y theta_ddot --c theta,theta_dot)"
        )
    units = {**defaults["units"], **_units(args.unit)}
    settings = make_settings(
        x, y, c, _circular(args.circular or defaults.get("circular")), units=units,
        pade=PadeOptions(k=args.k, alpha=args.alpha, local_model=args.local_model, weights=args.weights),
        tree=TreeOptions(ccp_alpha=args.ccp_alpha),
        groups="segment" if "segment" in samples else None,
    )
    return induce_full(samples, settings, np.random.default_rng(args.seed)), collected


def run(args: argparse.Namespace) -> int:
    """Induce the model, print it, and write the model files (and the collected samples)."""
    from qreason.plots.model import plot_model

    induction, collected = _induce(args)
    out = ensure_dir(args.out)
    model = induction.model
    written: list[Path] = []
    if collected is not None:
        written.append(collected.save(out / "samples.npz"))
    written.append(model.save_json(out / "model.json"))
    written.append(atomic_write_text(out / "model.txt", model.to_text()))
    written.append(atomic_write_text(out / "model.lp", MODEL_LP_HEADER + "\n" + model.to_facts()))
    written.append(plot_model(induction, out / "model.png"))
    n_lab = int((induction.labels >= 0).sum())
    print(f"induced from {len(induction.samples)} samples ({n_lab} with a significant sign):")
    print(model.to_text(), end="")
    print("wrote " + ", ".join(str(p) for p in written))
    return 0
