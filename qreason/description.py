"""A parsed domain description and the task it becomes: the plant it builds, the settings it fixes.

:class:`DomainDescription` is what :func:`qreason.domainfile.parse_description` makes of a TOML
file; :meth:`DomainDescription.task` turns it into the :class:`DescribedTask` the learner learns
from. A factory plant's keyword arguments are the ``[plant] kwargs``, updated by the caller's
overrides (``qreason train --plant FIELD=VALUE``). A plant with a ``describe()`` method reports
the numbers it fixes (``dt_s``, ``episode_steps``, ``controls`` name -> ``(low, high)``,
``speed_limits`` velocity -> cap); they replace the description's, so a changed plant (a shorter
step, a weaker motor) keeps the domain true to it. ``render`` is then called with the same keyword
arguments as the factory (``render(obs, **kwargs)``). :func:`domain_settings` applies the
description's ``[learner]`` and ``[execution]`` tables to a run's settings.

A description is data, except the code it names: ``factory``, ``render`` and a gymnasium id's
``module:`` prefix are imported and called. Only references registered as entry points of the
group ``qreason.plants`` (installed packages: the shipped plants are registered by qreason's own
``pyproject.toml``) are imported from a description as it comes; any other reference is refused in
one line unless the description was loaded with ``trust=True`` (``--trust`` on the command line).

>>> # task = load_description("cartpole.toml").task({"pole_length_m": 2.0})
"""

from __future__ import annotations

import dataclasses
import functools
import importlib
import math
import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from qreason.defaults import MAX_EPISODE_STEPS
from qreason.domain import Domain
from qreason.errors import InputError
from qreason.expression import Expression
from qreason.records import LearnerSettings
from qreason.task import Plant, Task

__all__ = ["REF", "PLANTS_GROUP", "registered_refs", "untrusted", "check_gym_id", "resolve_ref", "DescribedTask",
           "DomainDescription", "domain_settings", "no_plant"]

#: A ``package.module:name`` reference (a plant factory, a render function).
REF = re.compile(r"^[A-Za-z_][\w.]*:[A-Za-z_]\w*$")

#: The entry point group of the plant factories and render functions a description may name
#: without ``--trust`` (``[project.entry-points."qreason.plants"]`` in a package's pyproject).
PLANTS_GROUP = "qreason.plants"


def registered_refs() -> frozenset[str]:
    """The ``package.module:name`` references registered in the :data:`PLANTS_GROUP` entry points."""
    from importlib.metadata import entry_points

    return frozenset(ep.value.replace(" ", "") for ep in entry_points(group=PLANTS_GROUP))


def untrusted(where: str, what: str) -> InputError:
    """The one-line refusal of code a description names that is neither registered nor trusted."""
    return InputError(f"{where}: {what} is not a registered plant (entry point group {PLANTS_GROUP!r}) and a "
                      "description from a file runs no other code; pass --trust if you trust this file "
                      "(trust=True from Python)")


def check_gym_id(env_id: str, trusted: bool) -> None:
    """Refuse a gymnasium id ``module:Env-v0`` whose module is neither trusted nor a registered package.

    :param env_id: the id; one without ``module:`` names a registered environment and imports nothing.
    :param trusted: the description is trusted.
    :raises InputError: the module would be imported without trust.
    """
    module, sep, _ = env_id.partition(":")
    if not sep or trusted:
        return
    packages = {ref.partition(":")[0].split(".")[0] for ref in registered_refs()}
    if module.split(".")[0] not in packages:
        raise untrusted("plant.gymnasium", f"the module {module!r} of {env_id!r}")


def resolve_ref(ref: str, where: str, trusted: bool = False) -> Any:
    """The object a ``package.module:name`` reference names.

    :param ref: the reference.
    :param where: the field it comes from.
    :param trusted: import any reference (the user trusts the description); otherwise only the
        :func:`registered_refs`.
    :raises InputError: a malformed, unregistered (without trust) or unimportable reference.
    """
    if not isinstance(ref, str) or not REF.match(ref):
        raise InputError(f"{where}: {ref!r} must read 'package.module:name'")
    if not trusted and ref not in registered_refs():
        raise untrusted(where, repr(ref))
    module, _, name = ref.partition(":")
    try:
        return getattr(importlib.import_module(module), name)
    except (ImportError, AttributeError) as exc:
        raise InputError(f"{where}: cannot import {ref!r}: {exc}") from exc


@dataclass(frozen=True)
class DescribedTask(Task):
    """A :class:`Task` built from a description, with the settings the description fixes.

    :param settings: ``{"learner": {...}, "execution": {...}}``: fields of
        :class:`~qreason.records.LearnerSettings` and :class:`~qreason.records.ExecutionSettings`.
    :param source: the description file it was read from (``None``: built in Python).
    :param reference: a reference trajectory file drawn beside learned episodes (``[reference]``;
        ``None`` on a plant changed by ``--plant``, which the reference was not computed for).
    :param observe: the description's expressions that map a plant observation to the variables
        (``None``: the plant reports the variables); a :class:`~qreason.controller.Controller`
        applies them to the raw observations of the environment it is given.
    """

    settings: Mapping[str, Mapping[str, Any]] = field(default_factory=dict)
    source: str | None = None
    observe: tuple[Expression, ...] | None = None
    reference: str | None = None


@dataclass(frozen=True)
class DomainDescription:
    """A parsed, validated domain description (the TOML file's content).

    :param domain: variables, chains, controls, initial and goal values, ``dt_s``.
    :param observe: one expression per variable (``None``: the plant reports the variables).
    :param plant: the ``[plant]`` table.
    :param task_fields: the remaining :class:`Task` fields.
    :param settings: the ``[learner]`` and ``[execution]`` tables.
    :param source: the file it was read from.
    :param summary: the one-line ``description``.
    :param reference: ``[reference] file``, resolved against the description's folder.
    :param trusted: the user trusts the file: its plant factory and render may name any code
        (otherwise only :func:`registered_refs`).
    """

    domain: Domain
    observe: tuple[Expression, ...] | None
    plant: Mapping[str, Any]
    task_fields: Mapping[str, Any]
    settings: Mapping[str, Mapping[str, Any]]
    source: str | None = None
    summary: str = ""
    reference: str | None = None
    trusted: bool = False

    def plant_kwargs(self, overrides: Mapping[str, Any] | None = None) -> dict[str, Any]:
        """The plant's keyword arguments: ``[plant] kwargs`` updated by ``overrides``."""
        return {**dict(self.plant.get("kwargs", {})), **dict(overrides or {})}

    def make_plant(self, overrides: Mapping[str, Any] | None = None) -> Plant:
        """A fresh plant: a gymnasium environment through the adapter, or the factory's plant.

        :param overrides: keyword arguments that update the description's ``[plant] kwargs``.
        """
        kwargs = self.plant_kwargs(overrides)
        if "gymnasium" in self.plant:
            from qreason.gym_adapter import GymPlant, make_env

            check_gym_id(str(self.plant["gymnasium"]), self.trusted)
            env = make_env(self.plant["gymnasium"], self.task_fields["episode_steps"], **kwargs)
            return GymPlant(env, self.domain, self.observe, dict(self.task_fields["speed_limits"]))
        factory = resolve_ref(self.plant["factory"], "plant.factory", self.trusted)
        if not callable(factory):
            raise InputError(f"plant.factory: {self.plant['factory']!r} is not callable; name a class or function "
                             "that returns the plant")
        plant = factory(**kwargs)
        if self.observe is None:
            return plant
        from qreason.gym_adapter import ObservedPlant

        return ObservedPlant(plant, self.observe)

    def task(self, overrides: Mapping[str, Any] | None = None) -> DescribedTask:
        """The :class:`Task` the learner learns from.

        :param overrides: plant keyword arguments that update the description's ``[plant] kwargs``
            (a changed plant). When there are any keyword arguments at all, the plant is built once
            to check them and to read what it ``describe()`` s; without any, the description's
            numbers stand as written.
        :raises InputError: the plant refuses its keyword arguments, fails to build, or describes
            numbers the description cannot take.
        """
        render_ref = self.plant.get("render")
        render = resolve_ref(render_ref, "plant.render", self.trusted) if render_ref else None
        if render is not None and not callable(render):
            raise InputError(f"plant.render: {render_ref!r} is not callable; name a function observation -> image")
        kwargs = self.plant_kwargs(overrides)
        domain, fields = self.domain, dict(self.task_fields)
        if kwargs:
            where = "--plant" if overrides else "plant.kwargs"
            try:
                probe = self.make_plant(overrides)
            except InputError as exc:  # already one line (an unknown gymnasium id, a bad factory reference)
                raise InputError(f"{where}: {exc}") from exc
            except (TypeError, ValueError) as exc:
                raise InputError(f"{where}: the {self.domain_name} plant refuses {_show(kwargs)} ({exc}); "
                                 "give FIELD=VALUE pairs it takes") from exc
            except Exception as exc:  # a user's factory: whatever it raises is reported in one line
                raise InputError(f"{where}: building the {self.domain_name} plant with {_show(kwargs)} failed: "
                                 f"{type(exc).__name__}: {exc}") from exc
            try:
                domain, fields = _described(probe, domain, fields, where)
            finally:
                close = getattr(probe, "close", None)
                if callable(close):
                    close()
            if render is not None and "factory" in self.plant:
                render = functools.partial(render, **kwargs)
        return DescribedTask(
            domain=domain, make_plant=functools.partial(self.make_plant, dict(overrides or {})),
            settings=self.settings, source=self.source, render=render, observe=self.observe,
            reference=None if overrides else self.reference, **fields,
        )

    def registered_only(self) -> bool:
        """Whether the ``[plant]`` names only code installed packages register (built without trust)."""
        refs = [self.plant[k] for k in ("factory", "render") if k in self.plant]
        if not set(refs) <= registered_refs():
            return False
        try:
            check_gym_id(str(self.plant.get("gymnasium", "")), trusted=False)
        except InputError:
            return False
        return True

    def data_task(self, why: str) -> DescribedTask:
        """The task without its plant: nothing the ``[plant]`` names is imported or called; building
        the plant is refused with the one-line ``why``."""

        def refuse(*_args: Any, **_kwargs: Any) -> Plant:
            raise InputError(why)

        return dataclasses.replace(dataclasses.replace(self, plant={}).task(), make_plant=refuse)

    def safe_task(self, overrides: Mapping[str, Any] | None, why: str) -> DescribedTask:
        """:meth:`task` when the description is trusted or names only registered code, else
        :meth:`data_task` (someone else's description: its plant is refused with ``why``)."""
        if self.trusted or self.registered_only():
            return self.task(overrides or None)
        return self.data_task(why)

    @property
    def domain_name(self) -> str:
        """The description's ``name``."""
        return str(self.task_fields["name"])


def _show(kwargs: Mapping[str, Any]) -> str:
    return ", ".join(f"{k}={v!r}" for k, v in kwargs.items())


def _described(plant: Any, domain: Domain, fields: dict[str, Any], where: str) -> tuple[Domain, dict[str, Any]]:
    """The domain and task fields with the numbers a plant's ``describe()`` reports put in."""
    describe = getattr(plant, "describe", None)
    if not callable(describe):
        return domain, fields
    bad = f"{where}: the plant's describe() "
    try:
        spec = describe()
    except Exception as exc:  # a user's plant: whatever it raises is reported in one line
        raise InputError(f"{bad}failed: {type(exc).__name__}: {exc}") from exc
    if not isinstance(spec, Mapping):
        raise InputError(f"{bad}must return a table, got {spec!r}")
    known = ("dt_s", "episode_steps", "controls", "speed_limits", "terminated_step_reward")
    unknown_keys = sorted(set(spec) - set(known))
    if unknown_keys:
        raise InputError(f"{bad}gives {unknown_keys[0]!r}; it may give {', '.join(known)}")
    limits = spec.get("controls", {})
    caps = spec.get("speed_limits", {})
    if not isinstance(limits, Mapping) or not isinstance(caps, Mapping):
        raise InputError(f"{bad}controls and speed_limits must be tables, got {limits!r} and {caps!r}")
    velocities = set(domain.velocities())
    unknown = sorted(set(limits) - {c.name for c in domain.controls}) + sorted(set(caps) - velocities)
    if unknown:
        raise InputError(f"{bad}describes {unknown[0]!r}, which the description names as no control or velocity")
    controls = []
    for c in domain.controls:
        if c.name not in limits:
            controls.append(c)
            continue
        pair, named = limits[c.name], f"{bad}controls.{c.name}"
        low, high = (_finite(v, named) for v in _pair(pair, named))
        if not low <= c.neutral <= high or not low < high:
            raise InputError(f"{bad}controls.{c.name}: need low < high around the neutral {c.neutral:g}, "
                             f"got {list(pair)!r}")
        controls.append(dataclasses.replace(c, low=low, high=high))
    dt_s = _finite(spec.get("dt_s", domain.dt_s), f"{bad}dt_s", positive=True)
    domain = dataclasses.replace(domain, controls=tuple(controls), dt_s=dt_s)
    speed = {k: _finite(v, f"{bad}speed_limits.{k}", positive=True) for k, v in caps.items()}
    fields = {**fields, "speed_limits": {**dict(fields["speed_limits"]), **speed}}
    if "terminated_step_reward" in spec:
        fields["terminated_step_reward"] = _finite(spec["terminated_step_reward"], f"{bad}terminated_step_reward")
    if "episode_steps" in spec:
        steps = spec["episode_steps"]
        if (isinstance(steps, bool) or not isinstance(steps, int | float) or not math.isfinite(steps)
                or steps != int(steps) or not 2 <= steps <= MAX_EPISODE_STEPS):
            raise InputError(f"{bad}episode_steps must be a whole number from 2 to {MAX_EPISODE_STEPS:,}, "
                             f"got {steps!r}")
        fields["episode_steps"] = int(steps)
    return domain, fields


def _pair(value: Any, where: str) -> tuple[Any, Any]:
    if not isinstance(value, list | tuple) or len(value) != 2:
        raise InputError(f"{where}: expected (low, high), got {value!r}")
    return value[0], value[1]


def _finite(value: Any, where: str, positive: bool = False) -> float:
    """``value`` as a finite float (and > 0 when ``positive``), or a one-line error naming ``where``."""
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value) or (
            positive and value <= 0):
        raise InputError(f"{where}: expected a {'positive' if positive else 'finite'} number, got {value!r}")
    return float(value)


def no_plant() -> Plant:
    """A plant factory for a task that is never run (it refuses)."""
    raise InputError("a probe task has no plant")


def domain_settings(task: Task, settings: LearnerSettings) -> LearnerSettings:
    """``settings`` with the fields the task's
    description fixes, where ``settings`` still holds the default.

    :param task: the task (a plain :class:`Task` fixes nothing).
    :param settings: the run's settings.
    """
    fixed = getattr(task, "settings", None) or {}
    if not fixed:
        return settings
    learner_fixed, exec_fixed = dict(fixed.get("learner", {})), dict(fixed.get("execution", {}))
    default_l, default_e = type(settings)(), type(settings.execution)()
    execution = dataclasses.replace(settings.execution, **{
        k: v for k, v in exec_fixed.items() if getattr(settings.execution, k) == getattr(default_e, k)})
    changes = {k: v for k, v in learner_fixed.items() if getattr(settings, k) == getattr(default_l, k)}
    return dataclasses.replace(settings, execution=execution, **changes)
