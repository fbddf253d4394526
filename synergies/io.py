"""Loading posture data: CSV, MATLAB .mat and NumPy .npz, with an optional column map.

Columns are named by hand joints (``thumb_rot`` ... ``pinky_pip``) or by CyberGlove
sensors (``ThumbRotate`` ... ``WristYaw``, 22 or 18 of them); glove columns are mapped
to the hand by the default retargeting map of :mod:`synergies.glove`. A CSV whose
header holds exactly the 10 joint names (any order, optionally with a ``t``/``time``
column) needs no map. A YAML column map renames file columns::

    columns:            # file column -> hand joint or glove sensor
      th_rot: thumb_rot
      idx1: index_mcp
    degrees: true       # optional; same as --degrees
    ignore: [frame]     # optional columns to skip

Every problem raises :class:`DataError` naming the file, the row or column, and the
problem: a missing file, NaN or inf, ragged rows, unknown names, fewer samples than
joints, a constant column.
"""

from __future__ import annotations

import csv
import io
from dataclasses import dataclass
from pathlib import Path
from typing import Any, cast

import numpy as np

from synergies.arrayfile import read_mat, read_npz
from synergies.errors import DataError
from synergies.glove import GLOVE_22, default_retarget_matrix
from synergies.hand import HAND
from synergies.textfile import read_text_file, read_yaml_file, shown

TIME_COLUMNS = ("t", "time", "timestamp", "stamp")
# A CSV is parsed into Python lists (some ten times its size): 64 MiB holds half a
# million postures; larger data sets belong in .npz (synergies.arrayfile's limit).
MAX_CSV_BYTES = 64 * 1024**2


@dataclass(frozen=True)
class ColumnMap:
    columns: dict[str, str]
    degrees: bool = False
    ignore: tuple[str, ...] = ()

    @classmethod
    def load(cls, path: str | Path) -> ColumnMap:
        file = Path(path)
        if not file.is_file():
            raise DataError(str(file), "no such column map file")
        # not /dev/zero, nor a FIFO, nor nested too deeply
        document = read_yaml_file(
            file, lambda problem: DataError(str(file), f"column map: {problem}")
        )
        if not isinstance(document, dict) or not isinstance(document.get("columns"), dict):
            raise DataError(str(file), "column map needs a 'columns' mapping: file column -> joint")
        # str() of a structure is its full repr: endless for an alias tree
        columns = {str(k): v for k, v in document["columns"].items()}
        for source, target in columns.items():
            if not isinstance(target, str):
                raise DataError(str(file), f"maps to {shown(target)}, not a name", column=source)
        valid = set(HAND.joints) | set(GLOVE_22)
        for source, target in columns.items():
            if target not in valid:
                raise DataError(
                    str(file),
                    f"maps to unknown name {target!r}; valid: hand joints "
                    f"({', '.join(HAND.joints)}) or CyberGlove sensors",
                    column=source,
                )
        ignore = document.get("ignore", [])
        if not isinstance(ignore, list) or not all(isinstance(c, (str, int)) for c in ignore):
            raise DataError(str(file), "'ignore' must be a list of column names")
        return cls(columns, bool(document.get("degrees", False)), tuple(str(c) for c in ignore))


@dataclass(frozen=True)
class PostureData:
    source: str
    postures: np.ndarray  # (n, 10) radians, canonical joint order
    columns: tuple[str, ...]  # the file's columns that were used, as named in the file


def _read_csv(path: Path) -> tuple[list[str], np.ndarray, list[int]]:
    """Header, values, and the file line number of every data row (blank lines skipped)."""
    # Bounded: not a FIFO (the open would wait), not /dev/zero (read until memory runs
    # out). Spreadsheet programs start CSV files with a byte-order mark.
    text = read_text_file(path, MAX_CSV_BYTES).removeprefix("\ufeff")
    reader = csv.reader(io.StringIO(text, newline=""))
    numbered = [(reader.line_num, row) for row in reader]
    numbered = [(line, row) for line, row in numbered if any(cell.strip() for cell in row)]
    if not numbered:
        raise DataError(str(path), "file is empty")
    header = [cell.strip() for cell in numbered[0][1]]
    lines = [line for line, _ in numbered[1:]]
    values = np.empty((len(lines), len(header)))
    for index, (line, row) in enumerate(numbered[1:]):
        if len(row) != len(header):
            raise DataError(str(path), f"has {len(row)} fields, header has {len(header)}", row=line)
        for col, cell in enumerate(row):
            try:
                values[index, col] = float(cell)
            except ValueError:
                raise DataError(
                    str(path), f"{cell.strip()!r} is not a number", row=line, column=header[col]
                ) from None
    return header, values, lines


def _read_matrix_file(path: Path) -> tuple[list[str], np.ndarray, list[int]]:
    # Declared sizes checked before anything is decompressed (a 233 kB bomb is not 855 MB).
    read = read_mat if path.suffix.lower() == ".mat" else read_npz
    variables = read(path, lambda problem: DataError(str(path), problem))
    names_value = next(
        (variables[k] for k in ("joint_names", "names", "columns") if k in variables), None
    )
    arrays = {
        k: v for k, v in variables.items() if isinstance(v, np.ndarray) and v.dtype.kind in "fiu"
    }
    matrix = arrays.get("postures")
    if matrix is None:
        two_d = [v for v in arrays.values() if v.ndim == 2]
        if len(two_d) != 1:
            raise DataError(
                str(path), "expected a variable 'postures' (or exactly one 2-D numeric array)"
            )
        matrix = two_d[0]
    matrix = np.asarray(matrix, dtype=float)
    if matrix.ndim != 2:
        raise DataError(str(path), f"postures must be 2-D (n, columns), got shape {matrix.shape}")
    if names_value is not None:
        names = [str(n).strip() for n in np.ravel(cast(Any, names_value))]
    elif matrix.shape[1] == HAND.n_joints:
        names = list(HAND.joints)
    else:
        from synergies.glove import GLOVE_LAYOUTS

        layout = GLOVE_LAYOUTS.get(matrix.shape[1])
        if layout is None:
            raise DataError(
                str(path),
                f"{matrix.shape[1]} columns and no 'joint_names' variable; expected "
                f"{HAND.n_joints} hand joints or a 22/18-sensor CyberGlove layout",
            )
        names = list(layout)
    if len(names) != matrix.shape[1]:
        raise DataError(str(path), f"{len(names)} names for {matrix.shape[1]} columns")
    return names, matrix, list(range(1, matrix.shape[0] + 1))


def load_postures(
    path: str | Path,
    columns: str | Path | ColumnMap | None = None,
    *,
    degrees: bool = False,
) -> PostureData:
    """Read a posture file into (n, 10) radians in canonical joint order."""
    file = Path(path)
    source = str(file)
    if not file.exists():
        raise DataError(source, "no such file")
    if file.is_dir():
        raise DataError(source, "is a directory, expected a posture file")
    column_map = ColumnMap.load(columns) if isinstance(columns, (str, Path)) else columns
    if file.suffix.lower() == ".csv":
        header, values, row_numbers = _read_csv(file)
    elif file.suffix.lower() in (".mat", ".npz"):
        header, values, row_numbers = _read_matrix_file(file)
    else:
        raise DataError(source, f"unknown file type {file.suffix!r}; valid: .csv, .mat, .npz")
    degrees = degrees or (column_map.degrees if column_map else False)

    renamed: list[str | None] = []
    for name in header:
        if column_map and name in column_map.ignore:
            renamed.append(None)
        elif column_map and name in column_map.columns:
            renamed.append(column_map.columns[name])
        elif name in HAND.joints or name in GLOVE_22:
            renamed.append(name)
        elif name.lower() in TIME_COLUMNS:
            renamed.append(None)
        else:
            raise DataError(
                source,
                "unknown joint name; valid: hand joints "
                f"({', '.join(HAND.joints)}), CyberGlove sensors, or give a column map",
                column=name,
            )
    used = [i for i, name in enumerate(renamed) if name is not None]
    names = [name for name in renamed if name is not None]
    data = values[:, used]
    for row, col in zip(*np.nonzero(~np.isfinite(data)), strict=True):
        raise DataError(
            source, "value is NaN or inf", row=row_numbers[int(row)], column=header[used[col]]
        )
    duplicates = {n for n in names if names.count(n) > 1}
    if duplicates:
        raise DataError(source, f"names map to the same joint twice: {sorted(duplicates)}")
    if degrees:
        data = np.deg2rad(data)

    joints_given = [n for n in names if n in HAND.joints]
    sensors_given = [n for n in names if n not in HAND.joints]
    if joints_given and sensors_given:
        raise DataError(source, "mixes hand joint and glove sensor columns; use one kind")
    if sensors_given:
        layout = tuple(s for s in GLOVE_22 if s in sensors_given)
        matrix, offset_b = default_retarget_matrix(layout)
        ordered = data[:, [names.index(s) for s in layout]]
        postures = HAND.clamp(ordered @ matrix.T + offset_b)
        missing = [j for j, row in zip(HAND.joints, matrix, strict=True) if not row.any()]
    else:
        missing = [j for j in HAND.joints if j not in joints_given]
        postures = np.zeros((data.shape[0], HAND.n_joints))
        for name, col in zip(names, data.T, strict=True):
            postures[:, HAND.joint_index(name)] = col
    if missing:
        raise DataError(source, f"no column for joint(s) {', '.join(missing)}")
    if postures.shape[0] < HAND.n_joints:
        raise DataError(
            source, f"{postures.shape[0]} samples, fewer than the {HAND.n_joints} joints PCA needs"
        )
    spread = np.ptp(postures, axis=0)
    for joint, value in zip(HAND.joints, spread, strict=True):
        if value == 0.0:
            raise DataError(
                source, "column is constant (zero variance): PCA is undefined", column=joint
            )
    used_columns = tuple(header[i] for i in used)
    return PostureData(source, postures, used_columns)
