"""``/grasp/quality`` in a recording (issue 18): ``fdms record --scene`` writes it, every
message fits its schema, and ``fdms info`` lists the channel with its rate."""

from __future__ import annotations

import json

import jsonschema
from fdms_cli import run_fdms

from app.mcapfile.scan import read_mcap
from app.mcapfile.schemas import GRASP_QUALITY, SCHEMAS


def test_record_writes_grasp_quality_and_info_lists_it(tmp_path) -> None:
    path = tmp_path / "grasp.mcap"
    done = run_fdms(
        "record", "--source", "synthetic:switch", "--scene", "switch", "--seconds", "2",
        "-o", str(path),
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    payloads = [json.loads(m.data) for m in read_mcap(path).messages if m.topic == GRASP_QUALITY]
    # ~30 Hz of simulated time over ~2 s (the physics may lag the wall clock).
    assert len(payloads) >= 20
    for payload in payloads:
        jsonschema.validate(payload, SCHEMAS[GRASP_QUALITY][1])
    times = [p["t"] for p in payloads]
    assert times == sorted(times)
    info = run_fdms("info", str(path), "--format", "json")
    assert info.returncode == 0, info.stderr
    channel = json.loads(info.stdout)["channels"][GRASP_QUALITY]
    assert channel["messages"] == len(payloads)
    text = run_fdms("info", str(path))
    assert GRASP_QUALITY in text.stdout
