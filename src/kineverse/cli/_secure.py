"""``kineverse secure-config``: the Zenoh configuration files of a secured world (TLS with
client certificates and access control; see docs/protocol.md, "Who may write")."""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any


def run_secure_config(args: argparse.Namespace) -> int:
    from ..network import secure_config

    config = secure_config(
        args.role,
        world=args.world,
        endpoint=args.endpoint,
        ca=args.ca,
        certificate=args.cert,
        key=args.key,
        writers=args.writer,
        readers=args.reader,
    )
    text = json.dumps(config, indent=2) + "\n"  # JSON is JSON5
    if args.out:
        with open(args.out, "w") as f:
            f.write(text)
    else:
        sys.stdout.write(text)
    return 0


def add_commands(commands: Any) -> None:
    p = commands.add_parser(
        "secure-config",
        help="write the Zenoh configuration of a secured world (TLS + access control)",
        description="The server's configuration (a Zenoh router requiring client "
        "certificates; only --writer common names may change the model, --reader ones "
        "read it, nobody else anything; only the server publishes model updates) or a "
        "client's. Use it with `kineverse serve --config FILE` / `--config FILE`.",
        epilog="example: kineverse secure-config server --world kitchen --endpoint "
        "tls/localhost:7447 --ca ca.pem --cert server.pem --key server.key --writer planner "
        "--reader viewer --out server.json5",
    )
    p.add_argument("role", choices=["server", "client"])
    p.add_argument("--world", default="default", help="world name (default: %(default)s)")
    p.add_argument("--endpoint", required=True, help="tls/HOST:PORT the server listens on")
    p.add_argument("--ca", required=True, help="the world's CA certificate (PEM)")
    p.add_argument("--cert", required=True, help="this party's certificate (PEM)")
    p.add_argument("--key", required=True, help="this party's private key (PEM)")
    p.add_argument(
        "--writer", action="append", default=[], metavar="CN", help="a writer's common name"
    )
    p.add_argument(
        "--reader", action="append", default=[], metavar="CN", help="a reader's common name"
    )
    p.add_argument("--out", default=None, help="file to write (default: standard output)")
    p.set_defaults(run=run_secure_config)
