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

The file is a magic line, one JSON header line (format, key, case, step,
simulated time, and the length and SHA-256 of the payload) and the pickled
payload.  Everything is checked before the payload is unpickled, so a torn,
truncated or damaged file, or one of another format, is refused in one line
(:class:`CheckpointError`) instead of failing somewhere inside ``pickle``.
The checksum guards against damage, not against tampering: a pickle can run
code when it is loaded, so a checkpoint is only as trustworthy as whoever
wrote it.

Resuming builds the run as usual, refuses a checkpoint whose key (the
resolved configuration and the hash of the physics source) differs, calls
``restore`` on every part and continues the loop after the saved step: the
same operations in the same order on the same numbers, so the resumed run
ends bit-identical to the uninterrupted one (tests/test_checkpoint.py).

A checkpoint holds hours of an interrupted run, so a run never overwrites or
deletes one it did not write: a run without ``--resume`` that finds one at
its path refuses, saying what it holds and how to continue or discard it.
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

from llpmodel.coupling.run.coupled import StepView
from llpmodel.coupling.files import owned_prefix, remove_orphans, shared
from llpmodel.coupling.run.output import without_sources

#: default wall time between checkpoints (s) when no cycle count is given
EVERY_SECONDS = 300.0
FORMAT = 2
SUFFIX = ".checkpoint"
MAGIC = b"LLP-CHECKPOINT\n"
#: the header's fields and their JSON types: what a checkpoint holds, readable without unpickling it
HEADER = {"format": int, "key": str, "case": str, "step": int, "t_s": float, "payload_sha256": str,
          "payload_bytes": int}
#: more than any header's length (a few hundred bytes): a damaged file is not read whole to find a newline
HEADER_BYTES = 4096
#: the fields the payload repeats, so that a header damaged into other valid values is caught
REPEATED = ("format", "key", "case", "step", "t_s")


class Stateful(Protocol):
    def state(self) -> dict[str, Any]: ...

    def restore(self, state: Mapping[str, Any]) -> None: ...


class CheckpointError(ValueError):
    """A checkpoint that cannot be resumed here (another configuration, code or format, or damaged),
    or one in the way of a run that does not resume it."""


class Attributes:
    """``state`` / ``restore`` for a part whose state is a few plain attributes (``CHECKPOINTED``)."""

    CHECKPOINTED: tuple[str, ...] = ()

    def state(self) -> dict[str, Any]:
        return {name: copy.deepcopy(getattr(self, name)) for name in self.CHECKPOINTED}

    def restore(self, state: Mapping[str, Any]) -> None:
        for name in self.CHECKPOINTED:
            setattr(self, name, copy.deepcopy(state[name]))


def run_key(resolved: Mapping[str, Any], physics_code: str) -> str:
    """What a checkpoint must match to be resumed: the resolved configuration (less where its case files
    lay, as :func:`output.same_numbers` reads it) and the physics code."""
    text = json.dumps({"config": without_sources(resolved), "physics_code": physics_code, "format": FORMAT},
                      sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:20]


def checkpoint_path(out_root: Path, name: str) -> Path:
    """Where the run folder ``out_root/name`` keeps its checkpoint while it runs."""
    return Path(out_root) / f"{name}{SUFFIX}"


def case_of(path: Path) -> str:
    """The case whose checkpoint ``path`` is (see :func:`checkpoint_path`)."""
    return path.name.removesuffix(SUFFIX)


def _header_line(header: Mapping[str, Any]) -> bytes:
    """The one canonical spelling of ``header``: a header spelt any other way is damaged."""
    return json.dumps(header, sort_keys=True, separators=(",", ":"), allow_nan=False).encode()


def write(path: Path, payload: dict[str, Any]) -> None:
    """Write ``payload`` (``REPEATED`` fields and ``parts``) to ``path`` with its header, atomically:
    temporary file, fsync, rename, fsync of the folder."""
    data = pickle.dumps(payload, protocol=pickle.HIGHEST_PROTOCOL)
    header = {name: payload[name] for name in REPEATED} | {
        "payload_sha256": hashlib.sha256(data).hexdigest(), "payload_bytes": len(data)}
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=owned_prefix(path), suffix=".tmp")
    try:
        shared(fd)
        with os.fdopen(fd, "wb") as f:
            f.write(MAGIC + _header_line(header) + b"\n")
            f.write(data)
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


def _one_line(err: BaseException) -> str:
    """``err`` on one line: every refusal reaches the command line as a single ``llp: error:`` line."""
    return f"{type(err).__name__}: {' '.join(str(err).split())}"


def _unreadable(path: Path, why: str) -> CheckpointError:
    """The refusal of a file that is not an intact checkpoint: nothing in it can be used, so discard it."""
    return CheckpointError(f"{path}: not a readable checkpoint ({why}); remove it to start anew")


def _read(path: Path) -> tuple[dict[str, Any], bytes]:
    """The header of the checkpoint at ``path`` and its payload's bytes, both checked (format,
    fields, canonical spelling, length, SHA-256), the payload not unpickled."""
    try:
        with open(path, "rb") as f:
            header = _header(path, f.read(len(MAGIC)), f.readline(HEADER_BYTES))
            payload = f.read()             # only once the header is known good: the payload is megabytes
    except OSError as err:
        raise _unreadable(path, _one_line(err)) from None
    if len(payload) != header["payload_bytes"]:
        raise _unreadable(path, f"its payload has {len(payload)} bytes, its header says "
                                f"{header['payload_bytes']}: truncated or damaged")
    if hashlib.sha256(payload).hexdigest() != header["payload_sha256"]:
        raise _unreadable(path, "its payload does not match its header's checksum: damaged")
    return header, payload


def _header(path: Path, magic: bytes, line: bytes) -> dict[str, Any]:
    """The header a checkpoint's first two lines spell, checked."""
    if magic != MAGIC:
        if magic.startswith(pickle.PROTO):          # how every pickle of protocol 2 or later begins
            raise CheckpointError(f"{path}: a checkpoint written by an older llp (format 1, a bare pickle), "
                                  "which this one cannot resume; remove it to start anew")
        raise _unreadable(path, "it does not begin as an llp checkpoint")
    try:
        header = json.loads(line.decode())
    except (ValueError, RecursionError):           # UnicodeDecodeError and JSONDecodeError are ValueErrors
        header = None
    if not line.endswith(b"\n") or not isinstance(header, dict):
        raise _unreadable(path, "its header is damaged")
    version = header.get("format")
    if type(version) is int and version != FORMAT:
        age = "an older" if version < FORMAT else "a newer"
        raise CheckpointError(f"{path}: a checkpoint written by {age} llp (format {version}, this llp reads "
                              f"{FORMAT}), which this one cannot resume; remove it to start anew")
    try:
        canonical = _header_line(header) + b"\n"
    except ValueError:             # a time that overflowed to infinity: no checkpoint has one
        canonical = None
    if (set(header) != set(HEADER) or any(type(header[name]) is not kind for name, kind in HEADER.items())
            or not all(v.isprintable() for v in header.values() if isinstance(v, str))
            or canonical != line):
        raise _unreadable(path, "its header is damaged")
    return header


def _holds(header: Mapping[str, Any]) -> str:
    """What a checkpoint holds, in words."""
    t = header["t_s"]
    return f"case {header['case']} at t = {t:g} s ({t / 3600:.2f} h simulated, step {header['step']})"


def describe(path: Path) -> dict[str, Any]:
    """The checked header of the checkpoint at ``path`` (what it holds), without unpickling it."""
    return _read(path)[0]


def load(path: Path, key: str) -> dict[str, Any]:
    """The checkpoint at ``path`` if it is intact and was written by a run with ``key`` (with its
    ``path``, for :func:`restore`'s refusals); else one clear error.  It is unpickled only once the
    file is known to be intact and to be this run's."""
    header, data = _read(path)
    if header["key"] != key:
        raise CheckpointError(f"{path}: a checkpoint of {_holds(header)} written by a run with another "
                              f"configuration or code version (key {header['key']}, this run {key}); it is "
                              "left as it is: resume it with the configuration and llp that wrote it, or "
                              "remove it to start anew")
    try:
        payload = pickle.loads(data)
    except Exception as err:       # a payload with the right checksum that does not unpickle: anything can fail
        raise _unreadable(path, f"its payload does not unpickle: {_one_line(err)}") from None
    if (not isinstance(payload, dict) or set(payload) != {*REPEATED, "parts"}
            or any(type(payload[name]) is not HEADER[name] or payload[name] != header[name] for name in REPEATED)
            or not isinstance(payload["parts"], dict)
            or not all(isinstance(k, str) and isinstance(v, dict) for k, v in payload["parts"].items())):
        raise _unreadable(path, "its payload is not the state its header describes")
    return payload | {"path": path}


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
            write(self.path, {"format": FORMAT, "key": self.key, "case": case_of(self.path), "step": int(v.k),
                              "t_s": float(v.t),
                              "parts": {name: part.state() for name, part in self.parts.items()}})
            self._last_step, self._last_time = v.k, time.monotonic()

    def finalize(self) -> None:
        pass


def restore(payload: Mapping[str, Any], parts: Mapping[str, Stateful]) -> int:
    """Put every part back to the checkpoint's state (from :func:`load`); the step count to continue after."""
    saved, path = payload["parts"], payload["path"]
    if set(saved) != set(parts):
        raise CheckpointError(f"{path}: the checkpoint holds {sorted(saved)}, this run {sorted(parts)}; "
                              "remove it to start anew")
    for name, part in parts.items():
        try:
            part.restore(saved[name])
        except Exception as err:    # a state this part cannot take: the same refusal as any other mismatch
            raise CheckpointError(f"{path}: the checkpoint's {name} state does not fit this run "
                                  f"({_one_line(err)}); remove it to start anew") from None
    return payload["step"]


@dataclass(frozen=True)
class Checkpointing:
    """How a run checkpoints: where (None: never), how often, and whether it resumes from there."""

    path: Path | None = None
    every_cycles: int | None = None
    resume: bool = False

    @classmethod
    def beside(cls, out_root: Path, name: str, every_cycles: int | None, case_every: int | None,
               resume: bool) -> Checkpointing:
        """How the run ``name`` of ``out_root`` checkpoints: beside its folder, every ``every_cycles``
        (``--checkpoint-every``), else every ``case_every`` (the case's ``run.checkpoint_every``), else
        by wall time; checked (:meth:`check`) before the run folder is opened."""
        plan = cls(checkpoint_path(out_root, name), case_every if every_cycles is None else every_cycles, resume)
        plan.check()
        return plan

    def check(self) -> None:
        """Refuse, when not resuming, a checkpoint found at :attr:`path`: it holds an interrupted run's
        hours, which this run's checkpoints would overwrite and its end would delete.  Called before the
        run folder is opened, so the refusal is the only line and nothing is built."""
        if self.path is not None and not self.resume and self.path.exists():
            raise CheckpointError(f"{self.path} holds the checkpoint of an interrupted run, "
                                  f"{_holds(describe(self.path))}; continue it with --resume (if its "
                                  "configuration matches this run's) or remove the file to start anew")

    def saved(self, key: str) -> dict[str, Any] | None:
        """The checkpoint to resume from: None when there is none yet (see :meth:`check`)."""
        self.check()
        if self.path is None or not self.path.exists():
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
