"""``qreason plan``: formats, --limit, --draw, --rules, and the exit codes 0 / 2 / 3."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from qreason.cli import main
from qreason.facts import load_symbols
from qreason.planner import Planner
from qreason.rules import shipped_rules_dir

GOLDEN = Path(__file__).parents[1] / "golden"
FIG3 = ["--facts", str(GOLDEN / "fig3.lp")]
QUERY = ["--from", "-180/zero", "--to", "0/zero", "--depth", "12"]


def _run(capsys: pytest.CaptureFixture[str], *args: str) -> tuple[int, str, str]:
    code = main(["plan", *args])
    out, err = capsys.readouterr()
    return code, out, err


def test_text_one_plan_a_line_shortest_first(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, err = _run(capsys, *FIG3, *QUERY)
    plans = Planner(facts=[GOLDEN / "fig3.lp"]).plans("-180/zero", "0/zero", 12)
    assert code == 0 and out.splitlines() == [p.text() for p in plans]
    assert out.startswith("-180/zero -> -180..-89.94/zero -> ") and "~[F:dec]~> 0/zero" in out
    assert f"{len(plans)} plans" in err
    code, out, err = _run(capsys, *FIG3, *QUERY, "--limit", "2")
    assert out.splitlines() == [p.text() for p in plans[:2]] and "printed 2" in err


def test_json(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = _run(capsys, *FIG3, *QUERY, "--format", "json", "--limit", "1")
    doc = json.loads(out)
    assert code == 0 and (doc["init"], doc["goal"], doc["depth"]) == ("-180/zero", "0/zero", 12)
    assert doc["count"] > 1 and len(doc["plans"]) == 1
    plan = doc["plans"][0]
    assert len(plan["states"]) == len(plan["actions"]) + 1 == len(plan["assumed"]) + 1
    pairs = {tuple(p) for p in doc["transitions"]}
    assert all(tuple(p) in pairs for p in zip(plan["states"], plan["states"][1:], strict=False))
    assert ["-89.94..0/pos", "0/zero"] in doc["assumed"] and plan["assumed"][-1]


def test_lp_output_is_asp(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    code, out, _ = _run(capsys, *FIG3, *QUERY, "--format", "lp")
    (tmp_path / "plans.lp").write_text(out)
    symbols = load_symbols([tmp_path / "plans.lp"])
    steps = [s for s in symbols if s.match("plan", 5)]
    plans = Planner(facts=[GOLDEN / "fig3.lp"]).plans("-180/zero", "0/zero", 12)
    assert code == 0 and {s.arguments[0].number for s in steps} == set(range(1, len(plans) + 1))
    assert len(steps) == sum(len(p) for p in plans)
    assumed = {(s.arguments[0].number, s.arguments[1].number) for s in symbols if s.match("assumed", 2)}
    expected = {(i, k) for i, p in enumerate(plans, 1) for k, st in enumerate(p.steps, 1) if st.assumed}
    assert assumed == expected and assumed


def test_no_plan_exits_3(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, err = _run(capsys, "--facts", str(GOLDEN / "noplan.lp"), *QUERY)
    assert code == 3 and out == "" and "no plan from -180/zero to 0/zero in 1..12 steps" in err
    assert "Traceback" not in err
    code, _, err = _run(capsys, *FIG3, "--from", "0/zero", "--to", "0/zero")
    assert code == 3 and "already the goal" in err


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--from", "-180/zro", "--to", "0/zero"], "unknown state '-180/zro'"),
        (["--from", "-180/zero", "--to", "0/zero", "--depth", "0"], "--depth must be at least 1"),
        (["--from", "-180/zero", "--to", "0/zero", "--limit", "-1"], "--limit"),
    ],
)
def test_bad_input_exits_2(capsys: pytest.CaptureFixture[str], args: list[str], message: str) -> None:
    code, out, err = _run(capsys, *FIG3, *args)
    assert code == 2 and out == "" and message in err and len(err.strip().splitlines()) == 1


def test_malformed_or_missing_facts_exit_2(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    bad = tmp_path / "bad.lp"
    bad.write_text('state("a").\nedge("a" "b").\n')
    code, _, err = _run(capsys, "--facts", str(bad), *QUERY)
    assert code == 2 and f"{bad}:2:" in err and len(err.strip().splitlines()) == 1
    code, _, err = _run(capsys, "--facts", str(tmp_path / "none.lp"), *QUERY)
    assert code == 2 and "not found" in err


def test_more_facts_files_and_rules_dir(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    code, out, _ = _run(capsys, *FIG3, "--facts", str(GOLDEN / "fig3_failed.lp"), *QUERY)
    assert code == 0 and "-180..-89.94/zero -> -89.94/zero" not in out  # barred by the second file
    rules = tmp_path / "my_rules"
    shutil.copytree(shipped_rules_dir(), rules, ignore=shutil.ignore_patterns("__*"))
    text = (rules / "hypotheses.lp").read_text()
    (rules / "hypotheses.lp").write_text(text.replace("#const hyp_scope = goal.", "#const hyp_scope = none."))
    code, _, err = _run(capsys, *FIG3, *QUERY, "--rules", str(rules))
    assert code == 3 and "0 of them assumed" in err  # without hypotheses the goal is out of reach


def test_draw(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    path = tmp_path / "plans.png"
    code, _, _ = _run(capsys, *FIG3, "--facts", str(GOLDEN / "fig3_failed.lp"),
                      "--from", "-180..-89.94/zero", "--to", "0/zero", "--draw", str(path))  # fmt: skip
    assert code == 0 and path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert [p.name for p in tmp_path.iterdir()] == ["plans.png"]  # no temporary file left


def test_several_goal_states_plan_to_the_first_entered(capsys: pytest.CaptureFixture[str]) -> None:
    one = Planner(facts=[GOLDEN / "fig3.lp"]).plans("-180/zero", "0/zero", 12)
    near = "-89.94..0/pos"  # a state the plans to 0/zero pass
    assert any(near in p.states for p in one)
    code, out, _ = _run(capsys, *FIG3, "--from", "-180/zero", "--to", "0/zero", "--to", near, "--depth", "12",
                        "--format", "json")
    doc = json.loads(out)
    assert code == 0 and doc["goal"] == sorted(["0/zero", near])
    ends = {p["states"][-1] for p in doc["plans"]}
    assert near in ends and ends <= {"0/zero", near}
    assert all(s not in ("0/zero", near) for p in doc["plans"] for s in p["states"][:-1])  # stops at the first
    code, _, err = _run(capsys, *FIG3, "--from", "-180/zero", "--to", "0/zero", "--to", "9/zero")
    assert code == 2 and "unknown state '9/zero'" in err and len(err.strip().splitlines()) == 1
