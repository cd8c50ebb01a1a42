"""Hostile and senseless case text (issue 36, items 4, 5, 9 and 14), each refused in one line naming the
file, the key and the value, before any mesh or grid is made: a stripe grid coarser than the cells or
larger than the limit (named by the key that makes it so), a file that is not a regular one or is too
large, a description that is a document, a section of thousands of keys, arrays nested past sense."""

from __future__ import annotations

import os
import resource
import subprocess
import sys
import threading
from dataclasses import replace
from pathlib import Path

import pytest

from llpmodel.coupling import api
from llpmodel.coupling.cases.calibration import load_calibration
from llpmodel.coupling.cases.case import NESTING, TEXT_CHARS, CaseError, Reader, load_case
from llpmodel.coupling.cases.mechcase import load_mech_case
from llpmodel.coupling.cases.runcase import CASES_DIR, load_run_case
from llpmodel.coupling.cases.sdf1case import KEYS, read_sdf1
from llpmodel.coupling.cases.sweepspec import load_sweep
from llpmodel.coupling.cli import main

ROOT = Path(__file__).resolve().parents[1]
SDF1 = (CASES_DIR / "sdf1" / "wt.toml").read_text()
#: a case file of each command that reads one, and its loader
FILES = {"chem": (CASES_DIR / "wt.toml", load_case), "mech": (CASES_DIR / "mech" / "coordinated.toml", load_mech_case),
         "run": (CASES_DIR / "run" / "wt.toml", load_run_case),
         "sweep": (CASES_DIR / "sweeps" / "sdf1_margin.toml", load_sweep),
         "calibrate": (CASES_DIR / "calibration" / "sec32.toml", load_calibration)}
#: the commands that run one case file, as the CLI takes them
RUNS = {"chem": ["chem", "--hours", "0.1"], "mech": ["mech", "--cycles", "1"], "run": ["run", "--hours", "0.5"]}


@pytest.fixture
def no_meshing(monkeypatch) -> None:
    """Any mesh or stripe grid made fails the test: every refusal below comes before them."""
    def meshed(*_args, **_kwargs):
        raise AssertionError("a mesh was made for a case that should have been refused")

    for module in ("chemrun", "mechrun", "coupledrun"):
        monkeypatch.setattr(f"llpmodel.coupling.run.{module}.llp_mesh", meshed)
    monkeypatch.setattr("llpmodel.coupling.run.sdf1source.stripe_grid", meshed)


def refused(command: list[str], path: Path, capsys, out: Path) -> str:
    """The one line of ``llp COMMAND PATH``, which must exit 2 and write nothing."""
    assert main([command[0], str(path), *command[1:], "--out", str(out), "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("llp: error: ") and str(path) in err, err
    assert not out.exists()
    return err.strip()


def _sdf1_with(**keys: str) -> str:
    """The wild-type SDF-1 case with its [sdf1] ``keys`` replaced (None: left out)."""
    lines = [line for line in SDF1.splitlines() if line.split(" =")[0] not in keys]
    table = "".join(f"\n{k} = {v}" for k, v in keys.items() if v is not None)
    return ("\n".join(lines) + "\n").replace("[sdf1]", "[sdf1]" + table, 1)


# --- item 4 and 9: the stripe's grid, and the key a refusal names --------------------------------------

GRIDS = {
    "squares as large as the LLP": ({"mesh_size": '"1e4 um"'},
                                    "sdf1.mesh_size = '1e4 um': must be at most the cell radius rc = 5 um"),
    "squares just past the cell radius": ({"mesh_size": '"5.5 um"'}, "sdf1.mesh_size = '5.5 um': must be at most"),
    "a margin under one square": ({"margin": '"2 um"'},
                                  "sdf1.margin = '2 um': must be at least one square of the grid (sdf1.mesh_size, 2.5"),
    "a huge margin": ({"margin": '"1e9 um"'}, "sdf1.margin = '1e9 um': 1.92e+10 cells of the stripe's grid, past"),
    "a huge width": ({"width": '"1e9 um"'}, "sdf1.width = '1e9 um': 1.57e+11 cells of the stripe's grid, past"),
    "a huge margin, no mesh size": ({"margin": '"1e9 um"', "mesh_size": None},
                                    "sdf1.margin = '1e9 um': 1.92e+10 cells"),
    "fine squares": ({"mesh_size": '"0.05 um"'}, "sdf1.mesh_size = '0.05 um': 2.35e+07 cells"),
}


@pytest.mark.parametrize("name", sorted(GRIDS))
def test_a_senseless_stripe_grid_is_refused_naming_its_own_key(name: str, tmp_path: Path, capsys,
                                                                no_meshing) -> None:
    keys, expected = GRIDS[name]
    path = tmp_path / "case.toml"
    path.write_text(_sdf1_with(**keys))
    assert expected in refused(RUNS["run"], path, capsys, tmp_path / "runs")


def test_the_grid_bounds_are_inclusive(tmp_path: Path) -> None:
    """Squares of rc and a margin of one square are a grid; the refusals above start just past them."""
    path = tmp_path / "case.toml"
    path.write_text(_sdf1_with(mesh_size='"5 um"', margin='"5 um"'))
    sdf1 = load_run_case(path).sdf1
    assert (sdf1.mesh_size, sdf1.margin) == (5.0, 5.0)


def test_a_default_the_file_leaves_out_is_named_as_the_default() -> None:
    """Cells of radius 2 µm are finer than the default squares of 2.5 µm: the refusal names the key the
    file does not write, says it is the default, and does not blame a missing key."""
    geometry = replace(load_case(FILES["chem"][0]).geometry, rc=2.0)
    with pytest.raises(CaseError) as refusal:
        read_sdf1(Reader("case.toml", {"sdf1": {}}, {"sdf1": KEYS}, set()), geometry)
    assert str(refusal.value).startswith("case.toml: sdf1.mesh_size = '2.5 um' (the default): must be at most "
                                         "the cell radius rc = 2 um")


# --- item 5: what is read is bounded ---------------------------------------------------------------------

@pytest.mark.parametrize("kind", sorted(FILES))
def test_a_file_past_the_byte_limit_is_refused_by_every_loader(kind: str, monkeypatch) -> None:
    path, loader = FILES[kind]
    monkeypatch.setenv("LLP_MAX_CASE_BYTES", "100")
    with pytest.raises(CaseError) as refusal:
        loader(path)
    assert str(refusal.value) == (f"{path}: more than 100 bytes, past the limit of a case, sweep or calibration "
                                  "file (LLP_MAX_CASE_BYTES; set it higher to read it)")


def test_the_byte_limit_takes_a_file_of_its_size_and_refuses_one_byte_more(monkeypatch) -> None:
    path = FILES["chem"][0]
    size = path.stat().st_size
    monkeypatch.setenv("LLP_MAX_CASE_BYTES", str(size))
    assert load_case(path).name == "wt"
    monkeypatch.setenv("LLP_MAX_CASE_BYTES", str(size - 1))
    with pytest.raises(CaseError, match=f"more than {size - 1:,} bytes"):
        load_case(path)
    monkeypatch.setenv("LLP_MAX_CASE_BYTES", "a lot")
    with pytest.raises(CaseError, match=r"\$LLP_MAX_CASE_BYTES = 'a lot': must be a whole number"):
        load_case(path)


@pytest.mark.parametrize("kind", sorted(FILES))
def test_a_fifo_is_refused_without_waiting_for_a_writer(kind: str, tmp_path: Path) -> None:
    """A writer is ready with the file's text, so that a loader that opened the FIFO would read a good
    file and accept it (not hang); the writer is released at the end whatever the loader did."""
    path, loader = FILES[kind]
    fifo = tmp_path / path.name
    os.mkfifo(fifo)

    def write() -> None:
        try:
            with fifo.open("w") as fh:          # waits for a reader: the loader's open, or the release below
                fh.write(path.read_text())
        except BrokenPipeError:                 # the loader looked and closed without reading
            pass

    writer = threading.Thread(target=write, daemon=True)
    writer.start()
    try:
        with pytest.raises(CaseError) as refusal:
            loader(fifo)
    finally:
        release = os.open(fifo, os.O_RDONLY | os.O_NONBLOCK)
        writer.join()
        os.close(release)
    assert str(refusal.value) == f"{fifo}: not a regular file (a device, FIFO or socket), not a case file"


def _at_most_2_gib() -> None:
    # a loader that read /dev/zero whole would take the machine's memory: this one fails at 2 GiB instead
    resource.setrlimit(resource.RLIMIT_AS, (2 << 30, 2 << 30))


@pytest.mark.parametrize("command", ["chem", "sweep"])
def test_a_case_file_that_is_a_link_to_dev_zero_is_one_line(command: str, tmp_path: Path) -> None:
    link = tmp_path / "zero.toml"
    link.symlink_to("/dev/zero")
    out = subprocess.run([sys.executable, "-m", "llpmodel.coupling.cli", command, str(link), "--out",
                          str(tmp_path / "runs")], env=dict(os.environ, PYTHONPATH=str(ROOT)),
                         capture_output=True, text=True, preexec_fn=_at_most_2_gib)
    assert (out.returncode, out.stderr) == (
        2, f"llp: error: {link}: not a regular file (a device, FIFO or socket), not a case file\n")
    assert not (tmp_path / "runs").exists()


DESCRIBED = {"chem": (CASES_DIR / "wt.toml", 'description = "Wild type'),
             "mech": (CASES_DIR / "mech" / "coordinated.toml", 'description = "'),
             "run": (CASES_DIR / "run" / "wt.toml", 'description = "')}


def _described(kind: str, chars: int) -> str:
    path, at = DESCRIBED[kind]
    text = path.read_text()
    start = text.index(at) + len('description = "')
    return text[:start] + "d" * chars + text[text.index('"', start):]


@pytest.mark.parametrize("kind", sorted(DESCRIBED))
def test_a_description_past_a_title_is_refused_before_any_mesh(kind: str, tmp_path: Path, capsys,
                                                               no_meshing) -> None:
    path = tmp_path / "case.toml"
    path.write_text(_described(kind, TEXT_CHARS + 1))
    err = refused(RUNS[kind], path, capsys, tmp_path / "runs")
    assert ("case.description = 'dddd" in err and f"characters: {TEXT_CHARS + 1:,} characters, past the "
            f"{TEXT_CHARS} of a title" in err), err
    path.write_text(_described(kind, TEXT_CHARS))
    assert len(api.load(path, kind=kind).description) == TEXT_CHARS


# --- item 14: hostile TOML -------------------------------------------------------------------------------

@pytest.mark.parametrize("kind", sorted(RUNS))
def test_an_unknown_section_of_many_keys_is_refused_in_a_short_line(kind: str, tmp_path: Path, capsys,
                                                                    no_meshing) -> None:
    path = tmp_path / "case.toml"
    path.write_text(FILES[kind][0].read_text() + "\n[junk]\n" + "".join(f"k{i} = {i}\n" for i in range(20_000)))
    err = refused(RUNS[kind], path, capsys, tmp_path / "runs")
    assert ": junk = {'k0': 0, 'k1': 1, 'k2': 2, 'k3': 3, 'k4': 4, 'k5': 5, ... and 19,994 more}: unknown section" \
        in err and len(err) < 600, err[:600]


def test_a_value_of_long_strings_is_cut_whatever_its_shape(tmp_path: Path) -> None:
    path = tmp_path / "case.toml"
    table = ", ".join(f'a{i} = ["{"y" * 500}", ["{"z" * 500}"]]' for i in range(50))
    path.write_text(FILES["chem"][0].read_text().replace("[run]", f"[run]\nx = {{{table}}}"))
    with pytest.raises(CaseError, match=r"run\.x = \{'a0': \['yyy.*\.\.\. and 420 more characters.*\(cut\): "
                                        "unknown key") as refusal:
        load_case(path)
    assert len(str(refusal.value)) < 600


def _nested(depth: int) -> str:
    return "[" * depth + "]" * depth


@pytest.mark.parametrize("kind", sorted(FILES))
def test_arrays_nested_past_the_parser_are_one_line(kind: str, tmp_path: Path) -> None:
    """100,000 levels: tomllib's own recursion gives out (a RecursionError traceback)."""
    path, loader = FILES[kind]
    deep = tmp_path / path.name
    deep.write_text(f"x = {_nested(100_000)}\n" + path.read_text())
    with pytest.raises(CaseError) as refusal:
        loader(deep)
    assert str(refusal.value) == f"{deep}: not valid TOML: nested too deeply to parse (at most {NESTING} levels)"


@pytest.mark.parametrize("kind", sorted(RUNS))
def test_arrays_nested_past_sense_are_refused_naming_the_key(kind: str, tmp_path: Path, capsys,
                                                             no_meshing) -> None:
    """Past :data:`NESTING` levels but within the parser's reach: refused on read, as every file is, so
    no loader recurses into it."""
    path = tmp_path / "case.toml"
    path.write_text(FILES[kind][0].read_text().replace("[run]", f"[run]\nx = {_nested(NESTING)}", 1))
    err = refused(RUNS[kind], path, capsys, tmp_path / "runs")
    # the file's table, [run], then the lists: the 15th list is the 17th level, and holds two more
    assert f": run.x{'[0]' * (NESTING - 2)} = [[]]: nested past {NESTING} levels of tables and arrays" in err
    path.write_text(FILES[kind][0].read_text().replace("[run]", f"[run]\nx = {_nested(NESTING - 2)}", 1))
    with pytest.raises(CaseError, match="run.x = .*unknown key"):     # 16 levels: read, then an unknown key
        api.load(path, kind=kind)


def test_a_coupled_case_handed_as_data_is_checked_before_it_is_copied() -> None:
    """The API's ``data``: tables already parsed, as a sweep's overrides make them; copy.deepcopy of
    5,000 levels ended in a RecursionError traceback."""
    deep: list = []
    for _ in range(5_000):
        deep = [deep]
    data = {"case": {"chemistry": "wt", "mechanics": "coordinated", "x": deep}}
    with pytest.raises(CaseError, match=rf"^here: case\.x(\[0\]){{{NESTING - 2}}} = \[\[\[\[\.\.\.\]\]\]\]: nested past"):
        load_run_case(CASES_DIR / "run" / "wt.toml", data=data, where="here")
