"""``qreason domains``: list the shipped domain descriptions, or print one to copy and edit."""

from __future__ import annotations

import argparse

from qreason.domainfile import load_description
from qreason.domains import shipped_domains, shipped_path


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``domains`` parser."""
    p = sub.add_parser(
        "domains",
        help="list the shipped domain descriptions (names for `qreason train --domain`)",
        description="List the shipped domain descriptions (TOML files; the schema is in qreason.domainfile). "
        "Print one with --show NAME, edit the copy, and train on it with `qreason train --domain FILE.toml`.",
    )
    p.add_argument("--show", metavar="NAME", default=None, help="print this description's file")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Print the shipped domains (name, plant, description), or one description file."""
    if args.show:
        print(shipped_path(args.show).read_text(encoding="utf-8"), end="")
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
