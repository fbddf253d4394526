"""Decompression bombs: a chunk never inflates past its declared size, a file never past
its budget, and every reader (``fdms info``, ``export``, replay, upload) refuses a bomb
with one line in bounded memory; normal files read exactly as mcap's own reader reads them.

The hostile files are built in tmp_path by ``mcap_bombs`` (never committed)."""

from __future__ import annotations

import os
import re
import shutil
import signal
import subprocess
import sys
import threading
import tracemalloc
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest
from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer
from mcap_bombs import (
    MiB,
    frame_of,
    lz4_bomb,
    lz4_frame,
    message_records,
    run_peak,
    vm_hwm,
    write_mcap,
    zstd_bombs,
    zstd_frame,
)
from raw_tab import GUARD_SECONDS, RawTab
from test_dashboard_files import _upload

from app.cli import main
from app.mcapfile.chunks import MAX_CHUNK_BYTES, MAX_RATIO, MIN_BUDGET_BYTES
from app.mcapfile.errors import DecompressionBombError
from app.mcapfile.reader import load_recording, recording_info
from app.mcapfile.scan import read_mcap, scan_mcap
from app.mcapfile.schemas import GLOVE_RAW
from app.recording.listing import describe_session, save_upload

REPO = Path(__file__).resolve().parents[1]
# The issue's bound: a hostile file costs at most this much more than a small valid one.
EXTRA_BYTES = 300 * MiB
READERS = (read_mcap, scan_mcap, load_recording, recording_info)
ZSTD, LZ4 = "zstd", "lz4"
BOMBS = {LZ4: "inflates past its declared 100 bytes", ZSTD: "over the 64 MiB limit per chunk"}


def _refused(path: Path, why: str) -> None:
    for read in READERS:
        with pytest.raises(DecompressionBombError) as caught:
            read(path)
        text = str(caught.value)
        assert (
            "\n" not in text
            and text.startswith(f"{path}: refused, a decompression bomb: ")
            and why in text
        ), text


@pytest.mark.parametrize(
    ("compression", "frame"),
    [
        pytest.param(LZ4, lambda: lz4_frame(64 * MiB), id="lz4"),
        pytest.param(ZSTD, lambda: zstd_frame(64 * MiB), id="zstd-size-in-header"),
        pytest.param(ZSTD, lambda: zstd_frame(64 * MiB, size_in_header=False), id="zstd-no-size"),
    ],
)
def test_a_chunk_never_inflates_past_its_declared_size(
    tmp_path: Path, compression: str, frame: Callable[[], bytes]
) -> None:
    path = write_mcap(tmp_path / "bomb.mcap", [(compression, frame(), 100)])
    tracemalloc.start()
    try:
        _refused(path, f"a chunk inflates past its declared 100 bytes ({compression})")
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    # The frame holds 64 MiB; what the readers allocated is the file and a little.
    assert peak < path.stat().st_size + 2 * MiB, peak


def test_a_chunk_over_the_per_chunk_limit_is_refused_before_it_is_inflated(
    tmp_path: Path,
) -> None:
    # Not even a valid frame: the declared size alone refuses it.
    path = write_mcap(tmp_path / "big.mcap", [(ZSTD, b"not zstd at all", MAX_CHUNK_BYTES + 1)])
    _refused(path, "over the 64 MiB limit per chunk")


def test_a_file_is_refused_when_its_chunks_inflate_past_its_budget(tmp_path: Path) -> None:
    """A small file may inflate to MIN_BUDGET_BYTES in all: two chunks of 4 MiB pass, a
    third is refused (before it is inflated), whatever the first two held. A larger
    file may inflate to MAX_RATIO times its size."""
    chunk = 4 * MiB
    frame = zstd_frame(chunk)
    fits = write_mcap(tmp_path / "fits.mcap", [(ZSTD, frame, chunk)] * 2)
    assert 2 * chunk == MIN_BUDGET_BYTES
    assert scan_mcap(fits).counts == {1: [0, -1, -1]} and not read_mcap(fits).recovered
    over = write_mcap(tmp_path / "over.mcap", [(ZSTD, frame, chunk)] * 3)
    _refused(over, f"inflate to more than 8 MiB (limit: {MAX_RATIO}x the file's")
    padded = write_mcap(
        tmp_path / "padded.mcap", [(ZSTD, frame, chunk)] * 3, padding=os.urandom(200 * 1024)
    )
    assert MAX_RATIO * padded.stat().st_size > 3 * chunk
    assert not read_mcap(padded).recovered and scan_mcap(padded).attachment_names == ["pad.bin"]


@pytest.mark.parametrize("compression", [LZ4, ZSTD])
@pytest.mark.parametrize("size_in_header", [True, False])
def test_a_cut_compressed_chunk_is_damage_not_a_bomb(
    tmp_path: Path, compression: str, size_in_header: bool
) -> None:
    """Shorter than declared (a frame cut by a crash, or damaged): the file is read up to
    that chunk, as before; only more than declared is a refusal."""
    content = message_records(20)
    good = (ZSTD, frame_of(ZSTD, content), len(content))
    cut = frame_of(compression, content, size_in_header=size_in_header)[:-30]
    path = write_mcap(tmp_path / "cut.mcap", [good, (compression, cut, len(content))])
    rec = load_recording(path)
    assert rec.recovered and len(rec[GLOVE_RAW]) == 20
    assert (rec.problem or "").startswith("damaged after 20 messages"), rec.problem


# ---- normal files read as before -------------------------------------------------------------
def _mcap_library_file(path: Path, compression: CompressionType) -> Path:
    with open(path, "wb") as stream:
        writer = Writer(stream, compression=compression, chunk_size=4096)
        writer.start("", "mcap-library")
        schema = writer.register_schema("s", "jsonschema", b"{}")
        channel = writer.register_channel(GLOVE_RAW, "json", schema)
        for i in range(300):
            payload = b'{"t": %.2f, "name": ["a"], "position": [%d.25]}' % (i / 100, i)
            writer.add_message(channel, 10**18 + i, payload, 10**18 + i, sequence=i)
        writer.finish()
    return path


def _streamed_file(path: Path, compression: str) -> Path:
    """Chunks whose frames do not state their size: the streaming path of the reader."""
    chunks = []
    for start in range(0, 300, 50):
        content = message_records(start + 50)[len(message_records(start)) :]
        frame = frame_of(compression, content, size_in_header=False)
        chunks.append((compression, frame, len(content)))
    return write_mcap(path, chunks)


NORMAL_FILES: dict[str, Callable[[Path], Path]] = {
    "sample-switch": lambda _: REPO / "recordings" / "sample-switch.mcap",
    "recording-v1": lambda _: REPO / "tests" / "data" / "recording-v1" / "old-layout.mcap",
    "mcap-lz4": lambda d: _mcap_library_file(d / "lz4.mcap", CompressionType.LZ4),
    "mcap-zstd": lambda d: _mcap_library_file(d / "zstd.mcap", CompressionType.ZSTD),
    "mcap-none": lambda d: _mcap_library_file(d / "none.mcap", CompressionType.NONE),
    "streamed-lz4": lambda d: _streamed_file(d / "s-lz4.mcap", LZ4),
    "streamed-zstd": lambda d: _streamed_file(d / "s-zstd.mcap", ZSTD),
}


@pytest.mark.parametrize("name", list(NORMAL_FILES))
def test_normal_files_read_exactly_as_mcap_s_own_reader_reads_them(
    tmp_path: Path, name: str
) -> None:
    path = NORMAL_FILES[name](tmp_path)
    with open(path, "rb") as handle:
        expected = [
            (channel.topic, m.log_time, m.publish_time, m.sequence, bytes(m.data))
            for _, channel, m in make_reader(handle).iter_messages(log_time_order=False)
        ]
    raw = read_mcap(path)
    got = [(m.topic, m.log_time, m.publish_time, m.sequence, m.data) for m in raw.messages]
    assert got == expected and len(got) >= 300 and raw.problem is None
    assert scan_mcap(path).counts == raw.counts


# ---- every reader of the application, in its own process -------------------------------------
@pytest.fixture(scope="module")
def files(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    folder = tmp_path_factory.mktemp("bombs")
    small = folder / "small.mcap"  # a real session: replay needs its calibration
    assert (
        main(["record", "--source", "synthetic:switch", "--seconds", "0.5", "-o", str(small)]) == 0
    )
    return {
        "small": small,
        "lz4": lz4_bomb(folder / "lz4-1gb.mcap"),
        "zstd": zstd_bombs(folder / "zstd-4x200mb.mcap"),
    }


def test_the_bombs_are_the_ones_of_the_issue(files: dict[str, Path]) -> None:
    assert files["lz4"].stat().st_size < 5 * MiB  # 1 GB of lz4 output
    assert 20_000 < files["zstd"].stat().st_size < 30_000  # four 200 MB chunks


COMMANDS: dict[str, Callable[[Path, Path], list[str]]] = {
    "info": lambda rec, _: ["info", str(rec)],
    "export": lambda rec, out: ["export", str(rec), "--to", "csv", "-o", str(out)],
    "replay": lambda rec, _: ["project", "--source", f"recording:{rec}", "--seconds", "5"],
}


@pytest.mark.parametrize("command", list(COMMANDS))
def test_every_command_refuses_the_bombs_in_one_line_and_bounded_memory(
    tmp_path: Path, files: dict[str, Path], command: str
) -> None:
    idle, idle_peak = run_peak(COMMANDS[command](files["small"], tmp_path / "small"))
    assert idle.returncode == 0, idle.stderr
    for bomb, why in BOMBS.items():
        result, peak = run_peak(COMMANDS[command](files[bomb], tmp_path / bomb))
        assert result.returncode == 2, result.stderr
        assert result.stderr.count("\n") == 1 and "refused" in result.stderr, result.stderr
        assert why in result.stderr
        assert peak - idle_peak <= EXTRA_BYTES, (command, bomb, peak, idle_peak)
        assert not (tmp_path / bomb).exists()  # export wrote nothing


def test_the_sessions_list_and_uploads_refuse_the_bombs(
    tmp_path: Path, files: dict[str, Path]
) -> None:
    for bomb in ("lz4", "zstd"):
        listing = describe_session(files[bomb])
        assert listing.messages == 0 and "refused" in (listing.problem or "")
        with pytest.raises(
            DecompressionBombError, match=f"^upload '{bomb}.mcap' refused: a decompression bomb: "
        ):
            save_upload(files[bomb].read_bytes(), f"{bomb}.mcap", tmp_path)
    assert list(tmp_path.iterdir()) == []  # neither stored nor left half-written


@pytest.fixture()
def served(tmp_path: Path) -> Iterator[tuple[subprocess.Popen, str]]:
    """``fdms serve`` in its own process, its recordings directory in tmp_path."""
    command = [sys.executable, "-m", "app.cli", "serve", "--scene", "bare", "--source", "sliders"]
    command += ["--port", "0", "--max-upload-mb", "8"]
    env = {**os.environ, "PYTHONPATH": str(REPO), "PYTHONUNBUFFERED": "1"}
    proc = subprocess.Popen(
        command, cwd=tmp_path, env=env, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True
    )
    try:
        assert proc.stdout is not None
        for line in proc.stdout:
            found = re.search(r"fdms dashboard: http://127\.0\.0\.1:(\d+)", line)
            if found:
                break
        else:
            raise AssertionError(f"fdms serve ended: {proc.wait()}")
        yield proc, f"ws://127.0.0.1:{found.group(1)}"
    finally:
        proc.send_signal(signal.SIGTERM)
        proc.wait(GUARD_SECONDS)


def _wait_registered(tab: RawTab) -> None:
    """Until the server has registered the tab it drops the tab's messages (its widgets
    may already be on the wire): probe with a value the server answers only then."""
    pause = threading.Event()
    for _ in range(int(GUARD_SECONDS / 0.1)):
        start = tab.mark()
        tab.set_value("Sessions", "probe.mcap")
        pause.wait(0.1)
        if any("not one of its options" in str(m) for m in tab.messages[start:]):
            return
    raise AssertionError("the tab was never registered (hung test guard)")


def test_a_served_dashboard_refuses_bombs_in_the_tab_in_bounded_memory(
    served: tuple[subprocess.Popen, str], files: dict[str, Path], tmp_path: Path
) -> None:
    """Uploaded bombs are refused, and so is the replay of bombs put in the recordings
    directory by other means; the server's peak memory stays within the bound."""
    proc, url = served
    folder = tmp_path / "recordings"
    folder.mkdir(exist_ok=True)
    for bomb in BOMBS:
        shutil.copyfile(files[bomb], folder / f"copied-{bomb}.mcap")
    with RawTab(url) as tab:  # the first tab: the controller
        _wait_registered(tab)
        start = tab.mark()
        _upload(tab, "small.mcap", files["small"].read_bytes())  # lists the copies too
        tab.notification("small.mcap: choose it", start)
        idle_peak = vm_hwm(proc.pid)
        for bomb, why in BOMBS.items():
            start = tab.mark()
            _upload(tab, f"{bomb}.mcap", files[bomb].read_bytes())
            assert why in str(tab.notification("refused: a decompression bomb", start))
            start = tab.mark()
            tab.set_value("Sessions", f"copied-{bomb}.mcap")
            tab.click("Replay session")
            assert why in str(tab.notification("a decompression bomb", start))
        peak = vm_hwm(proc.pid)
    assert peak - idle_peak <= EXTRA_BYTES, (peak, idle_peak)
    stored = sorted(p.name for p in folder.iterdir())
    assert stored == ["copied-lz4.mcap", "copied-zstd.mcap", "small.mcap"]
