"""Tests of the safe state format (qreason.safestate) and the checkpoint built on it (qreason.checkpoint)."""

from __future__ import annotations

import io
import json
import math
import os
import pickle
import signal
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import numpy as np
import pytest

from qreason.checkpoint import ALLOWED, CHECKPOINT, RENAMED, load_checkpoint, save_checkpoint, through_file
from qreason.cli import main
from qreason.errors import InputError
from qreason.records import ExecutionSettings, PlanRecord
from qreason.safestate import _digest, class_name, load_state, read_header, save_state
from qreason.transitions import Action


def _round_trip(obj, allowed=ALLOWED, kind="test"):
    buf = io.BytesIO()
    save_state(buf, obj, kind=kind, allowed=allowed)
    return load_state(io.BytesIO(buf.getvalue()), kind=kind, allowed=allowed)


def test_every_kind_of_value_comes_back_with_its_type():
    rng = np.random.default_rng(5)
    rng.normal(size=3)
    obj = {
        "tuple": (1, "a", (2.5, None)), "set": {"x", "y"}, "frozen": frozenset({(1, 2)}),
        "keys": {("a", "b"): 1, Action((("F", "inc"),)): 2, 3: "three"}, "__odd": 1,
        "floats": [math.nan, math.inf, -math.inf, 0.1 + 0.2, -0.0],
        "np": [np.float64(1.5), np.int64(-3), np.bool_(True)],
        "array": np.arange(6.0).reshape(2, 3), "text": np.array(["theta", "theta_dot"]), "rng": rng,
        "record": PlanRecord(3, {"states": ["a", "b"]}, candidates=2), "settings": ExecutionSettings(depth=7),
    }
    back = _round_trip(obj)
    assert back["tuple"] == (1, "a", (2.5, None)) and type(back["tuple"][2]) is tuple
    assert back["set"] == {"x", "y"} and type(back["set"]) is set and back["frozen"] == frozenset({(1, 2)})
    assert back["keys"] == obj["keys"] and back["__odd"] == 1
    assert math.isnan(back["floats"][0]) and back["floats"][1:3] == [math.inf, -math.inf]
    assert back["floats"][3] == 0.1 + 0.2 and math.copysign(1, back["floats"][4]) == -1
    assert [type(v) for v in back["np"]] == [np.float64, np.int64, np.bool_] and back["np"][1] == -3
    np.testing.assert_array_equal(back["array"], obj["array"])
    assert back["text"].tolist() == ["theta", "theta_dot"]
    np.testing.assert_array_equal(back["rng"].normal(size=4), rng.normal(size=4))  # the generator continues
    assert back["record"] == obj["record"] and back["settings"] == obj["settings"]


def test_a_class_outside_the_table_is_neither_written_nor_read(tmp_path):
    class Stranger:
        pass

    with pytest.raises(TypeError, match="not in the table"):
        _round_trip({"x": Stranger()})
    with pytest.raises(TypeError, match="objects"):
        _round_trip({"x": np.array([object()])})
    # a file that names a callable: refused in one line, nothing called
    marker = tmp_path / "ran"
    state = json.dumps({"__type__": "os.system", "fields": {"command": f"touch {marker}"}}).encode()
    path = _forged(tmp_path / "evil.npz", state)
    with pytest.raises(InputError, match="may not hold") as err:
        load_state(path, kind="test", allowed=ALLOWED)
    assert "\n" not in str(err.value) and not marker.exists()


def _forged(path: Path, state: bytes, *, version: int = 1, kind: str = "test", digest: str | None = None) -> Path:
    """A state file written by hand, with a correct checksum unless ``digest`` is given."""
    header = {"format": "qreason-state", "version": version, "kind": kind, "sha256": digest or _digest(state, {})}
    np.savez(path, format=np.frombuffer(json.dumps(header).encode(), np.uint8), state=np.frombuffer(state, np.uint8))
    return path


def test_damaged_edited_and_foreign_files_are_refused_in_one_line(tmp_path):
    good = tmp_path / "good.npz"
    save_state(good, {"a": np.arange(4), "b": [1, 2]}, kind="test", allowed={})
    assert read_header(good)["kind"] == "test"
    cases = {
        "edited": _forged(tmp_path / "edited.npz", b'{"b":[1,3]}', digest="0" * 64),
        "version": _forged(tmp_path / "v9.npz", b"{}", version=9),
        "kind": _forged(tmp_path / "kind.npz", b"{}", kind="controller"),
        "tag": _forged(tmp_path / "tag.npz", b'{"__lambda__": 1}'),
        "text": tmp_path / "text.npz",
        "truncated": tmp_path / "truncated.npz",
        "plain npz": tmp_path / "plain.npz",
    }
    cases["text"].write_text("not a zip\n")
    cases["truncated"].write_bytes(good.read_bytes()[: good.stat().st_size // 2])
    np.savez(cases["plain npz"], x=np.arange(3))
    expected = {"edited": "checksum", "version": "version 9", "kind": "not a test", "tag": "unknown tag",
                "text": "not a readable", "truncated": "not a readable", "plain npz": "not a readable"}
    for name, path in cases.items():
        with pytest.raises(InputError) as err:
            load_state(path, kind="test", allowed={})
        assert expected[name] in str(err.value) and "\n" not in str(err.value), (name, str(err.value))
    # an array changed after writing: the checksum covers the arrays too
    with zipfile.ZipFile(good) as src, zipfile.ZipFile(tmp_path / "array.npz", "w") as dst:
        for item in src.namelist():
            data = src.read(item)
            if item == "a0.npy":
                a = np.load(io.BytesIO(data))
                a[0] = 99
                buf = io.BytesIO()
                np.save(buf, a)
                data = buf.getvalue()
            dst.writestr(item, data)
    with pytest.raises(InputError, match="checksum"):
        load_state(tmp_path / "array.npz", kind="test", allowed={})


def test_the_checkpoint_table_names_real_classes():
    for name, cls in ALLOWED.items():
        if name in RENAMED:  # an earlier version's name of a class still in the table by its own
            assert ALLOWED[class_name(cls)] is cls and class_name(cls) != name
        else:
            assert class_name(cls) == name and name.startswith("qreason.")


def test_a_state_naming_a_class_by_its_earlier_name_loads(tmp_path):
    from qreason.regions import TreeOptions

    path = tmp_path / "state.npz"
    save_state(path, {"tree": TreeOptions(max_samples=7)}, kind="checkpoint", allowed=ALLOWED)
    with np.load(path, allow_pickle=False) as data:
        members = {k: data[k] for k in data.files}
    text = bytes(members["state"]).decode().replace("qreason.inductionsettings.TreeOptions",
                                                    "qreason.regions.TreeOptions")
    assert "qreason.regions.TreeOptions" in text
    members["state"] = np.frombuffer(text.encode(), dtype=np.uint8)
    header = json.loads(bytes(members["format"]).decode())
    arrays = {k: v for k, v in members.items() if k not in ("format", "state")}
    header["sha256"] = _digest(text.encode(), arrays)  # a genuine file of the earlier version
    members["format"] = np.frombuffer(json.dumps(header).encode(), dtype=np.uint8)
    np.savez(path, **members)
    assert load_state(path, kind="checkpoint", allowed=ALLOWED)["tree"] == TreeOptions(max_samples=7)


def test_a_learner_state_round_trips_and_continues_identically():
    from qreason.domains import get_task
    from qreason.learner import Learner, LearnerSettings

    learner = Learner(get_task("cartpole"), LearnerSettings(seed=4))
    for _ in range(5):
        learner.run_episode()
    resumed = Learner.from_state(get_task("cartpole"), through_file(learner.state()))
    for _ in range(2):
        a, b = learner.run_episode(), resumed.run_episode()
        assert (a.reward, a.plans, a.kind) == (b.reward, b.plans, b.kind)


def test_a_pickle_checkpoint_is_never_loaded(tmp_path, capsys):
    marker = tmp_path / "ran"

    class Payload:
        def __reduce__(self):
            return (os.system, (f"touch {marker}",))

    folder = tmp_path / "old"
    folder.mkdir()
    (folder / "checkpoint.pkl").write_bytes(pickle.dumps({"meta": {}, "learner": Payload()}))
    for argv in (["explain", str(folder)], ["train", "--resume", str(folder), "--no-progress"],
                 ["train", "--init-from", str(folder), "--out", str(tmp_path / "new"), "--no-progress"]):
        assert main(argv) == 2
        err = capsys.readouterr().err.strip()
        assert "pickle" in err and "never loaded" in err and "\n" not in err
    assert not marker.exists()


def test_a_checkpoint_written_over_a_pickle_removes_it(tmp_path):
    from qreason.domains import get_task
    from qreason.learner import Learner, LearnerSettings

    (tmp_path / "checkpoint.pkl").write_bytes(b"old")
    learner = Learner(get_task("cartpole"), LearnerSettings(seed=0))
    save_checkpoint(learner, tmp_path, {"domain": "cartpole"})
    assert not (tmp_path / "checkpoint.pkl").exists()
    meta, state = load_checkpoint(tmp_path)
    assert meta == {"domain": "cartpole"} and state["settings"] == learner.settings


def test_resume_after_kill_9_equals_an_uninterrupted_run(tmp_path):
    whole, part = tmp_path / "whole", tmp_path / "part"
    args = ["--episodes", "6", "--seed", "3", "--no-progress"]
    assert main(["train", *args, "--out", str(whole)]) == 0
    proc = subprocess.Popen([sys.executable, "-m", "qreason", "train", *args, "--out", str(part)],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 300
    while time.monotonic() < deadline and proc.poll() is None:
        summary = part / "summary.json"
        if (part / CHECKPOINT).exists() and summary.exists() and len(json.loads(summary.read_text())["kinds"]) >= 4:
            break
        time.sleep(0.05)
    killed = proc.poll() is None
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert killed, "the run ended before it could be killed"
    assert main(["train", "--resume", str(part), "--no-progress"]) == 0
    a = json.loads((whole / "summary.json").read_text())
    b = json.loads((part / "summary.json").read_text())
    assert a["episode_rewards"] == b["episode_rewards"] and a["kinds"] == b["kinds"]
    assert (whole / "plans.jsonl").read_text() == (part / "plans.jsonl").read_text()
    assert (whole / "transitions.lp").read_text() == (part / "transitions.lp").read_text()
