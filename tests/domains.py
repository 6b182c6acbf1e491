"""Domains and models for the tests: the paper's cart-pole, described to the core generically."""

from __future__ import annotations

import math

from qreason.domain import ControlVariable, Domain, Variable
from qreason.facts import Bar, emit
from qreason.model import Constraint, QualitativeModel, Region, VariableInfo
from qreason.situation import situation_facts
from qreason.statespace import StateSpace
from qreason.transitions import Action, TransitionTable

__all__ = [
    "cartpole_domain",
    "cartpole_model",
    "cartpole_space",
    "transition_table",
    "golden_situations",
    "GOLDEN_CASES",
    "INDUCED_LOW_DEG",
    "INDUCED_HIGH_DEG",
]

# The region boundaries the paper's induced model found (theoretical: -90 and 90 degrees).
INDUCED_LOW_DEG = -89.94
INDUCED_HIGH_DEG = 93.53


def cartpole_domain(theta_band_deg: float = 2.0, zero_band_rad_s: float = 0.3) -> Domain:
    """The cart-pole of the paper: theta in (-pi, pi], theta_dot, force F in [-100, 100] N."""
    return Domain(
        variables=(
            Variable("theta", "rad", -math.pi, math.pi, band=math.radians(theta_band_deg)),
            Variable("theta_dot", "rad/s", band=zero_band_rad_s),
        ),
        derivatives=(("theta", "theta_dot"), ("theta_dot", "theta_ddot")),
        controls=(ControlVariable("F", "N", -100.0, 100.0),),
        initial={"theta": -math.pi, "theta_dot": 0.0},
        goal={"theta": 0.0, "theta_dot": 0.0},
        dt_s=0.02,
    )


def cartpole_model(low_deg: float = INDUCED_LOW_DEG, high_deg: float = INDUCED_HIGH_DEG) -> QualitativeModel:
    """theta_ddot = Q+(F) for low <= theta < high, Q-(F) outside (the paper's Figure 2)."""
    low, high = math.radians(low_deg), math.radians(high_deg)
    return QualitativeModel(
        regions=[
            Region({"theta": (low, high)}, (Constraint("theta_ddot", "F", 1),)),
            Region({"theta": (high, low)}, (Constraint("theta_ddot", "F", -1),)),
        ],
        variables={"theta": VariableInfo("rad", 2 * math.pi)},
        relevant=["theta"],
    )


# -- golden situations ----------------------------------------------------------------------------
# Value names of theta with the induced boundaries; theta_dot is neg / zero / pos.
B, L, H, UL, T, UR, HR, R = (
    "-180",
    "-180..-89.94",
    "-89.94",
    "-89.94..0",
    "0",
    "0..93.53",
    "93.53",
    "93.53..180",
)


def _s(theta: str, theta_dot: str) -> str:
    return f"{theta}/{theta_dot}"


# Random exploration around the bottom (episodes 1-3): swinging, creeping, wrapping.
EXPLORATION = [
    (_s(B, "zero"), _s(B, "pos"), "F:dec"),
    (_s(B, "zero"), _s(B, "neg"), "F:inc"),
    (_s(B, "pos"), _s(L, "pos"), "F:dec"),
    (_s(L, "pos"), _s(L, "zero"), "F:inc"),
    (_s(L, "zero"), _s(L, "neg"), "F:inc"),
    (_s(L, "neg"), _s(B, "neg"), "F:std"),
    (_s(B, "neg"), _s(R, "neg"), "F:std"),
    (_s(R, "neg"), _s(R, "zero"), "F:dec"),
    (_s(R, "zero"), _s(R, "pos"), "F:dec"),
    (_s(R, "pos"), _s(B, "pos"), "F:std"),
]
# Figure 3: the short plan creeps up to the horizontal (B/zero -> L/zero -> H/zero -> UL/pos) and
# fails at L/zero -> H/zero; a swing that once reached the horizontal with momentum gives the
# longer plan.
FIG3 = EXPLORATION + [
    (_s(B, "zero"), _s(L, "zero"), "F:dec"),
    (_s(L, "zero"), _s(H, "zero"), "F:dec"),
    (_s(H, "zero"), _s(UL, "pos"), "F:dec"),
    (_s(L, "pos"), _s(H, "pos"), "F:dec"),
    (_s(H, "pos"), _s(UL, "pos"), "F:std"),
]
FIG3_FAILED = (_s(L, "zero"), _s(H, "zero"))
# Figure 4: later, coming over the top from the right; the plan's last step 0..93.53/neg -> 0/zero
# (a hypothesis) fails: the pole overshoots into -89.94..0/neg, and a plan reverses it.
FIG4 = FIG3 + [
    (_s(R, "neg"), _s(HR, "neg"), "F:std"),
    (_s(HR, "neg"), _s(UR, "neg"), "F:std"),
    (_s(UR, "neg"), _s(T, "neg"), "F:std"),
    (_s(T, "neg"), _s(UL, "neg"), "F:inc"),
    (_s(UL, "neg"), _s(UL, "zero"), "F:inc"),
    (_s(UL, "zero"), _s(UL, "pos"), "F:inc"),
]
FIG4_FAILED = (_s(UR, "neg"), _s(T, "zero"))


def transition_table(rows: list[tuple[str, str, str]]) -> TransitionTable:
    """A table with each row seen once."""
    table = TransitionTable()
    for src, dst, action in rows:
        table.add(src, dst, Action.parse(action))
    return table


def cartpole_space(circular: bool = True) -> StateSpace:
    """The paper's 24 states (27 before the wrap is known) with the induced boundaries."""
    return StateSpace.from_domain(cartpole_domain(), cartpole_model(), circular=["theta"] if circular else [])


def golden_situations() -> dict[str, str]:
    """File name -> text of the golden fact files under ``tests/golden/``."""
    space, model = cartpole_space(), cartpole_model()
    fig3_failed = TransitionTable()
    fig3_failed.add_failure(*FIG3_FAILED)
    fig4_failed = TransitionTable()
    fig4_failed.add_failure(*FIG4_FAILED)
    return {
        "fig3.lp": situation_facts(space, model, transition_table(FIG3)),
        # the failure, persistent (failed/3) and barred for the episode (bar/2)
        "fig3_failed.lp": fig3_failed.to_facts() + emit([Bar(*FIG3_FAILED)]),
        "fig4.lp": situation_facts(space, model, transition_table(FIG4)),
        # a failed hypothesis: refuted for good
        "fig4_failed.lp": fig4_failed.to_facts(),
        "noplan.lp": situation_facts(space, model, transition_table(EXPLORATION)),
    }


# name, fact files, from, to, depth
GOLDEN_CASES = [
    ("fig3_before", ["fig3.lp"], _s(B, "zero"), _s(T, "zero"), 12),
    ("fig3_after", ["fig3.lp", "fig3_failed.lp"], _s(L, "zero"), _s(T, "zero"), 12),
    ("fig4_before", ["fig4.lp"], _s(HR, "neg"), _s(T, "zero"), 6),
    ("fig4_after", ["fig4.lp", "fig4_failed.lp"], _s(UL, "neg"), _s(T, "zero"), 6),
    ("noplan", ["noplan.lp"], _s(B, "zero"), _s(T, "zero"), 12),
]
