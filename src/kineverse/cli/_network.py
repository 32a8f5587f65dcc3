"""``kineverse serve``: run a model server."""

from __future__ import annotations

import argparse
import signal
import sys
import threading
from typing import Any

DEFAULT_ENDPOINT = "tcp/127.0.0.1:7447"


def run_serve(args: argparse.Namespace) -> int:
    from ..network import ModelServer, open_session

    if args.config:
        session = open_session(config_file=args.config)
        where = f"config {args.config}"
    else:
        session = open_session(listen=[args.listen])
        where = args.listen
    server = ModelServer(session, args.world, journal=args.journal)
    print(
        f"kineverse: serving world {args.world!r} on {where} (model version "
        f"{server.model.version}, {len(server.model.tags)} operations)",
        flush=True,
    )
    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    try:
        while not stop.wait(0.2):
            pass
    except KeyboardInterrupt:
        pass
    server.close()
    session.close()
    print("kineverse: server stopped", file=sys.stderr)
    return 0


def add_commands(commands: Any) -> None:
    serve = commands.add_parser(
        "serve",
        help="run a model server (Zenoh, peer on loopback by default)",
        description="Hold a model, apply change batches from clients atomically, journal "
        "them and publish the changes. Stops on Ctrl-C or SIGTERM.",
    )
    serve.add_argument("--world", default="default", help="world name (default: %(default)s)")
    serve.add_argument(
        "--journal", default=None, metavar="FILE", help="append-only journal; replayed on start"
    )
    serve.add_argument(
        "--listen",
        default=DEFAULT_ENDPOINT,
        metavar="ENDPOINT",
        help="Zenoh endpoint to listen on (default: %(default)s)",
    )
    serve.add_argument(
        "--config",
        default=None,
        metavar="ZENOH.json5",
        help="a Zenoh configuration (router/client mode, TLS, access control)",
    )
    serve.set_defaults(run=run_serve)
