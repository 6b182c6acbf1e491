"""``qreason domains``: list the shipped domain descriptions, or print one to copy and edit."""

from __future__ import annotations

import argparse

from qreason.cli.options import add_trust


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``domains`` parser."""
    p = sub.add_parser(
        "domains",
        help="list the shipped domain descriptions (names for `qreason train --domain`)",
        description="List the shipped domain descriptions (TOML files; the schema is in qreason.domainfile). "
        "Print one with --show NAME, edit the copy, and train on it with `qreason train --domain FILE.toml`.",
    )
    p.add_argument("--show", metavar="NAME", default=None, help="print this description's file")
    p.add_argument("--check", metavar="NAME|FILE.toml", default=None,
                   help="validate a description and step its plant once (exit 2 with one line naming the problem)")
    add_trust(p)
    p.set_defaults(func=run)


def check(name_or_path: str, trust: bool = False) -> str:
    """Validate a description, build its plant, reset it and step it once with the neutral controls.

    :param trust: the user trusts the description (its plant may name any code).
    :returns: one line saying what was checked.
    :raises InputError: the first problem, naming the field or the plant's fault.
    """
    import numpy as np

    from qreason.domains import get_task
    from qreason.errors import InputError

    task = get_task(name_or_path, trust=trust)
    domain = task.domain
    try:
        plant = task.make_plant()
        first = np.asarray(plant.reset(np.random.default_rng(0)), dtype=float)
        nxt, reward = plant.step(np.array([c.neutral for c in domain.controls]))
    except InputError:
        raise
    except Exception as exc:  # the plant is someone else's code: its failure is one line, not a traceback
        raise InputError(f"plant: resetting and stepping it failed: {type(exc).__name__}: {exc}") from exc
    for which, obs in (("reset", first), ("step", np.asarray(nxt, dtype=float))):
        if obs.shape != (len(domain.names),):
            raise InputError(f"plant: its {which} observation has shape {obs.shape}, the description names "
                             f"{len(domain.names)} variables ({', '.join(domain.names)}); fix observe or the variables")
        if not np.all(np.isfinite(obs)):
            raise InputError(f"plant: its {which} observation {obs.tolist()} is not finite")
    if not np.isfinite(float(reward)):
        raise InputError(f"plant: its step reward {reward!r} is not finite")
    close = getattr(plant, "close", None)
    if callable(close):
        close()
    values = ", ".join(f"{n} = {x:.4g}" for n, x in zip(domain.names, first.tolist(), strict=True))
    shown = ""
    reference = getattr(task, "reference", None)
    if reference:
        from qreason.reference import load_reference

        ref = load_reference(reference)
        unknown = [n for n in [*ref.variables, *ref.controls]
                   if n not in domain.names and n not in [c.name for c in domain.controls]]
        if unknown:
            raise InputError(f"reference {reference}: {', '.join(unknown)} is not a variable or control "
                             "of the description")
        shown = f"; reference: {ref.label}"
    return (f"ok: {task.name}: {len(domain.names)} variables, {len(domain.controls)} control(s), "
            f"{task.episode_steps} steps of {domain.dt_s:g} s; the plant starts at {values}{shown}")


def run(args: argparse.Namespace) -> int:
    """Print the shipped domains (name, plant, description), or one description file."""
    from qreason.domainfile import load_description
    from qreason.domains import shipped_domains, shipped_path

    if args.show:
        print(shipped_path(args.show).read_text(encoding="utf-8"), end="")
        return 0
    if args.check:
        print(check(args.check, args.trust))
        return 0
    found = shipped_domains()
    width = max(len(n) for n in found)
    for name, path in sorted(found.items()):
        desc = load_description(path)
        plant = desc.plant.get("gymnasium") or desc.plant.get("factory")
        variables = ", ".join(desc.domain.names)
        print(f"  {name:<{width}}  {desc.summary}")
        print(f"  {'':<{width}}  plant {plant}; variables {variables}; {desc.task_fields['episode_steps']} steps "
              f"at {1.0 / desc.domain.dt_s:g} Hz; {path}")
    print("copy and edit: qreason domains --show NAME > my.toml && qreason train --domain my.toml")
    return 0
