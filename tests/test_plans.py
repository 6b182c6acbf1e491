"""The plan choice: the reliable choice's failure rates, costs and choices (qreason.plans)."""

from __future__ import annotations

import numpy as np
import pytest

from qreason.errors import InputError
from qreason.plans import Plan, PlanStep, cheapest, choose_by, failure_rates, plan_cost
from qreason.records import ExecutionSettings


def _plan(*states: str) -> Plan:
    return Plan(tuple(PlanStep(a, b, "u:inc") for a, b in zip(states[:-1], states[1:], strict=True)))


DIRECT = _plan("s", "g")  # one step, straight up from a slow swing: it keeps turning short
ROUND = _plan("s", "r", "q", "g")  # three steps the other way round, seen working
OTHER = _plan("s", "p", "g")


def test_failure_rates_count_failures_against_every_try():
    rates = failure_rates({("s", "g"): 4, ("r", "q"): 1, ("q", "g"): 0}, {("r", "q"): 9, ("s", "r"): 3})
    assert rates == {("s", "g"): 4 / 5, ("r", "q"): 1 / 11}  # a pair that never failed has no rate


def test_a_plan_costs_its_steps_plus_its_failures():
    rates = {("s", "g"): 0.8}
    assert plan_cost(DIRECT, rates, 6.0) == pytest.approx(1 + 6 * 0.8)
    assert plan_cost(ROUND, rates, 6.0) == 3.0
    assert plan_cost(DIRECT, rates, 0.0) == 1.0  # no cost for a failure: the shortest


def test_the_cheapest_plans_avoid_a_step_that_keeps_failing_and_are_the_shortest_without_evidence():
    plans = [DIRECT, OTHER, ROUND]
    assert cheapest(plans, {}, 6.0) == [DIRECT]
    assert cheapest(plans, {("s", "g"): 0.8}, 6.0) == [OTHER]
    assert cheapest(plans, {("s", "g"): 0.8, ("p", "g"): 0.5}, 6.0) == [ROUND]
    assert cheapest(plans, {("s", "g"): 0.1}, 6.0) == [DIRECT]  # one failure in ten tries: still worth it
    assert cheapest([OTHER, _plan("s", "t", "g")], {}, 6.0) == [OTHER, _plan("s", "t", "g")]  # ties kept


def test_the_reliable_choice_draws_among_the_cheapest_with_the_episode_generator():
    settings = ExecutionSettings(plan_choice="reliable")
    choose = choose_by(settings, failed={("s", "g"): 3}, seen={("s", "g"): 0})
    twins = [OTHER, _plan("s", "t", "g")]
    draws = {choose([DIRECT, *twins, ROUND], np.random.default_rng(k)).states for k in range(40)}
    assert draws == {p.states for p in twins}
    assert choose_by(settings)([DIRECT, OTHER], np.random.default_rng(0)) is DIRECT  # no evidence: shortest
    shortest = choose_by(ExecutionSettings(plan_choice="shortest"), failed={("s", "g"): 3})
    assert shortest([DIRECT, OTHER], np.random.default_rng(0)) is DIRECT  # evidence only for the reliable one


@pytest.mark.parametrize("bad", [-1.0, float("nan"), float("inf"), "6", True])
def test_a_bad_failure_cost_is_refused(bad):
    with pytest.raises(InputError, match="failure_cost_steps"):
        ExecutionSettings(plan_choice="reliable", failure_cost_steps=bad)
    with pytest.raises(InputError, match="plan choice must be one of shortest, uniform, reliable"):
        ExecutionSettings(plan_choice="fastest")


@pytest.mark.parametrize(("flag", "expected"), [([], "reliable"), (["--plan-choice", "shortest"], "shortest")])
def test_the_command_lines_plan_choice_wins_over_the_descriptions(tmp_path, flag, expected):
    """Pendulum-v1's description chooses reliably; `--plan-choice shortest`, the default's own value, still wins."""
    import json

    from qreason.cli import main

    out = tmp_path / "run"
    assert main(["train", "--domain", "pendulum", "--episodes", "3", "--no-progress", "--out", str(out), *flag]) == 0
    settings = json.loads((out / "summary.json").read_text())["settings"]
    assert settings["execution"]["plan_choice"] == expected


def test_the_deterministic_choice_is_the_first_the_random_one_could_draw():
    rng = np.random.default_rng(0)
    for choice, failed, first in (("shortest", {}, OTHER), ("uniform", {}, OTHER),
                                  ("reliable", {("s", "p"): 5}, DIRECT)):
        pick = choose_by(ExecutionSettings(plan_choice=choice), failed=failed, deterministic=True)
        assert pick([OTHER, DIRECT, ROUND], rng) is first
