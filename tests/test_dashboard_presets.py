"""Preset files: saved and read back whole; every malformed or hostile file is one line
naming what is wrong (and, read before anything is applied, changes nothing)."""

from __future__ import annotations

import errno
import os
from pathlib import Path

import pytest

from app.dashboard.presets import (
    MAX_PRESET_BYTES,
    Preset,
    PresetError,
    list_presets,
    load_preset,
    save_preset,
)
from synergies.hand import HAND

GOOD = "fdms_preset: 1\nsynergy: fdms:MMMFF\nunit: MMMFF\npcs: 3\nsource: sliders\n"


def load(folder: Path, name: str = "p") -> Preset:
    return load_preset(folder, name, HAND.fingers, HAND.n_joints)


def test_a_saved_preset_reads_back_the_same(tmp_path: Path) -> None:
    preset = Preset("fdms:MMMFF", "MMMFF", 3, "synthetic:switch")
    path = save_preset(tmp_path / "presets", "ring-pinky", preset)
    assert path == tmp_path / "presets" / "ring-pinky.yaml"
    assert load(tmp_path / "presets", "ring-pinky") == preset
    save_preset(tmp_path / "presets", "ring-pinky", Preset("grasp", "MMMMM", 2, "sliders"))
    assert load(tmp_path / "presets", "ring-pinky").synergy == "grasp"  # replaced whole
    assert list_presets(tmp_path / "presets") == ["ring-pinky"]
    assert not [p for p in (tmp_path / "presets").iterdir() if p.name.startswith(".")]


@pytest.mark.parametrize(
    ("text", "why"),
    [
        ("synergy: [unclosed", "not valid YAML at line 1"),
        ("- a list", "expected a mapping"),
        (GOOD + "extra: 1\n", "unknown key 'extra'"),
        (GOOD.replace("pcs: 3\n", ""), "missing key 'pcs'"),
        (GOOD.replace("fdms_preset: 1", "fdms_preset: 2"), "fdms_preset must be 1"),
        (GOOD.replace("pcs: 3", "pcs: 99"), "pcs must be a whole number 0..10"),
        (GOOD.replace("pcs: 3", "pcs: true"), "pcs must be a whole number"),
        (GOOD.replace("unit: MMMFF", "unit: MMMF"), "one M or F per finger"),
        (GOOD.replace("unit: MMMFF", "unit: MMMFX"), "one M or F per finger"),
        (GOOD.replace("unit: MMMFF", "unit: MMMMM"), "does not have unit MMMMM"),
        (GOOD.replace("source: sliders", "source: 12"), "source must be a non-empty text"),
        (GOOD.replace("source: sliders", 'source: "' + "x" * 600 + '"'), "at most 500"),
        ("\udcff\udcfe", "not UTF-8"),
        ("a: &a [*a, *a]\n" + "b: " + "[" * 5000, "not valid YAML"),
    ],
)
def test_a_malformed_preset_is_one_line_naming_what_is_wrong(
    tmp_path: Path, text: str, why: str
) -> None:
    (tmp_path / "p.yaml").write_bytes(text.encode("utf-8", "surrogateescape")[:MAX_PRESET_BYTES])
    with pytest.raises(PresetError) as caught:
        load(tmp_path)
    message = str(caught.value)
    assert why in message and "\n" not in message and message.startswith("presets/p.yaml")


def test_a_preset_must_be_a_small_regular_file_in_the_folder(tmp_path: Path) -> None:
    (tmp_path / "big.yaml").write_text(GOOD + "#" * MAX_PRESET_BYTES)
    with pytest.raises(PresetError, match="a preset is at most 4096"):
        load(tmp_path, "big")
    (tmp_path / "link.yaml").symlink_to("/etc/passwd")
    with pytest.raises(PresetError, match="a link, not a preset file"):
        load(tmp_path, "link")
    os.mkfifo(tmp_path / "fifo.yaml")
    with pytest.raises(PresetError, match="not a regular file"):
        load(tmp_path, "fifo")  # and does not hang waiting for a writer
    (tmp_path / "dir.yaml").mkdir()
    with pytest.raises(PresetError):
        load(tmp_path, "dir")
    with pytest.raises(PresetError, match="no such preset"):
        load(tmp_path, "absent")
    assert list_presets(tmp_path) == ["big"]  # links, FIFOs and folders are not listed


@pytest.mark.parametrize("name", ["../etc/passwd", "/etc/passwd", ".hidden", "", "a b", "x" * 65])
def test_a_preset_name_is_a_plain_name(tmp_path: Path, name: str) -> None:
    with pytest.raises(PresetError, match="preset name"):
        load(tmp_path, name)
    with pytest.raises(PresetError, match="preset name"):
        save_preset(tmp_path, name, Preset("grasp", "MMMMM", 2, "sliders"))
    assert not list(tmp_path.iterdir())


def test_saving_over_a_link_is_refused(tmp_path: Path) -> None:
    target = tmp_path / "elsewhere.txt"
    target.write_text("keep me")
    (tmp_path / "presets").mkdir()
    (tmp_path / "presets" / "p.yaml").symlink_to(target)
    with pytest.raises(PresetError, match="not a preset file"):
        save_preset(tmp_path / "presets", "p", Preset("grasp", "MMMMM", 2, "sliders"))
    assert target.read_text() == "keep me"


def test_a_save_that_fails_keeps_the_old_preset_and_names_the_file_as_the_tab_does(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    folder = tmp_path / "presets"
    save_preset(folder, "p", Preset("grasp", "MMMMM", 2, "sliders"))
    before = (folder / "p.yaml").read_text()

    def full_disk(*args: object, **kwargs: object) -> int:
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(Path, "write_text", full_disk)
    with pytest.raises(PresetError, match=r"^cannot save presets/p\.yaml: No space left"):
        save_preset(folder, "p", Preset("fdms:MMMFF", "MMMFF", 3, "sliders"))
    monkeypatch.undo()
    assert (folder / "p.yaml").read_text() == before
    assert sorted(os.listdir(folder)) == ["p.yaml"]  # no temporary left


def test_a_presets_folder_that_cannot_be_made_is_named_without_a_server_path(
    tmp_path: Path,
) -> None:
    """The tab sees presets/NAME.yaml, never where the server keeps it."""
    blocker = tmp_path / "srv-data"
    blocker.write_text("a file where a folder should be")
    with pytest.raises(PresetError) as caught:
        save_preset(blocker / "presets", "p", Preset("grasp", "MMMMM", 2, "sliders"))
    message = str(caught.value)
    assert message.startswith("cannot save presets/p.yaml: ") and str(tmp_path) not in message
