"""Regression tests for the QA pass on the streams and the project / calibrate commands:
low-pass cutoffs, finite sources, --seconds as wall time, unwritable calibration
outputs, datagrams without a stamp, the UDP listen address, --pcs 0, plain help texts.
(The LSL resolution and log-line fixes are tested in test_streams_lsl.py.)"""

from __future__ import annotations

import functools
import json
import math
import os
import socket
import time
from pathlib import Path

import numpy as np
import pytest
from fdms_cli import run_fdms
from glove_loop import wait_for as glove_wait_for

from app import cli
from app.commands.calibrate import write_files
from app.commands.project import pump
from app.mcapfile.reader import load_recording
from app.streams.base import QueueSource, Sample
from app.streams.calibration import Calibration
from app.streams.drops import DropReason
from app.streams.filters import FilterError, LowPass
from app.streams.gate import SampleGate
from app.streams.pipeline import Pipeline, PipelineOutput
from app.streams.registry import open_source
from synergies.database import SynergyDatabase
from synergies.errors import FdmsError
from synergies.glove import GLOVE_22
from synergies.hand import HAND, JOINTS
from synergies.switching import SynergySwitcher

WAIT = 60.0
# The glove tests' waiting, with this module's hang guard.
wait_for = functools.partial(glove_wait_for, timeout=WAIT)
# The timeout only guards against a hang (the bug of #2): nothing is timed.
fdms_subprocess = functools.partial(run_fdms, timeout=WAIT)
SAMPLE_RECORDING = Path(__file__).resolve().parents[1] / "recordings" / "sample-switch.mcap"
CALIBRATE = "app.commands.calibrate"


@pytest.fixture(scope="module")
def database() -> SynergyDatabase:
    return SynergyDatabase.build_default()


def switcher(database: SynergyDatabase) -> SynergySwitcher:
    return SynergySwitcher(database, "grasp", 2, HAND.flat_posture())


def fdms_main(capsys: pytest.CaptureFixture[str], *args: str) -> tuple[int, str, str]:
    rc = cli.main(list(args))
    out, err = capsys.readouterr()
    return rc, out, err


def records(stdout: str) -> tuple[list[dict], dict]:
    lines = [json.loads(line) for line in stdout.strip().splitlines()]
    return lines[:-1], lines[-1]["summary"]


# ---- 1. low-pass cutoff ----------------------------------------------------------------


@pytest.mark.parametrize("cutoff", ["-5", "nan", "0", "inf"])
def test_bad_lowpass_is_one_line_and_exit_2(capsys, cutoff):
    rc, out, err = fdms_main(
        capsys, "project", "--source", "synthetic:switch", "--seconds", "0.5", "--lowpass", cutoff
    )
    assert rc == 2 and out == ""
    assert err.startswith("fdms project: error: --lowpass cutoff must be a positive number")
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err


@pytest.mark.parametrize("cutoff", ["50", "80"])
def test_lowpass_at_or_above_nyquist_of_the_stream_is_refused(capsys, cutoff):
    rc, out, err = fdms_main(
        capsys, "project", "--source", "synthetic:switch", "--seconds", "0.5", "--lowpass", cutoff
    )
    assert rc == 2 and out == ""
    assert "Nyquist frequency (50 Hz) of a 100 Hz stream" in err, err
    assert len(err.strip().splitlines()) == 1


def test_lowpass_checks_in_the_filter_and_the_pipeline(database):
    for bad in (-5.0, math.nan, 0.0, math.inf):
        with pytest.raises(FilterError):
            LowPass(bad)
    assert issubclass(FilterError, FdmsError)
    with pytest.raises(FilterError, match="Nyquist"):
        LowPass(50.0, rate_hz=100.0)
    assert LowPass(49.0, rate_hz=100.0).cutoff_hz == 49.0
    assert LowPass(500.0).cutoff_hz == 500.0  # rate unknown: nothing to compare with
    # Zero is refused, not silently taken as "no filter".
    with pytest.raises(FilterError):
        Pipeline(switcher(database), lowpass_hz=0.0)
    with open_source("synthetic:switch?rate=200&realtime=0") as source:
        with pytest.raises(FilterError, match="Nyquist frequency \\(100 Hz\\)"):
            Pipeline.for_source(source, switcher(database), lowpass_hz=100.0)
        assert Pipeline.for_source(source, switcher(database), lowpass_hz=99.0).filter


# ---- 2. a finite source ends the run ---------------------------------------------------


def test_replay_without_loop_finishes_and_restarts_with_play():
    from app.streams.sources.recording import ReplaySource

    source = ReplaySource(SAMPLE_RECORDING, speed=4.0).start()
    try:
        taken = 0
        while not source.finished:  # read() returns early once the stream has ended
            taken += source.read(timeout=0.05) is not None
        assert taken == source.n_samples == source.stats().accepted  # none left behind
        assert not source.lost and source.finished
        assert list(source) == []  # iterating a finished source ends at once
        source.play()  # at the end: plays again from the start
        assert not source.finished
        assert source.read(timeout=WAIT) is not None
    finally:
        source.close()


def test_live_and_synthetic_sources_never_finish():
    with open_source("synthetic:grasps?realtime=0") as source:
        assert source.read(timeout=WAIT) is not None
        assert not source.finished
    with open_source("udp:0") as source:
        assert not source.finished


@pytest.mark.parametrize("seconds", [None, "3600"])
def test_project_on_a_recording_ends_at_its_end_with_a_summary(seconds):
    args = ["project", "--source", f"recording:{SAMPLE_RECORDING}?speed=4"]
    if seconds is not None:
        args += ["--seconds", seconds]  # longer than the recording: ends at its end
    result = fdms_subprocess(*args)
    assert result.returncode == 0, result.stderr
    targets, summary = records(result.stdout)
    recorded = len(load_recording(SAMPLE_RECORDING)["/glove/raw"])
    assert recorded >= 300  # a 3 s recording at 100 Hz
    assert summary["accepted"] == len(targets) == recorded  # every recorded sample
    assert summary["received"] == summary["accepted"] + sum(summary["dropped"].values())


# ---- 3. --seconds is wall-clock time ----------------------------------------------------


class FedSource(QueueSource):
    """A source the test feeds directly: samples with whatever stamps it likes."""

    def _run(self) -> None:
        self._stop.wait()


class ListSink:
    def __init__(self) -> None:
        self.outputs: list[PipelineOutput] = []

    def send(self, out: PipelineOutput) -> None:
        self.outputs.append(out)

    def flush(self) -> None:
        pass

    def close(self) -> None:
        pass


def test_seconds_is_wall_time_whatever_the_sender_stamps(database):
    source = FedSource("fed").start()
    # 0.1 s stamp steps, then a forward jump 2 s -> 100 s: 110 s of "sender time".
    stamps = [0.1 * i for i in range(21)] + [100.0 + 0.1 * i for i in range(50)]
    now = time.perf_counter()
    for t in stamps:
        source._emit(Sample(t, np.full(10, 0.3), JOINTS, "hand", now))
    sink = ListSink()
    seconds = 0.5
    try:
        start = time.perf_counter()
        pump(source, Pipeline(switcher(database)), sink, seconds)
        elapsed = time.perf_counter() - start
    finally:
        source.close()
    assert len(sink.outputs) == len(stamps)  # the stamps did not end the run early
    assert elapsed >= seconds  # it ran for the wall time asked for


def test_seconds_on_udp_with_stamps_far_apart_runs_for_wall_time(database):
    source = open_source("udp:0")
    tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    n = 30  # stamped 0.1 s apart: 3 s of sender time, all sent at once
    try:
        for i in range(n):
            msg = {"name": list(JOINTS), "position": [0.3] * 10, "stamp": 0.1 * i}
            tx.sendto(json.dumps(msg).encode(), source.address)
        assert wait_for(lambda: source.stats().queued == n)
        sink = ListSink()
        start = time.perf_counter()
        pump(source, Pipeline(switcher(database)), sink, 1.0)
        assert time.perf_counter() - start >= 1.0
        assert len(sink.outputs) == n
    finally:
        tx.close()
        source.close()


def test_seconds_on_an_as_fast_as_possible_source_is_stream_time():
    result = fdms_subprocess(
        "project", "--source", "synthetic:grasps?realtime=0&invalid=0", "--seconds", "2"
    )
    assert result.returncode == 0, result.stderr
    targets, summary = records(result.stdout)
    ts = [r["t"] for r in targets]
    assert ts[0] == 0.0 and ts[-1] == pytest.approx(2.0)  # 2 s of stream, 100 Hz
    assert len(targets) == 201 == summary["accepted"]


def test_project_help_says_what_seconds_means(capsys):
    with pytest.raises(SystemExit):
        cli.main(["project", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "wall-clock time" in text and "stream time" in text


# ---- 4. calibrate: an unwritable output is refused before capturing ---------------------


@pytest.fixture
def calibrate_cmd(monkeypatch: pytest.MonkeyPatch) -> None:
    if CALIBRATE not in cli.COMMAND_MODULES:
        monkeypatch.setattr(cli, "COMMAND_MODULES", (*cli.COMMAND_MODULES, CALIBRATE))


@pytest.mark.skipif(not os.path.isdir("/proc/self"), reason="needs Linux /proc")
@pytest.mark.parametrize("which", ["output", "retarget-out"])
def test_calibrate_output_on_proc_is_refused_before_capturing(
    capsys, calibrate_cmd, tmp_path, which
):
    args = ["calibrate", "--source", "synthetic", "--no-prompt"]
    if which == "output":
        args += ["-o", "/proc/x.yaml"]
        named = "/proc/x.yaml"
    else:
        args += ["--thumb-poses", "default", "-o", str(tmp_path / "cal.yaml")]
        args += ["--retarget-out", "/proc/r.yaml"]
        named = "/proc/r.yaml"
    rc, out, err = fdms_main(capsys, *args)
    assert rc == 2 and out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1, err  # no pose was announced or captured
    assert lines[0].startswith(f"fdms calibrate: error: cannot write {named}: ")
    assert ".tmp" not in err and ".probe" not in err
    assert list(tmp_path.iterdir()) == []


@pytest.mark.skipif(not os.path.isdir("/proc/self"), reason="needs Linux /proc")
def test_write_files_names_the_users_path_not_the_temporary_one():
    with pytest.raises(FdmsError) as info:
        write_files([(Path("/proc/x.yaml"), Calibration.default(22))])
    assert str(info.value).startswith("cannot write /proc/x.yaml: ")
    assert ".tmp" not in str(info.value)


# ---- 5. datagrams without a stamp -------------------------------------------------------


def test_gate_keeps_a_stream_to_one_clock():
    gate = SampleGate()
    v = np.full(10, 0.3)

    def check(t: float, stamped: bool) -> DropReason | None:
        return gate.check(t, v, JOINTS, "hand", stamped=stamped)

    assert check(1.0, True) is None
    assert check(5000.0, False) is DropReason.MISSING_STAMP  # receive time: another clock
    assert check(1.01, True) is None  # the stamped stream goes on
    gate.reset()  # a sender restart forgets the clock
    assert check(5000.0, False) is None and check(5000.1, False) is None
    assert check(0.5, True) is None  # the sender starts stamping: its clock from now on
    assert check(5001.0, False) is DropReason.MISSING_STAMP


def test_udp_datagrams_without_stamp_are_missing_stamp_in_a_stamped_stream():
    source = open_source("udp:0")
    tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)

    def send(stamp: float | None) -> None:
        msg: dict[str, object] = {"name": list(GLOVE_22), "position": [0.1] * 22}
        if stamp is not None:
            msg["stamp"] = stamp
        tx.sendto(json.dumps(msg).encode(), source.address)

    try:
        for i in range(3):
            send(0.01 * (i + 1))
        assert wait_for(lambda: source.stats().received == 3)
        for _ in range(4):
            send(None)
        assert wait_for(lambda: source.stats().received == 7)
        stats = source.stats()
        assert stats.dropped == {"missing_stamp": 4}  # not "backward_timestamp"
        assert [s.stamped for s in source.drain()] == [True] * 3
    finally:
        tx.close()
        source.close()
    # A sender that never stamps is timed by the receive time: nothing is dropped.
    source = open_source("udp:0")
    tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        for _ in range(5):
            send(None)
        assert wait_for(lambda: source.stats().received == 5)
        got = source.drain()
        assert source.stats().dropped == {} and len(got) == 5
        assert all(not s.stamped and s.t == s.received_at for s in got)
    finally:
        tx.close()
        source.close()


# ---- 7. udp:0 says where it listens ------------------------------------------------------


def test_project_prints_the_bound_udp_address(capsys):
    rc, out, err = fdms_main(capsys, "project", "--source", "udp:0", "--seconds", "0.1")
    assert rc == 0, err
    line = err.strip().splitlines()[0]
    assert line.startswith("fdms project: listening on udp 127.0.0.1:")
    port = int(line.rsplit(":", 1)[1])
    assert 0 < port < 65536
    with open_source("udp:0") as source:
        assert source.listen_address == f"udp 127.0.0.1:{source.address[1]}"


# ---- 8. --pcs 0 --------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("synergy", "valid"), [("grasp", "1..10"), ("fdms:MFFFF", "1..2"), ("fdms:MMFFF", "1..4")]
)
def test_pcs_zero_is_refused_with_the_valid_range(capsys, synergy, valid):
    rc, out, err = fdms_main(
        capsys, "project", "--source", "synthetic", "--synergy", synergy, "--pcs", "0",
        "--seconds", "1",
    )  # fmt: skip
    assert rc == 2 and out == ""
    assert f"--pcs must be in {valid} for synergy '{synergy}' (" in err, err
    assert err.rstrip().endswith("PCs), got 0")
    assert len(err.strip().splitlines()) == 1


# ---- 9. plain help texts ------------------------------------------------------------------


@pytest.mark.parametrize(
    ("command", "first"),
    [("project", "Project a glove stream"), ("calibrate", "Calibrate a CyberGlove")],
)
def test_help_descriptions_are_plain_text(capsys, calibrate_cmd, command, first):
    with pytest.raises(SystemExit):
        cli.main([command, "--help"])
    text = capsys.readouterr().out
    description = text.split("\n\n", 1)[1]
    assert description.startswith(first), description
    assert "``" not in text and ":mod:" not in text and ":class:" not in text
