"""synergies.atomicfile: several files written all or none, errors the caller's type."""

from __future__ import annotations

import errno
import os
from collections.abc import Callable
from pathlib import Path

import pytest

from synergies.atomicfile import check_directory_target, check_targets, write_files
from synergies.errors import DatabaseError, FdmsError, FdmsRuntimeError


def _listing(folder: Path) -> dict[str, bytes | None]:
    """Every entry below ``folder`` (hidden ones too), a directory as None."""
    return {
        str(p.relative_to(folder)): None if p.is_dir() else p.read_bytes()
        for p in sorted(folder.rglob("*"))
    }


def _text(content: str) -> Callable[[Path], object]:
    return lambda path: path.write_text(content)


def test_all_files_are_written_and_a_replaced_one_keeps_its_mode(tmp_path: Path) -> None:
    kept = tmp_path / "kept.yaml"
    kept.write_text("OLD")
    kept.chmod(0o640)
    new = tmp_path / "sub" / "new.npz"
    written = write_files([(kept, _text("A")), (new, _text("B"))], make_dirs=True)
    assert written == [kept, new]
    assert kept.read_text() == "A" and new.read_text() == "B"
    assert kept.stat().st_mode & 0o777 == 0o640
    assert sorted(_listing(tmp_path)) == ["kept.yaml", "sub", "sub/new.npz"]


def test_a_directory_in_the_way_of_the_second_file_writes_neither(tmp_path: Path) -> None:
    (tmp_path / "db.npz").write_text("OLD")
    (tmp_path / "db.yaml").mkdir()
    before = _listing(tmp_path)
    calls: list[Path] = []
    with pytest.raises(DatabaseError, match=r"^cannot write .*db\.yaml: it is a directory$"):
        write_files(
            [(tmp_path / "db.npz", calls.append), (tmp_path / "db.yaml", calls.append)],
            refused=DatabaseError,
        )
    assert calls == [] and _listing(tmp_path) == before


@pytest.mark.parametrize(
    ("make", "flag", "message"),
    [
        (lambda p: None, False, "directory {p}/missing/deeper does not exist"),
        (lambda p: (p / "missing").write_text("a file"), True, "{p}/missing is not a directory"),
    ],
)
def test_a_target_whose_directory_cannot_be_is_refused_first(
    tmp_path: Path, make: Callable[[Path], object], flag: bool, message: str
) -> None:
    make(tmp_path)
    before = _listing(tmp_path)
    target = tmp_path / "missing" / "deeper" / "x.csv"
    with pytest.raises(FdmsError) as info:
        check_targets([tmp_path / "ok.csv", target], make_dirs=flag, what="-o")
    assert str(info.value) == f"cannot write -o {target}: " + message.format(p=tmp_path)
    assert _listing(tmp_path) == before  # the probes are gone


def test_an_output_directory_is_checked_like_a_file_and_nothing_is_made(tmp_path: Path) -> None:
    check_directory_target(tmp_path)  # there: a probe file, removed
    check_directory_target(tmp_path / "new" / "deeper")  # to be made: a probe directory
    assert _listing(tmp_path) == {}
    (tmp_path / "f").write_text("")
    with pytest.raises(DatabaseError, match=r"^-o .*/f: exists and is not a directory$"):
        check_directory_target(tmp_path / "f", refused=DatabaseError, what="-o")
    with pytest.raises(FdmsError, match=r"^.*/f/sub: .*/f is not a directory$"):
        check_directory_target(tmp_path / "f" / "sub")
    assert list(_listing(tmp_path)) == ["f"]


def test_a_full_disk_part_way_replaces_nothing_and_removes_what_it_made(tmp_path: Path) -> None:
    """The second write fails (ENOSPC): the first file's old content is there, no
    temporary is left, nor the directories made for the second; ``failed`` is raised
    naming the user's path."""
    first = tmp_path / "first.csv"
    first.write_text("OLD")
    second = tmp_path / "new" / "deeper" / "second.csv"
    before = _listing(tmp_path)

    def fill_the_disk(path: Path) -> None:
        path.write_text("half a")
        raise OSError(errno.ENOSPC, "No space left on device")

    with pytest.raises(FdmsRuntimeError, match=f"^cannot write {second}: No space left"):
        write_files([(first, _text("NEW")), (second, fill_the_disk)], make_dirs=True)
    assert _listing(tmp_path) == before


def test_a_rename_failing_is_the_callers_error_type(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    target = tmp_path / "db.yaml"
    target.write_text("OLD")

    def refuse(src: object, dst: object) -> None:
        raise OSError(errno.EACCES, "Permission denied")

    monkeypatch.setattr(os, "replace", refuse)
    with pytest.raises(DatabaseError, match=f"^cannot write {target}: Permission denied$"):
        write_files([(target, _text("NEW"))], refused=DatabaseError, failed=FdmsRuntimeError)
    assert _listing(tmp_path) == {"db.yaml": b"OLD"}


def test_an_interrupted_write_leaves_nothing_and_is_raised_as_it_is(tmp_path: Path) -> None:
    def interrupted(path: Path) -> None:
        path.write_text("half")
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        write_files([(tmp_path / "a" / "x.yaml", interrupted)], make_dirs=True)
    assert _listing(tmp_path) == {}
