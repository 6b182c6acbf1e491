"""qreason: explainable, sample-efficient control policy learning by qualitative reasoning.

The loop: experiment, induce a qualitative model (Padé + a decision tree), abstract a
qualitative state space, plan in ASP with clingo, execute reactively, feed back.

``from qreason import Controller`` gives the learned controller you can take away
(:mod:`qreason.controller`); it is imported on first use, so ``import qreason`` stays cheap.
"""

from typing import Any

__all__ = ["__version__", "Controller"]


def __getattr__(name: str) -> Any:
    if name == "__version__":  # importlib.metadata is slow to import: only when asked
        from qreason.version import __version__

        return __version__
    if name == "Controller":
        from qreason.controller import Controller

        return Controller
    raise AttributeError(f"module 'qreason' has no attribute {name!r}")
