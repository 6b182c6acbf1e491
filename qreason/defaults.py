"""Defaults shared by several modules, named once (ground floor: imports nothing of qreason).

>>> from qreason.defaults import MAX_TIME_S
>>> MAX_TIME_S
20.0
"""

from __future__ import annotations

__all__ = ["MAX_TIME_S", "MAX_TIME_STEPS", "STUCK_STEPS", "EXPERIMENT_HOLD_S", "SWITCH_TOLERANCE", "PAST_BAND",
           "DEPTH", "MAX_EPISODE_STEPS", "MAX_EPISODES", "PADE_K", "PADE_ALPHA", "PADE_LOCAL_MODEL", "PADE_WEIGHTS",
           "LOCAL_MODELS", "WEIGHTS", "TREE_CCP_ALPHA"]

#: Padé's tube regression (:class:`qreason.pade.PadeOptions`): neighbours per tube, the slope
#: test's significance level, the local model and the weights along the action, and the choices.
PADE_K = 40
PADE_ALPHA = 0.05
PADE_LOCAL_MODEL = "quadratic"
PADE_WEIGHTS = "flat"
LOCAL_MODELS = ("slope", "linear", "quadratic")
WEIGHTS = ("gaussian", "flat")

#: Cost-complexity pruning of the region tree (:class:`qreason.regions.TreeOptions`).
TREE_CCP_ALPHA = 0.03

#: The longest episode a description or plant may ask for (a trace of a few variables at this
#: length is tens of MB; 1e10 steps would ask numpy for 75 GiB).
MAX_EPISODE_STEPS = 1_000_000

#: The most episodes one command may run (``train``, ``evaluate``, ``bench``).
MAX_EPISODES = 1_000_000

#: Infinite time estimates are capped here in the priority's eq. (1), so the gradient stays finite
#: (seconds: the executor's own default, 1000 control periods at 50 Hz).
MAX_TIME_S = 20.0

#: The same cap in the domain's own time, when execution settings leave it open: this many control
#: periods (20 s at 50 Hz, 1000 steps of a plant whose step is 1).
MAX_TIME_STEPS = 1000

#: A plan step that takes longer than this many control periods has failed (2 s at 50 Hz).
STUCK_STEPS = 100

#: Random experimentation forces are each held for a duration uniform in this range (20-500 ms).
EXPERIMENT_HOLD_S = (0.02, 0.5)

#: A switching point's bisection stops when its bracket on ``u`` is narrower than this.
SWITCH_TOLERANCE = 0.02

#: A target "just past" a landmark or the zero band lies this many bands beyond it.
PAST_BAND = 1.5

#: Plans have 1..DEPTH steps.
DEPTH = 12
