"""Checkpoints: a run's whole state at a synchronisation time, written atomically, resumed bit for bit.

A checkpoint is one more tracker of the run loop (:class:`Checkpointer`).
At the end of a synchronisation window (the chemistry is then exactly at
the mechanics' time) it asks every stateful part of the run for its
``state()`` (the mechanics' displacements, fluid metric and ECM strain
history, the chemistry's fields, step controller and polarity latch, every
tracker's series) and writes them with the loop's step count to one file:
to a temporary name, flushed and fsynced, then renamed over the last one.
A run killed at any moment leaves either the previous checkpoint or the new
one, never a torn file.

Resuming builds the run as usual, refuses a checkpoint whose key (the
resolved configuration and the hash of the physics source) differs, calls
``restore`` on every part and continues the loop after the saved step: the
same operations in the same order on the same numbers, so the resumed run
ends bit-identical to the uninterrupted one (tests/test_checkpoint.py).
"""

from __future__ import annotations

import copy
import hashlib
import json
import os
import pickle
import tempfile
import time
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

from coupling.coupled import StepView
from coupling.output import owned_prefix, remove_orphans

#: default wall time between checkpoints (s) when no cycle count is given
EVERY_SECONDS = 300.0
FORMAT = 1


class Stateful(Protocol):
    def state(self) -> dict[str, Any]: ...

    def restore(self, state: Mapping[str, Any]) -> None: ...


class CheckpointError(ValueError):
    """A checkpoint that cannot be resumed here (another configuration or code, or unreadable)."""


class Attributes:
    """``state`` / ``restore`` for a part whose state is a few plain attributes (``CHECKPOINTED``)."""

    CHECKPOINTED: tuple[str, ...] = ()

    def state(self) -> dict[str, Any]:
        return {name: copy.deepcopy(getattr(self, name)) for name in self.CHECKPOINTED}

    def restore(self, state: Mapping[str, Any]) -> None:
        for name in self.CHECKPOINTED:
            setattr(self, name, copy.deepcopy(state[name]))


def run_key(resolved: Mapping[str, Any], physics_code: str) -> str:
    """What a checkpoint must match to be resumed: the resolved configuration and the physics code."""
    text = json.dumps({"config": resolved, "physics_code": physics_code, "format": FORMAT},
                      sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:20]


def checkpoint_path(out_root: Path, name: str) -> Path:
    """Where the run folder ``out_root/name`` keeps its checkpoint while it runs."""
    return Path(out_root) / f"{name}.checkpoint"


def write(path: Path, payload: dict[str, Any]) -> None:
    """Pickle ``payload`` to ``path`` atomically: temporary file, fsync, rename, fsync of the folder."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=owned_prefix(path), suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            pickle.dump(payload, f, protocol=pickle.HIGHEST_PROTOCOL)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    folder = os.open(path.parent, os.O_RDONLY)
    try:
        os.fsync(folder)
    finally:
        os.close(folder)


def load(path: Path, key: str) -> dict[str, Any]:
    """The checkpoint at ``path`` if it was written by a run with ``key``; else one clear error."""
    try:
        with open(path, "rb") as f:
            payload = pickle.load(f)
    except (OSError, pickle.UnpicklingError, EOFError, AttributeError, ImportError) as err:
        raise CheckpointError(f"{path}: not a readable checkpoint ({type(err).__name__}: {err})") from None
    if not isinstance(payload, dict) or payload.get("format") != FORMAT:
        raise CheckpointError(f"{path}: not a checkpoint of this version of llp")
    if payload["key"] != key:
        raise CheckpointError(f"{path}: written by a run with another configuration or code version "
                              f"(key {payload['key']}, this run {key}); remove it or run without --resume")
    return payload


@dataclass
class Checkpointer:
    """Writes the run's state at the first synchronisation time after every ``every_cycles`` cycles
    (or, with ``every_cycles`` None, after every ``every_seconds`` of wall time)."""

    path: Path
    key: str
    parts: Mapping[str, Stateful]
    steps_per_cycle: int
    total_steps: int
    every_cycles: int | None = None
    every_seconds: float = EVERY_SECONDS

    def __post_init__(self) -> None:
        self._last_step = 0
        self._last_time = time.monotonic()

    def start_at(self, step: int) -> None:
        """A resumed run: count the next interval from ``step``."""
        self._last_step = step

    def handle(self, v: StepView) -> None:
        if not v.end_of_window or v.k >= self.total_steps:
            return          # mid-window the chemistry is ahead of the mechanics; at the end, nothing to save
        if self.every_cycles is not None:
            due = v.k - self._last_step >= self.every_cycles * self.steps_per_cycle
        else:
            due = time.monotonic() - self._last_time >= self.every_seconds
        if due:
            write(self.path, {"format": FORMAT, "key": self.key, "step": v.k, "t_s": v.t,
                              "parts": {name: part.state() for name, part in self.parts.items()}})
            self._last_step, self._last_time = v.k, time.monotonic()

    def finalize(self) -> None:
        pass


def restore(payload: Mapping[str, Any], parts: Mapping[str, Stateful]) -> int:
    """Put every part back to the checkpoint's state; the step count to continue after."""
    saved = payload["parts"]
    if set(saved) != set(parts):
        raise CheckpointError(f"the checkpoint holds {sorted(saved)}, this run {sorted(parts)}")
    for name, part in parts.items():
        part.restore(saved[name])
    return int(payload["step"])


@dataclass(frozen=True)
class Checkpointing:
    """How a run checkpoints: where (None: never), how often, and whether it resumes from there."""

    path: Path | None = None
    every_cycles: int | None = None
    resume: bool = False

    def saved(self, key: str) -> dict[str, Any] | None:
        """The checkpoint to resume from: None when not resuming or when there is none yet."""
        if self.path is None or not self.resume or not self.path.exists():
            return None
        return load(self.path, key)

    def tracker(self, key: str, parts: Mapping[str, Stateful], steps_per_cycle: int, total_steps: int,
                start: int) -> Checkpointer | None:
        if self.path is None:
            return None
        remove_orphans(self.path, ".tmp")     # what a run killed while writing its checkpoint left
        writer = Checkpointer(self.path, key, parts, steps_per_cycle, total_steps, self.every_cycles)
        writer.start_at(start)
        return writer

    def done(self) -> None:
        """The run is complete and in place: its checkpoint is no longer needed."""
        if self.path is not None:
            self.path.unlink(missing_ok=True)
