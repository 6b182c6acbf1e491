"""The trust model: a description, a run folder or a controller file runs no code it names unless
it is registered (entry point group ``qreason.plants``) or the user passed ``--trust``."""

from __future__ import annotations

import hashlib
import sys

import pytest

from qreason.checkpoint import ALLOWED, CHECKPOINT
from qreason.cli import main
from qreason.description import registered_refs
from qreason.domains import get_task, shipped_path
from qreason.errors import InputError
from qreason.safestate import load_state, save_state

# the shipped description, its reference file named absolutely (copies elsewhere keep it)
CARTPOLE = shipped_path("cartpole").read_text(encoding="utf-8").replace(
    'file = "cartpole-reference.json"', f'file = "{shipped_path("cartpole").with_name("cartpole-reference.json")}"')
FACTORY = 'factory = "sim.plant:CartPolePlant"'
RENDER = 'render = "sim.plant:render_cartpole"'


def _evil(tmp_path, marker, field="factory"):
    """A description whose factory (or render) is ``os:system`` told to create ``marker``."""
    if field == "factory":
        text = CARTPOLE.replace(FACTORY, f'factory = "os:system"\nkwargs = {{ command = "touch {marker}" }}')
    else:
        text = CARTPOLE.replace(RENDER, 'render = "os:system"')
    path = tmp_path / f"evil-{field}.toml"
    path.write_text(text.replace('name = "cartpole"', 'name = "evil"'), encoding="utf-8")
    return path


def _one_line(capsys, *needles):
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err, err
    for needle in needles:
        assert needle in err, err
    return err


def test_the_shipped_plants_are_registered_and_shipped_domains_trusted():
    assert {"sim.plant:CartPolePlant", "sim.plant:render_cartpole", "sim.plant:render_pendulum"} <= registered_refs()
    assert "os:system" not in registered_refs()
    assert get_task("cartpole").render is not None  # the shipped description's render resolves


@pytest.mark.parametrize("field", ["factory", "render"])
@pytest.mark.parametrize("command", [
    ["domains", "--check", "{path}"],
    ["train", "--domain", "{path}", "--episodes", "2", "--no-progress", "--out", "{tmp}/run"],
    ["induce", "--collect", "{path}", "--episodes", "1", "--x", "F", "--y", "theta_ddot", "--out", "{tmp}/ind"],
])
def test_a_description_naming_unregistered_code_is_refused_without_trust(tmp_path, capsys, field, command):
    marker = tmp_path / "ran"
    path = _evil(tmp_path, marker, field)
    argv = [a.format(path=path, tmp=tmp_path) for a in command]
    assert main(argv) == 2
    _one_line(capsys, "os:system", "not a registered plant", "--trust")
    assert not marker.exists()
    assert not (tmp_path / "run" / "summary.json").exists()


def test_a_gymnasium_id_with_an_unregistered_module_is_refused(tmp_path, capsys):
    text = CARTPOLE.replace(FACTORY, 'gymnasium = "os:Nothing-v0"').replace(RENDER, "")
    path = tmp_path / "gym.toml"
    path.write_text(text, encoding="utf-8")
    assert main(["domains", "--check", str(path)]) == 2
    _one_line(capsys, "plant.gymnasium", "'os'", "--trust")


def test_trust_imports_a_factory_no_package_registers(tmp_path, capsys, monkeypatch):
    """A user's own rig module: refused as it comes, built with --trust (and trust=True)."""
    (tmp_path / "myrig.py").write_text("from sim.plant import CartPolePlant as Rig\n", encoding="utf-8")
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.delitem(sys.modules, "myrig", raising=False)
    path = tmp_path / "rig.toml"
    path.write_text(CARTPOLE.replace(FACTORY, 'factory = "myrig:Rig"'), encoding="utf-8")
    assert main(["domains", "--check", str(path)]) == 2
    _one_line(capsys, "'myrig:Rig' is not a registered plant")
    assert "myrig" not in sys.modules  # refused before anything was imported
    assert main(["domains", "--check", str(path), "--trust"]) == 0
    assert capsys.readouterr().out.startswith("ok: cartpole")
    assert get_task(str(path), trust=True).make_plant() is not None
    with pytest.raises(InputError, match="--trust"):
        get_task(str(path)).make_plant()


def test_a_trusted_reference_that_is_not_callable_is_one_line(tmp_path, capsys):
    path = tmp_path / "pi.toml"
    path.write_text(CARTPOLE.replace(FACTORY, 'factory = "math:pi"'), encoding="utf-8")
    assert main(["domains", "--check", str(path), "--trust"]) == 2
    _one_line(capsys, "plant.factory: 'math:pi' is not callable")


def _forge(run, marker):
    """Rewrite a run folder's description copy to name ``os:system``, with a checksum that matches."""
    copy = run / "domain.toml"
    text = copy.read_text(encoding="utf-8").replace(
        FACTORY, f'factory = "os:system"\nkwargs = {{ command = "touch {marker}" }}')
    copy.write_text(text, encoding="utf-8")
    data = load_state(run / CHECKPOINT, kind="checkpoint", allowed=ALLOWED)
    data["meta"]["domain_sha256"] = hashlib.sha256(text.encode("utf-8")).hexdigest()
    save_state(run / CHECKPOINT, data, kind="checkpoint", allowed=ALLOWED)


def test_a_forged_run_folder_runs_no_code(tmp_path, capsys):
    """A run folder from someone else whose domain.toml was rewritten (checksum and all) to run a
    command: resume, explain, export, transfer and evaluate refuse it in one line; nothing runs."""
    desc = tmp_path / "mine.toml"
    desc.write_text(CARTPOLE.replace('name = "cartpole"', 'name = "mine"'), encoding="utf-8")
    run = tmp_path / "run"
    assert main(["train", "--domain", str(desc), "--episodes", "4", "--out", str(run), "--no-progress"]) == 0
    capsys.readouterr()
    marker = tmp_path / "ran"
    _forge(run, marker)
    for argv in (["train", "--resume", str(run), "--episodes", "5", "--no-progress"],
                 ["explain", str(run)],
                 ["evaluate", str(run), "--episodes", "1"],
                 ["train", "--init-from", str(run), "--episodes", "1", "--out", str(tmp_path / "t"), "--no-progress"]):
        code = main(argv)
        err = capsys.readouterr().err.strip()
        assert code == 2 and len(err.splitlines()) == 1 and "--trust" in err, (argv, code, err)
    assert not marker.exists()
    # exporting builds no plant: the file carries the forged description, as data, to whoever loads it
    assert main(["export", str(run), "--out", str(tmp_path / "c.npz")]) == 0
    assert main(["evaluate", str(tmp_path / "c.npz"), "--episodes", "1"]) == 2
    _one_line(capsys, "os:system", "--trust")
    assert not marker.exists()


def test_an_exported_controller_on_a_registered_plant_evaluates_without_domain(tmp_path, capsys):
    """The description inside the file names only registered code: its plant is built as it comes."""
    desc = tmp_path / "mine.toml"
    desc.write_text(CARTPOLE.replace('name = "cartpole"', 'name = "mine"'), encoding="utf-8")
    run = tmp_path / "run"
    assert main(["train", "--domain", str(desc), "--episodes", "4", "--out", str(run), "--no-progress"]) == 0
    assert main(["export", str(run), "--out", str(tmp_path / "c.npz")]) == 0
    assert main(["evaluate", str(tmp_path / "c.npz"), "--episodes", "1", "--json"]) == 0
    assert '"episodes": 1' in capsys.readouterr().out


def test_a_render_that_fails_leaves_the_strip_out_with_a_warning(tmp_path, caplog, monkeypatch):
    """A trusted render that raises: training still writes its run folder, without a (stale) strip."""
    (tmp_path / "badrender.py").write_text("def draw(obs, **kw):\n    raise RuntimeError('no display')\n",
                                           encoding="utf-8")
    monkeypatch.syspath_prepend(str(tmp_path))
    path = tmp_path / "r.toml"
    path.write_text(CARTPOLE.replace(RENDER, 'render = "badrender:draw"'), encoding="utf-8")
    run = tmp_path / "run"
    with caplog.at_level("WARNING"):
        assert main(["train", "--domain", str(path), "--trust", "--episodes", "3", "--out", str(run),
                     "--no-progress"]) == 0
    assert (run / "summary.json").is_file() and not (run / "episode_strip.png").exists()
    assert any("plant.render failed (RuntimeError: no display)" in r.getMessage() for r in caplog.records)

