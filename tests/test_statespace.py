"""The qualitative state space: landmarks, names, bands, circular discovery, trace abstraction."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from qreason.abstraction import abstract_trace
from qreason.domain import ControlVariable, Domain, Variable
from qreason.errors import InputError
from qreason.planner import Planner
from qreason.quantity import QuantitySpace
from qreason.situation import situation_facts
from qreason.statespace import StateSpace
from qreason.transitions import TransitionTable
from tests.domains import cartpole_domain, cartpole_model, cartpole_space

RAD = math.radians


def _theta_labels(space: StateSpace) -> list[str]:
    return [v.label for v in space.space("theta").values()]


def test_cartpole_landmarks_give_the_papers_24_states() -> None:
    bounded = StateSpace.from_domain(cartpole_domain(), cartpole_model())
    marks = [round(math.degrees(m), 2) for m in bounded.space("theta").landmarks]
    assert marks == [-180.0, -89.94, 0.0, 93.53, 180.0]  # induced boundaries, initial and goal, range ends
    assert [v.label for v in bounded.space("theta_dot").values()] == ["neg", "zero", "pos"]
    assert len(bounded.states()) == 27  # before the wrap is known, -180 and 180 are two landmarks
    circular = bounded.with_circular(["theta"])
    assert len(circular.states()) == 24
    assert _theta_labels(circular) == [
        "-180", "-180..-89.94", "-89.94", "-89.94..0", "0", "0..93.53", "93.53", "93.53..180",
    ]  # fmt: skip


def test_text_form_as_in_the_paper() -> None:
    space = StateSpace.from_domain(cartpole_domain(), cartpole_model(-90, 90), circular=["theta"])
    names = {s.name for s in space.states()}
    assert {"-180..-90/zero", "0/zero", "90..180/pos", "-180/zero"} <= names
    assert space.parse_state("[-180..-90/zero]").name == "-180..-90/zero"
    assert space.parse_state("-180.00..-90.0/0").name == "-180..-90/zero"
    assert space.parse_state("0..90/min..0").name == "0..90/neg"
    assert space.parse_state("180/zero").name == "-180/zero"  # one landmark once circular
    with pytest.raises(InputError, match="no qualitative value"):
        space.parse_state("-180..-45/zero")
    with pytest.raises(InputError, match="needs 2 parts"):
        space.parse_state("0")
    with pytest.raises(InputError, match="unknown variable"):
        space.space("x")


def test_numbers_shown_in_the_variables_unit() -> None:
    d = Domain((Variable("x", "m", -2.4, 2.4, band=0.01), Variable("v", "m/s", band=0.05)), (("x", "v"),),
               initial={"x": 0.0}, goal={"x": 1.25})  # fmt: skip
    space = StateSpace.from_domain(d)
    assert [v.label for v in space.space("x").values()] == [
        "-2.4",
        "-2.4..0",
        "0",
        "0..1.25",
        "1.25",
        "1.25..2.4",
        "2.4",
    ]
    qs = QuantitySpace("w", "rad/s", (0.0, 1.0))  # not a velocity of anything: numbers, in deg/s
    assert [v.label for v in qs.values()] == ["min..0", "0", "0..57.3", "57.3", "57.3..max"]
    close = QuantitySpace("a", "rad", (0.0, RAD(0.001), RAD(0.002)))  # more decimals where needed
    assert len({v.label for v in close.values()}) == len(close.values())


def test_bands_decide_points() -> None:
    space = cartpole_space()
    assert space.locate([RAD(-88.5), 0.0]).name == "-89.94/zero"  # within 2 deg
    assert space.locate([RAD(-87.0), 0.29]).name == "-89.94..0/zero"
    assert space.locate([RAD(-87.0), 0.31]).name == "-89.94..0/pos"
    assert space.locate({"theta": RAD(179.0), "theta_dot": -0.5}).name == "-180/neg"  # 180 = -180
    assert space.locate([RAD(190.0), 0.0]).name == "-180..-89.94/zero"  # wrapped


@settings(max_examples=200, deadline=None)
@given(st.floats(-10, 10), st.sampled_from([0.0, 0.01, 0.3]), st.booleans())
def test_locate_against_a_direct_reading(x: float, band: float, circular: bool) -> None:
    marks = (-3.0, -1.0, 0.0, 2.5, 3.0) if circular else (-1.0, 0.0, 2.5)
    low, high = (-3.0, 3.0) if circular else (-math.inf, math.inf)
    qs = QuantitySpace("q", "", marks, low, high, circular, False, band)
    value = qs.locate(x)
    y = low + (x - low) % (high - low) if circular else x
    near = sorted((abs(y - m), m) for m in marks if abs(y - m) <= band)  # the nearest; ties: the lower
    if near:
        m = low if circular and near[0][1] == high else near[0][1]
        assert value.is_point and value.lo == m
    else:
        assert not value.is_point and value.lo < y < value.hi
    assert int(qs.locate_index(np.array([x]))[0]) == qs.values().index(value)


def test_circular_is_discovered_from_a_wrapping_trace() -> None:
    space = StateSpace.from_domain(cartpole_domain(), cartpole_model())
    wraps = np.array([[3.00, 5.0], [3.10, 5.0], [-3.08, 5.0], [-2.98, 5.0]])
    assert space.discover_circular(wraps).space("theta").circular
    calm = np.array([[3.00, 5.0], [3.10, 5.0], [3.12, 1.0]])
    assert not space.discover_circular(calm).space("theta").circular
    against = wraps.copy()
    against[:, 1] = -5.0  # the velocity points the other way: a jump, not a wrap
    assert not space.discover_circular(against).space("theta").circular
    assert len(space.discover_circular(wraps).states()) == 24


def _one_step(
    space: StateSpace, theta_deg: tuple[float, float], speed: float, **kw: int
) -> list[tuple[str, str]]:
    trace = np.array([[RAD(theta_deg[0]), speed], [RAD(theta_deg[1]), speed]])
    return [(a, b) for a, b, _ in abstract_trace(space, trace, 0.02, **kw)]


def test_substeps_keep_landmarks() -> None:
    space = cartpole_space()
    # 10 deg in one 20 ms step at 8.7 rad/s: the band of -89.94 is crossed between two samples
    fine = _one_step(space, (-95.0, -85.0), 8.7)
    assert fine == [("-180..-89.94/pos", "-89.94/pos"), ("-89.94/pos", "-89.94..0/pos")]
    coarse = _one_step(space, (-95.0, -85.0), 8.7, substeps=1, max_substeps=1)
    assert coarse == [("-180..-89.94/pos", "-89.94..0/pos")]  # skips the landmark


def test_abstraction_across_the_wrap() -> None:
    bounded = StateSpace.from_domain(cartpole_domain(), cartpole_model())
    circular = bounded.with_circular(["theta"])
    wrap = [("93.53..180/pos", "-180/pos"), ("-180/pos", "-180..-89.94/pos")]
    assert _one_step(circular, (175.0, -175.0), 8.7) == wrap
    assert _one_step(circular, (178.0, -178.0), 3.5) == []  # both samples inside the band of -180
    assert _one_step(bounded, (175.0, -175.0), 8.7) == []  # not known to be circular: the trace breaks


def test_velocity_interpolation_and_actions() -> None:
    space = cartpole_space()
    trace = np.array([[RAD(-60.0), -1.0], [RAD(-60.5), 0.1], [RAD(-60.0), 1.5], [RAD(-59.0), 1.0]])
    forces = np.array([[60.0], [-30.0], [0.0]])
    steps = abstract_trace(space, trace, 0.02, forces, cartpole_domain().controls)
    assert [(a, b, str(act)) for a, b, act in steps] == [
        ("-89.94..0/neg", "-89.94..0/zero", "F:inc"),
        ("-89.94..0/zero", "-89.94..0/pos", "F:dec"),
    ]
    with pytest.raises(InputError, match="controls"):
        abstract_trace(space, trace, 0.02, forces[:1], cartpole_domain().controls)
    with pytest.raises(InputError, match="NaN"):
        abstract_trace(space, np.array([[0.0, math.nan], [0.0, 0.0]]), 0.02)
    assert ControlVariable("u", deadband=1.0).direction(0.5) == "std"


def test_simulated_episodes_abstract_into_consistent_transitions() -> None:
    sim = pytest.importorskip("sim.cartpole")
    rng = np.random.default_rng(5)
    pole, domain, model = sim.CartPole(), cartpole_domain(), cartpole_model()
    space, table = StateSpace.from_domain(domain, model), TransitionTable()
    traces = []
    for _ in range(3):
        forces = np.repeat(rng.uniform(-100, 100, 20), 15)
        traces.append((pole.rollout(forces)[:, 2:4], forces))
        space = space.discover_circular(traces[-1][0])
    assert space.space("theta").circular
    for trace, forces in traces:
        table.add_steps(abstract_trace(space, trace, domain.dt_s, forces[:, None], domain.controls))
    states = {s.name: s for s in space.states()}
    for src, dst in table.pairs():  # continuity: every variable stays or moves to a neighbour
        for qs, a, b in zip(space.spaces, states[src].values, states[dst].values, strict=True):
            assert a == b or b in qs.neighbours(a)
    planner = Planner()
    planner.add_facts(situation_facts(space, model, table))
    knowledge = planner.knowledge("0/zero")
    assert knowledge.rejected == () and len(table) > 10  # the physics rules accept every observation
    assert set(table.pairs()) <= set(knowledge.edges)


def test_landmarks_can_be_added_later() -> None:
    space = cartpole_space()
    finer = space.with_landmark("theta", RAD(45.0))
    assert _theta_labels(finer)[4:8] == ["0", "0..45", "45", "45..93.53"]
    assert len(finer.states()) == 30
    assert finer.locate([0.5, 0.0]).name == "0..45/zero"
    assert finer.with_landmark("theta", RAD(45.0)) == finer
    planner = Planner()
    planner.add_facts(situation_facts(finer, cartpole_model(), TransitionTable()))
    assert "45/zero" in planner.states()
    with pytest.raises(InputError, match="outside"):
        space.space("theta").with_landmark(4.0)


def test_facts_describe_space_and_regions() -> None:
    text = cartpole_space().to_facts(cartpole_model())
    lines = text.splitlines()
    assert lines == sorted(lines, key=lambda s: s.split("(")[0]) and 'circular("theta").' in lines
    assert 'inside(2,"theta","-180").' in lines and 'inside(1,"theta","0").' in lines
    assert 'inside(1,"theta","93.53").' not in lines and 'inside(2,"theta","93.53").' in lines
    assert 'sign("theta_dot","neg",neg).' in lines and 'deriv("theta","theta_dot").' in lines
    assert sum(line.startswith("state(") for line in lines) == 24


def test_domain_is_validated() -> None:
    with pytest.raises(InputError, match="unknown variables"):
        Domain((Variable("x"),), initial={"y": 0.0})
    with pytest.raises(InputError, match="below"):
        Variable("x", low=1.0, high=0.0)
    with pytest.raises(InputError, match="unobserved"):
        Domain((Variable("x"),), derivatives=(("y", "x"),))
    assert cartpole_domain().velocities() == ("theta_dot",)


def test_scalar_locate_equals_the_vectorised_one():
    """QuantitySpace.locate (pure Python, per step) and locate_index (numpy, per trace) agree."""
    import math as _math

    import numpy as _np

    from qreason.quantity import QuantitySpace

    rng = _np.random.default_rng(0)
    spaces = [
        QuantitySpace("theta", "rad", (-_math.pi, -1.5, 0.0, 1.6, _math.pi), -_math.pi, _math.pi, True, False, 0.035),
        QuantitySpace("theta_dot", "rad/s", (0.0,), velocity=True, band=0.3),
        QuantitySpace("x", "m", (-1.0, 0.0, 0.5, 1.0), -1.0, 1.0, False, False, 0.05),
    ]
    for qs in spaces:
        xs = _np.concatenate([rng.uniform(-8, 8, 3000), _np.asarray(qs.landmarks) + 0.0, _np.asarray(qs.landmarks)
                              + qs.band, _np.asarray(qs.landmarks) - qs.band])
        vec = qs.locate_index(xs)
        assert [qs.values().index(qs.locate(float(x))) for x in xs] == vec.tolist()
