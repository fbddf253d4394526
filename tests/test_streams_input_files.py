"""Option files the user names (calibration, retarget map, task plan, database, column
map, hand file) are read only if they are small regular files: ``/dev/zero`` is not
read until memory runs out, a FIFO does not hang the open, a huge file is not read.
One line from ``InputFileError``, exit 2 (``synergies/textfile.py``)."""

from __future__ import annotations

import os
import resource
from pathlib import Path

import pytest
import yaml
from alias_tree import billion_laughs
from fdms_cli import run_fdms

from app.streams.calibrate_session import load_thumb_poses
from app.streams.calibration import Calibration
from app.streams.keypoint_stage import KeypointSettings
from app.streams.retarget import RetargetMap
from synergies.database import SynergyDatabase
from synergies.errors import FdmsError, InputFileError
from synergies.handfile import parse_hand_file
from synergies.io import ColumnMap
from synergies.tasks import TaskPlan
from synergies.textfile import MAX_INPUT_FILE_BYTES, read_text_file

# Without the check, /dev/zero would grow the process until the machine kills it: the
# child gets an address-space limit, so it fails with MemoryError instead (exit 1).
LIMIT = 4 * 1024**3


def _limited() -> None:
    _, hard = resource.getrlimit(resource.RLIMIT_AS)
    limit = LIMIT if hard == resource.RLIM_INFINITY else min(LIMIT, hard)
    resource.setrlimit(resource.RLIMIT_AS, (limit, hard))


@pytest.fixture
def hostile(tmp_path: Path) -> dict[str, Path]:
    fifo = tmp_path / "fifo.yaml"
    os.mkfifo(fifo)  # nobody writes: a blocking open would wait forever
    huge = tmp_path / "huge.yaml"
    with huge.open("wb") as stream:  # sparse: costs no disk
        stream.truncate(MAX_INPUT_FILE_BYTES + 1)
    return {"/dev/zero": Path("/dev/zero"), "fifo": fifo, "huge": huge, "directory": tmp_path}


WHY = {
    "/dev/zero": "not a regular file",
    "fifo": "not a regular file",
    "directory": "not a regular file",
    "huge": f"{MAX_INPUT_FILE_BYTES + 1} bytes, larger than {MAX_INPUT_FILE_BYTES}",
}


@pytest.mark.parametrize("option", ["--calibration", "--retarget"])
@pytest.mark.parametrize("kind", list(WHY))
def test_fdms_project_refuses_a_hostile_option_file_in_one_line(
    hostile: dict[str, Path], option: str, kind: str
) -> None:
    path = hostile[kind]
    result = run_fdms(
        "project", option, str(path), "--seconds", "0.2", timeout=120, preexec_fn=_limited
    )
    assert result.returncode == 2, result.stderr[-500:]
    assert result.stderr == f"fdms project: error: {path}: {WHY[kind]}\n", result.stderr[-500:]
    assert result.stderr.count("\n") == 1


def test_fdms_serve_refuses_a_task_plan_that_is_a_fifo(hostile: dict[str, Path]) -> None:
    result = run_fdms("serve", "--port", "0", "--task", str(hostile["fifo"]), timeout=120)
    assert result.returncode == 2 and "Traceback" not in result.stderr, result.stderr
    assert result.stderr.count("\n") == 1 and str(hostile["fifo"]) in result.stderr


@pytest.mark.parametrize(
    "load", [TaskPlan.load, SynergyDatabase.load, ColumnMap.load, parse_hand_file, read_text_file]
)
def test_every_loader_of_a_named_file_uses_the_bounded_reader(
    hostile: dict[str, Path], load, tmp_path: Path
) -> None:
    # (a FIFO may be refused by a loader's own is_file() first; the read checks again)
    for kind in ("huge", "fifo", "/dev/zero"):
        with pytest.raises(FdmsError) as caught:
            load(hostile[kind])
        assert str(hostile[kind]) in str(caught.value) and "\n" not in str(caught.value)
    with pytest.raises(InputFileError, match="larger than"):
        (TaskPlan.load if load is parse_hand_file else load)(hostile["huge"])
    latin = tmp_path / "latin.yaml"
    latin.write_bytes(b"name: caf\xe9\n")
    with pytest.raises(InputFileError, match="not UTF-8"):
        read_text_file(latin)
    assert read_text_file(Path(__file__)).startswith('"""Option files')


YAML_LOADERS = {
    "calibration": Calibration.load,
    "retarget": RetargetMap.load,
    "thumb poses": load_thumb_poses,
    "keypoints": KeypointSettings.load,
    "database": SynergyDatabase.load,
    "task plan": TaskPlan.load,
    "column map": ColumnMap.load,
    "hand file": parse_hand_file,
}


@pytest.mark.parametrize("name", list(YAML_LOADERS))
@pytest.mark.parametrize("nesting", ["[" * 100_000 + "]" * 100_000, "- " * 3000 + "1\n"])
def test_every_yaml_reader_refuses_a_document_nested_too_deeply_in_one_line(
    tmp_path: Path, name: str, nesting: str
) -> None:
    # A few kB of brackets: PyYAML composes nodes recursively (RecursionError).
    path = tmp_path / "deep.yaml"
    path.write_text(nesting)
    with pytest.raises(FdmsError, match="not valid YAML \\(nested too deeply\\)") as caught:
        YAML_LOADERS[name](path)
    assert str(path) in str(caught.value) and "\n" not in str(caught.value)


@pytest.mark.parametrize(
    "args",
    [("project", "--calibration"), ("project", "--db"), ("fit", "-o", "{out}", "--hand")],
    ids=["project-calibration", "project-db", "fit-hand"],
)
def test_fdms_refuses_a_yaml_file_nested_too_deeply_with_exit_2(
    tmp_path: Path, args: tuple[str, ...]
) -> None:
    path = tmp_path / "deep.yaml"
    path.write_text("[" * 100_000 + "]" * 100_000)
    argv = [a.format(out=tmp_path / "db.yaml") for a in args] + [str(path)]
    result = run_fdms(*argv, timeout=120)
    assert result.returncode == 2, result.stderr[-500:]
    assert result.stderr.endswith(f"{path}: not valid YAML (nested too deeply)\n")
    assert result.stderr.count("\n") == 1


HUGE = "1" + "0" * 400  # YAML reads it as an int; float() of it raises OverflowError


def _huge_number_files(tmp_path: Path) -> dict[str, tuple[object, Path, str]]:
    """One real file per loader with a 400-digit integer where a number belongs."""
    calibration = Calibration.default(22).to_dict()
    calibration["sensors"]["IndexMPJ"]["gain"] = 0.5
    retarget = RetargetMap.default(22).to_dict()
    keypoints = KeypointSettings().to_dict()
    files = {
        "calibration": (
            Calibration.load,
            yaml.safe_dump(calibration).replace("gain: 0.5", f"gain: {HUGE}"),
            "IndexMPJ.gain",
        ),
        "retarget weight": (
            RetargetMap.load,
            yaml.safe_dump(retarget).replace("IndexMPJ: 1.0", f"IndexMPJ: {HUGE}"),
            "weight index_mcp.IndexMPJ",
        ),
        "retarget lowpass": (
            RetargetMap.load,
            yaml.safe_dump(retarget).replace("lowpass_hz: null", f"lowpass_hz: {HUGE}"),
            "lowpass_hz",
        ),
        "thumb poses": (
            load_thumb_poses,
            "poses:\n" + "".join(f"  p{i}: {{thumb_rot: {HUGE}}}\n" for i in range(5)),
            "thumb_rot",
        ),
        "keypoint fit": (
            KeypointSettings.load,
            yaml.safe_dump(keypoints).replace("fov_deg: 50.0", f"fov_deg: {HUGE}"),
            "fit.fov_deg",
        ),
        "keypoint filter": (
            KeypointSettings.load,
            yaml.safe_dump(keypoints).replace("beta: 0.5", f"beta: {HUGE}"),
            "filter.beta",
        ),
        "hand file": (
            parse_hand_file,
            "mjcf: hand.xml\npalm: palm\nfingers:\n  - {name: index, joints: [index_mcp]}\n"
            f"mapping: {{index_mcp: {HUGE}}}\n",
            "mapping.index_mcp",
        ),
    }
    (tmp_path / "hand.xml").write_text("<mujoco/>")  # parse_hand_file only checks it exists
    out = {}
    for name, (load, text, field) in files.items():
        assert HUGE in text, name  # the replace found its number
        path = tmp_path / f"{name.replace(' ', '_')}.yaml"
        path.write_text(text)
        out[name] = (load, path, field)
    return out


@pytest.mark.parametrize(
    "name",
    [
        "calibration",
        "retarget weight",
        "retarget lowpass",
        "thumb poses",
        "keypoint fit",
        "keypoint filter",
        "hand file",
    ],
)
def test_an_integer_beyond_a_float_is_a_one_line_error_naming_the_field(
    tmp_path: Path, name: str
) -> None:
    load, path, field = _huge_number_files(tmp_path)[name]
    with pytest.raises(FdmsError, match="finite number") as caught:
        load(path)
    message = str(caught.value)
    assert str(path) in message and field in message and "\n" not in message, message


def test_fdms_project_refuses_a_calibration_gain_beyond_a_float_with_exit_2(
    tmp_path: Path,
) -> None:
    _, path, _ = _huge_number_files(tmp_path)["calibration"]
    result = run_fdms("project", "--calibration", str(path), "--seconds", "0.2", timeout=120)
    assert result.returncode == 2, result.stderr[-500:]
    assert "IndexMPJ.gain must be a finite number" in result.stderr
    assert result.stderr.count("\n") == 1


def _laughs_files(tmp_path: Path) -> dict[str, tuple[object, Path]]:
    """One real file per loader with the alias tree where a value belongs."""
    tree = billion_laughs()
    calibration = yaml.safe_dump(Calibration.default(22).to_dict())
    keypoints = yaml.safe_dump(KeypointSettings().to_dict())
    texts = {
        "calibration gain": (
            Calibration.load,
            calibration.replace("gain: 2.5", f"gain: {tree}", 1),
        ),
        "calibration layout": (Calibration.load, f"layout: {tree}\nsensors: {{}}\n"),
        "retarget layout": (RetargetMap.load, f"layout: {tree}\njoints: {{}}\n"),
        "thumb poses": (load_thumb_poses, f"units: {tree}\nposes: {{a: {{thumb_rot: 0}}}}\n"),
        "keypoint hand": (KeypointSettings.load, keypoints.replace("hand: right", f"hand: {tree}")),
        "keypoint fit": (
            KeypointSettings.load,
            keypoints.replace("fov_deg: 50.0", f"fov_deg: {tree}"),
        ),
        "task plan": (
            TaskPlan.load,
            f"task: {tree}\nphases: [{{name: a, synergy: grasp, pcs: 1}}]\n",
        ),
        "task pcs": (
            TaskPlan.load,
            f"task: t\nphases: [{{name: a, synergy: grasp, pcs: {tree}}}]\n",
        ),
        "column map": (ColumnMap.load, f"columns: {{a: {tree}}}\n"),
        "hand file": (
            parse_hand_file,
            "mjcf: hand.xml\npalm: palm\nfingers:\n  - {name: index, joints: [index_mcp]}\n"
            f"mapping: {{index_mcp: {{index_mcp: {tree}}}}}\n",
        ),
        "database version": (
            SynergyDatabase.load,
            f"format: fdms-synergy-database\nversion: {tree}\n",
        ),
    }
    (tmp_path / "hand.xml").write_text("<mujoco/>")  # parse_hand_file only checks it exists
    files = {}
    for name, (load, text) in texts.items():
        assert tree in text, name  # the replace found its value
        path = tmp_path / f"{name.replace(' ', '_')}.yaml"
        path.write_text(text)
        files[name] = (load, path)
    return files


@pytest.mark.parametrize(
    "name",
    [
        "calibration gain",
        "calibration layout",
        "retarget layout",
        "thumb poses",
        "keypoint hand",
        "keypoint fit",
        "task plan",
        "task pcs",
        "column map",
        "hand file",
        "database version",
    ],
)
def test_an_alias_tree_in_a_value_is_a_short_one_line_error(tmp_path: Path, name: str) -> None:
    # Showing the value whole (repr, str) would build 10**9 leaves: no end, all memory.
    load, path = _laughs_files(tmp_path)[name]
    with pytest.raises(FdmsError) as caught:
        load(path)
    message = str(caught.value)
    assert str(path) in message and "\n" not in message and len(message) < 600, message


@pytest.mark.parametrize(
    ("text", "reason"),
    [
        ("a: " + "1" * 5000, "Exceeds the limit"),  # past Python's int-string limit
        ("a: 2001-02-30", "day is out of range"),
        ("a: !!float x", "could not convert"),
        ("a: !!timestamp 99999-01-01", "AttributeError|NoneType"),
    ],
)
def test_values_pyyaml_cannot_construct_are_not_valid_yaml(
    tmp_path: Path, text: str, reason: str
) -> None:
    path = tmp_path / "odd.yaml"
    path.write_text(text + "\n")
    for load in (Calibration.load, TaskPlan.load, SynergyDatabase.load, parse_hand_file):
        with pytest.raises(FdmsError, match=f"not valid YAML \\(.*({reason})") as caught:
            load(path)
        assert str(path) in str(caught.value) and "\n" not in str(caught.value)
