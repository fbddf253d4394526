"""End-to-end LSL latency through ``fdms project --source lsl:NAME`` (bench/streams.py).

This process owns an outlet of 22 labelled glove channels and pushes samples at 100 Hz;
``fdms project`` runs as its own process (a fresh interpreter, as a user runs it) and
projects each sample. Two ways out, each read back here:

* ``--out jsonl``: each line's ``t`` is the sample's LSL time stamp (our push time on
  ``pylsl.local_clock()``, the inlet's clock correction applied), so a line's latency is
  ``local_clock()`` when it is read minus ``t``;
* ``--out lsl:NAME-out``: an inlet here receives the targets; one target per sample,
  paired in order after a quiet gap (the run is refused unless every sample came
  back), latency = receive time - push time, both on ``local_clock()``.

Each is run with the inlet as it is and with the old one (``pull_chunk(timeout=0.05)``,
patched into the same code), in the same run. liblsl is confined to this machine (a
configuration file like the LSL tests' one: loopback peers, machine scope, a session
of its own).
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import tempfile
import threading
import time
import uuid
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
GOAL_MEDIAN_MS = 5.0
RATE_HZ = 100.0
WARMUP_OUTPUTS = 20
QUIET_S = 0.3
WAIT_S = 30.0
# The inlet before issue 21: one pull_chunk that waits its whole 50 ms timeout.
OLD_INLET = """
import sys
from app.streams.sources import lsl
lsl.LslSource._pull = lambda self, inlet: inlet.pull_chunk(timeout=0.05, max_samples=1024)
from app.cli import main
sys.exit(main(sys.argv[1:]))
"""


def configure_lsl() -> str:
    """Point liblsl (this process and its children) at a loopback-only configuration."""
    cfg = Path(tempfile.mkdtemp(prefix="fdms-bench-lsl-")) / "lsl_api.cfg"
    cfg.write_text(
        "[ports]\nIPv6 = disable\n[multicast]\nResolveScope = machine\n"
        f"[lab]\nKnownPeers = {{127.0.0.1}}\nSessionID = fdms-bench-{os.getpid()}\n"
        "[log]\nlevel = -1\n"
    )
    os.environ["LSLAPICFG"] = str(cfg)
    return str(cfg)


def _outlet(pylsl: Any, name: str, labels: tuple[str, ...]) -> Any:
    info = pylsl.StreamInfo(name, "Glove", len(labels), RATE_HZ, "float32", name)
    channels = info.desc().append_child("channels")
    for label in labels:
        ch = channels.append_child("channel")
        ch.append_child_value("label", label)
        ch.append_child_value("unit", "radians")
    return pylsl.StreamOutlet(info)


class _Pacer:
    def __init__(self) -> None:
        self.start = time.perf_counter()
        self.i = 0

    def wait(self) -> None:
        due = self.start + self.i / RATE_HZ
        self.i += 1
        while (left := due - time.perf_counter()) > 0:
            time.sleep(left - 0.001 if left > 0.002 else 0)


def _ms(values: list[float]) -> dict[str, float]:
    a = np.asarray(values) * 1e3
    return {
        "median": round(float(np.median(a)), 3),
        "p90": round(float(np.percentile(a, 90)), 3),
        "p99": round(float(np.percentile(a, 99)), 3),
        "max": round(float(a.max()), 3),
    }


class _Readback:
    """Reads the targets of one ``fdms project`` process: (receive time, stamp) pairs;
    stamp is the JSON line's ``t``, or 0 for an LSL target (paired by order later)."""

    def __init__(self, pylsl: Any, proc: subprocess.Popen[str], out: str, out_name: str):
        self.pylsl, self.proc, self.out_name = pylsl, proc, out_name
        self.got: list[tuple[float, float]] = []
        self.lock = threading.Lock()
        self.stop = threading.Event()
        target = self._jsonl if out == "jsonl" else self._lsl
        self.thread = threading.Thread(target=target, daemon=True)
        self.thread.start()

    def _jsonl(self) -> None:
        assert self.proc.stdout is not None
        for line in self.proc.stdout:
            now = self.pylsl.local_clock()
            record = json.loads(line)
            if "t" in record:
                with self.lock:
                    self.got.append((now, float(record["t"])))

    def _lsl(self) -> None:
        pylsl = self.pylsl
        found = pylsl.resolve_bypred(f"name='{self.out_name}'", 1, WAIT_S)
        if not found:
            return
        inlet = pylsl.StreamInlet(found[0], processing_flags=pylsl.proc_clocksync)
        while not self.stop.is_set():
            _, stamp = inlet.pull_sample(timeout=0.05)
            if stamp is not None:
                with self.lock:
                    self.got.append((pylsl.local_clock(), 0.0))

    def count(self) -> int:
        with self.lock:
            return len(self.got)

    def take(self) -> list[tuple[float, float]]:
        with self.lock:
            rows, self.got = self.got, []
            return rows


def run_once(
    angles: np.ndarray, labels: tuple[str, ...], out: str, old: bool, seconds: float
) -> dict[str, Any]:
    """One ``fdms project`` process: ``out`` is ``jsonl`` or ``lsl``; returns the
    latency percentiles (ms) and counts."""
    import pylsl

    name = f"fdms-bench-{uuid.uuid4().hex[:8]}"
    outlet = _outlet(pylsl, name, labels)
    out_name = f"{name}-out"
    runner = ["-c", OLD_INLET] if old else ["-m", "app.cli"]
    cmd = [sys.executable, *runner, "project", "--source", f"lsl:{name}?timeout={WAIT_S:g}",
           "--out", "jsonl" if out == "jsonl" else f"lsl:{out_name}"]  # fmt: skip
    n = int(seconds * RATE_HZ)
    pushed: list[float] = []
    with tempfile.TemporaryFile() as err:
        # As a user runs it: no PYTHONUNBUFFERED (stdout to a pipe is block-buffered).
        env = {k: v for k, v in os.environ.items() if k != "PYTHONUNBUFFERED"}
        proc = subprocess.Popen(
            cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=err, text=True, env=env
        )
        back = _Readback(pylsl, proc, out, out_name)
        try:
            pacer, deadline = _Pacer(), time.perf_counter() + WAIT_S
            while back.count() < WARMUP_OUTPUTS:  # until the pipe is up end to end
                if time.perf_counter() > deadline or proc.poll() is not None:
                    err.seek(0)
                    raise RuntimeError(f"{cmd}: no output ({err.read().decode()[-500:]})")
                outlet.push_sample(angles[pacer.i % len(angles)].tolist())
                pacer.wait()
            time.sleep(QUIET_S)  # let the warm-up drain, then pair from an empty start
            back.take()
            pacer = _Pacer()
            for i in range(n):
                stamp = pylsl.local_clock()
                outlet.push_sample(angles[i % len(angles)].tolist(), stamp)
                pushed.append(stamp)
                pacer.wait()
            deadline = time.perf_counter() + 5.0
            while back.count() < n and time.perf_counter() < deadline:
                time.sleep(0.01)
        finally:
            back.stop.set()
            proc.send_signal(signal.SIGTERM)
            proc.wait(WAIT_S)
            back.thread.join(WAIT_S)
            del outlet
    rows = back.take()
    if out == "jsonl":
        latency = [now - t for now, t in rows]
    else:
        if len(rows) != n:  # pairing in order needs every sample back
            raise RuntimeError(f"{cmd}: {len(rows)} targets for {n} samples")
        latency = [now - t for (now, _), t in zip(rows, pushed, strict=True)]
    return {"samples": n, "received": len(rows), **_ms(latency)}


def lsl_latency(angles: np.ndarray, labels: tuple[str, ...], seconds: float) -> dict[str, Any]:
    """Both outputs, the current inlet and the old one, in one run."""
    result: dict[str, Any] = {}
    for out in ("jsonl", "lsl"):
        for old in (False, True):
            result[f"{out}_{'old_inlet' if old else 'inlet'}"] = run_once(
                angles, labels, out, old, seconds
            )
    new, base = result["jsonl_inlet"]["median"], result["jsonl_old_inlet"]["median"]
    result["median_ms"] = new
    result["goal_median_ms"] = GOAL_MEDIAN_MS
    result["goal_ratio"] = round(GOAL_MEDIAN_MS / new, 2)
    result["old_inlet_median_ms"] = base
    result["speedup_vs_old_inlet"] = round(base / new, 1)
    return result
