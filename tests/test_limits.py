"""Sizes checked against sane maxima before anything is allocated or run, in one line."""

from __future__ import annotations

import pytest

from qreason.cli import main
from qreason.defaults import MAX_EPISODE_STEPS, MAX_EPISODES
from qreason.domains import shipped_path

CARTPOLE = shipped_path("cartpole").read_text(encoding="utf-8").replace(
    'file = "cartpole-reference.json"', f'file = "{shipped_path("cartpole").with_name("cartpole-reference.json")}"')


def _err(capsys):
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err, err
    return err


@pytest.mark.parametrize("steps", ["10000000000", str(MAX_EPISODE_STEPS + 1), "1", "1e10"])
def test_an_episode_length_beyond_the_maximum_is_refused_in_the_description(tmp_path, capsys, steps):
    path = tmp_path / "long.toml"
    path.write_text(CARTPOLE.replace("episode_steps = 300", f"episode_steps = {steps}"), encoding="utf-8")
    assert main(["domains", "--check", str(path)]) == 2
    assert "episode_steps" in _err(capsys)


def test_an_episode_length_beyond_the_maximum_is_refused_from_the_plant(tmp_path, capsys):
    """--plant episode_steps=1e10: the plant's describe() reports it, the maximum refuses it."""
    assert main(["train", "--plant", "episode_steps=10000000000", "--episodes", "2", "--out", str(tmp_path / "r"),
                 "--no-progress"]) == 2
    assert f"episode_steps must be a whole number from 2 to {MAX_EPISODE_STEPS:,}" in _err(capsys)
    assert not (tmp_path / "r").exists()


@pytest.mark.parametrize("command", [["train", "--no-progress", "--out", "{tmp}/r"], ["evaluate", "{tmp}/r"]])
@pytest.mark.parametrize("episodes", ["0", "-1", str(MAX_EPISODES + 1), str(10 ** 12)])
def test_an_episode_count_beyond_the_limits_is_refused(tmp_path, capsys, command, episodes):
    argv = [a.format(tmp=tmp_path) for a in command] + ["--episodes", episodes]
    assert main(argv) == 2
    assert "--episodes must be from 1 to" in _err(capsys)
