"""Part files of a server killed mid-upload are deleted when a server next starts on the
folder; a live server's (another process holding its lock) and young ones are not.

Real processes: the holder is a child Python that locks its file as a receiver does and
is killed with SIGKILL, which no code of its own can clean up after.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from pathlib import Path

from app.dashboard.uploads import PART_GLOB, UploadReceiver, sweep_orphaned_parts

HOLDER = """
import fcntl, os, sys
fd = os.open(sys.argv[1], os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
os.write(fd, b"half an upload")
print("locked", flush=True)
sys.stdin.read()  # until killed
"""


def holder(path: Path) -> subprocess.Popen[str]:
    child = subprocess.Popen(
        [sys.executable, "-c", HOLDER, str(path)],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        text=True,
    )
    assert child.stdout is not None and child.stdout.readline() == "locked\n"
    return child


def parts(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.glob(PART_GLOB))


def test_a_killed_servers_part_file_is_swept_a_live_ones_is_not(tmp_path: Path) -> None:
    live, killed = tmp_path / ".upload-live.part", tmp_path / ".upload-killed.part"
    servers = [holder(live), holder(killed)]
    try:
        for path in (live, killed):
            os.utime(path, (0, 0))  # untouched for long: only a lock keeps a file
        assert sweep_orphaned_parts(tmp_path) == 0  # both held
        servers[1].send_signal(signal.SIGKILL)
        servers[1].wait()
        receiver = UploadReceiver(tmp_path, 2**20)  # a server starting on the folder
        try:
            assert receiver.swept == 1
        finally:
            receiver.close()
        assert parts(tmp_path) == [live.name]
    finally:
        for server in servers:
            server.kill()
            server.wait()


def test_young_part_files_links_and_other_files_are_left_alone(tmp_path: Path) -> None:
    young = tmp_path / ".upload-young.part"
    young.write_bytes(b"a part file just made, before its lock")
    outside = tmp_path / "elsewhere.mcap"
    outside.write_bytes(b"not a part file")
    os.utime(outside, (0, 0))
    link = tmp_path / ".upload-link.part"
    link.symlink_to(outside)
    os.utime(link, (0, 0), follow_symlinks=False)
    assert sweep_orphaned_parts(tmp_path) == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(
        [young.name, outside.name, link.name]
    )
    os.utime(young, (0, 0))  # old and unlocked: a dead server's
    assert sweep_orphaned_parts(tmp_path) == 1 and not young.exists() and outside.exists()


def test_a_missing_folder_sweeps_nothing(tmp_path: Path) -> None:
    assert sweep_orphaned_parts(tmp_path / "not-yet") == 0
