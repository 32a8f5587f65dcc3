"""``kineverse ros2``: bridge a model server's world to ROS 2 (docs/ros2.md)."""

from __future__ import annotations

import argparse
import os
from typing import Any

from ._network import _connection, _session, _wait_for_stop


def run_ros2(args: argparse.Namespace) -> int:
    from ..interop.ros2 import Ros2Bridge, cyclone_config  # MissingExtraError names the extra

    dds_config = args.dds_config
    if args.localhost:
        dds_config = cyclone_config()
    session = _session(args)
    ros_session: Any = None
    try:
        if args.rmw == "zenoh":
            from ..interop.ros2 import ros_zenoh_session

            ros_session = ros_zenoh_session(connect=[args.ros_connect or args.connect])
        bridge = Ros2Bridge(
            session,
            args.world,
            root=args.root,
            rate=args.rate,
            prefix=args.prefix,
            rmw=args.rmw,
            domain_id=args.domain_id,
            dds_config=dds_config,
            ros_session=ros_session,
            timeout=args.timeout,
        )
        print(
            f"kineverse: bridging world {args.world!r} (root {args.root or '/'!r}) to ROS 2 "
            f"over {args.rmw} in domain {args.domain_id}: /tf at {args.rate} Hz, /tf_static, "
            "/robot_description, /joint_states (in and out)",
            flush=True,
        )
        _wait_for_stop()
        bridge.close()
    finally:
        if ros_session is not None:
            ros_session.close()
        session.close()
    return 0


def add_commands(commands: Any) -> None:
    p = commands.add_parser(
        "ros2",
        help="bridge the served world to ROS 2 (/tf, /tf_static, /robot_description, "
        "/joint_states) without a ROS install",
        description="Mirror the served model and join ROS 2 as a peer over Cyclone DDS "
        "(or rmw_zenoh's format): publish /tf (moving frames) at --rate, /tf_static and "
        "/robot_description (transient local, republished when the model changes), "
        "/joint_states of the model's DoF; ROS /joint_states (e.g. a robot driver) are fed "
        "into kineverse/<world>/joint_states so the Kineverse frames follow. The ROS side "
        "needs nothing but e.g. 'ros2 topic echo /tf' or RViz2. Stops on Ctrl-C or SIGTERM.",
        epilog="example: kineverse ros2 --root pr2 --domain-id 0 --localhost",
    )
    p.add_argument("--root", default="", help="only this model subtree (default: all)")
    p.add_argument("--rate", type=float, default=30.0, help="/tf rate in Hz (default: %(default)s)")
    p.add_argument(
        "--domain-id",
        type=int,
        default=int(os.environ.get("ROS_DOMAIN_ID", "0") or 0),
        help="ROS domain id (default: $ROS_DOMAIN_ID or 0)",
    )
    p.add_argument(
        "--prefix", default="", help="prepended to frame ids and joint names (several robots)"
    )
    p.add_argument(
        "--rmw",
        choices=("dds", "zenoh"),
        default="dds",
        help="dds: Cyclone DDS, matches rmw_fastrtps/rmw_cyclonedds peers (default); zenoh: "
        "rmw_zenoh's key expressions and liveliness (untested against real rmw_zenoh)",
    )
    p.add_argument(
        "--localhost",
        action="store_true",
        help="DDS on 127.0.0.1 only, unicast discovery (pair with "
        "ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST on the ROS side)",
    )
    p.add_argument(
        "--dds-config",
        default=None,
        metavar="XML",
        help="Cyclone DDS configuration file or XML (default: $CYCLONEDDS_URI)",
    )
    p.add_argument(
        "--ros-connect",
        default=None,
        metavar="ENDPOINT",
        help="--rmw zenoh: the ROS side's Zenoh endpoint, e.g. rmw_zenohd's "
        "tcp/127.0.0.1:7447 (default: --connect)",
    )
    _connection(p)
    p.set_defaults(run=run_ros2)
