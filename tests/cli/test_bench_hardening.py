"""``qreason bench`` on the command line: torn results lines, --jobs, and Ctrl-C (exit 130, then resume)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

import qreason.bench as bench
from qreason.cli import build_parser, main
from tests.test_bench import fake_job

ROOT = Path(__file__).resolve().parents[2]


def _bench_args(out: Path, runs: int, episodes: int, jobs: int | str) -> list[str]:
    return ["bench", "--algos", "qualitative", "--runs", str(runs), "--episodes", str(episodes),
            "--jobs", str(jobs), "--out", str(out), "--no-bound"]


@pytest.mark.parametrize("jobs", ["0", "-1"])
def test_jobs_below_one_is_a_one_line_error(tmp_path, capsys, jobs):
    out = tmp_path / "sweep"
    assert main(_bench_args(out, 1, 1, jobs)) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and f"--jobs must be >= 1, got {jobs}" in err
    assert not out.exists()  # refused before anything was made


def test_help_says_how_jobs_are_capped(capsys):
    with pytest.raises(SystemExit):
        build_parser().parse_args(["bench", "--help"])
    help_text = " ".join(capsys.readouterr().out.split())
    assert ">= 1" in help_text and "os.cpu_count()" in help_text and "jobs left to run" in help_text


def test_dropped_lines_are_reported_in_one_line_and_the_table_counts_every_run(tmp_path, capsys, monkeypatch):
    out = tmp_path / "sweep"
    out.mkdir()
    good = [fake_job("qualitative", s, 3) for s in (0, 2)]
    (out / bench.RESULTS).write_text(json.dumps(good[0]) + "\n" + "not json\n" + "[1]\n" + json.dumps(good[1])
                                     + "\n" + '{"algo": "qualitative", "seed": 3, "ep')
    monkeypatch.setattr(bench, "run_job", fake_job)
    assert main(_bench_args(out, 4, 3, 2)) == 0
    captured = capsys.readouterr()
    err = captured.err.strip().splitlines()
    assert len(err) == 1 and "dropped 3 bad line(s)" in err[0] and str(out / bench.RESULTS) in err[0]
    lines = (out / bench.RESULTS).read_text().splitlines()
    assert sorted(json.loads(x)["seed"] for x in lines) == [0, 1, 2, 3]
    row = (out / "table.md").read_text().splitlines()[2].split(" | ")
    assert row[:2] == ["| qualitative", "4"]
    assert main(_bench_args(out, 4, 3, 2)) == 0  # a sound file: nothing dropped, nothing said
    assert capsys.readouterr().err == ""


def _wait_for_first_result(proc: subprocess.Popen, results: Path, limit_s: float) -> None:
    deadline = time.monotonic() + limit_s
    while not (results.is_file() and results.stat().st_size):
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() < deadline, "no result landed"
        time.sleep(0.05)


def _group_gone(pgid: int, limit_s: float = 3.0) -> bool:
    deadline = time.monotonic() + limit_s
    while time.monotonic() < deadline:
        try:
            os.killpg(pgid, 0)
        except ProcessLookupError:
            return True
        time.sleep(0.05)
    return False


@pytest.mark.parametrize("target", ["process group", "parent only"])
def test_ctrl_c_keeps_finished_results_exits_130_and_resumes(tmp_path, target):
    """Ctrl-C in a terminal signals the whole process group; ``kill -INT PID`` the parent only."""
    out = tmp_path / "sweep"
    results = out / bench.RESULTS
    runs = 6
    # runs long enough (40 episodes, about a second each) that the interrupt lands while some are left
    cmd = [sys.executable, "-m", "qreason", *_bench_args(out, runs, 40, 2)]
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(filter(None, [str(ROOT), os.environ.get("PYTHONPATH")]))}
    proc = subprocess.Popen(cmd, cwd=tmp_path, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)  # its own process group, as a terminal gives it
    try:
        _wait_for_first_result(proc, results, limit_s=120)
        sent = time.monotonic()
        if target == "process group":
            os.killpg(proc.pid, signal.SIGINT)
        else:
            os.kill(proc.pid, signal.SIGINT)
        stdout, stderr = proc.communicate(timeout=15)
        took = time.monotonic() - sent
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    assert proc.returncode == 130, stderr
    assert took < 10  # a generous bound: it stops at once, not after the queued jobs
    assert _group_gone(proc.pid), "a worker process outlived the interrupted sweep"
    kept = [json.loads(x) for x in results.read_text().splitlines()]
    assert 1 <= len(kept) < runs and len({r["seed"] for r in kept}) == len(kept)
    err = stderr.strip().splitlines()
    assert len(err) == 1, stderr
    assert f"kept {len(kept)} of {runs} results" in err[0] and "run the same command again" in err[0]
    assert f"{runs - len(kept)} missing job(s)" in err[0]
    assert not (out / "table.md").exists() and stdout == ""
    if target != "process group":
        return  # the resume is checked once

    again = subprocess.run(cmd, cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300)
    assert again.returncode == 0, again.stderr
    lines = results.read_text().splitlines()
    assert [json.loads(x) for x in lines[: len(kept)]] == kept  # the kept results, untouched
    assert sorted(json.loads(x)["seed"] for x in lines) == list(range(runs))  # only the missing ones ran
    row = (out / "table.md").read_text().splitlines()[2].split(" | ")
    assert row[:2] == ["| qualitative", str(runs)]


def test_a_bound_file_is_reused_only_for_the_domain_it_was_solved_for(tmp_path, monkeypatch, capsys):
    import argparse

    from qreason.cli.bench import _bound

    (tmp_path / "bound.json").write_text(json.dumps({"bound": -1.5, "domain": "cartpole-track"}))
    args = argparse.Namespace(no_bound=False, bound=None, domain="cartpole-track")
    assert _bound(args, tmp_path) == -1.5
    solved = []
    monkeypatch.setattr("sim.bound.optimal_bound", lambda params, **kw: solved.append((params, kw)) or
                        argparse.Namespace(bound=-1.396, to_json=lambda: {"bound": -1.396}))
    args.domain = "cartpole"
    assert _bound(args, tmp_path) == -1.396 and solved and solved[0][1]["end"] is not None  # re-solved
    assert json.loads((tmp_path / "bound.json").read_text())["domain"] == "cartpole"
    (tmp_path / "bound.json").write_text(json.dumps({"bound": -2.0, "domain": None}))  # a changed plant's
    assert _bound(args, tmp_path) == -1.396 and len(solved) == 2
    (tmp_path / "bound.json").write_text(json.dumps({"bound": -1.4}))  # from before domains: the cart-pole's
    assert _bound(args, tmp_path) == -1.4 and len(solved) == 2
