"""A reference trajectory drawn beside learned episodes: e.g. the optimal-control bound.

A reference file is JSON (``qreason bound --out DIR`` writes ``DIR/reference.json``; a domain
description names one under ``[reference] file``)::

    {"label": "optimal-control bound", "reward": -1.3958, "dt_s": 0.02,
     "variables": {"theta": [...], "theta_dot": [...]},   # T + 1 values each, internal units
     "controls": {"F": [...]}}                              # T values each

It is data: loading one reads numbers, nothing else.

>>> # ref = load_reference("runs/bound/reference.json")
"""

from __future__ import annotations

import json
import logging
import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from qreason.errors import InputError

__all__ = ["Reference", "load_reference", "task_reference"]

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class Reference:
    """A reference trajectory (see the module docstring).

    :param label: what it is, for the legend.
    :param reward: its episode reward, if known.
    :param dt_s: the time between its states.
    :param variables: variable -> its values at the states (``T + 1``).
    :param controls: control -> its values over the steps (``T``).
    """

    label: str
    reward: float | None
    dt_s: float
    variables: dict[str, np.ndarray]
    controls: dict[str, np.ndarray]

    def to_json(self) -> dict[str, Any]:
        """The JSON document :func:`load_reference` reads."""
        return {"label": self.label, "reward": self.reward, "dt_s": self.dt_s,
                "variables": {k: v.tolist() for k, v in self.variables.items()},
                "controls": {k: v.tolist() for k, v in self.controls.items()}}


def _series(raw: Any, where: str) -> dict[str, np.ndarray]:
    if not isinstance(raw, dict):
        raise ValueError(f"{where}: expected a table of name -> list of numbers")
    out = {}
    for name, values in raw.items():
        if not isinstance(values, list) or not all(isinstance(v, (int, float)) and not isinstance(v, bool)
                                                   for v in values):
            raise ValueError(f"{where}.{name}: expected a list of numbers")
        out[str(name)] = np.asarray(values, dtype=float)
    return out


def load_reference(path: str | os.PathLike[str]) -> Reference:
    """Read a reference file; a one-line :class:`InputError` naming the problem otherwise."""
    p = Path(path)
    try:
        data = json.loads(p.read_text(encoding="utf-8"))
    except OSError as exc:
        raise InputError(f"reference {p}: cannot read it ({exc.strerror})") from exc
    except json.JSONDecodeError as exc:
        raise InputError(f"reference {p}: not JSON ({exc.msg}, line {exc.lineno})") from exc
    except UnicodeDecodeError as exc:
        raise InputError(f"reference {p}: not UTF-8 text (byte {exc.start}); write it again as UTF-8 JSON") from exc
    try:
        if not isinstance(data, dict):
            raise ValueError("expected a JSON object")
        dt_s = data.get("dt_s")
        if not isinstance(dt_s, (int, float)) or isinstance(dt_s, bool) or not dt_s > 0 or not math.isfinite(dt_s):
            raise ValueError(f"dt_s: expected a positive number, got {dt_s!r}")
        reward = data.get("reward")
        if reward is not None and (not isinstance(reward, (int, float)) or isinstance(reward, bool)):
            raise ValueError(f"reward: expected a number or null, got {reward!r}")
        variables, controls = _series(data.get("variables"), "variables"), _series(data.get("controls", {}), "controls")
        lengths = {len(v) for v in variables.values()}
        if len(lengths) != 1 or any(len(c) != next(iter(lengths)) - 1 for c in controls.values()):
            raise ValueError("every variable needs the same number of values, every control one fewer")
    except ValueError as exc:
        raise InputError(f"reference {p}: {exc}") from exc
    return Reference(str(data.get("label", "reference")), None if reward is None else float(reward), float(dt_s),
                     variables, controls)


def task_reference(task: Any) -> Reference | None:
    """The reference a task's description names (``[reference] file``), if it has one and it loads.

    A reference that does not load is left out of the figures with a warning (``qreason domains
    --check`` reports it as an error).
    """
    path = getattr(task, "reference", None)
    if not path:
        return None
    try:
        return load_reference(path)
    except InputError as exc:
        log.warning("%s; figures are drawn without it", exc)
        return None
