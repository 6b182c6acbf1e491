"""Domain descriptions: a TOML file (or a :class:`DomainDescription`) that becomes a :class:`~qreason.task.Task`.

Everything the learner knows of a domain comes from its description; the learner itself names
no domain. The shipped descriptions live in ``qreason/domains/`` (``qreason domains`` lists
them); ``qreason train --domain FILE.toml`` reads any other. Loading validates every field and
raises :class:`~qreason.errors.InputError` with a one-line message that names the field
(``variables[0].observe: unknown name 'thta' ...``).

Schema (numbers may be written as constant expressions: ``"-pi"``, ``"radians(2)"``)::

    name = "pendulum"              # required; letters, digits, '_' and '-'
    description = "..."            # one line, shown by `qreason domains`
    dt_s = 0.05                    # control period in seconds (required)
    episode_steps = 200            # control steps per episode (required)

    [plant]                        # exactly one of `gymnasium` and `factory`
    gymnasium = "Pendulum-v1"      # a gymnasium id; its action space must be a Box
    factory = "pkg.module:Class"   # or a callable returning a qreason.task.Plant; registered in the
                                   # entry point group qreason.plants, or the file trusted (--trust)
    kwargs = {}                    # keyword arguments of gymnasium.make / the factory
    render = "pkg.module:draw"     # optional: observation -> RGB image (the run folder's strip)

    [[variables]]                  # the state variables, in column order
    name = "theta"
    unit = "rad"                   # radians are shown in degrees
    observe = "atan2(obs[1], obs[0])"   # from the plant's observation (default: obs[i], i its column)
    topology = "circular"          # circular (period high - low) | bounded (walls) | unbounded
    low = "-pi"                    # the range (required for circular and bounded)
    high = "pi"
    band = "radians(2)"            # a landmark counts as reached within this
    derivative = "theta_dot"       # the variable's time derivative: a variable or a dependent
    speed_limit = 8.0              # optional: the plant saturates this velocity here

    [[controls]]                   # the control variables, in the order of the plant's action vector
    name = "u"
    unit = "N m"
    low = -2.0
    high = 2.0
    neutral = 0.0                  # optional; above it is `inc`, below `dec`
    deadband = 0.0                 # optional
    effort = "quadratic"           # optional: using it costs; the executor applies the least control
                                   # that keeps each plan step on time (default "none": its limits)

    [induce]
    dependents = ["theta_ddot"]    # the variables to induce (each a derivative in a chain)
    conditional = ["theta", "theta_dot"]   # what the regions may depend on (default: every variable)

    [experiment]
    hold_s = [0.05, 0.5]           # random controls (uniform in the limits), each held this long
                                   # (uniform, s; default: 1 to 25 control periods)

    [initial]
    from = "observation"           # the start is abstracted from the first observation
    # from = "values"  with  values = { theta = "-pi", theta_dot = 0.0 }  (a fixed start)

    [goal]
    kind = "held"                  # reach the goal values and hold them
    values = { theta = 0.0, theta_dot = 0.0 }   # a variable left out is free
    hold_exit = { theta = "radians(15)", theta_dot = 2.0 }   # hysteresis: re-plan beyond it
    # or: kind = "reach" with region = { x = [0.45, inf] }: enter the region (others free); the
    # episode succeeds and ends there, and [success] takes no last_s or tolerance (qreason.goalfile)

    [success]                      # an episode succeeds when over its last `last_s` seconds
    last_s = 2.5                   # every listed variable stays within its tolerance of the goal
                                   # (default: the last third of the episode)
    tolerance = { theta = "radians(10)" }
    terminated = "failure"         # optional: an episode the plant ends early (gymnasium's
                                   # `terminated`) is a failure (a fail state) or a "success"
    terminated_step_reward = -13.8 # optional: each step left after such an end scores this
                                   # (default: the episode reward is the mean over the steps run)

    [learner]                      # optional: LearnerSettings fields this domain fixes
    discover_landmarks = false
    [execution]                    # optional: ExecutionSettings fields this domain fixes
    stuck_s = 1.0
    [reference]                    # optional: a trajectory drawn beside learned episodes
    file = "cartpole-reference.json"   # next to this file (`qreason bound --out DIR` writes one)

A circular topology is used *for measuring only* (the success criterion takes the short way
round); the learner discovers circularity from the traces. ``[learner]`` and ``[execution]``
replace the defaults of :class:`~qreason.learner.LearnerSettings` (see :func:`domain_settings`):
a value the caller set otherwise wins. The expression language (:class:`Expression`) allows
numbers, ``+ - * / // % **``, ``obs[i]``, ``pi``, ``tau``, ``e`` and the functions in
:data:`~qreason.expression.FUNCTIONS` (:mod:`qreason.expression`); it is parsed with :mod:`ast`
and interpreted, never evaluated as Python.

A factory plant's keyword arguments are the ``[plant] kwargs``, updated by the caller's overrides
(``qreason train --plant FIELD=VALUE``; see :mod:`qreason.description`).

>>> from qreason.domains import shipped_path
>>> d = load_description(shipped_path("pendulum"))
>>> d.domain.names, d.task_fields["success_steps"]
(('theta', 'theta_dot'), 50)
"""

from __future__ import annotations

import dataclasses
import re
import tomllib
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from qreason.defaults import MAX_EPISODE_STEPS
from qreason.description import REF, DescribedTask, DomainDescription, domain_settings, no_plant
from qreason.domain import ControlVariable, Domain, Variable
from qreason.errors import InputError
from qreason.estimator import check_sensor_noise
from qreason.expression import Expression, number
from qreason.goalfile import check_keys, parse_goal, table, variable_values
from qreason.io import decode_utf8
from qreason.records import ExecutionSettings, LearnerSettings

_TOPOLOGIES = ("circular", "bounded", "unbounded")

__all__ = ["parse_description", "description_from_text", "load_description", "load_task", "DescribedTask",
           "DomainDescription", "domain_settings"]


def _names(value: Any, where: str, known: Sequence[str]) -> tuple[str, ...]:
    if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
        raise InputError(f"{where}: expected a list of names, got {value!r}")
    for v in value:
        if v not in known:
            raise InputError(f"{where}: unknown variable {v!r}; known: {', '.join(known)}")
    return tuple(value)


def _variable(i: int, raw: Any) -> tuple[Variable, str | None, str | None, float | None, str]:
    where = f"variables[{i}]."
    if not isinstance(raw, dict):
        raise InputError(f"variables[{i}]: expected a table, got {raw!r}")
    check_keys(raw, ("name", "unit", "observe", "topology", "low", "high", "band", "derivative", "speed_limit"),
                where)
    name = raw.get("name")
    if not isinstance(name, str) or not name.isidentifier():
        raise InputError(f"{where}name: expected a name like theta_dot, got {name!r}")
    topology = raw.get("topology", "bounded" if "low" in raw or "high" in raw else "unbounded")
    if topology not in _TOPOLOGIES:
        raise InputError(f"{where}topology: expected one of {', '.join(_TOPOLOGIES)}, got {topology!r}")
    low = number(raw["low"], where + "low") if "low" in raw else None
    high = number(raw["high"], where + "high") if "high" in raw else None
    if topology != "unbounded" and (low is None or high is None):
        raise InputError(f"{where}topology: a {topology} variable needs both low and high")
    if low is not None and high is not None and not low < high:
        raise InputError(f"{where}high: {high} must be above low {low}")
    band = number(raw.get("band", 0.0), where + "band")
    if band < 0:
        raise InputError(f"{where}band: must be >= 0, got {band}")
    deriv = raw.get("derivative")
    if deriv is not None and (not isinstance(deriv, str) or not deriv.isidentifier()):
        raise InputError(f"{where}derivative: expected a variable name, got {deriv!r}")
    limit = number(raw["speed_limit"], where + "speed_limit") if "speed_limit" in raw else None
    if limit is not None and limit <= 0:
        raise InputError(f"{where}speed_limit: must be > 0, got {limit}")
    if low is not None and high is not None and band >= (high - low) / 2:
        raise InputError(f"{where}band: {band:g} must be below half the range {low:g}..{high:g}; the band is how "
                         "close to a landmark counts as reached")
    if limit is not None and band >= limit:
        raise InputError(f"{where}band: {band:g} must be below the speed_limit {limit:g}")
    observe = raw.get("observe")
    var = Variable(name, str(raw.get("unit", "")), low, high, band=band)
    return var, deriv, observe, limit, topology


def parse_description(data: Mapping[str, Any], source: str | None = None) -> DomainDescription:
    """Validate a parsed TOML document and build the description.

    :param data: the document (as :func:`tomllib.loads` gives it).
    :param source: the file it came from.
    :raises InputError: the first problem, naming the field.
    """
    check_keys(data, ("name", "description", "dt_s", "episode_steps", "plant", "variables", "controls", "induce",
                       "experiment", "initial", "goal", "success", "learner", "execution", "reference"), "")
    name = data.get("name")
    if not isinstance(name, str) or not re.fullmatch(r"[\w-]+", name):
        raise InputError(f"name: expected a short name of letters, digits, '_' and '-', got {name!r}")
    if "dt_s" not in data:
        raise InputError("dt_s: missing (the control period in seconds)")
    dt_s = number(data["dt_s"], "dt_s")
    if dt_s <= 0:
        raise InputError(f"dt_s: must be > 0, got {dt_s}")
    steps = data.get("episode_steps", None)
    if not isinstance(steps, int) or isinstance(steps, bool) or not 2 <= steps <= MAX_EPISODE_STEPS:
        raise InputError(f"episode_steps: expected a whole number from 2 to {MAX_EPISODE_STEPS:,}, got {steps!r}")
    induce = table(data, "induce", "", required=True)
    check_keys(induce, ("dependents", "conditional"), "induce.")
    dependents = induce.get("dependents")
    if not isinstance(dependents, list) or not dependents or not all(isinstance(d, str) for d in dependents):
        raise InputError(f"induce.dependents: expected a non-empty list of names, got {dependents!r}")
    raw_vars = data.get("variables")
    if not isinstance(raw_vars, list) or not raw_vars:
        raise InputError("variables: expected at least one [[variables]] table")
    parsed = [_variable(i, raw) for i, raw in enumerate(raw_vars)]
    variables = tuple(p[0] for p in parsed)
    names = [v.name for v in variables]
    if len(set(names)) != len(names):
        raise InputError(f"variables: names must be unique, got {names}")
    for d in dependents:
        if d in names:
            raise InputError(f"induce.dependents: {d!r} is observed; a dependent is induced (e.g. theta_ddot), "
                             "the derivative of an observed velocity")
    derivatives = []
    for i, (var, deriv, *_rest) in enumerate(parsed):
        if deriv is None:
            continue
        if deriv not in names and deriv not in dependents:
            raise InputError(f"variables[{i}].derivative: {var.name}' = {deriv} names neither a variable nor a "
                             f"dependent; variables: {', '.join(names)}; dependents: {', '.join(dependents)}")
        derivatives.append((var.name, deriv))
    for d in dependents:
        if not any(y == d for _, y in derivatives):
            raise InputError(f"induce.dependents: {d!r} is no variable's derivative (variables[i].derivative)")
    conditional = _names(induce.get("conditional", names), "induce.conditional", names)
    observe = None
    if any(p[2] is not None for p in parsed) or "gymnasium" in table(data, "plant", ""):
        observe = tuple(Expression(p[2] if p[2] is not None else f"obs[{i}]", f"variables[{i}].observe")
                        for i, p in enumerate(parsed))
    controls = _controls(data.get("controls"))
    initial = _initial(table(data, "initial", "", required=True), variables)
    spec = parse_goal(table(data, "goal", "", required=True), table(data, "success", ""), variables, dt_s, steps)
    experiment = table(data, "experiment", "")
    check_keys(experiment, ("hold_s",), "experiment.")
    hold = experiment.get("hold_s", [dt_s, 25 * dt_s])
    if not (isinstance(hold, list) and len(hold) == 2):
        raise InputError(f"experiment.hold_s: expected [shortest, longest] in seconds, got {hold!r}")
    hold_s = (number(hold[0], "experiment.hold_s[0]"), number(hold[1], "experiment.hold_s[1]"))
    if not 0 < hold_s[0] <= hold_s[1]:
        raise InputError(f"experiment.hold_s: need 0 < shortest <= longest, got {list(hold_s)}")
    domain = Domain(variables, tuple(derivatives), controls, initial=initial, goal=spec.goal, dt_s=dt_s,
                    reach=spec.reach)
    plant = _plant(table(data, "plant", "", required=True))
    task_fields = {
        "name": name, "dependents": tuple(dependents), "conditional": conditional,
        "speed_limits": {p[0].name: p[3] for p in parsed if p[3] is not None}, "episode_steps": steps,
        "experiment_hold_s": hold_s, "hold_exit": spec.hold_exit, "success_steps": spec.success_steps,
        "success_tolerance": spec.tolerance, "measure_wrapped": tuple(p[0].name for p in parsed if p[4] == "circular"),
        "termination": spec.termination, "terminated_step_reward": spec.step_reward,
    }
    summary = data.get("description", "")
    if not isinstance(summary, str):
        raise InputError(f"description: expected one line of text, got {summary!r}")
    settings = _settings(data)
    check_sensor_noise(settings.get("learner", {}).get("sensor_noise") or (), domain, "learner.sensor_noise")
    return DomainDescription(domain, observe, plant, task_fields, settings, source, summary.strip(),
                             reference=_reference(data, source))


def _reference(data: Mapping[str, Any], source: str | None) -> str | None:
    """``[reference] file``: a reference trajectory's path, relative to the description's folder."""
    ref = table(data, "reference", "")
    check_keys(ref, ("file",), "reference.")
    if not ref:
        return None
    file = ref.get("file")
    if not isinstance(file, str) or not file.endswith(".json"):
        raise InputError(f"reference.file: expected the name of a reference .json file (`qreason bound --out DIR` "
                         f"writes DIR/reference.json), got {file!r}")
    return str(Path(source).parent / file) if source else file


def _controls(raw: Any) -> tuple[ControlVariable, ...]:
    if not isinstance(raw, list) or not raw:
        raise InputError("controls: expected at least one [[controls]] table")
    out = []
    for i, c in enumerate(raw):
        where = f"controls[{i}]."
        if not isinstance(c, dict):
            raise InputError(f"controls[{i}]: expected a table, got {c!r}")
        check_keys(c, ("name", "unit", "low", "high", "neutral", "deadband", "effort"), where)
        if not isinstance(c.get("name"), str) or not c["name"].isidentifier():
            raise InputError(f"{where}name: expected a name like u, got {c.get('name')!r}")
        for key in ("low", "high"):
            if key not in c:
                raise InputError(f"{where}{key}: missing (the control's limit)")
        low, high = number(c["low"], where + "low"), number(c["high"], where + "high")
        if not low < high:
            raise InputError(f"{where}high: {high} must be above low {low}")
        neutral = number(c.get("neutral", 0.0), where + "neutral")
        if not low <= neutral <= high:
            raise InputError(f"{where}neutral: {neutral} lies outside [{low}, {high}]")
        deadband = number(c.get("deadband", 0.0), where + "deadband")
        try:  # its effort is checked by ControlVariable itself
            out.append(ControlVariable(c["name"], str(c.get("unit", "")), low, high, neutral, deadband,
                                       c.get("effort", "none")))
        except InputError as exc:
            raise InputError(f"{where}effort: {exc}") from exc
    return tuple(out)


def _initial(raw: Mapping[str, Any], variables: Sequence[Variable]) -> dict[str, float]:
    check_keys(raw, ("from", "values"), "initial.")
    kind = raw.get("from")
    if kind == "observation":
        if "values" in raw:
            raise InputError("initial.values: give no values when the start is from the first observation")
        return {}
    if kind == "values":
        return variable_values(raw.get("values"), "initial.values", variables)
    raise InputError(f"initial.from: expected 'observation' or 'values', got {kind!r}")


def _plant(raw: Mapping[str, Any]) -> dict[str, Any]:
    check_keys(raw, ("gymnasium", "factory", "kwargs", "render"), "plant.")
    if ("gymnasium" in raw) == ("factory" in raw):
        raise InputError("plant: give exactly one of gymnasium = 'Env-v0' and factory = 'module:callable'")
    if "gymnasium" in raw and not isinstance(raw["gymnasium"], str):
        raise InputError(f"plant.gymnasium: expected a gymnasium id, got {raw['gymnasium']!r}")
    if "factory" in raw and not (isinstance(raw["factory"], str) and REF.match(raw["factory"])):
        raise InputError(f"plant.factory: {raw['factory']!r} must read 'package.module:name'")
    if "render" in raw and not (isinstance(raw["render"], str) and REF.match(raw["render"])):
        raise InputError(f"plant.render: {raw['render']!r} must read 'package.module:name'")
    if not isinstance(raw.get("kwargs", {}), dict):
        raise InputError(f"plant.kwargs: expected a table, got {raw['kwargs']!r}")
    return dict(raw)


def _settings(data: Mapping[str, Any]) -> dict[str, dict[str, Any]]:
    out: dict[str, dict[str, Any]] = {}
    for key, cls in (("learner", LearnerSettings), ("execution", ExecutionSettings)):
        given = table(data, key, "")
        fields = {f.name: f.type if isinstance(f.type, str) else getattr(f.type, "__name__", str(f.type))
                  for f in dataclasses.fields(cls) if f.name not in ("seed", "execution", "rules_dir")}
        check_keys(given, list(fields), key + ".")
        for name, value in given.items():
            _check_type(value, fields[name], f"{key}.{name}")
        out[key] = dict(given)
    try:
        domain_settings(DescribedTask("probe", Domain((Variable("x"),)), no_plant, (), (), settings=out),
                        LearnerSettings())
    except (InputError, TypeError, ValueError) as exc:
        raise InputError(f"learner/execution: {exc}") from exc
    return out


def _check_type(value: Any, annotation: str, where: str) -> None:
    """Refuse a setting whose TOML type is not the field's (``true`` for a time, ``"no"`` for a flag)."""
    kinds = {part.strip() for part in annotation.split("|")} - {"None"}
    if "bool" in kinds:
        ok = isinstance(value, bool)
    elif "float" in kinds:
        ok = isinstance(value, int | float) and not isinstance(value, bool)
    elif "int" in kinds:
        ok = isinstance(value, int) and not isinstance(value, bool)
    elif any(k.startswith("tuple") for k in kinds):  # pairs: a table of numbers (sensor_noise)
        ok = isinstance(value, dict) and all(isinstance(v, int | float) and not isinstance(v, bool)
                                             for v in value.values())
        kinds = {"table"}
    else:
        ok = isinstance(value, str)
    if not ok:
        wanted = {"bool": "true or false", "float": "a number", "int": "a whole number", "str": "a string",
                  "table": "a table of numbers"}
        kind = next(k for k in ("bool", "float", "int", "table", "str") if k in kinds or k == "str")
        raise InputError(f"{where}: expected {wanted[kind]}, got {value!r}")


def load_description(path: str | Path, trust: bool = False) -> DomainDescription:
    """Read and validate a description file.

    :param path: the ``.toml`` file.
    :param trust: the user trusts the file: its ``[plant]`` may name any code to import and call
        (otherwise only the registered plants, :func:`qreason.description.registered_refs`).
    :raises InputError: a missing or unreadable file, bad TOML, or a bad field.
    """
    p = Path(path)
    try:
        data = p.read_bytes()
    except OSError as exc:
        raise InputError(f"cannot read domain description {p}: {exc.strerror}") from exc
    text = decode_utf8(data, p.name, bom=True)
    return description_from_text(text, str(p.resolve()), p.name, trust)


def description_from_text(text: str, source: str | None = None, label: str = "the description",
                          trust: bool = False) -> DomainDescription:
    """Validate a description given as TOML text (a file's, or the copy an exported controller carries).

    :param source: the file it came from (``None``: none; ``[reference] file`` then stays as written).
    :param label: what the one-line error names (``mine.toml``).
    :param trust: the user trusts it (see :func:`load_description`).
    :raises InputError: bad TOML, or a bad field.
    """
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"{label}: not valid TOML: {exc}") from exc
    try:
        return dataclasses.replace(parse_description(data, source), trusted=trust)
    except InputError as exc:
        raise InputError(f"{label}: {exc}") from exc


def load_task(path: str | Path) -> DescribedTask:
    """The task a description file describes.

    :param path: the ``.toml`` file.
    """
    return load_description(path).task()
