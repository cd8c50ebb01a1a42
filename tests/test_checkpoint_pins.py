"""Checkpoint files and their schedule (coupling/run/checkpoint.py) on hand-made parts and files: the
layout a checkpoint is written in (built here byte by byte from the module's docstring), every
refusal of a file that is not an intact checkpoint of this run, and when a run writes one."""

from __future__ import annotations

import hashlib
import io
import json
import os
import pickle
import re
import socket
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from llpmodel.coupling.run import checkpoint as K
from llpmodel.coupling.run.checkpoint import (Attributes, Checkpointer, CheckpointError, Checkpointing, case_of, checkpoint_path,
                                 describe, load, restore, run_key, write)

PAYLOAD = {"format": 3, "key": "k" * 20, "case": "wt", "step": 4, "t_s": 120.0, "parts": {"a": {"x": [1, 2]}}}


def tree(value):
    """``value`` (dicts, lists, numbers, strings) as the docstring's JSON tree spells it."""
    if isinstance(value, dict):
        return {"dict": [[tree(k), tree(v)] for k, v in value.items()]}
    return [tree(v) for v in value] if isinstance(value, list) else value


def npz(spelled, **arrays) -> bytes:
    """An npz of the JSON ``spelled`` as its tree member and ``arrays``."""
    buffer = io.BytesIO()
    np.savez(buffer, tree=np.frombuffer(json.dumps(spelled).encode(), np.uint8), **arrays)
    return buffer.getvalue()


def by_hand(payload, described: dict | None = None, data: bytes | None = None, **header) -> bytes:
    """A checkpoint as the docstring describes it: a magic line, one canonical JSON header line
    (the fields of ``described``, default the payload's own, and the payload's length and SHA-256),
    the payload (``data``, default the npz of ``payload``'s tree)."""
    data = npz(tree(payload)) if data is None else data
    head = {name: (described or payload)[name] for name in ("format", "key", "case", "step", "t_s")}
    head |= {"payload_sha256": hashlib.sha256(data).hexdigest(), "payload_bytes": len(data)} | header
    return b"LLP-CHECKPOINT\n" + json.dumps(head, sort_keys=True, separators=(",", ":")).encode() + b"\n" + data


def test_a_checkpoint_is_a_magic_line_a_header_line_and_an_npz_of_its_tree(tmp_path: Path) -> None:
    path = tmp_path / "new" / "out" / "wt.checkpoint"          # its folders are made
    write(path, PAYLOAD)
    raw = path.read_bytes()
    magic, header, data = raw.split(b"\n", 2)
    assert magic == b"LLP-CHECKPOINT"
    assert json.loads(header) == {"format": 3, "key": "k" * 20, "case": "wt", "step": 4, "t_s": 120.0,
                                  "payload_sha256": hashlib.sha256(data).hexdigest(), "payload_bytes": len(data)}
    assert header == json.dumps(json.loads(header), sort_keys=True, separators=(",", ":")).encode()
    with np.load(io.BytesIO(data), allow_pickle=False) as archive:
        assert archive.files == ["tree"] and json.loads(archive["tree"].tobytes()) == tree(PAYLOAD)
    assert load(path, "k" * 20) == PAYLOAD | {"path": path}
    assert os.listdir(path.parent) == ["wt.checkpoint"]                 # no temporary left
    hand = tmp_path / "hand.checkpoint"
    hand.write_bytes(by_hand(PAYLOAD))                                  # one written by another llp of format 3
    assert load(hand, "k" * 20) == PAYLOAD | {"path": hand} and describe(hand)["step"] == 4


def test_a_write_that_fails_leaves_the_last_checkpoint_and_no_temporary(tmp_path: Path, monkeypatch) -> None:
    path = tmp_path / "wt.checkpoint"
    write(path, PAYLOAD)
    before = path.read_bytes()

    def fsync(fd):
        raise OSError("disk full")

    monkeypatch.setattr(K.os, "fsync", fsync)
    with pytest.raises(OSError, match="disk full"):
        write(path, {**PAYLOAD, "step": 8})
    assert path.read_bytes() == before and os.listdir(tmp_path) == ["wt.checkpoint"]


def test_where_a_run_keeps_its_checkpoint_and_whose_it_is() -> None:
    assert checkpoint_path("out", "wt") == Path("out") / "wt.checkpoint"
    assert case_of(Path("out/leaders_r18.checkpoint")) == "leaders_r18"
    assert case_of(Path("out/a.checkpoint.checkpoint")) == "a.checkpoint"


def test_the_run_key_is_the_configuration_and_the_physics_code() -> None:
    key = run_key({"a": 1, "b": Path("x")}, "abc")
    assert len(key) == 20 and int(key, 16) >= 0
    assert key == run_key({"b": Path("x"), "a": 1}, "abc")              # key order does not matter
    assert key == run_key({"a": 1, "b": "x"}, "abc")                    # paths as text
    assert key != run_key({"a": 2, "b": "x"}, "abc") and key != run_key({"a": 1, "b": "x"}, "abd")
    # where the case files lay is provenance: a checkpoint resumes from another checkout of the same code
    here = {"a": 1, "source": "/one/cases/wt.toml", "chem": {"source": "/one/cases/c.toml", "D": 2}}
    there = {"a": 1, "source": "/two/cases/wt.toml", "chem": {"source": "/two/cases/c.toml", "D": 2}}
    assert run_key(here, "abc") == run_key(there, "abc")
    assert run_key(here, "abc") != run_key(there | {"chem": {"source": "/two/cases/c.toml", "D": 3}}, "abc")
    text = json.dumps({"config": {"a": 1, "b": "x"}, "physics_code": "abc", "format": 3}, sort_keys=True)
    assert key == hashlib.sha256(text.encode()).hexdigest()[:20]


def refusal(tmp_path: Path, raw: bytes, key: str = "k" * 20) -> str:
    path = tmp_path / "wt.checkpoint"
    path.write_bytes(raw)
    with pytest.raises(CheckpointError) as err:
        load(path, key)
    assert "\n" not in str(err.value) and str(err.value).startswith(f"{path}: ")
    return str(err.value)


def test_every_damage_to_the_file_is_refused_in_one_line_before_its_payload_is_read(tmp_path: Path) -> None:
    good = by_hand(PAYLOAD)
    magic, header, data = good.split(b"\n", 2)
    damaged = "not a readable checkpoint (its header is damaged); remove it to start anew"
    assert "older llp (format 1, a bare pickle)" in refusal(tmp_path, pickle.dumps(PAYLOAD))
    assert "does not begin as an llp checkpoint" in refusal(tmp_path, b"hello\n" + good)
    assert "does not begin as an llp checkpoint" in refusal(tmp_path, b"")
    assert refusal(tmp_path, magic + b"\n{not json\n" + data).endswith(damaged)
    assert refusal(tmp_path, magic + b"\n" + header).endswith(damaged)                    # torn inside the header
    assert refusal(tmp_path, magic + b"\n[1, 2]\n" + data).endswith(damaged)
    assert refusal(tmp_path, magic + b"\n\xff\xfe\n" + data).endswith(damaged)
    assert refusal(tmp_path, magic + b"\n" + header.replace(b":", b": ", 1) + b"\n" + data).endswith(damaged)
    assert refusal(tmp_path, magic + b"\n" + b" " * 5000 + header + b"\n" + data).endswith(damaged)
    for change in ({"step": 4.0}, {"t_s": 120}, {"case": 3}, {"extra": 1}, {"key": "k\x07"}, {"format": "3"},
                   {"format": True}, {"t_s": float("inf")}):
        raw = by_hand(PAYLOAD, **change) if "inf" not in repr(change) else good.replace(b'"t_s":120.0', b'"t_s":1e999')
        assert refusal(tmp_path, raw).endswith(damaged), change
    missing = json.loads(header)
    del missing["case"]
    assert refusal(tmp_path, magic + b"\n" + json.dumps(missing, sort_keys=True, separators=(",", ":")).encode()
                   + b"\n" + data).endswith(damaged)
    assert "an older llp (format 1, this llp reads 3)" in refusal(tmp_path, by_hand(PAYLOAD, format=1))
    # format 2: this header and a pickle, refused as an older llp's without reading it
    pickled = by_hand({**PAYLOAD, "format": 2}, data=pickle.dumps({**PAYLOAD, "format": 2}))
    assert "an older llp (format 2, this llp reads 3), which this one cannot resume" in refusal(tmp_path, pickled)
    assert "a newer llp (format 4, this llp reads 3)" in refusal(tmp_path, by_hand(PAYLOAD, format=4))
    assert f"its payload has {len(data) - 1} bytes, its header says {len(data)}" in refusal(tmp_path, good[:-1])
    assert f"its payload has {len(data) + 1} bytes" in refusal(tmp_path, good + b"\0")
    flipped = good[:-1] + bytes([good[-1] ^ 1])
    assert "does not match its header's checksum" in refusal(tmp_path, flipped)
    assert "FileNotFoundError" in str(pytest.raises(CheckpointError, load, tmp_path / "none", "k").value)


def test_an_intact_file_that_is_not_this_runs_state_is_refused(tmp_path: Path) -> None:
    other = refusal(tmp_path, by_hand(PAYLOAD), key="other")
    assert "a checkpoint of case wt at t = 120 s (0.03 h simulated, step 4) written by a run with another" in other
    assert f"(key {'k' * 20}, this run other)" in other
    # a payload whose checksum is right but which is no npz
    unread = "not a readable checkpoint (its payload is not the arrays and JSON of a checkpoint: "
    assert unread + "it is not an npz archive)" in refusal(tmp_path, by_hand(PAYLOAD, data=b"not an npz"))
    described = "its payload is not the state its header describes"
    # each under PAYLOAD's header (step 4 of wt, ...)
    no_case = {k: v for k, v in PAYLOAD.items() if k != "case"}
    for payload in ({**PAYLOAD, "step": 5}, {**PAYLOAD, "t_s": 121.0}, {**PAYLOAD, "case": "apc"}, no_case,
                    {**PAYLOAD, "parts": [1]}, {**PAYLOAD, "parts": {"a": [1]}}, {**PAYLOAD, "parts": {1: {}}},
                    {**PAYLOAD, "extra": 1}, [1, 2], {**PAYLOAD, "step": True}, {**PAYLOAD, "t_s": 120}):
        assert described in refusal(tmp_path, by_hand(payload, PAYLOAD)), payload
    (tmp_path / "ok.checkpoint").write_bytes(by_hand(PAYLOAD, PAYLOAD))       # the same header, intact
    assert load(tmp_path / "ok.checkpoint", "k" * 20)["parts"] == PAYLOAD["parts"]


class Part(Attributes):
    CHECKPOINTED = ("a", "b")

    def __init__(self) -> None:
        self.a, self.b, self.c = [1], {"x": [2]}, "not saved"


def test_attributes_save_and_restore_deep_copies_of_the_named_attributes() -> None:
    p = Part()
    state = p.state()
    assert state == {"a": [1], "b": {"x": [2]}}
    p.a.append(9)
    p.b["x"].append(9)
    assert state == {"a": [1], "b": {"x": [2]}}                       # the state does not follow the part
    q = Part()
    q.a, q.c = [], "kept"
    q.restore(state)
    assert (q.a, q.b, q.c) == ([1], {"x": [2]}, "kept")
    state["a"].append(5)
    assert q.a == [1]                                                   # nor the part the state
    assert Attributes().state() == {}


def view(k: int, t: float, end_of_window: bool = True) -> SimpleNamespace:
    return SimpleNamespace(k=k, t=t, end_of_window=end_of_window)


def test_a_checkpoint_every_n_cycles_at_the_first_window_end_after(tmp_path: Path) -> None:
    path = tmp_path / "wt.checkpoint"
    part = Part()
    c = Checkpointer(path, "key", {"p": part}, steps_per_cycle=2, total_steps=20, every_cycles=2)
    c.handle(view(2, 60.0))                     # one cycle: not due
    c.handle(view(4, 120.0, end_of_window=False))                      # due, but mid-window
    assert not path.exists()
    c.handle(view(6, 180.0))
    saved = load(path, "key")
    assert (saved["step"], saved["t_s"], saved["case"], saved["parts"]) == (6, 180.0, "wt", {"p": part.state()})
    assert type(saved["step"]) is int and type(saved["t_s"]) is float
    part.a = [7]
    c.handle(view(8, 240.0))                    # 2 steps after the last: not due
    assert load(path, "key")["step"] == 6
    c.handle(view(10, 300.0))
    assert load(path, "key")["step"] == 10 and load(path, "key")["parts"]["p"]["a"] == [7]
    c.handle(view(20, 600.0))                   # the end: the run is complete, nothing to save
    assert load(path, "key")["step"] == 10
    resumed = Checkpointer(path, "key", {"p": part}, 2, 20, every_cycles=2)
    resumed.start_at(10)
    resumed.handle(view(12, 360.0))
    assert load(path, "key")["step"] == 10
    resumed.handle(view(14, 420.0))
    assert load(path, "key")["step"] == 14
    resumed.finalize()


def test_a_checkpoint_every_so_much_wall_time(tmp_path: Path, monkeypatch) -> None:
    clock = [1000.0]
    monkeypatch.setattr(K.time, "monotonic", lambda: clock[0])
    path = tmp_path / "wt.checkpoint"
    c = Checkpointer(path, "key", {"p": Part()}, 2, 100)
    assert c.every_seconds == K.EVERY_SECONDS == 300.0 and c.every_cycles is None
    clock[0] = 1299.0
    c.handle(view(2, 60.0))
    assert not path.exists()
    clock[0] = 1300.0
    c.handle(view(4, 120.0))
    assert load(path, "key")["step"] == 4
    clock[0] = 1599.0
    c.handle(view(6, 180.0))
    assert load(path, "key")["step"] == 4                               # counted from the last write
    clock[0] = 1600.0
    c.handle(view(8, 240.0))
    assert load(path, "key")["step"] == 8


def test_restore_puts_every_part_back_or_refuses_in_one_line(tmp_path: Path) -> None:
    path = tmp_path / "wt.checkpoint"
    write(path, {**PAYLOAD, "parts": {"p": {"a": [3], "b": {}}, "q": {"a": [4], "b": {}}}})
    saved = load(path, "k" * 20)
    p, q = Part(), Part()
    assert restore(saved, {"p": p, "q": q}) == 4 and (p.a, q.a) == ([3], [4])
    with pytest.raises(CheckpointError, match=r"the checkpoint holds \['p', 'q'\], this run \['p', 'r'\]"):
        restore(saved, {"p": p, "r": q})
    with pytest.raises(CheckpointError, match=r"the checkpoint's q state does not fit this run \(KeyError: 'a'\)"):
        restore({**saved, "parts": {"p": {"a": [], "b": {}}, "q": {}}}, {"p": p, "q": q})


def dead_pid() -> int:
    child = subprocess.Popen([sys.executable, "-c", "pass"])
    child.wait()
    return child.pid


def test_a_run_resumes_its_checkpoint_refuses_one_it_would_overwrite_and_removes_it_when_done(
        tmp_path: Path) -> None:
    path = tmp_path / "wt.checkpoint"
    assert Checkpointing().saved("key") is None and Checkpointing().tracker("key", {}, 2, 10, 0) is None
    assert Checkpointing(path, resume=True).saved("key") is None          # none yet
    write(path, {**PAYLOAD, "key": "key"})
    with pytest.raises(CheckpointError, match=r"holds the checkpoint of an interrupted run, case wt at t = 120 s"):
        Checkpointing(path).saved("key")
    assert path.exists()                                                   # refused, and left as it was
    assert Checkpointing(path, resume=True).saved("key")["step"] == 4
    orphan = tmp_path / f".wt.checkpoint.{socket.gethostname()}-{dead_pid()}.x.tmp"
    orphan.write_bytes(b"half")
    writer = Checkpointing(path, every_cycles=3).tracker("key", {"p": Part()}, 2, 100, start=12)
    assert not orphan.exists() and writer.every_cycles == 3 and writer.total_steps == 100
    writer.handle(view(16, 1.0))
    assert load(path, "key")["step"] == 4                                  # counted from step 12
    writer.handle(view(18, 1.0))
    assert load(path, "key")["step"] == 18
    Checkpointing(path).done()
    assert not path.exists()
    Checkpointing(path).done()                                             # already gone: nothing to do
    Checkpointing().done()


def test_a_checkpoint_gets_the_umasks_permissions(tmp_path: Path) -> None:
    old = os.umask(0o027)
    try:
        write(tmp_path / "wt.checkpoint", PAYLOAD)
    finally:
        os.umask(old)
    assert (tmp_path / "wt.checkpoint").stat().st_mode & 0o777 == 0o640          # not mkstemp's 0600


def test_what_a_checkpoint_holds_in_words() -> None:
    assert K._holds({"case": "wt", "t_s": 360000.0, "step": 6000}) == (
        "case wt at t = 360000 s (100.00 h simulated, step 6000)")
    assert K._one_line(ValueError("two\n  lines")) == "ValueError: two lines"


def test_the_first_checkpoint_is_due_counted_from_the_start(tmp_path: Path) -> None:
    path = tmp_path / "wt.checkpoint"
    c = Checkpointer(path, "key", {"p": Part()}, steps_per_cycle=2, total_steps=20, every_cycles=2)
    c.handle(view(4, 120.0))                   # two cycles from step 0, at a window's end
    assert load(path, "key")["step"] == 4


def test_a_checkpoint_is_never_written_with_a_time_json_cannot_read_back(tmp_path: Path) -> None:
    with pytest.raises(ValueError):
        write(tmp_path / "wt.checkpoint", {**PAYLOAD, "t_s": float("inf")})
    assert os.listdir(tmp_path) == []                  # nor its temporary left


def test_restore_takes_a_deep_copy_of_nested_state() -> None:
    state = {"a": [1], "b": {"x": [2]}}
    q = Part()
    q.restore(state)
    state["b"]["x"].append(5)
    assert q.b == {"x": [2]}


def test_a_stop_just_after_the_rename_is_still_a_stop(tmp_path: Path, monkeypatch) -> None:
    real = os.replace

    def replace(src, dst):
        real(src, dst)
        raise KeyboardInterrupt                    # Ctrl-C lands between the rename and the end of write

    monkeypatch.setattr(K.os, "replace", replace)
    with pytest.raises(KeyboardInterrupt):
        write(tmp_path / "wt.checkpoint", PAYLOAD)
    monkeypatch.undo()
    assert load(tmp_path / "wt.checkpoint", "k" * 20)["step"] == 4


def test_a_damaged_file_is_not_read_whole_to_find_its_header(tmp_path: Path, monkeypatch) -> None:
    """A header line is at most HEADER_BYTES (no real header comes near: a case name is a file
    name); a file with no newline after the magic line is refused after reading that much."""
    path = tmp_path / "wt.checkpoint"
    path.write_bytes(b"LLP-CHECKPOINT\n" + b"x" * 1_000_000)
    read = []
    real_open = open

    class Counting:
        def __init__(self, f) -> None:
            self.f = f

        def __enter__(self):
            return self

        def __exit__(self, *exc):
            self.f.close()

        def read(self, *n):
            out = self.f.read(*n)
            read.append(len(out))
            return out

        def readline(self, *n):
            out = self.f.readline(*n)
            read.append(len(out))
            return out

    monkeypatch.setattr(K, "open", lambda p, mode: Counting(real_open(p, mode)), raising=False)
    with pytest.raises(CheckpointError, match="its header is damaged"):
        load(path, "k")
    assert sum(read) == len(b"LLP-CHECKPOINT\n") + K.HEADER_BYTES < 1_000_000


def test_by_default_a_run_checkpoints_by_wall_time_and_does_not_resume(tmp_path: Path) -> None:
    import dataclasses

    how = Checkpointing(tmp_path / "wt.checkpoint")
    assert how.every_cycles is None and not how.resume
    writer = how.tracker("key", {"p": Part()}, 2, 100, start=0)
    assert writer.every_cycles is None and writer.every_seconds == K.EVERY_SECONDS
    writer.handle(view(2, 60.0))                       # within the first 300 s of wall time: not due
    assert not (tmp_path / "wt.checkpoint").exists()
    with pytest.raises(dataclasses.FrozenInstanceError):
        how.resume = True


def test_the_cycles_between_checkpoints_come_from_the_command_else_the_case(tmp_path: Path) -> None:
    """``run.checkpoint_every``, read the same way by the mechanics and the coupled loader, and the
    one rule by which both runs take ``--checkpoint-every`` over it (:meth:`Checkpointing.beside`)."""
    from llpmodel.coupling.cases.mechcase import load_mech_case
    from llpmodel.coupling.cases.runcase import load_run_case

    from .conftest import CASES

    mech = (CASES / "mech" / "coordinated.toml").read_text()
    assert "checkpoint_every" not in mech
    assert load_mech_case(CASES / "mech" / "coordinated.toml").run.checkpoint_every is None
    (tmp_path / "m.toml").write_text(mech.replace("snapshots = 10", "snapshots = 10\ncheckpoint_every = 4"))
    assert load_mech_case(tmp_path / "m.toml").run.checkpoint_every == 4
    coupled = (CASES / "run" / "leaders_r18.toml").read_text()
    assert load_run_case(CASES / "run" / "leaders_r18.toml").checkpoint_every is None
    (tmp_path / "r.toml").write_text(coupled.replace("snapshots = 8", "snapshots = 8\ncheckpoint_every = 3")
                                     .replace('"wt"', f'"{CASES / "wt.toml"}"')
                                     .replace('"coordinated"', f'"{CASES / "mech" / "coordinated.toml"}"'))
    assert load_run_case(tmp_path / "r.toml").checkpoint_every == 3
    for text, bad in ((mech.replace("snapshots = 10", "snapshots = 10\ncheckpoint_every = 0"), "= 0"),
                      (coupled.replace("snapshots = 8", "snapshots = 8\ncheckpoint_every = 1.5"), "= 1.5")):
        (tmp_path / "bad.toml").write_text(text)
        load = load_mech_case if "E_se" in text else load_run_case
        with pytest.raises(ValueError, match=f"bad.toml.*run.checkpoint_every {bad}: must be a whole number >= 1"):
            load(tmp_path / "bad.toml")
    beside = Checkpointing.beside
    assert beside(tmp_path, "wt", 2, 3, False) == Checkpointing(tmp_path / "wt.checkpoint", 2, False)
    assert beside(tmp_path, "wt", None, 3, True) == Checkpointing(tmp_path / "wt.checkpoint", 3, True)
    assert beside(tmp_path, "wt", None, None, False).every_cycles is None          # by wall time
    write(tmp_path / "wt.checkpoint", PAYLOAD)
    with pytest.raises(CheckpointError, match="holds the checkpoint of an interrupted run"):
        beside(tmp_path, "wt", 2, 3, False)                     # checked before the run folder opens
    assert beside(tmp_path, "wt", 2, 3, True).resume


def same(a, b) -> bool:
    """``a`` and ``b`` the same values of the same types, bit for bit (arrays' dtypes, shapes, order
    and bytes; floats' bits, NaN's sign with them)."""
    import math
    import struct

    import scipy.sparse as sp

    if type(a) is not type(b):
        return False
    if isinstance(a, dict):
        return list(a) == list(b) and all(same(k, j) and same(a[k], b[j]) for k, j in zip(a, b))
    if isinstance(a, (list, tuple)):
        return len(a) == len(b) and all(same(x, y) for x, y in zip(a, b))
    if isinstance(a, np.ndarray):
        return (a.dtype == b.dtype and a.shape == b.shape and a.flags.f_contiguous == b.flags.f_contiguous
                and a.tobytes() == b.tobytes())
    if isinstance(a, np.generic):
        return a.dtype == b.dtype and a.tobytes() == b.tobytes()
    if isinstance(a, sp.csr_matrix):
        return a.shape == b.shape and all(same(getattr(a, n), getattr(b, n)) for n in ("data", "indices", "indptr"))
    if isinstance(a, float):
        return struct.pack("<d", a) == struct.pack("<d", b) and (math.isnan(a) or a == b)
    return a == b


def every_kind() -> dict:
    """One of every kind of value the runs' parts keep (their ``state()``), and the corners of each."""
    import scipy.sparse as sp

    rng = np.random.default_rng(36)
    tangent = sp.random(30, 30, density=0.2, format="csr", random_state=rng) + sp.eye(30, format="csr")
    wide = tangent.copy()
    wide.indices, wide.indptr = wide.indices.astype(np.int64), wide.indptr.astype(np.int64)
    return {"none": None, "flags": [True, False], "int": 3, "big": 2**70, "negative": -7,
            "floats": [1.5, -0.0, 0.1 + 0.2, 5e-324, 1.7976931348623157e308, float("nan"), -float("nan"),
                       float("inf"), -float("inf")],
            "text": "wt ¼ µm \u2028 \"quoted\"", "empty": [[], (), {}],
            "tuples": (1, (2.0, None), [np.float64(3.0)]),
            "fields": {0.0: rng.random((4, 7)), 1200.0: rng.random((4, 7))},            # float keys
            "keys": {1: "one", (2, "b"): "a tuple", None: "none", True: "a bool"},
            "arrays": [rng.random((3, 2, 2)), rng.random(5).astype(np.float32), np.arange(6, dtype=np.int32),
                       np.array([True, False]), np.asfortranarray(rng.random((3, 4))), np.empty((0, 3)),
                       np.array(2.5), np.array([np.nan, -np.inf]), rng.random((4, 4))[::2, 1:]],
            "numpy": [np.float64(0.1), np.float64("nan"), np.float32(1 / 3), np.int64(-4), np.int32(5),
                      np.uint8(255), np.bool_(True), np.complex128(1 - 2j)],
            "records": [(60.0, {"u": rng.random((3, 3))}, {"s": [rng.random(2)]})],
            "tangent": tangent, "wide": wide,
            "stats": {"accepted": 12, "dt_smallest": np.float64(0.5), "max_excursion": 0.0}}


def test_every_kind_of_value_a_state_holds_comes_back_as_it_was(tmp_path: Path) -> None:
    state = every_kind()
    path = tmp_path / "wt.checkpoint"
    write(path, {**PAYLOAD, "parts": {"p": state}})
    back = load(path, "k" * 20)["parts"]["p"]
    assert same(back, state) and not same(back, {**state, "int": 3.0})
    assert back["arrays"][0] is not state["arrays"][0]


@pytest.mark.parametrize("value, named", [({1, 2}, "a set"), (np.array([None, 1]), "a numpy.ndarray of dtype object"),
                                          (np.str_("x"), "a numpy.str_"), (Path("x"), "a pathlib"),
                                          (SimpleNamespace(a=1), "a types.SimpleNamespace"),
                                          (np.datetime64("2026-01-01"), "a numpy.datetime64"),
                                          (np.ma.masked_array([1.0]), "a numpy.ma.MaskedArray"),
                                          (b"bytes", "a bytes")])
def test_a_state_of_another_type_is_a_type_error_naming_it(value, named: str, tmp_path: Path) -> None:
    with pytest.raises(TypeError, match=r"a checkpoint cannot hold the payload\['parts'\]\['p'\]\['x'\]\[1\], "
                                        + named):
        write(tmp_path / "wt.checkpoint", {**PAYLOAD, "parts": {"p": {"x": [0, value]}}})
    assert os.listdir(tmp_path) == []


def spelled(parts_node) -> dict:
    """PAYLOAD's tree with ``parts_node`` as its parts' node."""
    return {"dict": [[k, v] for k, v in tree(PAYLOAD)["dict"] if k != "parts"] + [["parts", parts_node]]}


def in_part(node) -> dict:
    """A parts node holding ``{"a": {"x": <node>}}``."""
    return {"dict": [["a", {"dict": [["x", node]]}]]}


def test_a_payload_that_is_not_a_tree_this_llp_writes_is_refused_in_one_line(tmp_path: Path) -> None:
    """The payload is read, not run: an npz of any other form (each here made by hand, its checksum
    right) is a CheckpointError, never another exception or a state."""
    import zipfile

    unread = "not a readable checkpoint (its payload is not the arrays and JSON of a checkpoint: "
    arr = np.zeros(3)
    bare = io.BytesIO()
    with zipfile.ZipFile(bare, "w") as z:
        z.writestr("tree.npy", json.dumps(spelled(in_part(1))))       # a member that is no .npy
    oob = {"csr_matrix": [{"array": 0}, {"array": 1}, {"array": 2}, [2, 2]]}
    cases = {
        "a pickle": pickle.dumps(PAYLOAD),
        "no tree": npz_members(**{"0": arr}),
        "a tree of floats": npz_members(tree=np.zeros(3)),
        "a tree that is not JSON": npz_members(tree=np.frombuffer(b"{nope", np.uint8)),
        "a tree that is not UTF-8": npz_members(tree=np.frombuffer(b"\xff\xfe", np.uint8)),
        "a tree member that is no .npy": bare.getvalue(),
        "an object array": npz_members(allow_pickle=True, tree=np.frombuffer(
            json.dumps(spelled(in_part({"array": 0}))).encode(), np.uint8), **{"0": np.array([None])}),
        "an array it lacks": npz(spelled(in_part({"array": 0}))),
        "an array used twice": npz(spelled(in_part([{"array": 0}, {"array": 0}])), **{"0": arr}),
        "an array it does not use": npz(spelled(in_part(1)), **{"0": arr}),
        "an unknown type": npz(spelled(in_part({"set": [1, 2]}))),
        "an object of two keys": npz(spelled(in_part({"tuple": [], "dict": []}))),
        "an object of no key": npz(spelled(in_part({}))),
        "NaN in the tree": npz(spelled(in_part(float("nan")))),
        "1e400 in the tree": npz_text(json.dumps(spelled(in_part(12345.5))).replace("12345.5", "1e400")),
        "a list as a key": npz(spelled(in_part({"dict": [[[1], 2]]}))),
        "a key given twice": npz(spelled(in_part({"dict": [["k", 1], ["k", 2]]}))),
        "a dict of triples": npz(spelled(in_part({"dict": [["k", 1, 2]]}))),
        "an object scalar": npz(spelled(in_part({"numpy": ["|O", "00" * 8]}))),
        "a scalar of the wrong size": npz(spelled(in_part({"numpy": ["<f8", "00"]}))),
        "a float of bad bits": npz(spelled(in_part({"float": "zz" * 8}))),
        "a csr index out of bounds": npz(spelled(in_part(oob)), **{"0": np.ones(1), "1": np.array([5], np.int32),
                                                                   "2": np.array([0, 1, 1], np.int32)}),
        "a csr of float indices": npz(spelled(in_part(oob)), **{"0": np.ones(1), "1": np.array([1.0]),
                                                                "2": np.array([0, 1, 1], np.int32)}),
        "deep nesting": npz_text(json.dumps(spelled(in_part(0))).replace("0]]}]]}", "[" * 100_000 + "]" * 100_000
                                                                          + "]]}]]}")),
    }
    for what, data in cases.items():
        assert unread in refusal(tmp_path, by_hand(PAYLOAD, data=data)), what
    good = npz(spelled(in_part([{"array": 0}, {"tuple": [1]}])), **{"0": arr})
    (tmp_path / "ok.checkpoint").write_bytes(by_hand(PAYLOAD, data=good))
    assert same(load(tmp_path / "ok.checkpoint", "k" * 20)["parts"], {"a": {"x": [arr, (1,)]}})


def npz_members(allow_pickle: bool = False, **members) -> bytes:
    """An npz of exactly ``members``."""
    buffer = io.BytesIO()
    np.savez(buffer, allow_pickle=allow_pickle, **members)
    return buffer.getvalue()


def npz_text(text: str) -> bytes:
    """An npz whose tree member is ``text`` (JSON or not)."""
    return npz_members(tree=np.frombuffer(text.encode(), np.uint8))


class Sized(Attributes):
    CHECKPOINTED = ("u", "history")

    def __init__(self, n: int) -> None:
        self.u, self.history = np.zeros(n), []


def test_a_state_whose_arrays_do_not_fit_this_run_is_refused_before_any_part_takes_it(tmp_path: Path) -> None:
    """Compiled kernels index the mechanics' arrays unchecked: a hand-made state with another size must
    not reach them (the growing series, here ``history``, are the run's own to check)."""
    path = tmp_path / "wt.checkpoint"
    write(path, {**PAYLOAD, "parts": {"p": Sized(3).state() | {"history": [np.ones(9)]}}})
    saved = load(path, "k" * 20)
    taker = Sized(3)
    assert restore(saved, {"p": taker}) == 4 and taker.history[0].shape == (9,)
    first, other = Sized(3), Sized(4)
    with pytest.raises(CheckpointError, match=re.escape("the checkpoint's q.u is a float64 array of shape (3,), "
                                                        "this run's a float64 array of shape (4,); remove it")):
        restore({**saved, "parts": {"p": saved["parts"]["p"], "q": saved["parts"]["p"]}}, {"p": first, "q": other})
    assert first.history == [] and other.u.shape == (4,)           # no part took its state
    write(path, {**PAYLOAD, "parts": {"p": {"u": [0.0, 0.0, 0.0], "history": []}}})
    with pytest.raises(CheckpointError, match=r"p.u is a list, this run's a float64 array of shape \(3,\)"):
        restore(load(path, "k" * 20), {"p": Sized(3)})
    write(path, {**PAYLOAD, "parts": {"p": {"u": np.zeros(3, np.float32), "history": []}}})
    with pytest.raises(CheckpointError, match=r"p.u is a float32 array of shape \(3,\)"):
        restore(load(path, "k" * 20), {"p": Sized(3)})


def why_refused(tmp_path: Path, node, **arrays) -> str:
    """Why the payload whose part holds ``node`` (and the members ``arrays``) is refused: the reason
    its refusal gives, for a tree this llp does not write."""
    line = refusal(tmp_path, by_hand(PAYLOAD, data=npz(spelled(in_part(node)), **arrays)))
    head = "not a readable checkpoint (its payload is not the arrays and JSON of a checkpoint: "
    assert head in line and line.endswith("); remove it to start anew"), line
    return line.split(head, 1)[1].removesuffix("); remove it to start anew")


def test_each_object_of_the_tree_is_read_under_its_own_tag_with_its_own_body(tmp_path: Path) -> None:
    """An object is read as a type only when both its tag and its body's form are that type's: any other
    (a body of another form under a known tag, a known body under another tag) is refused by name,
    never read as another type's value nor left to fail deeper in another exception."""
    arr = {"0": np.zeros(2)}
    for node, arrays, tag in (({"dict": ["xy"]}, {}, "dict"),                       # a pair that is no list
                              ({"dict": 5}, {}, "dict"),
                              ({"frozenset": [["a", 1]]}, {}, "frozenset"),         # a dict's body
                              ({"array": "0"}, arr, "array"),
                              ({"set": 0}, arr, "set"),                             # an array's body
                              ({"float": 5}, {}, "float"), ({"float": "00"}, {}, "float"),
                              ({"set": "00" * 8}, {}, "set"),                       # a float's body
                              ({"numpy": ["<f8", 5]}, {}, "numpy"),
                              ({"set": ["<f8", "00" * 8]}, {}, "set"),              # a numpy scalar's body
                              ({"csr_matrix": [1, 2, 3]}, {}, "csr_matrix"),
                              ({"set": [1, 2, 3, 4]}, {}, "set")):                  # a csr matrix's body
        assert why_refused(tmp_path, node, **arrays) == f"a {tag!r} object this llp does not read", node


def test_a_numpy_scalar_is_a_bool_integer_float_or_complex_of_its_dtypes_size(tmp_path: Path) -> None:
    """The writer keeps only these kinds; a datetime, a string or a void read back would be a state
    of a type no part holds.  The refusal names the dtype as the tree spells it."""
    for dtype, raw in (("|O", "00" * 8), ("<M8[s]", "00" * 8), ("<U1", "00" * 4), ("|V8", "00" * 8),
                       ("<f8", "00"), ("<i4", "00" * 8)):
        assert why_refused(tmp_path, {"numpy": [dtype, raw]}) == (
            f"a numpy scalar of dtype {dtype!r} in {len(raw) // 2} bytes"), dtype


def test_a_csr_matrix_is_three_1d_arrays_and_a_shape_of_two_whole_numbers(tmp_path: Path) -> None:
    """Refused by name before SciPy sees them (which fails, or takes a bool or a float as a size);
    a matrix of no rows or no columns is a matrix, and comes back as written."""
    import scipy.sparse as sp

    arrays = {"0": np.ones(1), "1": np.array([1], np.int32), "2": np.array([0, 1, 1], np.int32)}
    bad = "a csr_matrix that is not three 1-d arrays and a shape"
    matrix = [{"array": 0}, {"array": 1}, {"array": 2}]
    assert why_refused(tmp_path, {"csr_matrix": [[1.0], {"array": 1}, {"array": 2}, [2, 2]]}, **arrays) == bad
    flat = arrays | {"0": np.ones((1, 1))}                                      # data of two dimensions
    assert why_refused(tmp_path, {"csr_matrix": [*matrix, [2, 2]]}, **flat) == bad
    for shape in ([-1, 2], [True, 2], [2.0, 2], ["2", 2], [2], [2, 2, 1], 4):
        assert why_refused(tmp_path, {"csr_matrix": [*matrix, shape]}, **arrays) == bad, shape
    path = tmp_path / "empty.checkpoint"
    for shape in ((0, 3), (3, 0), (0, 0)):
        empty = sp.csr_matrix(shape)
        write(path, {**PAYLOAD, "parts": {"p": {"m": empty}}})
        assert same(load(path, "k" * 20)["parts"]["p"]["m"], empty), shape


def test_a_tree_member_is_one_line_of_bytes(tmp_path: Path) -> None:
    """The tree is the UTF-8 bytes of its JSON, a 1-d uint8 array: refused by name in any other form,
    even one whose bytes would spell a good tree."""
    good = json.dumps(spelled(in_part(1))).encode()
    for member in (np.frombuffer(good, np.uint8).reshape(1, -1), np.frombuffer(good, np.uint8).astype(np.int16),
                   np.zeros(3)):
        line = refusal(tmp_path, by_hand(PAYLOAD, data=npz_members(tree=member)))
        assert line.endswith("of a checkpoint: its tree member is not bytes); remove it to start anew"), member


def test_only_dicts_on_both_sides_are_searched_for_arrays_of_another_form(tmp_path: Path) -> None:
    """Where the saved state holds a dict and this run's does not, or the other way round, there is no
    array under a fixed name to compare: the state goes to the part, whose own ``restore`` takes it or
    refuses it (here it takes it)."""
    path = tmp_path / "wt.checkpoint"
    write(path, {**PAYLOAD, "parts": {"p": {"a": {"k": 1}, "b": "x-ray"}}})      # Part's: a list and {"x": ...}
    p = Part()
    assert restore(load(path, "k" * 20), {"p": p}) == 4 and (p.a, p.b) == ({"k": 1}, "x-ray")
