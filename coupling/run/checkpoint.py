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
simulated time, and the length and SHA-256 of the payload) and the payload:
data that llp reads, never code that it runs.  The payload is an npz archive
(uncompressed zip) of ``.npy`` members: ``tree``, the UTF-8 bytes (uint8) of
one JSON value that spells the payload, and ``0``, ``1``, ... the arrays the
tree refers to.  In the tree JSON null, booleans, integers, finite floats,
strings and lists stand for themselves; every other value is an object with
one key, its type:

- ``{"dict": [[key, value], ...]}``: a dict, in its order (keys of any
  hashable type the tree can spell);
- ``{"tuple": [value, ...]}``;
- ``{"array": i}``: the member ``i`` (each used once), any dtype but objects;
- ``{"float": "<16 hex digits>"}``: a float that is not finite, its
  little-endian IEEE bits;
- ``{"numpy": [dtype, "<hex>"]}``: a numpy scalar (bool, integer, float or
  complex), its dtype's ``str`` and its bytes;
- ``{"csr_matrix": [data, indices, indptr, [rows, columns]]}``: a SciPy CSR
  matrix (the mechanics' factorised tangent), its three arrays as above.

A state holding anything else cannot be written (a ``TypeError`` naming the
value: a programming error), and so the same types come back, bit for bit.
Everything is checked before the payload is parsed (magic, format, fields,
canonical spelling, length, SHA-256, the run's key), and then the payload is
read without ever unpickling (``np.load(..., allow_pickle=False)``, object
arrays refused): a torn, truncated, damaged or crafted file, one of another
format, or a payload of any other shape is refused in one line
(:class:`CheckpointError`).  The checksum guards against damage; against
tampering it is the format that guards: a file made by hand can at worst
hold wrong numbers, never run code.  A checkpoint of an older llp (format 1,
a bare pickle, or format 2, a header and a pickle) is refused as such,
unread.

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
import io
import json
import math
import os
import struct
import tempfile
import time
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import numpy as np
import scipy.sparse as sp
from numpy.lib.npyio import NpzFile

from llpmodel.coupling.run.coupled import StepView
from llpmodel.coupling.files import owned_prefix, remove_orphans, shared
from llpmodel.coupling.run.output import without_sources

#: default wall time between checkpoints (s) when no cycle count is given
EVERY_SECONDS = 300.0
#: 3: the payload is arrays and JSON (an npz); 2 and 1 held a pickle, which llp no longer reads
FORMAT = 3
SUFFIX = ".checkpoint"
MAGIC = b"LLP-CHECKPOINT\n"
#: how every pickle of protocol 2 or later begins: a format-1 checkpoint, or a payload that is one
PICKLE = b"\x80"
#: how a zip archive (an npz) begins
ZIP = b"PK\x03\x04"
#: the payload's member holding the JSON tree (the others are its arrays, named by number)
TREE = "tree"
#: the header's fields and their JSON types: what a checkpoint holds, readable without parsing the payload
HEADER = {"format": int, "key": str, "case": str, "step": int, "t_s": float, "payload_sha256": str,
          "payload_bytes": int}
#: more than any header's length (a few hundred bytes): a damaged file is not read whole to find a newline
HEADER_BYTES = 4096
#: the fields the payload repeats, so that a header damaged into other valid values is caught
REPEATED = ("format", "key", "case", "step", "t_s")


class Stateful(Protocol):
    """A part of a run that a checkpoint holds: ``state()`` of the types the payload keeps (module
    docstring), which ``restore`` takes back."""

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


def _type_name(value: Any) -> str:
    """``value``'s type as a refusal names it (builtins bare, others with their module)."""
    kind = type(value)
    return kind.__qualname__ if kind.__module__ == "builtins" else f"{kind.__module__}.{kind.__qualname__}"


def _encode(value: Any, arrays: list[np.ndarray], where: str) -> Any:
    """``value`` as the payload's JSON tree spells it (module docstring), its arrays appended to
    ``arrays``; a value of any other type is a part's state this module cannot keep: TypeError."""
    kind = type(value)              # exact types: a subclass (np.float64 of float, bool of int) is another value
    if value is None or kind in (bool, int, str):
        return value
    if kind is float:
        return value if math.isfinite(value) else {"float": struct.pack("<d", value).hex()}
    if kind is list:
        return [_encode(v, arrays, f"{where}[{i}]") for i, v in enumerate(value)]
    if kind is tuple:
        return {"tuple": [_encode(v, arrays, f"{where}[{i}]") for i, v in enumerate(value)]}
    if kind is dict:
        return {"dict": [[_encode(k, arrays, f"{where} key {k!r}"), _encode(v, arrays, f"{where}[{k!r}]")]
                         for k, v in value.items()]}
    if kind is np.ndarray and not value.dtype.hasobject:
        arrays.append(value)
        return {"array": len(arrays) - 1}
    if isinstance(value, np.generic) and value.dtype.kind in "biufc":
        return {"numpy": [value.dtype.str, value.tobytes().hex()]}
    if kind is sp.csr_matrix:
        return {"csr_matrix": [_encode(value.data, arrays, where), _encode(value.indices, arrays, where),
                               _encode(value.indptr, arrays, where), [int(n) for n in value.shape]]}
    dtype = f" of dtype {value.dtype}" if isinstance(value, (np.ndarray, np.generic)) else ""
    raise TypeError(f"a checkpoint cannot hold {where}, a {_type_name(value)}{dtype} (coupling/run/checkpoint.py "
                    "lists the types it keeps)")


def _payload_bytes(payload: dict[str, Any]) -> bytes:
    """``payload`` as the npz the module docstring describes."""
    arrays: list[np.ndarray] = []
    tree = json.dumps(_encode(payload, arrays, "the payload"), separators=(",", ":"), allow_nan=False).encode()
    buffer = io.BytesIO()
    np.savez(buffer, allow_pickle=False, **{TREE: np.frombuffer(tree, np.uint8)},
             **{str(i): a for i, a in enumerate(arrays)})
    return buffer.getvalue()


class _Malformed(ValueError):
    """A payload that is an npz but not a tree this module writes."""


class _Decoder:
    """The value a payload's tree spells, its arrays read from ``archive`` (each at most once)."""

    def __init__(self, archive: NpzFile) -> None:
        self.archive = archive
        self.used: set[str] = set()

    def value(self, node: Any) -> Any:
        kind = type(node)
        if kind is float and not math.isfinite(node):
            raise _Malformed(f"a number {node} in its tree")           # 1e400: written as {"float": ...}
        if node is None or kind in (bool, int, float, str):
            return node
        if kind is list:
            return [self.value(n) for n in node]
        if len(node) != 1:             # JSON's last kind: an object, which names one type
            raise _Malformed(f"an object of {len(node)} keys")
        (tag, body), = node.items()
        if tag == "tuple" and type(body) is list:
            return tuple(self.value(n) for n in body)
        if tag == "dict" and type(body) is list and all(type(p) is list and len(p) == 2 for p in body):
            out: dict[Any, Any] = {}
            for key_node, value_node in body:
                key = self.value(key_node)
                try:
                    repeated = key in out
                except TypeError:           # unhashable: a list or a dict as a key
                    raise _Malformed(f"a dict key {_type_name(key)}") from None
                if repeated:
                    raise _Malformed(f"a dict key {key!r} given twice")
                out[key] = self.value(value_node)
            return out
        if tag == "array" and type(body) is int:
            return self.array(body)
        if tag == "float" and type(body) is str and len(body) == 16:
            return struct.unpack("<d", bytes.fromhex(body))[0]
        if tag == "numpy" and type(body) is list and len(body) == 2 and all(type(b) is str for b in body):
            dtype = np.dtype(body[0])
            raw = bytes.fromhex(body[1])
            if dtype.kind not in "biufc" or dtype.names is not None or len(raw) != dtype.itemsize:
                raise _Malformed(f"a numpy scalar of dtype {body[0]!r} in {len(raw)} bytes")
            return np.frombuffer(raw, dtype)[0]
        if tag == "csr_matrix" and type(body) is list and len(body) == 4:
            return self.csr(*body)
        raise _Malformed(f"a {tag!r} object this llp does not read")

    def array(self, i: int) -> np.ndarray:
        name = str(i)
        if name not in self.archive.files or name in self.used:
            raise _Malformed(f"array {i} is not in the archive or is used twice")
        self.used.add(name)
        return _member(self.archive, name)

    def csr(self, data: Any, indices: Any, indptr: Any, shape: Any) -> sp.csr_matrix:
        data, indices, indptr = self.value(data), self.value(indices), self.value(indptr)
        if (not all(type(a) is np.ndarray and a.ndim == 1 for a in (data, indices, indptr))
                or indices.dtype.kind != "i" or indptr.dtype.kind != "i"
                or type(shape) is not list or len(shape) != 2 or not all(type(n) is int and n >= 0 for n in shape)):
            raise _Malformed("a csr_matrix that is not three 1-d arrays and a shape")
        matrix = sp.csr_matrix((data, indices, indptr), shape=tuple(shape))
        # SciPy narrows the index arrays when their values allow; the matrix written had these
        matrix.indices, matrix.indptr = indices, indptr
        # every index in bounds: the compiled conversions and the factorisation do not check
        matrix.check_format(full_check=True)
        return matrix


def _member(archive: NpzFile, name: str) -> np.ndarray:
    """The array ``name`` of the npz ``archive``: objects refused, and a member that is no ``.npy``
    (which NumPy returns as bytes) too."""
    value = archive[name]
    if type(value) is not np.ndarray:
        raise _Malformed(f"its member {name} is not an array")
    return value


def _parsed(data: bytes) -> Any:
    """The payload the npz ``data`` holds (module docstring); never unpickles."""
    if data.startswith(PICKLE):
        raise _Malformed("it is a pickle, which llp never loads")
    if not data.startswith(ZIP):
        raise _Malformed("it is not an npz archive")
    with np.load(io.BytesIO(data), allow_pickle=False) as archive:
        if TREE not in archive.files:
            raise _Malformed(f"it has no {TREE} member")
        tree = _member(archive, TREE)
        if tree.dtype != np.uint8 or tree.ndim != 1:
            raise _Malformed(f"its {TREE} member is not bytes")
        decoder = _Decoder(archive)
        value = decoder.value(json.loads(tree.tobytes().decode(), parse_constant=_no_constant))
        if set(archive.files) != {TREE, *decoder.used}:
            raise _Malformed("it holds arrays its tree does not use")
    return value


def _no_constant(name: str) -> None:
    raise _Malformed(f"its tree holds {name}, which JSON does not")


def write(path: Path, payload: dict[str, Any]) -> None:
    """Write ``payload`` (``REPEATED`` fields and ``parts``) to ``path`` with its header, atomically:
    temporary file, fsync, rename, fsync of the folder."""
    data = _payload_bytes(payload)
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
    fields, canonical spelling, length, SHA-256), the payload not parsed."""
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
        if magic.startswith(PICKLE):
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
    """The checked header of the checkpoint at ``path`` (what it holds), without parsing its payload."""
    return _read(path)[0]


def load(path: Path, key: str) -> dict[str, Any]:
    """The checkpoint at ``path`` if it is intact and was written by a run with ``key`` (with its
    ``path``, for :func:`restore`'s refusals); else one clear error.  Its payload is parsed only once
    the file is known to be intact and to be this run's, and never unpickled."""
    header, data = _read(path)
    if header["key"] != key:
        raise CheckpointError(f"{path}: a checkpoint of {_holds(header)} written by a run with another "
                              f"configuration or code version (key {header['key']}, this run {key}); it is "
                              "left as it is: resume it with the configuration and llp that wrote it, or "
                              "remove it to start anew")
    try:
        payload = _parsed(data)
    except Exception as err:       # a crafted or damaged archive with the right checksum: anything can fail
        why = str(err) if isinstance(err, _Malformed) else _one_line(err)
        raise _unreadable(path, f"its payload is not the arrays and JSON of a checkpoint: {why}") from None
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


def _misfit(saved: Any, fresh: Any, where: str) -> str | None:
    """Where the saved state of a part differs in form from its ``fresh`` state (the part as this run
    built it): an array of another shape or dtype where the fresh state holds one under a fixed name.
    Compiled kernels index these arrays without checking bounds, so a state made by hand must not
    reach them with another size."""
    if isinstance(fresh, np.ndarray):
        if type(saved) is not np.ndarray or saved.shape != fresh.shape or saved.dtype != fresh.dtype:
            form = (f"a {saved.dtype} array of shape {saved.shape}" if type(saved) is np.ndarray
                    else f"a {_type_name(saved)}")
            return f"{where} is {form}, this run's a {fresh.dtype} array of shape {fresh.shape}"
        return None
    if type(fresh) is dict and type(saved) is dict:
        for key, value in fresh.items():
            if key in saved and (misfit := _misfit(saved[key], value, f"{where}.{key}")):
                return misfit
    return None


def restore(payload: Mapping[str, Any], parts: Mapping[str, Stateful]) -> int:
    """Put every part back to the checkpoint's state (from :func:`load`), none if any part's arrays differ
    in form from this run's (:func:`_misfit`); the step count to continue after."""
    saved, path = payload["parts"], payload["path"]
    if set(saved) != set(parts):
        raise CheckpointError(f"{path}: the checkpoint holds {sorted(saved)}, this run {sorted(parts)}; "
                              "remove it to start anew")
    for name, part in parts.items():
        if misfit := _misfit(saved[name], part.state(), name):
            raise CheckpointError(f"{path}: the checkpoint's {misfit}; remove it to start anew")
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
