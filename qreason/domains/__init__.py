"""The domain registry: the shipped descriptions (``*.toml`` in this folder) by name, any other by path.

``qreason domains`` lists the shipped ones; ``qreason train --domain NAME|FILE.toml`` and every
command that rebuilds a run's task go through :func:`get_task`. A changed plant is a set of
keyword arguments for the description's plant (:func:`parse_plant` reads ``--plant
FIELD=VALUE,...``); the core passes them on and knows nothing of what they mean.

>>> sorted(shipped_domains())[:2]
['cartpole', 'cartpole-track']
>>> parse_plant("pole_length_m=2.5,episode_steps=200")
{'pole_length_m': 2.5, 'episode_steps': 200}
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from importlib import resources
from pathlib import Path
from typing import Any

from qreason.domainfile import DescribedTask, load_description
from qreason.errors import InputError

__all__ = ["shipped_domains", "shipped_path", "description_path", "parse_plant", "get_task"]

_KEY = re.compile(r"^[A-Za-z_]\w*$")
_INTEGER = re.compile(r"^[+-]?\d+$")


def shipped_domains() -> dict[str, Path]:
    """Name -> file of every description shipped in ``qreason/domains/``."""
    folder = resources.files(__name__)
    return {Path(str(f)).stem: Path(str(f)) for f in folder.iterdir() if str(f).endswith(".toml")}


def shipped_path(name: str) -> Path:
    """The shipped description called ``name``.

    :param name: e.g. ``pendulum``.
    :raises InputError: no such domain (the message lists the shipped ones).
    """
    found = shipped_domains()
    if name not in found:
        raise InputError(f"unknown domain {name!r}; shipped domains: {', '.join(sorted(found))}; "
                         "or pass a description file (FILE.toml)")
    return found[name]


def parse_plant(text: str | None, option: str = "--plant") -> dict[str, float | int]:
    """``"pole_length_m=2,force_noise_n=20"`` as plant keyword arguments (whole numbers written
    without a point are ``int``, the rest ``float``; the plant converts and checks them).

    :param option: the command-line option the text came from (named in the errors; the same
        ``NAME=NUMBER,...`` form serves ``--sensor-noise``).
    :raises InputError: a pair that is not ``FIELD=VALUE`` with a number.
    """
    if not text:
        return {}
    out: dict[str, float | int] = {}
    for part in filter(None, (p.strip() for p in text.split(","))):
        key, sep, value = (x.strip() for x in part.partition("="))
        if not sep or not _KEY.match(key):
            raise InputError(f"{option}: {part!r} is not FIELD=VALUE (e.g. pole_length_m=2)")
        try:
            out[key] = int(value) if _INTEGER.match(value) else float(value)
        except ValueError as exc:
            raise InputError(f"{option}: {key} needs a number, got {value!r}") from exc
    return out


def get_task(name_or_path: str | Path, plant: Mapping[str, Any] | None = None, trust: bool = False) -> DescribedTask:
    """The task of a shipped domain (by name) or of a description file (a ``.toml`` path).

    :param name_or_path: ``cartpole``, ``pendulum``, or ``path/to/domain.toml``.
    :param plant: keyword arguments for the description's plant (a changed plant, noise, a start
        offset): they update its ``[plant] kwargs``.
    :param trust: the user trusts the description file: its plant may name any code (a shipped
        description is part of the installed package and always trusted).
    :raises InputError: an unknown name (the message lists the shipped ones), a bad file, or a
        plant that refuses the arguments.
    """
    path, shipped = description_path(name_or_path)
    return load_description(path, trust or shipped).task(plant or None)


def description_path(name_or_path: str | Path) -> tuple[Path, bool]:
    """The description file a ``--domain`` value names, and whether it is a shipped one.

    :param name_or_path: a shipped domain's name, or a path (ends in ``.toml`` or holds a separator).
    :raises InputError: an unknown name (the message lists the shipped ones).
    """
    text = str(name_or_path)
    shipped = not (text.endswith(".toml") or "/" in text or "\\" in text)
    return (shipped_path(text) if shipped else Path(text)), shipped
