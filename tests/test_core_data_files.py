"""Posture data files (``fdms fit --data``/``--demos``) and a synergy database's arrays
are read within bounds: a CSV that is a FIFO or ``/dev/zero`` is refused, not waited on
or read until memory runs out; an ``.npz`` or ``.mat`` whose members declare far more
than the file holds (a decompression bomb) is refused before anything is decompressed
(synergies/arrayfile.py); a database's arrays and fields are checked (shapes for its
joints, finite numbers, integers) before anything streams from them. One line naming
the file, an FdmsError (exit 2)."""

from __future__ import annotations

import copy
import os
import zipfile
from pathlib import Path

import numpy as np
import pytest
import scipy.io
import yaml
from alias_tree import billion_laughs
from fdms_cli import run_fdms

from synergies import arrayfile
from synergies.database import GRASP_POSTURES_KEY as GRASP
from synergies.database import SynergyDatabase
from synergies.datasets import grasp_set
from synergies.errors import DatabaseError, FdmsError
from synergies.hand import HAND
from synergies.io import MAX_CSV_BYTES, load_postures

# Declared 24 MB of zeros: past FREE_BYTES, in a file of some 25 kB.
BOMB_ROWS = 300_000


def write_npz_bomb(path: Path, rows: int = BOMB_ROWS, *, header_rows: int | None = None) -> Path:
    """An .npz whose postures.npy is ``rows`` x 10 float64 zeros, deflated (as the
    reviewer's mkbomb.py); ``header_rows``: the shape its header claims, if another."""
    header = {"descr": "<f8", "fortran_order": False, "shape": (header_rows or rows, 10)}
    with (
        zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED, compresslevel=9) as archive,
        archive.open("postures.npy", "w", force_zip64=True) as member,
    ):
        np.lib.format.write_array_header_1_0(member, header)
        block = bytes(80 * 10_000)
        for start in range(0, rows, 10_000):
            member.write(block[: 80 * min(10_000, rows - start)])
    return path


def one_line(caught: pytest.ExceptionInfo[FdmsError], path: Path) -> str:
    message = str(caught.value)
    assert str(path) in message and "\n" not in message, message
    return message


def grasp_csv(path: Path) -> Path:
    rows = [",".join(repr(float(v)) for v in row) for row in grasp_set()]
    path.write_text("\n".join([",".join(HAND.joints), *rows]) + "\n")
    return path


@pytest.mark.parametrize("suffix", [".csv", ".npz", ".mat"])
@pytest.mark.parametrize("kind", ["fifo", "/dev/zero"])
def test_a_data_file_that_is_no_regular_file_is_refused(
    tmp_path: Path, suffix: str, kind: str
) -> None:
    path = tmp_path / f"data{suffix}"
    if kind == "fifo":
        os.mkfifo(path)  # nobody writes: a blocking open would wait forever
    else:
        path.symlink_to("/dev/zero")
    with pytest.raises(FdmsError, match="not a regular file") as caught:
        load_postures(path)
    one_line(caught, path)


def test_a_csv_larger_than_its_limit_is_refused_unread(tmp_path: Path) -> None:
    path = tmp_path / "huge.csv"
    with path.open("wb") as stream:  # sparse: costs no disk
        stream.truncate(MAX_CSV_BYTES + 1)
    with pytest.raises(FdmsError, match=f"larger than {MAX_CSV_BYTES}") as caught:
        load_postures(path)
    one_line(caught, path)


def test_a_csv_read_through_the_bounded_reader_loads_as_before(tmp_path: Path) -> None:
    path = grasp_csv(tmp_path / "grasps.csv")
    path.write_bytes(b"\xef\xbb\xbf" + path.read_bytes().replace(b"\n", b"\r\n"))  # BOM, CRLF
    assert np.array_equal(load_postures(path).postures, grasp_set())


def test_an_npz_bomb_is_refused_before_it_is_decompressed(tmp_path: Path) -> None:
    path = write_npz_bomb(tmp_path / "bomb.npz")
    assert path.stat().st_size < 100_000
    with pytest.raises(FdmsError, match="arrays of 24000128 bytes once decompressed") as caught:
        load_postures(path)
    one_line(caught, path)


def test_an_npz_member_whose_header_claims_more_than_it_holds_is_refused(tmp_path: Path) -> None:
    path = write_npz_bomb(tmp_path / "liar.npz", rows=1000, header_rows=10**9)
    with pytest.raises(FdmsError, match=r"array 'postures': declares shape \(1000000000, 10\)"):
        load_postures(path)


def test_an_npz_of_python_objects_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "objects.npz"
    np.savez(path, postures=np.array([[{"a": 1}] * 10] * 20, dtype=object))
    with pytest.raises(FdmsError, match="holds Python objects") as caught:
        load_postures(path)
    one_line(caught, path)


def test_a_mat_bomb_is_refused_before_it_is_decompressed(tmp_path: Path) -> None:
    path = tmp_path / "bomb.mat"
    scipy.io.savemat(path, {"postures": np.zeros((BOMB_ROWS, 10))}, do_compression=True)
    assert path.stat().st_size < 100_000
    with pytest.raises(FdmsError, match="variables of more than 16777216 bytes") as caught:
        load_postures(path)
    one_line(caught, path)


@pytest.mark.parametrize("compressed", [False, True])
@pytest.mark.parametrize("suffix", [".npz", ".mat"])
def test_real_array_files_load_exactly(tmp_path: Path, suffix: str, compressed: bool) -> None:
    path = tmp_path / f"grasps{suffix}"
    names = np.array(HAND.joints)
    if suffix == ".npz":
        (np.savez_compressed if compressed else np.savez)(
            path, postures=grasp_set(), joint_names=names
        )
    else:
        scipy.io.savemat(
            path, {"postures": grasp_set(), "joint_names": names}, do_compression=compressed
        )
    assert np.array_equal(load_postures(path).postures, grasp_set())


def test_fdms_fit_refuses_an_npz_bomb_with_exit_2(tmp_path: Path) -> None:
    bomb = write_npz_bomb(tmp_path / "bomb.npz")
    result = run_fdms("fit", "--data", str(bomb), "-o", str(tmp_path / "db.yaml"), timeout=120)
    assert result.returncode == 2, result.stderr[-500:]
    assert f"{bomb}: arrays of 24000128 bytes" in result.stderr
    assert result.stderr.count("\n") == 1


def test_the_ratio_limit_starts_past_the_free_bytes(tmp_path: Path) -> None:
    # Just under FREE_BYTES of zeros: any ratio is fine for a file that small.
    rows = arrayfile.FREE_BYTES // 80 - 10
    path = write_npz_bomb(tmp_path / "zeros.npz", rows=rows)
    assert arrayfile.read_npz(path, FdmsError)["postures"].shape == (rows, 10)


# -- the synergy database's arrays (fdms project --db, fdms serve --db) -------------------


@pytest.fixture(scope="module")
def saved_database(tmp_path_factory: pytest.TempPathFactory) -> tuple[dict, dict]:
    """What ``fdms fit -o db.yaml`` writes, selector included: (document, arrays)."""
    database = SynergyDatabase.build(grasp_set()[::4])
    database.auto_selector()
    path = database.save(tmp_path_factory.mktemp("db") / "db.yaml")
    with np.load(path.with_suffix(".npz")) as npz:
        arrays = {key: npz[key] for key in npz.files}
    return yaml.safe_load(path.read_text()), arrays


def _edit_grasp(field: str, value: object):
    def edit(document: dict, arrays: dict, folder: Path) -> None:
        document["synergies"][0][field] = value

    return edit


def _array(key: str, value: np.ndarray):
    def edit(document: dict, arrays: dict, folder: Path) -> None:
        arrays[key] = value

    return edit


def _arrays_file(make):
    def edit(document: dict, arrays: dict, folder: Path) -> None:
        document["arrays"] = make(folder).name

    return edit


def _fifo(folder: Path) -> Path:
    os.mkfifo(folder / "fifo.npz")  # nobody writes: a blocking open would wait forever
    return folder / "fifo.npz"


def _selector_number(document: dict, arrays: dict, folder: Path) -> None:
    document["selector"]["stay"] = "abc"


DATABASE_EDITS = {
    "arrays a fifo": (_arrays_file(_fifo), "fifo.npz: cannot read the database arrays"),
    "arrays a bomb": (
        _arrays_file(lambda folder: write_npz_bomb(folder / "bomb.npz")),
        r"bomb.npz: cannot read the database arrays \(arrays of 24000128 bytes",
    ),
    "n_samples text": (_edit_grasp("n_samples", "abc"), "'grasp': n_samples must be a positive"),
    "n_samples inf": (
        _edit_grasp("n_samples", float("inf")),
        "'grasp': n_samples must be a positive",
    ),
    "components 1-D": (
        _array("grasp/components", np.zeros(3)),
        r"'grasp': components has shape \(3,\), expected \(10, 10\)",
    ),
    "components 3-D": (
        _array("grasp/components", np.zeros((2, 2, 2))),
        r"'grasp': components has shape \(2, 2, 2\)",
    ),
    "components text": (
        _array("grasp/components", np.array(["a"] * 100).reshape(10, 10)),
        "'grasp': components is not a numeric array",
    ),
    "mean NaN": (
        _array("grasp/mean", np.full(10, np.nan)),
        "'grasp': mean has a NaN or infinite value",
    ),
    "eigenvalues negative": (
        _array("grasp/eigenvalues", -np.ones(10)),
        "'grasp': eigenvalues has a negative value",
    ),
    "grasp postures 1-D": (
        _array("grasp_postures", np.zeros(3)),
        r"grasp_postures has shape \(3,\) of float64, expected \(n_postures, 10\)",
    ),
    "grasp postures NaN": (
        _array("grasp_postures", np.full((20, 10), np.nan)),
        "grasp_postures has a NaN or infinite value",
    ),
    "selector number": (_selector_number, "selector: stay must be a number"),
}


def _write_database(saved: tuple[dict, dict], folder: Path, name: str) -> Path:
    document, arrays = copy.deepcopy(saved[0]), dict(saved[1])
    edit, _ = DATABASE_EDITS[name]
    edit(document, arrays, folder)
    np.savez(folder / "db.npz", **arrays)
    path = folder / "db.yaml"
    path.write_text(yaml.safe_dump(document, sort_keys=False))
    return path


def test_the_saved_database_loads_unedited(saved_database: tuple[dict, dict], tmp_path: Path):
    document, arrays = saved_database
    np.savez(tmp_path / "db.npz", **arrays)
    (tmp_path / "db.yaml").write_text(yaml.safe_dump(document, sort_keys=False))
    loaded = SynergyDatabase.load(tmp_path / "db.yaml")
    assert loaded.selector is not None and np.array_equal(loaded.grasp_postures, arrays[GRASP])


@pytest.mark.parametrize("name", list(DATABASE_EDITS))
def test_a_database_with_bad_arrays_or_fields_is_one_line_naming_the_field(
    saved_database: tuple[dict, dict], tmp_path: Path, name: str
) -> None:
    path = _write_database(saved_database, tmp_path, name)
    with pytest.raises(DatabaseError, match=DATABASE_EDITS[name][1]) as caught:
        SynergyDatabase.load(path)
    assert "\n" not in str(caught.value)


@pytest.mark.parametrize("name", ["mean NaN", "n_samples text", "components 3-D"])
def test_fdms_project_refuses_an_edited_database_with_exit_2(
    saved_database: tuple[dict, dict], tmp_path: Path, name: str
) -> None:
    path = _write_database(saved_database, tmp_path, name)
    result = run_fdms("project", "--db", str(path), "--seconds", "0.2", timeout=120)
    assert result.returncode == 2, result.stderr[-500:]
    assert str(path) in result.stderr and result.stderr.count("\n") == 1, result.stderr


def _tree_at(*keys: object):
    def edit(document: dict) -> None:
        node = document
        for key in keys[:-1]:
            node = node[key]  # type: ignore[index]
        node[keys[-1]] = "__TREE__"  # type: ignore[index]

    return edit


TREE_FIELDS = {
    "arrays": _tree_at("arrays"),
    "grasp postures joints": _tree_at("grasp_postures_joints"),
    "synergy name": _tree_at("synergies", 0, "name"),
    "synergy kind": _tree_at("synergies", 0, "kind"),
    "synergy joints": _tree_at("synergies", 0, "joints"),
    "synergy array key": _tree_at("synergies", 0, "arrays", "mean"),
    "synergy source hash": _tree_at("synergies", 0, "source_hash"),
}


@pytest.mark.parametrize("name", list(TREE_FIELDS))
def test_an_alias_tree_in_a_database_field_is_a_short_one_line_error(
    saved_database: tuple[dict, dict], tmp_path: Path, name: str
) -> None:
    """str() of the value in the message built all 10**9 leaves (a 7.7 KB file gave a
    72 MB message at 7 levels; this one has 9)."""
    document, arrays = copy.deepcopy(saved_database[0]), dict(saved_database[1])
    TREE_FIELDS[name](document)
    np.savez(tmp_path / "db.npz", **arrays)
    text = yaml.safe_dump(document, sort_keys=False)
    assert text.count("__TREE__") == 1
    path = tmp_path / "db.yaml"
    path.write_text(text.replace("__TREE__", billion_laughs()))
    with pytest.raises(FdmsError) as caught:
        SynergyDatabase.load(path)
    message = str(caught.value)
    assert str(path) in message and "\n" not in message and len(message) < 600, message
