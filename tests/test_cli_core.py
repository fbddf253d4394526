"""The CLI contract of the synergy core: fdms table / fit / units, and exit 2 on bad input."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from fdms_cli import run_fdms

from app.cli import main
from synergies.database import SynergyDatabase
from synergies.datasets import grasp_set
from synergies.hand import JOINTS
from synergies.units import STANDARD_UNITS


def run_cli(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_table_json_has_the_twelve_rows_in_paper_order(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = run_cli(capsys, "table", "--format", "json")
    assert code == 0
    document = json.loads(out)
    assert document["data"] == "embedded:feix-33"
    assert document["mode"] == "centred"
    assert [row["unit"] for row in document["rows"]] == [u.code for u in STANDARD_UNITS]
    for row in document["rows"]:
        cumulative = row["cumulative"]
        assert (
            row["n_joints"] == len(row["joints"]) == len(cumulative) == 2 * row["unit"].count("M")
        )
        assert all(b >= a for a, b in zip(cumulative, cumulative[1:], strict=False))
        assert cumulative[-1] == 1.0
        # pcs_80 / pcs_90 are the smallest k reaching the threshold.
        for key, threshold in (("pcs_80", 0.8), ("pcs_90", 0.9)):
            k = row[key]
            assert cumulative[k - 1] >= threshold - 1e-6
            assert k == 1 or cumulative[k - 2] < threshold
    first = document["rows"][0]
    assert first["joints"] == list(JOINTS)


def test_table_on_a_csv_without_column_map(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    data = grasp_set()[::5]
    path = tmp_path / "grasps.csv"
    np.savetxt(path, data, delimiter=",", header=",".join(JOINTS), comments="")
    code, out, _ = run_cli(capsys, "table", "--data", str(path), "--format", "json")
    assert code == 0
    document = json.loads(out)
    assert document["data"] == str(path)
    assert len(document["rows"]) == 12


def test_table_degrees_flag_gives_the_same_table(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    data = grasp_set()[::7]
    radians, degrees = tmp_path / "rad.csv", tmp_path / "deg.csv"
    np.savetxt(radians, data, delimiter=",", header=",".join(JOINTS), comments="")
    np.savetxt(degrees, np.rad2deg(data), delimiter=",", header=",".join(JOINTS), comments="")
    _, out_rad, _ = run_cli(capsys, "table", "--data", str(radians), "--format", "json")
    _, out_deg, _ = run_cli(
        capsys, "table", "--data", str(degrees), "--degrees", "--format", "json"
    )
    rows_rad, rows_deg = json.loads(out_rad)["rows"], json.loads(out_deg)["rows"]
    assert [(r["pcs_80"], r["pcs_90"]) for r in rows_rad] == [
        (r["pcs_80"], r["pcs_90"]) for r in rows_deg
    ]


@pytest.mark.parametrize("fmt", ["text", "markdown"])
def test_table_text_formats_list_every_unit(capsys: pytest.CaptureFixture[str], fmt: str) -> None:
    code, out, _ = run_cli(capsys, "table", "--format", fmt)
    assert code == 0
    for unit in STANDARD_UNITS:
        assert unit.code in out


def test_bad_data_file_is_one_line_error_exit_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "bad.csv"
    path.write_text(",".join(JOINTS) + "\n" + ",".join(["0.1"] * 9 + ["nan"]) + "\n")
    code, out, err = run_cli(capsys, "table", "--data", str(path))
    assert code == 2
    assert out == ""
    assert err.count("\n") == 1
    assert "bad.csv" in err and "pinky_pip" in err and "NaN" in err


def test_fit_writes_a_database_that_loads(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    data = tmp_path / "grasps.csv"
    demo = tmp_path / "demo.csv"
    np.savetxt(data, grasp_set()[::3], delimiter=",", header=",".join(JOINTS), comments="")
    np.savetxt(demo, grasp_set()[100:400], delimiter=",", header=",".join(JOINTS), comments="")
    out_path = tmp_path / "db.yaml"
    code, out, _ = run_cli(
        capsys, "fit", "--data", str(data), "--demos", f"mytask={demo}", "-o", str(out_path)
    )
    assert code == 0, out
    database = SynergyDatabase.load(out_path)
    assert "grasp" in database.names and "task:mytask" in database.names
    assert all(f"fdms:{u.code}" in database.names for u in STANDARD_UNITS)


def test_fit_bad_demo_spec_writes_nothing(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out_path = tmp_path / "db.yaml"
    code, _, err = run_cli(capsys, "fit", "--demos", "no-equals-sign", "-o", str(out_path))
    assert code == 2
    assert "TASK=FILE" in err
    assert not out_path.exists() and not out_path.with_suffix(".npz").exists()


def test_units_from_kamakura_json_says_how_it_differs(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = run_cli(capsys, "units", "--from-kamakura", "--format", "json")
    assert code == 0
    document = json.loads(out)
    derived = {d["unit"]: d["frequency"] for d in document["derived"]}
    assert derived["MFFFF"] == pytest.approx(29.1)
    assert document["derived_not_in_paper"] == ["FMMFF"]
    assert document["paper_not_derived"] == ["MMMFF", "MMMMF"]


def test_units_default_lists_the_paper_table(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = run_cli(capsys, "units", "--format", "json")
    assert code == 0
    assert [u["unit"] for u in json.loads(out)["units"]] == [u.code for u in STANDARD_UNITS]


def test_console_script_help_and_usage_errors_exit_2() -> None:
    for argv in (["table", "--help"], ["fit", "--help"], ["units", "--help"]):
        done = run_fdms(*argv)
        assert done.returncode == 0 and "usage" in done.stdout
    done = run_fdms("table", "--mode", "sideways")
    assert done.returncode == 2


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["serve", "--port", "99999"], "--port 99999"),
        (["serve", "--port", "-1"], "--port -1"),
        (["sim", "--scene", "switch", "--seconds", "inf"], "--seconds inf"),
        (["sim", "--scene", "switch", "--seconds", "1e308"], "--seconds"),
        (["fit", "-o", "/proc/fdms-db.yaml"], "/proc/fdms-db.yaml"),
    ],
)
def test_out_of_range_options_are_one_line_errors(
    argv: list[str], needle: str, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(argv) == 2
    out, err = capsys.readouterr()
    assert out == "" and err.count("\n") == 1 and needle in err


def test_csv_with_byte_order_mark_loads(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "excel.csv"
    rows = "\n".join(",".join(repr(float(v)) for v in row) for row in grasp_set()[::9])
    path.write_text(",".join(JOINTS) + "\n" + rows + "\n", encoding="utf-8-sig")
    assert main(["table", "--data", str(path), "--format", "json"]) == 0
    assert len(json.loads(capsys.readouterr().out)["rows"]) == 12


def test_version(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exit_info:
        main(["--version"])
    assert exit_info.value.code == 0
    assert capsys.readouterr().out.startswith("fdms ")


def test_fit_with_a_directory_in_the_way_writes_nothing(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """-o dir.yaml a directory: one line, exit 2, and dir.npz beside it as it was (it
    was replaced by a new zip before the .yaml failed)."""
    (tmp_path / "dir.npz").write_text("OLD\n")
    (tmp_path / "dir.yaml").mkdir()
    code, out, err = run_cli(capsys, "fit", "-o", str(tmp_path / "dir.yaml"))
    assert code == 2 and out == ""
    assert (tmp_path / "dir.npz").read_bytes() == b"OLD\n"
    assert err == f"fdms fit: error: cannot write {tmp_path}/dir.yaml: it is a directory\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["dir.npz", "dir.yaml"]


def test_fit_to_yml_writes_the_file_named_and_project_reads_it(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """-o other.yml writes other.yml (+ other.npz), not other.yaml over another file."""
    (tmp_path / "other.yaml").write_text("precious: true\n")
    target = tmp_path / "other.yml"
    code, out, _ = run_cli(capsys, "fit", "-o", str(target))
    assert code == 0 and out.startswith(f"wrote {target} (+ other.npz): ")
    assert (tmp_path / "other.yaml").read_text() == "precious: true\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["other.npz", "other.yaml", "other.yml"]
    code, out, err = run_cli(
        capsys, "project", "--db", str(target), "--synergy", "fdms:MMFFF", "--seconds", "0.05"
    )
    assert code == 0, err
    assert json.loads(out.splitlines()[-1])["summary"]["accepted"] > 0
