"""Plans in control terms (qreason.phrasing) and explain's JSON form."""

from __future__ import annotations

import json

from qreason.cli import main
from qreason.phrasing import action_words, legend, phases
from qreason.plans import Plan, PlanStep
from qreason.records import ExecutionSettings
from qreason.statespace import StateSpace
from tests.domains import cartpole_domain, cartpole_model


def _plan(*parts: str) -> Plan:
    """``_plan("a", "F:dec", "b", "F:inc", "c")``."""
    states, actions = parts[::2], parts[1::2]
    return Plan(tuple(PlanStep(a, b, act) for a, b, act in zip(states[:-1], states[1:], actions, strict=True)))


def test_actions_are_said_as_control_values():
    domain = cartpole_domain()
    bang = ExecutionSettings()
    assert action_words("F:inc", domain, bang) == "F = +100 N (its maximum)"
    assert action_words("F:dec", domain, bang) == "F = -100 N (its minimum)"
    assert action_words("F:std", domain, bang) == "F kept as it is"
    ramp = ExecutionSettings(rate_per_step=10.0)
    assert action_words("F:dec", domain, ramp) == "F falling by 10 N a step towards -100 N"


def test_a_swing_up_plan_reads_as_phases_golden():
    domain = cartpole_domain()
    space = StateSpace.from_domain(domain, cartpole_model(-90, 90), circular=["theta"]).with_landmark(
        "theta", -2.8937)  # -165.8 deg
    plan = _plan("-180/zero", "F:dec", "-180/pos", "F:dec", "-180..-165.8/pos", "F:dec", "-165.8/pos", "F:dec",
                 "-165.8..-90/pos", "F:inc", "-165.8..-90/zero", "F:inc", "-165.8..-90/neg", "F:inc", "-165.8/neg",
                 "F:dec", "0/neg", "F:inc", "0/zero")
    got = [p.text() for p in phases(plan, space, domain, ExecutionSettings(), goal="0/zero")]
    assert got == [
        "F = -100 N (its minimum) until theta passes -165.8 deg",
        "F = +100 N (its maximum) until theta reaches -165.8 deg",
        "F = -100 N (its minimum) until theta reaches 0 deg",
        "F = +100 N (its maximum) until theta_dot comes to 0 (the goal)",
    ]
    first = phases(plan, space, domain, ExecutionSettings())[0]
    assert first.states == ("-180/pos", "-180..-165.8/pos", "-165.8/pos", "-165.8..-90/pos")
    text = "\n".join(legend(space, domain, ExecutionSettings()))
    assert "theta in deg, theta_dot in deg/s" in text and "F:inc means F = +100 N" in text


def test_explain_json_has_the_documented_keys(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["train", "--episodes", "5", "--seed", "0", "--out", str(out), "--no-progress"]) == 0
    capsys.readouterr()
    assert main(["explain", str(out), "--format", "json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert set(doc) == {"model", "goal", "episode", "plan", "phases", "chosen", "returns", "landmarks",
                        "holding", "explored", "transferred", "legend"}
    assert doc["holding"] == []  # one chain: no regulator, no wall
    assert doc["explored"] == []  # seed 0 is not trapped
    assert doc["goal"] == "0/zero" and doc["plan"]["states"][-1] == "0/zero"
    assert doc["phases"] and all(set(p) == {"action", "controls", "until", "states", "assumed"} for p in doc["phases"])
    assert doc["phases"][-1]["states"][-1] == "0/zero" and "(the goal)" in doc["phases"][-1]["until"]
    assert {r["from"] for r in doc["returns"]} and all(r["plan"] is None or r["plan"]["states"][-1] == "0/zero"
                                                       for r in doc["returns"])
