"""A real ROS 2 node (rclpy, Fast DDS) driven by JSON lines on stdin; runs inside the
peer venv of the unofficial ROS 2 wheels (see _ros2_peer.py). Prints JSON events.

Commands: ``{"op": "sub", "topic", "type", "durability", "depth"}``, ``{"op": "pub",
"topic", "type", "msg", "count"}``, ``{"op": "info", "topic"}``, ``{"op": "echo", "from",
"to"}`` (republish JointState), ``{"op": "ping", "to", "from", "n"}`` (round trips in µs),
``{"op": "quit"}``.
"""

import json
import queue
import sys
import threading
import time

import rclpy
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import String

TYPES = {"JointState": JointState, "String": String}


def emit(**event):
    sys.stdout.write(json.dumps(event) + "\n")
    sys.stdout.flush()


def to_dict(msg):
    if isinstance(msg, String):
        return {"data": msg.data}
    return {
        "name": list(msg.name),
        "position": list(msg.position),
        "frame_id": msg.header.frame_id,
        "stamp": msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9,
    }


def from_dict(kind, data):
    msg = TYPES[kind]()
    if kind == "String":
        msg.data = data["data"]
    else:
        msg.name = list(data["name"])
        msg.position = [float(v) for v in data["position"]]
    return msg


def profile(cmd):
    return QoSProfile(
        depth=int(cmd.get("depth", 10)),
        durability=DurabilityPolicy.TRANSIENT_LOCAL
        if cmd.get("durability") == "transient_local"
        else DurabilityPolicy.VOLATILE,
        reliability=ReliabilityPolicy.BEST_EFFORT
        if cmd.get("reliability") == "best_effort"
        else ReliabilityPolicy.RELIABLE,
    )


def main():
    rclpy.init()
    node = rclpy.create_node("kineverse_test_peer")
    commands = queue.Queue()
    threading.Thread(
        target=lambda: [commands.put(json.loads(line)) for line in sys.stdin], daemon=True
    ).start()
    publishers, keep = {}, []

    def publisher(topic, kind, cmd):
        if topic not in publishers:
            publishers[topic] = node.create_publisher(TYPES[kind], topic, profile(cmd))
        return publishers[topic]

    emit(event="ready")
    while True:
        rclpy.spin_once(node, timeout_sec=0.005)
        try:
            cmd = commands.get_nowait()
        except queue.Empty:
            continue
        op = cmd["op"]
        if op == "quit":
            break
        if op == "sub":
            topic = cmd["topic"]
            keep.append(
                node.create_subscription(
                    TYPES[cmd["type"]],
                    topic,
                    lambda m, t=topic: emit(event="msg", topic=t, data=to_dict(m)),
                    profile(cmd),
                )
            )
        elif op == "pub":
            pub = publisher(cmd["topic"], cmd["type"], cmd)
            for _ in range(int(cmd.get("count", 1))):
                pub.publish(from_dict(cmd["type"], cmd["msg"]))
                rclpy.spin_once(node, timeout_sec=float(cmd.get("period", 0.0)))
        elif op == "info":
            infos = node.get_publishers_info_by_topic(cmd["topic"])
            emit(
                event="info",
                topic=cmd["topic"],
                publishers=[
                    {
                        "node": i.node_name,
                        "namespace": i.node_namespace,
                        "type": i.topic_type,
                        "hash": str(i.topic_type_hash),
                    }
                    for i in infos
                ],
                nodes=[list(n) for n in node.get_node_names_and_namespaces()],
            )
            continue
        elif op == "echo":
            out = publisher(cmd["to"], "JointState", cmd)
            keep.append(
                node.create_subscription(JointState, cmd["from"], out.publish, profile(cmd))
            )
        elif op == "ping":
            ping(node, publisher(cmd["to"], "JointState", cmd), cmd)
            continue
        emit(event="ok", op=op)
    node.destroy_node()
    rclpy.shutdown()


def ping(node, pub, cmd):
    got = []
    sub = node.create_subscription(
        JointState, cmd["from"], lambda m: got.append(m.position[0]), profile(cmd)
    )
    rtts, wait = [], float(cmd.get("timeout", 1.0))  # per ping; a lost one is skipped
    msg = JointState()
    msg.name = ["ping"]
    for i in range(int(cmd["n"])):
        msg.position = [float(i)]
        start = time.perf_counter()
        pub.publish(msg)
        deadline = time.monotonic() + wait
        while i not in got and time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.5)
        if i in got:
            rtts.append((time.perf_counter() - start) * 1e6)
        got.clear()
    node.destroy_subscription(sub)
    emit(event="rtt", us=rtts)


if __name__ == "__main__":
    main()
