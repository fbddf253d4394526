"""Load benchmark of the dashboard server; prints ONE JSON line.

    python bench/load.py [--seconds 120] [--cycles 80] [--chromium-seconds 30]

The dashboard (switch scene, synthetic CyberGlove at 100 Hz) runs in this process, so
its CPU, RSS, threads and open descriptors are this process's; the websocket clients
run in a child process (``bench/load_clients.py``), so they are not. In one run:

1. **1 client** for ``--seconds``: scene messages per second it receives, glove rate,
   server CPU (and per thread: viser's event loop writes every tab's frames, the view
   loop refreshes every tab's panels), sample-to-target latency (p50/p99).
2. **8 clients** for ``--seconds``: the same; ratios against phase 1.
3. **80 connect/disconnect cycles** (each waits until the tab is built): threads,
   descriptors and RSS after the cycles against just before them.
4. **one headless Chromium tab** for ``--chromium-seconds`` (0 skips it).

In every phase: a *GIL probe* thread in the server process sleeps 2 ms in a loop and
records how late it wakes (a runnable Python thread waiting for the GIL, plus OS
scheduling); an *OS probe* does the same in a separate process (OS scheduling only);
every cyclic-GC collection of the server process is timed (``gc.callbacks``); each
section of the dashboard's two loops is timed wall and CPU (``loop_sections``: on the
control loop the source read, the core lock, the pipeline, the simulation targets and
the whole tick; on the view loop the scene send and the panels). ``slow_samples``
attributes every sample that waited more than 20 ms from its arrival to its target
to the control-loop section that overlapped most of its wait, and a wait to wake from
the source read to the probe that was as late at that moment (GC, GIL, OS), in
``bench/load_probes.py``.

Findings: a full GC collection walked the ~120k objects built at start-up with the GIL
held, stopping every thread ~400 ms; the dashboard freezes them after start
(``gc.freeze``; ``--unfreeze`` undoes that to show it). Then (issue 21) the loop waited
up to 0.2-0.7 s for the simulation's lock, which the physics thread, behind real time,
held back to back; targets now go to an inbox and poses are published, and the scene
and panels moved to a view loop of their own. And the replayed demonstration's arm
path was solved by IK in the control loop at its first sample, importing mink and jax
after the freeze: ~100k more objects for every full collection (gen-1 collections
~90 ms); it is solved when the source is installed now, before the freeze. What each
more tab cost was mostly the same work again: viser serialized every scene pose once
per tab, and every tab's panels made the same texts and plots; each is done once for
all tabs now (``app/dashboard/viser_share.py``, ``app/dashboard/shared.py``).

Goals (in the same run): sample-to-target p99 <= 20 ms and max <= 100 ms with 1 and
with 8 clients; 8-client per-client scene rate >= 0.8x the 1-client rate; 8-client
server CPU <= 2x the 1-client CPU; threads and descriptors back to their pre-cycle
values and RSS within 10 MB; 8-client latency p99 <= 2x the 1-client p99.
A benchmark, not a test: nothing here fails on a slow machine.
"""

from __future__ import annotations

import argparse
import gc
import importlib.util
import json
import os
import platform
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from load_probes import (  # noqa: E402
    AttributingLatency,
    GcTimer,
    GilProbe,
    Timeline,
    os_window,
)

from app.dashboard.app import Dashboard  # noqa: E402
from app.dashboard.config import DashboardConfig  # noqa: E402
from app.streams.latency import LatencyStats  # noqa: E402

GOALS = {
    "latency_p99_ms_max": 20.0,
    "latency_max_ms_max": 100.0,
    "scene_rate_ratio_min": 0.8,
    "cpu_ratio_max": 2.0,
    "latency_p99_ratio_max": 2.0,
    "rss_growth_mb_max": 10.0,
}


# ---- the server side ----------------------------------------------------------------------------
def process_figures() -> dict[str, Any]:
    status = Path("/proc/self/status").read_text()
    fields = dict(line.split(":", 1) for line in status.splitlines() if ":" in line)
    return {
        "rss_mb": round(int(fields["VmRSS"].split()[0]) / 1024, 1),
        "threads": int(fields["Threads"]),
        "fds": len(os.listdir("/proc/self/fd")),
    }


def thread_cpu_s(app: Dashboard) -> dict[str, float]:
    """CPU seconds of each of this process's threads so far, by thread name (pool
    threads together): where a phase's CPU went, e.g. viser's event loop per tab."""
    names = {t.native_id: t.name for t in threading.enumerate()}
    viser_thread = getattr(getattr(app.server, "_websock_server", None), "_server_thread", None)
    if viser_thread is not None:
        names[viser_thread.native_id] = "viser-event-loop"  # writes every tab's frames
    tick = os.sysconf("SC_CLK_TCK")
    out: dict[str, float] = {}
    for tid in os.listdir("/proc/self/task"):
        try:
            stat = Path(f"/proc/self/task/{tid}/stat").read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue  # the thread ended
        name = names.get(int(tid), "other")
        name = "pool" if name.startswith("ThreadPoolExecutor") else name
        out[name] = out.get(name, 0.0) + (int(stat[11]) + int(stat[12])) / tick
    return out


def _spawn(*args: str) -> subprocess.Popen[str]:
    """A child of ``bench/load_clients.py``: the clients, the cycles or the OS probe."""
    return subprocess.Popen(
        [sys.executable, str(ROOT / "bench/load_clients.py"), *args],
        stdout=subprocess.PIPE,
        text=True,
        cwd=ROOT,
    )


def _wait_sessions(app: Dashboard, n: int) -> None:
    while len(app.sessions) != n:
        time.sleep(0.05)


def phase(
    app: Dashboard, url: str, clients: int, seconds: float, timer: Timeline, probe: GilProbe
) -> dict[str, Any]:
    assert app.core is not None and app.core.pipeline is not None
    worker_process = _spawn("--worker", "clients", "--url", url, "--clients", str(clients),
                            "--seconds", str(seconds))  # fmt: skip
    _wait_sessions(app, clients)
    timer.watch_sessions()
    os_probe = _spawn("--worker", "os-probe", "--seconds", str(seconds))
    attributing = app.core.pipeline.latency = AttributingLatency(timer)
    timer.clear()
    probe.take()
    GC_TIMER.take()
    received0 = app.core.source.stats().received if app.core.source else 0
    wall0, cpu0, threads0 = time.perf_counter(), time.process_time(), thread_cpu_s(app)
    out, _ = worker_process.communicate()
    wall_end = time.perf_counter()
    wall = wall_end - wall0
    cpu = time.process_time() - cpu0
    threads = {k: 100 * (v - threads0.get(k, 0.0)) / wall for k, v in thread_cpu_s(app).items()}
    received = (app.core.source.stats().received if app.core.source else 0) - received0
    latency = _latency(app.core.pipeline.latency)
    attributing.frozen = True
    os_samples = [tuple(x) for x in json.loads(os_probe.communicate()[0])]
    window = {
        "latency_ms": latency,
        "gil_probe_late": probe.take(),
        "gc_pauses": GC_TIMER.take(),
        "loop_sections": timer.summary(),
        "os_probe_late": os_window(os_samples, wall0, wall_end),
    }
    probes = {"gc": GC_TIMER.taken, "gil": probe.taken, "os": os_samples}
    per_client = json.loads(out)
    _wait_sessions(app, 0)
    rates = [c["scene_frames_hz"] for c in per_client]
    return {
        "clients": clients,
        "scene_frames_per_s_per_client_mean": round(float(np.mean(rates)), 1),
        "scene_frames_per_s_per_client_min": round(float(np.min(rates)), 1),
        "pose_messages_per_s_per_client_mean": round(
            float(np.mean([c["pose_messages_hz"] for c in per_client])), 1
        ),
        "glove_hz": round(received / wall, 1),
        "server_cpu_percent": round(100 * cpu / wall, 1),
        "server_cpu_percent_by_thread": {
            k: round(v, 1) for k, v in sorted(threads.items(), key=lambda x: -x[1]) if v >= 0.5
        },
        "latency_ms": latency,
        "slow_samples": attributing.report(probes),
        "where_the_p99_goes": _verdict(("window", window)),
        "probes": {
            k: window[k] for k in ("gil_probe_late", "os_probe_late", "loop_sections", "gc_pauses")
        },
        **process_figures(),
    }


GC_TIMER = GcTimer()


def _latency(stats: LatencyStats) -> dict[str, float | None]:
    figures: dict[str, float | None] = dict(stats.percentiles_ms())
    n = min(stats.count, stats._ring.shape[0])
    figures["max"] = round(float(stats._ring[:n].max()) * 1e3, 2) if n else None
    return figures


def chromium_phase(
    app: Dashboard, port: int, seconds: float, timer: Timeline, probe: GilProbe
) -> dict[str, Any]:
    """One Chromium tab: its connect (page load, panels built, scene sent) and then
    ``seconds`` of steady streaming, each window with the probes and the loop timer."""
    spec = importlib.util.spec_from_file_location("bench_dashboard", ROOT / "bench/dashboard.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    assert app.core is not None and app.core.pipeline is not None
    pipeline = app.core.pipeline
    timer.clear()
    probe.take()
    GC_TIMER.take()
    # Long enough for the page load (Chromium on these cores: tens of seconds) and the window.
    os_probe = _spawn("--worker", "os-probe", "--seconds", str(seconds + 90))
    pipeline.latency = connect_latency = AttributingLatency(timer)
    connect_start = time.perf_counter()
    tab = module.BrowserTab(f"http://127.0.0.1:{port}", "You control the hand")
    try:
        connect_end = time.perf_counter()
        connect_latency.frozen = True
        connect = {
            "seconds": round(time.perf_counter() - connect_start, 1),
            "latency_ms": _latency(connect_latency),
            "gil_probe_late": probe.take(),
            "gc_pauses": GC_TIMER.take(),
            "loop_sections": timer.summary(),
        }
        connect_probes = {"gc": GC_TIMER.taken, "gil": probe.taken}
        timer.clear()
        timer.watch_sessions()
        pipeline.latency = steady_latency = AttributingLatency(timer)
        time.sleep(seconds)
        steady_end = time.perf_counter()
        steady_latency.frozen = True
        steady = {
            "seconds": seconds,
            "latency_ms": _latency(steady_latency),
            "gil_probe_late": probe.take(),
            "gc_pauses": GC_TIMER.take(),
            "loop_sections": timer.summary(),
        }
        steady_probes = {"gc": GC_TIMER.taken, "gil": probe.taken}
    finally:
        tab.close()
    os_samples = [tuple(x) for x in json.loads(os_probe.communicate()[0])]
    connect["os_probe_late"] = os_window(os_samples, connect_start, connect_end)
    steady["os_probe_late"] = os_window(os_samples, connect_end, steady_end)
    connect["slow_samples"] = connect_latency.report({**connect_probes, "os": os_samples})
    steady["slow_samples"] = steady_latency.report({**steady_probes, "os": os_samples})
    return {
        "connect": connect,
        "steady": steady,
        "where_the_p99_goes": _verdict(("connect", connect), ("steady", steady)),
    }


def _verdict(*windows: tuple[str, dict[str, Any]]) -> str:
    """Name where each window's worst sample wait went.

    The live loop is the cause only if its slowest work used the CPU for it; work that
    took long on the wall clock but little CPU was waiting to run: for the GIL when a
    bare thread of the same process waited as long while one in another process did
    not, for the OS (cores busy) when both did.
    """
    parts = []
    for name, window in windows:
        worst = window["latency_ms"].get("max") or 0.0
        gil = window["gil_probe_late"]["max_ms"]
        os_late = window["os_probe_late"]["max_ms"]
        tick = window["loop_sections"].get("tick", {})
        work, work_cpu = tick.get("wall_max_ms", 0.0), tick.get("cpu_of_slowest_ms", 0.0)
        figures = (
            f"samples waited up to {worst:.0f} ms; the slowest control tick took {work:.0f} ms "
            f"wall, {work_cpu:.1f} ms CPU; a bare thread in the server waited up to {gil:.0f} ms, "
            f"one in another process {os_late:.0f} ms"
        )
        gc_max = window["gc_pauses"]["max_ms"]
        figures += f"; the longest GC collection stopped the process {gc_max:.0f} ms"
        if worst < 20:
            cause = "no long waits"
        elif gc_max >= 0.5 * worst:
            cause = "the garbage collector (a full collection holds the GIL: every thread stops)"
        elif work >= 0.5 * worst and work_cpu >= 0.5 * work:
            cause = "the control loop's own work"
        elif gil >= 0.5 * worst and os_late < 0.5 * gil:
            cause = "the GIL"
        elif os_late >= 0.5 * worst:
            cause = "OS scheduling (both cores busy)"
        else:
            cause = "unclear"
        parts.append(f"{name}: {cause} ({figures})")
    return "; ".join(parts)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=120.0, help="each load phase")
    parser.add_argument("--cycles", type=int, default=80, help="connect/disconnect cycles")
    parser.add_argument("--chromium-seconds", type=float, default=30.0, help="0 skips it")
    parser.add_argument(
        "--unfreeze",
        action="store_true",
        help="undo the dashboard's gc.freeze() after start: shows the GC pauses it removes",
    )
    args = parser.parse_args()
    load_at_start = round(os.getloadavg()[0], 2)
    app = Dashboard(DashboardConfig(port=0, scene="switch", source="synthetic:switch"))
    port = app.start()
    if args.unfreeze:
        gc.unfreeze()
    url = f"ws://127.0.0.1:{port}"
    try:
        _spawn("--worker", "cycles", "--url", url, "--cycles", "2").communicate()  # warm-up
        _wait_sessions(app, 0)
        at_start = process_figures()
        timer, probe = Timeline(app), GilProbe()
        one = phase(app, url, 1, args.seconds, timer, probe)
        eight = phase(app, url, 8, args.seconds, timer, probe)
        before = process_figures()
        _spawn("--worker", "cycles", "--url", url, "--cycles", str(args.cycles)).communicate()
        _wait_sessions(app, 0)
        time.sleep(1.0)  # let viser's event loop finish tearing the last connection down
        after = process_figures()
        chromium = (
            chromium_phase(app, port, args.chromium_seconds, timer, probe)
            if args.chromium_seconds
            else None
        )
        probe.stop()
    finally:
        app.stop()

    def ratio(a: float | None, b: float | None) -> float | None:
        return round(a / b, 3) if a is not None and b else None

    result = {
        "bench": "load",
        "machine": {
            "python": platform.python_version(),
            "cpus": os.cpu_count(),
            "loadavg_1min_at_start": load_at_start,
            "loadavg_1min_at_end": round(os.getloadavg()[0], 2),
        },
        "at_start": at_start,
        "one_client": one,
        "eight_clients": eight,
        "cycles": {"n": args.cycles, "before": before, "after": after},
        "ratios": {
            "scene_rate_8_over_1": ratio(
                eight["scene_frames_per_s_per_client_mean"],
                one["scene_frames_per_s_per_client_mean"],
            ),
            "cpu_8_over_1": ratio(eight["server_cpu_percent"], one["server_cpu_percent"]),
            "latency_p99_8_over_1": ratio(eight["latency_ms"]["p99"], one["latency_ms"]["p99"]),
            "threads_after_minus_before": after["threads"] - before["threads"],
            "fds_after_minus_before": after["fds"] - before["fds"],
            "rss_growth_mb": round(after["rss_mb"] - before["rss_mb"], 1),
        },
        "goals": GOALS,
        "gc_frozen_at_start": not args.unfreeze,
        "chromium": chromium,
    }
    result["goals_met"] = _goals_met(result)
    print(json.dumps(result))
    return 0


def _goals_met(result: dict[str, Any]) -> dict[str, bool | None]:
    """Each goal of ``GOALS`` against this run's figures (None: not measured)."""
    ratios = result["ratios"]

    def at_most(value: float | None, limit: float) -> bool | None:
        return None if value is None else value <= limit

    met: dict[str, bool | None] = {}
    for name in ("one_client", "eight_clients"):
        latency = result[name]["latency_ms"]
        met[f"{name}_p99"] = at_most(latency["p99"], GOALS["latency_p99_ms_max"])
        met[f"{name}_max"] = at_most(latency["max"], GOALS["latency_max_ms_max"])
    scene = ratios["scene_rate_8_over_1"]
    met["scene_rate_ratio"] = None if scene is None else scene >= GOALS["scene_rate_ratio_min"]
    met["cpu_ratio"] = at_most(ratios["cpu_8_over_1"], GOALS["cpu_ratio_max"])
    met["latency_p99_ratio"] = at_most(
        ratios["latency_p99_8_over_1"], GOALS["latency_p99_ratio_max"]
    )
    met["rss_growth"] = at_most(ratios["rss_growth_mb"], GOALS["rss_growth_mb_max"])
    return met


if __name__ == "__main__":
    sys.exit(main())
