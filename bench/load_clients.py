"""The client side of ``bench/load.py``, run as its child process (not by hand).

    load_clients.py --worker clients --url URL --clients N --seconds S
    load_clients.py --worker cycles --url URL --cycles N
    load_clients.py --worker os-probe --seconds S

``clients``: N raw viser websocket clients (threads) registering like a browser tab
and counting, each, the scene frames (frames with pose updates) and pose messages it
receives; prints one JSON list. ``cycles``: N connect / wait-until-built / disconnect
cycles. ``os-probe``: the GIL probe's sleep loop in a process of its own.
"""

from __future__ import annotations

import argparse
import json
import sys
import threading
import time
from pathlib import Path
from typing import Any

# Run as a script (sys.path[0] is bench/): the app package is in the repository root.
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

SCENE_TYPES = ("SetPositionMessage", "SetOrientationMessage")


def _open(url: str) -> Any:
    import websockets.sync.client

    from app.dashboard.viser_wire import REGISTER_CAMERA, SUBPROTOCOL, encode_message

    socket = websockets.sync.client.connect(
        url, subprotocols=[websockets.Subprotocol(SUBPROTOCOL)], max_size=None
    )
    socket.send(encode_message(REGISTER_CAMERA))
    return socket


def _decode(frame: bytes) -> list[dict[str, Any]]:
    from app.dashboard.viser_wire import decode_frame

    return decode_frame(frame)


def _client(url: str, seconds: float, out: dict[str, Any], started: threading.Barrier) -> None:
    socket = _open(url)
    started.wait()
    frames = messages = 0
    end = time.perf_counter() + seconds
    try:
        while (left := end - time.perf_counter()) > 0:
            try:
                frame = socket.recv(timeout=left)
            except TimeoutError:
                break
            poses = sum(m["type"] in SCENE_TYPES for m in _decode(frame))  # type: ignore[arg-type]
            frames += poses > 0
            messages += poses
    finally:
        socket.close()
    out.update(scene_frames_hz=frames / seconds, pose_messages_hz=messages / seconds)


def _cycles(url: str, n: int) -> None:
    for _ in range(n):
        socket = _open(url)
        # The tab is built when its control panel arrives.
        built = False
        while not built:
            built = any(
                m["type"] == "GuiButtonMessage"
                and m["props"].get("label") in ("Take control", "Release control")
                for m in _decode(socket.recv())  # type: ignore[arg-type]
            )
        socket.close()


def _os_probe(seconds: float) -> None:
    """The GIL probe's loop in its own process: (time, lateness) of each wake-up.
    perf_counter is the system-wide monotonic clock, so the parent can cut windows."""
    samples = []
    end = time.perf_counter() + seconds
    while time.perf_counter() < end:
        start = time.perf_counter()
        time.sleep(0.002)
        samples.append((start, time.perf_counter() - start - 0.002))
    print(json.dumps(samples))


def worker(args: argparse.Namespace) -> int:
    if args.worker == "clients":
        results: list[dict[str, Any]] = [{} for _ in range(args.clients)]
        barrier = threading.Barrier(args.clients)
        threads = [
            threading.Thread(target=_client, args=(args.url, args.seconds, r, barrier))
            for r in results
        ]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
        print(json.dumps(results))
    elif args.worker == "cycles":
        _cycles(args.url, args.cycles)
        print("{}")
    else:
        _os_probe(args.seconds)
    return 0


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--worker", choices=("clients", "cycles", "os-probe"), required=True)
    parser.add_argument("--url")
    parser.add_argument("--clients", type=int, default=1)
    parser.add_argument("--cycles", type=int, default=80)
    parser.add_argument("--seconds", type=float, default=10.0)
    return worker(parser.parse_args())


if __name__ == "__main__":
    sys.exit(main())
