"""Tests of the benchmark sweep: resume, torn results lines, the worker cap, the Ray backend, the report."""

from __future__ import annotations

import json

import pytest

import qreason.bench as bench
from qreason.errors import InputError


def fake_job(algo: str, seed: int, episodes: int, domain: str = "cartpole") -> dict:
    """A stand-in for :func:`bench.run_job` that takes no time (module level: worker processes unpickle it)."""
    rewards = [-1.0 - 0.01 * seed - 0.001 * e for e in range(episodes)]
    return {"algo": algo, "seed": seed, "episodes": episodes, "domain": domain, "rewards": rewards,
            "balanced": [e == episodes - 1 for e in range(episodes)], "env_steps": 300 * episodes,
            "wall_time_s": 0.01}


def _lines(folder):
    return (folder / bench.RESULTS).read_text().splitlines()


def test_sweep_resumes_without_rerunning_finished_jobs(tmp_path):
    first = bench.sweep(["qualitative"], runs=2, episodes=4, out=tmp_path, jobs=1)
    assert sorted(r["seed"] for r in first) == [0, 1]
    before = _lines(tmp_path)
    again = bench.sweep(["qualitative"], runs=3, episodes=4, out=tmp_path, jobs=1)
    after = _lines(tmp_path)
    assert after[:2] == before and [json.loads(x)["seed"] for x in after[2:]] == [2]  # only the missing job ran
    assert again[:2] == first  # the finished ones are read back, untouched
    with open(tmp_path / bench.RESULTS, "a") as fh:  # a sweep killed mid-write leaves a torn line
        fh.write('{"algo": "qualit')
    assert len(bench.load_results(tmp_path)) == 3


_GOOD = [fake_job("qualitative", s, 3) for s in range(4)]

# what a killed process (or a glued append) can leave in results.jsonl, and the seeds that lose their record
_TORN = {
    "fragment without newline": (_GOOD[:3], '{"algo": "qualitative", "seed": 3, "epis', {3}),
    "complete object without newline": (_GOOD[:3], json.dumps(_GOOD[3]), {3}),
    "garbage line": (_GOOD[:2] + _GOOD[3:], "\x00\x00garbage}\n", {2}),
    "glued line": (_GOOD[1:3], '{"algo": "qualit' + json.dumps(_GOOD[0]) + "\n", {0, 3}),
    "json array": (_GOOD[:3], "[1, 2, 3]\n", {3}),
    "json number": (_GOOD[:3], "42\n", {3}),
    "json string": (_GOOD[:3], '"qualitative"\n', {3}),
    "json null": (_GOOD[:3], "null\n", {3}),
    "object lacking fields": (_GOOD[:3], json.dumps({"algo": "qualitative", "seed": 3}) + "\n", {3}),
    "field of the wrong type": (_GOOD[:3], json.dumps({**_GOOD[3], "rewards": "many"}) + "\n", {3}),
    "empty rewards": (_GOOD[:3], json.dumps({**_GOOD[3], "rewards": [], "balanced": []}) + "\n", {3}),
}


def _write(folder, records, tail):
    folder.mkdir(parents=True, exist_ok=True)
    (folder / bench.RESULTS).write_text("".join(json.dumps(r) + "\n" for r in records) + tail)


@pytest.mark.parametrize("case", sorted(_TORN))
def test_torn_lines_are_dropped_and_their_jobs_run_again(tmp_path, monkeypatch, case):
    records, tail, lost = _TORN[case]
    _write(tmp_path, records, tail)
    assert len(bench.load_results(tmp_path)) == 4 - len(lost)
    monkeypatch.setattr(bench, "run_job", fake_job)
    results = bench.sweep(["qualitative"], runs=4, episodes=3, out=tmp_path, jobs=2)
    assert sorted(r["seed"] for r in results) == [0, 1, 2, 3]
    text = (tmp_path / bench.RESULTS).read_text()
    assert text.endswith("\n")
    lines = text.splitlines()
    assert len(lines) == 4 and all(isinstance(json.loads(x), dict) for x in lines)  # the bad line is gone
    assert sorted(json.loads(x)["seed"] for x in lines[-len(lost):]) == sorted(lost)  # appended: run again
    assert bench.scan_results(tmp_path) == (results, 0)
    table = bench.report(results, tmp_path, bound=None)
    row = table.splitlines()[2].split(" | ")
    assert row[0] == "| qualitative" and row[1] == "4"  # the table counts every finished run


def test_repeated_record_is_counted_once(tmp_path):
    _write(tmp_path, [_GOOD[0], _GOOD[1], _GOOD[0]], "")
    assert bench.scan_results(tmp_path) == (_GOOD[:2], 1)
    assert bench.repair_results(tmp_path) == 1 and len(_lines(tmp_path)) == 2


def test_repair_leaves_a_sound_file_untouched(tmp_path):
    assert bench.repair_results(tmp_path) == 0  # no file at all
    _write(tmp_path, _GOOD, "\n")  # a blank line is harmless: not counted, not rewritten
    stat = (tmp_path / bench.RESULTS).stat()
    assert bench.repair_results(tmp_path) == 0
    assert (tmp_path / bench.RESULTS).stat().st_mtime_ns == stat.st_mtime_ns


def test_append_never_glues_onto_a_fragment(tmp_path):
    _write(tmp_path, _GOOD[:1], '{"algo": "qualit')  # another writer's fragment, after the repair
    bench._append(tmp_path, _GOOD[1])
    text = (tmp_path / bench.RESULTS).read_text()
    assert text.endswith(json.dumps(_GOOD[1]) + "\n")
    assert '{"algo": "qualit' + json.dumps(_GOOD[1]) not in text  # not glued
    assert bench.scan_results(tmp_path) == (_GOOD[:2], 1)  # the fragment is a bad line of its own


def test_rerun_after_a_fragment_is_not_glued(tmp_path, monkeypatch):
    _write(tmp_path, _GOOD[:1], '{"algo": "qualitative", "seed": 1, "epi')
    monkeypatch.setattr(bench, "run_job", fake_job)
    bench.sweep(["qualitative"], runs=2, episodes=3, out=tmp_path, jobs=1)
    lines = _lines(tmp_path)
    assert [json.loads(x) for x in lines] == _GOOD[:2]


def test_worker_count_is_capped_by_jobs_to_run_and_cpus(monkeypatch):
    assert bench.worker_count(8, 3, cpus=16) == 3  # no more workers than jobs to run
    assert bench.worker_count(8, 100, cpus=4) == 4  # no more than the CPUs
    assert bench.worker_count(2, 100, cpus=16) == 2  # what was asked for
    assert bench.worker_count(1, 100, cpus=16) == 1
    assert bench.worker_count(4, 0, cpus=16) == 1  # nothing to run: never 0
    monkeypatch.setattr(bench.os, "cpu_count", lambda: None)  # unknown CPUs: 1
    assert bench.worker_count(8, 100) == 1
    monkeypatch.setattr(bench.os, "cpu_count", lambda: 3)
    assert bench.worker_count(8, 100) == 3  # os.cpu_count() by default
    for bad in (0, -1):
        with pytest.raises(InputError, match="--jobs must be >= 1"):
            bench.worker_count(bad, 10)


def test_sweep_starts_the_capped_number_of_workers(tmp_path, monkeypatch):
    seen = []

    def local_sweep(todo, workers, finished):
        seen.append((len(todo), workers))
        for job in todo:
            finished(fake_job(*job))

    monkeypatch.setattr(bench, "_local_sweep", local_sweep)
    monkeypatch.setattr(bench.os, "cpu_count", lambda: 64)
    bench.sweep(["qualitative"], runs=3, episodes=2, out=tmp_path, jobs=32)
    bench.sweep(["qualitative"], runs=5, episodes=2, out=tmp_path, jobs=32)  # 2 left to run
    monkeypatch.setattr(bench.os, "cpu_count", lambda: 2)
    bench.sweep(["qualitative"], runs=9, episodes=2, out=tmp_path, jobs=32)
    assert seen == [(3, 3), (2, 2), (4, 2)]


def test_ray_backend_gives_the_local_results(tmp_path):
    local = bench.sweep(["qualitative"], runs=1, episodes=4, out=tmp_path / "local", jobs=1)
    remote = bench.sweep(["qualitative"], runs=1, episodes=4, out=tmp_path / "ray", jobs=1, backend="ray")
    assert [r["rewards"] for r in remote] == [r["rewards"] for r in local]
    assert [r["balanced"] for r in remote] == [r["balanced"] for r in local]


def test_ddpg_job_records_and_report(tmp_path):
    results = bench.sweep(["qualitative", "ddpg"], runs=1, episodes=4, out=tmp_path, jobs=1)
    assert {r["algo"] for r in results} == {"qualitative", "ddpg"}
    json.dumps(results)  # every record is plain JSON
    ddpg = next(r for r in results if r["algo"] == "ddpg")
    assert len(ddpg["rewards"]) == 4 and ddpg["env_steps"] == 1200
    table = bench.report(results, tmp_path, bound=-1.396, level_episode=4)
    assert (tmp_path / "figure5.png").stat().st_size > 1000
    assert (tmp_path / "table.md").read_text() == table
    lines = table.splitlines()
    assert lines[0].startswith("| algorithm") and len(lines) == 4
    assert "%" in lines[2]  # the share of the way from random to the bound


def test_bad_sweeps_are_refused(tmp_path):
    with pytest.raises(InputError, match="unknown algorithm"):
        bench.sweep(["sac"], runs=1, episodes=1, out=tmp_path)
    with pytest.raises(InputError, match="backend"):
        bench.sweep(["qualitative"], runs=1, episodes=1, out=tmp_path, backend="slurm")
    with pytest.raises(InputError, match=">= 1"):
        bench.sweep(["qualitative"], runs=0, episodes=1, out=tmp_path)
    for jobs in (0, -1):
        with pytest.raises(InputError, match="--jobs must be >= 1"):
            bench.sweep(["qualitative"], runs=1, episodes=1, out=tmp_path, jobs=jobs)


def test_jobs_are_per_domain_and_seed_range():
    done = [fake_job("qualitative", 100, 3, "cartpole-track"), fake_job("qualitative", 0, 3)]
    assert bench.missing_jobs(["qualitative"], 2, 3, done, "cartpole-track", 100) == [
        ("qualitative", 101, 3, "cartpole-track")]
    assert bench.missing_jobs(["qualitative"], 1, 3, done) == []  # the record without a domain-free mix-up
    old = {k: v for k, v in fake_job("ddpg", 0, 3).items() if k != "domain"}  # a record from before --domain
    assert bench.record_domain(old) == "cartpole" and bench.missing_jobs(["ddpg"], 1, 3, [old]) == []


def test_a_job_runs_on_its_domain(tmp_path):
    record = bench.run_job("qualitative", 0, 1, "cartpole-track-short")
    assert record["domain"] == "cartpole-track-short" and len(record["rewards"]) == 1
    assert record["env_steps"] == 300  # the guarded experiment stayed on the track


def test_one_folder_holds_one_domain(tmp_path, capsys):
    from qreason.cli import main

    (tmp_path / bench.RESULTS).write_text(json.dumps(fake_job("qualitative", 0, 3)) + "\n")
    argv = ["bench", "--algos", "qualitative", "--runs", "1", "--episodes", "3", "--out", str(tmp_path),
            "--no-bound"]
    assert main([*argv, "--domain", "cartpole-track"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "holds results of the domain 'cartpole'" in err
    assert main([*argv, "--domain", "no-such-domain"]) == 2
    assert "unknown domain 'no-such-domain'" in capsys.readouterr().err
    assert main([*argv, "--seed-start", "-1"]) == 2
    assert "--seed-start must be >= 0" in capsys.readouterr().err
