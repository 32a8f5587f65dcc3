"""A secure Zenoh configuration for a world: TLS with client certificates (mTLS) and
access control, so that only the server publishes on the model key space and only
authorised writers reach ``rpc/change``. See docs/protocol.md, "Who may write"."""

from __future__ import annotations

import os
from collections.abc import Sequence
from typing import Any

__all__ = ["secure_config"]

_READ_QUERIES = ("rpc/snapshot", "rpc/paths", "rpc/constraints", "rpc/history", "frames_static")


def _rule(rid: str, messages: Sequence[str], flows: Sequence[str], keys: Sequence[str]) -> dict:
    return {
        "id": rid,
        "permission": "allow",
        "flows": list(flows),
        "messages": list(messages),
        "key_exprs": list(keys),
    }


def secure_config(
    role: str,
    *,
    world: str,
    endpoint: str,
    ca: str | os.PathLike[str],
    certificate: str | os.PathLike[str],
    key: str | os.PathLike[str],
    writers: Sequence[str] = (),
    readers: Sequence[str] = (),
) -> dict[str, Any]:
    """The Zenoh configuration (a dict; ``zenoh.Config.from_json5(json.dumps(...))``,
    or ``open_session(config=...)``) of one party of a secured world.

    ``role="server"``: the model server's session is the *router* every client connects
    to, listening on ``endpoint`` (``tls/host:port``) with ``certificate``/``key`` and
    requiring client certificates signed by ``ca``. Its access control denies by default
    and allows, for clients whose certificate common name is in ``readers`` or
    ``writers``: subscribing to the world, liveliness, the read queries, and receiving
    what the server publishes and replies; for ``writers`` also the ``rpc/change`` query,
    joint states and frames. Nobody but the server itself (a local session, not a
    client) may publish on ``model/**`` or ``ops``, declare the ``rpc`` queryables or the
    server's liveliness token. Clients connect in client mode, so every message passes
    the router's checks (peers could talk to each other directly).

    ``role="client"``: connects to ``endpoint`` with its own ``certificate``/``key``,
    verifying the server's certificate against ``ca``.
    """
    tls: dict[str, Any] = {"root_ca_certificate": str(ca)}
    w = f"kineverse/{world}"
    if role == "client":
        tls.update(
            {
                "connect_certificate": str(certificate),
                "connect_private_key": str(key),
                "enable_mtls": True,
            }
        )
        return {
            "mode": "client",
            "connect": {"endpoints": [endpoint]},
            "scouting": {"multicast": {"enabled": False}},
            "transport": {"link": {"tls": tls}},
        }
    if role != "server":
        raise ValueError(f"role must be 'server' or 'client', got {role!r}")
    tls.update(
        {
            "listen_certificate": str(certificate),
            "listen_private_key": str(key),
            "enable_mtls": True,
        }
    )
    rules = [
        _rule(
            "read",
            ["declare_subscriber", "declare_liveliness_subscriber", "liveliness_query"],
            ["ingress"],
            [f"{w}/**"],
        ),
        _rule("read queries", ["query"], ["ingress"], [f"{w}/{q}" for q in _READ_QUERIES]),
        _rule("receive", ["put", "delete", "reply", "liveliness_token"], ["egress"], [f"{w}/**"]),
        _rule("change", ["query"], ["ingress"], [f"{w}/rpc/change"]),
        _rule(
            "robot data",
            ["put", "declare_queryable"],
            ["ingress"],
            [f"{w}/joint_states", f"{w}/frames", f"{w}/frames_static"],
        ),
        _rule("answer frames", ["reply"], ["ingress"], [f"{w}/frames_static"]),
        _rule("ask frames", ["query"], ["egress"], [f"{w}/frames_static"]),
        _rule("forward robot data", ["declare_subscriber"], ["egress"], [f"{w}/**"]),
    ]
    subjects, policies = [], []
    if readers:
        subjects.append({"id": "readers", "cert_common_names": list(readers)})
        policies.append(
            {"id": "readers", "rules": ["read", "read queries", "receive"], "subjects": ["readers"]}
        )
    if writers:
        subjects.append({"id": "writers", "cert_common_names": list(writers)})
        policies.append(
            {
                "id": "writers",
                "rules": [r["id"] for r in rules],
                "subjects": ["writers"],
            }
        )
    return {
        "mode": "router",
        "listen": {"endpoints": [endpoint]},
        "scouting": {"multicast": {"enabled": False}, "gossip": {"enabled": False}},
        "transport": {"link": {"tls": tls}},
        "access_control": {
            "enabled": True,
            "default_permission": "deny",
            "rules": rules,
            "subjects": subjects,
            "policies": policies,
        },
    }
