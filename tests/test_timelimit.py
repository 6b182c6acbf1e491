"""``--time-limit``: solving is cancelled and grounding past the limit ends the command, in one line."""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

import pytest

from qreason.planner import Planner
from qreason.timelimit import TimeLimit, TimeLimitExceeded

GOLDEN = Path(__file__).parent / "golden"
START, GOAL = "-180/zero", "0/zero"


def test_solving_past_the_limit_is_cancelled_with_an_error():
    """A facts file with 2^40 extra models per plan: enumeration never ends; the limit stops it."""
    planner = Planner(facts=[GOLDEN / "fig3.lp"], time_limit=TimeLimit(0.5))
    planner.add_facts("{ q(1..40) }.")
    start = time.monotonic()
    with pytest.raises(TimeLimitExceeded, match="solving took longer than the time limit of 0.5 s"):
        planner.plans(START, GOAL, 6)
    assert time.monotonic() - start < 10


def test_the_same_query_within_the_limit_gives_the_plans_it_gives_without():
    limited = Planner(facts=[GOLDEN / "fig3.lp"], time_limit=TimeLimit(30.0)).plans(START, GOAL, 6)
    assert limited and limited == Planner(facts=[GOLDEN / "fig3.lp"]).plans(START, GOAL, 6)


def test_grounding_past_the_limit_calls_the_hard_stop_and_then_raises():
    """Grounding cannot be interrupted: the watchdog calls hard_stop when the limit passes (the CLI
    ends the process there); in a library without one, the error comes once grounding returns."""
    stopped: list[str] = []
    planner = Planner(facts=[GOLDEN / "fig3.lp"], time_limit=TimeLimit(0.05, stopped.append))
    planner.add_facts("big(1..3000000).")
    with pytest.raises(TimeLimitExceeded, match="grounding the rules and facts took longer"):
        planner.states()
    assert len(stopped) == 1 and "--time-limit" in stopped[0]


def test_a_rule_that_never_stops_grounding_ends_plan_in_one_line(tmp_path):
    loop = tmp_path / "loop.lp"
    loop.write_text("p(0). p(X+1) :- p(X).\n", encoding="utf-8")
    start = time.monotonic()
    done = subprocess.run([sys.executable, "-m", "qreason", "plan", "--facts", str(GOLDEN / "fig3.lp"),
                           "--facts", str(loop), "--from", START, "--to", GOAL, "--time-limit", "1"],
                          capture_output=True, text=True, timeout=60)
    assert time.monotonic() - start < 50
    assert done.returncode == 2
    err = done.stderr.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("qreason plan: error: grounding") and "--time-limit" in err[0], err


@pytest.mark.parametrize("value", ["0", "-1", "nan", "inf"])
def test_a_time_limit_that_is_not_a_positive_number_is_refused(value, capsys):
    from qreason.cli import main

    assert main(["plan", "--facts", str(GOLDEN / "fig3.lp"), "--from", START, "--to", GOAL,
                 "--time-limit", value]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "--time-limit must be a positive number" in err


def test_train_on_rules_that_never_stop_grounding_ends_in_one_line(tmp_path):
    import shutil

    from qreason.rules import shipped_rules_dir

    rules = tmp_path / "rules"
    shutil.copytree(shipped_rules_dir(), rules)
    (rules / "loop.lp").write_text("p(0). p(X+1) :- p(X).\n", encoding="utf-8")
    done = subprocess.run([sys.executable, "-m", "qreason", "train", "--rules", str(rules), "--episodes", "4",
                           "--time-limit", "1", "--out", str(tmp_path / "run"), "--no-progress"],
                          capture_output=True, text=True, timeout=120)
    err = done.stderr.strip().splitlines()
    assert done.returncode == 2 and len(err) == 1 and "--time-limit" in err[0], (done.returncode, err)
    assert not (tmp_path / "run" / "summary.json").exists()
