"""The situation a learner plans in, as one self-contained fact file (``transitions.lp``).

:func:`situation_facts` writes the state space, the qualitative model and the observed and
failed transitions as ASP facts; ``qreason plan --facts transitions.lp`` replays them.

>>> # print(situation_facts(space, model, TransitionTable()))
"""

from __future__ import annotations

import os
from pathlib import Path

from qreason.io import atomic_write_text
from qreason.model import QualitativeModel
from qreason.statespace import StateSpace
from qreason.transitions import TransitionTable

__all__ = ["situation_facts", "write_situation"]


def situation_facts(space: StateSpace, model: QualitativeModel | None, table: TransitionTable) -> str:
    """A self-contained fact file: the state space, the model and the transitions.

    ``qreason plan --facts`` replays a learner's situation from it.

    :param space: the qualitative state space.
    :param model: the qualitative model (``None``: no regions, so no action labels).
    :param table: observed and failed transitions.
    """
    parts = [
        "% qreason situation: state space, qualitative model, transitions (asp/*.lp document the predicates)",
        f"% variables: {', '.join(f'{qs.variable} [{qs.unit}]' for qs in space.spaces)}; "
        f"{len(space.states())} states; {len(table)} observed transitions, {len(table.failed)} failed",
        "\n% -- state space",
        space.to_facts(model).rstrip("\n"),
        "\n% -- model",
        (model.to_facts() if model is not None else "").rstrip("\n"),
        "\n% -- transitions",
        table.to_facts().rstrip("\n"),
    ]
    return "\n".join(parts) + "\n"


def write_situation(
    path: str | os.PathLike[str], space: StateSpace, model: QualitativeModel | None, table: TransitionTable
) -> Path:
    """Write :func:`situation_facts` to ``path`` atomically (``transitions.lp`` of a training run).

    :param path: the ``.lp`` file.
    :param space: the qualitative state space.
    :param model: the qualitative model.
    :param table: observed and failed transitions.
    """
    return atomic_write_text(path, situation_facts(space, model, table))
