"""Attach a robot to a world on a model server and publish its frames.

Starts a model server on loopback (no router, nothing to start by hand), builds a world
frame and the testbot on an omnidirectional base through an operations client, and
publishes link poses like ROS' robot_state_publisher. A second session streams joint
states and listens to the frames. Run: ``python examples/02_publish_frames.py``.
"""

from __future__ import annotations

import time

import numpy as np

from kineverse import assets
from kineverse.kinematics import Frame, OmniBaseJoint, insert_joint, load_urdf
from kineverse.model import Append, Create, Model, Path
from kineverse.network import (
    FrameListener,
    FramePublisher,
    ModelServer,
    OperationsClient,
    free_endpoint,
    joint_state_message,
    open_session,
)


def main() -> dict[str, list[float]]:
    endpoint = free_endpoint()  # a port nothing listens on: a fixed one may be taken
    server_session = open_session(listen=[endpoint])
    robot_session = open_session(connect=[endpoint])
    server = ModelServer(server_session, "example")
    try:
        # The world and the robot, built locally, then submitted as one atomic batch.
        local = Model()
        local.append("create world", Create("world", Frame()))
        load_urdf(local, assets.urdf("testbot"), prefix="testbot")
        base = OmniBaseJoint("testbot/joints/base", Path("world"), Path("testbot/links/base_link"))
        insert_joint(local, "testbot/joints/base", base, after="create testbot/links/base_link")
        ops = OperationsClient(robot_session, "example")
        ops.submit([Append(tag, op) for tag, op in local.operations])

        publisher = FramePublisher(server_session, "example", rate=50.0)
        frames = FrameListener(robot_session, "example")
        target = {"testbot/joints/base/x": 1.0, "elbow_joint": 0.5}
        deadline = time.monotonic() + 10.0
        pose = None
        while time.monotonic() < deadline:  # joint states are a stream, as from a driver
            robot_session.put(frames.keys.joint_states, joint_state_message(target))
            pose = frames.poses.get("testbot/links/base_link")
            if pose is not None and abs(pose[0, 3] - 1.0) < 1e-9:
                break
            time.sleep(0.02)
        if pose is None or abs(pose[0, 3] - 1.0) > 1e-9:
            raise RuntimeError("the frames did not arrive within 10 s")
        print("base_link in the world [m]:", np.round(pose[:3, 3], 4) + 0.0)
        for thing in (frames, publisher, ops):
            thing.close()
        return {"base_link": [float(v) for v in pose[:3, 3]]}
    finally:
        server.close()
        robot_session.close()
        server_session.close()


if __name__ == "__main__":
    main()
