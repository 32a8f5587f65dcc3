"""Zenoh sessions: the embedded default is a peer on loopback, multicast scouting off."""

from __future__ import annotations

import json
import socket
from collections.abc import Mapping, Sequence
from typing import Any

__all__ = ["free_endpoint", "open_session"]


def free_endpoint(host: str = "127.0.0.1") -> str:
    """A ``tcp/<host>:<port>`` endpoint on a port the system reports free (it picks one
    for a socket bound to port 0, then released), so that examples, tests and several
    programs on one machine never collide on a fixed port."""
    with socket.socket() as s:
        s.bind((host, 0))
        return f"tcp/{host}:{s.getsockname()[1]}"


def open_session(
    *,
    listen: Sequence[str] = (),
    connect: Sequence[str] = (),
    config_file: str | None = None,
    config: Mapping[str, Any] | None = None,
    mode: str = "peer",
    timestamping: bool = False,
) -> Any:
    """Open a Zenoh session. With ``config_file`` (a Zenoh json5 configuration: router or
    client mode, TLS, access control) or ``config`` (the same as a dict, e.g. from
    :func:`secure_config`) that decides; otherwise a ``mode`` session with explicit
    ``listen``/``connect`` endpoints and no multicast scouting (``timestamping``: stamp
    every sample, as ROS 2's rmw_zenoh needs)."""
    import zenoh

    if config_file is not None:
        zconfig = zenoh.Config.from_file(config_file)
    elif config is not None:
        zconfig = zenoh.Config.from_json5(json.dumps(config))
    else:
        zconfig = zenoh.Config()
        zconfig.insert_json5("mode", json.dumps(mode))
        zconfig.insert_json5("scouting/multicast/enabled", "false")
        if timestamping:
            zconfig.insert_json5("timestamping/enabled", "true")
        if listen:
            zconfig.insert_json5("listen/endpoints", json.dumps(list(listen)))
        if connect:
            zconfig.insert_json5("connect/endpoints", json.dumps(list(connect)))
    return zenoh.open(zconfig)
