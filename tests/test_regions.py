"""Operating regions: the tree, merging and wrapping, the model files, and the cart-pole floors."""

from __future__ import annotations

import importlib.util
import math
import re
import sys
from pathlib import Path

import clingo
import numpy as np
import pytest

from qreason.boxes import conditions as _conditions
from qreason.boxes import merge as _merge
from qreason.errors import InputError
from qreason.model import QualitativeModel
from qreason.regions import TreeOptions, induce, induce_full, label_names, make_settings
from qreason.samples import Samples

_BENCH = Path(__file__).resolve().parents[1] / "examples" / "bench_induction.py"


def _bench():
    spec = importlib.util.spec_from_file_location("bench_induction", _BENCH)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look their module up there
    spec.loader.exec_module(module)
    return module


def _saddle(seed: int, n: int = 100) -> Samples:
    rng = np.random.default_rng(seed)
    xy = rng.uniform(-1, 1, (n, 2))
    return Samples({"x": xy[:, 0], "y": xy[:, 1], "f": xy[:, 0] ** 2 - xy[:, 1] ** 2})


@pytest.mark.parametrize("seed", range(5))
def test_saddle_gives_exactly_the_four_quadrants(seed):
    model = induce(_saddle(seed), x=["x", "y"], y=["f"], c=["x", "y"], rng=np.random.default_rng(seed))
    names = label_names([r.constraints for r in model.regions])
    assert sorted(names) == sorted(["Q(+x,-y)", "Q(-x,+y)", "Q(+x,+y)", "Q(-x,-y)"])
    for px, py in ((0.5, 0.5), (-0.5, 0.5), (0.5, -0.5), (-0.5, -0.5)):
        region = model.region_of({"x": px, "y": py})
        assert region.constraint_sign("f", "x") == np.sign(px)
        assert region.constraint_sign("f", "y") == -np.sign(py)
    assert model.relevant == ["x", "y"]


def _pendulum_like(shift_rad: float, n: int = 2000, noise: float = 0.0, seed: int = 0) -> Samples:
    """y = sin(theta) + F cos(theta - shift): Q+(F) on the half circle centred on ``shift``."""
    rng = np.random.default_rng(seed)
    theta = rng.uniform(-math.pi, math.pi, n)
    force = rng.uniform(-1, 1, n)
    speed = rng.normal(size=n)  # plays no role
    y = np.sin(theta) + force * np.cos(theta - shift_rad) + 0.1 * speed + noise * rng.normal(size=n)
    return Samples({"F": force, "theta": theta, "w": speed, "y": y})


def _bounds_deg(model: QualitativeModel, sign: int) -> tuple[float, float]:
    region = next(r for r in model.regions if r.constraint_sign("y", "F") == sign)
    low, high = region.conditions["theta"]
    return math.degrees(low), math.degrees(high)


def test_two_regions_wrap_across_180_deg_and_the_irrelevant_variable_is_dropped():
    model = induce(_pendulum_like(0.0), ["F"], ["y"], ["theta", "w"], circular=["theta"])
    assert len(model.regions) == 2 and model.relevant == ["theta"]
    low, high = _bounds_deg(model, -1)
    assert low > high  # Q- wraps across +-180 deg
    assert abs(low - 90) < 3 and abs(high + 90) < 3
    assert model.region_of({"theta": math.pi, "w": 0.0}).constraint_sign("y", "F") == -1
    assert model.region_of({"theta": -3.1, "w": 0.0}).constraint_sign("y", "F") == -1
    assert model.region_of({"theta": 0.0, "w": 5.0}).constraint_sign("y", "F") == 1


def test_the_q_plus_region_wraps_when_it_straddles_the_cut():
    model = induce(_pendulum_like(2.5), ["F"], ["y"], ["theta", "w"], circular={"theta": 2 * math.pi})
    assert len(model.regions) == 2
    low, high = _bounds_deg(model, +1)
    assert low > high
    assert abs(low - math.degrees(2.5 - math.pi / 2)) < 3
    assert abs(high - math.degrees(2.5 + math.pi / 2 - 2 * math.pi)) < 3


def test_merging_joins_faces_wraps_and_drops_full_ranges():
    pi, inf = math.pi, math.inf
    periods = [2 * pi, None]
    boxes = [([[-pi, -1.5], [-inf, inf]], 0), ([[-1.5, 1.5], [-inf, 0.0]], 1),
             ([[-1.5, 1.5], [0.0, inf]], 1), ([[1.5, pi], [-inf, inf]], 0)]
    merged = _merge(boxes, periods)
    assert len(merged) == 2
    conds = {cls: _conditions(box, ["theta", "w"], periods) for box, cls in merged}
    assert conds[1] == {"theta": (-1.5, 1.5)}  # the split on w had no reason to stay
    assert conds[0] == {"theta": (1.5, -1.5)}  # wraps: low > high
    whole = _merge([(b, 0) for b, _ in boxes], periods)
    assert len(whole) == 1 and _conditions(whole[0][0], ["theta", "w"], periods) == {}
    ell = [([[0.0, 1.0], [0.0, 1.0]], 0), ([[1.0, 2.0], [0.0, 1.0]], 0), ([[0.0, 1.0], [1.0, 2.0]], 0)]
    assert len(_merge(ell, [None, None])) == 2  # an L is not a box


def test_without_circular_the_bottom_is_two_regions():
    model = induce(_pendulum_like(0.0), ["F"], ["y"], ["theta", "w"])
    assert len(model.regions) == 3


def test_pruning_stops_noise_from_making_regions():
    noisy = _pendulum_like(0.0, noise=0.3, seed=3)
    pruned = induce(noisy, ["F"], ["y"], ["theta", "w"], circular=["theta"])
    assert len(pruned.regions) == 2 and pruned.relevant == ["theta"]
    unpruned = induce(noisy, ["F"], ["y"], ["theta", "w"], circular=["theta"],
                      tree=TreeOptions(ccp_alpha=0.0, min_samples_leaf=0.0))
    assert len(unpruned.regions) > 2


def test_model_text_json_and_facts():
    model = induce(_pendulum_like(0.0), ["F"], ["y"], ["theta", "w"], circular=["theta"])
    text = model.to_text()
    assert re.search(r"^if -?\d+\.\d\d deg <= theta < -?\d+\.\d\d deg: y = Q\+\(F\)$", text, re.M)
    assert re.search(r"^if \(theta >= -?\d+\.\d\d deg or theta < -?\d+\.\d\d deg\): y = Q-\(F\)$", text, re.M)
    assert "increasing F will increase y" in text
    back = QualitativeModel.from_dict(model.to_dict())
    assert back.to_dict() == model.to_dict() and back.to_text() == text
    ctl = clingo.Control()
    ctl.add("base", [], model.to_facts())
    ctl.ground([("base", [])])
    atoms = {str(a.symbol) for a in ctl.symbolic_atoms}
    assert {"region(1)", "region(2)", 'constraint(1,"y","F",pos)', 'constraint(2,"y","F",neg)'} <= atoms


def test_refine_is_one_call_and_equals_inducing_on_everything():
    first = _pendulum_like(0.0, n=300, seed=1)
    more = _pendulum_like(0.0, n=1500, seed=2)
    settings = make_settings(["F"], ["y"], ["theta", "w"], ["theta"])
    refined = induce_full(first, settings).refine(more)
    direct = induce_full(first.concat(more), settings)
    assert len(refined.samples) == 1800
    assert refined.model.to_dict() == direct.model.to_dict()


def test_extend_labels_only_the_new_samples_and_finds_the_same_regions():
    first = _pendulum_like(0.0, n=1500, seed=1)
    more = _pendulum_like(0.0, n=300, seed=2)
    settings = make_settings(["F"], ["y"], ["theta", "w"], ["theta"])
    base = induce_full(first, settings)
    extended = base.extend(more)
    direct = induce_full(first.concat(more), settings)
    assert len(extended.samples) == len(extended.labels) == 1800
    np.testing.assert_array_equal(extended.labels[:1500] >= 0, base.labels >= 0)  # old labels kept
    assert np.mean(extended.labels[1500:] == direct.labels[1500:]) > 0.99  # new ones as from scratch
    ext, ref = extended.model, direct.model
    assert [r.constraints for r in ext.regions] == [r.constraints for r in ref.regions]
    for a, b in zip(ext.regions, ref.regions, strict=True):
        for name, bounds in a.conditions.items():
            assert np.allclose(bounds, b.conditions[name], atol=math.radians(2))
    assert base.extend(Samples({k: v[:0] for k, v in more.columns.items()})) is base


def test_copies_of_samples_held_are_no_new_evidence():
    """A path repeated exactly (a remembered plan on a deterministic plant) adds its samples once: a
    stretch of it whose samples say the wrong sign gains no weight from the repeats, and no region."""
    settings = make_settings(["F"], ["y"], ["theta", "w"], ["theta"])
    base = induce_full(_pendulum_like(0.0, n=1500, seed=1), settings)
    rng = np.random.default_rng(4)
    theta = rng.uniform(2.6, 2.8, 40)  # in the Q- half circle, the sign flipped: y rises with F
    force = np.tile([-1.0, 1.0], 20) + rng.normal(0, 0.05, 40)
    speed = rng.normal(size=40)
    path = Samples({"F": force, "theta": theta, "w": speed, "y": np.sin(theta) + force + 0.1 * speed})
    once = base.extend(path)
    repeated = once
    for _ in range(40):
        repeated = repeated.extend(path)
    assert len(repeated.samples) == len(once.samples) == 1540
    assert [r.constraints for r in repeated.model.regions] == [r.constraints for r in base.model.regions]
    # induced from scratch, the copies are left out too: the same samples as the chain of extends
    assert len(induce_full(_pendulum_like(0.0, n=1500, seed=1).concat(path).concat(path), settings).samples) == 1540
    # a copy within the new samples counts once too; the rows that are new are kept in their order
    fresh = _pendulum_like(0.0, n=50, seed=5)
    mixed = Samples({k: np.concatenate([path[k][:10], fresh[k], fresh[k][:5]]) for k in path.names})
    grown = repeated.extend(mixed)
    assert len(grown.samples) == 1590
    np.testing.assert_array_equal(grown.samples["theta"][1540:], fresh["theta"])


def test_extend_keeps_the_regions_when_new_labels_agree():
    first = _pendulum_like(0.0, n=1500, seed=1)
    settings = make_settings(["F"], ["y"], ["theta", "w"], ["theta"])
    base = induce_full(first, settings)
    agreeing = base.extend(_pendulum_like(0.0, n=300, seed=2), agreement=0.95)
    assert agreeing.model is base.model  # nothing to refine: the same regions, no tree fitted
    assert len(agreeing.samples) == 1800
    # samples of a plant whose sign flips everywhere disagree: the regions are learned again
    flipped = _pendulum_like(0.0, n=1500, seed=3)
    flipped = Samples({**flipped.columns, "y": -flipped["y"]})
    changed = base.extend(flipped, agreement=0.95)
    assert changed.model is not base.model


def test_agreement_checks_a_model_against_samples_it_was_not_learned_from():
    settings = make_settings(["F"], ["y"], ["theta", "w"], ["theta"])
    base = induce_full(_pendulum_like(0.0, n=1500, seed=1), settings)
    other = induce_full(_pendulum_like(0.0, n=1500, seed=4), settings)
    assert other.agreement(base.model) > 0.95  # the same physics
    flipped = _pendulum_like(0.0, n=1500, seed=3)
    flipped = induce_full(Samples({**flipped.columns, "y": -flipped["y"]}), settings)
    assert flipped.agreement(base.model) < 0.05  # every sign the other way round
    kept = flipped.with_model(base.model)
    assert kept.model is base.model and kept.labels is flipped.labels
    relearned = kept.relearned(np.random.default_rng(0))
    assert relearned.model.to_text() == flipped.model.to_text()  # the labels' own regions again


def test_boundary_support_measures_the_gap_a_boundary_lies_in():
    settings = make_settings(["F"], ["y"], ["theta", "w"], ["theta"])
    dense = induce_full(_pendulum_like(0.0, n=3000, seed=1), settings)
    assert len(dense.boundary_support()) == 2
    assert all(name == "theta" and gap < math.radians(2) for name, _, gap in dense.boundary_support())
    samples = _pendulum_like(0.0, n=3000, seed=1)
    theta = samples["theta"]
    hole = (theta > math.radians(-150)) & (theta < math.radians(-30))  # nothing seen around -90 deg
    sparse = induce_full(samples.take(np.flatnonzero(~hole)), settings)
    support = {round(math.degrees(b)): gap for _, b, gap in sparse.boundary_support()}
    inside = [gap for b, gap in support.items() if -150 < b < -30]
    assert len(inside) == 1 and math.degrees(inside[0]) == pytest.approx(120, abs=2)  # the hole's width
    assert all(gap < math.radians(2) for b, gap in support.items() if not -150 < b < -30)


def test_bad_input():
    s = _pendulum_like(0.0, n=200)
    with pytest.raises(InputError, match="too few samples"):
        induce(s.take(np.arange(15)), ["F"], ["y"], ["theta"])
    with pytest.raises(InputError, match="unknown column 'G'"):
        induce(s, ["G"], ["y"], ["theta"])
    with pytest.raises(InputError, match="constant"):
        induce(Samples({**s.columns, "c": np.ones(200)}), ["F"], ["y"], ["c"])
    with pytest.raises(InputError, match="both dependent and an input"):
        induce(s, ["F"], ["y"], ["y"])
    with pytest.raises(InputError, match="at least one c"):
        induce(s, ["F"], ["y"], [])
    with pytest.raises(InputError, match="period"):
        induce(s, ["F"], ["y"], ["theta"], circular={"theta": -1.0})
    noise = Samples({"F": s["F"], "theta": s["theta"], "y": np.random.default_rng(0).normal(size=200)})
    with pytest.raises(InputError, match="significant"):
        induce(noise, ["F"], ["y"], ["theta"], pade=None, tree=None)


# -- the cart-pole, 20 seeds, with the benchmark's code ------------------------------------------
@pytest.fixture(scope="module")
def bench():
    return _bench()


@pytest.fixture(scope="module")
def evaluations(bench):
    seeds = range(20)
    return {episodes: bench.evaluate(episodes, seeds) for episodes in (3, 10, 30)}


def test_cartpole_9000_samples(evaluations):
    ev = evaluations[30]
    mean, _, worst = ev.summary()
    assert ev.wrong == 0 and ev.theta_dot_used == 0
    assert len(ev.errors_deg) == 40
    assert mean <= 1.2 and worst <= 4.0  # the floors
    assert mean <= 0.5 and worst <= 1.0  # what the quadratic tube reaches (0.06 / 0.18 measured)


def test_cartpole_3000_samples(evaluations):
    ev = evaluations[10]
    mean, _, worst = ev.summary()
    assert ev.wrong == 0
    assert mean <= 3.0 and worst <= 10.0
    assert mean <= 0.5 and worst <= 2.0  # measured 0.11 / 0.58


def test_cartpole_900_samples(evaluations):
    ev = evaluations[3]
    mean, median, worst = ev.summary()
    assert ev.wrong <= 3 and median <= 5.0
    assert ev.wrong == 0 and mean < 4.0 and median <= 1.0 and worst <= 8.0  # measured 0.64 / 0.32 / 3.6


def test_right_regions_rejects_a_model_using_theta_dot(bench):
    model = QualitativeModel.from_dict({
        "variables": {"theta": {"unit": "rad", "period": 2 * math.pi}},
        "regions": [
            {"conditions": {"theta": [-1.5, 1.5], "theta_dot": [None, 0.0]},
             "constraints": ["theta_ddot = Q+(F)"]},
            {"conditions": {"theta": [1.5, -1.5]}, "constraints": ["theta_ddot = Q-(F)"]},
        ],
        "relevant": ["theta", "theta_dot"],
    })
    assert not bench.right_regions(model) and bench.boundary_errors_deg(model) is None
    good = QualitativeModel.from_dict({**model.to_dict(), "relevant": ["theta"], "regions": [
        {"conditions": {"theta": [-1.5, 1.6]}, "constraints": ["theta_ddot = Q+(F)"]},
        {"conditions": {"theta": [1.6, -1.5]}, "constraints": ["theta_ddot = Q-(F)"]},
    ]})
    low_err, high_err = bench.boundary_errors_deg(good)
    assert math.isclose(low_err, abs(math.degrees(-1.5) + 90))
    assert math.isclose(high_err, math.degrees(1.6) - 90)
