"""Network benchmark over real Zenoh sessions on loopback (server and mirrors in one
process, two sessions; the late joiners in a process of their own).

apply → client callback latency (the server's model accepting a batch → the callback of
a mirror in another session; submit → callback too), the late-joiner snapshot of the PR2
plus the IAI kitchen, operations per second submitted by one client (one operation per
batch, without and with a journal), how fast a client notices a SIGKILLed
``kineverse serve``, and the raw Zenoh query round trip in the same run for reference.

Run: ``python bench/network_bench.py [--json]``
"""

from __future__ import annotations

import argparse
import json
import pathlib
import statistics
import subprocess
import sys
import tempfile
import threading
import time
import warnings

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
from fk_bench import ROBOTS
from kineverse.kinematics import load_urdf
from kineverse.model import Append, Model, Set
from kineverse.network import ModelClient, ModelServer, free_endpoint, open_session


def endpoint() -> str:
    return free_endpoint()


def robot_ops(name: str, prefix: str) -> list:
    """The tagged operations that load a robot, taken from a scratch model."""
    scratch = Model()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        load_urdf(
            scratch, ROBOTS[name][0], prefix=prefix, copy_visuals_to_collisions=name == "kitchen"
        )
    return [Append(tag, op) for tag, op in scratch.operations]


LATE_JOINER = """
import json, sys, time
from kineverse.network import ModelClient, open_session
session = open_session(connect=[sys.argv[1]])
times = []
for _ in range(int(sys.argv[3])):
    start = time.perf_counter()
    client = ModelClient(session, sys.argv[2], timeout=20.0)
    times.append((time.perf_counter() - start) * 1e3)
    client.close()
print(json.dumps(times))
"""


def server_loss_ms(times: int) -> float:
    """How long a client takes to notice that a ``kineverse serve`` process was killed
    (SIGKILL): the liveliness token goes with the process' connection. Median."""
    found = []
    for _ in range(times):
        ep = endpoint()
        proc = subprocess.Popen(
            [sys.executable, "-m", "kineverse", "serve", "--world", "loss", "--listen", ep],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        session = open_session(connect=[ep])
        try:
            client = ModelClient(session, "loss", timeout=30.0)
            start = time.perf_counter()
            proc.kill()
            while client.connected and time.perf_counter() - start < 10.0:
                time.sleep(0.0005)
            found.append((time.perf_counter() - start) * 1e3)
            client.close()
        finally:
            proc.kill()
            proc.wait()
            session.close()
    return statistics.median(found)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true", help="print only the JSON object")
    parser.add_argument("--samples", type=int, default=200)
    args = parser.parse_args()
    ep = endpoint()
    ss, cs = open_session(listen=[ep]), open_session(connect=[ep])
    time.sleep(0.3)
    server = ModelServer(ss, "bench")
    client = ModelClient(cs, "bench")

    # raw Zenoh query round trip, same sessions
    q = ss.declare_queryable("bench/echo", lambda query: query.reply(query.key_expr, "x"))
    deadline = time.monotonic() + 10.0  # until the queryable is known to the client
    while (
        not [r for r in cs.get("bench/echo", timeout=2.0) if r.ok] and time.monotonic() < deadline
    ):
        time.sleep(0.01)
    for _ in range(20):
        list(cs.get("bench/echo", timeout=2.0))
    rtts = []
    for _ in range(args.samples):
        start = time.perf_counter()
        replies = [r for r in cs.get("bench/echo", timeout=2.0) if r.ok]
        if replies:
            rtts.append((time.perf_counter() - start) * 1e6)

    # apply → callback: the server's model accepts a batch (journalled, events
    # dispatched) → the mirror's callback in the other session; and submit → callback,
    # which adds the request's way to the server
    client.submit([Append("counter", Set("counter", 0))])
    arrived = threading.Event()
    stamps: dict[str, float] = {}

    def on_client(_p: object) -> None:
        stamps["callback"] = time.perf_counter()
        arrived.set()

    client.on_path("counter", on_client)
    server.model.on_path("counter", lambda _p: stamps.__setitem__("apply", time.perf_counter()))
    writer = ModelClient(cs, "bench")
    latencies, round_trips = [], []
    for i in range(args.samples):
        arrived.clear()
        start = time.perf_counter()
        writer.submit([Append(f"c{i}", Set("counter", i + 1))], wait=False)
        arrived.wait(2.0)
        latencies.append((stamps["callback"] - stamps["apply"]) * 1e6)
        round_trips.append((stamps["callback"] - start) * 1e6)

    # operations per second from one client, one operation per batch
    n = args.samples
    start = time.perf_counter()
    for i in range(n):
        writer.submit([Append(f"o{i}", Set(f"o{i}", i))])
    ops_per_s = n / (time.perf_counter() - start)

    # the same with a journal (each batch: checksummed line, fsync before the reply)
    with tempfile.TemporaryDirectory() as tmp:
        journalled = ModelServer(ss, "bench-journal", journal=pathlib.Path(tmp) / "j.jsonl")
        jwriter = ModelClient(cs, "bench-journal")
        start = time.perf_counter()
        for i in range(n):
            jwriter.submit([Append(f"o{i}", Set(f"o{i}", i))])
        ops_per_s_journal = n / (time.perf_counter() - start)
        jwriter.close()
        journalled.close()

    # late-joiner snapshot of the PR2 plus the kitchen
    uploads = [robot_ops("kitchen", "kitchen"), robot_ops("pr2", "pr2")]
    start = time.perf_counter()
    for ops in uploads:  # one batch each, returned when the writer's mirror has it
        version = writer.submit(ops)
    upload_ms = (time.perf_counter() - start) * 1e3
    client.wait_for(version, timeout=30.0)  # the other mirror is done with its updates
    # a late joiner is a new process: it joins (and leaves) 7 times, the median counts
    out = subprocess.run(
        [sys.executable, "-c", LATE_JOINER, ep, "bench", "7"],
        capture_output=True,
        text=True,
        timeout=300,
        check=True,
    ).stdout
    times = json.loads(out.strip().splitlines()[-1])
    q.undeclare()
    loss_ms = server_loss_ms(args.samples // 40 or 1)
    report = {
        "apply_to_callback_us": {
            "p50": statistics.median(latencies),
            "p99": sorted(latencies)[int(0.99 * (len(latencies) - 1))],
        },
        "submit_to_callback_us": {
            "p50": statistics.median(round_trips),
            "p99": sorted(round_trips)[int(0.99 * (len(round_trips) - 1))],
        },
        "snapshot_ms": statistics.median(times),
        "ops_per_s": ops_per_s,
        "ops_per_s_journal": ops_per_s_journal,
        "upload_pr2_kitchen_ms": upload_ms,
        "zenoh_rtt_us": statistics.median(rtts),
        "server_loss_noticed_ms": loss_ms,
        "operations": len(server.model.tags),
    }
    server.close()
    cs.close()
    ss.close()
    print(json.dumps(report) if args.json else json.dumps(report, indent=2))


if __name__ == "__main__":
    main()
