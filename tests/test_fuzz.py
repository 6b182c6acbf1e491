"""Property-based fuzzing of the command line and the file formats (bounded: a few minutes in all).

Whatever the input (a mutated facts file, domain description, sample CSV/NPZ, checkpoint, bench
results file, or a random command line), the command exits 0, 2 or 3, prints at most one line
to stderr when it fails, never a traceback, and leaves no temporary file behind. A mutation is a
few random edits of a valid file (a slice deleted, bytes inserted or flipped, a line swapped for
random TOML), so most inputs are almost valid: the interesting case.
"""

from __future__ import annotations

import io
import json
import shutil
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from qreason.cli import main
from qreason.domains import shipped_path

GOLDEN = Path(__file__).parent / "golden"
FUZZ = settings(max_examples=60, deadline=None, derandomize=True, database=None,
                suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
FEW = settings(FUZZ, max_examples=10)  # each example loads (and may resume) a run: a few seconds

# one edit: (kind, position in [0, 1), payload)
EDIT = st.tuples(st.sampled_from(["delete", "insert", "flip", "line"]), st.floats(0, 1, exclude_max=True),
                 st.binary(min_size=1, max_size=12))
TOML_VALUES = st.sampled_from(['x = 1e300', 'x = 1e-300', 'x = -1', 'x = "obs[99]"', 'x = []', 'x = {}',
                               'band = "nan"', 'x = true', 'low = 5', 'high = -5', 'name = ""', '[[variables]]',
                               '[plant]', 'episode_steps = 0', 'dt_s = 0', 'observe = "obs[1] +"', '\ufeff'])


def _mutate(data: bytes, edits: list[tuple[str, float, bytes]], line: str = "") -> bytes:
    out = bytearray(data)
    for kind, where, payload in edits:
        i = int(where * max(len(out), 1))
        if kind == "delete":
            del out[i:i + len(payload) * 4]
        elif kind == "insert":
            out[i:i] = payload
        elif kind == "flip" and out:
            out[min(i, len(out) - 1)] ^= payload[0] or 1
        elif kind == "line":
            lines = out.split(b"\n")
            lines[min(int(where * len(lines)), len(lines) - 1)] = (line or payload.decode("latin-1")).encode()
            out = bytearray(b"\n".join(lines))
    return bytes(out)


def _check(code: int, err: str, folder: Path | None = None, codes: tuple[int, ...] = (0, 2, 3)) -> None:
    assert code in codes, (code, err)
    assert "Traceback" not in err, err
    if code != 0:
        assert len(err.strip().splitlines()) <= 1, err
    if folder is not None and folder.exists():
        leftovers = [p.name for p in folder.rglob(".*") if p.name != ".qreason.lock"]
        assert not leftovers, leftovers


def _run(capsys, argv: list[str]) -> tuple[int, str]:
    capsys.readouterr()
    code = main(argv)
    return code, capsys.readouterr().err


@FUZZ
@given(edits=st.lists(EDIT, min_size=1, max_size=4))
def test_fuzz_facts_files_for_plan(tmp_path_factory, capsys, edits):
    folder = tmp_path_factory.mktemp("plan")
    facts = folder / "facts.lp"
    facts.write_bytes(_mutate((GOLDEN / "fig3.lp").read_bytes(), edits))
    code, err = _run(capsys, ["plan", "--facts", str(facts), "--from", "-180/zero", "--to", "0/zero",
                              "--depth", "6", "--draw", str(folder / "plans.png")])
    # on success plan prints one summary line on stderr; on failure one error line
    assert len(err.strip().splitlines()) <= 1, err
    _check(code, err, folder)


@FUZZ
@given(edits=st.lists(EDIT, min_size=1, max_size=3), line=TOML_VALUES)
def test_fuzz_domain_descriptions(tmp_path_factory, capsys, edits, line):
    folder = tmp_path_factory.mktemp("toml")
    path = folder / "d.toml"
    text = shipped_path("cartpole").read_bytes().replace(
        b'file = "cartpole-reference.json"', f'file = "{shipped_path("cartpole").with_name("cartpole-reference.json")}"'
        .encode())
    path.write_bytes(_mutate(text, edits, line))
    code, err = _run(capsys, ["domains", "--check", str(path)])
    _check(code, err, folder, codes=(0, 2))


CELLS = st.one_of(st.floats(allow_nan=True, allow_infinity=True).map(repr), st.integers().map(str),
                  st.text(max_size=6), st.just(""), st.just("x" * 140_000))


@FUZZ
@given(header=st.lists(st.sampled_from(["theta", "theta_dot", "theta_ddot", "F", "\ufeffF", "", "theta"]),
                       min_size=0, max_size=5),
       rows=st.lists(st.lists(CELLS, min_size=0, max_size=5), max_size=6), numeric=st.integers(0, 60))
def test_fuzz_sample_csv_for_induce(tmp_path_factory, capsys, header, rows, numeric):
    folder = tmp_path_factory.mktemp("csv")
    rng = np.random.default_rng(numeric)
    good = [",".join(f"{v:.4f}" for v in rng.normal(size=4)) for _ in range(numeric)]
    text = ",".join(header) + "\n" + "\n".join([*good, *(",".join(r) for r in rows)]) + "\n"
    path = folder / "s.csv"
    path.write_text(text, encoding="utf-8")
    code, err = _run(capsys, ["induce", str(path), "--x", "F", "--y", "theta_ddot", "--c", "theta,theta_dot",
                              "--out", str(folder / "out")])
    _check(code, err, folder, codes=(0, 2))


@FUZZ
@given(arrays=st.dictionaries(st.sampled_from(["theta", "theta_dot", "theta_ddot", "F", "junk"]),
                              st.sampled_from(["empty", "nan", "2d", "text", "ok", "short"]), max_size=5),
       edits=st.lists(EDIT, max_size=2))
def test_fuzz_sample_npz_for_induce(tmp_path_factory, capsys, arrays, edits):
    folder = tmp_path_factory.mktemp("npz")
    n = 40
    rng = np.random.default_rng(len(arrays))
    made = {"empty": np.array([]), "nan": np.full(n, np.nan), "2d": np.zeros((n, 2)), "text": np.array(["a"] * n),
            "ok": rng.normal(size=n), "short": rng.normal(size=3)}
    buf = io.BytesIO()
    np.savez(buf, **{k: made[v] for k, v in arrays.items()})
    path = folder / "s.npz"
    path.write_bytes(_mutate(buf.getvalue(), edits))
    code, err = _run(capsys, ["induce", str(path), "--x", "F", "--y", "theta_ddot", "--c", "theta,theta_dot",
                              "--out", str(folder / "out")])
    _check(code, err, folder, codes=(0, 2))


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    run = tmp_path_factory.mktemp("run") / "run"
    assert main(["train", "--episodes", "4", "--out", str(run), "--no-progress"]) == 0
    return run


@FEW
@given(target=st.sampled_from(["checkpoint.npz", "summary.json", "domain.toml", ".qreason.lock"]),
       edits=st.lists(EDIT, min_size=1, max_size=3), command=st.sampled_from(["explain", "resume", "export"]))
def test_fuzz_run_folders(tmp_path_factory, capsys, trained, target, edits, command):
    folder = tmp_path_factory.mktemp("fold") / "run"
    shutil.copytree(trained, folder)
    path = folder / target
    path.write_bytes(_mutate(path.read_bytes() if path.exists() else b"", edits))
    argv = {"explain": ["explain", str(folder), "--draw", str(folder / "e.png")],
            "resume": ["train", "--resume", str(folder), "--episodes", "5", "--no-progress"],
            "export": ["export", str(folder), "--out", str(folder / "c.npz")]}[command]
    code, err = _run(capsys, argv)
    _check(code, err, folder, codes=(0, 2))


RECORD = {"algo": "qualitative", "seed": 0, "episodes": 2, "rewards": [-1.0, -2.0], "balanced": [True, False],
          "env_steps": 600, "wall_time_s": 1.0}
JSON_LINES = st.one_of(st.just(json.dumps(RECORD)), st.builds(lambda s: json.dumps({**RECORD, "seed": s}),
                                                              st.integers(-2, 3)),
                       st.text(max_size=30), st.sampled_from(["[1, 2]", "null", "3", '"x"', "{}", '{"algo": 1}']),
                       st.builds(lambda r: json.dumps({**RECORD, "rewards": r}),
                                 st.lists(st.floats(allow_nan=True), max_size=3)))


@settings(FUZZ, max_examples=40)  # each example draws the table's figure
@given(lines=st.lists(JSON_LINES, max_size=6), torn=st.booleans())
def test_fuzz_bench_results_files(tmp_path_factory, lines, torn):
    """Whatever results.jsonl holds, scanning never raises, repairing leaves a file that scans clean,
    and the table is written from what remains."""
    from qreason.bench import repair_results, report, scan_results

    folder = tmp_path_factory.mktemp("bench")
    path = folder / "results.jsonl"
    path.write_text("\n".join(lines) + ("" if torn else "\n"), encoding="utf-8")
    records, bad = scan_results(folder)
    assert bad >= 0 and all(isinstance(r, dict) for r in records)
    assert repair_results(folder) == bad
    again, none = scan_results(folder)
    assert none == 0 and again == records
    if records:
        report(records, folder)
        assert (folder / "table.md").is_file()


WORDS = st.sampled_from(["train", "explain", "export", "evaluate", "plan", "domains", "rules", "induce", "bound",
                         "sim", "bench", "--episodes", "--depth", "--seed", "--out", "--domain", "--plant", "--facts",
                         "--from", "--to", "--check", "--show", "--format", "--time-limit", "--trust", "--resume",
                         "-5", "0", "1e3", "nan", "x", "pendulum", "cartpole", "a=b", "pole_length_m=-1", "{tmp}",
                         "{tmp}/none", "--help-me", "--runs", "--jobs", "--policy", "--steps"])


@settings(FUZZ, max_examples=120)
@given(words=st.lists(WORDS, min_size=1, max_size=6))
def test_fuzz_command_lines(tmp_path_factory, capsys, words):
    """Random command lines of the real options with hostile values (no training or bound runs past
    its argument checks)."""
    folder = tmp_path_factory.mktemp("argv")
    argv = [w.replace("{tmp}", str(folder)) for w in words]
    # keep the expensive commands to their argument checks: a last, refused value ends them first
    argv += {"train": ["--episodes", "0"], "bench": ["--runs", "0"], "bound": ["--help-me"]}.get(argv[0], [])
    capsys.readouterr()
    try:
        code = main(argv)
    except SystemExit as exc:  # argparse: usage errors (2) and --help (0)
        code = int(exc.code or 0)
    err = capsys.readouterr().err
    _check(code, err, folder)
