"""Posture data files (``fdms fit --data``/``--demos``) are read within bounds: a CSV
that is a FIFO or ``/dev/zero`` is refused, not waited on or read until memory runs out;
an ``.npz`` or ``.mat`` whose members declare far more than the file holds (a
decompression bomb) is refused before anything is decompressed (synergies/arrayfile.py).
One line naming the file, an FdmsError (exit 2)."""

from __future__ import annotations

import os
import zipfile
from pathlib import Path

import numpy as np
import pytest
import scipy.io
from fdms_cli import run_fdms

from synergies import arrayfile
from synergies.datasets import grasp_set
from synergies.errors import FdmsError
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
