"""The qualitative model: comparing two models (what a transfer reports)."""

from __future__ import annotations

import math

from qreason.model import Constraint, QualitativeModel, Region, VariableInfo, model_changes

PLUS = (Constraint("theta_ddot", "F", 1),)
VARIABLES = {"theta": VariableInfo("rad", 2 * math.pi)}


def _cartpole(lo_deg: float, hi_deg: float, order: int = 1) -> QualitativeModel:
    lo, hi = math.radians(lo_deg), math.radians(hi_deg)
    regions = [Region({"theta": (lo, hi)}, PLUS), Region({"theta": (hi, lo)}, (Constraint("theta_ddot", "F", -1),))]
    return QualitativeModel(regions[::order], VARIABLES, ["theta"])


def test_same_model_within_the_tolerance_in_any_order():
    tol = math.radians(5)
    assert model_changes(_cartpole(-90, 90), _cartpole(-86, 94), tol) == []
    assert model_changes(_cartpole(-90, 90), _cartpole(-90, 90, order=-1), tol) == []


def test_a_boundary_beyond_the_tolerance_is_named():
    changes = model_changes(_cartpole(-90, 90), _cartpole(-75, 90), math.radians(5))
    assert len(changes) == 2  # both regions' conditions moved
    assert "-90.00 deg <= theta < 90.00 deg -> -75.00 deg <= theta < 90.00 deg" in changes[0]


def test_circular_bounds_are_compared_the_short_way_round():
    a = QualitativeModel([Region({"theta": (math.radians(179), math.radians(-10))}, PLUS)], VARIABLES, ["theta"])
    b = QualitativeModel([Region({"theta": (math.radians(-179), math.radians(-10))}, PLUS)], VARIABLES, ["theta"])
    assert model_changes(a, b, math.radians(5)) == []  # 179 deg and -179 deg are 2 deg apart
    assert model_changes(a, b, math.radians(1))


def test_structural_changes_are_regions_gone_and_new():
    one = QualitativeModel([Region({}, PLUS)], VARIABLES, [])
    changes = model_changes(_cartpole(-90, 90), one, math.radians(5))
    assert any(c.startswith("region gone") for c in changes)
    assert any(c.startswith("new region: if always: theta_ddot = Q+(F)") for c in changes)
    assert any(c.startswith("conditional variables") for c in changes)


def test_bounds_at_minus_and_plus_pi_are_the_same_bound():
    a = QualitativeModel([Region({"theta": (-math.pi, 0.0)}, PLUS)], VARIABLES, ["theta"])
    b = QualitativeModel([Region({"theta": (math.pi, 0.0)}, PLUS)], VARIABLES, ["theta"])
    assert model_changes(a, b, math.radians(1)) == []
