"""Live Foxglove view benchmark: does publishing make the live loop wait? ONE JSON line.

A live loop like ``fdms project``'s (the synthetic glove at 100 Hz, each sample through
the pipeline) that also hands a simulation state to the feed at 60 Hz (/sim/joint_state,
/arm/pose, /tf at 30 Hz, the switch scene on /scene), in four phases of ``--seconds``
each, in the same run: ``baseline`` (no live view: ``pipeline.process`` alone),
``nobody`` (the view running, no client), ``reader`` (a client that reads everything)
and ``stalled`` (``--stalled`` clients, default 8, that subscribe to every channel and
then never read: raw sockets with a 4 kB receive buffer). Reported per phase: the live loop's time per step
(p50, p99, max, ms: what the loop pays to project a sample and hand it over), the
steps made, and the view's dropped objects; ratios are against ``baseline``. The
goal: ``stalled`` costs the live loop no more than ``reader`` (no wait on a client).

    python bench/foxglove_live.py [--seconds 10]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402

from app.mcapfile.schemas import TOPICS  # noqa: E402
from app.recording.live import process_sample  # noqa: E402
from app.recording.live_foxglove import FoxgloveLive  # noqa: E402
from app.sim.simulation import Simulation  # noqa: E402
from app.streams.pipeline import Pipeline  # noqa: E402
from app.streams.registry import open_source  # noqa: E402
from synergies.database import SynergyDatabase  # noqa: E402
from synergies.hand import HAND  # noqa: E402
from synergies.switching import SynergySwitcher  # noqa: E402
from tests.foxglove_ws import FoxgloveClient, stalled_client  # noqa: E402

SIM_PERIOD_S = 1 / 60


def run_phase(
    seconds: float, pipeline: Pipeline, source: Any, live: FoxgloveLive | None, sim: Simulation
) -> dict[str, Any]:
    steps: list[float] = []
    state = sim.poses()
    palm = sim.model.body("palm").id
    next_sim = time.perf_counter()
    source.drain()  # start from a fresh queue
    end = time.perf_counter() + seconds
    dropped = live.dropped if live is not None else 0
    while time.perf_counter() < end:
        sample = source.read(timeout=0.05)
        if sample is None:
            continue
        start = time.perf_counter()
        if live is None:
            pipeline.process(sample)
        else:
            process_sample((live,), pipeline, sample)
            if start >= next_sim:
                live.record_sim(state, ee_body=palm)
                next_sim = start + SIM_PERIOD_S
        steps.append(time.perf_counter() - start)
    ms = np.asarray(steps) * 1e3
    return {
        "steps": len(steps),
        "p50_ms": round(float(np.percentile(ms, 50)), 4),
        "p99_ms": round(float(np.percentile(ms, 99)), 4),
        "max_ms": round(float(ms.max()), 3),
        "dropped": (live.dropped - dropped) if live is not None else 0,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=10.0, help="seconds per phase")
    parser.add_argument("--stalled", type=int, default=8, help="clients that never read")
    args = parser.parse_args()
    db = SynergyDatabase.build_default()
    sim = Simulation("switch")
    source = open_source("synthetic:grasps")
    pipeline = Pipeline.for_source(
        source, SynergySwitcher(db, "grasp", pcs=2, posture=HAND.flat_posture())
    )
    phases: dict[str, dict[str, Any]] = {}
    phases["baseline"] = run_phase(args.seconds, pipeline, source, None, sim)
    live = FoxgloveLive(port=0, scene="switch")
    live.start()
    try:
        phases["nobody"] = run_phase(args.seconds, pipeline, source, live, sim)
        reader = FoxgloveClient(live.url)
        assert reader.wait(lambda c: set(TOPICS) <= set(c.topics()))
        reader.subscribe(list(TOPICS))
        phases["reader"] = run_phase(args.seconds, pipeline, source, live, sim)
        received = len(reader.messages)
        reader.close()
        ids = [channel["id"] for channel in reader.channels.values()]
        stalled = [stalled_client(live.port, ids) for _ in range(args.stalled)]
        phases["stalled"] = run_phase(args.seconds, pipeline, source, live, sim)
        for client in stalled:
            client.close()
    finally:
        live.stop()
        source.close()
    base = phases["baseline"]
    result = {
        "benchmark": "foxglove_live",
        "seconds_per_phase": args.seconds,
        "stalled_clients": args.stalled,
        "reader_received": received,
        **{
            f"{name}_{key}": value for name, phase in phases.items() for key, value in phase.items()
        },
        **{
            f"{name}_p99_over_baseline": round(phase["p99_ms"] / base["p99_ms"], 2)
            for name, phase in phases.items()
            if name != "baseline"
        },
        "stalled_p99_over_reader": round(
            phases["stalled"]["p99_ms"] / phases["reader"]["p99_ms"], 2
        ),
    }
    print(json.dumps(result))


if __name__ == "__main__":
    main()
