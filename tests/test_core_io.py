"""Loading posture data (CSV, .mat, .npz, column maps, degrees, CyberGlove) and bad input."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import scipy.io
from hypothesis import given, settings
from hypothesis import strategies as st

from synergies.errors import DataError, FdmsError
from synergies.glove import (
    GLOVE_18,
    GLOVE_22,
    default_retarget_matrix,
    glove_angles_from_hand,
    glove_layout,
)
from synergies.hand import HAND, JOINTS
from synergies.io import ColumnMap, load_postures

PROPERTY = settings(max_examples=40, deadline=None)
MID = (HAND.lower + HAND.upper) / 2


def postures(seed: int = 0, n: int = 30) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return rng.uniform(HAND.lower + 0.05, HAND.upper - 0.05, (n, 10))


def write_csv(path: Path, header: list[str], rows: list[list[object]]) -> Path:
    lines = [",".join(header)] + [
        ",".join(repr(v) if isinstance(v, float) else str(v) for v in r) for r in rows
    ]
    path.write_text("\n".join(lines) + "\n")
    return path


def one_line(err: pytest.ExceptionInfo[DataError]) -> str:
    message = str(err.value)
    assert "\n" not in message
    assert isinstance(err.value, FdmsError) and isinstance(err.value, ValueError)
    return message


# -- reading ----------------------------------------------------------------------------------------


@PROPERTY
@given(st.integers(0, 2**32 - 1), st.permutations(range(10)), st.booleans())
def test_csv_round_trips_exactly_in_any_column_order(
    seed: int, order: list[int], with_time: bool
) -> None:
    import tempfile

    data = postures(seed, 15)
    header = [JOINTS[i] for i in order]
    rows = [[float(x) for x in row[order]] for row in data]
    if with_time:
        header = ["t", *header]
        rows = [[i * 0.01, *r] for i, r in enumerate(rows)]
    with tempfile.TemporaryDirectory() as folder:
        loaded = load_postures(write_csv(Path(folder) / "p.csv", header, rows))
    assert np.array_equal(loaded.postures, data)  # repr() floats parse back exactly
    assert loaded.columns == tuple(JOINTS[i] for i in order)


def test_npz_and_mat_load_with_and_without_names(tmp_path: Path) -> None:
    data = postures(1)
    np.savez(tmp_path / "a.npz", postures=data)
    assert np.array_equal(load_postures(tmp_path / "a.npz").postures, data)
    reversed_names = np.array(JOINTS[::-1])
    np.savez(tmp_path / "b.npz", postures=data[:, ::-1], joint_names=reversed_names)
    assert np.array_equal(load_postures(tmp_path / "b.npz").postures, data)
    np.savez(tmp_path / "c.npz", anything=data)  # exactly one 2-D array
    assert np.array_equal(load_postures(tmp_path / "c.npz").postures, data)
    scipy.io.savemat(tmp_path / "d.mat", {"postures": data, "joint_names": np.array(JOINTS)})
    assert np.array_equal(load_postures(tmp_path / "d.mat").postures, data)
    scipy.io.savemat(tmp_path / "e.mat", {"q": data})
    assert np.array_equal(load_postures(tmp_path / "e.mat").postures, data)


def test_degrees_are_converted(tmp_path: Path) -> None:
    radians = postures(2)
    degrees = np.rad2deg(radians)
    path = write_csv(tmp_path / "deg.csv", list(JOINTS), [[float(x) for x in r] for r in degrees])
    loaded = load_postures(path, degrees=True)
    assert np.array_equal(loaded.postures, np.deg2rad(degrees))
    np.testing.assert_allclose(loaded.postures, radians, rtol=1e-14)
    # without the flag the numbers are taken as radians
    assert np.array_equal(load_postures(path).postures, degrees)
    # the column map can say degrees too
    (tmp_path / "map.yaml").write_text("columns: {}\ndegrees: true\n")
    assert np.array_equal(load_postures(path, tmp_path / "map.yaml").postures, np.deg2rad(degrees))


def test_column_map_renames_and_ignores(tmp_path: Path) -> None:
    data = postures(3)
    names = [f"j{i}" for i in range(10)]
    path = write_csv(
        tmp_path / "x.csv", ["frame", *names], [[i, *map(float, r)] for i, r in enumerate(data)]
    )
    with pytest.raises(DataError, match=r"column 'frame'.*unknown joint name.*give a column map"):
        load_postures(path)
    mapping = "\n".join(f"  j{i}: {JOINTS[i]}" for i in range(10))
    (tmp_path / "map.yaml").write_text(f"columns:\n{mapping}\nignore: [frame]\n")
    loaded = load_postures(path, tmp_path / "map.yaml")
    assert np.array_equal(loaded.postures, data)
    assert loaded.columns == tuple(names)
    column_map = ColumnMap.load(tmp_path / "map.yaml")
    assert np.array_equal(load_postures(path, column_map).postures, data)
    assert column_map.ignore == ("frame",) and column_map.degrees is False


def test_column_map_errors(tmp_path: Path) -> None:
    with pytest.raises(DataError, match="no such column map file"):
        ColumnMap.load(tmp_path / "none.yaml")
    cases = {
        "columns: [a, b]\n": "needs a 'columns' mapping",
        "columns: {a: wrist}\n": r"column 'a'.*maps to unknown name 'wrist'; valid: hand joints \(thumb_rot",
        "columns: {a: thumb_rot}\nignore: frame\n": "'ignore' must be a list",
        "columns: {a: [\n": "not valid YAML",
    }
    for text, message in cases.items():
        (tmp_path / "m.yaml").write_text(text)
        with pytest.raises(DataError, match=message) as info:
            ColumnMap.load(tmp_path / "m.yaml")
        assert str(tmp_path / "m.yaml") in one_line(info)


@pytest.mark.parametrize("layout", [GLOVE_22, GLOVE_18])
def test_cyberglove_layouts_map_to_the_hand(layout: tuple[str, ...], tmp_path: Path) -> None:
    assert glove_layout(len(layout)) == layout
    data = postures(4)
    angles = glove_angles_from_hand(data, layout)
    matrix, offset = default_retarget_matrix(layout)
    np.testing.assert_allclose(HAND.clamp(angles @ matrix.T + offset), data, atol=1e-12)
    path = write_csv(tmp_path / "glove.csv", list(layout), [[float(x) for x in r] for r in angles])
    np.testing.assert_allclose(load_postures(path).postures, data, atol=1e-12)
    np.savez(tmp_path / "glove.npz", postures=angles)  # no names: layout from the column count
    np.testing.assert_allclose(load_postures(tmp_path / "glove.npz").postures, data, atol=1e-12)


def test_glove_layouts() -> None:
    assert len(GLOVE_22) == 22 and len(GLOVE_18) == 18
    assert GLOVE_22[:4] == ("ThumbRotate", "ThumbMPJ", "ThumbIJ", "ThumbAb")
    assert GLOVE_22[-3:] == ("PalmArch", "WristPitch", "WristYaw")
    assert (
        tuple(s for s in GLOVE_22 if s not in ("IndexDIJ", "MiddleDIJ", "RingDIJ", "PinkieDIJ"))
        == GLOVE_18
    )
    with pytest.raises(FdmsError, match="unknown CyberGlove sensor count '14'; valid: 18, 22"):
        glove_layout(14)


# -- bad input ----------------------------------------------------------------------------------


@pytest.mark.parametrize("bad", ["nan", "inf", "-inf", "NaN"])
def test_nan_or_inf_names_file_row_and_column(bad: str, tmp_path: Path) -> None:
    data = postures(5)
    rows: list[list[object]] = [[float(x) for x in r] for r in data]
    rows[3][4] = bad  # data row 4 = file line 5 (the header is line 1)
    path = write_csv(tmp_path / "bad.csv", list(JOINTS), rows)
    with pytest.raises(DataError) as info:
        load_postures(path)
    message = one_line(info)
    assert message == f"{path} (row 5, column 'middle_mcp'): value is NaN or inf"
    assert (info.value.row, info.value.column) == (5, "middle_mcp")


def test_nan_in_npz_names_row_and_column(tmp_path: Path) -> None:
    data = postures(6)
    data[7, 2] = np.nan
    np.savez(tmp_path / "bad.npz", postures=data)
    with pytest.raises(DataError) as info:
        load_postures(tmp_path / "bad.npz")
    assert (
        one_line(info) == f"{tmp_path / 'bad.npz'} (row 8, column 'index_mcp'): value is NaN or inf"
    )


def test_ragged_rows_name_the_row(tmp_path: Path) -> None:
    rows: list[list[object]] = [[float(x) for x in r] for r in postures(7)]
    rows[5] = rows[5][:9]
    path = write_csv(tmp_path / "ragged.csv", list(JOINTS), rows)
    with pytest.raises(DataError) as info:
        load_postures(path)
    assert one_line(info) == f"{path} (row 7): has 9 fields, header has 10"
    assert info.value.row == 7


def test_ragged_row_number_counts_blank_lines(tmp_path: Path) -> None:
    # A blank line before the bad row: the reported row must still be the file's line.
    rows = [",".join(repr(float(x)) for x in r) for r in postures(7)]
    rows[5] = ",".join(rows[5].split(",")[:9])
    path = tmp_path / "ragged.csv"
    path.write_text(
        ",".join(JOINTS) + "\n" + "\n".join(rows[:2]) + "\n\n" + "\n".join(rows[2:]) + "\n"
    )
    # file lines: 1 header, 2-3 rows 0-1, 4 blank, 5.. rows 2..; row 5 is on line 8
    with pytest.raises(DataError, match=r"\(row 8\): has 9 fields"):
        load_postures(path)
    # the same for a NaN after a blank line
    rows = [",".join(repr(float(x)) for x in r) for r in postures(7)]
    rows[5] = "nan," + ",".join(rows[5].split(",")[1:])
    path.write_text(
        ",".join(JOINTS) + "\n" + "\n".join(rows[:2]) + "\n\n" + "\n".join(rows[2:]) + "\n"
    )
    with pytest.raises(DataError, match=r"\(row 8, column 'thumb_rot'\): value is NaN or inf"):
        load_postures(path)


def test_non_numbers_name_row_and_column(tmp_path: Path) -> None:
    rows: list[list[object]] = [[float(x) for x in r] for r in postures(8)]
    rows[0][9] = "abc"
    path = write_csv(tmp_path / "text.csv", list(JOINTS), rows)
    with pytest.raises(DataError) as info:
        load_postures(path)
    assert one_line(info) == f"{path} (row 2, column 'pinky_pip'): 'abc' is not a number"


def test_fewer_samples_than_joints(tmp_path: Path) -> None:
    path = write_csv(
        tmp_path / "few.csv", list(JOINTS), [[float(x) for x in r] for r in postures(9, 9)]
    )
    with pytest.raises(DataError) as info:
        load_postures(path)
    assert one_line(info) == f"{path}: 9 samples, fewer than the 10 joints PCA needs"
    ten = write_csv(
        tmp_path / "ten.csv", list(JOINTS), [[float(x) for x in r] for r in postures(9, 10)]
    )
    assert load_postures(ten).postures.shape == (10, 10)


def test_constant_column_is_named(tmp_path: Path) -> None:
    data = postures(10)
    data[:, 6] = 0.25
    path = write_csv(tmp_path / "const.csv", list(JOINTS), [[float(x) for x in r] for r in data])
    with pytest.raises(DataError) as info:
        load_postures(path)
    assert (
        one_line(info)
        == f"{path} (column 'ring_mcp'): column is constant (zero variance): PCA is undefined"
    )
    assert info.value.column == "ring_mcp"


def test_unknown_joint_names_are_named(tmp_path: Path) -> None:
    header = list(JOINTS)
    header[3] = "index_dip"
    path = write_csv(tmp_path / "names.csv", header, [[float(x) for x in r] for r in postures(11)])
    with pytest.raises(DataError) as info:
        load_postures(path)
    message = one_line(info)
    assert message.startswith(
        f"{path} (column 'index_dip'): unknown joint name; valid: hand joints (thumb_rot"
    )
    assert info.value.column == "index_dip"


def test_missing_joint_and_duplicates_and_mixed_columns(tmp_path: Path) -> None:
    data = postures(12)
    path = write_csv(
        tmp_path / "nine.csv", list(JOINTS[:9]), [[float(x) for x in r[:9]] for r in data]
    )
    with pytest.raises(DataError, match="no column for joint.*pinky_pip"):
        load_postures(path)
    (tmp_path / "dup.yaml").write_text("columns: {a: thumb_rot}\n")
    dup = write_csv(tmp_path / "dup.csv", ["a", *JOINTS], [[0.1, *map(float, r)] for r in data])
    with pytest.raises(DataError, match=r"names map to the same joint twice: \['thumb_rot'\]"):
        load_postures(dup, tmp_path / "dup.yaml")
    mixed = write_csv(
        tmp_path / "mixed.csv", ["IndexMPJ", *JOINTS], [[0.1, *map(float, r)] for r in data]
    )
    with pytest.raises(DataError, match="mixes hand joint and glove sensor columns"):
        load_postures(mixed)


def test_missing_file_directory_and_unknown_type(tmp_path: Path) -> None:
    with pytest.raises(DataError) as info:
        load_postures(tmp_path / "nothing.csv")
    assert one_line(info) == f"{tmp_path / 'nothing.csv'}: no such file"
    with pytest.raises(DataError, match="is a directory"):
        load_postures(tmp_path)
    (tmp_path / "x.txt").write_text("thumb_rot\n1\n")
    with pytest.raises(DataError, match=r"unknown file type '.txt'; valid: .csv, .mat, .npz"):
        load_postures(tmp_path / "x.txt")
    (tmp_path / "empty.csv").write_text("\n\n")
    with pytest.raises(DataError, match="file is empty"):
        load_postures(tmp_path / "empty.csv")


def test_foreign_npz_and_mat_files(tmp_path: Path) -> None:
    (tmp_path / "text.npz").write_text("this is not a zip archive")
    with pytest.raises(DataError, match="not a readable NPZ file") as info:
        load_postures(tmp_path / "text.npz")
    assert str(tmp_path / "text.npz") in one_line(info)
    (tmp_path / "text.mat").write_bytes(b"\x00\x01garbage" * 20)
    with pytest.raises(DataError, match="not a readable MATLAB file"):
        load_postures(tmp_path / "text.mat")
    np.savez(tmp_path / "two.npz", a=postures(1), b=postures(2))
    with pytest.raises(DataError, match="expected a variable 'postures'"):
        load_postures(tmp_path / "two.npz")
    np.savez(tmp_path / "none.npz", words=np.array(["a", "b"]))
    with pytest.raises(DataError, match="expected a variable 'postures'"):
        load_postures(tmp_path / "none.npz")
    np.savez(tmp_path / "cols.npz", postures=np.ones((20, 7)) * np.arange(20)[:, None])
    with pytest.raises(DataError, match="7 columns and no 'joint_names' variable"):
        load_postures(tmp_path / "cols.npz")
    np.savez(tmp_path / "names.npz", postures=postures(3), joint_names=np.array(JOINTS[:9]))
    with pytest.raises(DataError, match="9 names for 10 columns"):
        load_postures(tmp_path / "names.npz")
    np.savez(tmp_path / "threed.npz", postures=np.ones((2, 3, 10)))
    with pytest.raises(DataError, match=r"postures must be 2-D"):
        load_postures(tmp_path / "threed.npz")
    scipy.io.savemat(tmp_path / "two.mat", {"a": postures(1), "b": postures(2)})
    with pytest.raises(DataError, match="expected a variable 'postures'"):
        load_postures(tmp_path / "two.mat")
