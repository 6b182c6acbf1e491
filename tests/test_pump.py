"""The pump's search over its swings' turning points (qreason.pump): against brute force on the true
dynamics of a weak push, against the single early turn where one back-swing is enough, the swing
turned once per swing in an episode, the setting's checks, and the 20 kg cart end to end."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest

from qreason.acceleration import AccelerationField
from qreason.errors import InputError
from qreason.executor import Chain, ControlTranslation, Executor, StepGoal
from qreason.priority import time_to_position
from qreason.pump import PumpSearch
from qreason.records import ExecutionSettings
from qreason.statespace import StateSpace
from qreason.swingway import SwingWay

BINS = 36
BOTTOM = math.pi - 1e-9  # at rest hanging, just on the positive side of the wrap


def _field(push: float) -> AccelerationField:
    """15 sin(theta) + push cos(theta) u, |u| <= 1, on 10 deg bins: a cart's push on its pole."""
    width = 2 * math.pi / BINS
    centres = [-math.pi + (k + 0.5) * width for k in range(BINS)]
    return AccelerationField(-math.pi, width, tuple(15 * math.sin(c) for c in centres),
                             tuple(push * math.cos(c) for c in centres), (100,) * BINS, -1.0, 1.0, 2 * math.pi)


def _search(push: float) -> PumpSearch:
    fine = _field(push).refined(5)

    def arrive(x: float, v: float, d: int, within: float) -> float:
        return time_to_position(fine, x, v, ((0.0 - x) * d) % (2 * math.pi), d, 100.0, min(within, 20.0))

    return PumpSearch(fine, 0.0, arrive, 100.0, 20.0)


def _brute_force(push: float, switches: int, step_s: float = 0.04, dt: float = 0.002, horizon_s: float = 5.0) -> float:
    """The soonest upright crossing on the true dynamics over every bang-bang force that starts +1
    at the bottom and switches ``switches`` times at multiples of ``step_s`` (semi-implicit Euler)."""
    taus = np.arange(0.0, 3.0, step_s)
    grids = [g.ravel() for g in np.meshgrid(*([taus] * switches), indexing="ij")]
    keep = np.ones(grids[0].shape, dtype=bool)
    for a, b in zip(grids[:-1], grids[1:], strict=True):
        keep &= a < b
    grids = [g[keep] for g in grids]
    theta, omega = np.full(grids[0].shape, BOTTOM), np.zeros(grids[0].shape)
    best, t = np.full(grids[0].shape, np.inf), 0.0
    while t < horizon_s:
        u = np.where(sum((t >= g).astype(int) for g in grids) % 2 == 0, 1.0, -1.0)
        omega += (15 * np.sin(theta) + u * push * np.abs(np.cos(theta))) * dt
        before, theta = theta, (theta + omega * dt + math.pi) % (2 * math.pi) - math.pi
        t += dt
        crossed = (np.abs(theta) < 1.0) & (before * theta <= 0.0) & ~np.isfinite(best)
        best[crossed] = t
    return float(best.min())


def test_a_weak_push_is_pumped_twice_as_fast_as_brute_force_finds():
    """With a push of 6 against gravity's 15 no pump of one turn reaches upright (brute force agrees);
    turned twice, the search's soonest arrival is within 2% of brute force over both switch times."""
    search = _search(6.0)
    assert search.value(BOTTOM, +1, swings=2) == math.inf
    assert _brute_force(6.0, 1, step_s=0.02) == math.inf
    soonest = search.value(BOTTOM, +1)
    assert math.isfinite(soonest) and soonest == search.value(BOTTOM, +1, swings=3)
    assert soonest == pytest.approx(_brute_force(6.0, 2), rel=0.02)


def test_where_one_back_swing_is_enough_the_search_is_no_later_than_the_single_turn():
    """A strong push (15): the single early turn and the search agree within a bin's walk, and the
    search is never later (it tries the single pump's turns and more)."""
    field = _field(15.0)
    executor = Executor([Chain("theta", "theta_dot", "theta_ddot", 2 * math.pi)], {"u": ControlTranslation(-1.0, 1.0)},
                        {"theta": field}, {"theta_dot": 100.0}, 20.0)
    from qreason.domains import get_task

    space = StateSpace.from_domain(get_task("pendulum").domain, circular=["theta"])
    goal = StepGoal(positions={"theta": (0.0, 0)}, velocities={"theta_dot": 0.0})
    single, search = (SwingWay(space, executor, goal, mode=mode) for mode in ("single", "search"))
    for start_deg in (160.0, 170.0, -165.0):
        at = {"theta": math.radians(start_deg), "theta_dot": 0.0}
        for d in (1, -1):
            one, many = single.pump_time(at, "theta", d), search.pump_time(at, "theta", d)
            assert math.isfinite(one) and many <= one + 0.02
            assert many == pytest.approx(one, rel=0.05)
    with pytest.raises(ValueError, match="pump must be one of single, search"):
        SwingWay(space, executor, goal, mode="soonest")


def test_a_swing_turned_may_be_turned_again_once_it_swings_back():
    """The search turns a swing where that arrives soonest; the next swing may be turned once it moves
    the other way (a pump turns each of its swings), not before."""
    field = _field(6.0)
    executor = Executor([Chain("theta", "theta_dot", "theta_ddot", 2 * math.pi)], {"u": ControlTranslation(-1.0, 1.0)},
                        {"theta": field}, {"theta_dot": 100.0}, 20.0)
    from qreason.domains import get_task

    space = StateSpace.from_domain(get_task("pendulum").domain, circular=["theta"])
    way = SwingWay(space, executor, StepGoal(positions={"theta": (0.0, 0)}, velocities={"theta_dot": 0.0}),
                   mode="search")
    pair = ("-180..0/pos", "0/zero")  # a step that travels the positive way
    assert way.step(pair).positions["theta"][1] == +1
    pump = way._pump("theta")
    turned = None
    for t, x, w in pump._pushed(-math.pi + 1e-9, 0.0, +1):  # the first swing, pushed on
        if w > 0.0 and way.turns(pair, {"theta": x, "theta_dot": w}):
            turned = (t, x, w)
            break
    assert turned is not None and 0.0 < turned[0] < 1.0  # turned early in the first swing
    assert not way.swung_back({"theta": turned[1], "theta_dot": 0.3})  # still the same swing
    assert way.swung_back({"theta": turned[1], "theta_dot": -0.3})  # it swings back: a new swing
    assert not way.swung_back({"theta": turned[1], "theta_dot": -0.3})  # ... counted once


def test_the_pump_setting_is_checked_and_reaches_the_run(tmp_path):
    from qreason.cli import main

    with pytest.raises(InputError, match="pump must be one of single, search"):
        ExecutionSettings(pump="soonest")
    assert ExecutionSettings().pump == "single"
    out = tmp_path / "search"
    assert main(["train", "--episodes", "4", "--seed", "0", "--swing-by-field", "--pump", "search", "--plant",
                 "cart_mass_kg=20", "--out", str(out), "--no-progress"]) == 0
    assert json.loads((out / "summary.json").read_text())["settings"]["execution"]["pump"] == "search"
    with pytest.raises(SystemExit) as bad:
        main(["train", "--pump", "soonest", "--out", str(tmp_path / "bad"), "--no-progress"])
    assert bad.value.code == 2 and not (tmp_path / "bad").exists()
    # a description's pump, and the command line's over it (its default's value too)
    from pathlib import Path

    import qreason.domains

    text = (Path(qreason.domains.__file__).parent / "pendulum.toml").read_text(encoding="utf-8")
    assert text.count("swing_by_field = true") == 1
    described = tmp_path / "pendulum-search.toml"
    described.write_text(text.replace("swing_by_field = true", 'swing_by_field = true\npump = "search"'),
                         encoding="utf-8")
    for flags, expected in (([], "search"), (["--pump", "single"], "single")):
        out = tmp_path / f"described-{expected}"
        assert main(["train", "--domain", str(described), "--trust", "--episodes", "3", "--out", str(out),
                     "--no-progress", *flags]) == 0
        assert json.loads((out / "summary.json").read_text())["settings"]["execution"]["pump"] == expected


def test_the_20_kg_cart_pumps_as_the_optimal_control_does():
    """On the 20 kg cart (bound -2.533) the single early turn settles at about -2.90; the search's
    first back-swing is short and the late episodes come within 0.1 of the bound."""
    from qreason.domains import get_task
    from qreason.learner import Learner, LearnerSettings

    late = {}
    for mode in ("single", "search"):
        settings = LearnerSettings(seed=100)
        settings = dataclasses.replace(settings, execution=dataclasses.replace(
            settings.execution, swing_by_field=True, pump=mode))
        learner = Learner(get_task("cartpole", {"cart_mass_kg": 20.0}), settings)
        rewards = [learner.run_episode().reward for _ in range(24)]
        late[mode] = sum(rewards[16:]) / 8
    assert late["search"] > -2.64 and late["search"] > late["single"] + 0.2


def test_the_grid_and_the_walks_agree_both_ways_round():
    """The field is mirror-symmetric (15 sin(theta), push 6 cos(theta)): the soonest arrival from rest
    at x pushed +1 is the one from -x pushed -1, on the grid and in the walks; and a swing's stop,
    walked one at a time, is where the grid's vectorised walk puts it (a walk that lands a rounding
    error short of a bin edge must not lose a step there)."""
    search = _search(6.0)
    for deg in (0.0, 30.0, 95.0, 147.0, 170.0, 179.0):
        x = math.radians(deg)
        for k in (2, 3, 4):
            a, b = search.value(x, +1, k), search.value(-x, -1, k)
            assert a == pytest.approx(b, abs=1e-9) or a == b == math.inf
    rng = np.random.default_rng(0)
    xs, ws = rng.uniform(-math.pi, math.pi, 400), rng.uniform(0.0, 6.0, 400)
    for d in (1, -1):
        grid_t, grid_x = search._stops(xs, ws, d)
        for x, w, gt, gx in zip(xs, ws, grid_t, grid_x, strict=True):
            one = search.stop(float(x), float(w), d)
            if one is None:
                assert not math.isfinite(gt)
            else:
                assert gt == pytest.approx(one[0], abs=1e-9)
                assert math.cos(gx - one[1]) == pytest.approx(1.0, abs=1e-12)
    with_cap = PumpSearch(search.field, 0.0, search.arrive, 100.0, 1.6)  # no pump arrives within 1.6 s
    assert with_cap.value(BOTTOM, +1) == math.inf and with_cap.soonest(BOTTOM, 0.0, +1) == math.inf
