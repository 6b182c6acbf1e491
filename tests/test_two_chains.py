"""Two chains planned together: the product state space, transitions over both, pinned (golden) plans.

A hand-made domain: two carts ``p`` and ``q`` on ``[-1, 1]`` m, one force; the model's regions
depend on *both* positions (``p_ddot = Q+(F)`` where ``q < 0``, ``Q-(F)`` where ``q >= 0``;
``q_ddot = Q+(F)`` where ``p < 0``, ``Q-(F)`` where ``p >= 0``), so both chains are planned and the
plans run over the product of their quantity spaces. Continuity holds per variable: a plan step
changes each value to itself or a neighbour, in the direction its velocity allows.
"""

from __future__ import annotations

from qreason.domain import ControlVariable, Domain, Variable
from qreason.model import Constraint, QualitativeModel, Region
from qreason.planner import Planner
from qreason.situation import situation_facts
from qreason.statespace import StateSpace, planned_variables
from qreason.transitions import Action, TransitionTable

DOMAIN = Domain(
    (Variable("p", "m", -1.0, 1.0, band=0.01), Variable("p_dot", "m/s", band=0.01),
     Variable("q", "m", -1.0, 1.0, band=0.01), Variable("q_dot", "m/s", band=0.01)),
    (("p", "p_dot"), ("p_dot", "p_ddot"), ("q", "q_dot"), ("q_dot", "q_ddot")),
    (ControlVariable("F", "N", -1.0, 1.0),),
    initial={"p": 0.0, "p_dot": 0.0, "q": 0.0, "q_dot": 0.0},
    goal={"p": 0.5, "p_dot": 0.0, "q": 0.5, "q_dot": 0.0},
)
MODEL = QualitativeModel([
    Region({"q": (None, 0.0)}, (Constraint("p_ddot", "F", 1),)),
    Region({"q": (0.0, None)}, (Constraint("p_ddot", "F", -1),)),
    Region({"p": (None, 0.0)}, (Constraint("q_ddot", "F", 1),)),
    Region({"p": (0.0, None)}, (Constraint("q_ddot", "F", -1),)),
])
# what random pushes showed: both carts leave 0 together, then p alone moves on
SEEN = [
    ("0/zero/0/zero", "0/pos/0/pos", "F:std"),
    ("0/pos/0/pos", "0..0.5/pos/0..0.5/pos", "F:std"),
    ("0..0.5/pos/0..0.5/pos", "0.5/pos/0..0.5/pos", "F:std"),
    ("0.5/pos/0..0.5/pos", "0.5/zero/0..0.5/pos", "F:inc"),
    ("0.5/zero/0..0.5/pos", "0.5/zero/0.5/pos", "F:std"),
]


def space() -> StateSpace:
    return StateSpace.from_domain(DOMAIN, MODEL, planned=planned_variables(DOMAIN, MODEL))


def planner() -> Planner:
    table = TransitionTable()
    for src, dst, action in SEEN:
        table.add(src, dst, Action.parse(action))
    p = Planner()
    p.add_facts(situation_facts(space(), MODEL, table))
    return p


def plans_text() -> str:
    return "\n".join(plan.text() for plan in planner().plans("0/zero/0/zero", "0.5/zero/0.5/zero", 8))


def test_both_chains_are_planned_over_their_product():
    s = space()
    assert s.planned is None  # every variable
    assert [v.label for v in s.space("p").values()] == ["-1", "-1..0", "0", "0..0.5", "0.5", "0.5..1", "1"]
    assert len(s.states()) == (7 * 3) ** 2


GOLDEN = "\n".join([  # one plan a line, shortest first
    '0/zero/0/zero -[F:dec]-> 0/pos/0/pos -> 0..0.5/pos/0..0.5/pos ~[F:inc]~> 0.5/zero/0.5/zero',
    '0/zero/0/zero -[F:dec]-> 0/pos/0/pos -> 0..0.5/pos/0..0.5/pos -> 0.5/pos/0..0.5/pos'
    ' ~[F:inc]~> 0.5/zero/0.5/zero',
    '0/zero/0/zero -[F:dec]-> 0/pos/0/pos -> 0..0.5/pos/0..0.5/pos -> 0.5/pos/0..0.5/pos'
    ' -[F:inc]-> 0.5/zero/0..0.5/pos ~[F:inc]~> 0.5/zero/0.5/zero',
    '0/zero/0/zero -[F:dec]-> 0/pos/0/pos -> 0..0.5/pos/0..0.5/pos -> 0.5/pos/0..0.5/pos'
    ' -[F:inc]-> 0.5/zero/0..0.5/pos -> 0.5/zero/0.5/pos ~[F:inc]~> 0.5/zero/0.5/zero',
])


def test_golden_plans_over_two_chains():
    assert plans_text() == GOLDEN


def test_every_step_is_continuous_in_every_variable():
    s = space()
    plans = planner().plans("0/zero/0/zero", "0.5/zero/0.5/zero", 8)
    assert plans
    for plan in plans:
        for step in plan.steps:
            a, b = s.parse_state(step.src), s.parse_state(step.dst)
            for qs, x, y in zip(s.spaces, a.values, b.values, strict=True):
                assert x == y or y in qs.neighbours(x), (step.src, step.dst, qs.variable)
