"""ROS 2 bridge benchmark: Kineverse ↔ a real rclpy node on loopback, rclpy ↔ rclpy as the
reference, in the same run.

- ``joint_state_roundtrip_us``: Kineverse (the bridge's DDS transport: Cyclone DDS,
  ROS 2 types and QoS) publishes a ``sensor_msgs/JointState`` on ``/kv_ping``, the rclpy
  node echoes it on ``/kv_pong``, Kineverse receives it; p50/p99 over ``--pings``.
- ``rclpy_roundtrip_us``: the same through a second rclpy node (``/rc_ping`` →
  ``/rc_pong``, same echo node), the figure Kineverse is compared with.
- ``tf_rate_hz``: ``/tf`` messages per second of a bridge serving PR2 (omni base) + the
  kitchen at ``--rate`` (``tf_rate_requested_hz``), counted by a plain DDS subscriber;
  ``frames_per_message``: transforms per ``/tf`` message.

All on 127.0.0.1 (Cyclone multicast off, Fast DDS on the loopback interface), a random
ROS domain. The rclpy peer venv is created and cached on first use (see _ros2_peer.py).

Run: ``python bench/ros2_bench.py [--json] [--pings 500] [--rate 30] [--seconds 5]``
"""

from __future__ import annotations

import argparse
import contextlib
import json
import pathlib
import statistics
import sys
import tempfile
import threading
import time
import warnings

import numpy as np

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))

from _ros2_peer import RclpyPeer, random_domain
from fk_bench import ERD
from kineverse import assets
from kineverse.cli import main as cli
from kineverse.interop.ros2 import (
    DdsTransport,
    JointState,
    Ros2Bridge,
    TFMessage,
    cyclone_config,
)
from kineverse.network import ModelServer, free_endpoint, open_session


def percentiles(us: list[float]) -> dict[str, float]:
    return {
        "p50": round(float(np.percentile(us, 50)), 1),
        "p99": round(float(np.percentile(us, 99)), 1),
    }


def kineverse_pings(domain: int, n: int, peer: RclpyPeer) -> list[float]:
    transport = DdsTransport(domain, config=cyclone_config())
    got, event = [-1.0], threading.Event()

    def on_pong(msg: JointState) -> None:
        got[0] = msg.position[0]
        event.set()

    try:
        out = transport.writer("/kv_ping", JointState, "default")
        transport.reader("/kv_pong", JointState, "default", on_pong)
        rtts: list[float] = []
        for i in range(-50, n):  # 50 warm-up pings (discovery, first samples)
            event.clear()
            start = time.perf_counter()
            out.write(JointState(name=["kv"], position=[float(i)]))
            deadline = start + 1.0
            while got[0] != i and time.perf_counter() < deadline:
                event.wait(0.05)
                event.clear()
            if got[0] == i and i >= 0:
                rtts.append((time.perf_counter() - start) * 1e6)
        return rtts
    finally:
        transport.close()


def tf_rate(domain: int, rate: float, seconds: float) -> tuple[float, int]:
    endpoint = free_endpoint()
    session = open_session(listen=[endpoint])
    server = ModelServer(session, "bench")
    transport = DdsTransport(domain, config=cyclone_config())  # the /tf subscriber's
    try:
        with warnings.catch_warnings(), contextlib.redirect_stdout(sys.stderr):
            warnings.simplefilter("ignore")
            for args in (
                [str(ERD / "pr2_description/urdf/pr2.urdf"), "--base", "omni"],
                [str(assets.urdf("iai_kitchen")), "--prefix", "kitchen"],
            ):
                if cli(["upload", *args, "--connect", endpoint, "--world", "bench"]) != 0:
                    raise RuntimeError(f"upload {args[0]} failed")
        stamps: list[float] = []
        sizes: list[int] = []

        def on_tf(msg: TFMessage) -> None:
            stamps.append(time.perf_counter())
            sizes.append(len(msg.transforms))

        transport.reader("/tf", TFMessage, "tf", on_tf)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            bridge = Ros2Bridge(
                session, "bench", domain_id=domain, dds_config=cyclone_config(), rate=rate
            )
        try:
            deadline = time.monotonic() + 30
            while len(stamps) < 5 and time.monotonic() < deadline:
                time.sleep(0.05)
            start = len(stamps)
            time.sleep(seconds)
            window = stamps[start:]
        finally:
            bridge.close()
        hz = (len(window) - 1) / (window[-1] - window[0]) if len(window) > 1 else 0.0
        return hz, sizes[-1] if sizes else 0
    finally:
        transport.close()
        server.close()
        session.close()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true", help="print only the JSON object")
    parser.add_argument("--pings", type=int, default=500, help="round trips per peer")
    parser.add_argument("--rate", type=float, default=30.0, help="requested /tf rate [Hz]")
    parser.add_argument("--seconds", type=float, default=5.0, help="/tf counting window [s]")
    args = parser.parse_args()
    domain = random_domain()
    with tempfile.TemporaryDirectory(prefix="kv-ros2-bench-") as tmp:
        echo = RclpyPeer(domain, pathlib.Path(tmp))
        pinger = None
        try:
            echo.send(op="echo", **{"from": "/kv_ping", "to": "/kv_pong"})
            echo.send(op="echo", **{"from": "/rc_ping", "to": "/rc_pong"})
            echo.wait_for(lambda e: e.get("op") == "echo", 30)
            kv = kineverse_pings(domain, args.pings, echo)
            pinger = RclpyPeer(domain, pathlib.Path(tmp))
            pinger.send(op="ping", to="/rc_ping", **{"from": "/rc_pong"}, n=50)  # warm-up
            pinger.wait_for(lambda e: e.get("event") == "rtt", 120)
            pinger.send(op="ping", to="/rc_ping", **{"from": "/rc_pong"}, n=args.pings)
            rc = pinger.wait_for(lambda e: e.get("event") == "rtt", 600)["us"]
        finally:
            echo.close()
            if pinger is not None:
                pinger.close()
    hz, frames = tf_rate(domain, args.rate, args.seconds)
    result = {
        "joint_state_roundtrip_us": percentiles(kv),
        "rclpy_roundtrip_us": percentiles(rc),
        "tf_rate_hz": round(hz, 2),
        "tf_rate_requested_hz": args.rate,
        "frames_per_message": frames,
    }
    if not args.json:
        print(
            f"round trips: kineverse {len(kv)}, rclpy {len(rc)} of {args.pings}; "
            f"median kineverse/rclpy {statistics.median(kv) / statistics.median(rc):.2f}",
            file=sys.stderr,
        )
    print(json.dumps(result))


if __name__ == "__main__":
    main()
