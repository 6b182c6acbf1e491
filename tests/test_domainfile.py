"""Domain descriptions: the expression language, validation (one-line errors naming the field), the
shipped descriptions, ``get_task``, ``qreason domains`` and ``qreason train --domain FILE.toml``."""

from __future__ import annotations

import ast
import importlib
import io
import json
import math
import subprocess
import sys
import tokenize
from pathlib import Path

import pytest

from qreason.cli import main
from qreason.domainfile import description_from_text, domain_settings, load_description, load_task
from qreason.domains import get_task, shipped_domains, shipped_path
from qreason.errors import InputError
from qreason.expression import Expression
from qreason.learner import Learner, LearnerSettings
from qreason.records import ExecutionSettings

PENDULUM = shipped_domains()["pendulum"].read_text(encoding="utf-8")


# -- the expression language ------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("text", "obs", "value"),
    [
        ("atan2(obs[1], obs[0])", [0.0, 1.0], math.pi / 2),
        ("-atan2(obs[1], obs[0])", [-1.0, 0.0], -math.pi),
        ("degrees(obs[2])", [0, 0, math.pi], 180.0),
        ("2 * pi - obs[0] ** 2 / 4 + 7 // 2 % 2", [2.0], 2 * math.pi - 1 + 1),
        ("sqrt(hypot(obs[0], obs[1]))", [3.0, 4.0], math.sqrt(5.0)),
        ("max(abs(-obs[0]), min(1, 2), radians(180))", [0.5], math.pi),
    ],
)
def test_expressions_evaluate(text, obs, value):
    assert Expression(text, "f")(obs) == pytest.approx(value)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("__import__('os').system('true')", "only the listed functions may be called"),
        ("__import__('os')", "unknown function '__import__'"),
        ("obs.__class__", "Attribute is not allowed"),
        ("(lambda: 1)()", "only the listed functions may be called"),
        ("open('x')", "unknown function 'open'"),
        ("obs[1:2]", "whole number"),
        ("obs[-1]", "whole number"),
        ("obs[0] if obs[1] else 1", "IfExp is not allowed"),
        ("'text'", "Constant is not allowed"),
        ("[x for x in obs]", "ListComp is not allowed"),
        ("atan2(y=1, x=2)", "keyword and starred arguments are not allowed"),
        ("atan2(*obs)", "keyword and starred arguments are not allowed"),
        ("thta + 1", "unknown name 'thta'"),
        ("obs", "must be indexed"),
        ("atan2(obs[1],", "not a valid expression"),
        ("True + 1", "Constant is not allowed"),
    ],
)
def test_unsafe_or_unknown_expressions_are_refused(text, message):
    with pytest.raises(InputError) as err:
        Expression(text, "variables[0].observe")
    assert message in str(err.value) and str(err.value).startswith("variables[0].observe: ")


def test_math_errors_name_the_field():
    with pytest.raises(InputError, match=r"variables\[1\].observe: 'sqrt\(obs\[0\]\)' failed"):
        Expression("sqrt(obs[0])", "variables[1].observe")([-1.0])


# -- validation: one-line errors naming the field -----------------------------------------------------
def _write(tmp_path: Path, text: str, name: str = "bad.toml") -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


@pytest.mark.parametrize(
    ("old", "new", "field"),
    [
        ('observe = "atan2(obs[1], obs[0])"', 'observe = "atan2(obs[1], cos_theta)"', "variables[0].observe"),
        ('observe = "obs[2]"', 'observe = "__import__(\'os\')"', "variables[1].observe"),
        ('derivative = "theta_ddot"', 'derivative = "theta_dddot"', "variables[1].derivative"),
        ('derivative = "theta_dot"', 'derivative = "omega"', "variables[0].derivative"),
        ("values = { theta = 0.0, theta_dot = 0.0 }", "values = { theta = 4.0, theta_dot = 0.0 }",
         "goal.values.theta"),
        ("values = { theta = 0.0, theta_dot = 0.0 }", "values = { phi = 0.0 }", "goal.values.phi"),
        ('topology = "circular"', 'topology = "round"', "variables[0].topology"),
        ("low = -2.0", "low = 3.0", "controls[0].high"),
        ('dependents = ["theta_ddot"]', 'dependents = ["theta_dot"]', "induce.dependents"),
        ('conditional = ["theta", "theta_dot"]', 'conditional = ["theta", "x"]', "induce.conditional"),
        ('tolerance = { theta = "radians(10)" }', 'tolerance = { theta = -1 }', "success.tolerance.theta"),
        ("last_s = 2.5", "last_s = 99", "success.last_s"),
        ('from = "observation"', 'from = "nowhere"', "initial.from"),
        ("hold_s = [0.05, 0.5]", "hold_s = [0.5, 0.05]", "experiment.hold_s"),
        ('gymnasium = "Pendulum-v1"', 'gymnasium = "Pendulum-v1"\nfactory = "sim.plant:CartPolePlant"', "plant"),
        ("discover_landmarks = false", "discover_landmark = false", "learner.discover_landmark"),
        ('bars_last = "next_step"', 'bars_last = "forever"', "bars_last"),
        ("band = 0.15", 'band = "radians(obs[0])"', "variables[1].band"),
        ("dt_s = 0.05", "dt_s = -0.05", "dt_s"),
        ('kind = "held"', 'kind = "terminal"', "goal.kind"),
        ("episode_steps = 200", "episode_steps = 200\nepisodes = 3", "episodes"),
    ],
)
def test_malformed_descriptions_give_one_line_errors_naming_the_field(tmp_path, capsys, old, new, field):
    assert PENDULUM.count(old) == 1, old
    path = _write(tmp_path, PENDULUM.replace(old, new))
    with pytest.raises(InputError) as err:
        load_description(path)
    message = str(err.value)
    assert "\n" not in message and message.startswith("bad.toml: ") and field in message
    assert main(["train", "--domain", str(path), "--out", str(tmp_path / "run"), "--no-progress"]) == 2
    line = capsys.readouterr().err.strip()
    assert len(line.splitlines()) == 1 and field in line
    assert not (tmp_path / "run").exists()


def test_bad_toml_and_missing_file_are_one_line_errors(tmp_path):
    with pytest.raises(InputError, match="not valid TOML"):
        load_description(_write(tmp_path, "name = \n"))
    with pytest.raises(InputError, match="cannot read domain description"):
        load_description(tmp_path / "none.toml")
    with pytest.raises(InputError, match="induce: missing"):
        load_description(_write(tmp_path, PENDULUM.split("[induce]")[0]))


def test_an_observation_index_beyond_the_environment_names_the_field(tmp_path):
    task = load_task(_write(tmp_path, PENDULUM.replace('observe = "obs[2]"', 'observe = "obs[3]"')))
    with pytest.raises(InputError, match=r"variables\[1\].observe: obs\[3\] is beyond the 3 values"):
        task.make_plant()


# -- the shipped descriptions -------------------------------------------------------------------------
def test_shipped_descriptions_and_get_task():
    assert {"cartpole", "pendulum"} <= set(shipped_domains())
    pendulum = get_task("pendulum")
    assert pendulum.name == "pendulum" and pendulum.domain.initial == {}  # the start is the first observation
    assert pendulum.success_steps == 50 and pendulum.measure_wrapped == ("theta",)
    assert pendulum.speed_limits == {"theta_dot": 8.0} and pendulum.experiment_hold_s == (0.05, 0.5)
    assert get_task(str(shipped_domains()["pendulum"])).domain == pendulum.domain
    with pytest.raises(InputError,
                       match="unknown domain 'nope'; shipped domains: cartpole, cartpole-rig, cartpole-track, "):
        get_task("nope")


def test_cartpole_comes_from_its_description_with_the_papers_values():
    task = get_task("cartpole")
    assert task == get_task("cartpole") or task.domain == get_task("cartpole").domain
    d = task.domain
    assert d.initial == {"theta": -math.pi, "theta_dot": 0.0} and d.goal == {"theta": 0.0, "theta_dot": 0.0}
    assert [v.band for v in d.variables] == [math.radians(2.0), 0.3] and d.dt_s == 0.02
    assert (d.controls[0].low, d.controls[0].high) == (-100.0, 100.0) and task.episode_steps == 300
    assert task.hold_exit == {"theta": math.radians(15.0), "theta_dot": 2.0}
    assert task.success_steps == 100 and task.success_tolerance == {"theta": math.radians(10.0)}
    assert task.speed_limits == {"theta_dot": 2 * math.pi} and task.experiment_hold_s == (0.02, 0.5)
    assert domain_settings(task, LearnerSettings(seed=4)) == LearnerSettings(seed=4)  # it fixes nothing


def test_cartpole_from_its_description_balances_in_the_first_planned_episode():
    learner = Learner(get_task("cartpole"), LearnerSettings(seed=1))
    rewards = [learner.run_episode() for _ in range(4)]
    assert rewards[-1].kind == "planned" and rewards[-1].balanced
    assert rewards[-1].reward == pytest.approx(-1.75, abs=0.05)


def _code_without_docstrings(source: str) -> str:
    """The source with docstrings and comments removed."""
    tree = ast.parse(source)
    lines = source.splitlines()
    for node in ast.walk(tree):
        body = getattr(node, "body", None)
        if isinstance(body, list) and body and isinstance(body[0], ast.Expr) and isinstance(
                getattr(body[0], "value", None), ast.Constant) and isinstance(body[0].value.value, str):
            for i in range(body[0].lineno - 1, body[0].end_lineno):
                lines[i] = ""
    tokens = tokenize.generate_tokens(io.StringIO("\n".join(lines) + "\n").readline)
    return " ".join(t.string for t in tokens if t.type != tokenize.COMMENT)


def test_the_learning_loop_names_no_domain():
    """Every qreason module the loop, the descriptions and the adapter import is free of the cart-pole."""
    probe = ("import sys, qreason.learner, qreason.domainfile, qreason.gym_adapter\n"
             "print('\\n'.join(m.__file__ for n, m in sys.modules.items() if n.startswith('qreason')))")
    files = subprocess.run([sys.executable, "-c", probe], check=True, capture_output=True, text=True).stdout.split()
    assert len(files) > 15
    for file in files:
        code = _code_without_docstrings(Path(file).read_text(encoding="utf-8")).lower()
        assert "cartpole" not in code and "cart-pole" not in code and "cart_pole" not in code, file
    for lp in (Path(importlib.import_module("qreason.asp").__file__).parent).glob("*.lp"):
        rules = "\n".join(line.split("%")[0] for line in lp.read_text(encoding="utf-8").splitlines()).lower()
        assert "cartpole" not in rules and "cart-pole" not in rules, lp.name


# -- settings the description fixes ----------------------------------------------------------------------
def test_description_settings_replace_defaults_only():
    task = get_task("pendulum")
    s = domain_settings(task, LearnerSettings(seed=3))
    assert s.seed == 3 and s.discover_landmarks is False
    assert s.execution.stuck_s == 1.0 and s.execution.bars_last == "next_step" and s.execution.bar_creeping
    mine = LearnerSettings(execution=ExecutionSettings(stuck_s=3.0))
    assert domain_settings(task, mine).execution.stuck_s == 3.0  # a value set otherwise wins


# -- the command line -------------------------------------------------------------------------------------
def test_qreason_domains_lists_and_shows(capsys, tmp_path):
    assert main(["domains"]) == 0
    out = capsys.readouterr().out
    assert "cartpole" in out and "pendulum" in out and "Pendulum-v1" in out
    assert main(["domains", "--show", "pendulum"]) == 0
    copy = _write(tmp_path, capsys.readouterr().out, "copy.toml")
    assert load_description(copy).domain == load_description(shipped_domains()["pendulum"]).domain
    assert main(["domains", "--show", "nope"]) == 2
    assert "unknown domain" in capsys.readouterr().err


def test_train_on_a_description_file_resumes_and_explains(tmp_path, capsys):
    path = _write(tmp_path, PENDULUM.replace('name = "pendulum"', 'name = "mypendulum"'), "mine.toml")
    full, part = tmp_path / "full", tmp_path / "part"
    assert main(["train", "--domain", str(path), "--episodes", "5", "--out", str(full), "--no-progress"]) == 0
    summary = json.loads((full / "summary.json").read_text())
    assert summary["settings"]["discover_landmarks"] is False  # the description's [learner] table
    assert summary["settings"]["execution"]["stuck_s"] == 1.0
    assert main(["train", "--domain", str(path), "--episodes", "4", "--out", str(part), "--no-progress"]) == 0
    assert main(["train", "--resume", str(part), "--episodes", "5", "--no-progress"]) == 0
    resumed = json.loads((part / "summary.json").read_text())
    assert resumed["episode_rewards"] == summary["episode_rewards"]
    assert main(["explain", str(full)]) == 0
    assert "theta_ddot = Q+(u)" in capsys.readouterr().out


def test_derivative_names_are_free(tmp_path):
    """A description naming the velocity and the acceleration as it likes (omega, alpha, not *_dot) learns as the
    shipped one: the same rewards, the samples and chains under the new names."""
    from qreason.domains import description_path
    from qreason.learner import Learner

    text = description_path("cartpole")[0].read_text(encoding="utf-8")
    text = text.replace("theta_ddot", "alpha").replace("theta_dot", "omega")
    text = text.replace('file = "cartpole-reference.json"', "")
    path = tmp_path / "renamed.toml"
    path.write_text(text, encoding="utf-8")
    renamed, shipped = Learner(get_task(path), LearnerSettings(seed=2)), Learner(get_task("cartpole"),
                                                                                  LearnerSettings(seed=2))
    rewards = [[learner.run_episode().reward for _ in range(5)] for learner in (renamed, shipped)]
    assert rewards[0] == rewards[1] and max(rewards[0][3:]) > -2.0  # balanced in a planned episode
    assert [(c.velocity, c.acceleration) for c in renamed.chains()] == [("omega", "alpha")]
    assert "alpha" in renamed.samples.names and "theta_ddot" not in renamed.samples.names


@pytest.mark.parametrize(("new", "message"), [
    ("sensor_noise = { thta = 0.01 }", "learner.sensor_noise.thta: not a variable"),
    ("sensor_noise = { theta_dot = 0.05 }", "learner.sensor_noise.theta_dot: given without its position theta"),
])
def test_sensor_noise_is_checked_when_the_description_loads(new, message):
    text = shipped_path("cartpole-rig").read_text(encoding="utf-8")
    old = next(line for line in text.splitlines() if line.startswith("sensor_noise"))
    with pytest.raises(InputError) as err:
        description_from_text(text.replace(old, new))
    assert message in str(err.value)
