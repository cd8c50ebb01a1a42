"""The checkpoints' two faults of issue 23: a run never overwrites or deletes a checkpoint it did not
write (it refuses in one line, saying what is there and how to resume or discard it), and a damaged
checkpoint, or one of another format, is refused in one line, never a traceback; and issue 36's:
a crafted checkpoint (a copied header over a pickle with its checksum recomputed) ran code when
resumed, where now it is refused in one line, unread."""

from __future__ import annotations

import ast
import hashlib
import json
import pickle
import re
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


def touched(marker: str, state):
    """What unpickling :class:`Touches` calls: code run by loading a file."""
    Path(marker).touch()
    return state


class Touches:
    """A pickle that, loaded, writes ``marker`` and gives ``state``: the issue's crafted checkpoint."""

    def __init__(self, marker: Path, state) -> None:
        self.marker, self.state = marker, state

    def __reduce__(self):
        return touched, (str(self.marker), self.state)


def crafted(good: bytes, payload: bytes, **fields) -> bytes:
    """``good``'s magic and header lines (``fields`` changed) over ``payload``, its length and SHA-256
    recomputed: what anyone with a checkpoint and a text editor can make."""
    magic, header, _ = good.split(b"\n", 2)
    head = json.loads(header) | fields | {"payload_sha256": hashlib.sha256(payload).hexdigest(),
                                         "payload_bytes": len(payload)}
    return magic + b"\n" + json.dumps(head, sort_keys=True, separators=(",", ":")).encode() + b"\n" + payload


def test_a_crafted_checkpoint_that_would_run_code_is_refused_unread(real_checkpoint, tmp_path: Path) -> None:
    """Issue 36, fault 2: with a genuine state inside, the pickle resumed with no sign."""
    good, key = real_checkpoint
    path = checkpoint_path(tmp_path, "coordinated")
    path.write_bytes(good)
    genuine = {k: v for k, v in load(path, key).items() if k != "path"}
    marker = tmp_path / "code-ran"
    path.write_bytes(crafted(good, pickle.dumps(Touches(marker, genuine))))
    with pytest.raises(CheckpointError) as err:
        load(path, key)
    assert str(err.value) == (f"{path}: not a readable checkpoint (its payload is not the arrays and JSON of a "
                              "checkpoint: it is a pickle, which llp never loads); remove it to start anew")
    assert not marker.exists()


def coupled_key(run: Path, capsys) -> tuple[Path, list[str], str]:
    """A short coupled wild type's checkpoint path in ``run``, its ``--resume`` command and its run key,
    read from llp's own refusal of a checkpoint of another run."""
    saved = checkpoint_path(run, "wt")
    write(saved, {"format": FORMAT, "key": "another run", "case": "wt", "step": 32, "t_s": 1200.0, "parts": {}})
    command = ["run", "wt", "--hours", str(1 / 6), "--mesh-size", "3", "--no-progress", "--no-cache",
               "--out", str(run), "--resume"]
    assert main(command) == 2
    return saved, command, re.search(r"this run ([0-9a-f]{20})\)", one_line(capsys.readouterr().err)).group(1)


def test_a_crafted_checkpoint_is_refused_in_one_line_by_mech_and_run(real_checkpoint, tmp_path: Path,
                                                                     capsys) -> None:
    """The same through ``llp mech --resume`` and ``llp run --resume`` (what ``llp sweep`` and ``llp
    report`` do unasked): exit 2, one line, no code run, nothing written, the file left."""
    good, key = real_checkpoint
    marker = tmp_path / "code-ran"
    mech = tmp_path / "mech"
    saved = checkpoint_path(mech, "coordinated")
    mech.mkdir()
    saved.write_bytes(good)
    genuine = {k: v for k, v in load(saved, key).items() if k != "path"}
    saved.write_bytes(crafted(good, pickle.dumps(Touches(marker, genuine))))
    assert main([*MECH, "--out", str(mech), "--resume"]) == 2
    assert not marker.exists()
    err = one_line(capsys.readouterr().err)
    assert str(saved) in err and "it is a pickle, which llp never loads" in err
    assert sorted(p.name for p in mech.iterdir()) == [saved.name]
    run = tmp_path / "run"
    saved, command, key = coupled_key(run, capsys)
    saved.write_bytes(crafted(saved.read_bytes(), pickle.dumps(Touches(marker, {})), key=key))
    assert main(command) == 2
    assert not marker.exists()
    err = one_line(capsys.readouterr().err)
    assert str(saved) in err and "it is a pickle, which llp never loads" in err
    assert sorted(p.name for p in run.iterdir()) == [saved.name]


def test_a_real_state_comes_back_as_it_was_written(real_checkpoint, tmp_path: Path) -> None:
    """Every value of a mechanics run's parts, written again and read back: the same types and bits."""
    from .test_checkpoint_pins import same

    good, key = real_checkpoint
    path = checkpoint_path(tmp_path, "coordinated")
    path.write_bytes(good)
    state = {k: v for k, v in load(path, key).items() if k != "path"}
    again = tmp_path / "again.checkpoint"
    write(again, state)
    assert same({k: v for k, v in load(again, key).items() if k != "path"}, state)


def test_nothing_llp_reads_is_unpickled() -> None:
    """No module of the package imports a pickle (or anything that loads one) or lets NumPy load one."""
    root = Path(__file__).resolve().parents[1]
    loaders = {"pickle", "_pickle", "cPickle", "dill", "cloudpickle", "joblib", "shelve", "marshal"}
    found = []
    for source in sorted(p for folder in ("chem", "mech", "coupling") for p in (root / folder).rglob("*.py")):
        for node in ast.walk(ast.parse(source.read_text(), str(source))):
            names = ([a.name for a in node.names] if isinstance(node, ast.Import)
                     else [node.module or ""] if isinstance(node, ast.ImportFrom) else [])
            found += [f"{source.name}: import {n}" for n in names if n.split(".")[0] in loaders]
            if isinstance(node, ast.keyword) and node.arg == "allow_pickle" and not (
                    isinstance(node.value, ast.Constant) and node.value.value is False):
                found.append(f"{source.name}:{node.lineno}: allow_pickle other than False")
    assert found == []


@pytest.mark.parametrize("parts", [{}, {"chemistry": {}}, {"chemistry": {"kind": "sdf1"}},
                                   {"chemistry": {"kind": "sdf1", "inner": {}}}],
                         ids=["no-parts", "no-kind", "sdf1-without-inner", "inner-without-kind"])
def test_a_data_checkpoint_with_the_right_key_and_no_chemistry_is_one_line(parts, tmp_path: Path, capsys) -> None:
    """A hand-made checkpoint of this llp's own format, with the run's key: the coupled run read its
    chemistry part before any part was built and ended in a KeyError traceback."""
    run = tmp_path / "run"
    saved, command, key = coupled_key(run, capsys)
    write(saved, {"format": FORMAT, "key": key, "case": "wt", "step": 32, "t_s": 1200.0, "parts": parts})
    assert main(command) == 2
    err = one_line(capsys.readouterr().err)
    assert str(saved) in err and "holds no chemistry state of a coupled run" in err
    assert sorted(p.name for p in run.iterdir()) == [saved.name]
