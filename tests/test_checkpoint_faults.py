"""The checkpoints' two faults of issue 23: a run never overwrites or deletes a checkpoint it did not
write (it refuses in one line, saying what is there and how to resume or discard it), and a damaged
checkpoint, or one of another format, is refused in one line, never a traceback."""

from __future__ import annotations

import hashlib
import json
import pickle
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from llpmodel.coupling.run import mechrun
from llpmodel.coupling.run.checkpoint import FORMAT, CheckpointError, checkpoint_path, load, restore, write
from llpmodel.coupling.cli import main
from llpmodel.coupling.cases.mechcase import load_mech_case

from .conftest import CASES
from .test_checkpoint import Killed, KillAt

MECH = ["mech", "coordinated", "--cycles", "3", "--mesh-size", "3", "--no-progress", "--checkpoint-every", "1"]


@pytest.fixture(scope="module")
def real_checkpoint(tmp_path_factory: pytest.TempPathFactory) -> tuple[bytes, str]:
    """The checkpoint ``llp mech`` (``MECH``) leaves when stopped in its third cycle, and its run's key."""
    out = tmp_path_factory.mktemp("stopped")
    case = load_mech_case(CASES / "mech" / "coordinated.toml").with_overrides(cycles=3, mesh_size=3.0)
    keys: list[str] = []
    key_of = mechrun.run_key
    with pytest.MonkeyPatch.context() as patch:
        # the key the run itself computes, so that the intact file is known to load
        patch.setattr(mechrun, "run_key", lambda *args: keys.append(key_of(*args)) or keys[-1])
        with pytest.raises(Killed):
            mechrun.run_mech(case, out, progress=False, checkpoint_every=1,
                             trackers=[KillAt(2 * case.run.steps_per_cycle + 5)])
    return checkpoint_path(out, case.name).read_bytes(), keys[0]


def one_line(err: str) -> str:
    """``err``, checked to be the single ``llp: error:`` line of a refusal."""
    err = err.strip()
    assert err.count("\n") == 0 and err.startswith("llp: error: ") and "Traceback" not in err, err
    return err


def test_a_run_without_resume_refuses_the_checkpoint_it_finds_and_leaves_it(real_checkpoint, tmp_path: Path,
                                                                           capsys) -> None:
    """Issue 23, fault 2: the same command without --resume used to overwrite the interrupted run's
    checkpoint and delete it at the end."""
    saved = checkpoint_path(tmp_path, "coordinated")
    saved.write_bytes(real_checkpoint[0])
    assert main([*MECH, "--out", str(tmp_path)]) == 2
    err = one_line(capsys.readouterr().err)
    assert str(saved) in err and "case coordinated at t = " in err
    assert "continue it with --resume" in err and "remove the file to start anew" in err
    assert saved.read_bytes() == real_checkpoint[0]
    assert sorted(p.name for p in tmp_path.iterdir()) == [saved.name]        # nothing written beside it
    assert main([*MECH, "--out", str(tmp_path), "--resume"]) == 0            # the advice holds
    assert sorted(p.name for p in tmp_path.iterdir()) == ["coordinated"]


def test_a_coupled_run_without_resume_refuses_the_checkpoint_it_finds(tmp_path: Path, capsys) -> None:
    """The same refusal on the coupled path, before anything is built (so a synthetic checkpoint does)."""
    saved = checkpoint_path(tmp_path, "wt")
    write(saved, {"format": FORMAT, "key": "another run", "case": "wt", "step": 32, "t_s": 1200.0, "parts": {}})
    before = saved.read_bytes()
    # one synchronisation interval (600 s), the shortest run of this case
    assert main(["run", "wt", "--hours", str(1 / 6), "--mesh-size", "3", "--no-progress", "--no-cache",
                 "--out", str(tmp_path)]) == 2
    err = one_line(capsys.readouterr().err)
    assert str(saved) in err and "case wt at t = 1200 s" in err and "--resume" in err
    assert saved.read_bytes() == before and sorted(p.name for p in tmp_path.iterdir()) == [saved.name]


def _replaced(data: bytes, i: int, rng: np.random.Generator) -> bytes:
    """``data``'s byte ``i`` replaced by another value."""
    return bytes([(data[i] + int(rng.integers(1, 256))) % 256])


def _framed(header: dict, payload: bytes) -> bytes:
    return b"LLP-CHECKPOINT\n" + json.dumps(header, sort_keys=True, separators=(",", ":")).encode() + b"\n" + payload


def whole_files(good: bytes, rng: np.random.Generator) -> Iterator[tuple[str, bytes]]:
    """What a disk, a copy or a person can make of the checkpoint ``good``, besides a byte replaced."""
    for n in rng.integers(0, len(good), 60):
        yield f"truncated to {n} bytes", good[:n]
    for n in [4] * 10 + rng.integers(0, 3000, 20).tolist():
        yield f"{n} random bytes", rng.bytes(n)
    yield "empty", b""
    yield "a pickled {'format': 1}", pickle.dumps({"format": 1})
    yield "a pickled {'format': 2}", pickle.dumps({"format": 2})
    payload = pickle.dumps({"format": FORMAT, "key": "k", "case": "c", "step": 1, "t_s": 60.0, "parts": {}})
    header = {"format": FORMAT, "key": "k", "case": "c", "step": 1, "t_s": 60.0,
              "payload_sha256": hashlib.sha256(payload).hexdigest(), "payload_bytes": len(payload)}
    yield "a wrong checksum", _framed(header | {"payload_sha256": "0" * 64}, payload)
    yield "a header of format 1", _framed(header | {"format": 1}, payload)
    yield "a header that disagrees with its payload", _framed(header | {"step": 2}, payload)
    yield "a time of 1e400 s", _framed(header, payload).replace(b"60.0", b"1e400")
    other = pickle.dumps(["not", "a", "state"])
    yield "a checksummed payload that is no state", _framed(
        header | {"payload_sha256": hashlib.sha256(other).hexdigest(), "payload_bytes": len(other)}, other)


def test_every_corruption_of_a_checkpoint_is_refused_as_a_checkpoint_error(real_checkpoint, tmp_path: Path) -> None:
    """Issue 23, fault 7: of 3,000 damaged files, 117 escaped the refusal as other exceptions (or loaded)."""
    good, key = real_checkpoint
    path = checkpoint_path(tmp_path, "coordinated")
    path.write_bytes(good)
    assert load(path, key)["step"] > 0
    escaped = []

    def refused(what: str) -> None:
        try:
            load(path, key)
        except CheckpointError as err:
            assert "\n" not in str(err)
        except Exception as err:                     # noqa: BLE001 - what escapes is the finding
            escaped.append(f"{what}: {type(err).__name__}")
        else:
            escaped.append(f"{what}: loaded")

    rng = np.random.default_rng(23)
    head = good.find(b"\n", good.find(b"\n") + 1) + 1       # the magic and header lines, if it has them
    with path.open("r+b") as f:              # a byte replaced in place: the file is 6 MB
        for i in [*range(head), *rng.integers(head, len(good), 150).tolist()]:
            f.seek(i)
            f.write(_replaced(good, i, rng))
            f.flush()
            refused(f"byte {i} replaced")
            f.seek(i)
            f.write(good[i:i + 1])
            f.flush()
    for what, data in whole_files(good, rng):
        path.write_bytes(data)
        refused(what)
    assert escaped == []


@pytest.mark.parametrize("damage", ["a byte of the payload", "a pickled {'format': 1}"])
def test_a_damaged_checkpoint_is_refused_in_one_line_by_the_command(damage: str, real_checkpoint, tmp_path: Path,
                                                                   capsys) -> None:
    good = real_checkpoint[0]
    i = len(good) // 2
    data = good[:i] + _replaced(good, i, np.random.default_rng(7)) + good[i + 1:] if damage.startswith("a byte") \
        else pickle.dumps({"format": 1})
    saved = checkpoint_path(tmp_path, "coordinated")
    saved.write_bytes(data)
    assert main([*MECH, "--out", str(tmp_path), "--resume"]) == 2
    err = one_line(capsys.readouterr().err)
    assert str(saved) in err and "remove it to start anew" in err
    assert saved.read_bytes() == data and sorted(p.name for p in tmp_path.iterdir()) == [saved.name]


class Refuses:
    """A part whose saved state does not fit it."""

    def state(self) -> dict:
        return {}

    def restore(self, state) -> None:
        state["missing"]


def test_a_state_a_part_cannot_take_is_refused_as_a_checkpoint_error(tmp_path: Path) -> None:
    path = checkpoint_path(tmp_path, "c")
    write(path, {"format": FORMAT, "key": "k", "case": "c", "step": 1, "t_s": 60.0, "parts": {"part": {"x": 1}}})
    with pytest.raises(CheckpointError, match="state does not fit this run"):
        restore(load(path, "k"), {"part": Refuses()})
