"""The domain registry: names and files, and plant keyword arguments passed on without the core knowing them."""

from __future__ import annotations

import math

import numpy as np
import pytest

from qreason.domains import get_task, parse_plant, shipped_domains, shipped_path
from qreason.errors import InputError


def test_shipped_names_and_files():
    assert {"cartpole", "pendulum"} <= set(shipped_domains())
    assert get_task(shipped_path("pendulum")).name == "pendulum"
    with pytest.raises(InputError, match="shipped domains: .*cartpole"):
        get_task("nope")


def test_parse_plant_reads_numbers_and_refuses_the_rest():
    assert parse_plant("pole_length_m=2.5, episode_steps=200") == {"pole_length_m": 2.5, "episode_steps": 200}
    assert isinstance(parse_plant("x=3")["x"], int) and isinstance(parse_plant("x=3.0")["x"], float)
    assert parse_plant(None) == {} and parse_plant("") == {}
    for bad in ("pole_length_m", "=2", "a b=1", "pole_length_m=long"):
        with pytest.raises(InputError, match="--plant"):
            parse_plant(bad)


def test_a_plant_argument_changes_the_plant_and_what_it_describes():
    plain = get_task("cartpole")
    weak = get_task("cartpole", {"force_limit_n": 50.0, "dt_s": 0.01, "episode_steps": 600,
                                 "max_speed_rad_s": 9.0})
    assert [(c.low, c.high) for c in weak.domain.controls] == [(-50.0, 50.0)]
    assert weak.domain.dt_s == 0.01 and weak.episode_steps == 600 and weak.speed_limits["theta_dot"] == 9.0
    assert [(c.low, c.high) for c in plain.domain.controls] == [(-100.0, 100.0)] and plain.episode_steps == 300
    rng = np.random.default_rng(0)
    pushed = weak.make_plant()
    pushed.reset(rng)
    theta_dot = [pushed.step(np.array([100.0]))[0][1] for _ in range(2)][-1]
    reference = plain.make_plant()
    reference.reset(rng)
    full = [reference.step(np.array([100.0]))[0][1] for _ in range(1)][-1]
    # the same 20 ms of a 100 N command: clipped to 50 N, two steps of 10 ms, about half the speed
    assert 0.4 < theta_dot / full < 0.6
    assert weak.render is not None and weak.render(np.array([math.pi, 0.0])).shape == (160, 240, 3)


def test_a_plant_that_refuses_its_arguments_gives_one_line():
    with pytest.raises(InputError, match=r"--plant: the cartpole plant refuses bogus=1 .*FIELD=VALUE"):
        get_task("cartpole", {"bogus": 1})
    with pytest.raises(InputError, match="pole_mass_kg"):
        get_task("cartpole", {"pole_mass_kg": -1.0})
    with pytest.raises(InputError, match="--plant: .*unexpected keyword argument 'pole_mass_kg'"):
        get_task("pendulum", {"pole_mass_kg": 2.0})


def test_a_description_of_another_factory_gets_its_kwargs_and_describe(tmp_path):
    factory = 'factory = "sim.plant:CartPolePlant"'
    text = shipped_path("cartpole").read_text(encoding="utf-8").replace(
        factory, factory + "\nkwargs = { force_limit_n = 20.0 }")
    path = tmp_path / "weak.toml"
    path.write_text(text, encoding="utf-8")
    task = get_task(str(path))
    assert [(c.low, c.high) for c in task.domain.controls] == [(-20.0, 20.0)]
    assert [(c.low, c.high) for c in get_task(str(path), {"force_limit_n": 30}).domain.controls] == [(-30.0, 30.0)]
    bad = tmp_path / "bad.toml"
    bad.write_text(text.replace("force_limit_n = 20.0", "force_limit = 20.0"), encoding="utf-8")
    with pytest.raises(InputError, match="plant.kwargs: the cartpole plant refuses force_limit=20.0"):
        get_task(str(bad))


class _Describing:
    """A plant whose describe() says whatever the test wants."""

    def __init__(self, spec: object = None, fail: bool = False) -> None:
        if fail:
            raise RuntimeError("the rig is not connected")
        self.spec = spec

    def describe(self) -> object:
        return self.spec

    def reset(self, rng: np.random.Generator) -> np.ndarray:
        return np.zeros(2)

    def step(self, controls: np.ndarray) -> tuple[np.ndarray, float]:
        return np.zeros(2), 0.0


@pytest.mark.parametrize(("kwargs", "message"), [
    ({"fail": True}, "building the cartpole plant .* failed: RuntimeError: the rig is not connected"),
    ({"spec": 5}, "describe\\(\\) must return a table"),
    ({"spec": {"dt_s": "fast"}}, "dt_s: expected a positive number"),
    ({"spec": {"dt_s": 0.02, "speed": 3}}, "gives 'speed'"),
    ({"spec": {"controls": {"F": 5}}}, "controls.F: expected \\(low, high\\)"),
    ({"spec": {"controls": {"F": (1.0, -1.0)}}}, "need low < high"),
    ({"spec": {"speed_limits": {"theta": 3.0}}}, "names as no control or velocity"),
    ({"spec": {"episode_steps": 2.7}}, "episode_steps must be a whole number"),
])
def test_a_plant_that_fails_or_describes_nonsense_gives_one_line(tmp_path, monkeypatch, kwargs, message):
    monkeypatch.setattr("sim.plant.Probe", _Describing, raising=False)
    text = shipped_path("cartpole").read_text(encoding="utf-8").replace(
        'factory = "sim.plant:CartPolePlant"', 'factory = "sim.plant:Probe"')
    path = tmp_path / "probe.toml"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(InputError, match=message) as err:
        get_task(str(path), kwargs, trust=True)
    assert "\n" not in str(err.value)


def test_an_older_checkpoint_is_refused_in_one_line():
    from qreason.learner import Learner

    with pytest.raises(InputError, match="older qreason"):
        Learner.from_state(get_task("cartpole"), {"settings": object(), "switches": []})
