"""``qreason domains --check``: a description is validated and its plant stepped once, problems in one line."""

from __future__ import annotations

import pytest

from qreason.cli import main
from qreason.domains import shipped_path


def _write(tmp_path, text: str):
    path = tmp_path / "mine.toml"
    path.write_text(text, encoding="utf-8")
    return str(path)


@pytest.mark.parametrize("name", ["cartpole", "pendulum", "mountaincar"])
def test_the_shipped_domains_check(capsys, name):
    assert main(["domains", "--check", name]) == 0
    assert capsys.readouterr().out.startswith(f"ok: {name}: 2 variables")


CARTPOLE = shipped_path("cartpole").read_text(encoding="utf-8")


@pytest.mark.parametrize(("old", "new", "message"), [
    ("values = { theta = 0.0, theta_dot = 0.0 }", "values = { theta = 0.0, thta_dot = 0.0 }", "goal.values.thta_dot"),
    ("values = { theta = 0.0, theta_dot = 0.0 }", "values = { theta = 4.0, theta_dot = 0.0 }",
     "goal.values.theta: 4 lies outside the range"),
    ("values = { theta = 0.0, theta_dot = 0.0 }", "values = { theta = 0.0 }",
     "goal.hold_exit.theta_dot: theta_dot has no goal value (it is free)"),
    ('kind = "held"', 'kind = "reach"', "goal.hold_exit: unknown field; known: kind, region"),
    ('factory = "sim.plant:CartPolePlant"', 'factory = "sim.plant:CartPolePlant"\nkwargs = { full_state = true }',
     "observation has shape (4,), the description names 2 variables"),
    ('factory = "sim.plant:CartPolePlant"', 'factory = "sim.plant:NoSuchPlant"', "not a registered plant"),
])
def test_a_description_that_would_fail_later_fails_the_check(tmp_path, capsys, old, new, message):
    assert old in CARTPOLE
    assert main(["domains", "--check", _write(tmp_path, CARTPOLE.replace(old, new))]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and message in err and "Traceback" not in err


def test_a_trusted_description_naming_a_missing_factory_says_it_cannot_import(tmp_path, capsys):
    old, new = 'factory = "sim.plant:CartPolePlant"', 'factory = "sim.plant:NoSuchPlant"'
    path = _write(tmp_path, CARTPOLE.replace(old, new))
    assert main(["domains", "--check", path, "--trust"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "cannot import 'sim.plant:NoSuchPlant'" in err
