"""Stream benchmark: prints ONE JSON line.

* latency at 100 Hz: a sender paces JointState glove datagrams at 100 Hz over loopback
  UDP, stamping each with ``time.perf_counter()``; a consumer thread runs the full
  pipeline (calibrate -> retarget -> project). Reported: sample-to-target (from the
  datagram's arrival, what the dashboard shows) and wire-to-target (from the send).
  Goal: sample-to-target p99 within one 100 Hz period (10 ms).
* highest input rate sustained without drops: the same path at rising rates, one
  second each; a rate passes when every datagram sent came out as a target and
  nothing was dropped. Goal >= 1 kHz; compared with the CyberGlove's own 100 Hz and
  with the pipeline alone (no I/O, no threads), measured in the same run.
* LSL end to end (bench/streams_lsl.py): an outlet here at 100 Hz, ``fdms project
  --source lsl:NAME`` in its own process, its targets read back (JSON lines and an LSL
  outlet); latency = receive time - push time on ``pylsl.local_clock()``. Goal: median
  <= 5 ms; baseline: the old inlet (``pull_chunk(timeout=0.05)``) in the same run.

    python bench/streams.py [--seconds 5] [--max-rate 64000] [--lsl-seconds 5] [--only udp|lsl]
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import socket
import sys
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))  # this checkout's code, not an installed copy

from app.streams.base import Sample  # noqa: E402
from app.streams.jointstate import encode_jointstate  # noqa: E402
from app.streams.pipeline import Pipeline  # noqa: E402
from app.streams.sources.udp import UdpSource  # noqa: E402
from synergies.database import SynergyDatabase  # noqa: E402
from synergies.datasets import grasp_set  # noqa: E402
from synergies.glove import GLOVE_22, glove_angles_from_hand  # noqa: E402
from synergies.hand import HAND  # noqa: E402
from synergies.switching import SynergySwitcher  # noqa: E402

LATENCY_GOAL_MS = 10.0
RATE_GOAL_HZ = 1000.0
BASELINE_RATE_HZ = 100.0


def _angles(n: int) -> np.ndarray:
    postures = grasp_set()
    return glove_angles_from_hand(postures[np.arange(n) % len(postures)], GLOVE_22)


def _send(
    address: tuple[str, int], rate_hz: float, n: int, angles: np.ndarray, result: Any
) -> None:
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    start = time.perf_counter()
    for i in range(n):
        due = start + i / rate_hz
        while (now := time.perf_counter()) < due:
            if due - now > 0.002:
                time.sleep(due - now - 0.001)
        # stamp = send time on the machine-wide monotonic clock, for wire-to-target latency
        sock.sendto(
            encode_jointstate(GLOVE_22, angles[i % len(angles)], time.perf_counter()), address
        )
    result.put(time.perf_counter() - start)


def run_path(db: SynergyDatabase, rate_hz: float, seconds: float) -> dict[str, float]:
    source = UdpSource("127.0.0.1", 0)
    source.start()
    pipeline = Pipeline(SynergySwitcher(db, "fdms:MMFFF", pcs=2, posture=HAND.flat_posture()))
    n = int(rate_hz * seconds)
    angles = _angles(min(n, 4096))
    wire: list[float] = []
    done = threading.Event()

    def consume() -> None:
        while not done.is_set() or source.stats().queued:
            sample = source.read(timeout=0.05)
            if sample is None:
                continue
            if pipeline.process(sample) is not None:
                wire.append(time.perf_counter() - sample.t)

    consumer = threading.Thread(target=consume, daemon=True)
    consumer.start()
    # The sender is another process, like a real glove driver: its pacing loop must not
    # share our GIL, or it would delay the reader it is measuring.
    ctx = multiprocessing.get_context("spawn")  # no fork of a process with live threads
    result: multiprocessing.Queue[float] = ctx.Queue()
    sender = ctx.Process(target=_send, args=(source.address, rate_hz, n, angles, result))
    sender.start()
    sent_for = result.get(timeout=seconds * 4 + 30)
    sender.join()
    # wait (bounded) until every datagram that reached us has been processed
    deadline = time.perf_counter() + 5.0
    while time.perf_counter() < deadline and source.stats().received < n:
        time.sleep(0.01)
    done.set()
    consumer.join(10)
    source.close()
    stats = source.stats()
    wire_ms = np.array(wire) * 1e3 if wire else np.array([np.nan])
    lat = pipeline.latency.percentiles_ms()
    return {
        "sent": n,
        "received": stats.received,
        "targets": pipeline.outputs,
        "dropped": stats.dropped_total + pipeline.drops.total(),
        "achieved_rate_hz": n / sent_for,
        "p50_ms": lat["p50"] or float("nan"),
        "p99_ms": lat["p99"] or float("nan"),
        "wire_p50_ms": float(np.percentile(wire_ms, 50)),
        "wire_p99_ms": float(np.percentile(wire_ms, 99)),
    }


def pipeline_only_rate(db: SynergyDatabase, n: int = 20000) -> float:
    """Baseline: samples/s of calibrate -> retarget -> project alone, no I/O or threads."""
    pipeline = Pipeline(SynergySwitcher(db, "fdms:MMFFF", pcs=2, posture=HAND.flat_posture()))
    angles = _angles(4096)
    samples = [Sample(i * 1e-3, angles[i % 4096], GLOVE_22, "glove", 0.0) for i in range(n)]
    start = time.perf_counter()
    for sample in samples:
        pipeline.process(sample)
    return n / (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--seconds", type=float, default=5.0, help="duration of the 100 Hz run")
    parser.add_argument("--max-rate", type=float, default=64000.0)
    parser.add_argument("--lsl-seconds", type=float, default=5.0, help="each LSL run")
    parser.add_argument("--only", choices=("udp", "lsl"), help="one part of the bench")
    args = parser.parse_args()
    report: dict[str, Any] = {"bench": "streams"}
    if args.only != "udp":
        import streams_lsl  # beside this file

        streams_lsl.configure_lsl()  # before anything loads liblsl
        report["lsl_latency_ms"] = streams_lsl.lsl_latency(_angles(512), GLOVE_22, args.lsl_seconds)
    if args.only != "lsl":
        report.update(udp_report(args))
    print(json.dumps(report))


def udp_report(args: argparse.Namespace) -> dict[str, Any]:
    db = SynergyDatabase.build(grasp_set())
    baseline = pipeline_only_rate(db)
    at_100 = run_path(db, 100.0, args.seconds)
    best = 0.0
    tried: dict[str, bool] = {}
    rate = 1000.0
    while rate <= args.max_rate:
        r = run_path(db, rate, 1.0)
        ok = (
            r["targets"] == r["sent"] and r["dropped"] == 0 and r["achieved_rate_hz"] >= 0.95 * rate
        )
        tried[str(int(rate))] = ok
        if not ok:
            break
        best = rate
        rate *= 2
    return {
        "latency_100hz_ms": {
            "p50": round(at_100["p50_ms"], 4),
            "p99": round(at_100["p99_ms"], 4),
            "wire_p50": round(at_100["wire_p50_ms"], 4),
            "wire_p99": round(at_100["wire_p99_ms"], 4),
            "samples": at_100["targets"],
            "goal_p99": LATENCY_GOAL_MS,
            "goal_ratio": round(LATENCY_GOAL_MS / at_100["p99_ms"], 2),
        },
        "max_rate_without_drops_hz": best,
        "rates_tried": tried,
        "rate_goal_hz": RATE_GOAL_HZ,
        "rate_goal_ratio": round(best / RATE_GOAL_HZ, 2),
        "rate_vs_glove_100hz": round(best / BASELINE_RATE_HZ, 1),
        "pipeline_only_rate_hz": round(baseline),
        "udp_path_vs_pipeline_only": round(best / baseline, 3),
    }


if __name__ == "__main__":
    main()
