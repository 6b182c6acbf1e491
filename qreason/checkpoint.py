"""A run's checkpoint, ``checkpoint.npz``: the learner's state in the safe format, no pickle.

After every episode the learner's state (its random generator's included) and the run's
``meta`` (how to rebuild its task: domain, plant, settings) are written atomically to
``checkpoint.npz`` (:mod:`qreason.safestate`: JSON for the structure, NPZ for the arrays, a
format version and a SHA-256). Loading one never imports or runs anything the file names: the
classes it may hold are the table :data:`ALLOWED` below. ``checkpoint.pkl``, the pickle of older
qreason versions, is refused: unpickling runs whatever code the file holds.

>>> # meta, state = load_checkpoint("runs/cartpole"); Learner.from_state(task, state)
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path
from typing import Any

from qreason import (
    acceleration,
    guard,
    linearhold,
    memory,
    model,
    pade,
    quantity,
    records,
    regions,
    samples,
    statespace,
    switching,
    transitions,
)
from qreason.errors import InputError
from qreason.io import atomic_path
from qreason.safestate import class_name, load_state, save_state

__all__ = ["CHECKPOINT", "OLD_CHECKPOINT", "ALLOWED", "DOMAIN_COPY", "save_checkpoint", "load_checkpoint",
           "store_domain", "through_file"]

CHECKPOINT = "checkpoint.npz"
OLD_CHECKPOINT = "checkpoint.pkl"

#: The classes a checkpoint (or an exported controller) may hold, by ``module.QualName``.
ALLOWED: dict[str, type] = {class_name(c): c for c in (
    acceleration.AccelerationField,
    acceleration.FieldSums,
    guard.Response,
    linearhold.LinearHold,
    memory.PlanMemory,
    model.Constraint, model.QualitativeModel, model.Region, model.VariableInfo,
    pade.PadeOptions, pade.PadeResult,
    quantity.QValue, quantity.QuantitySpace,
    records.EpisodeSummary, records.EpisodeTrace, records.ExecutionSettings, records.LearnerSettings,
    records.PlanRecord,
    regions.Induction, regions.InductionSettings, regions.TreeOptions,
    samples.Samples,
    statespace.StateSpace,
    switching.Bisection, switching.SwitchingLandmark,
    transitions.Action, transitions.TransitionTable,
)}
#: The names some of these classes had in the files of earlier versions (before qreason.inductionsettings).
RENAMED: dict[str, type] = {"qreason.regions.InductionSettings": regions.InductionSettings,
                            "qreason.regions.TreeOptions": regions.TreeOptions}
ALLOWED.update(RENAMED)


def _version() -> str:
    from qreason.version import __version__

    return __version__


def save_checkpoint(learner: Any, out: str | os.PathLike[str], meta: dict[str, Any]) -> Path:
    """Write ``learner.state()`` and ``meta`` (how to rebuild its task) to ``out/checkpoint.npz``, atomically."""
    path = Path(out) / CHECKPOINT
    with atomic_path(path) as tmp:
        save_state(tmp, {"meta": meta, "learner": learner.state()}, kind="checkpoint", allowed=ALLOWED,
                   meta={"qreason": _version()})
    stale = Path(out) / OLD_CHECKPOINT
    if stale.exists():  # a pickle left by an older version would only mislead
        stale.unlink()
    return path


def load_checkpoint(folder: str | os.PathLike[str], option: str = "--resume") -> tuple[dict[str, Any], dict[str, Any]]:
    """``(meta, learner state)`` of a run folder; :class:`InputError` if it has no trustworthy checkpoint.

    :param folder: the run folder.
    :param option: the command-line option that named it (for the error message).
    """
    path = Path(folder) / CHECKPOINT
    if not path.is_file():
        if (Path(folder) / OLD_CHECKPOINT).is_file():
            raise InputError(f"{folder} holds only {OLD_CHECKPOINT}, the pickle format of older qreason versions, "
                             "which is never loaded (unpickling can run code); train the run again")
        raise InputError(f"{folder} holds no {CHECKPOINT}: not the folder of a `qreason train` run that finished an "
                         f"episode; {option} takes such a folder")
    data = load_state(path, kind="checkpoint", allowed=ALLOWED)
    if not (isinstance(data, dict) and isinstance(data.get("meta"), dict) and isinstance(data.get("learner"), dict)):
        raise InputError(f"{path} is not a qreason checkpoint (no meta and learner state); start a new run instead")
    meta = data["meta"]
    if meta.get("domain_file"):  # the run's own copy of its description, wherever the folder now is
        meta = {**meta, "domain": str(_domain_copy(Path(folder), meta))}
    return meta, data["learner"]


DOMAIN_COPY = "domain.toml"


def store_domain(folder: str | os.PathLike[str], source: str | os.PathLike[str], meta: dict[str, Any]) -> None:
    """Copy a run's domain description into its folder and note it (and its SHA-256) in ``meta``.

    The run then resumes, explains and exports from its own copy: the folder may move to another
    machine, and an edit to the original file after the run started changes nothing.
    """
    text = Path(source).read_bytes()
    with atomic_path(Path(folder) / DOMAIN_COPY) as tmp:
        tmp.write_bytes(text)
    meta["domain_file"] = DOMAIN_COPY
    meta["domain_sha256"] = hashlib.sha256(text).hexdigest()


def _domain_copy(folder: Path, meta: dict[str, Any]) -> Path:
    path = folder / str(meta["domain_file"])
    if path.name != str(meta["domain_file"]) or not path.is_file():
        raise InputError(f"{folder} lacks {meta['domain_file']}, the copy of the domain description its run used; "
                         "restore it from the run's original folder")
    if hashlib.sha256(path.read_bytes()).hexdigest() != meta.get("domain_sha256"):
        raise InputError(f"{path} was edited after the run started (its SHA-256 differs from the checkpoint's); "
                         "restore it, or train a new run on the edited description")
    return path


def through_file(state: dict[str, Any]) -> dict[str, Any]:
    """``state`` written to and read back from the checkpoint format in memory: what a checkpoint gives back."""
    import io

    buf = io.BytesIO()
    save_state(buf, state, kind="checkpoint", allowed=ALLOWED)
    result = load_state(buf, kind="checkpoint", allowed=ALLOWED)
    assert isinstance(result, dict)
    return result
