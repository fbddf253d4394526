"""Benchmark of the browser dashboard; prints ONE JSON line.

    python bench/dashboard.py [--seconds 10] [--frames 600] [--only grasp_panel]

Measured in one run on this machine:

* ``live_loop_cpu_percent``: CPU of the dashboard's live-loop thread (``time.thread_time``
  inside the loop) while the synthetic CyberGlove streams at 100 Hz, the scene is sent at
  60 Hz and one real headless Chromium tab is connected, as % of one core (goal <= 10).
  ``process_cpu_percent`` is the whole Python process over the same window (physics
  thread, viser's event loop and websocket, the glove's reader thread) for context.
* ``scene_sync``: frames/s of pushing the poses of a moving hand + arm to one connected
  client, our sync (one node per body, poses relative to the parent body, only changed
  poses) against one node per visual geom with world poses (the naive way), same model,
  same motion, same server (goal >= 5x). ``per_body_public_setters_fps`` is our sync
  through viser's public pose setters, to show what batching alone buys.
* ``toggle_ms``: an M/F toggle to the rebuilt, active FDMS (``TeleopCore.set_finger``):
  ``cold`` fits a unit not cached yet (a unit outside the paper's twelve), ``cached``
  one fitted before; medians over repeats.

* ``grasp_panel``: the live loop's CPU share while the switch demonstration plays (the
  hand grasps, so there are contacts to analyse) with the Grasp panel against the same
  dashboard without it, the browser tab on the Task tab (the Grasp panel's) in both,
  alternating runs (goal: ratio <= 1.2); the grasp worker's own
  CPU, analyses per second (<= 30) and the thread CPU of one analysis (goal <= 2 ms).
  ``--only grasp_panel`` runs this section alone.

A benchmark, not a test: nothing here fails on a slow machine.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from app.dashboard import app as dashboard_app  # noqa: E402
from app.dashboard.app import Dashboard  # noqa: E402
from app.dashboard.config import DashboardConfig  # noqa: E402
from app.dashboard.core import TeleopCore  # noqa: E402
from app.dashboard.headless import launch_chromium_context  # noqa: E402
from app.dashboard.panels.grasp import GraspPanel  # noqa: E402
from app.dashboard.scene import BodySceneSync, PerGeomSceneSync, PoseWriter  # noqa: E402
from app.dashboard.server import start_viser  # noqa: E402
from app.dashboard.tab import without_panel  # noqa: E402
from app.sim.model import load_model  # noqa: E402
from app.sim.simulation import Simulation  # noqa: E402
from synergies.database import SynergyDatabase  # noqa: E402
from synergies.hand import HAND  # noqa: E402
from synergies.tasks import TaskPlan  # noqa: E402


class BrowserTab:
    """One real Chromium tab on ``url`` in its own thread (playwright is not thread-safe)."""

    def __init__(self, url: str, ready_text: str, tab: str | None = None) -> None:
        """``tab``: the label of the page's tab to show once it is ready."""
        self._url, self._ready_text, self._tab = url, ready_text, tab
        self.ready = threading.Event()
        self._close = threading.Event()
        self.error: BaseException | None = None
        self._thread = threading.Thread(target=self._run, name="bench-chromium")
        self._thread.start()
        while not self.ready.wait(0.5):
            if not self._thread.is_alive():
                raise RuntimeError(f"browser failed: {self.error}")

    def _run(self) -> None:
        from playwright.sync_api import sync_playwright

        try:
            with (
                tempfile.TemporaryDirectory(prefix="fdms-bench-") as profile,
                sync_playwright() as pw,
            ):
                context = launch_chromium_context(pw, profile, 800, 600)
                page = context.new_page()
                page.goto(self._url)
                page.get_by_text(self._ready_text).first.wait_for(timeout=120_000)
                if self._tab is not None:
                    tab = page.get_by_role("tab", name=self._tab, exact=True)
                    tab.click(timeout=120_000)
                self.ready.set()
                while not self._close.is_set():
                    page.wait_for_timeout(200)
                context.close()
        except BaseException as err:  # reported by the constructor / close
            self.error = err
            self.ready.set()

    def close(self) -> None:
        self._close.set()
        self._thread.join()


def live_loop_cpu(
    seconds: float, source: str = "synthetic:grasps", grasp_panel: bool = True
) -> dict[str, Any]:
    panels = list(dashboard_app.PANELS)
    if not grasp_panel:  # the dashboard as it was before the Grasp panel (tabs build
        # their panels when they connect: the list stays changed for the whole run)
        dashboard_app.PANELS[:] = without_panel(panels, GraspPanel)
    try:
        # The Grasp panel is one of the Task tab's: that tab shown in both runs.
        return _live_loop_cpu(seconds, source, tab="Task" if source == "synthetic:switch" else None)
    finally:
        dashboard_app.PANELS[:] = panels


def _live_loop_cpu(seconds: float, source: str, tab: str | None = None) -> dict[str, Any]:
    app = Dashboard(DashboardConfig(port=0, scene="switch", source=source))
    port = app.start()
    browser = BrowserTab(f"http://127.0.0.1:{port}", "You control the hand", tab)
    try:
        time.sleep(2.0)  # let the tab finish building before the window opens
        wall0, proc0, loop0 = time.perf_counter(), time.process_time(), app.loop_cpu_s
        frames0 = app.frames_sent
        grasp = app.grasp
        assert grasp is not None
        grasp_cpu0, grasp_n0 = grasp.cpu_s, grasp.samples
        time.sleep(seconds)
        wall = time.perf_counter() - wall0
        assert app.core is not None
        stats = app.core.source_view()
        fresh = grasp.samples - grasp_n0
        recent = list(grasp.compute_s)[-fresh:] if fresh else []
        compute_ms = sorted(1e3 * c for c, _ in recent)
        grasping_ms = sorted(1e3 * c for c, n in recent if n >= 3)
        return {
            "grasp_worker_cpu_percent": round(100 * (grasp.cpu_s - grasp_cpu0) / wall, 2),
            "grasp_analyses_per_s": round((grasp.samples - grasp_n0) / wall, 1),
            "grasp_compute_ms": _quantiles(compute_ms),
            "grasp_compute_ms_3_or_more_contacts": _quantiles(grasping_ms),
            "live_loop_cpu_percent": round(100 * (app.loop_cpu_s - loop0) / wall, 2),
            "process_cpu_percent": round(100 * (time.process_time() - proc0) / wall, 2),
            "scene_hz": round((app.frames_sent - frames0) / wall, 1),
            "glove_hz": round(stats.stats.rate_hz, 1) if stats.stats else None,
            "clients": len(app.sessions),
            "sample_to_target_latency_ms": stats.latency_ms,
            "window_s": round(wall, 2),
        }
    finally:
        browser.close()
        app.stop()


def _quantiles(values: list[float]) -> dict[str, float | None]:
    if not values:
        return {"median": None, "p90": None, "max": None}
    return {
        "median": round(statistics.median(values), 3),
        "p90": round(values[int(0.9 * (len(values) - 1))], 3),
        "max": round(values[-1], 3),
    }


def grasp_compute_isolated(repeats: int = 3) -> dict[str, Any]:
    """Thread CPU of one analysis away from the dashboard's threads: the contacts of a
    headless switch replay (3+ contacts, 30 Hz), each analysed ``repeats`` times."""
    from app.sim.grasp import GraspObserver, analyzer_for
    from app.sim.posture_sequence import replay_demo
    from synergies.datasets.demos import load_demo

    with Simulation("switch") as sim:
        analyzer = analyzer_for(sim)
        assert analyzer is not None
        sets: list[Any] = []
        sim.observers.append(GraspObserver(analyzer, sets.append, 30.0, analyse=False))
        replay_demo(sim, load_demo("switch-eval-0"))
    grasps = [c for c in sets if c.count >= 3]
    times = []
    for _ in range(repeats):
        for contacts in grasps:
            start = time.thread_time()
            analyzer.analyse(contacts)
            times.append(1e3 * (time.thread_time() - start))
    return {
        **_quantiles(sorted(times)),
        "grasps": len(grasps),
        "contacts_max": max((c.count for c in grasps), default=0),
    }


def grasp_panel_cpu(seconds: float, rounds: int) -> dict[str, Any]:
    """The live loop's CPU share while the switch demonstration plays (grasps, contacts)
    with the Grasp panel against the same dashboard without it, alternating so drifting
    machine load hits both alike."""
    runs: dict[bool, list[dict[str, Any]]] = {True: [], False: []}
    for _ in range(rounds):
        for with_panel in (False, True):
            runs[with_panel].append(live_loop_cpu(seconds, "synthetic:switch", with_panel))

    def mean(key: str, with_panel: bool) -> float:
        return statistics.fmean(r[key] for r in runs[with_panel])

    with_cpu, without_cpu = (
        mean("live_loop_cpu_percent", True),
        mean("live_loop_cpu_percent", False),
    )
    panel_runs = runs[True]
    key = "grasp_compute_ms_3_or_more_contacts"
    compute = [r[key]["median"] for r in panel_runs if r[key]["median"] is not None]
    return {
        "live_loop_cpu_percent_with_panel": round(with_cpu, 2),
        "live_loop_cpu_percent_without_panel": round(without_cpu, 2),
        "ratio": round(with_cpu / without_cpu, 3) if without_cpu else None,
        "per_run_with": [r["live_loop_cpu_percent"] for r in panel_runs],
        "per_run_without": [r["live_loop_cpu_percent"] for r in runs[False]],
        "process_cpu_percent_with_panel": round(mean("process_cpu_percent", True), 2),
        "process_cpu_percent_without_panel": round(mean("process_cpu_percent", False), 2),
        "grasp_worker_cpu_percent": round(mean("grasp_worker_cpu_percent", True), 2),
        "grasp_analyses_per_s": round(mean("grasp_analyses_per_s", True), 1),
        # Thread CPU of one analysis of a grasp (3+ contacts): median over runs of each
        # run's median, and the worst run's 90th percentile.
        "grasp_compute_ms_median": round(statistics.median(compute), 3) if compute else None,
        "grasp_compute_ms_p90_worst_run": max((r[key]["p90"] or 0.0) for r in panel_runs),
        "grasp_analyses_per_s_without_panel": round(mean("grasp_analyses_per_s", False), 1),
        "grasp_compute_ms_isolated": grasp_compute_isolated(),
        "window_s": seconds,
        "rounds": rounds,
    }


def motion(model: mujoco.MjModel, frames: int) -> list[tuple[np.ndarray, np.ndarray]]:
    """Body poses of a hand closing and opening while the arm sways, by FK."""
    data = mujoco.MjData(model)
    hand = np.array([model.joint(n).qposadr[0] for n in HAND.joints])
    arm = np.array([model.joint(n).qposadr[0] for n in ("shoulder_pan", "elbow", "wrist_2")])
    key = model.key("start").id
    poses = []
    for i in range(frames):
        phase = 2 * np.pi * i / 120
        data.qpos[:] = model.key_qpos[key]
        data.qpos[hand] = HAND.lower + (HAND.upper - HAND.lower) * (0.5 - 0.4 * np.cos(phase))
        data.qpos[arm] += 0.2 * np.sin(phase)
        mujoco.mj_kinematics(model, data)
        poses.append((data.xpos.copy(), data.xquat.copy()))
    return poses


def frames_per_second(sync: Any, poses: list[tuple[np.ndarray, np.ndarray]]) -> float:
    sync.update(*poses[-1])
    start = time.perf_counter()
    for xpos, xquat in poses:
        sync.update(xpos, xquat)
    return len(poses) / (time.perf_counter() - start)


def scene_sync(frames: int) -> dict[str, Any]:
    model = load_model("switch")
    poses = motion(model, frames)
    server = start_viser("127.0.0.1", 0)
    tab = BrowserTab(f"http://127.0.0.1:{server.get_port()}", "Connected")
    try:
        batched = BodySceneSync(server, model, root="/bench_body")
        per_geom = PerGeomSceneSync(server, model, root="/bench_geom")
        public = BodySceneSync(server, model, root="/bench_body_public")
        public._writer = PoseWriter(public.handles, direct=False)  # viser's public setters
        fps = {
            "per_body": frames_per_second(batched, poses),
            "per_geom": frames_per_second(per_geom, poses),
            "per_body_public_setters": frames_per_second(public, poses),
        }
        return {
            "per_body_fps": round(fps["per_body"], 1),
            "per_geom_fps": round(fps["per_geom"], 1),
            "per_body_public_setters_fps": round(fps["per_body_public_setters"], 1),
            "speedup": round(fps["per_body"] / fps["per_geom"], 2),
            "body_nodes": batched.node_count,
            "geom_nodes": per_geom.node_count,
            "messages_per_frame_per_body": round(batched.messages_sent / (frames + 1), 1),
            "messages_per_frame_per_geom": 2 * per_geom.node_count,
            "frames": frames,
        }
    finally:
        tab.close()
        server.stop()


def toggle_times(repeats: int) -> dict[str, Any]:
    database = SynergyDatabase.build_default()
    sim = Simulation("bare")
    core = TeleopCore(
        database, sim, TaskPlan.builtin("switch"), start_posture=sim.snapshot().hand_q
    )
    cold: list[float] = []
    cached: list[float] = []
    # Units outside the paper's twelve are not in the database: each is fitted on demand.
    fresh_units = ["MFMFM", "FMFMF", "MFFMF", "FMFFM", "MFMMF", "FFMFM", "MMFMF", "FMMFM"]
    for unit in fresh_units[:repeats]:
        for finger, letter in zip(HAND.fingers, unit, strict=True):
            code = list(core.switcher.unit.code)
            if code[HAND.fingers.index(finger)] == letter:
                continue
            code[HAND.fingers.index(finger)] = letter
            fitted_before = f"fdms:{''.join(code)}" in database.synergies
            start = time.perf_counter()
            core.set_finger(finger, letter)
            (cached if fitted_before else cold).append(time.perf_counter() - start)
    for _ in range(repeats):  # back and forth between two cached units
        start = time.perf_counter()
        core.set_finger("ring", "F" if core.switcher.unit.code[3] == "M" else "M")
        cached.append(time.perf_counter() - start)
    core.close()
    return {
        "cold_ms": round(1e3 * statistics.median(cold), 3) if cold else None,
        "cached_ms": round(1e3 * statistics.median(cached), 3),
        "cold_samples": len(cold),
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=10.0, help="live-loop CPU window")
    parser.add_argument("--frames", type=int, default=600, help="scene-sync frames per mode")
    parser.add_argument("--repeats", type=int, default=8, help="toggle repeats")
    parser.add_argument("--grasp-seconds", type=float, default=8.0,
                        help="window of each Grasp-panel run")  # fmt: skip
    parser.add_argument("--grasp-rounds", type=int, default=2,
                        help="Grasp-panel runs with and without, alternating")  # fmt: skip
    parser.add_argument("--only", choices=("live", "scene_sync", "toggle", "grasp_panel"),
                        help="run one section only")  # fmt: skip
    args = parser.parse_args()
    sections = {
        "live": lambda: live_loop_cpu(args.seconds),
        "scene_sync": lambda: scene_sync(args.frames),
        "toggle_ms": lambda: toggle_times(args.repeats),
        "grasp_panel": lambda: grasp_panel_cpu(args.grasp_seconds, args.grasp_rounds),
    }
    only = {"toggle": "toggle_ms"}.get(args.only, args.only)
    load_at_start = round(os.getloadavg()[0], 2)
    result = {
        "bench": "dashboard",
        "machine": {
            "python": platform.python_version(),
            "cpus": os.cpu_count(),
            # Other work on the machine inflates every CPU figure; here is how much.
            "loadavg_1min_at_start": load_at_start,
            "loadavg_1min_at_end": None,
        },
        **{name: run() for name, run in sections.items() if only in (None, name)},
        "goals": {
            "live_loop_cpu_percent_max": 10,
            "scene_sync_speedup_min": 5,
            "grasp_panel_live_loop_ratio_max": 1.2,
            "grasp_compute_ms_max": 2.0,
        },
    }
    result["machine"]["loadavg_1min_at_end"] = round(os.getloadavg()[0], 2)
    print(json.dumps(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
