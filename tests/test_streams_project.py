"""``fdms project`` end to end: the issue's command, outputs and one-line errors."""

from __future__ import annotations

import functools
import json
import socket

from fdms_cli import run_fdms

from synergies.hand import JOINTS

WAIT = 60.0
fdms = functools.partial(run_fdms, timeout=WAIT)


def test_project_synthetic_switch_fdms_prints_targets_and_summary(tmp_path):
    out = tmp_path / "out.jsonl"
    with out.open("w") as f:
        result = fdms(
            "project",
            "--source",
            "synthetic:switch",
            "--synergy",
            "fdms:MFFFF",
            "--pcs",
            "2",
            "--seconds",
            "3",
            stdout=f,
        )
    assert result.returncode == 0, result.stderr
    lines = out.read_text().splitlines()
    records = [json.loads(line) for line in lines]
    targets, summary = records[:-1], records[-1]["summary"]
    assert 250 <= len(targets) <= 320  # 3 s of a 100 Hz glove, less its invalid samples
    first = targets[0]
    assert list(first) == ["t", "target", "coords"]
    assert list(first["target"]) == list(JOINTS) and len(first["coords"]) == 2
    # MFFFF: only the thumb moves; every other joint holds the flat-hand lock exactly
    for record in targets:
        assert all(record["target"][j] == targets[0]["target"][j] for j in JOINTS[2:])
    assert set(summary) == {"received", "accepted", "dropped", "latency_ms"}
    assert summary["accepted"] == len(targets)
    assert summary["received"] == summary["accepted"] + sum(summary["dropped"].values())
    assert (
        summary["latency_ms"]["p50"] > 0
        and summary["latency_ms"]["p99"] >= summary["latency_ms"]["p50"]
    )


def test_project_udp_output_sends_jointstate_datagrams():
    rx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    rx.bind(("127.0.0.1", 0))
    rx.settimeout(WAIT)
    try:
        port = rx.getsockname()[1]
        result = fdms(
            "project",
            "--source",
            "synthetic:grasps?realtime=0",
            "--out",
            f"udp:{port}",
            "--seconds",
            "0.5",
        )
        assert result.returncode == 0, result.stderr
        summary = json.loads(result.stdout.strip().splitlines()[-1])["summary"]
        msg = json.loads(rx.recv(65535))
        assert msg["name"] == list(JOINTS) and len(msg["position"]) == 10 and "stamp" in msg
        assert summary["accepted"] >= 50
    finally:
        rx.close()


def test_project_bad_input_is_one_line_and_exit_2(capsys):
    from app.cli import main

    for args, message in [
        (("--source", "tcp:1"), "unknown source kind"),
        (("--source", "synthetic", "--synergy", "task:juggling"), "unknown synergy"),
        (("--source", "synthetic", "--synergy", "fdms:MFFFF", "--pcs", "9"), "PCs"),
        (("--source", "synthetic", "--out", "mqtt:x"), "unknown output"),
        (("--source", "synthetic", "--out", "lsl:X?coords=2"), "must be 0 or 1"),
        (("--source", "synthetic", "--out", "lsl:X?colour=1"), "valid: coords=0|1"),
        (("--source", "synthetic", "--out", "udp:9000?x=1"), "takes no options ('?x=1')"),
        (("--source", "sliders"), "sliders"),
        (("--source", "synthetic", "--calibration", "/no/such/cal.yaml"), "No such file"),
    ]:
        assert main(["project", *args, "--seconds", "1"]) == 2, args
        err = capsys.readouterr().err
        assert message in err and len(err.strip().splitlines()) == 1, err
