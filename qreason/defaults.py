"""Defaults shared by several modules, named once (ground floor: imports nothing of qreason).

>>> from qreason.defaults import MAX_TIME_S
>>> MAX_TIME_S
20.0
"""

from __future__ import annotations

__all__ = ["MAX_TIME_S", "STUCK_S", "EXPERIMENT_HOLD_S", "SWITCH_TOLERANCE", "PAST_BAND", "DEPTH"]

#: Infinite time estimates are capped here in the priority's eq. (1), so the gradient stays finite.
MAX_TIME_S = 20.0

#: A plan step that takes longer than this has failed.
STUCK_S = 2.0

#: Random experimentation forces are each held for a duration uniform in this range (20-500 ms).
EXPERIMENT_HOLD_S = (0.02, 0.5)

#: A switching point's bisection stops when its bracket on ``u`` is narrower than this.
SWITCH_TOLERANCE = 0.02

#: A target "just past" a landmark or the zero band lies this many bands beyond it.
PAST_BAND = 1.5

#: Plans have 1..DEPTH steps.
DEPTH = 12
